"""The real-frame goal's rule (sfdqn.experiments.transfer): hand-built runs, each verdict."""

from __future__ import annotations

import re
from dataclasses import asdict, fields

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hand_results import input_runs
from sfdqn.experiments.transfer import (
    TRANSFER_GOAL,
    TRANSFER_RULE_HISTORY,
    TRANSFER_VERDICTS,
    TransferRules,
    transfer_rule,
    transfer_verdict,
)


def verdict_of(runs, *args, **kwargs):
    """:func:`transfer_verdict` of hand-built runs, typed (:func:`hand_results.input_runs`)."""
    return transfer_verdict(input_runs(runs), *args, **kwargs)


def _run(real: float, sim: float, weights: str = "final") -> dict:
    return {
        "real": {
            weights: {
                "balanced_precision": real,
                "sets": {
                    "simulated-real": {"balanced_precision": sim},
                    "simulated": {"balanced_precision": 1.0 - sim},  # matched to semi-real
                },
            }
        }
    }


def test_met_when_both_intervals_clear_the_bounds():
    runs = [_run(r, r + 0.01) for r in (0.82, 0.85, 0.83, 0.84, 0.86)]
    out = verdict_of(runs)
    assert out.verdict == "met"
    assert out.real.estimate == pytest.approx(0.84)
    assert out.gap.estimate == pytest.approx(0.01)
    assert out.real.low >= 0.82
    assert out.real.high <= 0.86
    assert out.per_seed == (0.82, 0.85, 0.83, 0.84, 0.86)
    assert out.reading.startswith("met: class-balanced precision 0.84 [")


def test_met_on_average_when_the_interval_reaches_below():
    runs = [_run(r, r) for r in (0.95, 0.65, 0.9, 0.85, 0.7)]  # mean 0.81
    out = verdict_of(runs)
    assert out.real.estimate == pytest.approx(0.81)
    assert out.real.low < 0.8
    assert out.verdict == "met on average"


def test_not_met_by_the_mean_or_by_the_gap():
    low = [_run(0.7, 0.7) for _ in range(5)]
    assert verdict_of(low).verdict == "not met"
    gap = [_run(0.85, 0.95) for _ in range(5)]  # real high, but 0.10 below the simulation
    out = verdict_of(gap)
    assert out.gap.estimate == pytest.approx(0.10)
    assert out.verdict == "not met"
    # a policy better on real frames than in simulation has a negative gap: fine
    assert verdict_of([_run(0.9, 0.8) for _ in range(5)]).verdict == "met"


def test_too_few_seeds_and_the_threshold_is_inclusive():
    assert verdict_of([_run(0.9, 0.9)] * 3).verdict == "too few seeds"
    exact = verdict_of([_run(0.8, 0.85)] * 5)  # at the bounds: met
    assert exact.verdict == "met"
    rules = TransferRules(min_seeds=3)
    assert verdict_of([_run(0.9, 0.9)] * 3, rules).verdict == "met"


def test_best_weights_are_read_when_asked():
    runs = [{**_run(0.5, 0.5), **{}} for _ in range(5)]
    for run in runs:
        run["real"]["best"] = _run(0.9, 0.9)["real"]["final"]
    assert verdict_of(runs).verdict == "not met"
    assert verdict_of(runs, TransferRules(weights="best")).verdict == "met"


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="empty"):
        verdict_of([])
    with pytest.raises(TypeError, match="sequence"):
        transfer_verdict({"a": 1})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"run 1 \(seed 0\) holds no real-frame scores"):
        verdict_of([_run(0.8, 0.8), {"real": {}}])
    with pytest.raises(TypeError, match="run 0 must be an InputRun"):
        transfer_verdict([_run(0.8, 0.8)])  # the stored JSON, not the typed run
    with pytest.raises(ValueError, match="finite"):
        verdict_of([_run(float("nan"), 0.8)] * 5)
    with pytest.raises(TypeError, match="TransferRules"):
        verdict_of([_run(0.8, 0.8)], rules={"real_target": 0.8})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="real_target"):
        TransferRules(real_target=1.5)
    with pytest.raises(ValueError, match="weights"):
        TransferRules(weights="last")
    with pytest.raises(ValueError, match="min_seeds"):
        TransferRules(min_seeds=1)


