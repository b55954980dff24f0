"""The learning-curve study in words and as a table (chapter 6).

:func:`curve_table` is the final, true and best precision of each run with their intervals,
:func:`training_run_findings` one seed's run, :func:`learning_curve_findings` the study
(:class:`~sfdqn.experiments.learning_result.LearningCurvesResult`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments.learning_result import CurveSummary, LearningCurvesResult, References
from sfdqn.experiments.reading import compare_words, final_interval, model_label, ordered_models
from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value
from sfdqn.metrics import (
    BAND_CLASSES,
    FINAL_EVALUATIONS,
    chance_corrected,
    curve_final,
    paired_bootstrap_interval,
)
from sfdqn.seeding import rng

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.claims.rules import ClaimRules

__all__ = ["curve_table", "learning_curve_findings", "training_run_findings"]


def curve_table(
    curves: Mapping[str, CurveSummary], references: References, rules: ClaimRules
) -> pd.DataFrame:
    """Chapter 6's table of Fig. 7 over seeds: one column per run, its statistics in rows.

    Final paper and true precision (the mean of the last :data:`FINAL_EVALUATIONS`
    evaluations, :func:`sfdqn.experiments.reading.final_interval`) and the best precision
    (chosen on D_val, read on D_test) with their 95 % bootstrap intervals over seeds; the peak
    step of the mean curve and of each seed, and the stability after ``rules.stable_after``
    (:func:`sfdqn.claims.peak_step`, :func:`sfdqn.claims.stability`: the rules' readings of
    Sec. V-B's "peak after 5,000 time steps" and "more stable"); the final true precision as a
    share of the true oracle; seconds per run.

    Args:
        curves: Run name (the column) -> its curves over seeds; each name seeds its bootstraps.
        references: The floors and ceilings (the true oracle divides the true precision).
        rules: The claim rules (peak tolerance, stability's start).
    """
    import pandas as pd

    from sfdqn.claims.measures import peak_step, stability

    def with_interval(iv: Interval) -> str:
        return format_interval(iv, "number", 3)

    rows = []
    for name, c in curves.items():
        steps, prec, true = c.eval_steps, c.precision, c.true_precision
        best = bootstrap_interval(c.best_precision, rng(0, f"chapter6/best/{name}"))
        last = true[:, -FINAL_EVALUATIONS:].mean() / references.oracle
        rows.append(
            {
                "model": name,
                f"final precision (last {FINAL_EVALUATIONS} evaluations)": with_interval(
                    final_interval(prec, name)
                ),
                "best precision (chosen on D_val)": with_interval(best),
                "peak step (mean curve)": peak_step(steps, prec.mean(axis=0), rules.peak_tolerance),
                "peak step per seed": [peak_step(steps, p, rules.peak_tolerance) for p in prec],
                f"stability (std after {rules.stable_after:,.0f})": round(
                    stability(steps, prec, rules.stable_after), 4
                ),
                "final true precision": with_interval(final_interval(true, f"{name}/true")),
                "true precision / true oracle": f"{last:.0%}",
                "seconds per run": f"{np.mean(c.seconds):.0f}",
            }
        )
    return pd.DataFrame(rows).set_index("model").T


# ------------------------------------------------------------------------------- readings
def _pct(x: float) -> str:
    return format_value(x, "percent", 0)


def _iv(iv: Interval) -> str:
    return format_interval(iv, "percent", 0)


def training_run_findings(result: LearningCurvesResult, model: str = "shallow") -> str:
    """Chapter 5: the first seed's run of ``model`` against the floors and ceilings."""
    if model not in result.curves:
        raise ValueError(f"no learning curve of {model!r}; the results hold {list(result.curves)}")
    c, refs = result.curves[model], result.references
    final = float(curve_final(c.precision[0]))
    steps = c.eval_steps
    return "\n".join(
        [
            f"- The {model_label(model)} model's first seed ends at a paper precision of "
            f"{_pct(final)} (the mean of its last {FINAL_EVALUATIONS} evaluations); its best "
            f"evaluation on D_val, at step {int(c.best_step[0]):,}, scores "
            f"{_pct(c.best_precision[0])} on D_test.",
            f"- A random policy scores {_pct(refs.random)}, the behaviour policy "
            f"{_pct(refs.behaviour)}, the best constant action {_pct(refs.constant)}; the "
            f"run ends {'above' if final > refs.constant else 'at or below'} the best "
            "constant action.",
            f"- The curve has {len(steps)} evaluations, one every {int(steps[0])} timeSteps (E of "
            "Algorithm 2). Chapter 6 repeats the run over seeds and puts intervals on it.",
        ]
    )


def _trend_words(prec: NDArray[np.float64], model: str) -> str | None:
    """The curve's trend over its last 2 x FINAL_EVALUATIONS evaluations, or None (too short)."""
    if prec.shape[1] < 2 * FINAL_EVALUATIONS or prec.shape[0] < 2:
        return None
    last = curve_final(prec)
    before = np.nanmean(prec[:, -2 * FINAL_EVALUATIONS : -FINAL_EVALUATIONS], axis=1)
    trend = paired_bootstrap_interval(last, before, rng(0, f"findings/trend/{model}"))
    rising = trend.low > 0
    word = (
        "still rising"
        if rising
        else "falling"
        if trend.high < 0
        else "flat within the seeds' spread"
    )
    return (
        f"  Over its last {2 * FINAL_EVALUATIONS} evaluations the curve is {word} "
        f"(last {FINAL_EVALUATIONS} minus the {FINAL_EVALUATIONS} before: "
        f"{format_interval(trend, 'points', 0)})"
        + ("; the protocol's M ends before learning does." if rising else ".")
    )


def learning_curve_findings(result: LearningCurvesResult) -> str:
    """Chapter 6: final and peak precision with intervals, what they are made of, the trend."""
    refs, shares = result.references, result.class_shares
    lines = []
    for model in ordered_models(result.curves):
        c = result.curves[model]
        name = model_label(model)
        final = final_interval(c.precision, f"final/{model}")
        corrected = chance_corrected(final.estimate, refs.random, refs.oracle_paper)
        lines.append(
            f"- **{name}** ({c.precision.shape[0]} seeds): final paper precision {_iv(final)}, "
            f"{compare_words(final, refs.constant)} the best constant action's "
            f"{_pct(refs.constant)} and {compare_words(final, 0.8)} the paper's 80 %. Corrected "
            f"for chance (0 = random, 1 = every action proper) that is {corrected:.2f}."
        )
        best = bootstrap_interval(c.best_precision, rng(0, f"findings/best/{model}"))
        lines.append(
            f"  Weights chosen on D_val score {_iv(best)} on D_test, "
            + (
                "more than the run ends with: the curve passes through a peak it does not keep."
                if best.estimate > final.estimate
                else "no more than the run ends with."
            )
        )
        if shares is not None:
            per_class = np.nanmean(c.class_precision[:, -FINAL_EVALUATIONS:, :], axis=(0, 1))
            parts = ", ".join(
                f"{k} {_pct(p)} (weight {_pct(w)})"
                for k, p, w in zip(BAND_CLASSES, per_class, shares, strict=True)
            )
            lines.append(f"  By band class: {parts}.")
        trend = _trend_words(c.precision, model)
        if trend is not None:
            lines.append(trend)
    lines.append(
        "- Where this leaves the paper: see the claims table of the introduction, judged by the "
        "rules of `sfdqn.claims`; appendix C's rule history says when each rule changed, and "
        "which changes came after numbers existed."
    )
    return "\n".join(lines)
