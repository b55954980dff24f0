"""The network-input study of chapter 11 in words (:mod:`sfdqn.experiments.input_study`).

Its inputs in simulation and on the real presses (:func:`input_findings`), without the joints
(:func:`image_only_findings`), on the randomised sensor (:func:`sensor_findings`), where the
contacts lie (:func:`contact_location_findings`) and the real-frame goal's verdict over many
seeds (:func:`transfer_findings`, by :func:`sfdqn.experiments.transfer.transfer_verdict`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sfdqn.claims.rules import ClaimRules
from sfdqn.experiments.input_study.result import InputStudyResult, InputSummary
from sfdqn.experiments.reading import and_list
from sfdqn.experiments.stored import StoredInterval, format_stored
from sfdqn.intervals import format_value

__all__ = [
    "INPUT_NAMES",
    "contact_location_findings",
    "image_only_findings",
    "input_answer",
    "input_findings",
    "input_table",
    "sensor_findings",
    "transfer_findings",
]

_CLEAR_GAP = 0.05  # a difference of precision this large is read as a difference
_RANDOM = 1 / 3  # a random choice among the three classes: the floor a failed seed lies below


def _pct(x: float | None) -> str:
    return format_value(x, digits=0)


_NOT_PAPER = {"centred_mask", "disc"}
"""Inputs that are remedies for a real sensor, not readings of the paper's "preprocessed image"."""


INPUT_NAMES = {
    "raw": "the raw gray frame",
    "difference": "the background-subtracted image |I - B|",
    "mask": "the thresholded mask",
    "centred_mask": "the thresholded mask centred on its contact",
    "disc": "the mask's area drawn as a disc",
}


def _fraction(iv: StoredInterval) -> str:
    """A stored interval as fractions, "0.72 [0.70, 0.74]"."""
    ends = (format_value(x, "number", 2) for x in (iv.low, iv.high))
    return f"{format_value(iv.estimate, 'number', 2)} [{', '.join(ends)}]"


def _check(result: object, name: str) -> None:
    if not isinstance(result, InputStudyResult):
        raise TypeError(f"{name} must be an InputStudyResult, got {type(result).__name__}")


def _accepted(final: StoredInterval, rules: ClaimRules) -> bool:
    """Whether the precision claim's rule accepts ``final``: its interval meets target ± tol."""
    lo = rules.precision_target - rules.precision_tolerance
    hi = rules.precision_target + rules.precision_tolerance
    return final.low is not None and final.high is not None and final.low <= hi and final.high >= lo


def input_table(
    study: InputStudyResult,
    image_only: InputStudyResult | None = None,
    randomized: InputStudyResult | None = None,
) -> list[dict[str, str]]:
    """Chapter 11's table of the input study: one row per input (and per variant that ran).

    ``study``, ``image_only`` and ``randomized`` are
    :func:`~sfdqn.experiments.input_study.stored_input_study`'s results for the preset's sensor,
    without the joints, and on the randomised sensor. Each score of the final weights (and the
    best weights' precision) as fractions with the interval over seeds; "–" for a set a result
    does not hold.
    """
    runs = [(k, study.summary[k]) for k in study.kinds]
    for label, other in (("image only", image_only), ("randomised sensor", randomized)):
        if other is not None:
            runs += [(f"{k}, {label}", other.summary[k]) for k in other.kinds]

    def sets(s: InputSummary, name: str) -> str:
        return _fraction(s.score(name, "final", "balanced_precision")) if s.sets else "–"

    return [
        {
            "input": kind,
            "final precision": _fraction(s.score("sim", "final", "precision")),
            "best precision (on D_val)": _fraction(s.score("sim", "best", "precision")),
            "final true precision": _fraction(s.score("sim", "final", "true_precision")),
            "real presses: precision": _fraction(s.score("real", "final", "precision")),
            "real presses: class-balanced": _fraction(
                s.score("real", "final", "balanced_precision")
            ),
            "simulated, same ContactRate: class-balanced": sets(s, "simulated-real"),
            "semi-real: class-balanced": sets(s, "semi-real"),
        }
        for kind, s in runs
    ]


