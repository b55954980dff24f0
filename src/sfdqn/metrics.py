r"""Precision of action prediction (Sec. V-B), its floor and its ceiling. Chapter 6.

The paper evaluates a Q-network by "checking if the action given by the SFDQN is in the list of
good actions, while good action is determined by the ContactRate of input state": below the band
the actions that increase ContactRate (A_ic), inside it those with trivial effect (A_uc), above
it those that decrease it (A_dc). The *precision* is the share of test states whose greedy action
is good:

.. math:: precision = \frac{1}{n} \sum_{i=1}^{n} [a_i \in G(s_i)]

With the simulator's ground truth (:func:`sfdqn.dataset.true_good_actions`) in place of the
subsets, the same formula gives the *true precision*. For context the paper could not give:

* a uniformly random policy has expected precision ``mean_i |G(s_i)| / 9`` (the floor);
* the behaviour policy's own actions on the test units (:func:`behaviour_precision`);
* an oracle that always picks a good action where one exists scores the share of states with a
  non-empty good set (the ceiling, the paper's "theoretical maximum").

Precision splits over the ContactRate classes of the test set (:func:`precision_decomposition`),

.. math:: precision = \sum_k w_k \, p_k, \qquad k \in \{below, in, above\},

with :math:`w_k` the share of test states in class :math:`k` and :math:`p_k` the precision on
them, so a policy that is good in the most frequent class scores high with little else. Between
floor and ceiling, :func:`chance_corrected` places a precision on a common scale. The paper reads
a learning curve's peak and its final level (Fig. 7): :func:`curve_peak` and :func:`curve_final`.
The paper reports single runs; the companion trains several seeds and reports percentile
bootstrap intervals over them (:func:`bootstrap_interval`), and for two controllers run on the
same world seeds the interval of their difference over the pairs
(:func:`paired_bootstrap_interval`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.intervals import (
    CONFIDENCE,
    N_RESAMPLES,
    Interval,
    bootstrap_interval,
    paired_bootstrap_interval,
    two_sample_bootstrap_interval,
)

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset

__all__ = [
    "BAND_CLASSES",
    "CONFIDENCE",
    "FINAL_EVALUATIONS",
    "N_RESAMPLES",
    "CurvePeak",
    "CurveShape",
    "Interval",
    "PrecisionDecomposition",
    "band_class",
    "behaviour_precision",
    "bootstrap_interval",
    "chance_corrected",
    "class_precision",
    "class_shares",
    "constant_precision",
    "curve_final",
    "curve_peak",
    "curve_summary",
    "oracle_precision",
    "paired_bootstrap_interval",
    "paper_good_actions",
    "precision",
    "precision_decomposition",
    "random_precision",
    "two_sample_bootstrap_interval",
    "weighted_precision",
]

BAND_CLASSES: tuple[str, str, str] = ("below", "in", "above")
"""Names of the ContactRate classes of :func:`band_class`, in index order."""

FINAL_EVALUATIONS: int = 10
"""Evaluations at the end of a learning curve whose mean is its *final* level (:func:`curve_final`).

Assumption: the paper reads its curves by eye (Fig. 7); 10 evaluations average out the
evaluation-to-evaluation flips of the greedy policy while staying at the end of training.
"""


def _rates(contact_rates: ArrayLike) -> NDArray[np.float64]:
    rates = np.asarray(contact_rates, dtype=np.float64)
    if rates.ndim != 1:
        raise ValueError(f"contact_rates must be 1-D, got shape {rates.shape}")
    if not np.all(np.isfinite(rates)):
        raise ValueError("contact_rates contains NaN or infinite values")
    return rates


def _mask(good_mask: ArrayLike) -> NDArray[np.bool_]:
    mask = np.asarray(good_mask)
    if mask.dtype != np.bool_ or mask.ndim != 2 or mask.shape[1] != NUM_ACTIONS:
        raise ValueError(
            f"good_mask must be a bool array of shape (n, {NUM_ACTIONS}), got {mask.dtype} "
            f"{mask.shape}"
        )
    return mask


def band_class(contact_rates: ArrayLike, reward_cfg: RewardConfig | None = None) -> NDArray:
    """0 below the band (cr < cr_min), 1 inside [cr_min, cr_max], 2 above (cr > cr_max)."""
    cfg = RewardConfig() if reward_cfg is None else reward_cfg
    rates = _rates(contact_rates)
    return np.where(rates < cfg.cr_min, 0, np.where(rates > cfg.cr_max, 2, 1)).astype(np.int64)


def paper_good_actions(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> NDArray[np.bool_]:
    """The paper's good actions per state (Sec. V-B): A_ic below, A_uc inside, A_dc above.

    Args:
        contact_rates: (n,) ContactRate of each state.
        subsets: A_ic, A_dc, A_uc of Algorithm 1.
        reward_cfg: The band [cr_min, cr_max] (inclusive); the paper's [20, 40] by default.

    Returns:
        (n, 9) bool.
    """
    table = np.stack(
        [subsets.mask("increase"), subsets.mask("unchanged"), subsets.mask("decrease")]
    )
    return table[band_class(contact_rates, reward_cfg)]


def _hits(actions: ArrayLike, good_mask: ArrayLike) -> NDArray[np.float64]:
    """1.0 where a state's action is in its good set, else 0.0, (n,); checks the inputs."""
    mask = _mask(good_mask)
    acts = np.asarray(actions)
    if acts.shape != (mask.shape[0],) or acts.dtype.kind not in "iu":
        raise ValueError(f"actions must be integers of shape ({mask.shape[0]},), got {acts.shape}")
    if mask.shape[0] == 0:
        raise ValueError("precision of an empty set of states is undefined")
    if np.any(acts < 0) or np.any(acts >= NUM_ACTIONS):
        raise ValueError(f"actions must lie in 0..{NUM_ACTIONS - 1}")
    return mask[np.arange(mask.shape[0]), acts].astype(np.float64)


