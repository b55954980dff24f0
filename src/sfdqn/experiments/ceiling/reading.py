"""The lookahead study in words: what Eq. 2's greedy policy scores on the paper's metric.

The study estimates, on a stratified subset of D_test's states, the paper precision of the
policy greedy in Q of Eq. 2 with the one-step oracle after the first action. Its Q is a lower
bound on Q*, but the precision of the actions greedy in it is not a bound either way on the
precision of the actions greedy in Q*: an estimate, from the states it rests on;
:func:`lookahead_interval` gives its bootstrap interval over those states.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments.ceiling.result import CeilingResult, CeilingState
from sfdqn.experiments.reading import compare_words, final_interval
from sfdqn.intervals import CONFIDENCE, N_RESAMPLES, Interval, format_interval, format_value
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.experiments.results import Results

__all__ = [
    "ceiling_cost",
    "ceiling_findings",
    "ceiling_tables",
    "lookahead_interval",
    "more_states_findings",
    "network_final",
    "open_tie_bracket",
    "open_tie_span",
    "open_tie_words",
]

_CLASSES = ("below", "in", "above")


_OPEN_TIES = ("random", "against", "for")
"""How :func:`lookahead_interval` reads the decisions the rollouts leave open."""


def _greedy_set(state: CeilingState, open_ties: str) -> set[int]:
    """A state's Eq. 2-greedy set, its open near-ties decided as ``open_ties`` says."""
    chosen = set(state.strict)
    if open_ties == "random":
        return chosen
    if state.open_ties is None:
        raise ValueError(
            "open_ties other than 'random' needs each state's open near-ties, which only a study "
            "that refines near-ties stores (sfdqn lookahead)"
        )
    near, right = set(state.open_ties), set(state.paper)
    if open_ties == "against":  # the right ones out, the wrong ones in
        return (chosen - (near & right)) | (near - right)
    return (chosen - (near - right)) | (near & right)


def lookahead_interval(
    ceiling: CeilingResult,
    seed: int = 0,
    n_resamples: int = N_RESAMPLES,
    open_ties: str = "random",
) -> Interval:
    r"""The lookahead estimate's paper precision (ties broken at random) with its interval.

    Per studied state the expected hit of a uniform choice among the Eq. 2-greedy near-ties,
    :math:`|G_{strict} \cap G_{paper}| / |G_{strict}|`; the estimate is
    :math:`\sum_k w_k \bar h_k` over the band classes with D_test's class shares :math:`w_k`
    (the study's own ``eq2_greedy.paper.expected.precision``). The interval is a stratified
    percentile bootstrap: the states of each class resampled within it (the subset is drawn per
    class), ``n_resamples`` times from the generator ``rng(seed, "findings/lookahead")``. With
    a few states a class it is wide, and honestly so: it is the uncertainty of the states
    studied, not of the rollouts' noise.

    ``open_ties`` reads the decisions the rollouts leave open (each state's near-ties,
    :attr:`CeilingState.open_ties`): ``"random"`` as the rollouts' means put them (the study's
    estimate); ``"against"`` every open decision against the paper's rule (a near-tie the rule
    counts right out of the greedy set, one it counts wrong in), ``"for"`` every one for it.
    The two bound what the open decisions could do to the estimate (the ratio
    :math:`|G \cap G_{paper}| / |G|` falls with each right action out and each wrong one in).

    Raises:
        ValueError: A class that D_test holds has no studied state (no estimate); ``open_ties``
            is not one of ``random``, ``against``, ``for``, or is not ``random`` for a study
            that stored no open near-ties.
    """
    if open_ties not in _OPEN_TIES:
        raise ValueError(f"open_ties must be one of {_OPEN_TIES}, got {open_ties!r}")
    hits: dict[str, list[float]] = {k: [] for k in _CLASSES}
    for state in ceiling.states:
        chosen = _greedy_set(state, open_ties)
        hits[state.band_class].append(
            len(chosen & set(state.paper)) / len(chosen) if chosen else 0.0
        )
    weights = np.array([float(ceiling.test_class_shares[k]) for k in _CLASSES])
    per = [np.asarray(hits[k], dtype=np.float64) for k in _CLASSES]
    for k, w, h in zip(_CLASSES, weights, per, strict=True):
        if w > 0 and h.size == 0:
            raise ValueError(f"no studied state in the class {k!r}, which D_test holds")
    live = [(w, h) for w, h in zip(weights, per, strict=True) if h.size]
    estimate = float(sum(w * h.mean() for w, h in live) / sum(w for w, _ in live))
    n = sum(h.size for _, h in live)
    if n < 2:
        return Interval(estimate, float("nan"), float("nan"), n, CONFIDENCE)
    gen = rng(seed, "findings/lookahead")
    boot = np.zeros(n_resamples)
    for w, h in live:
        idx = gen.integers(0, h.size, size=(n_resamples, h.size))
        boot += w * h[idx].mean(axis=1)
    boot /= sum(w for w, _ in live)
    tail = (1.0 - CONFIDENCE) / 2
    low, high = np.quantile(boot, [tail, 1.0 - tail])
    return Interval(estimate, float(low), float(high), n, CONFIDENCE)


