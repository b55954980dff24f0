"""The real-frame study in words: the trained policies on real GelSight presses (chapter 12)."""

from __future__ import annotations

from sfdqn.experiments.reading import model_label
from sfdqn.experiments.real_frames.result import RealFrameResult, RealSummaryRow
from sfdqn.experiments.stored import StoredInterval
from sfdqn.intervals import Unit, format_interval, format_value
from sfdqn.metrics import BAND_CLASSES

__all__ = [
    "BALANCED_GOAL",
    "real_frame_answer",
    "real_frame_findings",
    "real_frame_table",
    "real_reference_table",
]

BALANCED_GOAL: float = 0.8
"""The class-balanced precision on the real presses a hardware user would need (the paper's
~80 % of Sec. V-B, read on every band class alike)."""


def _pct(x: float | None) -> str:
    return format_value(x, digits=0)


def _shown(v: StoredInterval, seeds: int, unit: Unit = "percent", digits: int = 0) -> str:
    """A summary score in the book's interval style; ``n/a`` where the set had no such state."""
    if v.estimate is None:
        return "n/a"
    return format_interval(v.interval(seeds), unit, digits)


def _est(row: RealSummaryRow, col: str) -> str:
    """Score ``col`` of ``row`` in whole percents with its interval over the row's seeds."""
    return _shown(row.scores[col], row.seeds)


def real_frame_table(real: RealFrameResult) -> list[dict[str, object]]:
    """Chapter 12's table: per model, weights and set, each score and its interval (fractions)."""
    labels = {
        "precision": "precision",
        "balanced_precision": "class-balanced",
        "precision_below": "below",
        "precision_in": "in band",
        "precision_above": "above",
    }
    return [
        {"model": r.model, "weights": r.weights, "set": r.set, "seeds": r.seeds}
        | {label: _shown(r.scores[col], r.seeds, "number", 2) for col, label in labels.items()}
        for r in real.summary
    ]


def real_reference_table(real: RealFrameResult) -> list[dict[str, object]]:
    """Chapter 12's references on every set: random, the best constant action, the ContactRate rule.

    Plain and class-balanced precision side by side; the rule scores 1 by construction.
    """
    return [
        {
            "set": s,
            "reference": name,
            "precision": round(float(v.precision), 3),
            "class-balanced": round(float(v.balanced_precision), 3),
        }
        for s, refs in real.references.items()
        for name, v in (
            ("random", refs.random),
            ("best constant action", refs.best_constant),
            ("ContactRate rule", refs.contact_rate_rule),
        )
    ]


def real_frame_findings(real: RealFrameResult | None) -> str:
    """Chapter 12: the trained policies on real GelSight frames, beside matched simulated states.

    ``real`` is :func:`sfdqn.experiments.real_frames.real_frame_study`'s result, typed; empty
    without one.
    """
    if real is None:
        return ""
    if not isinstance(real, RealFrameResult):
        raise TypeError(f"real must be a RealFrameResult, got {type(real).__name__}")
    refs = real.references["real"]
    counts = dict(zip(BAND_CLASSES, real.class_counts["real"], strict=True))
    lines = [
        f"- The real set: {sum(counts.values())} presses, {counts['below']} below, "
        f"{counts['in']} in and {counts['above']} above the band (ContactRate "
        f"{real.real_rates[0]:.0f}-{real.real_rates[1]:.0f}); a random policy scores "
        f"{_pct(refs.random.precision)} on it and the best constant action "
        f"(action {refs.best_constant_action}) "
        f"{_pct(refs.best_constant.precision)}, while a constant action's class-balanced "
        f"precision is {_pct(refs.best_constant.balanced_precision)}. The rule that picks the "
        f"action from each press's own ContactRate scores "
        f"{_pct(refs.contact_rate_rule.precision)} (class-balanced "
        f"{_pct(refs.contact_rate_rule.balanced_precision)}) by construction, since the label "
        "is that same ContactRate: the bound for any policy whose input carries it."
    ]
    n = sum(counts.values())
    lines.append(
        f"- {real.near_edges} of the {n} presses lie within one changed pixel of a band edge "
        "(Eq. 1 on the 64x48 image): one pixel of the threshold filter moves their class, and "
        "so which action counts as right. The class-balanced precision weighs the "
        f"{counts['below']} presses below and the {counts['above']} above the band as much as "
        f"the {counts['in']} in it, so it moves most with them."
    )
    for model in dict.fromkeys(r.model for r in real.summary):
        for weights in ("final", "best"):
            r_real = real.row(model, weights, "real")
            r_sim = real.row(model, weights, "simulated-real")
            r_semi = real.row(model, weights, "semi-real")
            r_simall = real.row(model, weights, "simulated")
            if not (r_real and r_sim and r_semi and r_simall):
                continue

            lines.append(
                f"- {model_label(model)}, {weights} weights ({r_real.seeds} seeds): on the real "
                f"presses precision {_est(r_real, 'precision')}, class-balanced "
                f"{_est(r_real, 'balanced_precision')}; on simulated states of the same "
                f"ContactRate {_est(r_sim, 'precision')} (balanced "
                f"{_est(r_sim, 'balanced_precision')}). Above the band, semi-real "
                f"{_est(r_semi, 'precision_above')} against simulated "
                f"{_est(r_simall, 'precision_above')}; in the band, semi-real "
                f"{_est(r_semi, 'precision_in')} against simulated "
                f"{_est(r_simall, 'precision_in')}."
            )
    for group, shares in real.joint_offsets.items():
        model, weights = group.split("/")
        if not shares or weights != "final":
            continue
        spread = real.joint_spread
        changed = ", ".join(f"{_pct(1 - v)} at {k} rad" for k, v in shares.items())
        lines.append(
            f"- The joints' weight ({model_label(model)}, final weights): moving joint 3 or 4 "
            f"away from the D_train mean changes the action on {changed} of the real presses"
            + (
                f" (the training spread of those joints is {spread[0]:.3f} and {spread[1]:.3f} "
                "rad)."
                if spread
                else "."
            )
        )
    balanced = real.real_balanced()
    if balanced:
        top = max(balanced)
        verdict = (
            "none reaches the 0.8 class-balanced precision a hardware user would need"
            if top < BALANCED_GOAL
            else "at least one reaches 0.8 class-balanced precision"
        )
        lines.append(
            f"- The highest class-balanced precision on the real presses is {_pct(top)}: "
            f"{verdict}." + _where_they_fail(real)
        )
    return "\n".join(lines)


