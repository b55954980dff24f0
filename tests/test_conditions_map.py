"""The conditions map's readers, on hand-built sweep tables and map studies."""

import pytest

from hand_results import loop_result, real_map_result
from sfdqn.experiments.conditions_map import (
    factor_findings,
    map_closed_loop_findings,
    map_findings,
    map_real_findings,
)


def test_map_findings_by_hand():
    import pandas as pd

    summary = pd.DataFrame(
        {
            "point": [0, 1, 2],
            "env.arm.delta": [0.0003, 0.002, 0.2],
            "seeds": [3, 3, 1],
            "failed": [0, 0, 2],
            "final_precision": [0.50, 0.78, 0.20],
            "final_precision low": [0.45, 0.74, float("nan")],
            "final_precision high": [0.55, 0.82, float("nan")],
        }
    )
    text = map_findings(summary)
    assert "Highest final precision: 78 % [74 %, 82 %] at env.arm.delta = 0.002" in text
    assert "lowest 20 % (one seed) at env.arm.delta = 0.2 (3 cells, 1-3 seeds each)" in text
    summary2 = summary.assign(
        seeds=3, test_share_in_band=[0.51, 0.25, 0.05], final_precision_in=[0.07, 0.46, 0.9]
    )
    text2 = map_findings(summary2)
    assert "(3 cells, 3 seeds each)" in text2
    assert (
        "in the highest cell 25 % of D_test's states lie in the band (in the lowest 5 %)" in text2
    )
    assert "the in-band precision there is 46 % (90 %)" in text2
    assert "reaches the paper's ~80 %: env.arm.delta = 0.002." in text
    assert "2 runs failed" in text
    summary.loc[1, "final_precision high"] = 0.79
    assert (
        "reaches the paper's ~80 %: none (the highest upper end: 79.0 % at env.arm.delta = 0.002)."
        in map_findings(summary)
    )
    assert map_findings(summary.iloc[:0]) == "- The map has not run: no cell to read."


def test_factor_findings_by_hand():
    import pandas as pd

    nan = float("nan")
    summary = pd.DataFrame(
        {
            "point": list(range(6)),
            "env.arm.delta": [0.0003, 0.0003, 0.002, 0.002, 0.0003, 0.0003],
            "dqn.gamma": [0.9] * 6,
            "dqn.network.image_input": ["raw", "mask", "raw", "mask", "raw", "raw"],
            "env.arm.position_noise": [0.0, 0.0, 0.0, 0.0, 1e-4, 3e-4],
            "seeds": [3] * 6,
            "final_precision": [0.43, 0.72, 0.50, 0.55, 0.40, 0.30],
            "final_precision low": [0.41, 0.69, 0.45, 0.48, nan, 0.25],
            "final_precision high": [0.48, 0.73, 0.55, 0.60, nan, 0.35],
        }
    )
    text = factor_findings(summary, delta=0.0003, gamma=0.9)
    assert (
        "δ = 0.0003 rad: raw 43 % [41 %, 48 %]; mask 72 % [69 %, 73 %] (+29.0 points, "
        "intervals apart)" in text
    )
    assert (
        "δ = 0.002 rad: raw 50 % [45 %, 55 %]; mask 55 % [48 %, 60 %] (+5.0 points, "
        "intervals overlap)" in text
    )
    assert (
        "exact arm 43 % [41 %, 48 %]; 0.0001 rad 40 % (-3.0); 0.0003 rad 30 % [25 %, 35 %] "
        "(-13.0)" in text
    )
    old_map = summary.drop(columns=["dqn.network.image_input", "env.arm.position_noise"])
    assert "no crossed factors" in factor_findings(old_map)
    assert "has not run" in factor_findings(None)


def test_map_closed_loop_findings_by_hand():
    import pandas as pd

    def iv(e, lo, hi):
        return {"estimate": e, "low": lo, "high": hi}

    result = {
        "cells": [
            {
                "point": 0,
                "fields": {"env.arm.delta": 0.0003},
                "policy_seeds": [0, 1, 2],
                "pairs": 15,
                "sfdqn": iv(0.50, 0.40, 0.60),
                "proportional": iv(0.96, 0.94, 0.98),
                "difference": iv(-0.46, -0.56, -0.36),
            },
            {
                "point": 1,
                "fields": {"env.arm.delta": 0.002},
                "policy_seeds": [0, 1, 2],
                "pairs": 15,
                "sfdqn": iv(0.80, 0.70, 0.90),
                "proportional": iv(0.85, 0.80, 0.90),
                "difference": iv(-0.05, -0.12, 0.02),
            },
        ]
    }
    text = map_closed_loop_findings(loop_result(result["cells"]))
    assert (
        "Highest closed-loop share in band of SFDQN: 80 % [70 %, 90 %] at env.arm.delta = 0.002"
        in text
    )
    assert (
        "the paired difference -5 % [-12 %, 2 %] (15 surface-world pairs, 3 training seeds)" in text
    )
    assert "not measurably behind the proportional controller: env.arm.delta = 0.002 (of 2)" in text
    summary = pd.DataFrame({"point": [0, 1], "final_precision": [0.72, 0.60]})
    text = map_closed_loop_findings(loop_result(result["cells"]), summary)
    assert (
        "highest offline precision (env.arm.delta = 0.0003, final 72 %) keeps 50 % [40 %, 60 %]"
        in text
    )
    assert "-46.0 points against the proportional controller: a higher offline score" in text
    assert "has not run" in map_closed_loop_findings(None)