def open_tie_bracket(ceiling: CeilingResult) -> tuple[Interval, Interval] | None:
    """The estimate with every open near-tie against the paper's rule, and with every one for it.

    Each with its interval over the states (:func:`lookahead_interval`); together, from the
    first's low end to the second's high end, the estimate's interval over the states and the
    decisions the rollouts leave open. None where the study stored no open near-ties (the
    book's 16 states) or where none is open.
    """
    if not isinstance(ceiling, CeilingResult):
        raise TypeError(f"ceiling must be a CeilingResult, got {type(ceiling).__name__}")
    if any(s.open_ties is None for s in ceiling.states) or not any(
        s.open_ties for s in ceiling.states
    ):
        return None
    return lookahead_interval(ceiling, open_ties="against"), lookahead_interval(
        ceiling, open_ties="for"
    )


def open_tie_span(ceiling: CeilingResult) -> tuple[float, float] | None:
    """The estimate's span over the states and the open near-ties together.

    From the low end of :func:`open_tie_bracket`'s "against" interval to the high end of its
    "for" interval; None without both.
    """
    return _span(open_tie_bracket(ceiling))


def _span(bracket: tuple[Interval, Interval] | None) -> tuple[float, float] | None:
    """From the low end of a bracket's "against" interval to the high end of its "for" one."""
    if bracket is None or not (bracket[0].has_interval and bracket[1].has_interval):
        return None
    return bracket[0].low, bracket[1].high


def open_tie_words(ceiling: CeilingResult) -> str:
    """`` (with its N open near-tie decisions ..., X to Y over the states)``, or empty.

    The clause that follows the estimate's interval wherever a reading quotes it
    (:func:`open_tie_span`); empty where the study stored no open near-ties or none is open.
    """
    span = open_tie_span(ceiling)
    if span is None:
        return ""
    n = sum(len(s.open_ties or ()) for s in ceiling.states)
    return (
        f" (with its {n} open near-tie decisions all against or all for the paper's rule, "
        f"{_pct1(span[0])} to {_pct1(span[1])} over the states)"
    )


def _pct(x: float | None) -> str:
    return format_value(x, digits=0)


def _pct1(x: float) -> str:
    return format_value(x, digits=1)


def network_final(results: Results | None, name: str) -> Interval | None:
    """The 2-conv network's final precision in ``results``, or None without it.

    ``name`` names the bootstrap's generator (:func:`~sfdqn.experiments.reading.final_interval`).
    """
    if results is None or "shallow" not in results.learning_curves:
        return None
    return final_interval(results.learning_curves["shallow"].precision, name)


