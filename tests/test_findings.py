"""The chapters' "what this shows", computed from a hand-built results dict."""

import numpy as np

from sfdqn.claims import claims_table
from sfdqn.experiments import findings


def results(final_shallow=0.5, rising=False):
    k = 40
    steps = list(range(100, 100 * k + 1, 100))
    base = np.full(k, final_shallow)
    if rising:
        base = base - np.linspace(0.2, 0.0, k)
    seeds = [base + d for d in (-0.02, 0.0, 0.02)]
    curves = {
        "eval_steps": steps,
        "seeds": [0, 1, 2],
        "precision": [s.tolist() for s in seeds],
        "true_precision": [(s + 0.2).tolist() for s in seeds],
        "val_precision": [s.tolist() for s in seeds],
        "class_precision": [np.tile([0.2, 0.8, 0.1], (k, 1)).tolist() for _ in seeds],
        "best_step": [1000, 1000, 1000],
        "best_precision": [0.6, 0.62, 0.64],
        "best_true_precision": [0.8, 0.8, 0.8],
        "seconds": [1.0, 1.0, 1.0],
    }
    loop = []
    for surface in ("flat", "plank"):
        for world in (100, 101, 102):
            for name, share in (("random", 0.1), ("behaviour policy", 0.5), ("proportional", 0.96)):
                loop.append(
                    {
                        "controller": name,
                        "surface": surface,
                        "seed": world,
                        "policy_seed": None,
                        "share_in_band": share,
                        "contact_losses": 1.0,
                    }
                )
            for ps in (0, 1):
                loop.append(
                    {
                        "controller": "SFDQN (shallow)",
                        "surface": surface,
                        "seed": world,
                        "policy_seed": ps,
                        "share_in_band": 0.5 + 0.01 * (world - 101),
                        "contact_losses": 1.0,
                    }
                )
    return {
        "references": {
            "random": 0.33,
            "behaviour": 0.41,
            "constant": 0.51,
            "random_true": 0.59,
            "behaviour_true": 0.7,
            "constant_true": 0.73,
            "oracle": 1.0,
            "oracle_paper": 1.0,
        },
        "test_class_shares": [0.2, 0.5, 0.3],
        "dataset": {
            "num_units": 12000,
            "num_episodes": 40,
            "action_counts": [100] * 9,
            "max_contact_rate": 120.0,
            "states_above_300": 0,
            "share_reward": 0.45,
            "train_units": 9600,
            "test_units": 2400,
            "val_units": 960,
        },
        "learning_curves": {"shallow": curves},
        "closed_loop": loop,
        "speed_limit": {"vs_base_speed": {"SFDQN (shallow)": [0.5, 0.2]}},
    }


def test_bottom_line_counts_the_verdicts():
    r = results()
    table = claims_table(r)
    text = findings.bottom_line(r, table)
    testable = [
        t["verdict"]
        for t in table
        if not t["claim"].startswith("reading") and t["verdict"] != "not testable in simulation"
    ]
    assert f"Of the {len(testable)} rows" in text
    assert f"{sum(v == 'reproduced' for v in testable)} " in text
    assert "is not: the 2-conv model ends at 50 %" in text
    assert "a proportional controller 96 %" in text


def test_deviation_text():
    r = results()
    r["ablations"] = {
        "delta 0.2 rad (paper)": {
            "share_in_band": 0.05,
            "share_no_contact": 0.64,
            "unsafe": 636,
            "seeds": [0, 1, 2],
            "best_precision_mean": 0.81,
            "final_precision_mean": 0.22,
            "final_true_precision_mean": 0.3,
        }
    }
    text = findings.deviation_findings(r)
    assert "best (chosen on D_val) 81 %, final 22 %" in text
    assert "on degenerate data (64 % of units without contact, 636 unsafe contacts)" in text


