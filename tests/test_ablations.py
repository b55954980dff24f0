"""Chapter 8's ablations typed (sfdqn.experiments.ablations, band_probe, background) and the
learner sweep's reading, by hand."""

import numpy as np
import pandas as pd
import pytest

from sfdqn.experiments.ablation_reading import learner_findings, network_findings
from sfdqn.experiments.ablations import (
    NetworkRow,
    ScalingRow,
    SeedRuns,
    ThresholdDeltaRow,
    study_rows,
)
from sfdqn.experiments.background import BackgroundResult
from sfdqn.experiments.band_probe import BandProbeResult


def test_learner_findings_by_hand():
    summary = pd.DataFrame(
        {
            "dqn.cql_alpha": [0.0, 1.0, 0.0, 1.0],
            "dqn.update": ["per_unit", "per_unit", "minibatch", "minibatch"],
            "seeds": [3, 1, 3, 3],
            "final_precision": [0.48, 0.53, 0.41, 0.60],
            "final_precision low": [0.44, float("nan"), 0.39, 0.57],
            "final_precision high": [0.52, float("nan"), 0.43, 0.63],
            "final_true_precision": [0.7, 0.75, 0.65, 0.81],
            "best_precision": [0.6, 0.62, 0.5, 0.68],
        }
    )
    text = learner_findings(summary)
    assert "per unit updates: CQL (alpha 1) ends at 53 % (1 seed, no interval)" in text
    assert "DQN at 48 % [44 %, 52 %] (true 70 %)" in text
    assert "CQL is not clearly different from DQN" in text
    assert "minibatch updates: CQL (alpha 1) ends at 60 % [57 %, 63 %] (true 81 %)" in text
    assert "CQL is clearly above DQN; its best evaluation (chosen on D_val) 68 %" in text
    assert text.index("minibatch") < text.index("per unit")  # the readings in sorted order
    summary.loc[3, ["final_precision low", "final_precision high"]] = [0.30, 0.35]
    assert "CQL is clearly below DQN" in learner_findings(summary)
    assert "has not run" in learner_findings(None)
    assert "no DQN point" in learner_findings(summary[summary["dqn.cql_alpha"] > 0])


# --------------------------------------------------------------- the ablation rows typed
RUNS = {
    "seeds": [0, 1],
    "best_precision": [0.5, 0.25],
    "best_step": [100, 200],
    "final_precision": [0.25, 0.75],
    "final_true_precision": [0.5, 1.0],
    "best_precision_mean": 0.375,
    "final_precision_mean": 0.5,
    "final_true_precision_mean": 0.75,
}


def test_the_ablation_rows_write_the_layout_they_read():
    threshold = {
        "share_in_band": 0.05,
        "share_no_contact": 0.64,
        "unsafe": 636,
        "episodes": 41,
        "max_contact_rate": 301.1,
        **RUNS,
    }
    network = {"parameters": 53505, "seconds": 0.06, "steps": 20, **RUNS}
    scaling = {
        **RUNS,
        "final_class_precision": [1.0, 0.0, 0.5],
        "greedy_actions_used": [1, 2],
        "top_action_share": [1.0, 0.5],
    }
    for row, stored in (
        (ThresholdDeltaRow, threshold),
        (NetworkRow, network),
        (ScalingRow, scaling),
    ):
        typed = study_rows({"a variant": stored}, row, "ablation")
        assert typed["a variant"].to_json() == stored
        assert list(typed["a variant"].to_json()) == list(stored)  # the stored order


def test_the_means_are_the_seeds_means_and_bad_fields_are_named():
    runs = SeedRuns.from_json({**RUNS, "final_precision": [0.0, 0.5]}, "t")
    # (0.0 + 0.5) / 2, whatever the stored mean said
    assert runs.to_json()["final_precision_mean"] == 0.25
    with pytest.raises(ValueError, match="final_precision must have one value per seed"):
        SeedRuns.from_json({**RUNS, "final_precision": [0.5]}, "t")
    bad = {"parameters": "many", "seconds": 0.06, "steps": 20, **RUNS}
    with pytest.raises(
        ValueError, match="network ablation 'shallow': 'parameters' must be a whole"
    ):
        study_rows({"shallow": bad}, NetworkRow, "network ablation")


def test_the_band_probe_and_the_background_write_the_layout_they_read():
    probe = {"accuracy": 0.7125, "majority": 0.55, "steps": 300, "lr": 0.001}
    assert BandProbeResult.from_json(probe).to_json() == probe
    with pytest.raises(ValueError, match="band probe: 'steps' must be a whole number"):
        BandProbeResult.from_json({**probe, "steps": 1.5})
    row = {
        "shift_px": 5,
        "gain": 1.0,
        "no_contact_rate": 0.0,
        "median_press_rate": 35.3,
        "precision": 0.275,
        "true_precision": 0.6375,
    }
    stored = {"rows": [row, {**row, "shift_px": 0, "gain": 0.9}]}
    typed = BackgroundResult.from_json(stored)
    assert typed.to_json() == stored
    assert typed.rows[1].gain == 0.9
    with pytest.raises(ValueError, match="background row 1: 'precision' must be a number"):
        BackgroundResult.from_json({"rows": [row, {**row, "precision": None}]})