def test_same_seed_same_interval():
    runs = [_run(r, 0.8) for r in (0.6, 0.9, 0.75, 0.95, 0.85, 0.7)]
    assert verdict_of(runs, seed=3) == verdict_of(runs, seed=3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=5, max_size=12), st.floats(-0.3, 0.3))
def test_verdict_follows_the_bounds(reals, shift):
    sims = [min(1.0, max(0.0, r + shift)) for r in reals]
    out = verdict_of([_run(r, s) for r, s in zip(reals, sims, strict=True)])
    assert out.verdict in TRANSFER_VERDICTS
    real, gap = out.real, out.gap
    assert real.low <= real.estimate <= real.high
    if out.verdict == "met":
        assert real.low >= 0.8
        assert gap.high <= 0.05
    if out.verdict in ("met", "met on average"):
        assert real.estimate >= 0.8
        assert gap.estimate <= 0.05
    else:
        assert real.estimate < 0.8 or gap.estimate > 0.05


PINNED_TRANSFER_VALUES = {
    "real_target": 0.8,
    "max_gap": 0.05,
    "min_seeds": 5,
    "weights": "final",
    "confidence": 0.95,
    "n_resamples": 10_000,
}

PINNED_TRANSFER_RULE = (
    "over at least 5 training seeds, final weights: met when the 95% interval of the mean "
    "class-balanced precision on the real presses lies at or above 0.8 and the interval of its "
    "paired gap below the simulated D_test states matched to the 48 presses by ContactRate (their "
    "own joints: the benchmark's simulated-real set) lies at or below 0.05; met on average when "
    "only the means do; not met otherwise"
)


def test_rule_values_and_words_are_pinned():
    from sfdqn.assumptions import field_docs

    assert asdict(TransferRules()) == PINNED_TRANSFER_VALUES
    assert transfer_rule() == PINNED_TRANSFER_RULE
    docs = field_docs(TransferRules)
    assert set(docs) == {f.name for f in fields(TransferRules)}
    assert all("Assumption" in text for text in docs.values())


def test_history_records_the_rule_now():
    from sfdqn.claims import history_problems, rule_history_table

    assert history_problems(TRANSFER_RULE_HISTORY, {TRANSFER_GOAL: transfer_rule()}) == []
    assert TRANSFER_RULE_HISTORY[0].old_rule == "(none: first written)"
    assert TRANSFER_RULE_HISTORY[-1].new_rule == PINNED_TRANSFER_RULE
    # the first rule, as 13d5a82 wrote it: the gap against the states of the same ContactRate
    assert "gap below the simulated states of the same ContactRate lies" in (
        TRANSFER_RULE_HISTORY[0].new_rule
    )
    rows = rule_history_table(TRANSFER_RULE_HISTORY)
    assert [r["claim"] for r in rows] == [TRANSFER_GOAL] * len(TRANSFER_RULE_HISTORY)
    assert [r["commit"] for r in rows] == ["13d5a82", "5d3033b"]
    for row in rows:
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", row["date"])
        assert row["why"].strip()


def test_the_verdict_stores_intervals_and_reads_them_in_one_style():
    runs = [_run(r, r + 0.02) for r in (0.82, 0.84, 0.86, 0.84, 0.84)]
    out = verdict_of(runs)
    assert set(out.to_json()["real"]) == {"estimate", "low", "high", "n", "confidence"}
    assert out.real.n == 5
    assert out.real.confidence == 0.95
    real = f"{out.real.estimate:.2f} [{out.real.low:.2f}, {out.real.high:.2f}]"
    assert f"class-balanced precision {real} on the real presses" in out.reading
    assert "a gap of +0.02 [+0.02, +0.02] (goal at most 0.05)" in out.reading
    one = verdict_of([_run(0.9, 0.9)])
    assert one.verdict == "too few seeds"
    assert one.to_json()["real"]["low"] is None  # no interval from one seed, stored as null
    assert np.isnan(one.real.low)
    assert "precision 0.90 (1 seed, no interval) on the real presses" in one.reading