def _tabular_results(fitted: float, seeds_final: list[float]) -> dict:
    row = {"bin_width": 2.0, "true_precision": 0.98, "class_precision": [1.0, 0.67, 0.96]}
    return {
        "learning_curves": {"shallow": {"precision": [[x] * 10 for x in seeds_final]}},
        "tabular": {
            "gamma": 0.9,
            "rows": [
                {**row, "learner": "fitted Q iteration (the units)", "precision": fitted},
                {**row, "learner": "Q iteration on the probes (every action)", "precision": 0.83},
                {
                    **row,
                    "learner": "fitted Q iteration (the units)",
                    "bin_width": 4.0,
                    "precision": 0.1,
                },
            ],
        },
    }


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
    text = findings.map_findings(summary)
    assert "Highest final precision: 78 % [74 %, 82 %] at env.arm.delta = 0.002" in text
    assert "lowest 20 % (one seed) at env.arm.delta = 0.2 (3 cells, 1-3 seeds each)" in text
    summary2 = summary.assign(
        seeds=3, test_share_in_band=[0.51, 0.25, 0.05], final_precision_in=[0.07, 0.46, 0.9]
    )
    text2 = findings.map_findings(summary2)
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
        in findings.map_findings(summary)
    )
    assert findings.map_findings(summary.iloc[:0]) == "- The map has not run: no cell to read."


def test_bottom_line_names_the_table_when_it_ran():
    r = _tabular_results(0.82, [0.48, 0.50, 0.52])
    r["references"] = {"constant": 0.51, "random": 1 / 3}
    text = findings.bottom_line(r, [])
    assert "A table of Q over ContactRate bins" in text
    assert "ends at 82 % (chapter 8): what the data and the objective allow" in text
    low = _tabular_results(0.50, [0.48, 0.50, 0.52])
    low["references"] = r["references"]
    assert "no more than the networks reach" in findings.bottom_line(low, [])
    del r["tabular"]
    assert "ContactRate bins" not in findings.bottom_line(r, [])


def _ceiling(p_in_expected=0.5, in_states=10, share=0.43):
    cls = {"below": 1.0, "in": p_in_expected, "above": 1.0}
    return {
        "config": {"gamma": 0.9, "horizon": 59, "rollouts": 2, "eps": 1.0},
        "truncation_bound": 0.1997,
        "num_states": in_states + 6,
        "subset_class_counts": {"below": 3, "in": in_states, "above": 3},
        "eq2_greedy": {
            "paper": {
                "expected": {"precision": 0.75, "class_precision": cls},
                "best": {"precision": 1.0, "class_precision": cls},
                "worst": {"precision": 0.55, "class_precision": cls},
            }
        },
        "strict_set_size": {"class_precision": {"below": 3.0, "in": 6.0, "above": 3.0}},
        "in_band_gaps": {"values": [0.0] * in_states, "share_within_eps": 1.0, "median": 0.0},
        "share_for_target": {
            "target": 0.8,
            "test_in_band_share": 0.51,
            "solves": {"expected": {"share": share, "note": ""}},
        },
    }


def test_ceiling_reading_by_hand():
    text = findings.ceiling_findings(_ceiling(), results())
    assert "16 exact D_test states (3 below, 10 in, 3 above the band" in text
    assert "scores 75 % on the paper's metric (best tie-breaking 100 %, worst 55 %)" in text
    assert "100 % below the band, 100 % above it, 50 % in it" in text
    assert "(6.0 actions tie on average)" in text
    assert "reaches 80 % only if at most 43 % of the test states are in the band" in text
    assert "D_test has 51 %" in text
    assert "is above this ceiling" in text or "below this ceiling" in text
    assert "coarse estimate" in text
    many = findings.ceiling_findings(_ceiling(in_states=40, share=None), results())
    assert "coarse estimate" not in many
    assert "only if at most" not in many
    assert findings.ceiling_findings(None) == ""
    line = findings.deviation_findings({"ceiling": _ceiling()})
    assert "scores 75 % on the paper's metric with ties broken at random, 50 % in the band" in line


def _real(balanced=0.4):
    def v(x, lo=None, hi=None):
        return {"estimate": x, "low": lo, "high": hi}

    def row(s, p, b, below, inside, above):
        return {
            "model": "shallow",
            "weights": "final",
            "set": s,
            "seeds": 3,
            "precision": v(p, p - 0.01, p + 0.01),
            "balanced_precision": v(b),
            "precision_below": v(below),
            "precision_in": v(inside),
            "precision_above": v(above),
        }

    ref = {
        "random": {"precision": 1 / 3, "balanced_precision": 1 / 3},
        "best-constant": {"precision": 40 / 48, "balanced_precision": 1 / 3},
        "best_constant_action": 4,
    }
    return {
        "summary": [
            row("real", 0.07, balanced, 1.0, 0.01, 0.06),
            row("semi-real", 0.5, 0.39, 1.0, 0.01, 0.16),
            row("simulated", 0.85, 0.68, 0.99, 0.1, 0.95),
            row("simulated-real", 0.23, 0.58, 1.0, 0.12, 0.62),
        ],
        "references": {"real": ref},
        "class_counts": {"real": [3, 40, 5]},
        "real_rates": [16.2, 42.4],
        "joint_offsets": {"shallow/final": {"0.01": 0.9, "0.2": 0.25}},
        "joint_spread": [0.011, 0.009],
    }


