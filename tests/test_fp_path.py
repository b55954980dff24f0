"""The claims table on another floating-point path, as benchmarks/fp_paths.py stores it."""

import json

import pytest

from sfdqn.claims.fp_path import (
    FP_PATHS_FILE,
    FpPathResult,
    fp_paths_key,
    stored_fp_paths,
)
from sfdqn.experiments.store import Store

BEFORE = [
    {"claim": "a", "verdict": "reproduced", "companion": "+11.2 [+5.4, +19.7]"},
    {"claim": "b", "verdict": "differs", "companion": "49 %"},
]
AFTER = [
    {"claim": "a", "verdict": "differs", "companion": "+4.6 [-5.2, +13.6]"},
    {"claim": "b", "verdict": "differs", "companion": "47 %"},
]


def test_rows_compare_the_verdicts_and_annotate_the_table():
    result = FpPathResult.from_tables(BEFORE, AFTER, runs=15)
    assert [r.claim for r in result.fragile] == ["a"]
    rows = result.annotate([*BEFORE, {"claim": "c", "verdict": "–", "companion": "x"}])
    assert [r["other FP path"] for r in rows] == [
        "differs (+4.6 [-5.2, +13.6])",
        "same",
        "not run",
    ]
    assert FpPathResult.from_json(json.loads(json.dumps(result.to_json()))) == result
    with pytest.raises(ValueError, match="lacks the rows"):
        FpPathResult.from_tables(BEFORE, AFTER[:1], runs=15)


def test_stored_result_is_read_for_its_table_only_and_an_edit_is_refused(tmp_path):
    store = Store(tmp_path / "smoke")
    store.root.mkdir(parents=True)
    result = FpPathResult.from_tables(BEFORE, AFTER, runs=15)
    store.cached_json(FP_PATHS_FILE, fp_paths_key(BEFORE), result.to_json)
    assert stored_fp_paths(store, BEFORE) == result
    shown = [{**r, "holds under": "x"} for r in BEFORE]  # columns the book adds do not count
    assert stored_fp_paths(store, shown) == result
    moved = [{**BEFORE[0], "companion": "+11.3 [+5.4, +19.7]"}, BEFORE[1]]
    assert stored_fp_paths(store, moved) is None  # another measurement: another table
    held = json.loads(store.path(FP_PATHS_FILE).read_text())
    held["result"]["rows"][0]["other_verdict"] = "reproduced"
    store.path(FP_PATHS_FILE).write_text(json.dumps(held))
    assert stored_fp_paths(store, BEFORE) is None
    for bad in ([], "table", [{"claim": "a"}]):
        with pytest.raises(ValueError, match=r"table|lacks"):
            fp_paths_key(bad)