def ceiling_findings(ceiling: CeilingResult | None, results: Results | None = None) -> str:
    """Chapter 9: what Eq. 2's greedy policy scores on the paper's metric (the lookahead).

    ``results`` (:func:`sfdqn.reproduce.reproduce`'s, for the 2-conv network's final precision
    beside it) is optional. Empty without a ceiling.
    """
    if ceiling is None:
        return ""
    if not isinstance(ceiling, CeilingResult):
        raise TypeError(f"ceiling must be a CeilingResult, got {type(ceiling).__name__}")
    greedy = ceiling.paper
    exp, best, worst = greedy.expected, greedy.best, greedy.worst
    cls = exp.class_precision
    counts = ceiling.subset_class_counts
    cc = ceiling.config
    gaps = ceiling.in_band_gaps
    ties = ceiling.strict_set_size.class_precision.get("in")  # mean tied actions
    share = ceiling.share_for_target
    solve = share.solves.get("expected")
    n = ceiling.num_states
    text = (
        f"- **The lookahead estimate** of the Eq. 2-greedy precision (its Q a lower bound on "
        f"Q*, the oracle after the first action). Q(s, a) "
        f"of Eq. 2 (gamma = {cc.gamma:g}) by the "
        f"simulator's own rollouts: {n} exact D_test states ({counts['below']} below, "
        f"{counts['in']} in, {counts['above']} above the band, weighted back by D_test's class "
        f"shares), each action followed by the one-step oracle for {cc.horizon} steps "
        f"(truncation bound {ceiling.truncation_bound:.2f}), {cc.rollouts} camera-noise "
        f"rollouts shared by the 9 actions. Its greedy policy, ties within eps = {cc.eps:g} "
        f"broken at random, scores {format_interval(lookahead_interval(ceiling), digits=0)} "
        f"on the paper's metric (a stratified bootstrap over the {n} states; best "
        f"tie-breaking {_pct(best.precision)}, worst {_pct(worst.precision)}): "
        f"{_pct(cls.get('below'))} below the band, {_pct(cls.get('above'))} above it, "
        f"{_pct(cls.get('in'))} in it."
    )
    if gaps.values:
        text += (
            f" In the band the best 'unchanged' action is within eps of the best action for "
            f"{_pct(gaps.share_within_eps)} of the states (median gap "
            f"{gaps.median:.2f}): Eq. 2 never asks to move there, but it does not prefer "
            "staying still either"
        )
        if ties is not None:
            text += f" ({ties:.1f} actions tie on average)"
        text += "."
    if solve is not None and solve.share is not None:
        text += (
            f" With that in-band precision a policy perfect outside the band reaches "
            f"{_pct(share.target)} only if at most {_pct(solve.share)} of the test states "
            f"are in the band; D_test has {_pct(share.test_in_band_share)}."
        )
    net = network_final(results, "ceiling/shallow")
    if net is not None:
        text += (
            f" The 2-conv network's final precision, {format_interval(net, digits=0)}, is "
            f"{compare_words(net, exp.precision)} this estimate."
        )
    if counts["in"] < 30:
        text += (
            f" With {counts['in']} in-band states the in-band figure is a coarse estimate "
            "(`CeilingConfig.states_per_class` sets the subset)."
        )
    return text


def ceiling_tables(
    ceiling: CeilingResult,
) -> tuple[list[dict[str, object]], list[dict[str, object]]]:
    """Chapter 9's two tables of the ceiling: the Eq. 2-greedy policy, and the references.

    The first: per rule (paper's, true) and tie-breaking, the precision overall and per band
    class; the second: per reference policy, its precision on the strict, true and paper sets.
    """
    greedy = [
        {"judged by": label, "ties broken": name, "precision": scores.precision}
        | {k: scores.class_precision[k] for k in ("below", "in", "above")}
        for label, ties in ceiling.eq2_greedy.items()
        for name, scores in (
            ("expected", ties.expected),
            ("best", ties.best),
            ("worst", ties.worst),
        )
    ]
    references = [
        {"policy": name} | {f"{metric} precision": v.precision for metric, v in ref.items()}
        for name, ref in ceiling.references.items()
    ]
    return greedy, references


def ceiling_cost(ceiling: CeilingResult) -> str:
    """What the study cost: its states, rollouts and seconds."""
    cost = ceiling.cost
    return (
        f"{ceiling.num_states} states, {cost.rollouts} rollouts: "
        f"{cost.q_cpu_seconds:.0f} s of CPU for Q, {cost.recollect_seconds:.0f} s to "
        "collect again"
    )