def test_real_frame_reading_by_hand():
    text = findings.real_frame_findings(_real())
    assert "48 presses, 3 below, 40 in and 5 above the band (ContactRate 16-42)" in text
    assert "a random policy scores 33 %" in text
    assert "the best constant action (action 4) 83 %" in text
    assert "2-conv, final weights (3 seeds): on the real presses precision 7 % [6 %, 8 %]" in text
    assert "on simulated states of the same ContactRate 23 % [22 %, 24 %]" in text
    assert "Above the band, semi-real 16 % against simulated 95 %" in text
    assert "none reaches the 0.8 class-balanced precision" in text
    assert "changes the action on 10 % at 0.01 rad, 75 % at 0.2 rad of the real presses" in text
    assert "(the training spread of those joints is 0.011 and 0.009 rad)" in text
    assert "at least one reaches" in findings.real_frame_findings(_real(balanced=0.85))
    assert findings.real_frame_findings(None) == ""


def test_gap_answer_by_hand():
    import pandas as pd

    res = results()
    res["ceiling"] = _ceiling()
    res["test_class_shares"] = [0.2, 0.5, 0.3]
    res["tabular"] = {
        "rows": [{"learner": "fitted Q iteration", "bin_width": 2.0, "precision": 0.82}]
    }
    text = findings.gap_answer(res)
    assert "scores 75 % on the paper's metric when it breaks its ties at random and 100 %" in text
    assert "Eq. 2 alone does not lead to the paper's ~80 %" in text
    assert "a table over ContactRate reaches 82 %" in text
    assert "the network loses" in text
    assert "The conditions map has not run here" in text
    summary = pd.DataFrame(
        {
            "env.arm.delta": [0.0003, 0.001],
            "dqn.gamma": [0.9, 0.9],
            "final_precision": [0.5, 0.789],
            "final_precision low": [0.48, 0.774],
            "final_precision high": [0.52, 0.797],
            "test_share_in_band": [0.5, 0.25],
        }
    )
    text = findings.gap_answer(res, summary)
    assert "78.9 % [77.4 %, 79.7 %] (delta = 0.001 rad, gamma = 0.9)" in text
    assert "no cell's interval reaches the paper's ~80 %; the best cell holds fewer" in text
    summary.loc[1, "final_precision high"] = 0.81
    assert "its interval reaches the paper's ~80 %" in findings.gap_answer(res, summary)
    res["ceiling"]["eq2_greedy"]["paper"]["expected"]["precision"] = 0.85
    assert "Eq. 2 allows the paper's ~80 %" in findings.gap_answer(res)


def test_bottom_line_reads_the_input_study_when_it_has_run():
    r = _tabular_results(0.82, [0.48, 0.50, 0.52])
    r["references"] = {"constant": 0.51, "random": 1 / 3}

    def iv(x):
        return {"estimate": x, "low": x - 0.01, "high": x + 0.01, "n": 3}

    def kind(final, best, real):
        return {
            "sim": {"final": {"precision": iv(final)}, "best": {"precision": iv(best)}},
            "real": {"final": {"balanced_precision": iv(real)}},
        }

    study = {
        "kinds": ["raw", "mask"],
        "seeds": [0, 1, 2],
        "summary": {"raw": kind(0.43, 0.52, 0.33), "mask": kind(0.72, 0.83, 0.67)},
    }
    text = findings.bottom_line(r, [], study)
    assert "from 43 % to 72 % final and 83 % with the weights chosen on D_val" in text
    assert "67 % class-balanced on the real presses (3 seeds, chapter 8)" in text
    assert "thresholded mask" not in findings.bottom_line(r, [])
    assert "thresholded mask" not in findings.bottom_line(r, [], {**study, "kinds": ["raw"]})

    def run(real, sim):
        scores = {
            "balanced_precision": real,
            "sets": {"simulated-real": {"balanced_precision": sim}},
        }
        return {"real": {"final": scores}}

    longer = {"kinds": ["disc"], "runs": {"disc": [run(0.9, 0.9)] * 3 + [run(0.7, 0.7)] * 2}}
    text = findings.bottom_line(r, [], study, longer)
    assert "the default input (the mask's area drawn as a disc) scores 0.82 [" in text
    assert "over 5 seeds, 0.82 on simulated states of the same ContactRate" in text
    assert "the goal of at least 0.8 is met on average, its interval reaching below it" in text
    few = {"kinds": ["disc"], "runs": {"disc": [run(0.9, 0.9)] * 3}}
    assert "is not judged (too few seeds)" in findings.bottom_line(r, [], study, few)
    other = {"kinds": ["mask"], "runs": {"mask": [run(0.9, 0.9)] * 5}}
    assert "For a real sensor" not in findings.bottom_line(r, [], study, other)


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
    text = findings.factor_findings(summary, delta=0.0003, gamma=0.9)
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
    assert "no crossed factors" in findings.factor_findings(old_map)
    assert "has not run" in findings.factor_findings(None)


