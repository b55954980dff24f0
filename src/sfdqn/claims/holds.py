"""Where in the conditions map each learning-curve claim holds, by the claim's own rule."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sfdqn.claims.measures import Bootstrap, mean_curve, peak_step
from sfdqn.claims.rules import BY_KEY, ClaimRules

__all__ = ["MAP_CLAIMS", "NOT_A_MAP_CLAIM", "holds_under"]

MAP_CLAIMS: tuple[str, ...] = ("precision", "peak", "theoretical_maximum")
"""The claims a cell of the conditions map can judge: those read off the learning curves of the
model it trains."""

NOT_A_MAP_CLAIM = "–"
"""The "holds under" entry of a claim the conditions map does not judge."""

_FEW_CELLS = 4
"""Up to this many cells, a claim's entry names each; beyond, and beyond half the map, it names
the cells where the claim does not hold."""


def _short(field: str, fields: list[str]) -> str:
    """A map field in a cell's name: its last part (``env.arm.delta`` -> ``delta``).

    Whole where the map varies that field only (see :func:`holds_under`).
    """
    return field if len(fields) == 1 else field.rsplit(".", 1)[-1]


def _cells_in_words(found: list[str], judged: list[str]) -> str:
    """The cells where a claim holds, as the claims table's column writes them."""
    if not found:
        return "no cell"
    if len(found) > _FEW_CELLS and len(found) > len(judged) / 2:
        rest = [c for c in judged if c not in found]
        return f"{len(found)} of {len(judged)} cells" + (
            "; not at " + "; ".join(rest) if rest else ": all"
        )
    return "; ".join(found)


def _shown(value: Any) -> str:
    """A map cell's field value as the map's readings write it."""
    return f"{value:g}" if isinstance(value, int | float | np.number) else str(value)


def holds_under(
    table: Any,
    rules: ClaimRules = ClaimRules(),
    *,
    runs_root: Any = None,
    model: str = "shallow",
    rng_seed: int = 0,
) -> dict[str, str]:
    """Where in the conditions map each of :data:`MAP_CLAIMS` holds, by the claim's own rule.

    Each cell (one point of ``sweeps/conditions-map.toml``, its seeds) is judged as
    :func:`sfdqn.claims.table.claims_table` judges the learning curves, with the claim's own
    :attr:`~sfdqn.claims.rules.Claim.judge`: the final paper precision's interval over the cell's
    seeds against ``precision_target`` ± ``precision_tolerance``; the same values over the paper
    rule's ceiling (100 %: a policy that knows ContactRate attains it) against ``max_share``;
    and, when the runs' files are at hand (``runs_root``), the peak of the mean curve against
    ``peak_window``. The rules are those of :class:`ClaimRules`, fixed before the map ran.

    Args:
        table: The map's table (:func:`sfdqn.experiments.sweep.read_sweep`), or None when the
            map has not run.
        rules: The values of the rules.
        runs_root: The folder the table's ``run`` column is relative to (the sweep's store);
            None leaves the peak unjudged.
        model: The model the map trains (its rows of the claims table get the entries).
        rng_seed: Seed of the bootstraps (one named stream per cell and claim).

    Returns:
        ``{"model": model, claim key: "<cell>; <cell>" or "no cell" or why it is not judged}``.
    """
    out: dict[str, str] = {"model": model}
    if table is None or len(table) == 0:
        return out | {k: "the map has not run" for k in MAP_CLAIMS}
    columns = list(table.columns)
    fields = [c for c in columns[: columns.index("seed")] if c != "point"]
    found: dict[str, list[str]] = {k: [] for k in MAP_CLAIMS}
    boot = Bootstrap(rules, rng_seed, "claims/map")

    firsts = table.groupby("point", sort=True).first()
    # with several fields, a cell is named by the fields where it leaves the map's usual value
    usual = {}
    for f in fields if len(fields) > 1 else []:
        counts = firsts[f].value_counts()
        if len(counts) == 1 or counts.iloc[0] > counts.iloc[1]:  # a tie names the field always
            usual[f] = counts.index[0]
    judged: list[str] = []
    for point, group in table.groupby("point", sort=True):
        ok = group[group["error"].fillna("").astype(str) == ""]
        finals = ok["final_precision"].to_numpy(dtype=np.float64)
        keep = np.isfinite(finals)
        if not keep.any():
            continue
        row = group.iloc[0]
        named = [f for f in fields if f not in usual or row[f] != usual[f]]
        cell = ", ".join(f"{_short(f, fields)} = {_shown(row[f])}" for f in named)
        cell = cell or "the preset's cell"
        judged.append(cell)
        final = boot.interval(finals[keep], f"{point}/precision")
        if BY_KEY["precision"].judge(final, rules):
            found["precision"].append(cell)
        share = boot.interval(finals[keep] / 1.0, f"{point}/maximum")
        if BY_KEY["theoretical_maximum"].judge(share, rules):
            found["theoretical_maximum"].append(cell)
        if runs_root is not None:
            curves, steps = [], None
            for run in ok["run"].astype(str)[keep]:
                with np.load(Path(runs_root) / f"{run}.npz", allow_pickle=False) as z:
                    curves.append(np.asarray(z["precision"], dtype=np.float64))
                    steps = np.asarray(z["eval_steps"])

            def peak_of(sample: np.ndarray, steps: Any = steps) -> float:
                return float(peak_step(steps, mean_curve(sample), rules.peak_tolerance))

            peak = boot.interval(np.stack(curves), f"{point}/peak", statistic=peak_of)
            if BY_KEY["peak"].judge(peak, rules):
                found["peak"].append(cell)
    for key in MAP_CLAIMS:
        out[key] = _cells_in_words(found[key], judged)
    if runs_root is None:
        out["peak"] = "not judged (the runs' curves are not at hand)"
    return out