_FAILED: float = 0.5
"""A class whose states a policy serves right fewer than half the time is read as failed (an
assumption of the reading, not of the paper)."""


def _where_they_fail(real: RealFrameResult) -> str:
    """Whose each failed class is: the learner's, or the simulated sensor's.

    The learner's where the class fails on simulated frames too, the simulated sensor's where
    it fails only on the semi-real (real-textured) ones. Reads each model's final weights on the
    ``simulated`` and ``semi-real`` sets, class by class (:data:`_FAILED`); empty where no
    class fails or the sets are missing.
    """
    found: dict[tuple[str, str], list[str]] = {}  # (band, whose) -> models
    for model in dict.fromkeys(r.model for r in real.summary):
        sim, semi = real.row(model, "final", "simulated"), real.row(model, "final", "semi-real")
        if sim is None or semi is None:
            continue
        for band in ("below", "in", "above"):
            s, r = (row.scores[f"precision_{band}"].estimate for row in (sim, semi))
            if s is None or r is None:
                continue
            whose = "learner" if s < _FAILED else "sensor" if r < _FAILED else ""
            if whose:
                found.setdefault((band, whose), []).append(model_label(model))
    words = {
        "learner": "fail{s} in simulation too, so the failure is the learner's",
        "sensor": "fail{s} only on real-textured frames, so the gap is the simulated sensor's",
    }
    parts = [
        f"{'in the band' if band == 'in' else f'{band} the band'} "
        f"{' and '.join(models)} {words[whose].format(s='s' if len(models) == 1 else '')}"
        for (band, whose), models in found.items()
    ]
    if not parts:
        return ""
    return (
        " Final weights, a class read as failed below half its states right: "
        + "; ".join(parts)
        + "."
    )


def real_frame_answer(real: RealFrameResult | None) -> str:
    """Chapter 12's short answer for the paper's networks, on the real presses.

    Each model's final weights, class-balanced and plain, against the references on the same
    presses (the ContactRate rule, the best constant action, random). One list item; empty
    without a study. :func:`real_frame_findings` reads the study in full.
    """
    if real is None:
        return ""
    if not isinstance(real, RealFrameResult):
        raise TypeError(f"real must be a RealFrameResult, got {type(real).__name__}")
    refs = real.references["real"]
    scores = []
    for model in dict.fromkeys(r.model for r in real.summary):
        row = real.row(model, "final", "real")
        if row is None:
            continue
        scores.append(
            f"{model_label(model)} {_est(row, 'balanced_precision')} class-balanced "
            f"({_est(row, 'precision')} plain, {row.seeds} seeds)"
        )
    if not scores:
        return ""
    return (
        "- **The paper's networks** (the raw frame, final weights) on the "
        f"{sum(real.class_counts['real'])} real presses: " + "; ".join(scores) + ". On the same "
        f"presses the ContactRate rule scores {_pct(refs.contact_rate_rule.balanced_precision)} "
        f"class-balanced, a constant action {_pct(refs.best_constant.balanced_precision)} "
        f"(the best one {_pct(refs.best_constant.precision)} plain) and random "
        f"{_pct(refs.random.balanced_precision)}."
    )
