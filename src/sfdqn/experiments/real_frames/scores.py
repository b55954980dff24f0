"""The paper's precision (Sec. V-B) of chosen actions on a set of states, and its references."""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.metrics import BAND_CLASSES, band_class, paper_good_actions

if TYPE_CHECKING:
    pass


DEFAULT_ALPHAS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
"""Contrast factors of the semi-real set. 0 is the background (ContactRate 0), 1 the real press
(16-42), 3 about three times its contrast (well above the band)."""

SETS: tuple[str, ...] = (
    "real",
    "semi-real",
    "simulated",
    "simulated-real",
    "simulated-mean-joints",
)
"""The state sets of :func:`real_frame_benchmark`, in table order (see the module docstring)."""

MEAN_JOINTS: str = "D_train mean"
"""The ``joints`` column of rows whose states carry :func:`mean_joints`."""

OWN_JOINTS: str = "own (D_test)"
"""The ``joints`` column of rows whose simulated states carry their own joints."""

_MAX_RATE = 1000.0  # Eq. 1: a share of the pixels times 1000


# --------------------------------------------------------------------------- checks
def _check_subsets(subsets: object) -> ActionSubsets:
    if not isinstance(subsets, ActionSubsets):
        raise TypeError(f"subsets must be an ActionSubsets, got {type(subsets).__name__}")
    return subsets


def _check_reward(reward_cfg: object) -> RewardConfig:
    if reward_cfg is None:
        return RewardConfig()
    if not isinstance(reward_cfg, RewardConfig):
        raise TypeError(
            f"reward_cfg must be a RewardConfig or None, got {type(reward_cfg).__name__}"
        )
    return reward_cfg


def _check_rates(contact_rates: ArrayLike, name: str = "contact_rates") -> NDArray[np.float64]:
    arr = np.asarray(contact_rates)
    if arr.dtype == np.bool_ or arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be real numbers (ContactRate, Eq. 1), got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty: scores of no states are undefined")
    rates = arr.astype(np.float64)
    if not np.all(np.isfinite(rates)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if np.any(rates < 0) or np.any(rates > _MAX_RATE):
        raise ValueError(f"{name} must lie in [0, {_MAX_RATE:g}] (Eq. 1)")
    return rates


def _check_actions(actions: ArrayLike, n: int) -> NDArray[np.int64]:
    arr = np.asarray(actions)
    if arr.dtype == np.bool_ or arr.dtype.kind not in "iu":
        raise TypeError(f"actions must be integers in 0..{NUM_ACTIONS - 1}, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise ValueError(f"actions must have shape ({n},), one per state, got {arr.shape}")
    if np.any(arr < 0) or np.any(arr >= NUM_ACTIONS):
        raise ValueError(f"actions must lie in 0..{NUM_ACTIONS - 1}")
    return arr.astype(np.int64)


def _check_alpha(alpha: object) -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, Real):
        raise TypeError(f"alpha must be a real number, got {alpha!r}")
    value = float(alpha)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"alpha must be finite and >= 0, got {alpha!r}")
    return value


# --------------------------------------------------------------------------- scores
@dataclass(frozen=True)
class Scores:
    """The Sec. V-B scores of one set of actions on one set of states.

    Attributes:
        n: States scored.
        precision: Share of states whose action is in the paper's good set (Sec. V-B).
        class_precision: (3,) precision among the states below, in and above the band
            (:data:`sfdqn.metrics.BAND_CLASSES`); NaN for a class with no states.
        balanced_precision: Mean of the non-empty entries of ``class_precision``: every class
            counts the same, however many states it has.
        class_counts: (3,) states below, in and above the band.
        action_counts: (9,) how often each action was chosen; for the random reference the
            expected counts ``n / 9`` (floats).
    """

    n: int
    precision: float
    class_precision: NDArray[np.float64]
    balanced_precision: float
    class_counts: NDArray[np.int64]
    action_counts: NDArray[Any]

    def row(self) -> dict[str, Any]:
        """The scores as flat table columns (``precision_below``, ``n_in``, ``a0`` ... ``a8``)."""
        out: dict[str, Any] = {
            "n": self.n,
            "precision": self.precision,
            "balanced_precision": self.balanced_precision,
        }
        for k, name in enumerate(BAND_CLASSES):
            out[f"precision_{name}"] = float(self.class_precision[k])
        for k, name in enumerate(BAND_CLASSES):
            out[f"n_{name}"] = int(self.class_counts[k])
        for a in range(NUM_ACTIONS):
            out[f"a{a}"] = self.action_counts[a].item()
        return out


def _from_hits(
    hits: NDArray[np.float64], classes: NDArray[np.int64], action_counts: NDArray[Any]
) -> Scores:
    """Scores from the per-state probability that the action is good (0/1, or |G|/9)."""
    counts = np.bincount(classes, minlength=len(BAND_CLASSES)).astype(np.int64)
    per_class = np.full(len(BAND_CLASSES), np.nan)
    for k in range(len(BAND_CLASSES)):
        if counts[k]:
            per_class[k] = float(hits[classes == k].mean())
    return Scores(
        n=len(hits),
        precision=float(hits.mean()),
        class_precision=per_class,
        balanced_precision=float(np.nanmean(per_class)),
        class_counts=counts,
        action_counts=action_counts,
    )