def more_states_findings(wide: CeilingResult, book: CeilingResult, target: float = 0.8) -> str:
    """The long lookahead (``sfdqn lookahead``) read against the book's: chapter 9.

    Both estimates with their intervals over states (:func:`lookahead_interval`), how much
    narrower the larger sample's is, whether the two agree (their intervals overlap), where
    the larger one lies against ``target`` (the paper's 80 %), and the decisions the rollouts
    do not settle (a near-tie within two standard errors of ``eps``): how many states got more
    rollouts for them, what that changed, and how many stay close.

    Raises:
        TypeError: ``wide`` or ``book`` is not a :class:`CeilingResult`.
    """
    for name, value in (("wide", wide), ("book", book)):
        if not isinstance(value, CeilingResult):
            raise TypeError(f"{name} must be a CeilingResult, got {type(value).__name__}")
    many, few = lookahead_interval(wide), lookahead_interval(book)
    counts = wide.subset_class_counts
    text = (
        f"On {wide.num_states} of D_test's {wide.num_test_states} distinct states "
        f"({counts['below']} below, {counts['in']} in and {counts['above']} above the band, "
        f"weighted back by D_test's class shares), the lookahead estimate of Eq. 2's greedy "
        f"policy scores {format_interval(many)} on the paper's metric with ties broken at "
        f"random, against {format_interval(few)} on the book's {book.num_states} states "
        "(each interval over the states alone: the rollouts' noise is not in it)"
    )
    if many.has_interval and few.has_interval:
        text += (
            f": the interval is {100 * many.width:.0f} points wide instead of {100 * few.width:.0f}"
        )
        agree = many.low <= few.high and few.low <= many.high
        if agree:
            text += ", and the two agree (their intervals overlap). "
        else:
            text += (
                f", and the two do not agree (their intervals are apart): the book's "
                f"{book.num_states} states are not a fair sample of D_test"
                + (
                    f", or their {book.config.rollouts} rollouts against "
                    f"{wide.config.rollouts} differ too much"
                    if book.config.rollouts != wide.config.rollouts
                    else ""
                )
                + ". "
            )
    else:
        text += ". "
    if not many.has_interval:
        text += (
            "It has no interval (too few states), so it cannot be read against the paper's "
            f"{_pct(target)}."
        )
    elif many.high < target:
        text += (
            f"Its interval lies below the paper's {_pct(target)}: on D_test this estimate of "
            "Eq. 2's greedy policy, ties broken at random, stays below it (an estimate, not a "
            "bound: the oracle acts after the first action), and only if every tie went to the "
            f"action the paper's rule counts right would it score "
            f"{_pct(wide.paper.best.precision)}."
        )
    elif many.low > target:
        text += f"Its interval lies above the paper's {_pct(target)}."
    else:
        text += f"Its interval reaches the paper's {_pct(target)}: the states cannot settle it."
    close = wide.monte_carlo.decisions_within_2se_of_eps
    ties = wide.ties
    if ties is not None and ties.states:
        before = ties.paper_expected_before
        moved = (
            ""
            if before is None
            else f"; the estimate was {format_value(before, digits=1)} before them and is "
            f"{format_value(many.estimate, digits=1)} after"
        )
        text += (
            f" After {ties.first_rollouts} rollouts, {ties.states} of the {wide.num_states} "
            f"states held a near-tie within two standard errors of eps ({ties.decisions_before} "
            f"decisions); they got {ties.rollouts} rollouts each, which settled "
            f"{max(0, ties.decisions_before - close)} of those decisions and changed the Eq. "
            f"2-greedy set of {ties.states_changed} states{moved}."
        )
        if close:
            text += (
                f" {close} decisions (a state and an action) remain within two standard errors "
                "of eps after them: still more rollouts could move those."
            )
            bracket = open_tie_bracket(wide)
            if bracket is not None:
                against, for_ = bracket
                text += (
                    f" Were every one of them decided against the paper's rule, the estimate "
                    f"would be {format_interval(against)}; were every one decided for it, "
                    f"{format_interval(for_)}."
                )
                span = _span(bracket)
                if span is not None:
                    text += (
                        " Over the states and these open decisions together, it lies in "
                        f"[{_pct1(span[0])}, {_pct1(span[1])}]"
                        + (
                            f", below the paper's {_pct(target)}."
                            if span[1] < target
                            else f", which reaches the paper's {_pct(target)}."
                        )
                    )
        else:
            text += " No decision remains within two standard errors of eps."
    elif close:
        text += (
            f" {close} decisions (a state and an action) on the {wide.num_states} states lie "
            f"within two standard errors of eps ({wide.config.rollouts} rollouts each): more "
            "rollouts would settle them, which this study did not run."
        )
    return text
