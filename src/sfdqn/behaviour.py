r"""Algorithm 1: the behaviour policy that collects the offline dataset (Sec. III-C). Chapter 4.

The paper never lets an untrained network drive the robot. A hand-designed policy alternates two
rules, five units each (Sec. III-C, Algorithm 1)::

    for units_num = 1 .. N:
        if units_num % 10 >= 5:  a ~ Uniform(A)                      complete random rule
        elif cr >= cr_ideal:     a ~ Uniform(A \ A_ic)               partial random rule
        else:                    a ~ Uniform(A \ A_dc)
        execute a, observe s', r = Eq. 2 of ContactRate(s'), store <s, a, r, s'>

``units_num`` counts from 1 as in the algorithm box, so units 1-4 use the partial rule, 5-9 the
complete one, 10-14 the partial one, and so on. Randomness always comes from a passed-in
``numpy.random.Generator``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets, joint_steps
from sfdqn.behaviour_rules import (
    BehaviourConfig,
    allowed_actions,
    select_action,
    uses_complete_random_rule,
)
from sfdqn.config import RewardConfig, check_bools, check_instance, check_ints, check_reals
from sfdqn.reward import MAX_CONTACT_RATE
from sfdqn.sim.youbot import ArmConfig, forward_kinematics

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvConfig, SurfaceFollowEnv

__all__ = [
    "BehaviourConfig",
    "CollectConfig",
    "SubsetConfig",
    "action_effects_by_test",
    "allowed_actions",
    "analytic_class_map",
    "analytic_penetration_change",
    "classify_actions",
    "collect",
    "default_subsets",
    "select_action",
    "uses_complete_random_rule",
]


@dataclass(frozen=True)
class SubsetConfig:
    """How A_ic, A_dc and A_uc are found "by tests, or even by analysis" (Sec. III-C).

    Attributes:
        relative_tolerance: An action whose effect is smaller than this share of the largest
            effect among the 9 actions counts as "unchanged". Assumption: 0.25; the paper gives
            no rule, and a quarter of the strongest action separates the near-zero effects (the
            still action, moves that cancel) from the rest in chapter 4's figure.
    """

    relative_tolerance: float = 0.25

    def __post_init__(self) -> None:
        check_reals(self, "relative_tolerance", low=0.0, high=1.0, high_open=True)


def classify_actions(effects: ArrayLike, cfg: SubsetConfig = SubsetConfig()) -> ActionSubsets:
    """Split the 9 actions by the sign of their effect on ContactRate.

    Args:
        effects: Effect of each action, shape (9,): a change of ContactRate measured by tests,
            or a change of penetration worked out by analysis; positive means more contact.
        cfg: The tolerance below which an effect counts as none.

    Returns:
        A_ic (effect > tol), A_dc (effect < -tol), A_uc (the rest), with
        ``tol = relative_tolerance x max |effect|``.
    """
    eff = np.asarray(effects, dtype=np.float64)
    if eff.shape != (NUM_ACTIONS,) or not np.all(np.isfinite(eff)):
        raise ValueError(f"effects must be 9 finite numbers, got shape {eff.shape}")
    tol = cfg.relative_tolerance * float(np.max(np.abs(eff)))
    return ActionSubsets(
        increase=frozenset(np.flatnonzero(eff > tol).tolist()),
        decrease=frozenset(np.flatnonzero(eff < -tol).tolist()),
        unchanged=frozenset(np.flatnonzero(np.abs(eff) <= tol).tolist()),
    )


def analytic_penetration_change(
    q3: float, q4: float, gel_length: float, arm: ArmConfig = ArmConfig()
) -> NDArray[np.float64]:
    """Change of penetration into a flat horizontal surface for each action, by analysis.

    The gel is a flat pad of length ``gel_length`` along the arm's plane; pressed onto a flat
    surface, its lowest edge goes in first, at height ``z - (gel_length / 2) |sin(tilt)|``.
    An action increases contact when it lowers that point. The kinematics are
    :func:`sfdqn.sim.youbot.forward_kinematics`.

    Args:
        q3: Joint 3 angle, rad.
        q4: Joint 4 angle, rad.
        gel_length: Length of the gel pad in the arm's plane, m
            (:attr:`sfdqn.env.EnvConfig.gel_length`).
        arm: Geometry and action step.

    Returns:
        Shape (9,), m: positive where the action pushes the gel further into the surface.
    """

    def lowest(q3_: float, q4_: float) -> float:
        pose = forward_kinematics(arm.q2, q3_, q4_, arm)
        return pose.z - 0.5 * gel_length * abs(np.sin(pose.tilt))

    base = lowest(q3, q4)
    out = np.empty(NUM_ACTIONS)
    for a in range(NUM_ACTIONS):
        s3, s4 = joint_steps(a)
        out[a] = base - lowest(q3 + s3 * arm.delta, q4 + s4 * arm.delta)
    return out


@dataclass(frozen=True)
class CollectConfig:
    """How the simulated data collection runs Algorithm 1.

    Attributes:
        behaviour: The alternation of the two rules (Algorithm 1).
        subset_cfg: Tolerance of the action classification.
        episode_units: Units after which an episode is cut and a new one starts, units.
            Assumption: 200 (20 s at 10 actions per second); the paper collects one stream
            and never says when it repositioned the arm.
        lost_contact_patience: Consecutive units at or below ``contact_floor`` after which the
            episode ends and the arm restarts from a random pose in contact. Assumption: 10;
            the paper does not say what happens when contact is lost; a robot operator would
            bring the sensor back after a second of no contact.
        contact_floor: ContactRate at or below which the sensor has lost contact, per mille.
            Assumption: 2 = cr_min / 10, the noise level the threshold was chosen to stay under
            (chapter 1).
        fast_observation: Render the 64x48 image with the simulator's fast path instead of the
            full 640x480 frame. Assumption: on for collection (same ContactRate within the
            tolerance tested in ``tests/test_gelsight.py``), for speed.
        probe: Record, for every state, the ContactRate each of the 9 actions would produce
            (the ground truth of good actions, chapter 6).
        streams: Independent collection streams the N units are split into (contiguous shares
            of ``units_num``), run in parallel processes. Assumption: 2, the cores of the
            reference machine; the paper collected one stream on one robot. The dataset depends
            on this number, not on how many processes run it.
    """

    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)
    subset_cfg: SubsetConfig = field(default_factory=SubsetConfig)
    episode_units: int = 200
    lost_contact_patience: int = 10
    contact_floor: float = 2.0
    fast_observation: bool = True
    probe: bool = True
    streams: int = 2

    def __post_init__(self) -> None:
        check_instance(self, "behaviour", BehaviourConfig)
        check_instance(self, "subset_cfg", SubsetConfig)
        check_ints(self, "episode_units", "lost_contact_patience", "streams", low=1)
        check_reals(self, "contact_floor", low=0.0, high=MAX_CONTACT_RATE)
        check_bools(self, "fast_observation", "probe")


def _make_env(env_cfg: EnvConfig | None, fast: bool) -> SurfaceFollowEnv:
    from dataclasses import replace

    from sfdqn.env import EnvConfig, SurfaceFollowEnv

    cfg = EnvConfig() if env_cfg is None else env_cfg
    return SurfaceFollowEnv(replace(cfg, fast_observation=fast, return_frame=False))


def default_subsets(
    env_cfg: EnvConfig | None = None, cfg: CollectConfig = CollectConfig()
) -> ActionSubsets:
    """A_ic, A_dc, A_uc "by analysis" at the arm's nominal pose (Sec. III-C)."""
    from sfdqn.env import EnvConfig

    env_cfg = EnvConfig() if env_cfg is None else env_cfg
    arm = env_cfg.arm
    # the frame's columns run along the arm's plane: 640 px x 0.0295 mm = 18.88 mm of gel
    effect = analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, env_cfg.gel_length, arm)
    return classify_actions(effect, cfg.subset_cfg)


