"""Chapter 9's tabular learner in words and in its table, beside the 2-conv network.

:func:`tabular_lines` reads :class:`~sfdqn.experiments.tabular.TabularResult` against the
network's final precision; :func:`tabular_table` is the chapter's table of both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sfdqn.config import RewardConfig
from sfdqn.experiments.reading import final_interval
from sfdqn.experiments.tabular import (
    CLEAR_GAP,
    FITTED,
    PROBES,
    TabularConfig,
    TabularResult,
    TabularRow,
)
from sfdqn.intervals import format_interval, format_value
from sfdqn.metrics import curve_final

if TYPE_CHECKING:
    from sfdqn.experiments.store import TrainRecord

__all__ = ["tabular_lines", "tabular_table"]

_CLASS_COLUMNS = ("below", "in band", "above")


def tabular_table(
    tab: TabularResult, dqn: Sequence[TrainRecord], model: str
) -> list[dict[str, object]]:
    """Chapter 9's table: each tabular learner and bin width, then the paper's DQN beside them.

    ``dqn`` are the network's runs on the same data (chapter 8's offline alternatives, the
    paper's DQN) and ``model`` their model; the network's row gives each measure's final value
    (the mean of the last :data:`~sfdqn.metrics.FINAL_EVALUATIONS` evaluations) averaged over
    the runs.

    Raises:
        ValueError: ``dqn`` is empty.
    """
    if not dqn:
        raise ValueError("dqn must hold at least one training run of the network")
    rows: list[dict[str, object]] = [
        {
            "learner": r.learner,
            "bin width": r.bin_width,
            "paper precision": r.precision,
            "true precision": r.true_precision,
            **dict(zip(_CLASS_COLUMNS, r.class_precision, strict=True)),
            "learned band edges": (r.lower_switch, r.upper_switch),
        }
        for r in tab.rows
    ]
    per_class = np.mean(
        [curve_final(np.asarray(r.class_precision, dtype=np.float64).T) for r in dqn], axis=0
    )
    rows.append(
        {
            "learner": f"SFDQN, the paper's DQN ({model}, {len(dqn)} seeds)",
            "bin width": "—",
            "paper precision": float(np.mean([curve_final(r.precision) for r in dqn])),
            "true precision": float(np.mean([curve_final(r.true_precision) for r in dqn])),
            **dict(zip(_CLASS_COLUMNS, map(float, per_class), strict=True)),
            "learned band edges": "—",
        }
    )
    return rows


def _pct(x: float) -> str:
    return format_value(x, "percent", 0)


def tabular_lines(
    tab: TabularResult,
    network_curves: ArrayLike,
    cr_min: float = RewardConfig.cr_min,
    cr_max: float = RewardConfig.cr_max,
) -> list[str]:
    """Chapter 9's reading of the tabular learners beside the 2-conv network's final precision.

    Args:
        tab: The tabular study.
        network_curves: (S, K) the 2-conv network's paper-precision curves over seeds
            (:attr:`sfdqn.experiments.learning_result.CurveSummary.precision`).
        cr_min: The band's lower end (Eq. 2), against which the table's learned edges are read.
        cr_max: The band's upper end.

    Returns:
        One Markdown bullet, or none where the study lacks either learner at the default
        bin width.
    """
    width = TabularConfig.bin_width
    fitted, probe = tab.row(FITTED, width), tab.row(PROBES, width)
    if fitted is None or probe is None:
        return []
    net = final_interval(network_curves, "tabular/shallow")
    low, high = (net.low, net.high) if net.has_interval else (net.estimate, net.estimate)
    if fitted.precision > high + CLEAR_GAP:
        reading = (
            "the same data and Eq. 2 allow a far better paper precision than the network "
            "reaches, so the gap lies with the network (its input or its training), not with "
            "the objective or the data"
        )
    elif fitted.precision < low - CLEAR_GAP:
        reading = "the network does better than a table of ContactRate alone"
    else:
        reading = (
            "the table and the network do not clearly differ (within 5 points of the network's "
            "interval)"
        )
    return [
        f"- A table of Q over ContactRate bins of {width:g} (fitted Q iteration on the "
        f"networks' D_train units, gamma = {tab.gamma:g}) ends at {_pct(fitted.precision)} "
        f"paper precision (true {_pct(fitted.true_precision)}); from the probes (every "
        f"action of every state) {_pct(probe.precision)}; the 2-conv network's final "
        f"precision is {format_interval(net, 'percent', 0)}: {reading}. In the band the table "
        f'picks a paper-good ("unchanged") action for {_pct(fitted.class_precision[1])} of the '
        "states: Eq. 2 pays the same for any action that stays in the band."
        + _switch_words(fitted, cr_min, cr_max)
    ]


def _switch_words(row: TabularRow, cr_min: float, cr_max: float) -> str:
    """Where the table's greedy action switches class, against the band [cr_min, cr_max]."""
    lo, hi = row.lower_switch, row.upper_switch
    if lo is None and hi is None:
        return " The table never increases nor decreases the contact on D_test."
    parts = []
    if lo is not None:
        side = "above" if lo > cr_min else "at or below"
        parts.append(
            f"it increases the contact below ContactRate {lo:.1f} ({side} the band's {cr_min:g}"
            + (', so it calls light in-band presses "increase")' if lo > cr_min else ")")
        )
    if hi is not None:
        side = "below" if hi < cr_max else "at or above"
        parts.append(
            f"decreases it above {hi:.1f} ({side} the band's {cr_max:g}"
            + (', so it calls firm in-band presses "decrease")' if hi < cr_max else ")")
        )
    return " Its learned band edges: " + " and ".join(parts) + "."
