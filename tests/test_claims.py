"""The claim rules on hand-built results."""

from dataclasses import replace

import numpy as np
import pytest

from hand_results import typed
from sfdqn.claims import VERDICTS, ClaimRules, claims_table, peak_step, seed_stability, stability


def table_of(results, *args, **kwargs):
    """:func:`claims_table` of hand-built results, completed by :func:`hand_results.typed`."""
    return claims_table(typed(results), *args, **kwargs)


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
    rows = {r["claim"]: r["verdict"] for r in table_of(_results(0.81, 0.6, 5000))}
    assert rows["shallow model: share of proper actions"] == "reproduced"
    assert rows["deep model: share of proper actions"] == "differs"
    assert rows["shallow model: peak after about 5,000 steps"] == "reproduced"
    assert rows["shallow model: share of the theoretical maximum"] == "reproduced"
    assert rows["the behaviour policy gives an even action distribution"] == "reproduced"
    assert rows["no dataset state above ContactRate 300"] == "reproduced"
    assert rows["runs on a KUKA youBot with a real GelSight"] == "not testable in simulation"
    late = {r["claim"]: r["verdict"] for r in table_of(_results(0.8, 0.8, 10000))}
    assert late["deep model: peak after about 5,000 steps"] == "differs"


# --- intervals, metrics and readings on hand-built results ------------------------------------

STEPS = (np.arange(1, 21) * 500).tolist()


def _flat_curves(finals, peak_at=5_000):
    """One curve per seed: half its final level before ``peak_at``, its final level after."""
    steps = np.asarray(STEPS)
    return [np.where(steps >= peak_at, f, f / 2).tolist() for f in finals]


def _by_claim(results, **kw):
    return {r["claim"]: r for r in table_of(results, **kw)}


def test_rows_have_the_columns_and_verdicts():
    for row in table_of(_results(0.81, 0.6, 5000)):
        assert list(row) == ["claim", "paper", "metric", "companion", "verdict"]
        assert row["verdict"] in VERDICTS


def test_precision_interval_over_seeds():
    # finals 0.6, 0.6, 0.6, 1.0: mean 0.7; resample means 0 ... : [0.6, 0.9] (see test_metrics)
    results = {
        "learning_curves": {
            "shallow": {"eval_steps": STEPS, "precision": _flat_curves([0.6, 0.6, 0.6, 1.0])}
        }
    }
    row = _by_claim(results)["shallow model: share of proper actions"]
    assert row["companion"].startswith("70.0 % [60.0 %, 90.0 %] (final, 4 seeds)")
    # the point estimate is 0.05 away from the band 0.75-0.85, the interval overlaps it
    assert row["verdict"] == "reproduced"
    assert row["metric"].startswith("paper precision on D_test")
    # all seeds at 0.6: the interval [0.6, 0.6] excludes the band
    results["learning_curves"]["shallow"]["precision"] = _flat_curves([0.6] * 3)
    row = _by_claim(results)["shallow model: share of proper actions"]
    assert row["companion"].startswith("60.0 % [60.0 %, 60.0 %] (final, 3 seeds)")
    assert row["verdict"] == "differs"


def test_one_seed_is_judged_on_the_value_and_says_so():
    results = {
        "learning_curves": {"deep": {"eval_steps": STEPS, "precision": _flat_curves([0.78])}}
    }
    row = _by_claim(results)["deep model: share of proper actions"]
    assert row["companion"].startswith(
        "78.0 % (1 seed, no interval) (final, 1 seed: judged on the value)"
    )
    assert row["verdict"] == "reproduced"


def test_unfinished_seeds_are_left_out_and_counted():
    curves = _flat_curves([0.8, 0.8, 0.7])
    curves[2] = [np.nan] * len(STEPS)
    results = {"learning_curves": {"deep": {"eval_steps": STEPS, "precision": curves}}}
    row = _by_claim(results)["deep model: share of proper actions"]
    assert "(final, 2 of 3 seeds finished)" in row["companion"]
    assert row["companion"].startswith("80.0 % [80.0 %, 80.0 %]")