def _study(real_balanced: float, sim: float) -> dict:
    iv = {
        "estimate": real_balanced,
        "low": real_balanced - 0.05,
        "high": real_balanced + 0.05,
        "n": 3,
    }
    s = {"estimate": sim, "low": sim - 0.02, "high": sim + 0.02, "n": 3}
    summary = {
        "sim": {"final": {"precision": s, "true_precision": s}, "best": {"precision": s}},
        "real": {"final": {"precision": iv, "balanced_precision": iv}},
    }
    return {"kinds": ["mask"], "seeds": [0, 1, 2], "summary": {"mask": summary}}


def test_sensor_findings_by_hand():
    text = findings.sensor_findings(_study(0.67, 0.72), _study(0.84, 0.70))
    assert (
        "mask: simulation 72 % → 70 %, real (class-balanced) 67 % → 84 % [79 %, 89 %] "
        "(+17.0 points)" in text
    )
    assert "84 %, at or above the goal's 80 % (3 seeds: a reading, not the goal's verdict" in text
    short = findings.sensor_findings(_study(0.67, 0.72), _study(0.70, 0.70))
    assert "10 points short of the goal's 80 %" in short
    assert "has not run" in findings.sensor_findings(_study(0.67, 0.72), None)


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
    text = findings.map_closed_loop_findings(result)
    assert (
        "Highest closed-loop share in band of SFDQN: 80 % [70 %, 90 %] at env.arm.delta = 0.002"
        in text
    )
    assert (
        "the paired difference -5 % [-12 %, 2 %] (15 surface-world pairs, 3 training seeds)" in text
    )
    assert "not measurably behind the proportional controller: env.arm.delta = 0.002 (of 2)" in text
    summary = pd.DataFrame({"point": [0, 1], "final_precision": [0.72, 0.60]})
    text = findings.map_closed_loop_findings(result, summary)
    assert (
        "highest offline precision (env.arm.delta = 0.0003, final 72 %) keeps 50 % [40 %, 60 %]"
        in text
    )
    assert "-46.0 points against the proportional controller: a higher offline score" in text
    assert "has not run" in findings.map_closed_loop_findings(None)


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
    text = findings.map_real_findings(result)
    assert "real presses: 84 % [79 %, 89 %] at env.arm.delta = 0.001" in text
    assert "simulated states of the same ContactRate 86 % [81 %, 91 %] (2 cells" in text
    assert "see the input section): env.arm.delta = 0.001." in text
    assert "Joints away" not in text  # an older result without the joints
    result = {"cells": [cell(0, 0.0003, 0.67, 0.81), cell(1, 0.001, 0.84, 0.95)]}
    assert "see the input section): no cell." in findings.map_real_findings(result)
    assert "have not run" in findings.map_real_findings(None)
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
    text = findings.map_real_findings(result)
    assert "env.arm.delta = 0.001 (0.05 rad: 60 % of the actions kept, class-balanced 70 %)" in text
    assert "env.arm.delta = 0.0003 (" not in text  # neither best nor at the goal
    assert "Most actions survive even the largest offset." in text  # 60 % kept
    result["cells"][1]["joints"][1]["agreement"] = iv(0.4)
    assert "they lean on the joints" in findings.map_real_findings(result)