def _apart(study: InputStudyResult, kinds: list[str], top: str, where: str, metric: str) -> str:
    """Whether ``top``'s interval clears the next input's: words to follow "comes with ...".

    Empty where it clears every other input's interval (or no other input has one); else the
    inputs whose intervals reach ``top``'s, which a ranking of means does not separate from it.
    """
    mine = study.score(top, where, "final", metric)
    if mine.low is None:
        return ""
    reach = [
        k
        for k in kinds
        if k != top
        and (other := study.score(k, where, "final", metric)).high is not None
        and other.high >= mine.low
    ]
    if not reach:
        return ""
    names = and_list(reach)
    return (
        f", but its interval overlaps {'that' if len(reach) == 1 else 'those'} of {names}: a "
        "ranking of means, not a separation"
    )


def _points(delta: float) -> str:
    """A difference of two fractions in whole percentage points, signed: "+9", "-19", "0"."""
    v = round(delta * 100)
    return "0" if v == 0 else f"{v:+d}"


def _point_range(deltas: list[float]) -> str:
    """Differences in points as words: "3 to 17 points above", "-2 to +5 points from"."""
    lo, hi = round(min(deltas) * 100), round(max(deltas) * 100)
    span = f"{lo}" if lo == hi else f"{lo} to {hi}"
    if lo >= 0:
        return f"{span} points above"
    if hi <= 0:
        return f"{-hi if lo == hi else f'{-hi} to {-lo}'} points below"
    return f"{_points(lo / 100)} to {_points(hi / 100)} points from"


def _extremes(
    study: InputStudyResult, kinds: list[str], where: str, metric: str
) -> tuple[str, str]:
    """The inputs with the highest and the lowest final ``metric`` in ``where``."""

    def key(k: str) -> float:
        return study.estimate(k, where, "final", metric)

    return max(kinds, key=key), min(kinds, key=key)


