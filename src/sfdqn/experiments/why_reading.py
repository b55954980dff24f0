"""Chapter 9's answers: which of objective, representation, data and learner the gap is in.

:func:`gap_answer` opens chapter 9 (where the gap to the paper's ~80 % lies, line by line, each
line from its own study) and :func:`why_findings` closes it (the tabular learner and the
lookahead estimate). Both read the typed results of :func:`sfdqn.reproduce.reproduce`
(:class:`~sfdqn.experiments.results.Results`); :func:`tabular_reading_lines` and
:func:`fitted_row` are shared with the introduction's bottom line
(:mod:`sfdqn.experiments.summary`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments.ceiling import (
    CeilingResult,
    lookahead_interval,
    open_tie_span,
    open_tie_words,
)
from sfdqn.experiments.conditions_map import PAPER_PRECISION, cell_label, control_line
from sfdqn.experiments.input_study.result import InputStudyResult
from sfdqn.experiments.map_results import MapClosedLoopResult
from sfdqn.experiments.reading import final_interval
from sfdqn.experiments.reading import whole_interval as _iv
from sfdqn.experiments.reading import whole_percent as _pct
from sfdqn.experiments.tabular import CLEAR_GAP as _CLEAR_GAP
from sfdqn.experiments.tabular import TabularConfig, TabularRow
from sfdqn.experiments.tabular_reading import tabular_lines
from sfdqn.intervals import CONFIDENCE, Interval, format_interval

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.experiments.results import Results

__all__ = [
    "data_line",
    "fitted_row",
    "gap_answer",
    "map_answer",
    "tabular_reading_lines",
    "why_findings",
]


_TABLE_WIDTH = TabularConfig().bin_width
"""The tabular learner's default bin width: the row the deviation text reads."""


def tabular_reading_lines(results: Results) -> list[str]:
    """The tabular reading (``tabular_reading.tabular_lines``) against the 2-conv network."""
    curves = results.learning_curves
    if not results.tabular.rows or "shallow" not in curves:
        return []
    return tabular_lines(results.tabular, curves["shallow"].precision)


def why_findings(results: Results, lookahead: CeilingResult | None = None) -> str:
    """Chapter 9's closing reading: the tabular learner and the lookahead estimate.

    The tabular learner is read against the network; the lookahead estimate of the Eq. 2-greedy
    precision is named an estimate (its Q a lower bound on Q*), with the number of states it
    rests on: the long study's (``lookahead``,
    :func:`~sfdqn.experiments.ceiling.stored_lookahead`) where it has run, the book's 16 states
    otherwise.
    """
    lines = tabular_reading_lines(results)
    ceiling = results.ceiling if lookahead is None else lookahead
    exp = ceiling.paper.expected
    lines.append(
        f"- The lookahead estimate ({ceiling.num_states} exact D_test states; its Q a lower "
        f"bound on Q*, the oracle after the first action; its interval a stratified bootstrap "
        f"over the states): the Eq. 2-greedy policy scores "
        f"{_iv(lookahead_interval(ceiling))} on the paper's metric with ties broken at "
        f"random{open_tie_words(ceiling)}, {_pct(exp.class_precision.get('in'))} in the band."
    )
    return "\n".join(lines)


def fitted_row(results: Results) -> TabularRow | None:
    """The fitted-Q-iteration row of the tabular study at the default bin width, if it ran."""
    return next(
        (
            r
            for r in results.tabular.rows
            if r.bin_width == _TABLE_WIDTH and r.learner.startswith("fitted")
        ),
        None,
    )