def _classes(classes: ArrayLike, n: int) -> NDArray[np.int64]:
    cls = np.asarray(classes)
    if cls.shape != (n,) or cls.dtype.kind not in "iu":
        raise ValueError(f"classes must be integers of shape ({n},), got {cls.dtype} {cls.shape}")
    if np.any(cls < 0) or np.any(cls >= len(BAND_CLASSES)):
        raise ValueError(f"classes must lie in 0..{len(BAND_CLASSES) - 1} (see band_class)")
    return cls.astype(np.int64)


def precision(actions: ArrayLike, good_mask: ArrayLike) -> float:
    """Share of states whose action is good: ``mean(good_mask[i, actions[i]])`` (Sec. V-B).

    Args:
        actions: (n,) chosen action per state, in 0..8.
        good_mask: (n, 9) bool, the good set of each state.
    """
    return float(_hits(actions, good_mask).mean())


def class_precision(
    actions: ArrayLike, good_mask: ArrayLike, classes: ArrayLike
) -> NDArray[np.float64]:
    r"""Precision within each ContactRate class of :func:`band_class`, (3,); NaN for an empty one.

    :math:`p_k = \frac{1}{n_k} \sum_{i: c_i = k} [a_i \in G(s_i)]` for k = below, in, above
    the band of Eq. 2.

    Args:
        actions: (n,) chosen action per state, in 0..8.
        good_mask: (n, 9) bool, the good set of each state.
        classes: (n,) class of each state, 0..2 (:func:`band_class`).
    """
    hits = _hits(actions, good_mask)
    cls = _classes(classes, len(hits))
    out = np.full(len(BAND_CLASSES), np.nan)
    for k in range(len(BAND_CLASSES)):
        if np.any(cls == k):
            out[k] = hits[cls == k].mean()
    return out


def class_shares(classes: ArrayLike) -> NDArray[np.float64]:
    """Share of the states in each ContactRate class, :math:`w_k = n_k / n`, (3,), sum 1.

    Args:
        classes: (n,) class of each state, 0..2 (:func:`band_class`), n > 0.
    """
    cls = np.asarray(classes)
    if cls.ndim != 1:
        raise ValueError(f"classes must be 1-D, got shape {cls.shape}")
    cls = _classes(cls, cls.shape[0])
    if cls.size == 0:
        raise ValueError("class shares of an empty set of states are undefined")
    return np.bincount(cls, minlength=len(BAND_CLASSES)).astype(np.float64) / cls.size


def weighted_precision(shares: ArrayLike, class_precisions: ArrayLike) -> float:
    r""":math:`\sum_k w_k p_k`: precision from class shares and per-class precisions.

    A class with no states (:math:`w_k = 0`, :math:`p_k` NaN) adds nothing; a class with
    states but a NaN precision makes the sum NaN.

    Args:
        shares: (3,) :math:`w_k`, non-negative, summing to 1 (:func:`class_shares`).
        class_precisions: (3,) :math:`p_k` (:func:`class_precision`).
    """
    w = np.asarray(shares, dtype=np.float64)
    p = np.asarray(class_precisions, dtype=np.float64)
    if w.shape != (len(BAND_CLASSES),) or p.shape != w.shape:
        raise ValueError(f"shares and class_precisions must have shape ({len(BAND_CLASSES)},)")
    if np.any(w < 0) or not np.isclose(w.sum(), 1.0):
        raise ValueError(f"shares must be non-negative and sum to 1, got {w.tolist()}")
    return float(np.sum(np.where(w > 0, w * p, 0.0)))