def test_final_is_the_mean_of_the_last_evaluations_of_each_seed():
    # the last 10 of 20 evaluations are 0.9, the first 10 are 0.1: final 0.9 with n = 10,
    # 0.5 with n = 20
    curve = [0.1] * 10 + [0.9] * 10
    results = {"learning_curves": {"deep": {"eval_steps": STEPS, "precision": [curve, curve]}}}
    row = _by_claim(results)["deep model: share of proper actions"]
    assert row["companion"].startswith("90.0 % [90.0 %, 90.0 %]")
    row = _by_claim(results, rules=replace(ClaimRules(), final_evaluations=20))[
        "deep model: share of proper actions"
    ]
    assert row["companion"].startswith("50.0 % [50.0 %, 50.0 %]")


def test_theoretical_maximum_reads_the_paper_precision_over_the_paper_ceiling():
    c = {
        "eval_steps": STEPS,
        "precision": _flat_curves([0.45] * 3),
        "true_precision": _flat_curves([0.7] * 3),
    }
    results = {"learning_curves": {"shallow": c}, "references": {"oracle": 0.8}}
    rows = _by_claim(results)
    # no "oracle_paper": the ceiling of the paper's metric is 1.0
    main = rows["shallow model: share of the theoretical maximum"]
    assert main["companion"].startswith(
        "45.0 % [45.0 %, 45.0 %] (final paper precision over its ceiling 100.0 %"
    )
    assert main["verdict"] == "differs"
    assert main["metric"].startswith("final paper precision")
    # the true-precision reading is its own, labelled row: 0.7 / 0.8 = 87.5 %
    reading = rows["reading: shallow model: share of the theoretical maximum, true precision"]
    assert reading["companion"].startswith("87.5 % [87.5 %, 87.5 %] (final true precision 70.0 %")
    assert reading["verdict"] == "reproduced"
    results["references"] |= {"random_true": 0.6, "constant_true": 0.75}  # the floors beside it
    reading = _by_claim(results)[
        "reading: shallow model: share of the theoretical maximum, true precision"
    ]
    assert reading["companion"].endswith(
        "; on the true metric a random policy 60.0 %, the best constant action 75.0 %"
    )
    results["references"]["oracle_paper"] = 0.5
    main = _by_claim(results)["shallow model: share of the theoretical maximum"]
    assert main["companion"].startswith("90.0 % [90.0 %, 90.0 %]")
    assert main["verdict"] == "reproduced"


def test_more_than_80_percent_is_judged_on_the_upper_end():
    # finals 0.6, 0.6, 0.6, 1.0: estimate 0.7, interval [0.6, 0.9] reaches above 0.8
    results = {
        "learning_curves": {
            "deep": {"eval_steps": STEPS, "precision": _flat_curves([0.6, 0.6, 0.6, 1.0])}
        }
    }
    assert (
        _by_claim(results)["deep model: share of the theoretical maximum"]["verdict"]
        == "reproduced"
    )
    results["learning_curves"]["deep"]["precision"] = _flat_curves([0.6, 0.6, 0.6, 0.7])
    assert (
        _by_claim(results)["deep model: share of the theoretical maximum"]["verdict"] == "differs"
    )


def test_peak_interval():
    # two seeds peak at 5,000, two at 10,000: the mean curve first gets within 0.02 of its
    # maximum at 10,000; the resamples put it at 5,000 (all early seeds) or 10,000
    steps = np.asarray(STEPS)
    early = np.where(steps >= 5_000, 0.8, 0.4)
    late = np.where(steps >= 10_000, 0.8, 0.4)
    results = {
        "learning_curves": {"deep": {"eval_steps": STEPS, "precision": [early, early, late, late]}}
    }
    row = _by_claim(results)["deep model: peak after about 5,000 steps"]
    assert row["companion"] == "10,000 [5,000, 10,000] steps (mean curve, 4 seeds)"
    assert row["verdict"] == "reproduced"  # the interval overlaps [2,500, 7,500]
    results["learning_curves"]["deep"]["precision"] = [late, late, late]
    row = _by_claim(results)["deep model: peak after about 5,000 steps"]
    assert row["companion"] == "10,000 [10,000, 10,000] steps (mean curve, 3 seeds)"
    assert row["verdict"] == "differs"