def data_line(results: Results, summary: pd.DataFrame | None, where: str) -> str | None:
    """The answers' data line: the conditions map's highest cell against the paper's ~80 %.

    ``where`` says where the map is shown (``"below"``, ``"chapter 10"``). None for an empty
    map; where no map has run, the line that says where it runs.
    """
    if summary is not None and len(summary):
        row = summary.loc[summary["final_precision"].idxmax()]
        hi = row["final_precision high"]
        reach = np.isfinite(hi) and hi >= PAPER_PRECISION
        share = row.get("test_share_in_band", np.nan)
        ours = float(results.test_class_shares[1])

        highs = summary["final_precision high"].to_numpy(dtype=np.float64)
        n = int(row["seeds"]) if "seeds" in row.index else (2 if np.isfinite(hi) else 1)
        best = Interval(
            float(row["final_precision"]),
            float(row["final_precision low"]),
            float(hi),
            n,
            CONFIDENCE,
        )
        text = (
            f"- **Data.** Across the conditions map ({where}) the highest final precision is "
            f"{format_interval(best)} ({cell_label(row)}), with "
            f"{_pct(share)} of its D_test in the band (the book's D_test: {_pct(ours)}): "
        )
        if reach:
            low = row["final_precision low"]
            text += (
                "its interval lies above the paper's ~80 %."
                if np.isfinite(low) and low > PAPER_PRECISION
                else "its interval reaches the paper's ~80 %."
            )
        elif not np.isfinite(hi) and float(row["final_precision"]) >= PAPER_PRECISION:
            others = bool(np.any(np.isfinite(highs) & (highs >= PAPER_PRECISION)))
            text += "that cell's one seed reaches the paper's ~80 % but gives no interval, " + (
                "and another cell's interval reaches it."
                if others
                else "and no cell with an interval reaches it."
            )
        else:
            text += (
                "no cell's interval reaches the paper's ~80 %"
                if np.isfinite(highs).any()
                else "it lies below the paper's ~80 %, and with one seed a cell no interval "
                "says how far"
            )
            if np.isfinite(share) and np.isfinite(ours) and share < ours - _CLEAR_GAP:
                text += (
                    "; the best cell holds fewer in-band states, the class the paper's rule "
                    "judges hardest."
                )
            else:
                text += "."
        return text
    if summary is None:
        return (
            "- **Data.** Whether the paper's ~80 % holds under other conditions is the "
            "conditions map's question; it runs in the full book (`make book-full`; alone "
            "`sfdqn sweep sweeps/conditions-map.toml`)."
        )
    return None


def map_answer(
    results: Results, summary: pd.DataFrame | None, loop: MapClosedLoopResult | None = None
) -> str:
    """Chapter 10's short answer: the map's highest cell, and each input in closed loop.

    The data line of :func:`gap_answer` (:func:`data_line`) and, where the map has run in
    closed loop, its control line (:func:`~sfdqn.experiments.conditions_map.control_line`).
    """
    lines = [data_line(results, summary, "below")]
    if loop is not None:
        lines.append(control_line(loop))
    found = [line for line in lines if line]
    return "\n".join(found) if found else "- The conditions map holds no cell to read."


