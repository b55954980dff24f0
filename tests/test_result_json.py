"""Reading stored JSON into typed results (sfdqn.experiments.result_json): errors name the field."""

import math

import numpy as np
import pytest

from sfdqn.experiments import result_json as rj

D = {"n": 3, "x": 0.5, "nan": math.nan, "none": None, "s": "flat", "flag": True, "m": [[1, 2]]}


def test_numbers_whole_numbers_and_text():
    assert rj.number(D, "n", "t") == 3.0
    assert isinstance(rj.number(D, "n", "t"), float)
    assert math.isnan(rj.number(D, "nan", "t"))
    assert rj.integer(D, "n", "t") == 3
    assert rj.integer({"n": 3.0}, "n", "t") == 3
    assert rj.optional_number(D, "none", "t") is None
    assert rj.optional_integer(D, "absent", "t") is None
    assert rj.text(D, "s", "t") == "flat"
    with pytest.raises(ValueError, match="study: 'flag' must be a number"):
        rj.number(D, "flag", "study")
    with pytest.raises(ValueError, match="study: 'x' must be a whole number"):
        rj.integer(D, "x", "study")
    with pytest.raises(ValueError, match="study: 'nan' must be a whole number"):
        rj.integer(D, "nan", "study")
    with pytest.raises(ValueError, match="study: missing 'absent'"):
        rj.text(D, "absent", "study")
    with pytest.raises(ValueError, match="study: 'n' must be a string"):
        rj.text(D, "n", "study")


def test_arrays_by_dimension():
    a = rj.array(D, "m", "t", 2)
    assert a.dtype == np.float64
    assert a.shape == (1, 2)
    assert rj.array(D, "m", "t", 2, integers=True).dtype == np.int64
    assert rj.array({"e": []}, "e", "t", 3).shape == (0, 0, 0)
    with pytest.raises(ValueError, match="'m' must be a 1-D list of numbers"):
        rj.array(D, "m", "t", 1)
    with pytest.raises(ValueError, match="'r' must be a 2-D list of numbers"):
        rj.array({"r": [[1, 2], [3]]}, "r", "t", 2)  # ragged
    with pytest.raises(ValueError, match="must be a 1-D list of numbers"):
        rj.array({"b": [True, False]}, "b", "t", 1)
    with pytest.raises(ValueError, match="must hold whole numbers"):
        rj.array({"f": [1.5]}, "f", "t", 1, integers=True)


def test_records_and_schema():
    assert rj.records([{}, {"a": 1}], "rows") == [{}, {"a": 1}]
    with pytest.raises(ValueError, match="rows\\[1\\] must be a JSON object"):
        rj.records([{}, 3], "rows")
    with pytest.raises(ValueError, match="rows must be a list of JSON objects"):
        rj.records("abc", "rows")
    with pytest.raises(ValueError, match="'m' must be a JSON object"):
        rj.mapping(D, "m", "study")
    rj.check_schema({}, 1, "study")
    rj.check_schema({"schema": 1}, 1, "study")
    with pytest.raises(ValueError, match="study: schema 2, this reader knows schema 1"):
        rj.check_schema({"schema": 2}, 1, "study")
