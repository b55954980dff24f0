"""The claim rules on hand-built results."""

import numpy as np
import pytest

from sfdqn.claims import claims_table, peak_step, stability


def test_peak_step_first_within_tolerance():
    steps = np.array([100, 200, 300, 400])
    assert peak_step(steps, [0.5, 0.79, 0.8, 0.7], tolerance=0.02) == 200
    assert peak_step(steps, [0.5, 0.6, 0.8, 0.7], tolerance=0.0) == 300
    with pytest.raises(ValueError, match="same shape"):
        peak_step(steps, [0.1])


def test_stability_is_std_after_a_step():
    steps = np.array([1, 2, 3, 4])
    curves = np.array([[0.0, 0.0, 0.4, 0.6], [0.0, 0.0, 0.5, 0.5]])
    # seed 1: std(0.4, 0.6) = 0.1; seed 2: 0 -> mean 0.05
    assert stability(steps, curves, after=2) == pytest.approx(0.05)


def _results(final_shallow, final_deep, peak_at):
    steps = np.arange(1, 41) * 500

    def curve(final):
        c = np.where(steps >= peak_at, final, final / 2)
        return [c.tolist(), c.tolist()]

    return {
        "learning_curves": {
            "shallow": {
                "eval_steps": steps.tolist(),
                "precision": curve(final_shallow),
                "true_precision": curve(0.9),
            },
            "deep": {
                "eval_steps": steps.tolist(),
                "precision": curve(final_deep),
                "true_precision": curve(0.9),
            },
        },
        "references": {"oracle": 1.0},
        "dataset": {
            "action_counts": [100] * 9,
            "states_above_300": 0,
            "num_units": 900,
            "max_contact_rate": 120.0,
        },
    }


def test_claims_table_verdicts():
    rows = {r["claim"]: r["verdict"] for r in claims_table(_results(0.81, 0.6, 5000))}
    assert rows["shallow model: share of proper actions"] == "reproduced"
    assert rows["deep model: share of proper actions"] == "differs"
    assert rows["shallow model: peak after about 5,000 steps"] == "reproduced"
    assert rows["shallow model: share of the theoretical maximum"] == "reproduced"
    assert rows["the behaviour policy gives an even action distribution"] == "reproduced"
    assert rows["no dataset state above ContactRate 300"] == "reproduced"
    assert rows["runs on a KUKA youBot with a real GelSight"] == "not testable in simulation"
    late = {r["claim"]: r["verdict"] for r in claims_table(_results(0.8, 0.8, 10000))}
    assert late["deep model: peak after about 5,000 steps"] == "differs"