def test_seed_stability_hand_computed():
    steps = np.array([1, 2, 3, 4])
    curves = np.array([[0.0, 0.0, 0.4, 0.6], [0.0, 0.0, 0.5, np.nan], [0.0, 0.0, np.nan, np.nan]])
    out = seed_stability(steps, curves, after=2)
    np.testing.assert_allclose(out[:2], [0.1, 0.0])
    assert np.isnan(out[2])


def test_stability_needs_the_difference_interval_above_0():
    steps = np.asarray(STEPS)
    flat = np.full(len(steps), 0.8)
    wobbly = np.where(np.arange(len(steps)) % 2 == 0, 0.7, 0.9)  # std 0.1 after any step
    c = {
        "shallow": {"eval_steps": STEPS, "precision": [wobbly, wobbly]},
        "deep": {"eval_steps": STEPS, "precision": [flat, flat]},
    }
    row = _by_claim({"learning_curves": c})["the deep model is more stable"]
    assert "shallow - deep +0.100 [+0.100, +0.100] (2 and 2 seeds)" in row["companion"]
    assert row["verdict"] == "reproduced"
    # one shallow seed as wobbly, one as flat: the mean difference is +0.05, but resampling the
    # shallow seeds reaches 0 -> not shown
    c["shallow"]["precision"] = [wobbly, flat]
    row = _by_claim({"learning_curves": c})["the deep model is more stable"]
    assert "shallow - deep +0.050 [+0.000, +0.100]" in row["companion"]
    assert row["verdict"] == "differs"


def _loop(diff_behaviour, worlds=(100, 101, 102), policy_seeds=(0, 1)):
    """Closed-loop rows: random 0.2 + w, behaviour 0.3 + w, proportional 0.7 + w, SFDQN 0.5 + w
    (its two policy seeds 0.45 + w and 0.55 + w) with w = 0.01 per world seed, and the
    behaviour policy shifted by ``diff_behaviour[i]`` on world seed i."""
    rows = []
    for i, world in enumerate(worlds):
        w = 0.01 * i
        for name, share in (
            ("random", 0.2),
            ("behaviour policy", 0.3 + diff_behaviour[i]),
            ("proportional", 0.7),
        ):
            rows.append(
                {
                    "controller": name,
                    "surface": "plank",
                    "seed": world,
                    "policy_seed": None,
                    "share_in_band": share + w,
                    "contact_losses": 4.0,
                }
            )
        for p, offset in zip(policy_seeds, (-0.05, 0.05), strict=False):
            rows.append(
                {
                    "controller": "SFDQN (deep)",
                    "surface": "plank",
                    "seed": world,
                    "policy_seed": p,
                    "share_in_band": 0.5 + offset + w,
                    "contact_losses": 1.0,
                }
            )
        # another surface does not count
        rows.append(
            {
                "controller": "SFDQN (deep)",
                "surface": "sine",
                "seed": world,
                "policy_seed": 0,
                "share_in_band": 0.0,
                "contact_losses": 9.0,
            }
        )
    return rows


def test_wood_surface_paired_intervals():
    results = {"closed_loop": _loop([0.0, 0.0, 0.0])}
    row = _by_claim(results)["SFDQN (deep) follows a wood surface, leaving it occasionally"]
    # SFDQN per world seed 0.50, 0.51, 0.52; each end with probability 1/27
    assert row["companion"] == (
        "51.0 % [50.0 %, 52.0 %] of steps in band, 1.0 contact losses per run; "
        "minus random +30.0 points [+30.0 points, +30.0 points], "
        "minus behaviour policy +20.0 points [+20.0 points, +20.0 points], "
        "minus proportional -20.0 points [-20.0 points, -20.0 points] (not judged) "
        "(paired over 3 world seeds; 2 policy seeds)"
    )
    # SFDQN is below the proportional controller: not part of the rule
    assert row["verdict"] == "reproduced"


def test_wood_surface_differs_when_an_interval_reaches_0():
    # against the behaviour policy: +0.3, +0.3, -0.1 -> mean +0.167 (the old point rule would say
    # reproduced), but a resample of three -0.1 (probability 1/27) puts the lower end at -0.1
    results = {"closed_loop": _loop([-0.1, -0.1, 0.3])}
    row = _by_claim(results)["SFDQN (deep) follows a wood surface, leaving it occasionally"]
    assert "minus behaviour policy +16.7 points [-10.0 points, +30.0 points]" in row["companion"]
    assert row["verdict"] == "differs"


