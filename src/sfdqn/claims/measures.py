"""What the claims measure: a curve's peak and stability (Sec. V-B), intervals over seeds.

:func:`peak_step` and :func:`seed_stability` read the learning curves; :class:`Bootstrap` gives
every interval of the claims its own named generator stream, at the rules' confidence.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.claims.rules import ClaimRules
from sfdqn.intervals import (
    RULE_METHOD,
    Interval,
    IntervalMethod,
    bootstrap_interval,
    paired_bootstrap_interval,
    two_sample_bootstrap_interval,
)
from sfdqn.seeding import rng as child_rng

__all__ = ["Bootstrap", "mean_curve", "peak_step", "seed_stability", "stability"]


def peak_step(steps: ArrayLike, curve: ArrayLike, tolerance: float = 0.02) -> int:
    """First evaluation step at which ``curve`` is within ``tolerance`` of its maximum."""
    steps = np.asarray(steps)
    curve = np.asarray(curve, dtype=np.float64)
    if curve.size == 0 or steps.shape != curve.shape:
        raise ValueError("steps and curve must be non-empty and of the same shape")
    return int(steps[np.flatnonzero(curve >= np.nanmax(curve) - tolerance)[0]])


def _late(steps: np.ndarray, after: float) -> np.ndarray:
    late = steps > after
    if not late.any():
        late = steps >= steps[len(steps) // 2]  # short runs: the second half
    return late


def seed_stability(steps: ArrayLike, curves: ArrayLike, after: float) -> NDArray[np.float64]:
    """Per seed, the standard deviation of precision over the evaluations after ``after``.

    Lower is more stable (Sec. V-B: "the deeper model tend to produce more stable action
    prediction"). Runs shorter than ``after`` use their second half. NaN evaluations are
    skipped; a seed with none left is NaN.

    Args:
        steps: (K,) time steps of the evaluations.
        curves: (S, K) precision per seed, or (K,) for one seed.
        after: Only the evaluations after this step count.

    Returns:
        (S,).
    """
    late = _late(np.asarray(steps), after)
    x = np.atleast_2d(np.asarray(curves, dtype=np.float64))[:, late]
    finite = np.isfinite(x)
    count = finite.sum(axis=1)
    safe = np.maximum(count, 1)
    mean = np.where(finite, x, 0.0).sum(axis=1) / safe
    var = np.where(finite, (x - mean[:, None]) ** 2, 0.0).sum(axis=1) / safe
    return np.where(count > 0, np.sqrt(var), np.nan)


def stability(steps: ArrayLike, curves: ArrayLike, after: float) -> float:
    """Mean over seeds of the standard deviation of precision over the evaluations after ``after``.

    Lower is more stable. Curves have shape (seeds, K). See :func:`seed_stability`.
    """
    return float(np.nanmean(seed_stability(steps, curves, after)))


def mean_curve(curves: np.ndarray) -> np.ndarray:
    """Mean over seeds (axis 0), skipping NaN; NaN without a warning where no seed has a value."""
    finite = np.isfinite(curves)
    count = finite.sum(axis=0)
    total = np.where(finite, curves, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


@dataclass(frozen=True)
class Bootstrap:
    """Intervals at ``rules.confidence`` with ``rules.n_resamples``, each from its own stream.

    An interval named ``name`` draws from :func:`sfdqn.seeding.rng` ``(rng_seed,
    f"{prefix}/{name}")``, so a row's interval does not depend on the other rows.

    Attributes:
        rules: The levels of the intervals.
        rng_seed: The seed of every stream.
        prefix: The first part of every stream's name.
        method: How the intervals are made (:data:`sfdqn.intervals.IntervalMethod`): the rules'
            percentile bootstrap, or another for :mod:`sfdqn.claims.sensitivity`. Under ``t``
            an interval of a statistic that is not a mean (the peak step) is BCa's.
    """

    rules: ClaimRules
    rng_seed: int
    prefix: str = "claims"
    method: IntervalMethod = RULE_METHOD  # type: ignore[assignment]

    def stream(self, name: str) -> np.random.Generator:
        """The generator of the interval named ``name``."""
        return child_rng(self.rng_seed, f"{self.prefix}/{name}")

    def interval(
        self,
        values: ArrayLike,
        name: str,
        statistic: Callable[[NDArray[np.float64]], float] | None = None,
    ) -> Interval:
        """:func:`sfdqn.intervals.bootstrap_interval` over seeds (the mean unless ``statistic``)."""
        method = "BCa" if self.method == "t" and statistic is not None else self.method
        return bootstrap_interval(
            values,
            self.stream(name),
            statistic=statistic,
            n_resamples=self.rules.n_resamples,
            confidence=self.rules.confidence,
            method=method,  # type: ignore[arg-type]
        )

    def paired(self, a: ArrayLike, b: ArrayLike, name: str) -> Interval:
        """:func:`sfdqn.intervals.paired_bootstrap_interval` of ``mean(a - b)``."""
        return paired_bootstrap_interval(
            a,
            b,
            self.stream(name),
            n_resamples=self.rules.n_resamples,
            confidence=self.rules.confidence,
            method=self.method,
        )

    def two_sample(self, a: ArrayLike, b: ArrayLike, name: str) -> Interval:
        """:func:`sfdqn.intervals.two_sample_bootstrap_interval` of ``mean(a) - mean(b)``."""
        return two_sample_bootstrap_interval(
            a,
            b,
            self.stream(name),
            n_resamples=self.rules.n_resamples,
            confidence=self.rules.confidence,
            method=self.method,
        )
