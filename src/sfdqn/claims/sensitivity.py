"""Every verdict of the claims table under each way of making an interval. Appendix C.

The claim rules were written for the percentile bootstrap (:data:`sfdqn.intervals.RULE_METHOD`)
and stay so. :func:`interval_sensitivity` reads the same results with SciPy's BCa bootstrap and
with Student's t as well (:data:`sfdqn.intervals.INTERVAL_METHODS`); a row whose verdict is not
the same under all three is *fragile*: it depends on how the interval is made, not only on the
data. How far each method's coverage falls short with the book's seed counts is measured by
:func:`sfdqn.experiments.interval_coverage.interval_coverage`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from sfdqn.claims.rules import ClaimRules
from sfdqn.claims.table import claims_table
from sfdqn.intervals import INTERVAL_METHODS, RULE_METHOD

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.experiments.results import Results

__all__ = ["IntervalSensitivity", "MethodRow", "interval_sensitivity"]


@dataclass(frozen=True)
class MethodRow:
    """One claim of the table, read under each method.

    Attributes:
        claim: The row's claim, as the claims table labels it.
        verdicts: Its verdict under each method of :attr:`IntervalSensitivity.methods`.
        measured: Its measurement in words under each method (the intervals differ).
    """

    claim: str
    verdicts: tuple[str, ...]
    measured: tuple[str, ...]

    @property
    def fragile(self) -> bool:
        """True when the verdict is not the same under every method."""
        return len(set(self.verdicts)) > 1


@dataclass(frozen=True)
class IntervalSensitivity:
    """The claims table's verdicts under every interval method.

    Attributes:
        methods: The methods, the rules' first (:data:`sfdqn.intervals.INTERVAL_METHODS`).
        rows: One per row of the claims table, in its order.
    """

    methods: tuple[str, ...]
    rows: tuple[MethodRow, ...]

    @property
    def fragile(self) -> tuple[MethodRow, ...]:
        """The rows whose verdict changes with the method."""
        return tuple(r for r in self.rows if r.fragile)

    def table(self) -> pd.DataFrame:
        """One row per claim: its verdict under each method, and whether it is fragile."""
        import pandas as pd

        return pd.DataFrame(
            [
                {"claim": r.claim}
                | {f"verdict ({m})": v for m, v in zip(self.methods, r.verdicts, strict=True)}
                | {"fragile": "yes" if r.fragile else ""}
                for r in self.rows
            ]
        ).set_index("claim")

    def annotate(self, table: list[dict[str, str]]) -> list[dict[str, str]]:
        """The rules' claims table of the same results, with an ``other intervals`` entry.

        The entry reads ``same`` where every method gives the row's verdict, else each other
        method's verdict (``t: differs``).
        """
        if [r["claim"] for r in table] != [r.claim for r in self.rows]:
            raise ValueError("annotate takes the claims table of the same results and rules")
        out = []
        for row, found in zip(table, self.rows, strict=True):
            others = [
                f"{m}: {v}"
                for m, v in zip(self.methods, found.verdicts, strict=True)
                if m != RULE_METHOD and v != row["verdict"]
            ]
            out.append(row | {"other intervals": "; ".join(others) if others else "same"})
        return out

    def words(self) -> str:
        """What the comparison shows, computed from the rows."""
        others = " and ".join(m for m in self.methods if m != RULE_METHOD)
        judged = [
            r for r in self.rows if any(v != "not testable in simulation" for v in r.verdicts)
        ]
        if not judged:
            return "No row of the claims table has a verdict to compare yet."
        if not self.fragile:
            return (
                f"Every verdict of the {len(judged)} judged rows is the same under {others} as "
                f"under the rules' {RULE_METHOD} bootstrap: none of them hangs on how the "
                "interval is made."
            )
        changed = "; ".join(
            f"{r.claim} ("
            + ", ".join(f"{m}: {v}" for m, v in zip(self.methods, r.verdicts, strict=True))
            + ")"
            for r in self.fragile
        )
        n = len(self.fragile)
        return (
            f"{n} of the {len(judged)} judged rows change verdict with the method: {changed}. "
            f"The table keeps the rules' {RULE_METHOD} verdict (the rule as committed); read "
            f"{'this row' if n == 1 else 'these rows'} as fragile: the verdict depends on how the "
            "interval is made, not only on the data. Every other verdict is the same under all "
            f"{len(self.methods)} methods."
        )


def interval_sensitivity(
    results: Results, rules: ClaimRules = ClaimRules(), rng_seed: int = 0
) -> IntervalSensitivity:
    """The claims table of ``results`` under each of :data:`sfdqn.intervals.INTERVAL_METHODS`.

    Args:
        results: The typed results of :func:`sfdqn.reproduce.reproduce`.
        rules: The values of the rules (the same for every method).
        rng_seed: The bootstrap's seed, as for :func:`sfdqn.claims.claims_table`.
    """
    tables = [claims_table(results, rules, rng_seed, method=method) for method in INTERVAL_METHODS]
    first = tables[0]
    for method, table in zip(INTERVAL_METHODS, tables, strict=True):
        if [r["claim"] for r in table] != [r["claim"] for r in first]:  # the same readings
            raise RuntimeError(f"the claims table under {method} has other rows than the rules'")
    rows = tuple(
        MethodRow(
            claim=row["claim"],
            verdicts=tuple(t[i]["verdict"] for t in tables),
            measured=tuple(t[i]["companion"] for t in tables),
        )
        for i, row in enumerate(first)
    )
    return IntervalSensitivity(tuple(INTERVAL_METHODS), rows)