def test_map_real_findings_by_hand():
    def iv(e):
        return {"estimate": e, "low": e - 0.05, "high": e + 0.05}

    def cell(point, delta, real, sim):
        return {
            "point": point,
            "fields": {"env.arm.delta": delta},
            "real": {"balanced_precision": iv(real)},
            "simulated-real": {"balanced_precision": iv(sim)},
        }

    result = {"cells": [cell(0, 0.0003, 0.67, 0.81), cell(1, 0.001, 0.84, 0.86)]}
    text = map_real_findings(real_map_result(result["cells"]))
    assert "real presses: 84 % [79 %, 89 %] at env.arm.delta = 0.001" in text
    assert "simulated states of the same ContactRate 86 % [81 %, 91 %] (2 cells" in text
    assert "see the input section): env.arm.delta = 0.001." in text
    assert "Joints away" not in text  # an older result without the joints
    result = {"cells": [cell(0, 0.0003, 0.67, 0.81), cell(1, 0.001, 0.84, 0.95)]}
    assert "see the input section): no cell." in map_real_findings(real_map_result(result["cells"]))
    assert "have not run" in map_real_findings(None)
    # with each cell's sensitivity to its joints: the best cell's figures are named
    for c, keep in zip(result["cells"], (0.9, 0.6), strict=True):
        c["joints"] = [
            {
                "offset": 0.0,
                "agreement": iv(1.0),
                "balanced_precision": c["real"]["balanced_precision"],
            },
            {"offset": 0.05, "agreement": iv(keep), "balanced_precision": iv(0.7)},
        ]
    text = map_real_findings(real_map_result(result["cells"]))
    assert "env.arm.delta = 0.001 (0.05 rad: 60 % of the actions kept, class-balanced 70 %)" in text
    assert "env.arm.delta = 0.0003 (" not in text  # neither best nor at the goal
    assert "Most actions survive even the largest offset." in text  # 60 % kept
    result["cells"][1]["joints"][1]["agreement"] = iv(0.4)
    assert "they lean on the joints" in map_real_findings(real_map_result(result["cells"]))


def test_factor_findings_on_the_reduced_map():
    import pandas as pd

    nan = float("nan")
    reduced = pd.DataFrame(
        {
            "point": [0, 1, 2],
            "env.arm.delta": [0.0003, 0.001, 0.0003],
            "dqn.network.image_input": ["raw", "raw", "mask"],
            "seeds": [1, 1, 1],
            "final_precision": [0.41, 0.78, 0.72],
            "final_precision low": [nan] * 3,
            "final_precision high": [nan] * 3,
        }
    )
    text = factor_findings(reduced, delta=0.0003, gamma=0.9)
    assert "δ = 0.0003 rad: raw 41 %; mask 72 % (+31.0 points, one seed: no interval)" in text
    assert "position noise" not in text


def test_map_results_read_and_write_their_json():
    from sfdqn.experiments.map_results import MapClosedLoopResult, MapRealResult

    def iv(e):
        return {"estimate": e, "low": e - 0.05, "high": e + 0.05}

    loop = loop_result(
        [
            {
                "point": 3,
                "fields": {"env.arm.delta": 0.001, "dqn.network.image_input": "mask"},
                "sfdqn": iv(0.5),
                "proportional": iv(0.9),
                "difference": iv(-0.4),
            }
        ]
    )
    d = loop.to_json()
    assert MapClosedLoopResult.from_json(d) == loop
    assert d["cells"][0]["cell"] == 3
    assert loop.cells[0].difference.estimate == -0.4
    d["cells"][0]["pairs"] = 1.5
    with pytest.raises(ValueError, match=r"map_closed_loop.cells\[0\].pairs"):
        MapClosedLoopResult.from_json(d)
    real = real_map_result([{"point": 1, "fields": {"env.arm.delta": 0.001}}])
    d = real.to_json()
    assert MapRealResult.from_json(d) == real
    assert "joints" not in d["cells"][0]
    assert real.cell(1).balanced("real").estimate == 0.5
    assert real.cell(2) is None
    del d["cells"][0]["semi-real"]
    with pytest.raises(ValueError, match=r"map_real_frames.cells\[0\].semi-real is missing"):
        MapRealResult.from_json(d)
    with pytest.raises(TypeError, match="MapRealResult"):
        map_real_findings(real.to_json())