def test_contact_location_findings_by_hand():
    real = np.array([[30.0, 10.0], [15.0, 30.0], [20.0, 25.0]])
    sim = np.array([[10.0, 22.0], [24.0, 37.0]])
    text = findings.contact_location_findings(real, sim)
    assert "the 3 real presses at rows 15-30, columns 10-30" in text
    assert "the 2 simulated states near the band at rows 10-24, columns 22-37" in text
    assert "1 of the 3 real presses lie outside the simulated range" in text
    assert "No contact" in findings.contact_location_findings(real[:0], sim)


def test_gap_answer_control_line_by_hand():
    def iv(e):
        return {"estimate": e, "low": e - 0.05, "high": e + 0.05}

    def cell(kind, share, delta=0.0003):
        return {
            "fields": {
                "env.arm.delta": delta,
                "dqn.gamma": 0.9,
                "dqn.network.image_input": kind,
                "env.arm.position_noise": 0.0,
            },
            "sfdqn": iv(share),
            "proportional": iv(0.97),
            "difference": iv(share - 0.97),
        }

    loop = {"cells": [cell("raw", 0.41), cell("mask", 0.91), cell("raw", 0.5, delta=0.002)]}
    text = findings.gap_answer({}, None, None, loop)
    assert "**Control.** In closed loop at delta = 0.0003 rad" in text
    assert "raw 41 % [36 %, 46 %]; mask 91 % [86 %, 96 %]; the proportional controller 97 %" in text
    assert "comes 6 points below it, 50 points above the raw frame's network" in text
    loop = {"cells": [cell("raw", 0.41), cell("mask", 0.43)]}
    assert "the input decides" not in findings.gap_answer({}, None, None, loop)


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
    text = findings.factor_findings(reduced, delta=0.0003, gamma=0.9)
    assert "δ = 0.0003 rad: raw 41 %; mask 72 % (+31.0 points, one seed: no interval)" in text
    assert "position noise" not in text


def test_gap_answer_reads_the_reduced_map():
    import pandas as pd

    nan = float("nan")
    reduced = pd.DataFrame(
        {
            "point": [0, 1, 2],
            "env.arm.delta": [0.0003, 0.001, 0.0003],
            "dqn.network.image_input": ["raw", "raw", "mask"],
            "seeds": [1, 1, 1],
            "failed": [0, 0, 0],
            "final_precision": [0.41, 0.78, 0.72],
            "final_precision low": [nan] * 3,
            "final_precision high": [nan] * 3,
            "test_share_in_band": [0.5, 0.3, 0.5],
        }
    )
    text = findings.gap_answer({"test_class_shares": [0.2, 0.5, 0.3]}, reduced)
    assert "**Data.** Across the map shown above the highest final precision is 78.0 %" in text
    assert "(delta = 0.001 rad)" in text


def test_gap_answer_data_line_above_the_paper():
    import pandas as pd

    summary = pd.DataFrame(
        {
            "point": [0, 1],
            "env.arm.delta": [0.0003, 0.001],
            "dqn.gamma": [0.9, 0.9],
            "dqn.network.image_input": ["raw", "mask"],
            "seeds": [3, 3],
            "failed": [0, 0],
            "final_precision": [0.48, 0.958],
            "final_precision low": [0.44, 0.95],
            "final_precision high": [0.52, 0.97],
            "test_share_in_band": [0.5, 0.25],
        }
    )
    text = findings.gap_answer({"test_class_shares": [0.2, 0.5, 0.3]}, summary)
    assert "(delta = 0.001 rad, gamma = 0.9, input mask)" in text
    assert "its interval lies above the paper's ~80 %." in text


def test_deviation_text_reads_the_tabular_study():
    row = {
        "bin_width": 2.0,
        "sweeps": 3,
        "true_precision": 0.98,
        "class_precision": [1, 0.67, 0.96],
    }
    row["action_counts"] = [0] * 9
    r = results()
    r["tabular"] = {
        "gamma": 0.9,
        "rows": [
            {**row, "learner": "fitted Q iteration (the units)", "precision": 0.82},
            {**row, "learner": "Q iteration on the probes (every action)", "precision": 0.83},
        ],
    }
    text = findings.deviation_findings(r)
    assert "ends at 82 % paper precision (true 98 %)" in text
    assert "the gap lies with the network" in text
    assert findings._tabular_lines({"learning_curves": {}}) == []
