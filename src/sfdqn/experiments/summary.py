"""What the book's studies say together: the introduction's bottom line, chapter 8's opening.

:func:`bottom_line` opens the introduction (with :func:`at_a_glance`, its figure's numbers)
and :func:`deviation_findings` opens chapter 8; chapter 9's answers live in
:mod:`sfdqn.experiments.why_reading`. Each reads the typed results of
:func:`sfdqn.reproduce.reproduce` (:class:`~sfdqn.experiments.results.Results`: each section its
study's result).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.claims.rules import ClaimRules
from sfdqn.experiments.ceiling import CeilingResult, lookahead_interval, open_tie_words
from sfdqn.experiments.closed_loop import ClosedLoopRow, closed_loop_pairs
from sfdqn.experiments.input_study.edges import goal_at_thresholds
from sfdqn.experiments.input_study.reading import INPUT_NAMES
from sfdqn.experiments.input_study.result import InputStudyResult
from sfdqn.experiments.reading import (
    final_interval,
    model_label,
    ordered_models,
)
from sfdqn.experiments.reading import whole_interval as _iv
from sfdqn.experiments.reading import whole_percent as _pct
from sfdqn.experiments.tabular import CLEAR_GAP as _CLEAR_GAP
from sfdqn.experiments.why_reading import fitted_row
from sfdqn.intervals import Interval, bootstrap_interval, paired_bootstrap_interval
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.experiments.results import Results

__all__ = [
    "AtAGlance",
    "at_a_glance",
    "bottom_line",
    "deviation_findings",
]


_DEGENERATE_NO_CONTACT = 0.5
"""A dataset most of whose units have no contact is called degenerate in the text: its precision
is mostly a judgement of states where the sensor touches nothing."""


def deviation_findings(results: Results) -> str:
    """Chapter 8: what the ablations and the offline alternatives did to precision."""
    lines = []
    for label, row in results.ablations.items():
        runs = row.runs
        if not len(runs.seeds):
            continue
        note = ""
        if row.share_no_contact > _DEGENERATE_NO_CONTACT:
            note = (
                f" on degenerate data ({_pct(row.share_no_contact)} of units without "
                f"contact, {row.unsafe} unsafe contacts): a precision on such data says "
                "little about following a surface"
            )
        lines.append(
            f"- {label}: in-band share of the data {_pct(row.share_in_band)}; best "
            f"(chosen on D_val) {_pct(float(np.mean(runs.best_precision)))}, final "
            f"{_pct(float(np.mean(runs.final_precision)))}, final true precision "
            f"{_pct(float(np.mean(runs.final_true_precision)))} (means over {len(runs.seeds)} "
            f"seeds){note}."
        )
    scaling = results.input_scaling
    if {"standardised (default)", "raw inputs"} <= set(scaling):
        s, r = scaling["standardised (default)"], scaling["raw inputs"]
        lines.append(
            f"- Input standardisation: final precision "
            f"{_pct(float(np.mean(s.runs.final_precision)))} with it, "
            f"{_pct(float(np.mean(r.runs.final_precision)))} on raw inputs, whose greedy policy "
            f"uses {np.mean(r.greedy_actions_used):.1f} actions on average against "
            f"{np.mean(s.greedy_actions_used):.1f}."
        )
    alts = results.offline_alternatives
    if alts:
        parts = []
        for name, c in alts.items():
            iv = final_interval(c.precision, f"alt/{name}")
            parts.append(f"{name} {_iv(iv)}")
        lines.append(
            "- Offline alternatives, final paper precision over the ablation seeds: "
            + "; ".join(parts)
            + "."
        )
    return "\n".join(lines) if lines else "- No ablations in these results."


@dataclass(frozen=True)
class AtAGlance:
    """The bottom line's numbers, for the introduction's figure.

    Attributes:
        precision: Model label ("2-conv", "10-conv") -> its final paper precision with its
            interval over seeds (:func:`~sfdqn.experiments.reading.final_interval`).
        floors: The best constant action's and a random policy's precision on D_test.
        closed_loop: Controller -> its share of steps in the band on the unseen surfaces,
            every controller on the same (surface, world) runs as the first SFDQN model, with
            its 95 % bootstrap interval over those runs.
    """

    precision: Mapping[str, Interval]
    floors: Mapping[str, float]
    closed_loop: Mapping[str, Interval]


def at_a_glance(results: Results) -> AtAGlance:
    """:class:`AtAGlance` from the results of :func:`sfdqn.reproduce.reproduce`.

    Raises:
        ValueError: ``results`` holds no learning curves.
    """
    curves = results.learning_curves
    if not curves:
        raise ValueError("results.learning_curves is empty")
    precision = {
        model_label(m): final_interval(curves[m].precision, f"final/{m}")
        for m in ordered_models(curves)
    }
    refs = results.references
    floors = {"best constant action": refs.constant, "random policy": refs.random}
    loop = {  # "SFDQN (shallow)" -> "SFDQN 2-conv", as the precision's labels
        (
            f"SFDQN {model_label(name.removeprefix('SFDQN (').removesuffix(')'))}"
            if name.startswith("SFDQN")
            else name
        ): share
        for name, share in _unseen_share_intervals(results.closed_loop.rows).items()
    }
    return AtAGlance(precision, floors, loop)


def _unseen_runs(rows: Sequence[ClosedLoopRow]) -> dict[str, NDArray[np.float64]]:
    """Each controller's share in band per (surface, world) run on the unseen surfaces.

    Each SFDQN model (2-conv first) on its runs paired with the proportional controller's, then
    the proportional controller and the behaviour policy on the first model's runs; empty
    without SFDQN runs or unseen surfaces.
    """
    sfdqn = sorted(
        {r.controller for r in rows if r.controller.startswith("SFDQN")},
        key=lambda n: ("deep" in n, n),  # the 2-conv model first
    )
    unseen = sorted({r.surface for r in rows} - {"flat"})
    if not sfdqn or not unseen:
        return {}
    out = {name: closed_loop_pairs(rows, name, "proportional", unseen)[0] for name in sfdqn}
    for ref in ("proportional", "behaviour policy"):
        out[ref] = closed_loop_pairs(rows, sfdqn[0], ref, unseen)[1]
    return out


def _unseen_shares(rows: Sequence[ClosedLoopRow]) -> dict[str, float]:
    """Each controller's mean share in band over its unseen-surface runs (:func:`_unseen_runs`)."""
    return {name: float(np.mean(v)) for name, v in _unseen_runs(rows).items()}