def _study(kind_scores):
    """An input study's result with, per kind, (real, simulated, plain real precision) per seed."""
    runs = {}
    for kind, rows in kind_scores.items():
        runs[kind] = []
        for seed, (real, sim, plain) in enumerate(rows):
            run = _run(real, sim)
            run["real"]["final"]["precision"] = plain
            run["real"]["final"]["class_precision"] = [1.0, plain, None]
            run["real"]["best"] = run["real"]["final"]
            run["seed"] = seed
            runs[kind].append(run)
    return {"kinds": list(kind_scores), "runs": runs}


def test_transfer_findings_read_each_verdict():
    from hand_results import input_result
    from sfdqn.config import RewardConfig
    from sfdqn.experiments.input_study.reading import transfer_findings

    study = input_result(
        _study(
            {
                "centred_mask": [(0.85, 0.8, 0.9)] * 3 + [(0.33, 0.8, 0.06)] * 2,
                "disc": [(0.84, 0.85, 0.9)] * 5,
            }
        )
    )
    rates = [15.0, 19.0, 30.0, 30.0, 41.0]
    text = transfer_findings(study, rates, RewardConfig())
    lines = text.splitlines()
    assert lines[0].startswith("- **centred_mask**: not met")
    assert "not met: class-balanced precision 0.64" in lines[0]
    assert "2 of 5 seeds fail on the real presses outright" in lines[0]
    assert "seeds 3, 4)" in lines[0]
    assert lines[1].startswith("- **disc** (the default, `NetworkConfig().image_input`): met: ")
    assert "met: class-balanced precision 0.84" in lines[1]
    assert "No seed fails" in lines[1]
    assert "below 100 %, in 90 %, above –" in lines[1]
    assert "plain precision 90 % (seeds 90 % to 90 %)" in lines[1]
    assert (
        "on the simulated states of the same ContactRate they score 80 % against 80 %" in lines[0]
    )
    assert "A reading, not the verdict: with the best weights" in lines[0]
    assert "What a hardware user should expect" in lines[2]
    assert "class-balanced precision of 84 % on these presses with the weights chosen" in lines[2]
    assert "carries to the real presses, so deploy the weights chosen on D_val" in lines[2]
    assert "plain precision of 40 % on this set and a class-balanced one of 33 %" in lines[3]
    assert "the 2 presses below and the 1 above the band as much as the 2 in it" in lines[3]
    assert "by up to 0.33" in lines[3]
    assert "the 2 below at ContactRate 15.0-19.0 (bound 20)" in lines[3]
    assert "the 1 above at 41.0-41.0 (bound 40)" in lines[3]
    assert "has not run here" in transfer_findings(None)
    assert len(transfer_findings(study).splitlines()) == 3  # no rates: no make-up line
    worse = _study({"disc": [(0.84, 0.85, 0.9)] * 5})
    for run in worse["runs"]["disc"]:  # the weights chosen on D_val score lower on the presses
        run["real"]["best"] = dict(run["real"]["final"], balanced_precision=0.7)
    advice = transfer_findings(input_result(worse)).splitlines()[1]
    assert "84 % with the final ones; the choice made on simulated data does not carry" in advice
    assert "deploy" not in advice