def action_effects_by_test(
    num_states: int,
    *,
    seed: int,
    env_cfg: EnvConfig | None = None,
    options: dict | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The effect of each action on ContactRate, "by tests" (Sec. III-C).

    Starts ``num_states`` episodes from random poses in contact and asks the simulator what each
    of the 9 actions would do (:meth:`SurfaceFollowEnv.probe_actions`).

    Returns:
        ``(contact_rates, effects)``: ContactRate of each state, shape (num_states,), and the
        change of ContactRate each action produces from it, shape (num_states, 9).
    """
    from sfdqn.seeding import child_seed

    env = _make_env(env_cfg, fast=True)
    rates = np.empty(num_states)
    effects = np.empty((num_states, NUM_ACTIONS))
    _, info = env.reset(seed=child_seed(seed, "tested-subsets"), options=options)
    for i in range(num_states):
        if i:
            _, info = env.reset(options=options)
        rates[i] = info["contact_rate"]
        effects[i] = env.probe_actions() - rates[i]
    env.close()
    return rates, effects


def _run_stream(
    job: tuple,
    on_frame: Callable[[int, SurfaceFollowEnv], None] | None = None,
    frame_offset: int = 0,
) -> dict[str, Any]:
    """Collect one stream of units (a worker of :func:`collect`); returns plain arrays.

    ``job`` is ``(stream, first_unit, num_units, env_cfg, subsets, cfg, reward_cfg, progress,
    seed)``; stream 0 draws from the run's seed, stream ``k`` from its child ``stream-k``.
    ``on_frame(frame_offset + i, env)`` is called as frame ``i`` of the stream is recorded, with
    the environment in that frame's state (before its probe); it must not change the
    environment. Off (None) by default.
    """
    from tqdm.auto import tqdm

    from sfdqn.seeding import child_seed
    from sfdqn.seeding import rng as child_rng

    stream, first_unit, num_units, env_cfg, subsets, cfg, reward_cfg, progress, seed = job
    stream_seed = seed if stream == 0 else child_seed(seed, f"stream-{stream}")
    env = _make_env(env_cfg, cfg.fast_observation)
    reward_cfg = env.cfg.reward if reward_cfg is None else reward_cfg
    policy_rng = child_rng(stream_seed, "behaviour-policy")
    nan_probe = np.full(NUM_ACTIONS, np.nan)
    images, joints, rates, pens, probes = [], [], [], [], []
    backgrounds: list[np.ndarray] = []  # the no-contact image stored at each reset
    units: dict[str, list] = {
        k: [] for k in ("obs", "next", "action", "reward", "term", "trunc", "ep")
    }

    def add_frame(obs: dict, info: dict, probe: bool) -> int:
        if on_frame is not None:
            on_frame(frame_offset + len(images), env)
        images.append(obs["tactile"])
        joints.append(obs["joints"])
        rates.append(info["contact_rate"])
        pens.append(info["penetration"])
        probes.append(env.probe_actions() if (probe and cfg.probe) else nan_probe)
        return len(images) - 1

    obs, info = env.reset(seed=child_seed(stream_seed, "simulator"))
    backgrounds.append(env.background_image)
    s = add_frame(obs, info, probe=True)
    episode, in_episode, lost = 0, 0, 0
    last_unit = first_unit + num_units - 1
    bar = tqdm(
        range(first_unit, last_unit + 1),
        desc=f"Algorithm 1 [{stream}]",
        disable=not progress,
        position=stream,
    )
    for units_num in bar:
        a = select_action(units_num, rates[s], subsets, policy_rng, reward_cfg, cfg.behaviour)
        obs, r, terminated, truncated, info = env.step(a)
        s_next = add_frame(obs, info, probe=not terminated)
        in_episode += 1
        lost = lost + 1 if info["contact_rate"] <= cfg.contact_floor else 0
        cut = truncated or in_episode >= cfg.episode_units or lost >= cfg.lost_contact_patience
        cut = cut or units_num == last_unit  # the stream ends: its last episode is cut there
        for key, value in (
            ("obs", s),
            ("next", s_next),
            ("action", a),
            ("reward", r),
            ("term", terminated),
            ("trunc", cut and not terminated),
            ("ep", episode),
        ):
            units[key].append(value)
        s = s_next
        if (terminated or cut) and units_num < last_unit:
            obs, info = env.reset()
            backgrounds.append(env.background_image)
            s = add_frame(obs, info, probe=True)
            episode, in_episode, lost = episode + 1, 0, 0
    env.close()
    return {
        "images": np.stack(images).astype(np.uint8),
        "joints": np.stack(joints).astype(np.float32),
        "contact_rates": np.asarray(rates, dtype=np.float32),
        "penetration": np.asarray(pens, dtype=np.float32),
        "probe_contact_rates": np.stack(probes).astype(np.float32),
        "obs_index": np.asarray(units["obs"], dtype=np.int64),
        "next_obs_index": np.asarray(units["next"], dtype=np.int64),
        "action": np.asarray(units["action"], dtype=np.int64),
        "reward": np.asarray(units["reward"], dtype=np.float32),
        "terminated": np.asarray(units["term"], dtype=bool),
        "truncated": np.asarray(units["trunc"], dtype=bool),
        "episode": np.asarray(units["ep"], dtype=np.int64),
        "backgrounds": np.stack(backgrounds).astype(np.uint8),
        "env_cfg": asdict(env.cfg),
    }


def collect(
    num_units: int,
    *,
    seed: int,
    env_cfg: EnvConfig | None = None,
    subsets: ActionSubsets | None = None,
    cfg: CollectConfig = CollectConfig(),
    reward_cfg: RewardConfig | None = None,
    progress: bool = True,
    workers: int | None = None,
    on_frame: Callable[[int, SurfaceFollowEnv], None] | None = None,
) -> OfflineDataset:
    """Algorithm 1 in the simulated world: collect ``num_units`` units <s, a, r, s'>.

    Each unit: the behaviour policy picks ``a`` from ContactRate of ``s`` (Algorithm 1), the
    simulator executes it, the reward is Eq. 2 of ContactRate of ``s'``. An episode ends on
    unsafe contact (terminated), after ``episode_units`` units, or after
    ``lost_contact_patience`` units without contact (truncated); the next starts from a random
    pose in contact.

    The N units are collected as ``cfg.streams`` independent streams (each its own robot, as it
    were), in parallel processes when there are cores for them; stream ``k`` holds the units
    ``units_num`` of its contiguous share, so Algorithm 1's alternation by ``units_num`` is
    exactly that of one stream. The result depends on the seed and ``cfg.streams`` only, not on
    the number of processes: same seed, same dataset, byte for byte.

    Args:
        num_units: N (Sec. IV-C: 12,000).
        seed: The run's seed; the policy and the simulator draw from named child streams.
        env_cfg: The simulated world (default :class:`sfdqn.env.EnvConfig`).
        subsets: A_ic, A_dc, A_uc; by default :func:`default_subsets` (by analysis).
        cfg: Episode ends, streams and speed switches.
        reward_cfg: The band; by default the world's.
        progress: Show progress bars.
        workers: Processes to use; default ``min(cfg.streams, os.cpu_count())``.
        on_frame: Optional hook, off by default: ``on_frame(frame, env)`` is called as each
            frame is recorded, with its index in the returned dataset's frame arrays and the
            environment in that frame's state (e.g. to keep ``env.get_state()`` snapshots); it
            must not change the environment. The streams then run one after the other in this
            process (``workers`` must be None or 1); the arrays are the same.

    Returns:
        The dataset, its ``meta`` holding the seed, configs, subsets and collection time.
    """
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvConfig as _EnvConfig

    if isinstance(num_units, bool) or not isinstance(num_units, int | np.integer) or num_units < 1:
        raise ValueError(f"num_units must be a positive integer, got {num_units!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    env_cfg = _EnvConfig() if env_cfg is None else env_cfg
    from sfdqn.sim.gelsight import check_frame_shape

    check_frame_shape(env_cfg.contact)  # here, in one line, before any worker starts
    subsets = default_subsets(env_cfg, cfg) if subsets is None else subsets
    streams = max(1, min(cfg.streams, int(num_units)))
    shares = [num_units // streams + (1 if k < num_units % streams else 0) for k in range(streams)]
    firsts = np.concatenate([[1], 1 + np.cumsum(shares)[:-1]]).astype(int)
    jobs = [
        (k, int(firsts[k]), shares[k], env_cfg, subsets, cfg, reward_cfg, progress, int(seed))
        for k in range(streams)
    ]
    if on_frame is not None:
        if not callable(on_frame):
            raise TypeError(f"on_frame must be callable or None, got {type(on_frame).__name__}")
        if workers is not None and int(workers) != 1:
            raise ValueError(
                f"on_frame runs the streams in this process: workers must be 1, got {workers}"
            )
        workers = 1
    workers = min(streams, os.cpu_count() or 1) if workers is None else max(1, int(workers))
    t0 = time.perf_counter()
    if workers > 1:
        from sfdqn.executors import local_executor, raise_failures

        with local_executor(workers) as executor:
            parts = executor.map(_run_stream, jobs, desc="streams", progress=False)
        parts = raise_failures(parts, "collection streams")
    elif on_frame is None:
        parts = [_run_stream(job) for job in jobs]
    else:  # one stream after the other: the hook sees the merged dataset's frame indices
        parts, offset = [], 0
        for job in jobs:
            parts.append(_run_stream(job, on_frame, offset))
            offset += len(parts[-1]["images"])
    elapsed = time.perf_counter() - t0
    merged: dict[str, list] = {k: [] for k in parts[0] if k != "env_cfg"}
    if any(len(p["backgrounds"]) != int(p["episode"].max()) + 1 for p in parts):
        raise RuntimeError(
            "a collection stream recorded another number of backgrounds than of episodes"
        )
    frame_offset, episode_offset = 0, 0
    for part in parts:
        for key in merged:
            value = part[key]
            if key in ("obs_index", "next_obs_index"):
                value = value + frame_offset
            elif key == "episode":
                value = value + episode_offset
            merged[key].append(value)
        frame_offset += len(part["images"])
        episode_offset += int(part["episode"].max()) + 1
    meta = {
        "seed": int(seed),
        "num_units": int(num_units),
        "collect_cfg": asdict(cfg),
        "env_cfg": parts[0]["env_cfg"],
        "action_subsets": {
            k: sorted(getattr(subsets, k)) for k in ("increase", "decrease", "unchanged")
        },
        "collect_seconds": elapsed,
        "collect_workers": workers,
        "cpu_count": os.cpu_count(),
    }
    arrays = {k: np.concatenate(v) for k, v in merged.items()}
    return OfflineDataset(**arrays, meta=meta)


def analytic_class_map(
    q3: NDArray[np.float64],
    q4: NDArray[np.float64],
    gel_length: float,
    arm: ArmConfig = ArmConfig(),
    cfg: SubsetConfig = SubsetConfig(),
) -> NDArray[np.int64]:
    """The class of every action over a grid of poses, by analysis.

    Args:
        q3: Joint 3 angles, rad, shape (n3,).
        q4: Joint 4 angles, rad, shape (n4,).
        gel_length: Length of the gel pad in the arm's plane, m
            (:attr:`sfdqn.env.EnvConfig.gel_length`).
        arm: Geometry and action step.
        cfg: Tolerance of the classification.

    Returns:
        Shape (n4, n3, 9): +1 for A_ic, -1 for A_dc, 0 for A_uc.
    """
    out = np.zeros((len(q4), len(q3), NUM_ACTIONS), dtype=np.int64)
    for j, b in enumerate(q4):
        for i, a3 in enumerate(q3):
            s = classify_actions(analytic_penetration_change(a3, b, gel_length, arm), cfg)
            out[j, i, list(s.increase)] = 1
            out[j, i, list(s.decrease)] = -1
    return out
