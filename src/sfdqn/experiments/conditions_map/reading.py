"""The conditions map of chapter 10 in words: its cells offline, in closed loop and on real presses.

The map is ``sweeps/conditions-map.toml`` (:mod:`sfdqn.experiments.sweep`); its cells in closed
loop and on the real presses are :mod:`sfdqn.experiments.map_closed_loop`'s. The readers here take
the sweep's summary table (:func:`~sfdqn.experiments.sweep.summarise_sweep`) and those studies'
results.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.claims.rules import ClaimRules
from sfdqn.experiments.input_study.reading import INPUT_NAMES
from sfdqn.experiments.map_results import (
    MapClosedLoopResult,
    MapLoopCell,
    MapRealCell,
    MapRealResult,
    fields_in_words,
)
from sfdqn.experiments.stored import format_stored
from sfdqn.intervals import format_value

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "PAPER_PRECISION",
    "cell_label",
    "control_line",
    "factor_findings",
    "map_closed_loop_findings",
    "map_findings",
    "map_real_findings",
    "one_factor_takeaway",
]

_CLEAR_GAP = 0.05  # a difference of precision this large is read as a difference


def _pct(x: float | None) -> str:
    return format_value(x, digits=0)


PAPER_PRECISION = 0.8  # "about 80 %" of Sec. V-B, the level the map is read against


_FACTOR_NAMES = {"env.arm.delta": "the step δ (rad)", "dqn.gamma": "the discount γ"}


def one_factor_takeaway(cells: Any, field: str, metric: str = "final_precision") -> str:
    """One sentence beside a one-factor figure of the map (:func:`one_factor_cells`' frames).

    The raw image's ``metric`` at the factor's smallest and largest value, and its highest
    cell with its interval against the paper's ~80 %. Descriptive, as :func:`map_findings`.
    """
    if cells is None or len(cells) == 0 or field not in cells:
        return f"The map holds no cell varying {field} alone."
    rows = cells.sort_values(field)
    first, last = rows.iloc[0], rows.iloc[-1]
    best = rows.loc[rows[metric].idxmax()]
    low, high = best.get(f"{metric} low", np.nan), best.get(f"{metric} high", np.nan)
    has_interval = bool(np.isfinite(low) and np.isfinite(high))  # one seed: none
    interval = f" [{_pct(low)}, {_pct(high)}]" if has_interval else ""
    verdict = (
        "its interval reaches"
        if has_interval and high >= PAPER_PRECISION
        else ("reaches" if best[metric] >= PAPER_PRECISION else "stays below")
    )
    name = _FACTOR_NAMES.get(field, field)
    return (
        f"Varied alone, {name} takes the raw image's {metric.replace('_', ' ')} from "
        f"{_pct(first[metric])} at {first[field]:g} to {_pct(last[metric])} at {last[field]:g}; "
        f"the highest cell, {_pct(best[metric])}{interval} at {best[field]:g}, {verdict} the "
        "paper's ~80 %."
    )


def map_findings(summary: Any, metric: str = "final_precision") -> str:
    """Chapter 10's reading of a conditions map (:func:`~sfdqn.experiments.sweep.summarise_sweep`).

    Names the cell with the highest mean ``metric`` and its interval, the cells whose interval
    reaches the paper's ~80 % (or that none does), and the spread across the cells. Descriptive:
    no verdict is drawn here.
    """
    if summary is None or len(summary) == 0:
        return "- The map has not run: no cell to read."
    fields = [c for c in summary.columns[: list(summary.columns).index("seeds")] if c != "point"]

    def cell(row: Any) -> str:
        def shown(v: Any) -> str:
            return f"{v:g}" if isinstance(v, int | float | np.number) else str(v)

        return ", ".join(f"{f} = {shown(row[f])}" for f in fields)

    def value(row: Any) -> str:
        lo, hi = row[f"{metric} low"], row[f"{metric} high"]
        if np.isnan(lo):
            return f"{_pct(row[metric])} (one seed)"
        return f"{_pct(row[metric])} [{_pct(lo)}, {_pct(hi)}]"

    name = metric.replace("_", " ")
    best = summary.loc[summary[metric].idxmax()]
    worst = summary.loc[summary[metric].idxmin()]
    upper = summary[f"{metric} high"].fillna(summary[metric])
    reach = summary[upper >= PAPER_PRECISION]
    top = summary.loc[upper.idxmax()]
    closest = f"none (the highest upper end: {100 * upper.max():.1f} % at {cell(top)})"
    few, many = int(summary["seeds"].min()), int(summary["seeds"].max())
    seeds = f"{few}" if few == many else f"{few}-{many}"
    lines = [
        f"- Highest {name}: {value(best)} at {cell(best)}; lowest {value(worst)} at "
        f"{cell(worst)} ({len(summary)} cells, {seeds} {'seed' if seeds == '1' else 'seeds'} "
        "each).",
        "- Cells whose interval reaches the paper's ~80 %: "
        + ("; ".join(cell(r) for _, r in reach.iterrows()) if len(reach) else closest)
        + ".",
    ]
    if {"test_share_in_band", "final_precision_in"} <= set(summary.columns):
        fewer = best["test_share_in_band"] < worst["test_share_in_band"] - _CLEAR_GAP
        reading = (
            "the highest cell scores high with fewer states in the band, the class the paper's "
            'rule judges hardest ("unchanged" only)'
            if fewer
            else "the in-band share does not explain the difference"
        )
        lines.append(
            f"- The precision is a weighted sum over the band classes: in the highest cell "
            f"{_pct(best['test_share_in_band'])} of D_test's states lie in the band (in the "
            f"lowest {_pct(worst['test_share_in_band'])}), and the in-band precision there is "
            f"{_pct(best['final_precision_in'])} ({_pct(worst['final_precision_in'])}): "
            f"{reading}."
        )
    failed = int(summary["failed"].sum()) if "failed" in summary else 0
    if failed:
        lines.append(f"- {failed} runs failed and are left out (the table's error column).")
    return "\n".join(lines)


_INPUT_FIELD = "dqn.network.image_input"


_NOISE_FIELD = "env.arm.position_noise"


_DELTA_FIELD = "env.arm.delta"


_GAMMA_FIELD = "dqn.gamma"


def factor_findings(
    summary: Any,
    metric: str = "final_precision",
    *,
    delta: float | None = None,
    gamma: float | None = None,
) -> str:
    """Chapter 10: the map's crossed factors, read cell against cell.

    ``delta`` and ``gamma`` are the preset's (the map's most frequent values when None).

    For each step δ at which the map has the raw image and another input (same γ, exact arm):
    the other input's ``metric`` against the raw image's, the difference and whether their
    intervals overlap; for each position noise of the arm (same δ and γ, raw image): the
    ``metric`` against the exact arm's. Says so where the map lacks these factors.
    """
    if summary is None or len(summary) == 0:
        return "- The map has not run: no cell to read."
    columns = set(summary.columns)
    if not {_INPUT_FIELD, _DELTA_FIELD} <= columns:
        return (
            "- This map holds no crossed factors (the input and the arm's noise): run the "
            "current `sweeps/conditions-map.toml`."
        )
    summary = summary.copy()  # a map that does not vary gamma or the noise holds one of each
    if _GAMMA_FIELD not in columns:
        summary[_GAMMA_FIELD] = np.nan if gamma is None else gamma
    if _NOISE_FIELD not in columns:
        summary[_NOISE_FIELD] = 0.0
    if summary[_GAMMA_FIELD].isna().all():
        summary[_GAMMA_FIELD] = 0.0
    gamma = summary[_GAMMA_FIELD].mode().iloc[0] if gamma is None else gamma
    base = summary[summary[_GAMMA_FIELD] == gamma]

    def iv(row: Any) -> str:
        lo, hi = row[f"{metric} low"], row[f"{metric} high"]
        if np.isnan(lo):
            return _pct(row[metric])
        return f"{_pct(row[metric])} [{_pct(lo)}, {_pct(hi)}]"

    def apart(a: Any, b: Any) -> bool:
        return bool(
            a[f"{metric} low"] > b[f"{metric} high"] or b[f"{metric} low"] > a[f"{metric} high"]
        )

    exact = base[base[_NOISE_FIELD] == 0.0]
    lines = []
    for step, at in exact.groupby(_DELTA_FIELD, sort=True):
        raw = at[at[_INPUT_FIELD] == "raw"]
        others = at[at[_INPUT_FIELD] != "raw"]
        if len(raw) != 1 or len(others) == 0:
            continue
        r = raw.iloc[0]
        parts = [
            f"{o[_INPUT_FIELD]} {iv(o)} ({(o[metric] - r[metric]) * 100:+.1f} points, "
            + (
                "one seed: no interval"
                if np.isnan(o[f"{metric} low"]) or np.isnan(r[f"{metric} low"])
                else "intervals apart"
                if apart(o, r)
                else "intervals overlap"
            )
            + ")"
            for _, o in others.iterrows()
        ]
        lines.append(f"- δ = {step:g} rad: raw {iv(r)}; " + "; ".join(parts) + ".")
    if lines:
        lines.insert(
            0, f"- **The input at each step** ({metric.replace('_', ' ')}, γ = {gamma:g}):"
        )
    delta0 = summary[_DELTA_FIELD].mode().iloc[0] if delta is None else delta
    noisy = base[(base[_DELTA_FIELD] == delta0) & (base[_INPUT_FIELD] == "raw")]
    noisy = noisy.sort_values(_NOISE_FIELD)
    if len(noisy) > 1 and (noisy[_NOISE_FIELD] == 0.0).any():
        r0 = noisy[noisy[_NOISE_FIELD] == 0.0].iloc[0]
        parts = [
            f"{row[_NOISE_FIELD]:g} rad {iv(row)} ({(row[metric] - r0[metric]) * 100:+.1f})"
            for _, row in noisy.iterrows()
            if row[_NOISE_FIELD] > 0
        ]
        lines.append(
            f"- **The arm's position noise** (raw image, δ = {delta0:g} rad): exact arm "
            f"{iv(r0)}; " + "; ".join(parts) + "."
        )
    return "\n".join(lines) if lines else "- The map holds no crossed cells yet."


def map_closed_loop_findings(
    result: MapClosedLoopResult | None, summary: pd.DataFrame | None = None
) -> str:
    """Chapter 10: the map's cells in closed loop (:mod:`sfdqn.experiments.map_closed_loop`).

    Names the cell whose SFDQN keeps the largest share of steps in the band, its paired
    difference to the proportional controller, the cells where SFDQN is not measurably behind it
    (the difference's interval reaches 0), and, with the map's ``summary``, how the cell with the
    highest offline precision does in closed loop; or how to run the study.
    """
    if result is None:
        return (
            "- The map's closed loop has not run here: `sfdqn map-closed-loop --workers 2` "
            "(after the map) fills this part."
        )
    if not isinstance(result, MapClosedLoopResult):
        raise TypeError(f"result must be a MapClosedLoopResult, got {type(result).__name__}")
    cells = result.cells
    iv = format_stored

    def where(cell: MapLoopCell) -> str:
        return fields_in_words(cell.fields)

    best = max(cells, key=lambda c: _value(c.sfdqn.estimate))
    level = [c for c in cells if _value(c.difference.high) >= 0.0]
    lines = [
        f"- Highest closed-loop share in band of SFDQN: {iv(best.sfdqn)} at {where(best)}; "
        f"the proportional controller there {iv(best.proportional)}, the paired difference "
        f"{iv(best.difference)} ({best.pairs} surface-world pairs, "
        f"{len(best.policy_seeds)} training seeds).",
        "- Cells where SFDQN is not measurably behind the proportional controller: "
        + ("; ".join(where(c) for c in level) if level else "none")
        + f" (of {len(cells)}).",
    ]
    if summary is not None and len(summary):
        top = summary.loc[summary["final_precision"].idxmax()]
        match = [c for c in cells if c.point == int(top["point"])]
        if match:
            c = match[0]
            lines.append(
                f"- The cell with the highest offline precision ({where(c)}, final "
                f"{_pct(top['final_precision'])}) keeps {iv(c.sfdqn)} of its steps in the "
                f"band in closed loop, {_value(c.difference.estimate) * 100:+.1f} points against "
                "the proportional controller: "
                + (
                    "a higher offline score does not make a better controller."
                    if _value(c.difference.high) < 0
                    else "there it matches the simple controller."
                )
            )
    return "\n".join(lines)


def _value(x: float | None) -> float:
    """A stored estimate or end as a float: NaN for None."""
    return float("nan") if x is None else float(x)


def map_real_findings(result: MapRealResult | None, rules: ClaimRules = ClaimRules()) -> str:
    """Chapter 10: the map's cells on the real presses (``map_closed_loop.map_real_frames``).

    Names the cell whose final policies score the highest class-balanced precision on the real
    presses, that score's interval, the same policies on simulated states of the same
    ContactRate, and whether the real-frame goal (``precision_target``, within 5 points of the
    simulated figure) is met in any cell; with each cell's sensitivity to its joints, what the
    best cell's policies do with the joints away from the training mean; or how to run the
    study.
    """
    if result is None:
        return (
            "- The map's real-frame scores have not run here: `sfdqn map-closed-loop` (after "
            "the map) fills this part."
        )
    if not isinstance(result, MapRealResult):
        raise TypeError(f"result must be a MapRealResult, got {type(result).__name__}")
    cells = result.cells
    iv = format_stored

    def where(cell: MapRealCell) -> str:
        return fields_in_words(cell.fields)

    def real(c: MapRealCell) -> float:
        return _value(c.balanced("real").estimate)

    def sim(c: MapRealCell) -> float:
        return _value(c.balanced("simulated-real").estimate)

    best = max(cells, key=real)
    met = [c for c in cells if real(c) >= rules.precision_target and sim(c) - real(c) <= 0.05]
    lines = [
        f"- Highest class-balanced precision on the real presses: {iv(best.balanced('real'))} "
        f"at {where(best)}; the same policies on simulated states of the same ContactRate "
        f"{iv(best.balanced('simulated-real'))} ({len(cells)} cells, final weights).",
        f"- At or above {_pct(rules.precision_target)} on the real presses and within 5 points "
        "of simulation, on the means of the cells' seeds (readings: the goal's verdict needs "
        "more seeds, see the input section): "
        + ("; ".join(where(c) for c in met) if met else "no cell")
        + ".",
    ]
    with_joints = [c for c in cells if c.joints]
    if with_joints:
        offsets = [j.offset for j in with_joints[0].joints if j.offset > 0]
        shown = [c for c in with_joints if c is best or c in met]
        parts = []
        for c in shown:
            steps = "; ".join(
                f"{o:g} rad: {_pct(r.agreement.estimate)} of the actions kept, "
                f"class-balanced {_pct(r.balanced_precision.estimate)}"
                for o in offsets
                if (r := c.joints_at(o)) is not None
            )
            parts.append(f"{where(c)} ({steps})")
        far = best.joints_at(max(offsets)) if offsets else None
        leans = far is not None and _value(far.agreement.estimate) < 0.5
        lines.append(
            "- **Joints away from the training mean** (joint 3 or 4 moved up or down by each "
            "offset; the joints' training spread is about 0.01 rad): "
            + "; ".join(parts)
            + (
                ". The best cell's policies change most of their actions when the joints read "
                f"{max(offsets):g} rad away: they lean on the joints, and a robot whose readings "
                "lie far outside the training range should expect the lower figures."
                if leans
                else ". Most actions survive even the largest offset."
            )
        )
    return "\n".join(lines)


def _points(x: float) -> str:
    """``|x|`` in percentage points, whole: "1 point", "54 points"."""
    n = round(abs(x) * 100)
    return f"{n} point" if n == 1 else f"{n} points"


def cell_label(row: Any) -> str:
    """A map cell in words: its step and discount, and its input and arm where not the book's."""
    parts = [f"delta = {row[_DELTA_FIELD]:g} rad"]
    if _GAMMA_FIELD in row:
        parts.append(f"gamma = {row[_GAMMA_FIELD]:g}")
    if _INPUT_FIELD in row and row[_INPUT_FIELD] != "raw":
        parts.append(f"input {row[_INPUT_FIELD]}")
    if _NOISE_FIELD in row and row[_NOISE_FIELD] > 0:
        parts.append(f"position noise {row[_NOISE_FIELD]:g} rad")
    return ", ".join(parts)


def control_line(loop: MapClosedLoopResult) -> str:
    """The gap answer's control line: each input at the map's most common step, in closed loop."""
    cells = [c for c in loop.cells if c.fields.get(_NOISE_FIELD, 0.0) == 0.0]
    deltas = [c.fields.get(_DELTA_FIELD) for c in cells]
    delta = max(set(deltas), key=deltas.count)
    gammas = [c.fields.get(_GAMMA_FIELD) for c in cells if c.fields.get(_DELTA_FIELD) == delta]
    gamma = max(set(gammas), key=gammas.count)
    here = [
        c
        for c in cells
        if c.fields.get(_DELTA_FIELD) == delta and c.fields.get(_GAMMA_FIELD) == gamma
    ]
    by_input = {str(c.fields.get(_INPUT_FIELD, "raw")): c for c in here}
    if not by_input:
        return "- **Control.** The map's closed loop holds no cell at one step to compare."
    prop = next(iter(by_input.values())).proportional.estimate
    best = max(by_input, key=lambda k: _value(by_input[k].sfdqn.estimate))
    gap = _value(by_input[best].difference.estimate)
    lift = (
        _value(by_input[best].sfdqn.estimate) - _value(by_input["raw"].sfdqn.estimate)
        if "raw" in by_input
        else float("nan")
    )
    return (
        f"- **Control.** In closed loop at delta = {delta:g} rad (share of steps in the band, "
        "chapter 7's surfaces and worlds): "
        + "; ".join(f"{k} {format_stored(c.sfdqn)}" for k, c in by_input.items())
        + f"; the proportional controller {_pct(prop)}. The network that reads "
        f"{INPUT_NAMES.get(best, best)} comes {_points(gap)} "
        + ("below" if gap < 0 else "above")
        + " it"
        + (
            f", {_points(lift)} above the raw frame's network: the input decides the "
            "control as well as the offline score."
            if lift > _CLEAR_GAP
            else "."
        )
    )
