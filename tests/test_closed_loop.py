"""Chapter 7's closed-loop study and speed sweep typed, and their reading, by hand."""

import json

import numpy as np
import pytest

from sfdqn.experiments.closed_loop import (
    ClosedLoopResult,
    ClosedLoopRow,
    closed_loop_findings,
    closed_loop_pairs,
)
from sfdqn.experiments.speed_limit import SpeedLimitResult

METRICS = {
    "mean_abs_error": 3.5,
    "contact_losses": 1,
    "share_no_contact": 0.0,
    "unsafe_contacts": 0,
    "max_contact_rate": 60.0,
}


def row(controller, surface, world, share, policy_seed=None):
    return (
        {"controller": controller, "surface": surface, "seed": world, "policy_seed": policy_seed}
        | {"steps": 20, "share_in_band": share}
        | METRICS
        | {"trace": [30.5, 31.25]}
    )


def loop_rows(sfdqn_share=lambda world: 0.5 + 0.01 * (world - 101)):
    """Flat and plank from world seeds 100-102: the references at fixed shares, two SFDQN
    policy seeds at ``sfdqn_share(world)``."""
    rows = []
    for surface in ("flat", "plank"):
        for world in (100, 101, 102):
            for name, share in (("random", 0.1), ("behaviour policy", 0.5), ("proportional", 0.96)):
                rows.append(row(name, surface, world, share))
            for ps in (0, 1):
                rows.append(row("SFDQN (shallow)", surface, world, sfdqn_share(world), ps))
    return rows


SPEED = {
    "base_speeds": [0.2, 1.6],
    "finger_periods": [40.0, 10.0],
    "vs_base_speed": {"SFDQN (shallow)": [0.5, 0.2], "proportional": [0.9, 0.8]},
    "vs_finger_period": {"SFDQN (shallow)": [0.4, 0.1], "proportional": [0.8, 0.2]},
    "delta_factors": [0.25, 1.0, 4.0],
    "vs_delta": {"proportional": [[0.7, 0.4], [0.9, 0.8], [0.75, 0.55]]},
}


def test_the_rows_write_the_layout_they_read():
    rows = loop_rows()
    typed = ClosedLoopResult.from_json(rows)
    assert typed.to_json() == rows
    assert list(typed.to_json()[0]) == list(rows[0])  # the stored order of the keys
    first = typed.rows[0]
    assert first.metrics.share_in_band == 0.1
    assert first.policy_seed is None
    assert isinstance(first.metrics.steps, int)
    assert typed.surfaces == ["flat", "plank"]
    assert typed.sfdqn_controllers() == ["SFDQN (shallow)"]


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("share_in_band", None, "closed-loop row 0: 'share_in_band' must be a number"),
        ("steps", 20.5, "closed-loop row 0: 'steps' must be a whole number"),
        ("controller", 3, "'controller' must be a string"),
        ("trace", "30, 31", "'trace' must be a 1-D list of numbers"),
    ],
)
def test_from_json_names_the_bad_row_and_field(key, value, match):
    rows = loop_rows()
    rows[0][key] = value
    with pytest.raises(ValueError, match=match):
        ClosedLoopResult.from_json(rows)
    with pytest.raises(ValueError, match="must be a list of JSON objects"):
        ClosedLoopResult.from_json({"rows": rows})


def test_pairs_average_the_policy_seeds_on_the_same_worlds():
    rows = loop_rows(lambda world: 0.0)
    rows[-1]["share_in_band"] = 1.0  # plank, world 102, the second policy seed
    typed = ClosedLoopResult.from_json(rows)
    a, b = typed.pairs("SFDQN (shallow)", "random", ["plank"])
    np.testing.assert_allclose(a, [0.0, 0.0, 0.5])
    np.testing.assert_allclose(b, [0.1, 0.1, 0.1])
    # the stored rows read the same
    a2, b2 = closed_loop_pairs(rows, "SFDQN (shallow)", "random", ["plank"])
    np.testing.assert_array_equal(a, a2)
    np.testing.assert_array_equal(b, b2)
    assert len(typed.pairs("SFDQN (shallow)", "oracle", ["plank"])[0]) == 0


