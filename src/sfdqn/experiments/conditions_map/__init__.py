"""The conditions map of chapter 10: its sweeps as they ran here, its tables, and its readings.

:mod:`~sfdqn.experiments.conditions_map.tables` loads the sweeps and lays out their cells;
:mod:`~sfdqn.experiments.conditions_map.reading` reads them in words.
"""

from __future__ import annotations

from sfdqn.experiments.conditions_map.reading import (
    PAPER_PRECISION,
    cell_label,
    control_line,
    factor_findings,
    map_closed_loop_findings,
    map_findings,
    map_real_findings,
    one_factor_takeaway,
)
from sfdqn.experiments.conditions_map.tables import (
    SweepTable,
    load_map,
    load_summary,
    map_loop_table,
    map_table,
    one_factor_cells,
    stored_map_studies,
)

__all__ = [
    "PAPER_PRECISION",
    "SweepTable",
    "cell_label",
    "control_line",
    "factor_findings",
    "load_map",
    "load_summary",
    "map_closed_loop_findings",
    "map_findings",
    "map_loop_table",
    "map_real_findings",
    "map_table",
    "one_factor_cells",
    "one_factor_takeaway",
    "stored_map_studies",
]