def test_the_sweeps_that_have_not_run_say_so(tmp_path):
    from pathlib import Path

    from sfdqn.experiments.conditions_map import load_map, load_summary

    sweeps = Path(__file__).resolve().parents[1] / "sweeps"
    learners = load_summary(sweeps / "learner-readings.toml", tmp_path)
    assert learners.summary is None
    assert learners.note.startswith("The sweep learner-readings has not run on this machine: ")
    conditions = load_map(sweeps, tmp_path)
    assert conditions.summary is None
    assert conditions.spec.name == "conditions-map"
    assert conditions.note.startswith("The full map has not run on this machine: ")
    assert conditions.note.endswith("Nor has the reduced map.")
    assert conditions.full is False


def test_one_factor_cells_and_the_map_table():
    import pandas as pd

    from sfdqn.experiments.conditions_map import map_table, one_factor_cells

    summary = pd.DataFrame(
        {
            "env.arm.delta": [0.0003, 0.001, 0.0003, 0.0003, 0.0003],
            "dqn.gamma": [0.9, 0.9, 0.5, 0.9, 0.9],
            "dqn.network.image_input": ["raw", "raw", "raw", "mask", "raw"],
            "env.arm.position_noise": [0.0, 0.0, 0.0, 0.0, 1e-4],
        }
        | {c: [0.5] * 5 for c in ("seeds", "final_precision", "final_precision low")}
        | {c: [0.5] * 5 for c in ("final_precision high", "final_true_precision")}
        | {c: [0.5] * 5 for c in ("best_precision", "test_share_in_band", "final_precision_in")}
    )
    by_delta, by_gamma = one_factor_cells(summary, delta=0.0003, gamma=0.9)
    assert by_delta.index.tolist() == [0, 1]  # raw, exact arm, gamma 0.9
    assert by_gamma.index.tolist() == [0, 2]  # raw, exact arm, delta 0.0003
    assert one_factor_cells(summary.drop(columns=["dqn.gamma"]), 0.0003, 0.9) is None

    from types import SimpleNamespace

    spec = SimpleNamespace(varying=["env.arm.delta", "dqn.gamma", "not in the table"])
    table = map_table(summary, spec)
    assert table.index.names == ["env.arm.delta", "dqn.gamma"]
    assert list(table.columns)[-2:] == ["D_test in band", "final precision in band"]
    assert "final_precision low" in table.columns
    one_seed = summary.assign(**{"final_precision low": float("nan")})
    one_seed["final_precision high"] = float("nan")  # the reduced map: no cell has an interval
    shown = map_table(one_seed, spec)
    assert "final_precision low" not in shown.columns
    assert "final_precision high" not in shown.columns
    assert not shown.isna().any().any()


def test_map_loop_table_by_hand():
    from sfdqn.experiments.conditions_map import map_loop_table

    def iv(e):
        return {"estimate": e, "low": e - 0.05, "high": e + 0.05}

    loop = loop_result(
        [
            {
                "point": p,
                "fields": {"env.arm.delta": d},
                "sfdqn": iv(0.5),
                "proportional": iv(0.9),
                "difference": iv(-0.4),
            }
            for p, d in ((0, 0.0003), (1, 0.001))
        ]
    )
    joints = [{"offset": 0.05, "agreement": iv(0.8), "balanced_precision": iv(0.6)}]
    real = real_map_result([{"point": 1, "fields": {"env.arm.delta": 0.001}, "joints": joints}])
    rows = map_loop_table(loop, real)
    assert rows[0]["SFDQN − proportional"] == "-0.40 [-0.45, -0.35]"
    assert rows[0]["real presses: class-balanced"] == "–"
    assert rows[1]["real presses: class-balanced"] == "0.50 [0.40, 0.60]"
    assert rows[1]["real, joints ±0.05 rad: actions kept"] == "0.80"
    assert rows[1]["env.arm.delta"] == 0.001
    assert map_loop_table(loop, None)[1]["simulated, same ContactRate"] == "–"


def test_one_factor_takeaway_names_the_ends_and_the_highest_cell():
    import pandas as pd

    from sfdqn.experiments.conditions_map import one_factor_takeaway

    cells = pd.DataFrame(
        {
            "env.arm.delta": [0.001, 0.0003, 0.2],
            "final_precision": [0.79, 0.49, 0.56],
            "final_precision low": [0.78, 0.47, 0.5],
            "final_precision high": [0.81, 0.51, 0.6],
        }
    )
    text = one_factor_takeaway(cells, "env.arm.delta")
    assert "from 49 % at 0.0003 to 56 % at 0.2" in text
    assert "79 % [78 %, 81 %] at 0.001, its interval reaches the paper's ~80 %" in text
    lower = cells.assign(**{"final_precision high": [0.79, 0.51, 0.6]})
    assert "stays below" in one_factor_takeaway(lower, "env.arm.delta")
    one_seed = cells.assign(**{"final_precision low": float("nan")})
    assert "79 % at 0.001, stays below" in one_factor_takeaway(one_seed, "env.arm.delta")
    assert "no cell" in one_factor_takeaway(cells.iloc[:0], "env.arm.delta")