def input_findings(study: InputStudyResult | None, rules: ClaimRules = ClaimRules()) -> str:
    """Chapter 11's reading of the network-input study's table (:func:`input_table`).

    The table gives every input's scores with their intervals; this reads them: which input
    leads and which trails in simulation and on the real presses (and whether the leader's
    interval clears the next one's), how far the best weights (chosen on D_val) lie from the
    final ones, which input the precision claim's own rule (final within ``precision_target``
    ± ``precision_tolerance``) accepts, and each input's real score minus its score on the
    simulated states of the same ContactRate. Says how to run the study when it has not run.
    """
    if study is None:
        return (
            "- The input study has not run here: `sfdqn input-study --preset "
            "companion` (about 5 minutes on the 2-core machine) fills this section."
        )
    _check(study, "study")
    kinds = list(study.kinds)
    passes = [k for k in kinds if _accepted(study.score(k, "sim", "final", "precision"), rules)]
    if study.num_steps is None:
        raise ValueError("inputs.num_steps is missing")
    n, steps = len(study.seeds), study.num_steps

    def est(k: str, where: str, metric: str, weights: str = "final") -> float:
        return study.estimate(k, where, weights, metric)

    top, low = _extremes(study, kinds, "sim", "precision")
    gains = [est(k, "sim", "precision", "best") - est(k, "sim", "precision") for k in kinds]
    real_top, real_low = _extremes(study, kinds, "real", "balanced_precision")
    plain_top = max(kinds, key=lambda k: est(k, "real", "precision"))
    lines = [
        f"- **In simulation** ({n} seeds each, M = {steps:,}): {top} leads the final paper "
        f"precision on D_test with {_pct(est(top, 'sim', 'precision'))}"
        + _apart(study, kinds, top, "sim", "precision")
        + f"; {low} trails with {_pct(est(low, 'sim', 'precision'))}. The best weights "
        f"(chosen on D_val) lie {_point_range(gains)} the final ones. The precision claim's "
        f"rule (final within {_pct(rules.precision_target)} "
        f"± {_pct(rules.precision_tolerance)}) accepts "
        + (
            ", ".join(
                k + (" (not a reading of the paper)" if k in _NOT_PAPER else "") for k in passes
            )
            if passes
            else "none of the inputs"
        )
        + ".",
        f"- **On the real presses** (final weights): {real_top} leads the class-balanced "
        f"precision (the mean of the per-class precisions) with "
        f"{_pct(est(real_top, 'real', 'balanced_precision'))}"
        + _apart(study, kinds, real_top, "real", "balanced_precision")
        + f"; {real_low} trails with {_pct(est(real_low, 'real', 'balanced_precision'))}. "
        + (
            f"The plain precision is led by {plain_top} "
            f"({_pct(est(plain_top, 'real', 'precision'))}): the two scores weigh the classes "
            "differently. "
            if plain_top != real_top
            else ""
        )
        + f"With {n} seed{'s' if n != 1 else ''} these are readings, not the goal's verdict: "
        "its rule asks for more seeds (chapter 12).",
    ]
    if all(study.summary[k].sets for k in kinds):
        gaps = {
            k: est(k, "real", "balanced_precision") - est(k, "simulated-real", "balanced_precision")
            for k in kinds
        }
        from sfdqn.experiments.transfer import TransferRules

        max_gap = TransferRules().max_gap  # the goal's own bound on the gap
        near = [k for k in kinds if gaps[k] >= -max_gap]
        semi_top, semi_low = _extremes(study, kinds, "semi-real", "balanced_precision")
        lines.append(
            "- **Real against simulated states of the same ContactRate** (the D_test state "
            "nearest each press; class-balanced, final weights), the real score minus the "
            "simulated one: "
            + ", ".join(f"{k} {_points(gaps[k])}" for k in kinds)
            + f" points; within {max_gap * 100:g} points of simulated (the goal's bound) or above "
            "it: "
            + (", ".join(near) if near else "none")
            + ". On the semi-real set (each press scaled toward and away from the real "
            f"background, which adds states below and above the band) {semi_top} leads with "
            f"{_pct(est(semi_top, 'semi-real', 'balanced_precision'))} and {semi_low} trails "
            f"with {_pct(est(semi_low, 'semi-real', 'balanced_precision'))}."
        )
    if "mask" in kinds:
        lines.append(
            "- Why the mask helps: its non-zero pixels are ContactRate itself (Eq. 1), so that "
            "input hands the network the very quantity the paper's rule of proper actions is "
            "defined on, free of the sensor's own background; the raw frame carries it only as "
            "a faint change of shading against one gel's look."
        )
    return "\n".join(lines)


