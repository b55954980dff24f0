r"""The optimal-Q ceiling of D_test: what a perfect learner of Eq. 2 would choose. Chapter 8.

SFDQN learns Q(s, a) of Eq. 3 with the reward of Eq. 2 (10 when the ContactRate of s', Eq. 1, is
in the band [cr_min, cr_max] = [20, 40] of Sec. IV-C, else 0) and is judged by the precision of
Sec. V-B: below the band the actions of A_ic are good, inside it those of A_uc, above it those
of A_dc (:func:`sfdqn.metrics.paper_good_actions`). The two need not agree: inside the band Eq. 2
pays every action that keeps ContactRate in the band, not only the "unchanged" ones. This module
asks the simulator itself what a perfect learner of Eq. 2 would do on the states of D_test:

* :func:`rollout_q`: a Monte-Carlo estimate of Q(s, a) from the exact simulator state, the first
  action ``a`` followed by a near-optimal controller (the one-step oracle of chapter 7,
  :class:`sfdqn.evaluate.OracleController`) for ``horizon`` steps in all,

  .. math:: Q_H(s, a) = r(s, a) + \sum_{t=1}^{H-1} \gamma^t r_t ,

  averaged over rollouts that differ in the camera noise only (the env's random generator);
  unsafe contact (termination) ends a rollout and pays nothing after it. Since
  :math:`0 \le r \le r_{max}`, the truncation error is bounded,
  :math:`0 \le Q - Q_H \le \gamma^H r_{max} / (1 - \gamma)` (:func:`truncation_bound`).
  With the oracle as the follow-up this is the value of that controller, a lower bound of
  :math:`Q^\star`; where the oracle is optimal from s' on (it aims at cr_ideal, the middle of
  the band) it is :math:`Q^\star` itself up to the bound.
* :func:`q_table_for_states`: that Q for every action of every state of a list of snapshots,
  with the same rollout generators for the 9 actions of a state (common random numbers), so
  that the gaps between the actions carry little Monte-Carlo noise.
* :func:`strict_good`: the Eq. 2-greedy actions, ``Q(s, a) >= max_a Q(s, a) - eps``.
* :func:`tie_break_hits`: the paper precision of the Eq. 2-greedy policy when its near-ties are
  broken uniformly, at best, or at worst.
* :func:`share_for_precision`: the in-band share of test states at which a policy perfect
  outside the band and Eq. 2-greedy inside it reaches a precision target (the paper's 80 %).
* :func:`ceiling_study`: all of it on a seeded random subset of D_test's distinct states, whose
  exact simulator states are recovered by collecting Algorithm 1's dataset again with a hook
  (:func:`sfdqn.behaviour.collect`'s ``on_frame``) and checked byte for byte against it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS
from sfdqn.experiments.study_configs import (
    CeilingConfig,
    _check_count,
    _check_gamma,
    truncation_bound,
)

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvSnapshot
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "CEILING_VERSION",
    "RECOLLECTED_ARRAYS",
    "CeilingConfig",
    "QEstimate",
    "RolloutQ",
    "ShareSolve",
    "TieBreakHits",
    "ceiling_study",
    "class_summary",
    "horizon_for_bound",
    "in_band_gaps",
    "q_table_for_states",
    "recollect",
    "recollect_snapshots",
    "rollout_q",
    "rollout_rng_states",
    "select_states",
    "share_for_precision",
    "split_frame_origins",
    "strict_good",
    "tie_break_hits",
    "truncation_bound",
]

CEILING_VERSION: int = 2
"""Part of the key of ``ceiling.json``; bump it when the study's arithmetic or output changes.
2: CPU seconds in the cost."""


# ------------------------------------------------------------------------ the truncation
def horizon_for_bound(gamma: float, r_max: float, bound: float) -> int:
    """The smallest horizon H whose :func:`truncation_bound` is at most ``bound``.

    For the book's gamma = 0.9 and Eq. 2's r_max = 10, a bound of 0.2 needs H = 59
    (0.9^59 x 10 / 0.1 = 0.1997; H = 58 gives 0.2219).
    """
    gamma = _check_gamma(gamma)
    if not math.isfinite(bound) or bound <= 0:
        raise ValueError(f"bound must be finite and positive, got {bound}")
    if truncation_bound(gamma, 0, r_max) <= bound:
        return 0
    if gamma == 0.0:
        return 1
    h = max(0, math.ceil(math.log(bound * (1.0 - gamma) / r_max) / math.log(gamma)) - 1)
    while truncation_bound(gamma, h, r_max) > bound:  # exact in floating point
        h += 1
    return h


# ---------------------------------------------------------------------------- rollouts
@dataclass(frozen=True)
class RolloutQ:
    """:func:`rollout_q`'s estimate of Q(s, a).

    Attributes:
        q: Mean discounted return over the rollouts.
        se: Monte-Carlo standard error, ``std(returns, ddof=1) / sqrt(K)``; NaN for K = 1.
        returns: (K,) discounted return of each rollout.
        steps: (K,) rewards each rollout summed (fewer than the horizon after termination).
        terminated: (K,) whether the rollout ended on unsafe contact.
    """

    q: float
    se: float
    returns: NDArray[np.float64]
    steps: NDArray[np.int64]
    terminated: NDArray[np.bool_]


def _with_rng(snapshot: Any, rng_state: Any) -> Any:
    """``snapshot`` with its generator state replaced (kept when ``rng_state`` is None)."""
    if rng_state is None:
        return snapshot
    if not is_dataclass(snapshot) or "rng_state" not in {f.name for f in fields(snapshot)}:
        raise TypeError(
            "rng_states other than None need a dataclass snapshot with an rng_state field "
            f"(as sfdqn.env.EnvSnapshot), got {type(snapshot).__name__}"
        )
    if not isinstance(rng_state, dict):
        raise TypeError(f"an rng state must be a dict or None, got {type(rng_state).__name__}")
    old = snapshot.rng_state
    if isinstance(old, dict) and old.get("bit_generator") != rng_state.get("bit_generator"):
        raise ValueError(
            f"rng state of a {rng_state.get('bit_generator')!r} generator for an env using "
            f"{old.get('bit_generator')!r}"
        )
    return replace(snapshot, rng_state=rng_state)


def _check_env(env: Any) -> None:
    missing = [m for m in ("get_state", "set_state", "step") if not callable(getattr(env, m, None))]
    if missing:
        raise TypeError(f"env must have get_state, set_state and step; lacks {missing}")


def _check_rng_states(rng_states: Any, name: str = "rng_states") -> list:
    if not isinstance(rng_states, Sequence) or isinstance(rng_states, str | bytes | dict):
        raise TypeError(f"{name} must be a sequence of generator states (or None entries)")
    if len(rng_states) == 0:
        raise ValueError(f"{name} must hold at least one rollout")
    return list(rng_states)


def rollout_q(
    env: Any,
    snapshot: Any,
    first_action: int,
    controller: Any,
    gamma: float,
    horizon: int,
    rng_states: Sequence[dict | None],
) -> RolloutQ:
    r"""Monte-Carlo Q(s, a): take ``first_action`` from ``snapshot``, then follow ``controller``.

    One rollout per entry of ``rng_states``: the env is set to ``snapshot`` with that generator
    state (``None``: the snapshot's own), ``controller.reset(env)`` is called when it has one,
    and :math:`Q_H = \sum_{t=0}^{H-1} \gamma^t r_t` is summed over ``horizon`` = H rewards, the
    first of ``first_action``, the others of ``controller(obs, info)``. A terminated step
    (unsafe contact) ends the rollout: its own reward counts, nothing after it. The error of
    the cut is at most :func:`truncation_bound`. The env is left in ``snapshot``'s state.

    Works with any env-like object with ``get_state()``, ``set_state(snapshot)`` and a Gymnasium
    ``step(a) -> (obs, reward, terminated, truncated, info)``; pass the unwrapped env (a
    truncation by a time limit would cut the return and is refused).

    Args:
        env: The environment (e.g. :class:`sfdqn.env.SurfaceFollowEnv`).
        snapshot: The state s, from ``env.get_state()``; a dataclass with an ``rng_state``
            field when ``rng_states`` holds states.
        first_action: The action a.
        controller: Picks the actions after the first (e.g. the one-step oracle).
        gamma: Discount, in [0, 1).
        horizon: H, rewards per rollout, at least 1.
        rng_states: One generator state (``bit_generator.state`` dict) or None per rollout;
            pass the same ones for every action of a state (common random numbers).

    Returns:
        The mean, its standard error and the rollouts' returns.
    """
    _check_env(env)
    gamma = _check_gamma(gamma)
    horizon = _check_count("horizon", horizon, 1)
    first_action = _check_count("first_action", first_action, 0)
    if not callable(controller):
        raise TypeError(f"controller must be callable, got {type(controller).__name__}")
    states = _check_rng_states(rng_states)
    starts = [_with_rng(snapshot, s) for s in states]  # refuses bad states before any work
    returns = np.zeros(len(states))
    steps = np.zeros(len(states), dtype=np.int64)
    ended = np.zeros(len(states), dtype=bool)
    try:
        for j, start in enumerate(starts):
            env.set_state(start)
            if callable(getattr(controller, "reset", None)):
                controller.reset(env)
            action, total, discount = first_action, 0.0, 1.0
            for t in range(horizon):
                obs, rew, terminated, truncated, info = env.step(action)
                total += discount * float(rew)
                discount *= gamma
                steps[j] = t + 1
                if terminated:
                    ended[j] = True
                    break
                if truncated:
                    raise ValueError(
                        "the env truncated a rollout (a time limit?): pass the unwrapped env"
                    )
                if t + 1 < horizon:
                    action = int(controller(obs, info))
            returns[j] = total
    finally:
        env.set_state(snapshot)
    se = float(returns.std(ddof=1) / math.sqrt(len(returns))) if len(returns) > 1 else math.nan
    return RolloutQ(float(returns.mean()), se, returns, steps, ended)


@dataclass(frozen=True)
class QEstimate:
    """:func:`q_table_for_states`'s Q of every action of every state.

    Attributes:
        q: (n, A) mean discounted return.
        se: (n, A) its Monte-Carlo standard error.
        returns: (n, A, K) return of each rollout; rollout k of every action of a state shares
            its generator state (common random numbers).
        steps: (n, A, K) rewards summed.
        terminated: (n, A, K) ended on unsafe contact.
        seconds: Wall time of the table.
        cpu_seconds: CPU time of this process for the table (the cost on one core, whatever
            else the machine runs).
    """

    q: NDArray[np.float64]
    se: NDArray[np.float64]
    returns: NDArray[np.float64]
    steps: NDArray[np.int64]
    terminated: NDArray[np.bool_]
    seconds: float
    cpu_seconds: float


def q_table_for_states(
    env: Any,
    snapshots: Sequence[Any],
    controller: Any,
    gamma: float,
    horizon: int,
    rng_states: Sequence[Sequence[dict | None]],
    *,
    num_actions: int = NUM_ACTIONS,
    progress: bool = True,
) -> QEstimate:
    """:func:`rollout_q` for actions ``0..num_actions-1`` of every snapshot.

    Args:
        env: The environment (see :func:`rollout_q`).
        snapshots: The n states.
        controller: The follow-up controller.
        gamma: Discount, in [0, 1).
        horizon: Rewards per rollout.
        rng_states: Per state, its K rollout generator states, used for every action of that
            state (common random numbers); the same K for every state.
        num_actions: A, the actions of the env (9).
        progress: Show a tqdm bar over the states.
    """
    from tqdm.auto import tqdm

    if not isinstance(snapshots, Sequence) or len(snapshots) == 0:
        raise ValueError("snapshots must be a non-empty sequence of env states")
    num_actions = _check_count("num_actions", num_actions, 1)
    if not isinstance(rng_states, Sequence) or len(rng_states) != len(snapshots):
        raise ValueError(
            f"rng_states must hold one list of rollout states per snapshot ({len(snapshots)})"
        )
    per_state = [_check_rng_states(s, f"rng_states[{i}]") for i, s in enumerate(rng_states)]
    k = len(per_state[0])
    if any(len(s) != k for s in per_state):
        raise ValueError("every state needs the same number of rollouts")
    n = len(snapshots)
    q, se = np.zeros((n, num_actions)), np.zeros((n, num_actions))
    returns = np.zeros((n, num_actions, k))
    steps = np.zeros((n, num_actions, k), dtype=np.int64)
    ended = np.zeros((n, num_actions, k), dtype=bool)
    t0, c0 = time.perf_counter(), time.process_time()
    for i in tqdm(range(n), desc="optimal Q", disable=not progress):
        for a in range(num_actions):
            out = rollout_q(env, snapshots[i], a, controller, gamma, horizon, per_state[i])
            q[i, a], se[i, a] = out.q, out.se
            returns[i, a], steps[i, a], ended[i, a] = out.returns, out.steps, out.terminated
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return QEstimate(q, se, returns, steps, ended, wall, cpu)


def _q_row_task(task: tuple) -> tuple:
    """One state's row of :func:`q_table_for_states` in a worker process (:func:`_q_table`)."""
    from sfdqn.env import SurfaceFollowEnv
    from sfdqn.evaluate import OracleController

    env_cfg, snapshot, effects, reward_cfg, gamma, horizon, gens = task
    env = SurfaceFollowEnv(env_cfg)
    c0 = time.process_time()
    est = q_table_for_states(
        env,
        [snapshot],
        OracleController(effects, reward_cfg),
        gamma,
        horizon,
        [gens],
        progress=False,
    )
    env.close()
    return (
        est.q[0],
        est.se[0],
        est.returns[0],
        est.steps[0],
        est.terminated[0],
        (time.process_time() - c0),
    )


def _q_table(
    env_cfg: Any,
    snapshots: Sequence[Any],
    effects: NDArray[np.float64],
    reward_cfg: Any,
    cc: CeilingConfig,
    gens: Sequence[Sequence[dict]],
    workers: int,
    progress: bool,
) -> QEstimate:
    """:func:`q_table_for_states` with the one-step oracle, one state per task on ``workers``.

    Each state's rollouts restore its snapshot and their own generator states, so the table is
    the same, to the bit, in one process or many.
    """
    from sfdqn.experiments.pool import parallel_map

    tasks = [
        (env_cfg, snap, effects, reward_cfg, cc.gamma, cc.horizon, g)
        for snap, g in zip(snapshots, gens, strict=True)
    ]
    t0 = time.perf_counter()
    rows = parallel_map(_q_row_task, tasks, workers, desc="optimal Q", progress=progress)
    q, se, returns, steps, ended, cpu = (list(x) for x in zip(*rows, strict=True))
    return QEstimate(
        np.stack(q),
        np.stack(se),
        np.stack(returns),
        np.stack(steps),
        np.stack(ended),
        time.perf_counter() - t0,
        float(sum(cpu)),
    )


def rollout_rng_states(seed: int, key: int, rollouts: int) -> list[dict]:
    """K generator states for the rollouts of one state: child streams ``ceiling/<key>/<k>``.

    ``key`` names the state (its frame in the dataset), so a state's rollouts are the same
    whatever other states are studied with it. PCG64 states, as the env's generator.
    """
    from sfdqn.seeding import rng

    key = _check_count("key", key, 0)
    rollouts = _check_count("rollouts", rollouts, 1)
    return [rng(seed, f"ceiling/{key}/{j}").bit_generator.state for j in range(rollouts)]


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


# ------------------------------------------------------------------- the test states
def select_states(
    classes: ArrayLike, per_class: Sequence[int], rng: np.random.Generator
) -> NDArray[np.int64]:
    """A random subset stratified by band class: ``per_class[k]`` states of class k, sorted.

    Draws without replacement within each class (all of a class that has fewer).

    Args:
        classes: (n,) band class per state (:func:`sfdqn.metrics.band_class`).
        per_class: States wanted below, in and above the band.
        rng: The randomness, passed in explicitly.

    Returns:
        Indices into ``classes``, increasing.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    cls = np.asarray(classes)
    if cls.ndim != 1 or cls.dtype.kind not in "iu":
        raise ValueError("classes must be a 1-D integer array")
    if not isinstance(per_class, Sequence) or len(per_class) != 3:
        raise ValueError(f"per_class must give 3 counts (below, in, above), got {per_class!r}")
    for count in per_class:
        _check_count("each count of per_class", count, 0)
    picked = []
    for k, want in enumerate(per_class):
        members = np.flatnonzero(cls == k)
        take = min(int(want), len(members))
        picked.append(rng.choice(members, size=take, replace=False) if take else members[:0])
    out = np.sort(np.concatenate(picked)).astype(np.int64)
    if out.size == 0:
        raise ValueError("no state selected: the classes asked for are empty")
    return out


def split_frame_origins(
    cfg: ReproduceConfig, ds: OfflineDataset, test_ds: OfflineDataset
) -> NDArray[np.int64]:
    """For each frame of ``test_ds``, its frame in ``ds``.

    ``test_ds`` must be D_test of :func:`~sfdqn.experiments.store.get_split`. The split is
    made again on a copy of ``ds`` whose penetration column holds the frame index (the split
    reads only episodes and its generator, so it picks the same units), and the test copy's
    images and units are checked against ``test_ds`` (``ValueError`` if they differ).
    """
    from sfdqn.experiments.stages import get_split

    if ds.num_frames >= 2**24:
        raise ValueError("too many frames to tag exactly in float32")
    tagged = replace(ds, penetration=np.arange(ds.num_frames, dtype=np.float32))
    _, tagged_test = get_split(cfg, tagged)
    same = all(
        np.array_equal(getattr(tagged_test, name), getattr(test_ds, name))
        for name in ("images", "joints", "contact_rates", "obs_index", "action", "episode")
    )
    if not same:
        raise ValueError("test_ds is not the D_test that get_split(cfg, ds) makes of ds")
    return tagged_test.penetration.astype(np.int64)


RECOLLECTED_ARRAYS: tuple[str, ...] = ("images", "joints", "contact_rates", "penetration",
                                       "obs_index", "next_obs_index", "action", "reward",
                                       "terminated", "truncated", "episode")  # fmt: skip
"""The arrays of a dataset that a collection without probes reproduces byte for byte."""


def recollect(
    cfg: ReproduceConfig,
    ds: OfflineDataset,
    on_frame: Callable[[int, Any], None],
    *,
    progress: bool = False,
) -> float:
    """Collect Algorithm 1 again as ``ds`` was collected, calling ``on_frame(frame, env)``.

    :func:`sfdqn.behaviour.collect` runs with the seed and size of ``ds``, ``cfg.env`` and the
    default collection settings with the probes off (they consume no randomness and do not
    change the state, so the collection costs a quarter). Every array of
    :data:`RECOLLECTED_ARRAYS` must equal ``ds``'s, byte for byte.

    Returns:
        The wall time of the collection, seconds.

    Raises:
        ValueError: ``ds`` was not collected with the default collection settings.
        RuntimeError: The new collection differs from ``ds``.
    """
    from sfdqn.behaviour import CollectConfig, collect

    if ds.meta.get("collect_cfg") != asdict(CollectConfig()):
        raise ValueError("ds was not collected with the default CollectConfig (get_dataset's)")
    t0 = time.perf_counter()
    again = collect(
        int(ds.meta["num_units"]),
        seed=int(ds.meta["seed"]),
        env_cfg=cfg.env,
        cfg=replace(CollectConfig(), probe=False),
        progress=progress,
        on_frame=on_frame,
    )
    seconds = time.perf_counter() - t0
    differ = [
        n for n in RECOLLECTED_ARRAYS if not np.array_equal(getattr(again, n), getattr(ds, n))
    ]
    if differ:
        raise RuntimeError(f"the re-collected dataset differs from the stored one in {differ}")
    return seconds


def recollect_snapshots(
    cfg: ReproduceConfig, ds: OfflineDataset, frames: ArrayLike, *, progress: bool = False
) -> tuple[dict[int, EnvSnapshot], float]:
    """The exact simulator state of ``frames`` of ``ds``, by collecting Algorithm 1 again.

    :func:`recollect` runs with a hook that keeps ``env.get_state()`` of the wanted frames; the
    observations of the snapshots must equal the frames', byte for byte; a ``RuntimeError``
    says otherwise.

    Returns:
        ``({frame: snapshot}, seconds)``: the wall time of the collection.
    """
    wanted = {int(f) for f in np.asarray(frames).ravel()}
    if not wanted or min(wanted) < 0 or max(wanted) >= ds.num_frames:
        raise ValueError(f"frames must be non-empty and lie in [0, {ds.num_frames})")
    snaps: dict[int, EnvSnapshot] = {}

    def keep(frame: int, env: Any) -> None:
        if frame in wanted:
            snaps[frame] = env.get_state()

    seconds = recollect(cfg, ds, keep, progress=progress)
    for f, snap in snaps.items():
        if not (
            np.array_equal(snap.obs["tactile"], ds.images[f])
            and np.array_equal(snap.obs["joints"], ds.joints[f])
        ):
            raise RuntimeError(f"the snapshot of frame {f} does not show the frame's observation")
    if set(snaps) != wanted:
        raise RuntimeError(f"frames {sorted(wanted - set(snaps))} were not re-collected")
    return snaps, seconds


# -------------------------------------------------------------------------- the study
_METHOD = {
    "q": (
        "Q(s, a) = r(s, a) + sum_{t=1}^{H-1} gamma^t r_t (Eq. 2 rewards, Eq. 3 discount), from "
        "the exact simulator state of s: the first action a, then the one-step oracle "
        "(chapter 7) for H - 1 steps; unsafe contact ends a rollout with no further reward. "
        "The mean over K rollouts that differ only in the camera noise (the env's generator), "
        "the same K generators for the 9 actions of a state (common random numbers). "
        "0 <= Q - Q_H <= gamma^H r_max / (1 - gamma)."
    ),
    "subset": (
        "a seeded random subset of D_test's distinct states, stratified by band class; class "
        "results are weighted by D_test's class shares. Their simulator states come from "
        "collecting Algorithm 1's dataset again (same seed, a hook keeping env.get_state()), "
        "checked byte for byte against the stored dataset, and one logged step per state."
    ),
    "strict_good": "a is Eq. 2-greedy when Q(s, a) >= max_a Q(s, a) - eps.",
    "tie_breaking": (
        "the Eq. 2-greedy policy picks one of its near-ties: expected = uniformly, best = a "
        "good one wherever it can, worst = a bad one wherever it can."
    ),
    "references": (
        "random (uniform over the 9 actions), each constant action and the one-step oracle's "
        "first action, judged on the strict good sets (Eq. 2-greedy), the lenient true good "
        "sets (sfdqn.dataset.true_good_actions of the stored probes) and the paper's rule."
    ),
    "share": (
        "the in-band share w at which w p_in + (1 - w) 1 = target: a policy perfect outside "
        "the band and Eq. 2-greedy inside it (p_in: its expected in-band paper precision)."
    ),
}


def ceiling_study(
    cfg: ReproduceConfig,
    store: Store,
    test_ds: OfflineDataset,
    ceiling_cfg: CeilingConfig | None = None,
    *,
    ds: OfflineDataset | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """The optimal-Q ceiling of D_test's states (chapter 8), cached as ``ceiling.json``.

    Args:
        cfg: The preset: its world, data seed and band.
        store: Where ``ceiling.json`` (and the dataset) live.
        test_ds: D_test of ``get_split(cfg, ds)``.
        ceiling_cfg: The study's settings; :class:`CeilingConfig` by default.
        ds: The whole dataset; ``get_dataset(cfg, store)`` when None.
        progress: Show progress bars.

    Returns:
        JSON-able dict: the Eq. 2-greedy policy's attainable paper (and true) precision under
        expected, best and worst tie-breaking, overall and per band class; the references'
        strict, true and paper precisions; the in-band Q gaps and their histogram; the in-band
        share for the target precision; Monte-Carlo errors, the truncation bound, costs in
        seconds, the states with their Q table, and the method in words. Reused while the key
        (:data:`CEILING_VERSION`, the world, the data, D_test and ``ceiling_cfg``) holds.
    """
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.stages import get_dataset
    from sfdqn.experiments.store import fingerprint
    from sfdqn.presets import ReproduceConfig

    ceiling_cfg = CeilingConfig() if ceiling_cfg is None else ceiling_cfg
    if not isinstance(cfg, ReproduceConfig):
        raise TypeError(f"cfg must be a ReproduceConfig, got {type(cfg).__name__}")
    if not isinstance(ceiling_cfg, CeilingConfig):
        raise TypeError(f"ceiling_cfg must be a CeilingConfig, got {type(ceiling_cfg).__name__}")
    if not isinstance(test_ds, OfflineDataset):
        raise TypeError(f"test_ds must be an OfflineDataset, got {type(test_ds).__name__}")
    ds = get_dataset(cfg, store, progress=progress) if ds is None else ds
    if not isinstance(ds, OfflineDataset):
        raise TypeError(f"ds must be an OfflineDataset, got {type(ds).__name__}")
    key = fingerprint(
        {
            "version": CEILING_VERSION,
            "env": asdict(cfg.env),
            "dataset": ds.checksum(),
            "test": test_ds.checksum(),
            "ceiling": asdict(ceiling_cfg),
        }
    )
    return store.cached_json(
        "ceiling.json", key, lambda: _ceiling(cfg, ds, test_ds, ceiling_cfg, progress)
    )


def _ceiling(
    cfg: ReproduceConfig,
    ds: OfflineDataset,
    test_ds: OfflineDataset,
    cc: CeilingConfig,
    progress: bool,
) -> dict[str, Any]:
    from sfdqn.actions import ActionSubsets
    from sfdqn.behaviour import analytic_penetration_change
    from sfdqn.dataset import true_good_actions
    from sfdqn.env import SurfaceFollowEnv
    from sfdqn.evaluate import OracleController
    from sfdqn.metrics import BAND_CLASSES, band_class, class_shares, paper_good_actions
    from sfdqn.seeding import rng

    started, cpu_started = time.perf_counter(), time.process_time()
    reward_cfg = cfg.env.reward
    r_max = max(reward_cfg.reward_in_band, reward_cfg.reward_outside)
    if reward_cfg.reward_outside < 0:
        raise ValueError("the truncation bound needs non-negative rewards (Eq. 2: 0 and 10)")
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])

    # D_test's distinct states, their classes, and the subset
    origins = split_frame_origins(cfg, ds, test_ds)
    local = np.unique(test_ds.obs_index)
    classes_all = band_class(test_ds.contact_rates[local], reward_cfg)
    shares = class_shares(classes_all)
    pick = select_states(classes_all, cc.states_per_class, rng(cc.subset_seed, "ceiling-subset"))
    frames = origins[local[pick]]  # frames of ds
    rates = ds.contact_rates[frames].astype(np.float64)
    classes = classes_all[pick]

    # their exact simulator states
    cpu_collect = time.process_time()
    snaps, collect_seconds = recollect_snapshots(cfg, ds, frames, progress=progress)
    cpu_collect = time.process_time() - cpu_collect
    snapshots = [snaps[int(f)] for f in frames]
    env = SurfaceFollowEnv(replace(cfg.env, fast_observation=True, return_frame=False))
    for f, snap in zip(frames, snapshots, strict=True):  # one logged step from each snapshot
        unit = int(np.flatnonzero(ds.obs_index == f)[0])
        env.set_state(snap)
        obs, *_ = env.step(int(ds.action[unit]))
        if not np.array_equal(obs["tactile"], ds.images[ds.next_obs_index[unit]]):
            raise RuntimeError(f"the logged step from frame {f} does not give its next frame")
    arm = cfg.env.arm
    oracle = OracleController(
        analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, cfg.env.gel_length, arm),
        reward_cfg,
    )
    oracle_first = []
    for snap in snapshots:
        env.set_state(snap)
        oracle.reset(env)
        oracle_first.append(int(oracle(snap.obs, snap.info)))

    # Q of every action, common random numbers within a state
    gens = [rollout_rng_states(cc.rollout_seed, int(f), cc.rollouts) for f in frames]
    env.close()
    est = _q_table(env.cfg, snapshots, oracle.effects, reward_cfg, cc, gens, cfg.workers, progress)
    q = est.q
    strict = strict_good(q, cc.eps)
    paper = paper_good_actions(rates, subsets, reward_cfg)
    true = true_good_actions(ds.probe_contact_rates[frames], rates, reward_cfg)

    def summary(chosen: NDArray[np.bool_], good: NDArray[np.bool_]) -> dict[str, Any]:
        hits = tie_break_hits(chosen, good)
        return {
            name: class_summary(getattr(hits, name), classes, shares)
            for name in ("expected", "best", "worst")
        }

    greedy = {"paper": summary(strict, paper), "true": summary(strict, true)}
    n = len(frames)
    everything = np.ones((n, NUM_ACTIONS), dtype=bool)
    refs: dict[str, Any] = {"random": everything}
    for a in range(NUM_ACTIONS):
        refs[f"constant {a}"] = np.eye(NUM_ACTIONS, dtype=bool)[np.full(n, a)]
    refs["one-step oracle"] = np.eye(NUM_ACTIONS, dtype=bool)[np.asarray(oracle_first)]
    references = {
        name: {
            metric: class_summary(tie_break_hits(chosen, good).expected, classes, shares)
            for metric, good in (("strict", strict), ("true", true), ("paper", paper))
        }
        for name, chosen in refs.items()
    }

    # the in-band gaps of A_uc, with their common-random-number standard errors
    inside = classes == 1
    gaps = in_band_gaps(q, subsets.mask("unchanged"))
    uc = np.flatnonzero(subsets.mask("unchanged"))
    best_a = q.argmax(axis=1)
    best_uc = uc[q[:, uc].argmax(axis=1)]
    diffs = est.returns[np.arange(n), best_a] - est.returns[np.arange(n), best_uc]
    gap_se = diffs.std(axis=1, ddof=1) / math.sqrt(cc.rollouts)
    edges = np.asarray(cc.gap_edges, dtype=np.float64)
    counts, _ = np.histogram(gaps[inside], bins=np.append(edges, np.inf))
    in_gaps = gaps[inside]
    # how many strict-good decisions sit within 2 standard errors of the eps line
    pair = est.returns - est.returns[np.arange(n), best_a][:, None, :]
    pair_se = pair.std(axis=2, ddof=1) / math.sqrt(cc.rollouts)
    margin = np.abs(q - (q.max(axis=1, keepdims=True) - cc.eps))
    fragile = int(np.sum((margin < 2 * pair_se) & (np.arange(NUM_ACTIONS) != best_a[:, None])))

    p_in = greedy["paper"]["expected"]["class_precision"]["in"]
    solves = {}
    for name in ("expected", "best", "worst"):
        p = greedy["paper"][name]["class_precision"]["in"]
        if p is None:
            solves[name] = {"p_in": None, "share": None, "note": "no in-band state studied"}
        else:
            s = share_for_precision(p, cc.target_precision, 1.0)
            solves[name] = {"p_in": p, "share": s.share, "note": s.note}
    w_in = float(shares[1])
    rollout_count = n * NUM_ACTIONS * cc.rollouts
    return {
        "config": asdict(cc),
        "truncation_bound": cc.truncation_bound(r_max),
        "r_max": r_max,
        "gamma_networks": cfg.dqn.gamma,
        "num_test_states": len(local),
        "num_states": n,
        "test_class_shares": dict(zip(BAND_CLASSES, shares.tolist(), strict=True)),
        "subset_class_counts": dict(
            zip(BAND_CLASSES, np.bincount(classes, minlength=3).tolist(), strict=True)
        ),
        "eq2_greedy": greedy,
        "strict_set_size": class_summary(strict.sum(axis=1), classes, shares),
        "references": references,
        "in_band_gaps": {
            "values": in_gaps.tolist(),
            "se": gap_se[inside].tolist(),
            "edges": edges.tolist(),  # the last bin is open above
            "counts": counts.tolist(),
            "share_within_eps": float(np.mean(in_gaps <= cc.eps)) if in_gaps.size else None,
            "min": float(in_gaps.min()) if in_gaps.size else None,
            "median": float(np.median(in_gaps)) if in_gaps.size else None,
            "mean": float(in_gaps.mean()) if in_gaps.size else None,
            "max": float(in_gaps.max()) if in_gaps.size else None,
        },
        "share_for_target": {
            "target": cc.target_precision,
            "p_in": p_in,
            "solves": solves,
            "test_in_band_share": w_in,
            "precision_at_test_share": (None if p_in is None else w_in * p_in + (1.0 - w_in) * 1.0),
        },
        "monte_carlo": {
            "q_se_mean": float(est.se.mean()),
            "q_se_max": float(est.se.max()),
            "gap_se_mean": float(gap_se[inside].mean()) if inside.any() else None,
            "gap_se_max": float(gap_se[inside].max()) if inside.any() else None,
            "decisions_within_2se_of_eps": fragile,
            "terminated_rollouts": int(est.terminated.sum()),
        },
        "cost": {
            "recollect_seconds": collect_seconds,
            "recollect_cpu_seconds": cpu_collect,
            "q_seconds": est.seconds,
            "q_cpu_seconds": est.cpu_seconds,
            "rollouts": rollout_count,
            "steps": int(est.steps.sum()),
            "seconds_per_state_action_rollout": est.seconds / rollout_count,
            "cpu_seconds_per_state_action_rollout": est.cpu_seconds / rollout_count,
            "seconds_per_step": est.seconds / max(1, int(est.steps.sum())),
            "total_seconds": time.perf_counter() - started,
            "total_cpu_seconds": time.process_time() - cpu_started,
        },
        "states": [
            {
                "frame": int(frames[i]),
                "contact_rate": float(rates[i]),
                "class": BAND_CLASSES[int(classes[i])],
                "q": np.round(q[i], 4).tolist(),
                "se": np.round(est.se[i], 4).tolist(),
                "strict": np.flatnonzero(strict[i]).tolist(),
                "paper": np.flatnonzero(paper[i]).tolist(),
                "true": np.flatnonzero(true[i]).tolist(),
                "oracle_first": oracle_first[i],
                "probe": np.round(ds.probe_contact_rates[frames[i]].astype(float), 3).tolist(),
            }
            for i in range(n)
        ],
        "method": dict(_METHOD),
    }
