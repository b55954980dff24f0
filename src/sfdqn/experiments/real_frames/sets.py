"""The sets of states of the real-frame benchmark: real, semi-real and matched simulated."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import ActionSubsets
from sfdqn.config import ContactConfig

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.real_data import RealGelSight
from sfdqn.experiments.real_frames.scores import (
    DEFAULT_ALPHAS,
    MEAN_JOINTS,
    OWN_JOINTS,
    _check_alpha,
    _check_rates,
)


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


_SEMI_REAL_CACHE_SIZE = 4
_SEMI_REAL_IMAGES: dict[tuple[str, tuple[float, ...], ContactConfig], NDArray[np.uint8]] = {}
"""The semi-real images already made in this process, by the frames' digest, the contrasts and
the pipeline's config: a study scores many policies on the same set (its images do not depend
on the policy), and making them costs seconds. Read-only arrays, handed out as copies; the
oldest entry goes first."""


def _frames_digest(real: RealGelSight) -> str:
    """SHA-256 of the real frames and their background (what the semi-real images are made of)."""
    digest = hashlib.sha256()
    for arr in (real.background, real.frames):
        digest.update(f"{arr.dtype}{arr.shape}".encode())
        digest.update(np.ascontiguousarray(arr).data)
    return digest.hexdigest()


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
    key = (_frames_digest(real), tuple(values), cfg)
    images = _SEMI_REAL_IMAGES.get(key)
    if images is None:
        images = np.empty((len(values) * n, *cfg.image_shape), dtype=np.uint8)
        for i, a in enumerate(values):
            for j, frame in enumerate(real.frames):
                scaled = scale_toward_background(frame, real.background, a)
                images[i * n + j] = preprocess(scaled, cfg)
        images.flags.writeable = False
        if len(_SEMI_REAL_IMAGES) >= _SEMI_REAL_CACHE_SIZE:
            _SEMI_REAL_IMAGES.pop(next(iter(_SEMI_REAL_IMAGES)))
        _SEMI_REAL_IMAGES[key] = images
    images = images.copy()  # the caller's to change; the cached one stays as made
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


def pool_rates_at(test_ds: OfflineDataset, frames: ArrayLike, contact: ContactConfig) -> NDArray:
    """ContactRate (Eq. 1) of D_test's states ``frames`` through ``contact``'s filter.

    Each state's image against its own episode's background, at ``contact.threshold``: with
    the dataset's own contact config it gives back the stored ContactRates; with the filter
    moved it gives what the same states read at that threshold.

    Raises:
        ValueError: ``test_ds`` has no recorded backgrounds.
    """
    from sfdqn.contact import contact_rate

    if not isinstance(contact, ContactConfig):
        raise TypeError(f"contact must be a ContactConfig, got {type(contact).__name__}")
    if test_ds.backgrounds is None:
        raise ValueError("the dataset has no recorded backgrounds to threshold its images by")
    idx = np.asarray(frames, dtype=np.int64)
    episode_of = test_ds.frame_episodes()[idx]
    rates = np.empty(len(idx), dtype=np.float64)
    for e in np.unique(episode_of):  # contact_rate takes one background at a time
        at = np.flatnonzero(episode_of == e)
        rates[at] = contact_rate(test_ds.images[idx[at]], test_ds.backgrounds[e], contact)
    return rates


def matched_set(
    test_ds: OfflineDataset,
    target_rates: ArrayLike,
    name: str = "simulated",
    joints: ArrayLike | None = None,
    contact: ContactConfig | None = None,
) -> FrameSet:
    """The D_test states whose ContactRate is nearest to each target (:func:`nearest_rate_indices`).

    The pool is D_test's distinct states (``np.unique(obs_index)``, as the training evaluator
    uses). Each state keeps its own image, ContactRate and background (where ``test_ds`` has
    its episodes' backgrounds); its own joints, or ``joints`` for every state when given. With
    ``contact``, every state's ContactRate is read again through that filter
    (:func:`pool_rates_at`: the threshold moved, say) before the match, and the set carries
    those rates.
    """
    target = _check_rates(target_rates, "target_rates")
    frames = np.unique(test_ds.obs_index)
    pool = (
        test_ds.contact_rates[frames].astype(np.float64)
        if contact is None
        else pool_rates_at(test_ds, frames, contact)
    )
    at = nearest_rate_indices(target, pool)
    picked = frames[at]
    rates = pool[at]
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
