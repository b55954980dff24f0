"""How often an interval over a few seeds covers the truth, for each method. Appendix C.

The book's intervals are over 10, 5 or 3 seeds. A bootstrap interval is only as good as the
resamples of so few values: with 3 seeds there are 10 distinct resamples. This study draws
``reps`` sets of ``n`` values from a normal distribution whose mean is known, makes each
method's 95 % interval of the mean (:data:`sfdqn.intervals.INTERVAL_METHODS`: the rules'
percentile bootstrap, SciPy's BCa, Student's t) and counts how often it covers that mean: the
coverage a reader should have in mind where the book prints an interval over ``n`` seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.config import check_ints, check_reals, check_tuple
from sfdqn.intervals import CONFIDENCE, INTERVAL_METHODS, RULE_METHOD, bootstrap_interval

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CoverageConfig", "CoverageResult", "CoverageRow", "interval_coverage"]


@dataclass(frozen=True)
class CoverageConfig:
    """What :func:`interval_coverage` draws.

    Attributes:
        seed_counts: The numbers of seeds n (the book's: 3 for every ablation, 5 for the 10-conv
            model, 10 for the 2-conv one).
        reps: Sets of n values drawn per n. Assumption: 400, a coverage to about +-2 points.
        n_resamples: Bootstrap resamples per interval. Assumption: 2,000 (the book's intervals
            use 10,000; the ends move by far less than the coverage's own error).
        mean: The true mean, in [0, 1]. Assumption: 0.5, a precision as the book's.
        sd: The spread of one seed's value. Assumption: 0.05, about the spread of the 2-conv
            model's final precision over its 10 seeds.
        seed: The generator's seed.
    """

    seed_counts: tuple[int, ...] = (3, 5, 10)
    reps: int = 400
    n_resamples: int = 2_000
    mean: float = 0.5
    sd: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        check_tuple(self, "seed_counts", "int", min_length=1, low=2, distinct=True)
        check_ints(self, "reps", "n_resamples", low=1)
        check_ints(self, "seed", low=0)
        check_reals(self, "sd", low=0.0, low_open=True)
        check_reals(self, "mean", low=0.0, high=1.0)  # a precision

    @classmethod
    def smoke(cls) -> CoverageConfig:
        """A few seconds' worth, for tests and the smoke book (coverage to about +-7 points)."""
        return cls(reps=40, n_resamples=500)


@dataclass(frozen=True)
class CoverageRow:
    """One method at one seed count.

    Attributes:
        n: Seeds per interval.
        method: The interval method.
        coverage: Share of the ``reps`` intervals that hold the true mean.
        mean_width: Mean width of those intervals, in units of the values.
    """

    n: int
    method: str
    coverage: float
    mean_width: float


@dataclass(frozen=True)
class CoverageResult:
    """The coverage of every method at every seed count.

    Attributes:
        config: What was drawn.
        confidence: The intervals' nominal coverage.
        rows: One per seed count and method, the seed counts in order.
    """

    config: CoverageConfig
    confidence: float
    rows: tuple[CoverageRow, ...]

    def of(self, n: int, method: str) -> CoverageRow:
        """The row of ``method`` at ``n`` seeds."""
        for row in self.rows:
            if row.n == n and row.method == method:
                return row
        raise KeyError(f"no row for n={n}, method={method!r}")

    def table(self) -> pd.DataFrame:
        """Coverage (and mean width, in points of precision) per seed count and method."""
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "seeds": r.n,
                    "method": r.method,
                    "coverage": f"{100 * r.coverage:.0f} %",
                    "mean width": f"{100 * r.mean_width:.1f} points",
                }
                for r in self.rows
            ]
        ).set_index(["seeds", "method"])

    def words(self) -> str:
        """What the coverage says about the book's intervals, computed from the rows."""
        nominal = f"{100 * self.confidence:.0f} %"
        parts = []
        for n in self.config.seed_counts:
            cells = ", ".join(f"{m} {100 * self.of(n, m).coverage:.0f} %" for m in INTERVAL_METHODS)
            parts.append(f"with {n} seeds {cells}")
        rule = [self.of(n, RULE_METHOD).coverage for n in self.config.seed_counts]
        short = [n for n, c in zip(self.config.seed_counts, rule, strict=True) if c < 0.9]
        text = f"Nominal coverage {nominal}; measured: " + "; ".join(parts) + "."
        if short:
            ns = " and ".join([", ".join(str(n) for n in short[:-1]), str(short[-1])][-2:])
            ns = str(short[0]) if len(short) == 1 else ns
            text += (
                f" With {ns} seeds the rules' {RULE_METHOD} interval covers the true mean "
                f"markedly less often than its label says: read such an interval as the spread "
                "of those seeds, not as a 95 % statement."
            )
        bca_gain = max(
            self.of(n, "BCa").coverage - self.of(n, RULE_METHOD).coverage
            for n in self.config.seed_counts
        )
        if bca_gain < 0.05:
            text += (
                " BCa's corrections do not close that gap at these seed counts (its acceleration "
                "is a jackknife over the same few values)"
            )
            t_ok = all(
                self.of(n, "t").coverage >= self.confidence - 0.05 for n in self.config.seed_counts
            )
            text += (
                "; Student's t comes near its label, at the price of much wider intervals."
                if t_ok
                else "."
            )
        return text


def interval_coverage(cfg: CoverageConfig = CoverageConfig()) -> CoverageResult:
    """The coverage of each method's interval of a mean over ``n`` normal draws.

    Each seed count draws its own ``reps`` sets from ``sfdqn.seeding.rng(cfg.seed,
    f"coverage/{n}")``; every method reads the same sets (paired), each with its own bootstrap
    stream, so the result is the same to the bit for the same config.
    """
    from sfdqn.seeding import rng as child_rng

    rows = []
    for n in cfg.seed_counts:
        draws = child_rng(cfg.seed, f"coverage/{n}").normal(cfg.mean, cfg.sd, size=(cfg.reps, n))
        for method in INTERVAL_METHODS:
            boot = child_rng(cfg.seed, f"coverage/{n}/{method}")
            hits, widths = 0, []
            for values in draws:
                iv = bootstrap_interval(
                    values,
                    boot,
                    n_resamples=cfg.n_resamples,
                    method=method,  # type: ignore[arg-type]
                )
                hits += int(iv.low <= cfg.mean <= iv.high)
                widths.append(iv.width)
            rows.append(CoverageRow(n, method, hits / cfg.reps, float(np.mean(widths))))
    return CoverageResult(cfg, CONFIDENCE, tuple(rows))