def transfer_findings(
    study: InputStudyResult | None,
    real_rates: Any = None,
    reward: Any = None,
    rules: Any = None,
) -> str:
    """Chapter 12: the real-frame goal's verdict for each input of the longer input study.

    ``study`` is :func:`sfdqn.experiments.input_study.input_study`'s result over many seeds; each
    input is judged by :func:`sfdqn.experiments.transfer.transfer_verdict` with ``rules``
    (:class:`~sfdqn.experiments.transfer.TransferRules`, the defaults when None). Names the
    verdict, the seeds whose policy fails on the real presses outright (plain precision below
    a random policy's third) and what the default input is. With ``real_rates`` (the presses'
    ContactRates) and ``reward`` (the :class:`~sfdqn.config.RewardConfig` of the band), it also
    says how close the presses outside the band lie to its edges.
    """
    from sfdqn.experiments.transfer import TransferRules, TransferVerdict, transfer_verdict
    from sfdqn.networks import NetworkConfig

    rules = TransferRules() if rules is None else rules
    if study is None:
        return (
            "- The longer study has not run here: `sfdqn input-study --preset "
            "companion --kinds centred_mask disc --seeds 0 1 2 3 4 5 6 7 8 9` (about 7 minutes "
            "on the 2-core machine) fills this part."
        )
    from dataclasses import replace

    from sfdqn.metrics import BAND_CLASSES

    default = NetworkConfig().image_input
    other = "best" if rules.weights == "final" else "final"
    verdicts: dict[str, dict[str, TransferVerdict]] = {}  # kind -> weights -> verdict
    lines = []
    _check(study, "study")
    for kind in study.kinds:
        runs = study.runs.get(kind, ())
        out = transfer_verdict(runs, rules)
        verdicts[kind] = {rules.weights: out}
        scores = [r.scores(rules.weights) for r in runs]
        sim = [s.on("simulated-real") for s in scores]
        failed = [i for i, s in enumerate(scores) if s.precision < _RANDOM]
        if failed:
            rest = [i for i in range(len(runs)) if i not in failed]
            seeds = ", ".join(str(runs[i].seed) for i in failed)
            s_fail = float(np.mean([sim[i] for i in failed]))
            tail = (
                f" {len(failed)} of {len(runs)} seeds {'fails' if len(failed) == 1 else 'fail'} "
                f"on the real presses outright (plain precision below a random policy's "
                f"{_pct(_RANDOM)}: "
                f"seed{'s' if len(failed) != 1 else ''} {seeds}); on the simulated states of "
                f"the same ContactRate {'it scores' if len(failed) == 1 else 'they score'} "
                f"{_pct(s_fail)}"
                + (
                    f" against {_pct(float(np.mean([sim[i] for i in rest])))} for the others."
                    if rest
                    else "."
                )
            )
        else:
            tail = " No seed fails on the real presses outright."
        per_class = []
        for c in range(len(BAND_CLASSES)):
            values = [s.class_precision[c] for s in scores if s.class_precision[c] is not None]
            per_class.append(_pct(float(np.mean(values))) if values else "–")
        classes = ", ".join(f"{n} {p}" for n, p in zip(BAND_CLASSES, per_class, strict=True))
        has_other = all(other in r.real for r in runs)
        alt = transfer_verdict(runs, replace(rules, weights=other)) if has_other else None
        if alt is not None:
            verdicts[kind][other] = alt
        mark = " (the default, `NetworkConfig().image_input`)" if kind == default else ""
        plain = [float(s.precision) for s in scores]
        lines.append(
            f"- **{kind}**{mark}: {out.reading}. Per class on the real presses (mean over "
            f"seeds): {classes}; plain precision {_pct(float(np.mean(plain)))} (seeds "
            f"{_pct(min(plain))} to {_pct(max(plain))}).{tail}"
            + (
                f" A reading, not the verdict: with the {other} weights"
                + (" (chosen on the simulated D_val)" if other == "best" else "")
                + f", {alt.reading}."
                if alt is not None
                else ""
            )
        )
    if {"final", "best"} <= set(verdicts.get(default, {})):
        final, best = verdicts[default]["final"], verdicts[default]["best"]
        lines.append(
            f"- **What a hardware user should expect**: a policy on the default input "
            f"({INPUT_NAMES.get(default, default)}) scores a class-balanced precision of "
            f"{_pct(best.real.estimate)} on these presses with the weights chosen on the "
            f"simulated D_val, and {_pct(final.real.estimate)} with the final ones; "
            + (
                "the choice made on simulated data carries to the real presses, so deploy the "
                "weights chosen on D_val (read in-sample: these presses also chose the input). "
                if best.real.estimate >= final.real.estimate
                else "the choice made on simulated data does not carry to the real presses, and "
                "choosing the weights on these presses instead would score them in-sample. "
            )
            + (
                "It sees ContactRate and the joints and nothing of the contact's shape, so it "
                "cannot use the shape to choose between the two joints. An input that keeps the "
                "shape needs a simulated contact that looks like a real press, which this "
                "simulator's does not: that is what is still open."
                if default == "disc"
                else ""
            )
        )
    if real_rates is not None and reward is not None:
        rates = np.asarray(real_rates, dtype=np.float64)
        below = rates[rates < reward.cr_min]
        above = rates[rates > reward.cr_max]
        inside = len(rates) - len(below) - len(above)
        parts = []
        if len(below):
            parts.append(
                f"the {len(below)} below at ContactRate {below.min():.1f}-{below.max():.1f} "
                f"(bound {reward.cr_min:g})"
            )
        if len(above):
            parts.append(
                f"the {len(above)} above at {above.min():.1f}-{above.max():.1f} (bound "
                f"{reward.cr_max:g})"
            )
        steps = [1 / (3 * n) for n in (len(below), len(above)) if n]
        lines.append(
            f"- Read the scores with the real set's make-up in mind: the class-balanced precision "
            f"weighs the {len(below)} presses below and the {len(above)} above the band as much "
            f"as the {inside} in it, so one press moves a seed's score by up to "
            f"{max(steps):.2f}; "
            + " and ".join(parts)
            + ". The presses outside the band lie close to its edges, where a policy must tell "
            f"ContactRate 41 from 39. A constant action proper in the band scores a plain "
            f"precision of {_pct(inside / len(rates))} on this set and a class-balanced one of "
            f"{_pct(1 / sum(n > 0 for n in (len(below), inside, len(above))))}: a policy "
            "below that plain precision chooses worse than it inside the band, whatever its "
            "class-balanced score."
        )
    return "\n".join(lines)