@dataclass(frozen=True)
class PrecisionDecomposition:
    """Precision split over the ContactRate classes: ``sum_k shares[k] * class_precision[k]``.

    Attributes:
        shares: (3,) share of the states below, in and above the band (:func:`class_shares`).
        class_precision: (3,) precision on each class, NaN for an empty one.
        precision: The weighted sum, equal to :func:`precision` on the same states.
    """

    shares: NDArray[np.float64]
    class_precision: NDArray[np.float64]
    precision: float


def precision_decomposition(
    actions: ArrayLike, good_mask: ArrayLike, classes: ArrayLike
) -> PrecisionDecomposition:
    """Class shares, per-class precisions and their weighted sum (the precision of Sec. V-B).

    Args:
        actions: (n,) chosen action per state, in 0..8.
        good_mask: (n, 9) bool, the good set of each state.
        classes: (n,) class of each state, 0..2 (:func:`band_class`).
    """
    per_class = class_precision(actions, good_mask, classes)
    shares = class_shares(classes)
    return PrecisionDecomposition(shares, per_class, weighted_precision(shares, per_class))


def chance_corrected(value: ArrayLike, random: float, oracle: float) -> float | NDArray[np.float64]:
    """Precision on the scale from chance to the ceiling: ``(p - random) / (oracle - random)``.

    0 is a uniformly random policy (:func:`random_precision`), 1 the oracle
    (:func:`oracle_precision`); negative is worse than chance. Works for either metric, the
    paper's (oracle 1.0: every state has a paper-good action) or the true one, as long as all
    three numbers are on the same metric and the same states.

    When ``oracle == random`` (every action good everywhere, or none anywhere) no policy can be
    told from chance and the result is NaN, not an error, so that tables can still be made; an
    oracle below chance is impossible for real data and raises ``ValueError``.

    Args:
        value: Precision p, a number or an array (e.g. one per seed).
        random: Expected precision of a uniformly random policy on the same metric and states.
        oracle: The metric's ceiling on the same states.

    Returns:
        A float for a scalar ``value``, else an array of its shape.
    """
    p = np.asarray(value, dtype=np.float64)
    if oracle < random:
        raise ValueError(f"oracle ({oracle}) below random ({random}): not the same metric?")
    out = np.full(p.shape, np.nan) if oracle == random else (p - random) / (oracle - random)
    return float(out) if out.ndim == 0 else out


def random_precision(good_mask: ArrayLike) -> float:
    """Expected precision of a uniformly random policy: ``mean_i |G(s_i)| / 9`` (the floor)."""
    mask = _mask(good_mask)
    if mask.shape[0] == 0:
        raise ValueError("precision of an empty set of states is undefined")
    return float(mask.sum(axis=1).mean() / NUM_ACTIONS)


def constant_precision(good_mask: ArrayLike) -> float:
    """Precision of the best single action, the same for every state: ``max_a mean_i G(s_i, a)``.

    What a policy that ignores the state can reach (the action chosen knowing the test states'
    good sets). A trained network whose greedy action barely changes scores about this.
    """
    mask = _mask(good_mask)
    if mask.shape[0] == 0:
        raise ValueError("precision of an empty set of states is undefined")
    return float(mask.mean(axis=0).max())


def oracle_precision(good_mask: ArrayLike) -> float:
    """Precision of an oracle that picks a good action wherever one exists (the ceiling).

    This is the paper's "theoretical maximum": the share of states with a non-empty good set.
    """
    mask = _mask(good_mask)
    if mask.shape[0] == 0:
        raise ValueError("precision of an empty set of states is undefined")
    return float(mask.any(axis=1).mean())


def behaviour_precision(dataset: OfflineDataset, good_mask_frames: ArrayLike) -> float:
    """Precision of the behaviour policy's own actions on a dataset's units.

    Args:
        dataset: Usually D_test.
        good_mask_frames: (F, 9) bool good set per *frame* of ``dataset`` (e.g.
            ``paper_good_actions(dataset.contact_rates, ...)`` or ``true_good_actions(dataset)``);
            unit i is judged on the frame of its s.
    """
    mask = _mask(good_mask_frames)
    if mask.shape[0] != dataset.num_frames:
        raise ValueError(
            f"good_mask_frames has {mask.shape[0]} rows, the dataset has "
            f"{dataset.num_frames} frames"
        )
    return precision(dataset.action, mask[dataset.obs_index])