def score_actions(
    actions: ArrayLike,
    contact_rates: ArrayLike,
    subsets: ActionSubsets,
    reward_cfg: RewardConfig | None = None,
) -> Scores:
    r"""Precision (Sec. V-B), per-class and class-balanced precision of chosen actions.

    State i's good set is judged by its own ContactRate (Eq. 1) as in
    :func:`sfdqn.metrics.paper_good_actions`: A_ic below ``cr_min``, A_uc in
    [cr_min, cr_max] (ends included, Eq. 2), A_dc above ``cr_max``.

    .. math:: p = \frac{1}{n}\sum_i [a_i \in G(s_i)], \quad
              p_k = \frac{1}{n_k}\sum_{i: c_i = k} [a_i \in G(s_i)], \quad
              p_{bal} = \operatorname{mean}_{k: n_k > 0} p_k

    Args:
        actions: (n,) chosen action per state, integers in 0..8.
        contact_rates: (n,) ContactRate of each state, in [0, 1000].
        subsets: A_ic, A_dc, A_uc (Algorithm 1), e.g. :func:`subsets_of` a dataset.
        reward_cfg: The band; the paper's [20, 40] by default.

    Raises:
        TypeError: ``actions`` not integers, ``contact_rates`` not numbers, ``subsets`` not an
            :class:`~sfdqn.actions.ActionSubsets`, ``reward_cfg`` not a RewardConfig.
        ValueError: Empty, of mismatched or wrong shape, NaN, or out of range.
    """
    subsets = _check_subsets(subsets)
    cfg = _check_reward(reward_cfg)
    rates = _check_rates(contact_rates)
    acts = _check_actions(actions, len(rates))
    good = paper_good_actions(rates, subsets, cfg)
    hits = good[np.arange(len(rates)), acts].astype(np.float64)
    counts = np.bincount(acts, minlength=NUM_ACTIONS).astype(np.int64)
    return _from_hits(hits, band_class(rates, cfg), counts)


def random_scores(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> Scores:
    r"""The exact expected scores of a uniformly random policy (no sampling).

    State i's action is good with probability :math:`|G(s_i)| / 9`, so the expected precision is
    :math:`\frac{1}{n}\sum_i |G(s_i)|/9` (:func:`sfdqn.metrics.random_precision`), each class's
    likewise, and the balanced precision the mean of the non-empty classes'. ``action_counts``
    holds the expected counts ``n / 9``. Arguments and errors as :func:`score_actions`.
    """
    subsets = _check_subsets(subsets)
    cfg = _check_reward(reward_cfg)
    rates = _check_rates(contact_rates)
    good = paper_good_actions(rates, subsets, cfg)
    hits = good.sum(axis=1) / float(NUM_ACTIONS)
    expected = np.full(NUM_ACTIONS, len(rates) / NUM_ACTIONS, dtype=np.float64)
    return _from_hits(hits, band_class(rates, cfg), expected)


def constant_scores(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> list[Scores]:
    """Scores of each constant policy, ``[scores of always-0, ..., always-8]`` (length 9).

    A policy that ignores the frame. Arguments and errors as :func:`score_actions`.
    """
    rates = _check_rates(contact_rates)
    return [
        score_actions(np.full(len(rates), a, dtype=np.int64), rates, subsets, reward_cfg)
        for a in range(NUM_ACTIONS)
    ]


CONTACT_RATE_RULE: str = "contact-rate-rule"
"""The reference name of :func:`contact_rate_rule` in :func:`reference_scores`."""


def contact_rate_rule(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> NDArray[np.int64]:
    """The strongest simple rule on ContactRate: each state's action from its band class.

    Below ``cr_min`` the lowest action of A_ic, in [cr_min, cr_max] the lowest of A_uc, above
    ``cr_max`` the lowest of A_dc (Eq. 2's band, Algorithm 1's subsets). Precision (Sec. V-B)
    judges a state by the same ContactRate, so this rule scores 1 on every set by construction:
    it is the bound for any policy whose input carries ContactRate (the mask's pixel count, the
    disc), not an achievement. Arguments and errors as :func:`score_actions`.
    """
    subsets = _check_subsets(subsets)
    cfg = _check_reward(reward_cfg)
    rates = _check_rates(contact_rates)
    subs = (subsets.increase, subsets.unchanged, subsets.decrease)
    firsts = np.array([min(s, default=0) for s in subs])  # an empty subset: no action is good
    return firsts[band_class(rates, cfg)].astype(np.int64)


def reference_scores(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> dict[str, Scores]:
    """The reference policies on a set of states, by name.

    ``random`` (:func:`random_scores`), ``constant-0`` ... ``constant-8``
    (:func:`constant_scores`), ``best-constant`` (the constant action of highest precision,
    the lowest action on ties: :func:`sfdqn.metrics.constant_precision`),
    ``best-constant-balanced`` (the same on class-balanced precision) and
    ``contact-rate-rule`` (:func:`contact_rate_rule`, 1 by construction). Note that the best
    constants are chosen knowing the states' ContactRates: a ceiling for a policy that ignores
    its input, not something such a policy can know.
    """
    const = constant_scores(contact_rates, subsets, reward_cfg)
    out = {"random": random_scores(contact_rates, subsets, reward_cfg)}
    out.update({f"constant-{a}": s for a, s in enumerate(const)})
    out["best-constant"] = const[int(np.argmax([s.precision for s in const]))]
    out["best-constant-balanced"] = const[int(np.argmax([s.balanced_precision for s in const]))]
    rule = contact_rate_rule(contact_rates, subsets, reward_cfg)
    out[CONTACT_RATE_RULE] = score_actions(rule, contact_rates, subsets, reward_cfg)
    return out
