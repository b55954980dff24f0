import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfdqn import metrics
from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value


def test_metrics_reexports_the_one_interval_type():
    assert metrics.Interval is Interval
    assert metrics.bootstrap_interval is bootstrap_interval


def test_format_value_by_hand():
    assert format_value(0.512) == "51.2 %"
    assert format_value(0.512, digits=0) == "51 %"
    assert format_value(0.031, "points") == "+3.1 points"
    assert format_value(-0.031, "points") == "-3.1 points"
    assert format_value(0.5123, "number") == "0.512"
    assert format_value(0.012, "signed") == "+0.012"
    assert format_value(1300.2, "count") == "1,300"
    assert format_value(None) == "n/a"
    assert format_value(math.nan) == "n/a"


def test_format_interval_by_hand():
    iv = Interval(0.512, 0.48, 0.543, 10, 0.95)
    assert format_interval(iv) == "51.2 % [48.0 %, 54.3 %]"
    assert iv.format("number") == "0.512 [0.480, 0.543]"
    one = Interval(0.5, math.nan, math.nan, 1, 0.95)
    assert format_interval(one) == "50.0 % (1 seed, no interval)"


def test_format_refuses_bad_input():
    with pytest.raises(ValueError, match="unit"):
        format_value(0.5, "percents")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="digits"):
        format_value(0.5, digits=-1)
    with pytest.raises(TypeError, match="Interval"):
        format_interval({"estimate": 0.5})  # type: ignore[arg-type]


def test_json_round_trip_keeps_missing_ends():
    one = Interval(0.5, math.nan, math.nan, 1, 0.95)
    d = one.to_json()
    assert d["low"] is None
    assert d["high"] is None
    back = Interval.from_json(d)
    assert back.estimate == 0.5
    assert not back.has_interval
    assert back.n == 1


def test_from_json_names_the_problem():
    with pytest.raises(ValueError, match="estimate"):
        Interval.from_json({"low": 0.1})
    with pytest.raises(ValueError, match="'low'"):
        Interval.from_json({"estimate": 0.5, "low": "0.1", "high": 0.6})
    with pytest.raises(ValueError, match="'n'"):
        Interval.from_json({"estimate": 0.5, "n": 2.5})


@given(st.lists(st.floats(0, 1), min_size=2, max_size=8), st.integers(0, 2**32 - 1))
def test_json_round_trip_is_exact(values, seed):
    iv = bootstrap_interval(values, np.random.default_rng(seed), n_resamples=50)
    assert Interval.from_json(iv.to_json()) == iv
