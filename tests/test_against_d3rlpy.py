"""The d3rlpy comparison: how its units become episodes, and how the book reads its result."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from sfdqn.dataset import synthetic_dataset
from sfdqn.experiments.against_d3rlpy import (
    STORE_NAME,
    algorithm2_label,
    comparison_key,
    d3rlpy_findings,
    stored_comparison,
)
from sfdqn.experiments.store import Store

ROOT = Path(__file__).resolve().parents[1]


def compare_module():
    spec = importlib.util.spec_from_file_location("compare", ROOT / "benchmarks/d3rlpy/compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_chains_cover_every_unit_once_and_follow_s_prime():
    ds = synthetic_dataset(300, np.random.default_rng(0))
    part = ds.subset(np.r_[0:40, 60:130, 131:300])  # gaps: chains must break there
    chains = compare_module().chains(part)
    units = np.concatenate(chains)
    assert np.array_equal(units, np.arange(part.num_units))
    for c in chains:
        assert np.array_equal(part.obs_index[c[1:]], part.next_obs_index[c[:-1]])
        ends = part.terminated[c[:-1]] | part.truncated[c[:-1]]
        assert not ends.any()
    assert len(chains) >= 3


def payload(ours, theirs):
    run = lambda v: [{"seed": s, "final": v + 0.01 * s, "ms_per_step": 1.0} for s in range(3)]  # noqa: E731
    iv = lambda v, lo, hi: {"estimate": v, "low": lo, "high": hi, "n": 3, "confidence": 0.95}  # noqa: E731
    return {
        "preset": "smoke",
        "steps": 400,
        "seeds": [0, 1, 2],
        "image_input": "raw",
        "versions": {"d3rlpy": "2.8.1"},
        "learners": {
            "Algorithm 2 (minibatch, Huber)": {
                "runs": run(ours[0]),
                "final": iv(*ours),
                "ms_per_step": 1.2,
            },
            "d3rlpy dqn": {"runs": run(theirs[0]), "final": iv(*theirs), "ms_per_step": 12.0},
        },
    }


def test_stored_result_is_read_typed_and_an_edit_is_refused(tmp_path):
    store = Store(tmp_path / "smoke")
    store.root.mkdir(parents=True)
    key = comparison_key("smoke", 400, (0, 1, 2), ("dqn", "double_dqn", "discrete_cql"))
    store.cached_json(STORE_NAME, key, lambda: payload((0.40, 0.38, 0.42), (0.41, 0.39, 0.43)))
    found = stored_comparison(store, "smoke", 400)
    assert [r.label for r in found.rows] == ["Algorithm 2 (minibatch, Huber)", "d3rlpy dqn"]
    assert found.row("d3rlpy dqn").finals == (0.41, 0.42, 0.43)
    text = d3rlpy_findings(found)
    assert "the intervals overlap" in text
    assert "(10x;" in text
    assert stored_comparison(store, "smoke", 800) is None  # another M: another question
    held = json.loads(store.path(STORE_NAME).read_text())
    held["result"]["learners"]["d3rlpy dqn"]["final"]["estimate"] = 0.99
    store.path(STORE_NAME).write_text(json.dumps(held))
    assert stored_comparison(store, "smoke", 400) is None


def test_findings_say_when_the_intervals_do_not_overlap(tmp_path):
    store = Store(tmp_path / "smoke")
    store.root.mkdir(parents=True)
    key = comparison_key("smoke", 400, (0, 1, 2), ("dqn", "double_dqn", "discrete_cql"))
    store.cached_json(STORE_NAME, key, lambda: payload((0.20, 0.18, 0.22), (0.50, 0.45, 0.55)))
    assert "do not overlap" in d3rlpy_findings(stored_comparison(store, "smoke", 400))


def with_per_unit(tmp_path, finals: dict[int, float]) -> tuple[Store, str]:
    """A stored comparison with a per-unit row at 0.5 [0.45, 0.55] (9 ms) of these finals."""
    store = Store(tmp_path / "smoke")
    store.root.mkdir(parents=True)
    key = comparison_key("smoke", 400, (0, 1, 2), ("dqn", "double_dqn", "discrete_cql"))
    held = payload((0.40, 0.38, 0.42), (0.30, 0.28, 0.32))
    iv = {"estimate": 0.5, "low": 0.45, "high": 0.55, "n": 3, "confidence": 0.95}
    held["learners"][algorithm2_label("per_unit", "squared")] = {
        "runs": [{"seed": s, "final": f, "ms_per_step": 9.0} for s, f in finals.items()],
        "final": iv,
        "ms_per_step": 9.0,
    }
    store.cached_json(STORE_NAME, key, lambda: held)
    return store, key


def test_the_per_unit_reading_is_read_beside_d3rlpy(tmp_path):
    store, key = with_per_unit(tmp_path, {0: 0.5, 1: 0.5, 2: 0.5})
    text = d3rlpy_findings(stored_comparison(store, "smoke", 400))
    assert "per-unit" in text
    assert "above d3rlpy's DQN" in text
    assert "costs 9.00 ms" in text
    # a comparison stored before the per-unit reading ran is another question
    older = comparison_key("smoke", 400, (0, 1, 2), ("dqn", "double_dqn", "discrete_cql"), ())
    assert older != key


def test_reading_labels_name_update_and_loss():
    assert algorithm2_label("per_unit", "squared") == "Algorithm 2 (per-unit, squared)"
    assert algorithm2_label("minibatch", "huber") == "Algorithm 2 (minibatch, Huber)"
    for bad in (("per-unit", "squared"), ("minibatch", "l1")):
        with pytest.raises(ValueError, match="unknown"):
            algorithm2_label(*bad)


def test_the_per_unit_seeds_are_checked_against_the_books_runs(tmp_path):
    finals = {0: 0.48, 1: 0.5, 2: 0.52}
    store, _ = with_per_unit(tmp_path, finals)
    found = stored_comparison(store, "smoke", 400)
    assert found.row(algorithm2_label("per_unit", "squared")).seeds == (0, 1, 2)
    assert "trains what the book's does" in d3rlpy_findings(found, finals)
    text = d3rlpy_findings(found, {0: 0.48, 1: 0.51})
    assert "Its 2 seeds end" in text
    assert "only to within 0.010" in text
    assert "Its " not in d3rlpy_findings(found, {7: 0.5})
    assert "Its " not in d3rlpy_findings(found)
