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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import RewardConfig

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset

__all__ = [
    "BAND_CLASSES",
    "CurveSummary",
    "band_class",
    "behaviour_precision",
    "class_precision",
    "curve_summary",
    "oracle_precision",
    "paper_good_actions",
    "precision",
    "random_precision",
]

BAND_CLASSES: tuple[str, str, str] = ("below", "in", "above")
"""Names of the ContactRate classes of :func:`band_class`, in index order."""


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


def precision(actions: ArrayLike, good_mask: ArrayLike) -> float:
    """Share of states whose action is good: ``mean(good_mask[i, actions[i]])``.

    Args:
        actions: (n,) chosen action per state, in 0..8.
        good_mask: (n, 9) bool, the good set of each state.
    """
    mask = _mask(good_mask)
    acts = np.asarray(actions)
    if acts.shape != (mask.shape[0],) or acts.dtype.kind not in "iu":
        raise ValueError(f"actions must be integers of shape ({mask.shape[0]},), got {acts.shape}")
    if mask.shape[0] == 0:
        raise ValueError("precision of an empty set of states is undefined")
    if np.any(acts < 0) or np.any(acts >= NUM_ACTIONS):
        raise ValueError(f"actions must lie in 0..{NUM_ACTIONS - 1}")
    return float(mask[np.arange(mask.shape[0]), acts].mean())


def class_precision(
    actions: ArrayLike, good_mask: ArrayLike, classes: ArrayLike
) -> NDArray[np.float64]:
    """Precision within each ContactRate class of :func:`band_class`, (3,); NaN for an empty one."""
    mask = _mask(good_mask)
    acts = np.asarray(actions)
    cls = np.asarray(classes)
    hits = mask[np.arange(mask.shape[0]), acts].astype(np.float64)
    out = np.full(len(BAND_CLASSES), np.nan)
    for k in range(len(BAND_CLASSES)):
        if np.any(cls == k):
            out[k] = hits[cls == k].mean()
    return out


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
class CurveSummary:
    """What chapter 6 reads off one precision curve (Fig. 6's claims as numbers).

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
) -> CurveSummary:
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
    return CurveSummary(
        peak_precision=float(curve[peak]),
        peak_step=int(steps[peak]),
        reach_step=int(steps[reach]),
        final_mean=float(tail.mean()),
        final_std=float(tail.std()),
        volatility=float(np.abs(np.diff(tail)).mean()) if len(tail) > 1 else 0.0,
    )
