r"""The trained policies on real GelSight frames: precision of Sec. V-B off the simulator.

The companion trains SFDQN on a simulated sensor; the paper's user runs it on a real one
(Sec. V-C). ``taxim`` ships a real no-contact frame and 48 real ball presses of a GelSight gel
(:func:`sfdqn.data.real_gelsight`). This module scores a policy's greedy actions on those frames
with the paper's rule for a "proper" action (Sec. V-B, :func:`sfdqn.metrics.paper_good_actions`):
below the band [cr_min, cr_max] of Eq. 2 the good actions are A_ic, inside it A_uc, above it A_dc
(Algorithm 1's subsets), each state judged by its *own* ContactRate (Eq. 1, measured on the real
frame against the real background, Sec. III-A).

Three sets of states, one table (:func:`real_frame_benchmark`):

* **real** -- the 48 real presses. Their ContactRate is 16-42 (chapter 1): almost all inside the
  band, a few below, so precision on them mostly measures "stay still when in the band".
* **semi-real** -- each press scaled toward and away from the real background,
  :math:`B + \alpha (I - B)` on the raw BGR frame (:func:`scale_toward_background`), for
  :math:`\alpha` in ``RealBenchmarkConfig.alphas``. ContactRate then spans below, in and above the
  band while every pixel keeps the real sensor's texture, vignetting and camera noise (the
  background's own noise exactly, the press's noise scaled by alpha). It is **not** a model of a
  lighter or deeper press: it does not model the gel's deformation shape (a deeper ball press
  grows the contact disc; scaling only changes the contrast of the same disc), shear, the
  change of shading with indentation depth, lighting changes or saturation other than the clip
  to [0, 255]. alpha = 1 is the real frame byte for byte and alpha = 0 the background.
* **simulated** -- the same policy on simulated D_test states matched to the semi-real set by
  ContactRate: for each semi-real frame, the distinct D_test state with the nearest ContactRate
  (:func:`nearest_rate_indices`; ties to the lowest frame index, so a state may be used more than
  once). Matching one state per frame, rather than re-weighting ContactRate bins, gives the
  simulated set the same ContactRate distribution (and so the same class weights, up to a
  match landing across a band edge) as the semi-real one, with its own images and joints; the
  largest rate gap of the match is reported. ``simulated-real`` matches the 48 real presses
  instead, and ``simulated-mean-joints`` is the ``simulated`` set with its joints replaced by
  the D_train mean (see below), which separates the image from the joints.

The real presses come without joint readings. Every real and semi-real state is given the mean
joint vector of D_train's frames (:func:`mean_joints`; the statistics the network centres its
joint input with come from the same frames, less D_val), and each row of the table says which
joints it used. :func:`joint_agreement` measures how much the greedy action on the real frames
depends on that choice.

Scores (:func:`score_actions`): the precision of Sec. V-B, the precision in each ContactRate
class (below / in / above the band; NaN for an empty class), the class-balanced precision (the
mean of the non-empty classes' precisions), class counts and the chosen-action histogram. The
references (:func:`reference_scores`) are a uniformly random policy (its exact expectation,
:math:`\frac{1}{n}\sum_i |G(s_i)| / 9`, per class likewise) and every constant action.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import ContactConfig, RewardConfig
from sfdqn.metrics import BAND_CLASSES, band_class, paper_good_actions
from sfdqn.policy import SFDQNPolicy

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.data import RealGelSight
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store, TrainRecord
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "DEFAULT_ALPHAS",
    "SETS",
    "FrameSet",
    "RealBenchmarkConfig",
    "RealFrameBenchmark",
    "Scores",
    "constant_scores",
    "joint_agreement",
    "joint_sensitivity",
    "matched_set",
    "mean_joints",
    "nearest_rate_indices",
    "random_scores",
    "real_frame_benchmark",
    "real_frame_study",
    "real_set",
    "reference_scores",
    "scale_toward_background",
    "score_actions",
    "semi_real_set",
    "subsets_of",
]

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


def reference_scores(
    contact_rates: ArrayLike, subsets: ActionSubsets, reward_cfg: RewardConfig | None = None
) -> dict[str, Scores]:
    """The reference policies on a set of states, by name.

    ``random`` (:func:`random_scores`), ``constant-0`` ... ``constant-8``
    (:func:`constant_scores`), ``best-constant`` (the constant action of highest precision,
    the lowest action on ties: :func:`sfdqn.metrics.constant_precision`) and
    ``best-constant-balanced`` (the same on class-balanced precision). Note that the best
    constants are chosen knowing the states' ContactRates: a ceiling for a policy that ignores
    its input, not something such a policy can know.
    """
    const = constant_scores(contact_rates, subsets, reward_cfg)
    out = {"random": random_scores(contact_rates, subsets, reward_cfg)}
    out.update({f"constant-{a}": s for a, s in enumerate(const)})
    out["best-constant"] = const[int(np.argmax([s.precision for s in const]))]
    out["best-constant-balanced"] = const[int(np.argmax([s.balanced_precision for s in const]))]
    return out


# ------------------------------------------------------------------------- the frames
def scale_toward_background(
    frames: NDArray[np.uint8], background: NDArray[np.uint8], alpha: float
) -> NDArray[np.uint8]:
    r"""The semi-real frame :math:`B + \alpha (I - B)`, rounded and clipped to uint8.

    alpha = 1 returns the frame itself and alpha = 0 the background, byte for byte (the
    arithmetic is exact on integers); 0 < alpha < 1 lowers the contrast of the contact,
    alpha > 1 raises it. Values are rounded half to even (``np.rint``) and clipped to [0, 255].
    What this does and does not model: see the module docstring.

    Args:
        frames: uint8 image(s) of any shape ending in the background's shape (raw BGR frames
            (..., 480, 640, 3) or preprocessed images (..., 48, 64)).
        background: uint8 no-contact image, broadcast over ``frames``.
        alpha: Contrast factor, finite and >= 0.

    Raises:
        TypeError: Not uint8 NumPy arrays, or ``alpha`` not a real number.
        ValueError: Shapes that do not match, or a negative or non-finite ``alpha``.
    """
    for name, arr in (("frames", frames), ("background", background)):
        if not isinstance(arr, np.ndarray) or arr.dtype != np.uint8:
            got = arr.dtype if isinstance(arr, np.ndarray) else type(arr).__name__
            raise TypeError(f"{name} must be a uint8 numpy array, got {got}")
    a = _check_alpha(alpha)
    if background.ndim == 0 or frames.shape[frames.ndim - background.ndim :] != background.shape:
        raise ValueError(
            f"frames of shape {frames.shape} do not end in the background's shape "
            f"{background.shape}"
        )
    bg = background.astype(np.float64)
    out = bg + a * (frames.astype(np.float64) - bg)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class FrameSet:
    """States to score: preprocessed images, joints and ContactRate (Eq. 1).

    Attributes:
        name: One of :data:`SETS` (or the caller's).
        images: (n, 48, 64) uint8, what the network reads (Sec. III-A).
        joints: (n, 10) float32 joint features.
        contact_rates: (n,) ContactRate of each state.
        source: (n,) index of each state's origin: the real press (real, semi-real) or the
            D_test frame (simulated sets).
        alpha: (n,) contrast factor of each semi-real state; 1 for real, NaN for simulated.
        joints_from: Where the joints come from (:data:`MEAN_JOINTS` or :data:`OWN_JOINTS`).
        rate_gap: Largest absolute difference between a matched state's ContactRate and its
            target's (0 for real frames).
        mean_rate_gap: The mean of that difference (0 for real frames).
        backgrounds: (n, 48, 64) uint8, the no-contact image each state's ContactRate is
            measured against (the real one for real and semi-real states, the episode's for
            simulated ones), or None where unknown: a policy whose network reads the difference
            or the mask (``NetworkConfig.image_input``) makes its input against it.
    """

    name: str
    images: NDArray[np.uint8]
    joints: NDArray[np.float32]
    contact_rates: NDArray[np.float64]
    source: NDArray[np.int64]
    alpha: NDArray[np.float64]
    joints_from: str
    rate_gap: float = 0.0
    mean_rate_gap: float = 0.0
    backgrounds: NDArray[np.uint8] | None = None

    def __post_init__(self) -> None:
        n = len(self.images)
        if self.images.dtype != np.uint8 or self.images.ndim != 3 or n == 0:
            raise ValueError(
                f"images must be (n, 48, 64) uint8 with n >= 1, got {self.images.shape}"
            )
        for name in ("joints", "contact_rates", "source", "alpha"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} has {len(getattr(self, name))} rows, images has {n}")
        if self.backgrounds is not None and (
            self.backgrounds.dtype != np.uint8 or self.backgrounds.shape != self.images.shape
        ):
            raise ValueError(
                f"backgrounds must be uint8 of the images' shape {self.images.shape}, got "
                f"{self.backgrounds.dtype} {self.backgrounds.shape}"
            )


def _joint_rows(joints: ArrayLike, n: int) -> NDArray[np.float32]:
    j = np.asarray(joints)
    if j.dtype == np.bool_ or j.dtype.kind not in "fiu":
        raise TypeError(f"joints must be 10 real numbers, got dtype {j.dtype}")
    if j.shape != (10,) or not np.all(np.isfinite(j)):
        raise ValueError(f"joints must be 10 finite numbers, got shape {j.shape}")
    return np.repeat(j.astype(np.float32)[None, :], n, axis=0)


def real_set(
    real: RealGelSight, joints: ArrayLike, contact: ContactConfig | None = None
) -> FrameSet:
    """The real presses as states: preprocessed frames (Sec. III-A), ContactRate (Eq. 1).

    ContactRate is measured against the real no-contact frame (:class:`sfdqn.contact.Background`)
    at ``contact``'s threshold; every state gets the same ``joints`` (the presses have none).
    """
    from sfdqn.contact import Background, preprocess

    cfg = ContactConfig() if contact is None else contact
    bg = Background.from_frame(real.background, cfg)
    images = preprocess(real.frames, cfg)
    n = len(images)
    return FrameSet(
        name="real",
        images=images,
        joints=_joint_rows(joints, n),
        contact_rates=np.asarray(bg.contact_rate(images), dtype=np.float64),
        source=np.arange(n, dtype=np.int64),
        alpha=np.ones(n),
        joints_from=MEAN_JOINTS,
        backgrounds=np.repeat(np.asarray(bg.image)[None], n, axis=0),
    )


def semi_real_set(
    real: RealGelSight,
    joints: ArrayLike,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    contact: ContactConfig | None = None,
) -> FrameSet:
    r"""Every press at every contrast :math:`B + \alpha (I - B)` (:func:`scale_toward_background`).

    Scaled on the raw BGR frame, then through the whole pipeline of Sec. III-A, as a sensor's
    frame would be. States are ordered alpha-major (all presses at ``alphas[0]``, then at
    ``alphas[1]``, ...). alpha = 0 gives the background for every press (ContactRate 0): those
    states are identical and all kept, so the below-band class holds ``len(frames)`` copies of
    the background.
    """
    from sfdqn.contact import Background, preprocess

    if len(alphas) == 0:
        raise ValueError("alphas is empty: the semi-real set needs at least one contrast")
    values = [_check_alpha(a) for a in alphas]
    cfg = ContactConfig() if contact is None else contact
    bg = Background.from_frame(real.background, cfg)
    n = len(real.frames)
    images = np.empty((len(values) * n, *cfg.image_shape), dtype=np.uint8)
    for i, a in enumerate(values):
        for j, frame in enumerate(real.frames):  # one frame at a time: bounded float memory
            images[i * n + j] = preprocess(scale_toward_background(frame, real.background, a), cfg)
    return FrameSet(
        name="semi-real",
        images=images,
        joints=_joint_rows(joints, len(images)),
        contact_rates=np.asarray(bg.contact_rate(images), dtype=np.float64),
        source=np.tile(np.arange(n, dtype=np.int64), len(values)),
        alpha=np.repeat(np.asarray(values, dtype=np.float64), n),
        joints_from=MEAN_JOINTS,
        backgrounds=np.repeat(np.asarray(bg.image)[None], len(images), axis=0),
    )


def nearest_rate_indices(target_rates: ArrayLike, pool_rates: ArrayLike) -> NDArray[np.int64]:
    """For each target ContactRate, the index of the pool state with the nearest ContactRate.

    Ties go to the lowest pool index; pool states may be used more than once.

    Raises:
        ValueError: An empty, non-1-D or non-finite input (see :func:`score_actions`).
    """
    target = _check_rates(target_rates, "target_rates")
    pool = _check_rates(pool_rates, "pool_rates")
    return np.abs(target[:, None] - pool[None, :]).argmin(axis=1).astype(np.int64)


def mean_joints(train_ds: OfflineDataset) -> NDArray[np.float32]:
    """The mean joint features of D_train's frames, (10,): the joints given to real frames."""
    return train_ds.joints.astype(np.float64).mean(axis=0).astype(np.float32)


def matched_set(
    test_ds: OfflineDataset,
    target_rates: ArrayLike,
    name: str = "simulated",
    joints: ArrayLike | None = None,
) -> FrameSet:
    """The D_test states whose ContactRate is nearest to each target (:func:`nearest_rate_indices`).

    The pool is D_test's distinct states (``np.unique(obs_index)``, as the training evaluator
    uses). Each state keeps its own image, ContactRate and background (where ``test_ds`` has
    its episodes' backgrounds); its own joints, or ``joints`` for every state when given.
    """
    target = _check_rates(target_rates, "target_rates")
    frames = np.unique(test_ds.obs_index)
    pool = test_ds.contact_rates[frames].astype(np.float64)
    picked = frames[nearest_rate_indices(target, pool)]
    rates = test_ds.contact_rates[picked].astype(np.float64)
    own = joints is None
    return FrameSet(
        name=name,
        images=test_ds.images[picked],
        joints=test_ds.joints[picked] if own else _joint_rows(joints, len(picked)),
        contact_rates=rates,
        source=picked.astype(np.int64),
        alpha=np.full(len(picked), np.nan),
        joints_from=OWN_JOINTS if own else MEAN_JOINTS,
        rate_gap=float(np.abs(rates - target).max()),
        mean_rate_gap=float(np.abs(rates - target).mean()),
        backgrounds=None if test_ds.backgrounds is None else test_ds.frame_backgrounds()[picked],
    )


def subsets_of(dataset: OfflineDataset) -> ActionSubsets:
    """A_ic, A_dc, A_uc stored in ``dataset.meta['action_subsets']`` (Algorithm 1)."""
    found = dataset.meta.get("action_subsets")
    if not isinstance(found, dict):
        raise ValueError("the dataset has no meta['action_subsets']: pass subsets=ActionSubsets()")
    return ActionSubsets(**{k: frozenset(found[k]) for k in ("increase", "decrease", "unchanged")})


def joint_agreement(
    policy: SFDQNPolicy,
    images: NDArray[np.uint8],
    reference_joints: ArrayLike,
    joint_samples: ArrayLike,
    backgrounds: NDArray[np.uint8] | None = None,
) -> NDArray[np.float64]:
    """How much the greedy action depends on the joints the real frames were given.

    For each row of ``joint_samples`` (e.g. joints of D_train frames drawn at random), the share
    of ``images`` whose greedy action with those joints equals the action with
    ``reference_joints`` (:func:`mean_joints`). 1.0 everywhere: the joints do not matter.
    ``backgrounds`` (one per image, or one for all) serve a policy that reads the difference or
    the mask (:meth:`sfdqn.policy.SFDQNPolicy.q_values`).

    Returns:
        (k,) agreement per joint sample.
    """
    samples = np.asarray(joint_samples, dtype=np.float64)
    if samples.ndim != 2 or samples.shape[1] != 10 or len(samples) == 0:
        raise ValueError(f"joint_samples must be (k, 10) with k >= 1, got {samples.shape}")
    n = len(images)
    ref = policy.greedy_actions(images, _joint_rows(reference_joints, n), backgrounds)
    return np.array(
        [
            np.mean(policy.greedy_actions(images, _joint_rows(s, n), backgrounds) == ref)
            for s in samples
        ]
    )


# ------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class RealBenchmarkConfig:
    """Settings of :func:`real_frame_benchmark`.

    Attributes:
        alphas: Contrast factors of the semi-real set (:func:`semi_real_set`), each >= 0.
            Assumption: (0, 0.25, 0.5, 0.75, 1, 1.5, 2, 3), because they take the real presses
            (ContactRate 16-42) from no contact through the band to well above it.
        contact: Geometry and threshold of the pipeline (Sec. III-A); must be the one the
            policies were trained with (the dataset's ``EnvConfig.contact``).
        joint_samples: D_train frames whose joints :func:`joint_agreement` tries on the real
            frames; 0 skips it (then no random generator is needed). Assumption: 0 in the
            book (its joint sensitivity moves joints 3 and 4 by fixed offsets instead).
    """

    alphas: tuple[float, ...] = DEFAULT_ALPHAS
    contact: ContactConfig = field(default_factory=ContactConfig)
    joint_samples: int = 0

    def __post_init__(self) -> None:
        from sfdqn.config import check_instance, check_ints, check_tuple

        check_tuple(self, "alphas", "real", min_length=1, low=0.0)
        for a in self.alphas:
            _check_alpha(a)
        check_instance(self, "contact", ContactConfig)
        check_ints(self, "joint_samples", low=0)


@dataclass(frozen=True)
class RealFrameBenchmark:
    """What :func:`real_frame_benchmark` returns.

    Attributes:
        table: One row per (policy or reference, set): ``policy``, ``role`` (``policy`` or
            ``reference``), ``set``, ``joints``, ``rate_gap``, ``mean_rate_gap`` and
            :meth:`Scores.row`'s columns.
        q_values: Policy name -> (n_real, 9) Q values on the real presses (with the mean joints).
        actions: (policy name, set name) -> (n,) greedy actions on that set.
        sets: Set name -> the :class:`FrameSet` scored.
        joints: The (10,) D_train mean joints given to the real and semi-real states.
        joint_table: Per policy, the mean / min agreement of :func:`joint_agreement` on the real
            presses, or None when ``joint_samples`` is 0.
    """

    table: pd.DataFrame
    q_values: dict[str, NDArray[np.float32]]
    actions: dict[tuple[str, str], NDArray[np.int64]]
    sets: dict[str, FrameSet]
    joints: NDArray[np.float32]
    joint_table: pd.DataFrame | None


def _row(name: str, role: str, fs: FrameSet, scores: Scores) -> dict[str, Any]:
    return {
        "policy": name,
        "role": role,
        "set": fs.name,
        "joints": fs.joints_from,
        "rate_gap": fs.rate_gap,
        "mean_rate_gap": fs.mean_rate_gap,
        **scores.row(),
    }


def real_frame_benchmark(
    policies: Mapping[str, SFDQNPolicy],
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    real: RealGelSight | None = None,
    cfg: RealBenchmarkConfig | None = None,
    subsets: ActionSubsets | None = None,
    reward_cfg: RewardConfig | None = None,
    rng: np.random.Generator | None = None,
) -> RealFrameBenchmark:
    """Sec. V-B precision of each policy on real, semi-real and matched simulated states.

    See the module docstring for the sets. Per set, the reference rows (``random``, each
    ``constant-a``, ``best-constant``, ``best-constant-balanced``) come first, then one row per
    policy in the order of ``policies``.

    Args:
        policies: Name -> trained policy (e.g. ``SFDQNPolicy.load`` of each stored run).
        train_ds: D_train: only its mean joints are used (:func:`mean_joints`).
        test_ds: D_test: the pool of the simulated sets.
        real: The real frames; :func:`sfdqn.data.real_gelsight` by default.
        cfg: Contrasts, pipeline and joint samples.
        subsets: A_ic, A_dc, A_uc; ``test_ds``'s own by default (:func:`subsets_of`).
        reward_cfg: The band; the paper's [20, 40] by default.
        rng: The source of the joint samples of :func:`joint_agreement`; needed when
            ``cfg.joint_samples > 0``.
    """
    import pandas as pd

    cfg = RealBenchmarkConfig() if cfg is None else cfg
    if not isinstance(cfg, RealBenchmarkConfig):
        raise TypeError(f"cfg must be a RealBenchmarkConfig, got {type(cfg).__name__}")
    if not isinstance(policies, Mapping) or len(policies) == 0:
        raise ValueError("policies must be a non-empty mapping of name -> SFDQNPolicy")
    for name, pol in policies.items():
        if not isinstance(pol, SFDQNPolicy):
            raise TypeError(f"policy {name!r} is a {type(pol).__name__}, not an SFDQNPolicy")
    if cfg.joint_samples > 0 and not isinstance(rng, np.random.Generator):
        raise TypeError("cfg.joint_samples > 0 needs rng=np.random.Generator(...)")
    reward = _check_reward(reward_cfg)
    subs = subsets_of(test_ds) if subsets is None else _check_subsets(subsets)
    if real is None:
        from sfdqn.data import real_gelsight

        real = real_gelsight()

    joints = mean_joints(train_ds)
    real_fs = real_set(real, joints, cfg.contact)
    semi_fs = semi_real_set(real, joints, cfg.alphas, cfg.contact)
    sim_fs = matched_set(test_ds, semi_fs.contact_rates, "simulated")
    sets = {
        "real": real_fs,
        "semi-real": semi_fs,
        "simulated": sim_fs,
        "simulated-real": matched_set(test_ds, real_fs.contact_rates, "simulated-real"),
        "simulated-mean-joints": FrameSet(
            name="simulated-mean-joints",
            images=sim_fs.images,
            joints=_joint_rows(joints, len(sim_fs.images)),
            contact_rates=sim_fs.contact_rates,
            source=sim_fs.source,
            alpha=sim_fs.alpha,
            joints_from=MEAN_JOINTS,
            rate_gap=sim_fs.rate_gap,
            mean_rate_gap=sim_fs.mean_rate_gap,
            backgrounds=sim_fs.backgrounds,
        ),
    }

    rows: list[dict[str, Any]] = []
    actions: dict[tuple[str, str], NDArray[np.int64]] = {}
    q_values: dict[str, NDArray[np.float32]] = {}
    for set_name, fs in sets.items():
        for ref, scores in reference_scores(fs.contact_rates, subs, reward).items():
            rows.append(_row(ref, "reference", fs, scores))
        for name, pol in policies.items():
            q = pol.q_values(fs.images, fs.joints, fs.backgrounds)
            acts = q.argmax(axis=1).astype(np.int64)
            if set_name == "real":
                q_values[name] = q
            actions[(name, set_name)] = acts
            rows.append(
                _row(name, "policy", fs, score_actions(acts, fs.contact_rates, subs, reward))
            )

    joint_table = None
    if cfg.joint_samples > 0:
        assert rng is not None  # checked above
        picked = rng.choice(train_ds.num_frames, size=cfg.joint_samples, replace=True)
        samples = train_ds.joints[picked]
        jrows = []
        for name, pol in policies.items():
            agree = joint_agreement(pol, real_fs.images, joints, samples, real_fs.backgrounds)
            jrows.append(
                {
                    "policy": name,
                    "samples": cfg.joint_samples,
                    "mean_agreement": float(agree.mean()),
                    "min_agreement": float(agree.min()),
                }
            )
        joint_table = pd.DataFrame(jrows)

    return RealFrameBenchmark(
        table=pd.DataFrame(rows),
        q_values=q_values,
        actions=actions,
        sets=sets,
        joints=joints,
        joint_table=joint_table,
    )


# -------------------------------------------------------------- the book's stage
REAL_FRAMES_VERSION: int = 1
"""Version of :func:`real_frame_study`'s result; part of its key."""

STUDY_SETS: tuple[str, ...] = ("real", "semi-real", "simulated", "simulated-real")
"""The sets :func:`real_frame_study` summarises (``simulated-mean-joints`` stays in the table of
:func:`real_frame_benchmark`)."""

_SUMMARY_COLUMNS: tuple[str, ...] = (
    "precision",
    "balanced_precision",
    "precision_below",
    "precision_in",
    "precision_above",
)


def real_frame_study(
    cfg: ReproduceConfig,
    store: Store,
    curves: Mapping[str, Sequence[TrainRecord]],
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    key: str,
) -> dict[str, Any]:
    """Every learning-curve policy, final and best weights, on real and matched simulated states.

    The book's summary of :func:`real_frame_benchmark` (chapter 7): per model and weights, the
    mean over training seeds of each score on each of :data:`STUDY_SETS`, with its 95 %
    bootstrap interval over seeds (:func:`sfdqn.metrics.bootstrap_interval`); the references of
    each set; its class counts; the chosen actions on the real presses, summed over seeds; and
    the joints' weight: the share of real presses whose action stays the same when joint 3 or
    joint 4 is moved by each of :data:`JOINT_OFFSETS` from the D_train mean (mean over the four
    moves and the seeds), beside the training spread of those joints.
    Cached as ``real_frames.json`` while ``key`` (the runs' fingerprints), D_train, D_test and
    :data:`REAL_FRAMES_VERSION` hold.
    """
    from sfdqn.experiments.store import fingerprint
    from sfdqn.metrics import bootstrap_interval
    from sfdqn.seeding import rng as child_rng

    def compute() -> dict[str, Any]:
        policies, names = {}, []
        for model, recs in curves.items():
            for rec in recs:
                for weights, path in (("final", rec.policy_path), ("best", rec.best_policy_path)):
                    name = f"{model}/{weights}/s{int(rec.meta['seed'])}"
                    policies[name] = SFDQNPolicy.load(path)
                    names.append((name, model, weights))
        bench = real_frame_benchmark(
            policies, train_ds, test_ds, cfg=RealBenchmarkConfig(contact=cfg.env.contact)
        )
        table = bench.table
        refs = table[table["role"] == "reference"]
        summary = []
        for model in curves:
            for weights in ("final", "best"):
                mine = [n for n, m, w in names if m == model and w == weights]
                for set_name in STUDY_SETS:
                    rows = table[(table["set"] == set_name) & table["policy"].isin(mine)]
                    entry: dict[str, Any] = {
                        "model": model,
                        "weights": weights,
                        "set": set_name,
                        "seeds": len(rows),
                    }
                    for col in _SUMMARY_COLUMNS:
                        values = rows[col].to_numpy(dtype=np.float64)
                        values = values[np.isfinite(values)]
                        if values.size == 0:
                            entry[col] = {"estimate": None, "low": None, "high": None}
                            continue
                        iv = bootstrap_interval(
                            values, child_rng(0, f"real-frames/{model}/{weights}/{set_name}/{col}")
                        )
                        entry[col] = {"estimate": iv.estimate, "low": iv.low, "high": iv.high}
                    summary.append(entry)
        references = {}
        for set_name in STUDY_SETS:
            mine = refs[refs["set"] == set_name].set_index("policy")
            references[set_name] = {
                ref: {col: mine.loc[ref, col] for col in ("precision", "balanced_precision")}
                for ref in ("random", "best-constant")
            }
            references[set_name]["best_constant_action"] = _best_constant_action(mine)
        first = bench.sets["real"]
        counts = {
            s: np.bincount(band_class(bench.sets[s].contact_rates), minlength=3).tolist()
            for s in STUDY_SETS
        }
        real_actions = {
            f"{model}/{weights}": np.sum(
                [
                    np.bincount(bench.actions[(n, "real")], minlength=NUM_ACTIONS)
                    for n, m, w in names
                    if m == model and w == weights
                ],
                axis=0,
            ).tolist()
            for model in curves
            for weights in ("final", "best")
        }
        gaps = {s: [bench.sets[s].rate_gap, bench.sets[s].mean_rate_gap] for s in STUDY_SETS}
        offsets = {}
        for model in curves:
            for weights in ("final", "best"):
                mine = [policies[n] for n, m, w in names if m == model and w == weights]
                offsets[f"{model}/{weights}"] = {
                    f"{o:g}": float(
                        np.mean(
                            [
                                joint_agreement(
                                    p, first.images, bench.joints, _offset_joints(bench.joints, o)
                                ).mean()
                                for p in mine
                            ]
                        )
                    )
                    for o in JOINT_OFFSETS
                }
        frames = np.unique(train_ds.obs_index)
        spread = train_ds.joints[frames][:, 2:4].std(axis=0)
        return {
            "summary": summary,
            "references": references,
            "class_counts": counts,
            "real_actions": real_actions,
            "rate_gaps": gaps,
            "real_rates": [float(first.contact_rates.min()), float(first.contact_rates.max())],
            "alphas": list(RealBenchmarkConfig().alphas),
            "joints": MEAN_JOINTS,
            "joint_offsets": offsets,
            "joint_spread": spread.tolist(),
        }

    stamp = fingerprint(
        {
            "version": REAL_FRAMES_VERSION,
            "runs": key,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
            "contact": cfg.env.contact,
        }
    )
    return store.cached_json("real_frames.json", stamp, compute)


JOINT_OFFSETS: tuple[float, ...] = (0.01, 0.05, 0.2)
"""Offsets (rad) of joints 3 and 4 from the D_train mean in :func:`real_frame_study`'s joint
sensitivity: about one training spread, five, and twenty."""


def _offset_joints(joints: NDArray[np.float32], offset: float) -> NDArray[np.float64]:
    """The mean joints with joint 3 or joint 4 (indices 2, 3) moved by +-``offset``: (4, 10)."""
    rows = np.repeat(np.asarray(joints, dtype=np.float64)[None], 4, axis=0)
    for k, (j, sign) in enumerate(((2, 1), (2, -1), (3, 1), (3, -1))):
        rows[k, j] += sign * offset
    return rows


def joint_sensitivity(
    policy: SFDQNPolicy,
    images: NDArray[np.uint8],
    contact_rates: ArrayLike,
    joints: ArrayLike,
    subsets: ActionSubsets,
    reward_cfg: RewardConfig | None = None,
    backgrounds: NDArray[np.uint8] | None = None,
    offsets: Sequence[float] = JOINT_OFFSETS,
) -> list[dict[str, float]]:
    """What joint readings away from ``joints`` do to a policy's actions and its score.

    For each offset, joint 3 and joint 4 (one at a time, each up and down: four readings,
    :func:`_offset_joints`) are moved from ``joints`` (e.g. the D_train mean); every image gets
    that reading. Returns per offset, offset 0 first: ``agreement``, the share of images whose
    greedy action equals the one with ``joints`` (mean over the four readings, as
    :func:`joint_agreement` measures it), and ``balanced_precision``, the class-balanced
    precision of the actions (:func:`score_actions`, mean over the four). The training spread
    of the joints is about 0.01 rad, so :data:`JOINT_OFFSETS` reach one, five and twenty
    spreads.
    """
    base = np.asarray(joints, dtype=np.float32)
    rates = _check_rates(contact_rates)
    n = len(images)
    ref = policy.greedy_actions(images, _joint_rows(base, n), backgrounds)
    out = []
    for offset in (0.0, *(float(o) for o in offsets)):
        readings = base[None].astype(np.float64) if offset == 0.0 else _offset_joints(base, offset)
        actions = [policy.greedy_actions(images, _joint_rows(r, n), backgrounds) for r in readings]
        out.append(
            {
                "offset": offset,
                "agreement": float(np.mean([np.mean(a == ref) for a in actions])),
                "balanced_precision": float(
                    np.mean(
                        [
                            score_actions(a, rates, subsets, reward_cfg).balanced_precision
                            for a in actions
                        ]
                    )
                ),
            }
        )
    return out


def _best_constant_action(refs: pd.DataFrame) -> int:
    constants = refs.loc[[f"constant-{a}" for a in range(NUM_ACTIONS)], "precision"]
    return int(np.argmax(constants.to_numpy()))