def contact_location_findings(real: Any, sim: Any) -> str:
    """Chapter 11: where the real and the simulated contacts lie on the 48 x 64 image.

    ``real`` and ``sim`` are the (n, 2) mask centroids of
    :func:`sfdqn.experiments.input_study.contact_centroids`. Names both ranges and how many real
    presses lie outside the simulated range.
    """
    real, sim = np.asarray(real, dtype=np.float64), np.asarray(sim, dtype=np.float64)
    if len(real) == 0 or len(sim) == 0:
        return "- No contact to locate."
    lo, hi = sim.min(axis=0), sim.max(axis=0)
    outside = int(np.sum(np.any((real < lo) | (real > hi), axis=1)))
    return (
        f"- **Where the contacts lie** (the mask's centroid, row and column of the 48 x 64 "
        f"image): the {len(real)} real presses at rows {real[:, 0].min():.0f}-"
        f"{real[:, 0].max():.0f}, columns {real[:, 1].min():.0f}-{real[:, 1].max():.0f}; the "
        f"{len(sim):,} simulated states near the band at rows {lo[0]:.0f}-{hi[0]:.0f}, columns "
        f"{lo[1]:.0f}-{hi[1]:.0f}. {outside} of the {len(real)} real presses lie outside the "
        "simulated range: there the network reads a contact where it has never seen one, which "
        "the centred mask removes by construction."
    )


def _moves(kinds: list[str], before: InputStudyResult, after: InputStudyResult) -> str:
    """Each input's change of D_test's final precision and of its real class-balanced score."""

    def move(k: str, where: str, metric: str) -> str:
        return _points(
            after.estimate(k, where, "final", metric) - before.estimate(k, where, "final", metric)
        )

    return ", ".join(
        f"{k} {move(k, 'sim', 'precision')} / {move(k, 'real', 'balanced_precision')}"
        for k in kinds
    )