def gap_answer(
    results: Results,
    summary: pd.DataFrame | None = None,
    inputs: InputStudyResult | None = None,
    loop: MapClosedLoopResult | None = None,
    lookahead: CeilingResult | None = None,
) -> str:
    """Chapter 9: which of objective, representation, data and learner the gap to ~80 % is in.

    Reads the lookahead estimate (objective), the tabular learner against the 2-conv network
    (representation), the offline alternatives (learner) and, when ``summary`` (the conditions
    map's :func:`~sfdqn.experiments.sweep.summarise_sweep`) is given, the map's best cell
    (data); with ``inputs`` (:func:`sfdqn.experiments.input_study.stored_input_study`), what the
    network's input changes (representation); with ``loop`` (the map in closed loop,
    :func:`sfdqn.experiments.map_closed_loop.map_closed_loop`), what it changes in control;
    with ``lookahead`` (the long study on 500 states,
    :func:`~sfdqn.experiments.ceiling.stored_lookahead`), the objective's line reads it instead
    of the book's 16 states. Each line says what its numbers show on this run; nothing is
    asserted without one.
    """
    lines = []
    curves = results.learning_curves
    net = (
        final_interval(curves["shallow"].precision, "answer/shallow")
        if "shallow" in curves
        else None
    )
    ceiling = results.ceiling if lookahead is None else lookahead
    fitted = fitted_row(results)
    best = ceiling.paper.best
    look = lookahead_interval(ceiling)
    span = open_tie_span(ceiling)  # the states and the open near-ties together
    table_reaches = fitted is not None and fitted.precision >= PAPER_PRECISION
    if look.estimate >= PAPER_PRECISION:
        conclusion = "Eq. 2 allows the paper's ~80 % on this D_test."
    elif look.has_interval and max(look.high, span[1] if span else 0.0) >= PAPER_PRECISION:
        conclusion = (
            f"its interval over the {look.n} states"
            + ("" if look.high >= PAPER_PRECISION else " and its open near-ties")
            + " reaches the paper's ~80 %, so these "
            "states cannot say whether Eq. 2's greedy policy stays below it"
            + (
                f"; the table fitted with Eq. 2 on the same data reaches {_pct(fitted.precision)}."
                if table_reaches
                else "."
            )
        )
    elif table_reaches:
        conclusion = (
            "with random ties this estimate stays below the paper's ~80 % (it cannot show "
            "that Eq. 2's greedy policy does), and the table fitted with Eq. 2 on the same data "
            f"reaches {_pct(fitted.precision)} "
            "(its ties go to the lowest action index, not at random"
            + (
                f"; in the band it picks an 'unchanged' action for "
                f"{_pct(fitted.class_precision[1])} of the states"
                if len(fitted.class_precision)
                else ""
            )
            + "): Eq. 2 does not forbid ~80 %, it leaves it to how a learner breaks ties."
        )
    else:
        conclusion = (
            "this estimate stays below the paper's ~80 % and no table fitted with Eq. 2 "
            "reaches it: nothing here shows that Eq. 2 alone leads to ~80 % on this D_test; a "
            "learner would also have to prefer staying still among actions Eq. 2 pays the same."
        )
    lines.append(
        f"- **Objective.** A lookahead estimate of Eq. 2's greedy policy "
        f"({ceiling.num_states} exact D_test states, the oracle after the first action: its "
        f"Q a lower bound on Q*, its interval over those states) scores {_iv(look)} on the "
        f"paper's metric when it breaks its ties at random{open_tie_words(ceiling)} and "
        f"{_pct(best.precision)} only if "
        "every tie goes to the action the paper's rule counts right: " + conclusion
    )
    if net is not None and fitted is not None:
        gap = fitted.precision - net.estimate
        lines.append(
            f"- **Representation.** On the same D_train units, a table over ContactRate "
            f"reaches {_pct(fitted.precision)} and the 2-conv network {_iv(net)}: "
            + (
                f"the network loses {100 * gap:.0f} points that the objective and the data allow."
                if gap > _CLEAR_GAP
                else "the network is not the limit."
            )
        )
    if inputs is not None and inputs.has(("raw", "mask")):

        def est(kind: str, when: str) -> float:
            return inputs.estimate(kind, "sim", when, "precision")

        lines.append(
            f"- **Input.** The same network and schedule on the thresholded mask instead of the "
            f"raw frame ({len(inputs.seeds)} seeds): final {_pct(est('mask', 'final'))} "
            f"against {_pct(est('raw', 'final'))}, best weights {_pct(est('mask', 'best'))} "
            f"against {_pct(est('raw', 'best'))}: "
            + (
                'how the paper\'s "preprocessed image" is read is a large part of the gap.'
                if est("mask", "final") - est("raw", "final") > _CLEAR_GAP
                else "the input is not what holds the network back."
            )
        )
    alts = results.offline_alternatives
    if alts:
        finals = {name: final_interval(c.precision, f"answer/{name}") for name, c in alts.items()}
        top = max(finals, key=lambda k: finals[k].estimate)
        parts = "; ".join(f"{n} {_iv(iv)}" for n, iv in finals.items())
        others = [iv for n, iv in finals.items() if n != top]
        clear = all(
            finals[top].has_interval and iv.has_interval and finals[top].low > iv.high
            for iv in others
        )
        lines.append(
            f"- **Learner.** The offline alternatives on the same data end at {parts}: "
            + (
                f"{top} is clearly above the others."
                if clear and others
                else f"{top} is highest, but the intervals overlap: no update rule is clearly "
                "better."
            )
        )
    line = data_line(results, summary, "chapter 10")
    if line is not None:
        lines.append(line)
    if loop is not None:
        lines.append(control_line(loop))
    return "\n".join(lines) if lines else "- Nothing to read in these results."
