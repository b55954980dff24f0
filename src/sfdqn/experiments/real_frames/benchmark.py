"""The real-frame benchmark: policies on the real, semi-real and matched simulated sets."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import ActionSubsets
from sfdqn.config import ContactConfig, RewardConfig
from sfdqn.policy import SFDQNPolicy

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.dataset import OfflineDataset
    from sfdqn.real_data import RealGelSight
from sfdqn.experiments.real_frames.scores import (
    DEFAULT_ALPHAS,
    MEAN_JOINTS,
    Scores,
    _check_alpha,
    _check_rates,
    _check_reward,
    _check_subsets,
    reference_scores,
    score_actions,
)
from sfdqn.experiments.real_frames.sets import (
    FrameSet,
    _joint_rows,
    matched_set,
    mean_joints,
    real_set,
    semi_real_set,
    subsets_of,
)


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
        real: The real frames; :func:`sfdqn.real_data.real_gelsight` by default.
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
        from sfdqn.real_data import real_gelsight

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
