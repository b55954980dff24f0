"""The conditions map's tables for chapter 10: the sweeps as they ran here, and their cells.

:func:`load_summary` reads a sweep's summary when it has run (and says so when it has not);
:func:`load_map` the conditions map, or the reduced map ``make book`` runs in its place;
:func:`one_factor_cells` the cells that vary one factor; :func:`map_loop_table` each cell in
closed loop and on the real presses; :func:`stored_map_studies` those two studies, typed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sfdqn.experiments.map_results import MapClosedLoopResult, MapRealResult
from sfdqn.experiments.stored import StoredInterval
from sfdqn.intervals import format_value

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.experiments.sweep import SweepSpec

__all__ = [
    "INPUT_FIELD",
    "MAP_COLUMNS",
    "SweepTable",
    "load_map",
    "load_summary",
    "map_loop_table",
    "map_table",
    "one_factor_cells",
    "stored_map_studies",
]

INPUT_FIELD = "dqn.network.image_input"
NOISE_FIELD = "env.arm.position_noise"
DELTA_FIELD = "env.arm.delta"
GAMMA_FIELD = "dqn.gamma"


@dataclass(frozen=True)
class SweepTable:
    """A sweep's summary (:func:`~sfdqn.experiments.sweep.summarise_sweep`) and what it is.

    ``summary`` is None where the sweep has not run on this machine; ``note`` says which sweep
    is shown, or why none is; ``full`` is True for the conditions map only where the full map
    itself is shown (:func:`load_map`), not the reduced map in its place.
    """

    spec: SweepSpec
    summary: pd.DataFrame | None
    note: str
    full: bool = False


def load_summary(path: str | Path, data_dir: Path | None = None) -> SweepTable:
    """The summary of the sweep at ``path`` (a ``sweeps/*.toml``), or None with the reason.

    ``data_dir``: where the sweep wrote its table (``data/`` by default).
    """
    import sys

    from sfdqn.experiments.sweep import SweepTableError, load_spec, read_sweep, summarise_sweep

    spec = load_spec(path)
    try:
        summary = summarise_sweep(read_sweep(spec, data_dir))
    except FileNotFoundError as exc:
        return SweepTable(spec, None, f"The sweep {spec.name} has not run on this machine: {exc}")
    except SweepTableError as exc:  # never read a table that fails its checks: say so, once
        print(f"sfdqn: {' '.join(str(exc).split())}", file=sys.stderr, flush=True)
        return SweepTable(spec, None, f"The sweep {spec.name}'s table fails its check: {exc}")
    return SweepTable(spec, summary, f"{spec.name}: {len(spec.points)} cells.")


def load_map(sweeps: str | Path, data_dir: Path | None = None) -> SweepTable:
    """The conditions map (``conditions-map.toml`` in ``sweeps``), or the reduced map instead.

    The reduced map (``reduced-map.toml``, one seed per cell: no interval) stands in where the
    full map has not run; ``spec`` stays the full map's, whose closed-loop and real-frame
    studies chapter 10 reads next.
    """
    sweeps = Path(sweeps)
    full = load_summary(sweeps / "conditions-map.toml", data_dir)
    if full.summary is not None:
        spec = full.spec
        note = f"The full map: {len(spec.points)} cells, {len(spec.seeds)} seeds each."
        return SweepTable(spec, full.summary, note, full=True)
    note = f"The full map has not run on this machine: {full.note.split(': ', 1)[-1]}"
    reduced = load_summary(sweeps / "reduced-map.toml", data_dir)
    if reduced.summary is None:
        return SweepTable(full.spec, None, f"{note}\nNor has the reduced map.")
    r = reduced.spec
    return SweepTable(
        full.spec,
        reduced.summary,
        f"Shown in place of the full map: the reduced map `make book` runs ({len(r.points)} "
        f"cells, {len(r.seeds)} seed each: no interval; read it as a first look).",
    )


def one_factor_cells(
    summary: pd.DataFrame, delta: float, gamma: float
) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """The map's one-factor cells: the step δ varied at ``gamma``, and γ varied at ``delta``.

    Only the cells with the raw image and an exact arm (where the map varies those). None where
    the map does not vary γ.
    """
    plain = summary
    if INPUT_FIELD in plain:
        plain = plain[plain[INPUT_FIELD] == "raw"]
    if NOISE_FIELD in plain:
        plain = plain[plain[NOISE_FIELD] == 0.0]
    if GAMMA_FIELD not in plain:
        return None
    return plain[plain[GAMMA_FIELD] == gamma], plain[plain[DELTA_FIELD] == delta]


MAP_COLUMNS: dict[str, str] = {
    "seeds": "seeds",
    "final_precision": "final_precision",
    "final_precision low": "final_precision low",
    "final_precision high": "final_precision high",
    "final_true_precision": "final_true_precision",
    "best_precision": "best_precision",
    "test_share_in_band": "D_test in band",
    "final_precision_in": "final precision in band",
}
"""The columns chapter 10's map table shows, and their headings."""


def map_table(summary: pd.DataFrame, spec: SweepSpec) -> pd.DataFrame:
    """The map's table: one row per cell, indexed by the fields the map varies.

    The interval's columns are left out where no cell has an interval (one seed a cell, as in
    the reduced map): a column of NaN says nothing a reader can use.
    """
    varying = [f for f in spec.varying if f in summary]
    columns = [
        c for c in MAP_COLUMNS if not (c.startswith("final_precision ") and summary[c].isna().all())
    ]
    return summary.set_index(varying)[columns].rename(columns=MAP_COLUMNS)


def stored_map_studies(spec: SweepSpec) -> tuple[MapClosedLoopResult | None, MapRealResult | None]:
    """The map's closed-loop and real-frame studies where they have run here, typed."""
    from sfdqn.experiments.map_closed_loop import stored_map_closed_loop, stored_map_real_frames

    return stored_map_closed_loop(spec), stored_map_real_frames(spec)


def _shown(iv: StoredInterval) -> str:
    """A share as a fraction with its interval, "0.50 [0.40, 0.60]"; alone without one."""
    est = format_value(iv.estimate, "number", 2)
    if iv.low is None or iv.high is None:
        return est
    return f"{est} [{format_value(iv.low, 'number', 2)}, {format_value(iv.high, 'number', 2)}]"


def map_loop_table(
    loop: MapClosedLoopResult, real: MapRealResult | None, offset: float = 0.05
) -> list[dict[str, object]]:
    """Per cell: its fields, the shares in band in closed loop, and its real-frame scores.

    The shares and precisions as fractions with their intervals; ``offset`` (rad) is the move
    of the joints whose kept actions and class-balanced precision the last columns show (0.05:
    five training spreads). "–" where a cell has no real-frame score.
    """
    rows = []
    for c in loop.cells:
        on_real = None if real is None else real.cell(c.point)
        moved = None if on_real is None else on_real.joints_at(offset)
        rows.append(
            dict(c.fields)
            | {
                "SFDQN in band": _shown(c.sfdqn),
                "proportional": _shown(c.proportional),
                "one-step oracle": _shown(c.shares["oracle"]),
                "SFDQN − proportional": _shown(c.difference),
                "real presses: class-balanced": (
                    _shown(on_real.balanced("real")) if on_real else "–"
                ),
                "simulated, same ContactRate": (
                    _shown(on_real.balanced("simulated-real")) if on_real else "–"
                ),
                f"real, joints ±{offset:g} rad: actions kept": (
                    format_value(moved.agreement.estimate, "number", 2) if moved else "–"
                ),
                f"real, joints ±{offset:g} rad: class-balanced": (
                    format_value(moved.balanced_precision.estimate, "number", 2) if moved else "–"
                ),
            }
        )
    return rows