def test_wood_surface_one_world_seed_and_missing_references():
    results = {"closed_loop": _loop([0.0], worlds=(100,))}
    row = _by_claim(results)["SFDQN (deep) follows a wood surface, leaving it occasionally"]
    assert "minus random +30.0 points (1 seed, no interval)" in row["companion"]
    assert "(paired over 1 world seed: judged on the value; 2 policy seeds)" in row["companion"]
    assert row["verdict"] == "reproduced"
    # without the behaviour policy the rule cannot be applied: no row
    loop = [r for r in _loop([0.0, 0.0, 0.0]) if r["controller"] != "behaviour policy"]
    assert not any("wood" in r["claim"] for r in table_of({"closed_loop": loop}))
    # rows that name no policy seed, and no proportional controller
    loop = [
        {k: v for k, v in r.items() if k != "policy_seed"}
        for r in _loop([0.0, 0.0, 0.0])
        if r["controller"] != "proportional"
    ]
    row = _by_claim({"closed_loop": loop})[
        "SFDQN (deep) follows a wood surface, leaving it occasionally"
    ]
    assert "proportional" not in row["companion"]
    assert row["companion"].endswith("(paired over 3 world seeds)")


def test_velocity_bound_judged_on_sfdqn_with_readings_apart():
    speed = {
        "SFDQN (shallow)": [0.8, 0.7],
        "SFDQN (deep)": [0.8, 0.5],
        "proportional": [0.9, 0.6],
        "one-step oracle": [0.9, 0.85],
    }
    rows = _by_claim({"speed_limit": {"vs_base_speed": speed}})
    assert (
        rows["SFDQN (shallow): position actions have a velocity upper bound"]["verdict"]
        == "differs"
    )
    assert (
        rows["SFDQN (deep): position actions have a velocity upper bound"]["verdict"]
        == "reproduced"
    )
    assert (
        rows["reading: proportional: position actions have a velocity upper bound"]["verdict"]
        == "reproduced"
    )
    assert (
        rows["reading: one-step oracle: position actions have a velocity upper bound"]["verdict"]
        == "differs"
    )
    assert "proportional: position actions have a velocity upper bound" not in rows
    assert (
        "no interval"
        in rows["SFDQN (deep): position actions have a velocity upper bound"]["companion"]
    )


def test_chance_corrected_and_class_decomposition_in_the_precision_row():
    finals = [0.7, 0.8, 0.9]
    prec = _flat_curves(finals)
    # every class at the seed's level, so the weighted sum is the precision itself
    per_class = np.repeat(np.asarray(prec)[:, :, None], 3, axis=2).tolist()
    results = {
        "learning_curves": {
            "deep": {"eval_steps": STEPS, "precision": prec, "class_precision": per_class}
        },
        "references": {"random": 0.2, "constant": 0.5, "oracle_paper": 1.0},
        "test_class_shares": [0.25, 0.5, 0.25],
    }
    row = _by_claim(results)["deep model: share of proper actions"]
    # chance-corrected (p - 0.2) / 0.8 per seed: 0.625, 0.75, 0.875
    assert (
        "; best constant action 50.0 %; chance-corrected 75.0 % [62.5 %, 87.5 %]"
        in row["companion"]
    )
    assert (
        "below / in / above the band: 80.0 % / 80.0 % / 80.0 % on 25.0 % / 50.0 % / 25.0 % of "
        "D_test (weighted sum 80.0 %)" in row["companion"]
    )
    # a run that stored no class precision (NaN): the row is still there, shorter
    del results["learning_curves"]["deep"]["class_precision"]
    row = _by_claim(results)["deep model: share of proper actions"]
    assert "below / in / above" not in row["companion"]


def test_intervals_are_seeded_and_independent_of_other_rows():
    gen = np.random.default_rng(0)
    results = {
        "learning_curves": {
            m: {
                "eval_steps": STEPS,
                "precision": (0.5 + 0.3 * gen.random((5, len(STEPS)))).tolist(),
            }
            for m in ("shallow", "deep")
        }
    }
    a = table_of(results, rng_seed=3)
    assert a == table_of(results, rng_seed=3)
    # 10,000 resamples: another seed moves the ends by less than the 0.1 % shown
    assert a == table_of(results, rng_seed=4)
    few = replace(ClaimRules(), n_resamples=20)
    assert table_of(results, few, rng_seed=3) != table_of(results, few, rng_seed=4)
    alone = table_of({"learning_curves": {"deep": results["learning_curves"]["deep"]}}, rng_seed=3)
    deep = [r for r in a if r["claim"].startswith("deep model")]
    assert deep == [r for r in alone if r["claim"].startswith("deep model")]