def test_plot_transfer_draws_one_marker_per_seed():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hand_results import input_result
    from sfdqn.plotting.closed_loop import plot_transfer

    study = input_result(_study({"a": [(0.8, 0.9, 0.9)] * 4, "b": [(0.3, 0.7, 0.1)] * 2}))
    fig = plot_transfer(study)
    ax = fig.axes[0]
    assert [len(c.get_offsets()) for c in ax.collections[1:]] == [4, 2]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a (4 seeds)", "b (2 seeds)"]
    plt.close(fig)


def test_plot_network_inputs_pairs_each_press_with_its_state():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from sfdqn.plotting.closed_loop import plot_network_inputs

    bg = np.full((48, 64), 100, np.uint8)
    real = np.stack([bg, bg])
    real[0, 20:25, 30:35] = 160
    sim = real.copy()
    fig = plot_network_inputs(real, bg, sim, np.stack([bg, bg]), [8.1, 0.0], [8.1, 0.0], 10)
    assert len(fig.axes) == 2 * 2 * 4
    assert [ax.get_title() for ax in fig.axes[:4]] == ["raw", "mask", "centred_mask", "disc"]
    assert fig.axes[0].get_ylabel() == "real\nCR 8.1"
    assert fig.axes[4].get_ylabel() == "sim\nCR 8.1"
    disc = fig.axes[3].get_images()[0].get_array()
    assert int(np.count_nonzero(disc)) == 25
    with pytest.raises(ValueError, match="pair up"):
        plot_network_inputs(real, bg, sim[:1], bg[None], [1, 2], [1], 10)
    plt.close(fig)


def _shifted_run(seed: int, real: float, sim: float, moved: dict) -> dict:
    """A run whose final weights hold, per shift, the real and simulated-real scores there."""
    run = _run(real, sim)
    run["seed"] = seed
    run["real"]["final"]["thresholds"] = {
        s: {"precision": 0.5, "balanced_precision": r, "simulated_real": m}
        for s, (r, m) in moved.items()
    }
    return run


def test_the_verdict_at_a_moved_threshold_reads_both_halves_there():
    from hand_results import input_result
    from sfdqn.experiments.input_study.edges import goal_at_thresholds

    moved = {"-1": (0.78, 0.80), "+1": (0.90, 0.86)}  # at -1 real 0.78 misses 0.8; at +1 met
    study = input_result(
        {
            "kinds": ["disc"],
            "runs": {"disc": [_shifted_run(i, 0.85, 0.84, moved) for i in range(5)]},
        }
    )
    runs = study.runs["disc"]
    here = transfer_verdict(runs)
    assert here.verdict == "met"  # 0.85 real, gap -0.01
    low = transfer_verdict(runs, shift="-1")
    assert low.verdict == "not met"
    assert low.real.estimate == pytest.approx(0.78)
    assert low.gap.estimate == pytest.approx(0.02)  # simulated 0.80 minus real 0.78
    assert "threshold filter moved by -1, 95% intervals" in low.reading
    high = transfer_verdict(runs, shift="+1")
    assert high.verdict == "met"  # real 0.90, gap -0.04
    text = goal_at_thresholds(runs, "final", 0.8, TransferRules())
    assert "its mean is 0.78 and 0.90 (0.85 at the chosen threshold), across the goal's 0.8" in text
    assert (
        "The whole rule, its gap to the simulated states matched at each threshold included: at "
        "-1, not met (gap +0.02"
    ) in text
    assert "; at +1, met (gap -0.04" in text
    assert "The whole rule" not in goal_at_thresholds(runs, "final", 0.8)  # no rules given
    old = input_result({"kinds": ["disc"], "runs": {"disc": [_shifted_run(0, 0.85, 0.84, {})]}})
    old.runs["disc"][0].real["final"].thresholds["-1"] = {
        "precision": 0.5,
        "balanced_precision": 0.8,
    }
    with pytest.raises(ValueError, match="no scores of both halves of the goal at threshold shift"):
        transfer_verdict(old.runs["disc"], shift="-1")
    assert "The whole rule" not in goal_at_thresholds(
        old.runs["disc"], "final", 0.8, TransferRules()
    )