def test_seed_runs_final_is_the_mean_of_the_last_evaluations():
    """One "final" on every page: the mean of the last FINAL_EVALUATIONS (10) evaluations."""
    from types import SimpleNamespace

    import numpy as np

    from sfdqn.metrics import FINAL_EVALUATIONS

    assert FINAL_EVALUATIONS == 10

    def record(seed, offset):
        curves = {
            "precision": np.arange(12, dtype=np.float32) / 100 + offset,  # last 10: 0.02..0.11
            "true_precision": np.full(12, 0.5, dtype=np.float32),
        }
        meta = {"seed": seed, "best_step": 10, "best_precision": 0.4}
        return SimpleNamespace(curves=curves, meta=meta)

    runs = SeedRuns.from_records([record(0, 0.0), record(1, 0.5)])
    np.testing.assert_allclose(runs.final_precision, [0.065, 0.565], rtol=1e-6)
    np.testing.assert_allclose(runs.final_true_precision, [0.5, 0.5])
    np.testing.assert_array_equal(runs.seeds, [0, 1])


def network_row(finals, parameters, seconds=2.0, steps=400):
    n = len(finals)
    runs = {
        "seeds": list(range(n)),
        "best_precision": list(finals),
        "best_step": [100] * n,
        "final_precision": list(finals),
        "final_true_precision": list(finals),
    }
    return NetworkRow.from_json(
        {"parameters": parameters, "seconds": seconds, "steps": steps, **runs}, "t"
    ).to_json()


def test_network_findings_follow_the_numbers():
    strided = network_row([0.18, 0.19, 0.20], 70_000, seconds=0.4)
    literal = network_row([0.47, 0.48, 0.49], 5_000_000, seconds=8.0)
    text = network_findings({"shallow": strided, "shallow_literal": literal})
    # every seed of each network is at its mean +- 0.01: the intervals are inside those bounds
    assert "(400 minibatch timeSteps, 3 seeds; not the paper's M)" in text
    assert "the literal network is clearly above the strided one" in text
    assert "5,000,000 weights against 70,000, 20.0 against 1.0 ms a step" in text
    assert "The strides cost precision here" in text
    text = network_findings({"shallow": literal, "shallow_literal": strided})
    assert "clearly below the strided one" in text
    assert "The strides do not cost precision here" in text
    close = network_row([0.3, 0.5, 0.4], 5_000_000)
    text = network_findings(
        {"shallow": network_row([0.35, 0.45, 0.4], 70_000), "shallow_literal": close}
    )
    assert "not clearly different from the strided one" in text
    assert "neither clearly cost nor clearly buy" in text
    with pytest.raises(ValueError, match="the row 'shallow_literal' is missing"):
        network_findings({"shallow": strided})


def test_seed_cell_shows_the_seeds_with_three_or_fewer():
    """Values 0.2, 0.3, 0.4: mean 0.3; with 3 seeds the cell lists them, with 4 it does not."""
    from sfdqn.experiments.ablation_reading import seed_cell

    three = seed_cell([0.2, 0.3, 0.4], "t/three")
    assert three.startswith("0.300 [")
    assert three.endswith("(seeds 0.200, 0.300, 0.400)")
    four = seed_cell([0.2, 0.3, 0.4, 0.5], "t/four")
    assert four.startswith("0.350 [")
    assert "seeds" not in four
    assert seed_cell([0.2, float("nan"), 0.4], "t/nan").endswith(
        "(seeds 0.200, 0.400); 1 unfinished"
    )
    assert seed_cell([0.25], "t/one") == "0.250 (1 seed, no interval)"
    assert seed_cell([0.2, 0.3, 0.4], "t/three") == three  # the same generator, the same cell
    with pytest.raises(ValueError, match="no finite value"):
        seed_cell([float("nan")], "t/none")


def test_seed_table_reads_final_true_and_best_precision():
    from types import SimpleNamespace

    from sfdqn.experiments.ablation_reading import seed_table

    def run(level, best):
        curve = np.full(20, level)
        return SimpleNamespace(
            precision=curve,
            true_precision=curve + 0.1,
            meta={"best_precision": best, "seconds_this_call": 2.0},
        )

    table = seed_table({"a": [run(0.2, 0.5), run(0.4, 0.7)]}, "learner")
    row = table.loc["a"]
    assert row["seeds"] == 2
    assert row["final precision"].startswith("0.300 [")
    assert row["final precision"].endswith("(seeds 0.200, 0.400)")
    assert row["final true precision"].startswith("0.400 [")
    assert row["best precision (chosen on D_val)"].startswith("0.600 [")
    assert row["seconds per run"] == 2.0
    assert table.index.name == "learner"