def sensor_findings(
    study: InputStudyResult | None,
    randomized: InputStudyResult | None,
    rules: ClaimRules = ClaimRules(),
) -> str:
    """Chapter 11: the input study on the randomised simulated sensor, beside the preset's.

    For each input both studies hold, how far the randomised sensor
    (:meth:`~sfdqn.sim.gelsight.GelSightConfig.randomized`) moves the final paper precision on
    D_test (each on its own simulated data) and the class-balanced precision on the real
    presses, in points; and its best real-frame score against the goal's. Empty where either is
    missing (the chapter shows the study's box, :data:`sfdqn.plotting.book.FULL_BOOK_STUDIES`).
    """
    if randomized is None or study is None:
        return ""
    _check(study, "study")
    _check(randomized, "randomized")
    kinds = [k for k in study.kinds if k in randomized.kinds]
    best = max(kinds, key=lambda k: randomized.estimate(k, "real", "final", "balanced_precision"))
    top = randomized.estimate(best, "real", "final", "balanced_precision")
    return "\n".join(
        [
            "- **Trained on the randomised sensor** (final weights; the table's \"randomised "
            "sensor\" rows), the change from the preset's sensor in points, D_test / real "
            "presses (class-balanced): " + _moves(kinds, study, randomized) + ".",
            f"- The best real-frame score with the randomised sensor comes with "
            f"{INPUT_NAMES.get(best, best)}: "
            f"{format_stored(randomized.score(best, 'real', 'final', 'balanced_precision'))}, "
            + (
                "at or above"
                if top >= rules.precision_target
                else f"{(rules.precision_target - top) * 100:.0f} points short of"
            )
            + f" the goal's {_pct(rules.precision_target)} ({len(randomized.seeds)} seeds: a "
            "reading, not the goal's verdict, which chapter 12 gives for the preset's "
            "sensor).",
        ]
    )


def image_only_findings(
    study: InputStudyResult | None,
    image_only: InputStudyResult | None,
    rules: ClaimRules = ClaimRules(),
) -> str:
    """Chapter 11: the input study's networks without their joint input, beside Fig. 5's.

    For each input both studies hold, how far dropping the joints moves the final paper
    precision on D_test and the class-balanced precision on the real presses, in points, and
    whether it helps or hurts the transfer for every input. Empty where the image-only study is
    missing (the chapter shows its box, :data:`sfdqn.plotting.book.FULL_BOOK_STUDIES`).
    """
    if image_only is None:
        return ""
    _check(image_only, "image_only")
    kinds = [k for k in image_only.kinds if study is not None and k in study.kinds]
    if not kinds:
        return "- The image-only study holds no input that the input study also holds."

    assert study is not None  # kinds is empty without it
    changes = [
        image_only.estimate(k, "real", "final", "balanced_precision")
        - study.estimate(k, "real", "final", "balanced_precision")
        for k in kinds
    ]
    verdict = (
        "dropping the joints helps the transfer"
        if min(changes) > _CLEAR_GAP
        else "dropping the joints hurts the transfer"
        if max(changes) < -_CLEAR_GAP
        else "the joints make no clear difference on the real presses"
        if max(abs(c) for c in changes) <= _CLEAR_GAP
        else "dropping the joints does not move the real presses' score the same way for "
        "every input"
    )
    accepted = [
        k
        for k in image_only.kinds
        if _accepted(image_only.score(k, "sim", "final", "precision"), rules)
    ]
    rule = (
        f" The precision claim's rule (final within {_pct(rules.precision_target)} ± "
        f"{_pct(rules.precision_tolerance)}) accepts the image-only " + ", ".join(accepted) + "."
        if accepted
        else ""
    )
    return (
        f"- **Without the joints** (`joint_units = 0`, {len(image_only.seeds)} seeds; the "
        'table\'s "image only" rows), the change from the network with them in points, '
        "D_test / real presses (class-balanced): "
        + _moves(kinds, study, image_only)
        + f". So {verdict}."
        + rule
    )