def test_closed_loop_text_is_paired_and_honest():
    loop = ClosedLoopResult.from_json(loop_rows())
    text = closed_loop_findings(loop, SpeedLimitResult.from_json(SPEED))
    assert "On the flat board they trained on, SFDQN (shallow) (2 policy seeds)" in text
    assert "keeps 50 % of steps in the band" in text
    # 0.50 +- 0.01 against 0.96 on each world: a difference of -46 points
    assert "proportional 96 % (difference -46 points [-47 points, -45 points])" in text
    assert "does no better than the behaviour policy" in text
    assert "does better still" in text
    assert "The speed sweep: SFDQN (shallow) keeps 50 % of steps in the band at the slowest" in text
    assert "and 20 % at the fastest" in text
    assert "proportional keeps" not in text  # the sweep reads the SFDQN curves only
    better = closed_loop_findings(ClosedLoopResult.from_json(loop_rows(lambda w: 0.98)))
    assert "does better than the behaviour policy" in better
    assert "does not beat it" in better
    assert "speed sweep" not in better
    assert closed_loop_findings(ClosedLoopResult(())) == "- No closed-loop runs in these results."


def test_one_world_prints_without_an_interval():
    rows = [r for r in loop_rows() if r["seed"] == 100]
    text = closed_loop_findings(ClosedLoopResult.from_json(rows))
    assert "(difference -47 points (1 seed, no interval))" in text


def test_the_speed_sweep_writes_the_layout_it_reads():
    typed = SpeedLimitResult.from_json(SPEED)
    assert json.dumps(typed.to_json()) == json.dumps(SPEED)
    assert typed.vs_delta["proportional"].shape == (3, 2)
    bad = {**SPEED, "vs_base_speed": {"proportional": [0.9]}}
    with pytest.raises(ValueError, match="the curve of 'proportional' must have shape \\(2,\\)"):
        SpeedLimitResult.from_json(bad)
    bad = {**SPEED, "vs_delta": {"proportional": [[0.7, 0.4], [0.9, 0.8]]}}
    with pytest.raises(ValueError, match="'proportional' must have shape \\(3, 2\\)"):
        SpeedLimitResult.from_json(bad)
    with pytest.raises(ValueError, match="speed limit: missing 'vs_delta'"):
        SpeedLimitResult.from_json({k: v for k, v in SPEED.items() if k != "vs_delta"})
    bad = {**SPEED, "vs_finger_period": {"proportional": ["fast", "slow"]}}
    with pytest.raises(ValueError, match="'vs_finger_period': 'proportional' must be a 1-D"):
        SpeedLimitResult.from_json(bad)


def test_a_row_from_a_run_keeps_its_metrics():
    from sfdqn.following import closed_loop_metrics

    metrics = closed_loop_metrics([30.0, 1.0, 30.0])
    r = ClosedLoopRow("random", "flat", 100, None, metrics, np.array([30.0, 1.0, 30.0]))
    again = ClosedLoopRow.from_json(json.loads(json.dumps(r.to_json())))
    assert again.metrics == metrics
    assert again.to_json() == r.to_json()


def test_speed_limit_findings_set_the_sweep_beside_the_table():
    from sfdqn.experiments.closed_loop import ClosedLoopResult
    from sfdqn.experiments.speed_limit import SpeedLimitResult, speed_limit_findings
    from sfdqn.following import ClosedLoopMetrics

    def row(surface, policy_seed, share):
        m = ClosedLoopMetrics(10, share, 1.0, 0, 0.0, 0, 30.0)
        return ClosedLoopRow("SFDQN (shallow)", surface, 100, policy_seed, m, np.zeros(3))

    # seed 0 on the sine surface: 0.2 and 0.4 (mean 0.3); every row: (0.2+0.4+0.8+0.6)/4 = 0.5
    loop = ClosedLoopResult(
        (row("sine", 0, 0.2), row("sine", 0, 0.4), row("flat", 0, 0.8), row("sine", 1, 0.6))
    )
    speed = SpeedLimitResult(
        base_speeds=np.array([0.1, 0.2]),
        finger_periods=np.array([40.0, 10.0]),
        vs_base_speed={"SFDQN (shallow)": np.array([0.25, 0.3]), "proportional": np.ones(2)},
        vs_finger_period={"SFDQN (shallow)": np.array([0.05, 0.07]),
                          "proportional": np.array([0.9, 0.6])},
        delta_factors=np.array([1.0]),
        vs_delta={"proportional": np.ones((1, 2))},
    )  # fmt: skip
    text = speed_limit_findings(speed, loop, 0.2, 0)
    assert "(training seed 0, final weights) on the sine surface" in text
    assert "(0.2 mm/action) it keeps 30 % of the steps in the band" in text
    assert "gives the same policy 30 % on the sine surface and its 2 seeds 50 % over" in text
    assert "it keeps 5 % to 7 % of the steps in band" in text
    assert "the proportional controller 60 % to 90 %." in text
    assert "proportional:" not in text  # references are not read as policies
    with pytest.raises(ValueError, match=r"base_speed 0.3 is not one of the sweep's speeds"):
        speed_limit_findings(speed, loop, 0.3, 0)