def test_absent_runs_leave_rows_out():
    """No learning curve, closed-loop run, speed or shifted membrane: the dataset's rows only."""
    rows = table_of({"learning_curves": {}})
    assert [r["claim"] for r in rows] == [
        "the behaviour policy gives an even action distribution",
        "no dataset state above ContactRate 300",
        "runs on a KUKA youBot with a real GelSight",
    ]


# --- "holds under": the conditions map judged cell by cell --------------------------------------


def _map_table(tmp_path, cells):
    """A conditions-map table: ``cells`` maps a delta to (final precisions, step of the rise)."""
    import pandas as pd

    rows, steps = [], np.asarray(STEPS)
    for point, (delta, (finals, rise)) in enumerate(cells.items()):
        for seed, final in enumerate(finals):
            run = f"runs/p{point}-s{seed}"
            (tmp_path / "runs").mkdir(exist_ok=True)
            curve = np.where(steps >= rise, final, final / 2)
            np.savez(tmp_path / f"{run}.npz", precision=curve, eval_steps=steps)
            rows.append(
                {
                    "point": point,
                    "env.arm.delta": delta,
                    "seed": seed,
                    "final_precision": final,
                    "run": run,
                    "error": "",
                }
            )
    return pd.DataFrame(rows)


def test_holds_under_names_the_cells_where_each_rule_holds(tmp_path):
    from sfdqn.claims import holds_under

    table = _map_table(
        tmp_path,
        {0.001: ([0.80, 0.81, 0.79], 5_000), 0.0003: ([0.50, 0.51, 0.49], 9_500)},
    )
    holds = holds_under(table, runs_root=tmp_path)
    assert holds["model"] == "shallow"
    assert holds["precision"] == "env.arm.delta = 0.001"  # 0.80 [0.79, 0.81] in 0.80 +- 0.05
    assert holds["theoretical_maximum"] == "env.arm.delta = 0.001"  # its upper end >= 0.8
    assert holds["peak"] == "env.arm.delta = 0.001"  # rises at 5,000; the other at 9,500
    none = holds_under(table.assign(final_precision=0.4), runs_root=tmp_path)
    assert none["precision"] == none["theoretical_maximum"] == "no cell"
    assert "not judged" in holds_under(table)["peak"]
    failed = table.assign(error=np.where(table["env.arm.delta"] == 0.001, "boom", ""))
    assert holds_under(failed, runs_root=tmp_path)["precision"] == "no cell"  # failed runs out
    assert set(holds_under(None).values()) == {"shallow", "the map has not run"}


def test_the_claims_table_gains_the_holds_under_column(tmp_path):
    from sfdqn.claims import NOT_A_MAP_CLAIM, holds_under

    table = _map_table(tmp_path, {0.001: ([0.80, 0.81, 0.79], 5_000)})
    rows = _by_claim(_results(0.5, 0.6, 5000), holds=holds_under(table, runs_root=tmp_path))
    for row in rows.values():
        assert list(row) == ["claim", "paper", "metric", "companion", "verdict", "holds under"]
    assert rows["shallow model: share of proper actions"]["holds under"] == "env.arm.delta = 0.001"
    assert rows["shallow model: share of proper actions"]["verdict"] == "differs"  # the book's run
    assert rows["deep model: share of proper actions"]["holds under"] == (
        "the map trains the shallow model only"
    )
    assert rows["no dataset state above ContactRate 300"]["holds under"] == NOT_A_MAP_CLAIM