@dataclass(frozen=True)
class CurveShape:
    """What chapter 6 reads off one precision curve (Fig. 7's claims as numbers).

    Attributes:
        peak_precision: Highest precision of the curve.
        peak_step: Earliest time step at which the curve reaches ``peak_precision``.
        reach_step: Earliest time step at which the curve reaches ``reach_fraction`` of its
            peak ("reached its performance peak after ... steps").
        final_mean: Mean precision over the last ``tail_fraction`` of the evaluations.
        final_std: Standard deviation over the same tail (stability: spread around the level).
        volatility: Mean absolute change between consecutive evaluations over the tail
            (stability: how much the greedy policy flips from one recording to the next).
    """

    peak_precision: float
    peak_step: int
    reach_step: int
    final_mean: float
    final_std: float
    volatility: float


def curve_summary(
    eval_steps: ArrayLike,
    precision_curve: ArrayLike,
    *,
    reach_fraction: float = 0.95,
    tail_fraction: float = 0.5,
) -> CurveShape:
    """Peak, time to (nearly) peak, and stability of one precision curve.

    Args:
        eval_steps: (K,) time steps of the evaluations.
        precision_curve: (K,) precision at each.
        reach_fraction: Share of the peak that counts as "reached the peak". Assumption: 0.95.
        tail_fraction: Share of the evaluations, at the end, over which the final level and the
            stability are measured. Assumption: the second half of training.
    """
    steps = np.asarray(eval_steps, dtype=np.int64)
    curve = np.asarray(precision_curve, dtype=np.float64)
    if curve.ndim != 1 or curve.shape != steps.shape or len(curve) == 0:
        raise ValueError("eval_steps and precision_curve must be 1-D, non-empty, same length")
    if not np.all(np.isfinite(curve)):
        raise ValueError("precision_curve contains NaN (an unfinished run?)")
    if not 0.0 < reach_fraction <= 1.0 or not 0.0 < tail_fraction <= 1.0:
        raise ValueError("reach_fraction and tail_fraction must be in (0, 1]")
    peak = int(np.argmax(curve))
    reach = int(np.argmax(curve >= reach_fraction * curve[peak]))
    tail = curve[len(curve) - max(1, round(tail_fraction * len(curve))) :]
    return CurveShape(
        peak_precision=float(curve[peak]),
        peak_step=int(steps[peak]),
        reach_step=int(steps[reach]),
        final_mean=float(tail.mean()),
        final_std=float(tail.std()),
        volatility=float(np.abs(np.diff(tail)).mean()) if len(tail) > 1 else 0.0,
    )


def _quiet_nanmean(x: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """``nanmean`` along ``axis``, NaN (without a warning) where no value is finite."""
    finite = np.isfinite(x)
    count = finite.sum(axis=axis)
    total = np.where(finite, x, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


@dataclass(frozen=True)
class CurvePeak:
    """The highest evaluation of a learning curve (Fig. 7).

    Attributes:
        value: The curve's maximum.
        step: The time step of the first evaluation that reaches it.
    """

    value: float
    step: int


def curve_peak(eval_steps: ArrayLike, curve: ArrayLike) -> CurvePeak:
    """Peak of one curve: ``max_j curve[j]`` and the step of its first occurrence.

    NaN evaluations (not run yet) are skipped.

    Args:
        eval_steps: (K,) time steps of the evaluations.
        curve: (K,) precision (or any score) at each.
    """
    steps = np.asarray(eval_steps)
    values = np.asarray(curve, dtype=np.float64)
    if values.ndim != 1 or values.shape != steps.shape or values.size == 0:
        raise ValueError("eval_steps and curve must be 1-D, non-empty, same length")
    if not np.isfinite(values).any():
        raise ValueError("the curve has no finite evaluation")
    j = int(np.nanargmax(values))
    return CurvePeak(value=float(values[j]), step=int(steps[j]))


def curve_final(curve: ArrayLike, last: int = FINAL_EVALUATIONS) -> float | NDArray[np.float64]:
    r"""Final level of a curve: the mean of its last ``last`` evaluations.

    :math:`final = \frac{1}{n} \sum_{j=K-n+1}^{K} curve_j` with :math:`n = \min(last, K)`.
    NaN evaluations among the last n are skipped; the result is NaN (without a warning) when
    none of them is finite, e.g. for a run that has not reached its end.

    Args:
        curve: (K,) one curve, or (S, K) one curve per seed.
        last: n, the number of evaluations at the end; :data:`FINAL_EVALUATIONS` (10) by default.

    Returns:
        A float for one curve, (S,) for one per seed.
    """
    values = np.asarray(curve, dtype=np.float64)
    if values.ndim not in (1, 2) or values.shape[-1] == 0:
        raise ValueError(f"curve must be (K,) or (S, K) with K > 0, got shape {values.shape}")
    if last < 1:
        raise ValueError(f"last must be at least 1, got {last}")
    out = _quiet_nanmean(values[..., -min(last, values.shape[-1]) :], axis=-1)
    return float(out) if values.ndim == 1 else out