def input_answer(
    study: InputStudyResult | None,
    *,
    threshold: int | None = None,
    references: Mapping[str, Any] | None = None,
) -> str:
    """Chapter 11's short answer: a line each, the sections below read each in full.

    The inputs that lead in simulation and on the real presses, with their intervals
    (:func:`_leader`); with ``references``
    (:func:`sfdqn.experiments.real_frames.reference_scores` of the real presses) what the
    ContactRate rule, the best constant action and random score there, plain and class-balanced;
    and with ``threshold`` (the filter's, Sec. III-A) how far one grey level of it moves the
    real-frame scores (:func:`~sfdqn.experiments.input_study.edges.threshold_findings`). Where
    the study has not run, one line saying that it runs in the full book.
    """
    from sfdqn.experiments.input_study.edges import threshold_findings

    if study is None:
        return (
            "- The input study runs in the full book (`make book-full`); its section below says "
            "what it would add. This build shows the inputs themselves and where the real and "
            "the simulated contacts lie."
        )
    _check(study, "study")
    kinds = list(study.kinds)
    n = len(study.seeds)
    parts = [
        f"- **The input study** ({n} seed{'s' if n != 1 else ''} an input): in simulation "
        + _leader(study, kinds, "sim", "precision", "final precision on D_test")
        + "; on the real presses "
        + _leader(study, kinds, "real", "balanced_precision", "class-balanced precision")
        + ". Readings, not the goal's verdict (chapter 12)."
    ]
    if references is not None:
        rule, const, rand = (
            references[k] for k in ("contact-rate-rule", "best-constant", "random")
        )
        parts.append(
            "- **Against the references** on the same presses (plain / class-balanced "
            f"precision): the ContactRate rule {rule.precision:.2f} / "
            f"{rule.balanced_precision:.2f} (by construction: the label is that ContactRate), "
            f"the best constant action {const.precision:.2f} / {const.balanced_precision:.2f}, "
            f"random {rand.precision:.2f} / {rand.balanced_precision:.2f}; the inputs' plain "
            "precision is in the table of the first section."
        )
    moved = "" if threshold is None else threshold_findings(study, threshold, brief=True)
    if moved:
        parts.append(f"- {moved}")
    return "\n".join(parts)


def goal_answer(longer: InputStudyResult | None, rules: Any = None) -> str:
    """Chapter 12's short answer: the goal's verdict for each input of the ten-seed study.

    Each input judged by ``rules`` (:func:`sfdqn.experiments.transfer.transfer_verdict`;
    :func:`transfer_findings` reads it in full in the chapter's section), and the goal for the
    default input with the threshold filter moved, where the runs hold those scores (both
    halves since the study's version 7:
    :func:`~sfdqn.experiments.input_study.edges.goal_at_thresholds`). Where the
    study has not run, one line saying that it runs in the full book.
    """
    from sfdqn.experiments.input_study.edges import goal_at_thresholds
    from sfdqn.experiments.transfer import TransferRules, transfer_verdict
    from sfdqn.networks import NetworkConfig

    if longer is None:
        return (
            "- The ten-seed runs this chapter judges run in the full book (`make book-full`); "
            "the box below says what they would add."
        )
    _check(longer, "longer")
    rules = TransferRules() if rules is None else rules
    default = NetworkConfig().image_input
    verdicts = []
    for kind in longer.kinds:
        runs = longer.runs.get(kind, ())
        if not runs:
            continue
        out = transfer_verdict(runs, rules)
        mark = ", the default input" if kind == default else ""
        verdicts.append(
            f"{kind}{mark}: {out.verdict} (class-balanced {out.real.estimate:.2f} "
            f"[{out.real.low:.2f}, {out.real.high:.2f}] over {out.real.n} seeds)"
        )
    parts = []
    if verdicts:
        parts.append(
            f"- **The goal** (its rule written first, {rules.weights} weights): "
            + "; ".join(verdicts)
            + "."
        )
    moved = goal_at_thresholds(
        longer.runs.get(default, ()), rules.weights, rules.real_target, rules
    )
    if moved:
        parts.append(f"- For the default input ({default}): {moved[0].lower()}{moved[1:]}")
    return "\n".join(parts)


def _leader(study: InputStudyResult, kinds: list[str], where: str, metric: str, name: str) -> str:
    """The words "the highest <name> comes with <input> (<interval>)", and what reaches it."""
    top = max(kinds, key=lambda k: study.estimate(k, where, "final", metric))
    return (
        f"the highest {name} comes with {INPUT_NAMES.get(top, top)} "
        f"({format_stored(study.score(top, where, 'final', metric))})"
        + _apart(study, kinds, top, where, metric)
    )