def test_holds_under_names_cells_by_what_they_change(tmp_path):
    from sfdqn.claims import holds_under

    # six cells over two fields: the usual values are delta 0.0003 and the raw image
    cells = {
        0.0003: ([0.80, 0.81, 0.79], 5_000),
        0.001: ([0.80, 0.81, 0.79], 5_000),
        0.002: ([0.80, 0.81, 0.79], 5_000),
        0.0035: ([0.80, 0.81, 0.79], 5_000),
        0.2: ([0.80, 0.81, 0.79], 5_000),
        0.0006: ([0.40, 0.41, 0.39], 5_000),
    }
    table = _map_table(tmp_path, cells)
    table["dqn.network.image_input"] = "raw"
    extra = table[table["env.arm.delta"] == 0.0003].assign(
        point=len(cells), **{"dqn.network.image_input": "mask"}
    )
    import pandas as pd

    table = pd.concat([table, extra], ignore_index=True)
    table = table[
        [
            "point",
            "env.arm.delta",
            "dqn.network.image_input",
            "seed",
            "final_precision",
            "run",
            "error",
        ]
    ]
    holds = holds_under(table, runs_root=tmp_path)
    # 6 of 7 cells hold: the entry names the one that does not
    assert holds["precision"] == "6 of 7 cells; not at delta = 0.0006"
    few = holds_under(table[table["point"].isin([0, 6])], runs_root=tmp_path)
    assert few["precision"] == "image_input = raw; image_input = mask"  # a tie: both named
    three = holds_under(table[table["point"].isin([0, 1, 6])], runs_root=tmp_path)
    assert three["precision"] == "the preset's cell; delta = 0.001; image_input = mask"


def test_a_peak_interval_over_most_of_the_run_is_said_not_located():
    steps = np.asarray(STEPS)
    early = np.where(steps >= steps[1], 0.8, 0.4)  # peaks at the second evaluation
    late = np.where(steps >= steps[-1], 0.8, 0.4)  # peaks at the last
    results = {"learning_curves": {"deep": {"eval_steps": STEPS, "precision": [early, late]}}}
    row = _by_claim(results)["deep model: peak after about 5,000 steps"]
    share = (steps[-1] - steps[1]) / (steps[-1] - steps[0])
    assert f"the interval spans {share:.0%} of the run: the peak is not located" in row["companion"]
    assert row["verdict"] == "reproduced"  # the rule itself is unchanged: the window overlaps
    results["learning_curves"]["deep"]["precision"] = [late, late]
    row = _by_claim(results)["deep model: peak after about 5,000 steps"]
    assert "not located" not in row["companion"]  # a point: located, and judged as before


def test_interval_sensitivity_marks_the_verdicts_that_move_with_the_method():
    """Finals 0.70, 0.72, 0.74 against the band 0.75-0.85: the percentile interval ends below
    0.75 (about 0.733), Student's t above it (0.72 + 4.303 x 0.02 / sqrt 3 = 0.770)."""
    from sfdqn.claims.sensitivity import interval_sensitivity

    results = {
        "learning_curves": {
            "shallow": {"eval_steps": STEPS, "precision": _flat_curves([0.70, 0.72, 0.74])},
            "deep": {"eval_steps": STEPS, "precision": _flat_curves([0.6] * 3)},
        }
    }
    found = interval_sensitivity(typed(results))
    assert found.methods == ("percentile", "BCa", "t")
    rows = {r.claim: r for r in found.rows}
    moved = rows["shallow model: share of proper actions"]
    assert moved.verdicts[0] == "differs"  # the rules' method
    assert moved.verdicts[2] == "reproduced"  # Student's t
    assert moved.fragile
    assert not rows["deep model: share of proper actions"].fragile  # [0.6, 0.6] under all
    assert "shallow model: share of proper actions (percentile: differs" in found.words()
    assert "read this row as fragile" in found.words() or "read these rows" in found.words()
    table = found.table()
    assert table.loc["shallow model: share of proper actions", "fragile"] == "yes"
    assert [r["verdict"] for r in table_of(results)] == [r.verdicts[0] for r in found.rows]
    marked = {r["claim"]: r["other intervals"] for r in found.annotate(table_of(results))}
    assert marked["shallow model: share of proper actions"].endswith("t: reproduced")
    assert marked["deep model: share of proper actions"] == "same"
    with pytest.raises(ValueError, match="claims table of the same results"):
        found.annotate(table_of(results)[1:])
    steady = {"learning_curves": {"deep": results["learning_curves"]["deep"]}}
    assert (
        "none of them hangs on how the interval is made"
        in interval_sensitivity(typed(steady)).words()
    )
