"""Intervals over seeds: one type, the bootstrap that makes it, and one way to print it.

Every headline number of the book is a statistic over training seeds (or over pairs of world
seeds) with its percentile bootstrap interval (:func:`bootstrap_interval`,
:func:`paired_bootstrap_interval`, :func:`two_sample_bootstrap_interval`). A study stores an
:class:`Interval` as JSON (:meth:`Interval.to_json`, :meth:`Interval.from_json`) and a reader
prints it with :func:`format_interval`, in one style: ``51.2 % [48.0 %, 54.3 %]`` for a share,
the estimate alone with ``(1 seed, no interval)`` where there was nothing to resample.

The percentile bootstrap is the method the claim rules were written with
(:data:`RULE_METHOD`). Each function also computes the two others a reader may prefer
(:data:`IntervalMethod`): SciPy's bias-corrected and accelerated bootstrap
(``scipy.stats.bootstrap(method="BCa")``) and, for means, Student's t. With the few seeds
of the book no bootstrap reaches its nominal coverage
(:func:`sfdqn.experiments.interval_coverage.interval_coverage` measures how far each falls
short); appendix C reads every verdict under all three
(:func:`sfdqn.claims.sensitivity.interval_sensitivity`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CONFIDENCE",
    "INTERVAL_METHODS",
    "N_RESAMPLES",
    "RULE_METHOD",
    "Interval",
    "IntervalMethod",
    "bootstrap_interval",
    "format_interval",
    "format_value",
    "paired_bootstrap_interval",
    "two_sample_bootstrap_interval",
]

CONFIDENCE: float = 0.95
"""Coverage of the bootstrap intervals (:func:`bootstrap_interval`). Assumption: the usual 95 %."""

N_RESAMPLES: int = 10_000
"""Bootstrap resamples per interval. Assumption: enough that the interval's ends move by well
under a percentage point between generator seeds, at a fraction of a second per interval."""


IntervalMethod = Literal["percentile", "BCa", "t"]
"""How an interval is made from the values: ``percentile``, the quantiles of the bootstrap
distribution (the rules' method); ``BCa``, SciPy's bias-corrected and accelerated bootstrap
(a jackknife estimate of the skew; zero width where every value is the same); ``t``, Student's
t interval of a mean (n - 1 degrees of freedom; Welch's for two unpaired sets), for means only."""

INTERVAL_METHODS: tuple[str, ...] = ("percentile", "BCa", "t")
"""Every :data:`IntervalMethod`, the rules' first."""

RULE_METHOD: str = "percentile"
"""The method every interval of the book and every claim rule uses (the rule as committed)."""


@dataclass(frozen=True)
class Interval:
    """A statistic and its percentile bootstrap interval.

    Attributes:
        estimate: The statistic of the data themselves.
        low: Lower end of the interval; NaN when there is no interval (fewer than 2 values).
        high: Upper end of the interval; NaN when there is no interval.
        n: Number of values (seeds, or pairs of seeds) the interval resamples.
        confidence: Its nominal coverage, e.g. 0.95.
    """

    estimate: float
    low: float
    high: float
    n: int
    confidence: float

    @property
    def has_interval(self) -> bool:
        """False when there were too few values to resample (the ends are NaN)."""
        return bool(np.isfinite(self.low) and np.isfinite(self.high))

    @property
    def width(self) -> float:
        """``high - low``; NaN without an interval."""
        return self.high - self.low

    def to_json(self) -> dict[str, float | int | None]:
        """The interval as stored in a study's JSON: NaN ends (no interval) as ``None``."""
        return {
            "estimate": _finite_or_none(self.estimate),
            "low": _finite_or_none(self.low),
            "high": _finite_or_none(self.high),
            "n": int(self.n),
            "confidence": float(self.confidence),
        }

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> Interval:
        """An interval from :meth:`to_json` (or an older record without ``n``/``confidence``).

        Raises:
            ValueError: ``d`` lacks ``estimate``, or a field is not a number.
        """
        if not isinstance(d, Mapping) or "estimate" not in d:
            raise ValueError(f"a stored interval needs an 'estimate', got {d!r}")

        def num(key: str, default: float) -> float:
            v = d.get(key, default)
            if v is None:
                return math.nan
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"a stored interval's {key!r} must be a number, got {v!r}")
            return float(v)

        n = d.get("n", 0)
        if isinstance(n, bool) or not isinstance(n, int | float) or n != int(n) or n < 0:
            raise ValueError(f"a stored interval's 'n' must be a count, got {n!r}")
        return cls(
            num("estimate", math.nan),
            num("low", math.nan),
            num("high", math.nan),
            int(n),
            num("confidence", CONFIDENCE),
        )

    def format(self, unit: Unit = "percent", digits: int | None = None) -> str:
        """This interval in the book's one style (:func:`format_interval`)."""
        return format_interval(self, unit, digits)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


Unit = Literal["percent", "points", "number", "signed", "count"]
"""How :func:`format_value` prints a value: ``percent`` a share as ``51.2 %``; ``points`` a
difference of shares as ``+3.1 points``; ``number`` a plain number (``0.512``); ``signed`` the
same with its sign (``+0.012``); ``count`` a whole number with thousands separators
(``1,300``)."""

_DEFAULT_DIGITS: dict[str, int] = {"percent": 1, "points": 1, "number": 3, "signed": 3, "count": 0}


def format_value(x: float | None, unit: Unit = "percent", digits: int | None = None) -> str:
    """One value in the book's style: ``n/a`` for a missing or non-finite one.

    Args:
        x: The value; a share in [0, 1] for ``percent`` and ``points``.
        unit: :data:`Unit`.
        digits: Decimal places; 1 for shares and points, 3 for numbers, 0 for counts by default.
    """
    if unit not in _DEFAULT_DIGITS:
        raise ValueError(f"unit must be one of {tuple(_DEFAULT_DIGITS)}, got {unit!r}")
    d = _DEFAULT_DIGITS[unit] if digits is None else digits
    if not isinstance(d, int) or isinstance(d, bool) or d < 0:
        raise ValueError(f"digits must be a non-negative int, got {digits!r}")
    if x is None or not math.isfinite(float(x)):
        return "n/a"
    x = float(x)
    if unit == "percent":
        return f"{100 * x:.{d}f} %"
    if unit == "points":
        return f"{100 * x:+.{d}f} points"
    if unit == "signed":
        return f"{x:+.{d}f}"
    if unit == "count":
        return f"{x:,.{d}f}"
    return f"{x:.{d}f}"


def format_interval(iv: Interval, unit: Unit = "percent", digits: int | None = None) -> str:
    """``51.2 % [48.0 %, 54.3 %]``; ``51.2 % (1 seed, no interval)`` without one.

    The one formatter of an interval in the package and the book (claims, study readers,
    chapters); ``unit`` and ``digits`` as for :func:`format_value`.
    """
    if not isinstance(iv, Interval):
        raise TypeError(f"format_interval takes an Interval, got {type(iv).__name__}")
    est = format_value(iv.estimate, unit, digits)
    if not iv.has_interval:
        return f"{est} ({iv.n} {'seed' if iv.n == 1 else 'seeds'}, no interval)"
    low, high = format_value(iv.low, unit, digits), format_value(iv.high, unit, digits)
    return f"{est} [{low}, {high}]"


def _check_bootstrap(n_resamples: int, confidence: float) -> None:
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")


def _sample(values: ArrayLike, name: str, finite: bool) -> NDArray[np.float64]:
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 0 or x.shape[0] == 0:
        raise ValueError(f"{name} must hold at least one value (along its first axis)")
    if finite and not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or infinite values (drop unfinished seeds first)")
    return x


def _ends(boot: NDArray[np.float64], confidence: float) -> tuple[float, float]:
    tail = (1.0 - confidence) / 2
    low, high = np.quantile(boot, [tail, 1.0 - tail])
    return float(low), float(high)


def _resampled(
    x: NDArray[np.float64],
    idx: NDArray[np.int64],
    statistic: Callable[[NDArray[np.float64]], float] | None,
) -> NDArray[np.float64]:
    if statistic is None:
        return x[idx].mean(axis=1)
    return np.array([statistic(x[row]) for row in idx], dtype=np.float64)


def _check_method(method: str, statistic: object) -> None:
    if method not in INTERVAL_METHODS:
        raise ValueError(f"method must be one of {INTERVAL_METHODS}, got {method!r}")
    if method == "t" and statistic is not None:
        raise ValueError("method 't' is an interval of a mean: give no statistic, or a bootstrap")


def _scipy_bca(
    statistic: Callable[..., float],
    sizes: tuple[int, ...],
    rng: np.random.Generator,
    n_resamples: int,
    confidence: float,
    *,
    means_of: tuple[NDArray[np.float64], ...] | None = None,
) -> tuple[float, float]:
    """``scipy.stats.bootstrap(method="BCa")``'s ends for ``statistic`` of index samples.

    SciPy resamples the indices ``0..size-1`` of each sample (one per entry of ``sizes``) and
    ``statistic`` reads the values at them, so a value of any shape (a seed's whole curve) is
    resampled as one. ``means_of``: the 1-D samples themselves, when the statistic is their
    mean (one sample) or the difference of their means (two): SciPy then computes it on whole
    batches of resamples, with the same draws. Where the bootstrap distribution is a single
    value (every value the same) BCa is 0/0: the interval is that value, of zero width. NaN ends
    where BCa cannot be made otherwise (a jackknife with no spread, as for a median of few values).
    """
    import warnings

    from scipy import stats

    if means_of is not None:
        data: tuple[NDArray[np.float64], ...] = means_of

        def of_data(*xs: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
            out = xs[0].mean(axis=axis)
            return out - xs[1].mean(axis=axis) if len(xs) == 2 else out

        whole, vectorized, stat = float(of_data(*data)), True, of_data
    else:
        data = tuple(np.arange(n, dtype=np.float64) for n in sizes)

        def of_indices(*idx: NDArray[np.float64]) -> float:
            return float(statistic(*(i.astype(np.int64) for i in idx)))

        whole, vectorized, stat = of_indices(*data), False, of_indices  # type: ignore[assignment]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 0/0 in a degenerate jackknife; SciPy's own warning
        found = stats.bootstrap(
            data,
            stat,
            method="BCa",
            n_resamples=n_resamples,
            confidence_level=confidence,
            vectorized=vectorized,
            random_state=rng,
        )
    if np.ptp(found.bootstrap_distribution) == 0:
        return whole, whole
    return float(found.confidence_interval.low), float(found.confidence_interval.high)


def _t_ends(mean: float, se: float, df: float, confidence: float) -> tuple[float, float]:
    from scipy import stats

    half = float(stats.t.ppf((1 + confidence) / 2, df)) * se
    return mean - half, mean + half


def bootstrap_interval(
    values: ArrayLike,
    rng: np.random.Generator,
    *,
    statistic: Callable[[NDArray[np.float64]], float] | None = None,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    method: IntervalMethod = "percentile",
) -> Interval:
    """Percentile bootstrap interval of a statistic over seeds.

    The n values (one per seed) are resampled with replacement ``n_resamples`` times; the
    interval is the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of the
    statistic over the resamples. With the same generator state the result is the same, to the
    bit. With 3 seeds there are only 10 distinct resamples, so the interval is coarse and narrower
    than the truth: it shows the spread of the seeds, not a guarantee of coverage.

    With one value there is nothing to resample: the estimate is that value and ``low`` and
    ``high`` are NaN (:attr:`Interval.has_interval` is False); ``rng`` is not drawn from.

    Args:
        values: (n, ...) one entry per seed along the first axis; finite when ``statistic`` is
            None, passed as they are to a custom ``statistic``.
        rng: The generator the resamples are drawn from (pass it explicitly, seeded).
        statistic: Maps a resample, shape (n, ...), to a number; the mean over the first axis
            (vectorised) when None.
        n_resamples: Number of bootstrap resamples; :data:`N_RESAMPLES` by default.
        confidence: Coverage of the interval; :data:`CONFIDENCE` (0.95) by default.
        method: :data:`IntervalMethod`; the percentile bootstrap (the rules') by default.
    """
    _check_bootstrap(n_resamples, confidence)
    _check_method(method, statistic)
    x = _sample(values, "values", finite=statistic is None)
    if statistic is None and x.ndim != 1:
        raise ValueError(f"values must be 1-D for the mean, got shape {x.shape}")
    n = x.shape[0]
    estimate = float(x.mean()) if statistic is None else float(statistic(x))
    if n < 2:
        return Interval(estimate, np.nan, np.nan, n, confidence)
    if method == "t":
        low, high = _t_ends(estimate, float(x.std(ddof=1)) / math.sqrt(n), n - 1, confidence)
        return Interval(estimate, low, high, n, confidence)
    if method == "BCa":
        stat = (lambda i: x[i].mean()) if statistic is None else (lambda i: statistic(x[i]))
        means = (x,) if statistic is None else None
        low, high = _scipy_bca(stat, (n,), rng, n_resamples, confidence, means_of=means)
        return Interval(estimate, low, high, n, confidence)
    idx = rng.integers(0, n, size=(n_resamples, n))
    low, high = _ends(_resampled(x, idx, statistic), confidence)
    return Interval(estimate, low, high, n, confidence)


def paired_bootstrap_interval(
    a: ArrayLike,
    b: ArrayLike,
    rng: np.random.Generator,
    *,
    statistic: Callable[[NDArray[np.float64]], float] | None = None,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    method: IntervalMethod = "percentile",
) -> Interval:
    """Percentile bootstrap interval of ``statistic(a) - statistic(b)`` over pairs.

    ``a[i]`` and ``b[i]`` are two controllers measured on the same world seed i; a resample draws
    pairs, not values, so what the seeds share (the same surface, the same noise) cancels in
    the difference. For the mean this is the interval of the mean of ``a - b``. One pair gives
    the difference and no interval (NaN ends), as in :func:`bootstrap_interval`.

    Args:
        a: (n,) the first controller, one value per seed.
        b: (n,) the second, on the same seeds in the same order.
        rng: The generator the resamples are drawn from.
        statistic: As for :func:`bootstrap_interval`; the mean when None.
        n_resamples: Number of bootstrap resamples.
        confidence: Coverage of the interval.
        method: :data:`IntervalMethod` (``t`` is the paired t interval of the mean difference).
    """
    _check_bootstrap(n_resamples, confidence)
    _check_method(method, statistic)
    x = _sample(a, "a", finite=True)
    y = _sample(b, "b", finite=True)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"a and b must be 1-D and paired (same length), got {x.shape}, {y.shape}")
    if statistic is None:
        return bootstrap_interval(
            x - y, rng, n_resamples=n_resamples, confidence=confidence, method=method
        )
    n = x.shape[0]
    estimate = float(statistic(x) - statistic(y))
    if n < 2:
        return Interval(estimate, np.nan, np.nan, n, confidence)
    if method == "BCa":  # one set of indices for both: the pairs are resampled as pairs
        stat = statistic
        low, high = _scipy_bca(
            lambda i: stat(x[i]) - stat(y[i]), (n,), rng, n_resamples, confidence
        )
        return Interval(estimate, low, high, n, confidence)
    idx = rng.integers(0, n, size=(n_resamples, n))
    boot = _resampled(x, idx, statistic) - _resampled(y, idx, statistic)
    low, high = _ends(boot, confidence)
    return Interval(estimate, low, high, n, confidence)


def two_sample_bootstrap_interval(
    a: ArrayLike,
    b: ArrayLike,
    rng: np.random.Generator,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    method: IntervalMethod = "percentile",
) -> Interval:
    """Percentile bootstrap interval of ``mean(a) - mean(b)`` for two unpaired sets of seeds.

    Each set is resampled on its own (``a`` first, then ``b``, from the same generator), as for
    two models trained from their own seeds. NaN ends when either set has a single value;
    :attr:`Interval.n` is the smaller of the two sizes.

    Args:
        a: (n_a,) values of the first, finite.
        b: (n_b,) values of the second, finite.
        rng: The generator the resamples are drawn from.
        n_resamples: Number of bootstrap resamples.
        confidence: Coverage of the interval.
        method: :data:`IntervalMethod` (``t``: Welch's interval, Welch-Satterthwaite df).
    """
    _check_bootstrap(n_resamples, confidence)
    _check_method(method, None)
    x = _sample(a, "a", finite=True)
    y = _sample(b, "b", finite=True)
    if x.ndim != 1 or y.ndim != 1:
        raise ValueError("a and b must be 1-D")
    estimate = float(x.mean() - y.mean())
    n = min(x.shape[0], y.shape[0])
    if n < 2:
        return Interval(estimate, np.nan, np.nan, n, confidence)
    if method == "t":
        va, vb = x.var(ddof=1) / x.shape[0], y.var(ddof=1) / y.shape[0]
        se = math.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (x.shape[0] - 1) + vb**2 / (y.shape[0] - 1)) if se else 1.0
        low, high = _t_ends(estimate, se, df, confidence)
        return Interval(estimate, low, high, n, confidence)
    if method == "BCa":
        sizes = (x.shape[0], y.shape[0])
        low, high = _scipy_bca(
            lambda i, j: x[i].mean() - y[j].mean(),
            sizes,
            rng,
            n_resamples,
            confidence,
            means_of=(x, y),
        )
        return Interval(estimate, low, high, n, confidence)
    ia = rng.integers(0, x.shape[0], size=(n_resamples, x.shape[0]))
    ib = rng.integers(0, y.shape[0], size=(n_resamples, y.shape[0]))
    low, high = _ends(x[ia].mean(axis=1) - y[ib].mean(axis=1), confidence)
    return Interval(estimate, low, high, n, confidence)