def _unseen_share_intervals(rows: Sequence[ClosedLoopRow]) -> dict[str, Interval]:
    """:func:`_unseen_shares` with each share's 95 % bootstrap interval over the paired runs."""
    return {
        name: bootstrap_interval(v, rng(0, f"at-a-glance/{name}"))
        for name, v in _unseen_runs(rows).items()
    }


def _unseen_gaps(rows: Sequence[ClosedLoopRow]) -> dict[str, Interval]:
    """Each SFDQN model's share in band minus the proportional controller's, unseen surfaces.

    Paired by (surface, world) run, with its 95 % bootstrap interval over the runs.
    """
    unseen = sorted({r.surface for r in rows} - {"flat"})
    out = {}
    for name in sorted({r.controller for r in rows if r.controller.startswith("SFDQN")}):
        a, b = closed_loop_pairs(rows, name, "proportional", unseen)
        out[name] = paired_bootstrap_interval(a, b, rng(0, f"bottom-line/{name}/proportional"))
    return out


def bottom_line(
    results: Results,
    table: list[dict[str, str]],
    inputs: InputStudyResult | None = None,
    transfer: InputStudyResult | None = None,
    lookahead: CeilingResult | None = None,
    rules: ClaimRules = ClaimRules(),
) -> str:
    """The introduction's bottom line, from the results and the claims table.

    The headline "is not" reproduced where every model's final interval lies below the
    precision claim's own bound (``rules``: ``precision_target`` less ``precision_tolerance``).

    With ``inputs`` (:func:`sfdqn.experiments.input_study.stored_input_study`, when it has run), a
    sentence on what the thresholded mask as the network's input changes; with ``transfer``
    (the longer input study of chapter 12's goal, when it has run and holds the default input),
    the goal's verdict for ``NetworkConfig()``'s default input
    (:func:`sfdqn.experiments.transfer.transfer_verdict`); with ``lookahead`` (the long
    lookahead study, :func:`~sfdqn.experiments.ceiling.stored_lookahead`, where it has run) its
    estimate instead of the book's 16 states.
    """
    verdicts = [row["verdict"] for row in table if not row["claim"].startswith("reading")]
    testable = [v for v in verdicts if v != "not testable in simulation"]
    reproduced = sum(v == "reproduced" for v in testable)
    headline = all(
        final_interval(c.precision, f"final/{m}").high
        < rules.precision_target - rules.precision_tolerance
        for m, c in results.learning_curves.items()
    )
    refs = results.references
    parts = []
    for model in ordered_models(results.learning_curves):
        c = results.learning_curves[model]
        iv = final_interval(c.precision, f"final/{model}")
        parts.append(f"the {model_label(model)} model ends at {_iv(iv)}")
    text = (
        f"**Bottom line.** Of the {len(testable)} rows of the claims table that a simulation can "
        f"test (a claim per model counts once per model), {reproduced} "
        f"{'is' if reproduced == 1 else 'are'} reproduced here. The headline, '80 % of the "
        f"actions are proper', {'is not' if headline else 'may be'}: {', '.join(parts)} (95 % "
        f"intervals over seeds), against {_pct(refs.constant)} for the best single action "
        f"repeated everywhere and {_pct(refs.random)} for a random policy."
    )
    shares = _unseen_shares(results.closed_loop.rows)
    if shares:
        gaps = _unseen_gaps(results.closed_loop.rows)
        names = [n for n in shares if n.startswith("SFDQN")]
        kept = [f"{n} {_pct(shares[n])}" for n in names]
        apart = " and ".join(
            f"{100 * gaps[n].estimate:+.0f} [{100 * gaps[n].low:+.0f}, {100 * gaps[n].high:+.0f}]"
            for n in names
        )
        text += (
            f" In closed loop on unseen surfaces, the share of steps in the contact band is "
            f"{' and '.join(kept)}, against {_pct(shares['proportional'])} for a proportional "
            f"controller (the strongest simple rule on the same ContactRate; paired on the same "
            f"runs, {apart} points) and {_pct(shares['behaviour policy'])} for the behaviour "
            "policy."
        )
    fitted = fitted_row(results)
    if fitted is not None:
        finals = [
            final_interval(c.precision, f"final/{m}").estimate
            for m, c in results.learning_curves.items()
        ]
        above = fitted.precision > max(finals) + _CLEAR_GAP
        text += (
            f" A table of Q over ContactRate bins, fitted on the same data with the same Eq. 2 "
            f"and discount, ends at {_pct(fitted.precision)} (chapter 9): "
            + (
                "what the data and the objective allow is not what the networks learn."
                if above
                else "no more than the networks reach."
            )
        )
    ceiling = results.ceiling if lookahead is None else lookahead
    text += (
        f" A lookahead estimate of Eq. 2's greedy policy (Q by simulator rollouts from "
        f"{ceiling.num_states} exact D_test states with the oracle after the first action: its "
        f"Q a lower bound on Q*, its interval over those states) scores "
        f"{_iv(lookahead_interval(ceiling))} on the paper's metric when it breaks "
        f"its ties at random{open_tie_words(ceiling)}: inside the band Eq. 2 pays moving and "
        "staying alike, and the paper counts only staying."
    )
    real_frames = results.real_frames
    balanced = real_frames.real_balanced()
    if balanced:
        real_refs = real_frames.references["real"]
        text += (
            f" On the 48 real GelSight presses the highest class-balanced precision of a "
            f"trained policy is {_pct(max(balanced))}, against "
            f"{_pct(real_refs.random.balanced_precision)} for a random policy or a single action "
            f"and {_pct(real_refs.contact_rate_rule.balanced_precision)} for the rule that reads "
            "the press's ContactRate (chapter 12; the presses also chose the threshold and "
            "the optics, so these scores are in-sample)."
        )
    if inputs is not None and inputs.has(("raw", "mask")):
        est = inputs.estimate

        text += (
            " Read as the thresholded mask instead of the gray frame, the paper's \"preprocessed "
            f'image" lifts the 2-conv network from {_pct(est("raw", "sim", "final", "precision"))}'
            f" to {_pct(est('mask', 'sim', 'final', 'precision'))} final and "
            f"{_pct(est('mask', 'sim', 'best', 'precision'))} with the weights chosen on D_val, "
            "and scores "
            f"{_pct(est('mask', 'real', 'final', 'balanced_precision'))} class-balanced on the "
            f"real presses ({len(inputs.seeds)} seeds, chapter 11)."
        )
    if transfer is not None:
        from sfdqn.experiments.transfer import TransferRules, transfer_verdict
        from sfdqn.networks import NetworkConfig

        default, goal = NetworkConfig().image_input, TransferRules()
        if default in transfer.kinds:
            out = transfer_verdict(transfer.runs.get(default, ()), goal)
            real = out.real
            verdict = {
                "met on average": "met on average, its interval reaching below it",
                "too few seeds": "not judged (too few seeds)",
            }.get(out.verdict, out.verdict)
            text += (
                f" For a real sensor, the default input ({INPUT_NAMES.get(default, default)}) "
                f"scores {real.estimate:.2f} [{real.low:.2f}, {real.high:.2f}] "
                f"class-balanced on the real presses over {real.n} seeds, "
                f"{out.simulated.estimate:.2f} on simulated states of the same ContactRate: "
                f"the goal of at least {goal.real_target:g} is {verdict} (chapter 12's rule)."
            )
            runs = transfer.runs.get(default, ())
            moved = goal_at_thresholds(runs, goal.weights, goal.real_target)  # the whole: ch. 12
            text += f" {moved}" if moved else ""
            if runs and "real" in real_frames.references:
                plain = [float(r.scores(goal.weights).precision) for r in runs]
                real_refs = real_frames.references["real"]
                text += (
                    f" Its plain precision there is {_pct(float(np.mean(plain)))}, against "
                    f"{_pct(real_refs.best_constant.precision)} for the best constant action and "
                    f"{_pct(real_refs.contact_rate_rule.precision)} for the rule that reads the "
                    "press's ContactRate"
                    + (
                        ", which the disc draws: a hand-made contact-area feature, not the "
                        "paper's end-to-end reading"
                        if default == "disc"
                        else ""
                    )
                    + "; the presses also shaped the inputs, so the score is in-sample."
                )
    return text
