"""Every verdict of the claims table on another floating-point path, as stored. Introduction.

Training is byte-identical on one machine, not across CPUs: the compiled engine and ATen pick
instructions for the CPU they run on, and a fused multiply-add rounds once where a multiply and
an add round twice. ``benchmarks/fp_paths.py`` retrains every learning-curve run of a preset
under another path (no AVX2, no FMA), runs the new policies in the closed loop, and stores here,
beside the preset's ``results.json``, each row's verdict on both paths, under a key of the
claims table it was made from. :func:`stored_fp_paths` reads it back, typed, for the introduction's
claims table; :meth:`FpPathResult.annotate` adds its column. A row whose verdict differs on the
other path is *machine-fragile*: it depends on the CPU the book was built on, not only on the
data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.store import Store, fingerprint

__all__ = [
    "FP_PATHS_FILE",
    "OTHER_PATH",
    "FpPathResult",
    "FpPathRow",
    "fp_paths_key",
    "stored_fp_paths",
]

FP_PATHS_FILE = "fp_paths.json"
"""The stored result's name in the preset's results folder."""

OTHER_PATH: Mapping[str, str] = {"NUMBA_CPU_NAME": "generic", "ATEN_CPU_CAPABILITY": "default"}
"""The other floating-point path: Numba's code for a generic x86-64 CPU, ATen's plain kernels."""

COLUMN = "other FP path"
"""The column :meth:`FpPathResult.annotate` adds to the claims table."""


def fp_paths_key(
    table: Sequence[Mapping[str, str]], other_path: Mapping[str, str] = OTHER_PATH
) -> str:
    """The key the result is stored under: the claims table it was made from, and the path.

    Only each row's claim, measurement and verdict count (not the columns the introduction adds),
    so the result stays current while the code changes around measurements it does not move.
    """
    if isinstance(table, (str, bytes, Mapping)) or not isinstance(table, Sequence) or not table:
        raise ValueError("table must be the claims table's rows (a non-empty list)")
    try:
        rows = [[r["claim"], r["companion"], r["verdict"]] for r in table]
    except (KeyError, TypeError) as err:
        raise ValueError(f"a claims-table row lacks {err} (claim, companion, verdict)") from err
    return fingerprint({"claims": rows, "other_path": dict(other_path)})


@dataclass(frozen=True)
class FpPathRow:
    """One claim of the table on both paths.

    Attributes:
        claim: The row's claim, as the claims table labels it.
        verdict: Its verdict on the store's path (the book's).
        other_verdict: Its verdict with every learning-curve run retrained on the other path.
        measured: The row's measurement on the store's path, in words.
        other_measured: The same on the other path.
    """

    claim: str
    verdict: str
    other_verdict: str
    measured: str
    other_measured: str

    @property
    def fragile(self) -> bool:
        """True when the verdict differs on the other path."""
        return self.verdict != self.other_verdict


@dataclass(frozen=True)
class FpPathResult:
    """The claims table's verdicts on the store's path and on another.

    Attributes:
        other_path: The environment that set the other path (:data:`OTHER_PATH`).
        runs: The learning-curve runs retrained on it.
        rows: One per row of the claims table, in its order.
    """

    other_path: Mapping[str, str]
    runs: int
    rows: tuple[FpPathRow, ...]

    @property
    def fragile(self) -> tuple[FpPathRow, ...]:
        """The rows whose verdict differs on the other path."""
        return tuple(r for r in self.rows if r.fragile)

    def to_json(self) -> dict[str, object]:
        """The result as ``fp_paths.json`` holds it."""
        return {
            "other_path": dict(self.other_path),
            "runs": self.runs,
            "rows": [
                {
                    "claim": r.claim,
                    "verdict": r.verdict,
                    "other_verdict": r.other_verdict,
                    "measured": r.measured,
                    "other_measured": r.other_measured,
                }
                for r in self.rows
            ],
        }

    @classmethod
    def from_json(cls, d: object) -> FpPathResult:
        """The result from :meth:`to_json`'s layout; ValueError naming a bad field."""
        where = "floating-point path result"
        d = rj.record(d, where)
        path = rj.mapping(d, "other_path", where)
        rows = tuple(
            FpPathRow(
                claim=rj.text(r, "claim", where),
                verdict=rj.text(r, "verdict", where),
                other_verdict=rj.text(r, "other_verdict", where),
                measured=rj.text(r, "measured", where),
                other_measured=rj.text(r, "other_measured", where),
            )
            for r in rj.records(d.get("rows"), where)
        )
        return cls({k: str(v) for k, v in path.items()}, rj.integer(d, "runs", where), rows)

    @classmethod
    def from_tables(
        cls,
        before: Sequence[Mapping[str, str]],
        after: Sequence[Mapping[str, str]],
        runs: int,
        other_path: Mapping[str, str] = OTHER_PATH,
    ) -> FpPathResult:
        """The result from the claims table of the store's results and of the retrained ones."""
        theirs = {r["claim"]: r for r in after}
        missing = [r["claim"] for r in before if r["claim"] not in theirs]
        if missing:
            raise ValueError(f"the other path's claims table lacks the rows {missing}")
        rows = tuple(
            FpPathRow(
                claim=r["claim"],
                verdict=r["verdict"],
                other_verdict=theirs[r["claim"]]["verdict"],
                measured=r["companion"],
                other_measured=theirs[r["claim"]]["companion"],
            )
            for r in before
        )
        return cls(dict(other_path), int(runs), rows)

    def annotate(self, table: list[dict[str, str]]) -> list[dict[str, str]]:
        """The claims table with an ``other FP path`` entry per row.

        ``same`` where the other path gives the row's verdict (or the row is not judged);
        else the other path's verdict and measurement. A row this result does not hold (made
        from other results) reads ``not run``.
        """
        mine = {r.claim: r for r in self.rows}
        out = []
        for row in table:
            r = mine.get(row["claim"])
            if r is None:
                entry = "not run"
            elif not r.fragile:
                entry = "same"
            else:
                entry = f"{r.other_verdict} ({r.other_measured})"
            out.append({**row, COLUMN: entry})
        return out


def stored_fp_paths(store: Store, table: Sequence[Mapping[str, str]]) -> FpPathResult | None:
    """The stored result for this claims table, or None (not run, another table, or edited)."""
    found = store.stored_json(FP_PATHS_FILE, fp_paths_key(table))
    return None if found is None else FpPathResult.from_json(found)
