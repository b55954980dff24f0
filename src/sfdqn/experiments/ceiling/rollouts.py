"""Monte-Carlo Q(s, a) of Eq. 2 and 3 from exact simulator states. Chapter 9."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sfdqn.actions import NUM_ACTIONS

if TYPE_CHECKING:
    pass
from sfdqn.experiments.ceiling.config import CeilingConfig, _check_count, _check_gamma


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
    from sfdqn.following import OracleController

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
