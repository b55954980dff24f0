"""The input study's plain-text table and its check against the stored learning-curve runs.

What ``sfdqn input-study`` prints: :func:`format_table` (one row per input) and
:func:`stored_raw_runs` (the raw runs beside the book's learning-curve runs of the same seeds).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sfdqn.experiments.input_study.result import InputStudyResult
    from sfdqn.experiments.store import Store
    from sfdqn.experiments.stored import StoredInterval

__all__ = ["format_table", "stored_raw_runs"]


def _fmt(iv: StoredInterval, with_interval: bool = True) -> str:
    if iv.estimate is None:
        return "-"
    text = f"{iv.estimate:.3f}"
    if with_interval and iv.low is not None:
        text += f" [{iv.low:.3f}, {iv.high:.3f}]"
    return text


def format_table(result: InputStudyResult) -> str:
    """The study's plain-text table: one row per input kind (means over seeds, 95 % intervals).

    ``result`` is :func:`~sfdqn.experiments.input_study.input_study`'s typed result.
    """
    header = (
        "kind",
        "sim final precision",
        "sim best precision",
        "real precision (final)",
        "real balanced (final)",
        "real precision (best)",
        "real balanced (best)",
    )
    rows = [header]
    for kind in result.kinds:
        s = result.summary[kind]
        rows.append(
            (
                kind,
                _fmt(s.sim["final"]["precision"]),
                _fmt(s.sim["best"]["precision"]),
                _fmt(s.real["final"]["precision"]),
                _fmt(s.real["final"]["balanced_precision"]),
                _fmt(s.real["best"]["precision"]),
                _fmt(s.real["best"]["balanced_precision"]),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def stored_raw_runs(store: Store, result: InputStudyResult) -> list[tuple[int, float, float]]:
    """``(seed, final precision here, final precision stored)`` of the raw runs the store holds.

    ``result`` is :func:`~sfdqn.experiments.input_study.input_study`'s typed result. A raw run of
    the study at the preset's M has the training key of the book's learning-curve run of the
    same seed (``train/<model>-<update>-s<seed>``); where that run is stored, its final paper
    precision should be this study's, to the bit.
    """
    from sfdqn.experiments.store import load_record
    from sfdqn.metrics import curve_final

    out = []
    model, update = result.stored["model"], result.stored["update"]
    for run in result.runs.get("raw", ()):
        name = f"train/{model}-{update}-s{run.seed}"
        rec = load_record(store, name, run.training_key)
        if rec is not None:
            out.append((run.seed, run.final.precision, float(curve_final(rec.curves["precision"]))))
    return out
