"""``results.json`` as one typed value (:class:`sfdqn.experiments.results.Results`)."""

import copy
import json

import numpy as np
import pytest

from sfdqn.experiments.learning_result import LearningCurvesResult
from sfdqn.experiments.results import SECTIONS, Results


@pytest.fixture(scope="module")
def stored(smoke_reference):
    """The smoke preset's ``results.json`` as ``reproduce`` wrote it."""
    return json.loads((smoke_reference / "smoke" / "results.json").read_text())


def canonical(d):
    return json.dumps(d, sort_keys=True)


def test_the_typed_results_give_back_the_stored_json_number_for_number(stored):
    results = Results.from_json(stored)
    content = {k: v for k, v in stored.items() if k != "results_checksum"}
    assert canonical(results.to_json()) == canonical(content)
    assert set(SECTIONS) < set(content)
    assert results.preset == "smoke"
    assert results.total_seconds == stored["total_seconds"]
    assert results.closed_loop.rows[0].controller == stored["closed_loop"][0]["controller"]


def test_the_learning_study_is_the_one_its_own_reader_makes(stored):
    typed = Results.from_json(stored).learning
    direct = LearningCurvesResult.from_json(stored)
    assert canonical(typed.to_json()) == canonical(direct.to_json())
    np.testing.assert_array_equal(typed.class_shares, stored["test_class_shares"])


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("tabular"), "lacks its section 'tabular'"),
        (lambda d: d.update(speed_limit="garbage"), "section 'speed_limit'"),
        (lambda d: d["closed_loop"][0].update(share_in_band="high"), "section 'closed_loop'"),
        (lambda d: d.update(test_class_shares="a third each"), "section 'test_class_shares'"),
        (lambda d: d["timings"].update(dataset="fast"), "section 'timings'"),
        (lambda d: d.update(total_seconds=None), "section 'total_seconds'"),
        (lambda d: d.update(results_key=7), "section 'results_key'"),
        (lambda d: d.update(preset=["smoke"]), "section 'preset'"),
    ],
)
def test_content_no_study_writes_is_refused_naming_its_section(stored, edit, match):
    bad = copy.deepcopy(stored)
    edit(bad)
    with pytest.raises(ValueError, match=match):
        Results.from_json(bad)


def test_a_file_that_is_not_an_object_is_refused():
    with pytest.raises(ValueError, match=r"results\.json"):
        Results.from_json([1, 2, 3])
