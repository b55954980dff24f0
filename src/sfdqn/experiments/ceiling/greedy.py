"""The Eq. 2-greedy actions, their tie-breaking and what they score on the paper's metric."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    pass


# ------------------------------------------------------------------ greedy and precision
def _q_array(q: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"q must be a non-empty (n, actions) array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("q contains NaN or infinite values")
    return arr


def strict_good(q: ArrayLike, eps: float) -> NDArray[np.bool_]:
    """The Eq. 2-greedy actions: ``max_a Q(s, a) - Q(s, a) <= eps``, (n, A) bool.

    ``eps = 0`` gives exactly the argmax set (every action that ties for the maximum); the
    state's argmax is always in the set.
    """
    arr = _q_array(q)
    if isinstance(eps, bool) or not isinstance(eps, int | float | np.integer | np.floating):
        raise TypeError(f"eps must be a real number, got {eps!r}")
    if not math.isfinite(eps) or eps < 0:
        raise ValueError(f"eps must be finite and non-negative, got {eps}")
    return arr.max(axis=1, keepdims=True) - arr <= float(eps)  # the gap, as it is reported


def _bool_masks(chosen: ArrayLike, good: ArrayLike) -> tuple[NDArray, NDArray]:
    c, g = np.asarray(chosen), np.asarray(good)
    if c.dtype != np.bool_ or g.dtype != np.bool_:
        raise TypeError("chosen and good must be bool arrays")
    if c.ndim != 2 or c.shape != g.shape or c.shape[0] == 0:
        raise ValueError(
            f"chosen and good must be non-empty (n, A) of one shape: {c.shape}, {g.shape}"
        )
    if not np.all(c.any(axis=1)):
        raise ValueError("every state needs at least one chosen action")
    return c, g


@dataclass(frozen=True)
class TieBreakHits:
    """Per state, the chance that a policy choosing among ``chosen`` picks a good action.

    Attributes:
        expected: (n,) ``|chosen & good| / |chosen|``: a uniform choice among the ties.
        best: (n,) 1 where some chosen action is good (the luckiest tie-breaking).
        worst: (n,) 1 where every chosen action is good (the unluckiest).
    """

    expected: NDArray[np.float64]
    best: NDArray[np.float64]
    worst: NDArray[np.float64]


def tie_break_hits(chosen: ArrayLike, good: ArrayLike) -> TieBreakHits:
    """Hits of a policy that takes one of ``chosen`` (n, A) against the good sets ``good``.

    The mean of a field over states is a precision of Sec. V-B. ``chosen`` all True is the
    uniformly random policy (expected ``|G| / A``, :func:`sfdqn.metrics.random_precision`); a
    one-hot row is a deterministic action.
    """
    c, g = _bool_masks(chosen, good)
    both = (c & g).sum(axis=1)
    return TieBreakHits(
        expected=both / c.sum(axis=1),
        best=(both > 0).astype(np.float64),
        worst=(both == c.sum(axis=1)).astype(np.float64),
    )


def class_summary(values: ArrayLike, classes: ArrayLike, shares: ArrayLike) -> dict[str, Any]:
    r"""Per-class means of per-state hits and their weighted sum :math:`\sum_k w_k p_k`.

    Args:
        values: (n,) per-state hit (1/0, or an expected hit).
        classes: (n,) band class of each state (:func:`sfdqn.metrics.band_class`).
        shares: (3,) the weights :math:`w_k`, e.g. D_test's class shares
            (:func:`sfdqn.metrics.class_shares`), so that a subset drawn per class stands for
            the whole test set.

    Returns:
        ``precision`` (:func:`sfdqn.metrics.weighted_precision`; NaN when a weighted class has
        no state), ``class_precision`` {below, in, above} (None for an empty class) and
        ``subset_mean`` (the unweighted mean over the n states).
    """
    from sfdqn.metrics import BAND_CLASSES, weighted_precision

    v = np.asarray(values, dtype=np.float64)
    cls = np.asarray(classes)
    if v.ndim != 1 or v.size == 0 or cls.shape != v.shape:
        raise ValueError("values and classes must be non-empty and of one shape (n,)")
    per = np.array([v[cls == k].mean() if np.any(cls == k) else np.nan for k in range(3)])
    return {
        "precision": weighted_precision(shares, per),
        "class_precision": {
            name: (None if np.isnan(p) else float(p))
            for name, p in zip(BAND_CLASSES, per, strict=True)
        },
        "subset_mean": float(v.mean()),
    }


def in_band_gaps(q: ArrayLike, unchanged: ArrayLike) -> NDArray[np.float64]:
    """Per state, ``max_a Q(s, a) - max_{a in A_uc} Q(s, a)`` (>= 0): what A_uc forgoes.

    Args:
        q: (n, A) Q values.
        unchanged: (A,) bool mask of A_uc (:meth:`sfdqn.actions.ActionSubsets.mask`).
    """
    arr = _q_array(q)
    mask = np.asarray(unchanged)
    if mask.dtype != np.bool_ or mask.shape != (arr.shape[1],) or not mask.any():
        raise ValueError(f"unchanged must be a non-empty bool mask of shape ({arr.shape[1]},)")
    return arr.max(axis=1) - arr[:, mask].max(axis=1)


@dataclass(frozen=True)
class ShareSolve:
    """:func:`share_for_precision`'s answer.

    Attributes:
        share: The in-band share w solving ``w p_in + (1 - w) p_out = target``, in [0, 1];
            None when no share in [0, 1] solves it.
        note: What the answer means, in words.
    """

    share: float | None
    note: str


def share_for_precision(p_in: float, target: float = 0.8, p_out: float = 1.0) -> ShareSolve:
    """The in-band share at which ``w p_in + (1 - w) p_out`` equals ``target``.

    With ``p_out = 1`` (perfect outside the band) and ``p_in < target``, the precision falls
    with the in-band share and reaches ``target`` at ``w = (1 - target) / (1 - p_in)``: shares
    up to it keep the precision at or above the target. When ``p_in`` and ``p_out`` lie on the
    same side of the target no share solves it (the note says on which side the precision
    stays); when they are equal to it, every share does (``share`` 1.0).
    """
    for name, value in (("p_in", p_in), ("target", target), ("p_out", p_out)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise TypeError(f"{name} must be a real number, got {value!r}")
        if not 0.0 <= float(value) <= 1.0:
            raise ValueError(f"{name} must be a precision in [0, 1], got {value}")
    p_in, target, p_out = float(p_in), float(target), float(p_out)
    if p_in == p_out:
        if p_in == target:
            return ShareSolve(1.0, f"the precision is {target} at every share")
        side = "above" if p_in > target else "below"
        return ShareSolve(
            None, f"no share works: the precision is {p_in:.3f} at every share, {side} {target}"
        )
    w = (p_out - target) / (p_out - p_in)
    if 0.0 <= w <= 1.0:
        trend = "at most" if p_in < p_out else "at least"
        return ShareSolve(
            float(w), f"the precision is >= {target} for in-band shares {trend} {w:.3f}"
        )
    lo, hi = sorted((p_in, p_out))
    side = "above" if lo > target else "below"
    return ShareSolve(
        None,
        f"no share works: the precision stays in [{lo:.3f}, {hi:.3f}], "
        f"{side} {target}, at every share",
    )
