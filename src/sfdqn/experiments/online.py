"""Online learners in the same world: Stable-Baselines3's DQN and PPO. Chapter 7.

The paper never lets an untrained network drive the robot: it collects N = 12,000 units with a
behaviour policy (Algorithm 1) and learns offline (Algorithm 2). In simulation the other road is
open, the one Tactile Gym takes: learn online, from the learner's own actions. This study runs
`Stable-Baselines3 <https://stable-baselines3.readthedocs.io>`_ (DQN, PPO) in the registered
environment ``sfdqn/SurfaceFollow-v1`` on the dataset's world (the flat board, the same
camera, arm and base speed), and at each budget of environment steps, counted in units of
Algorithm 1 (one step = one unit <s, a, r, s'>), runs the greedy policy in closed loop on the
surfaces and world seeds of chapter 7, against the proportional controller on the same worlds.

What is the paper's, what is assumed:

======================  ===========================  ==========================================
item                    value                        reason
======================  ===========================  ==========================================
network                 Fig. 5's 2-conv torso and    the shallow model's layers (8 4x4/4,
                        joint branch, then 64 units  16 3x3/2; joints through 32 units) feed
                        and the 9 outputs            SB3's heads (``net_arch=[64]``): the
                                                     network of chapter 5. SB3's NatureCNN
                                                     (8x8/4, 4x4/2, 3x3/1, made for 84x84
                                                     Atari frames) leaves a 2x4 map of the
                                                     48x64 frame
gamma                   0.9                          the companion's Eq. 5 discount
                                                     (:class:`sfdqn.dqn.DQNConfig`), for both
DQN target sync         500 steps                    Sec. IV-C's C
DQN learning rate       1e-4                         Sec. V-B's
DQN replay buffer       the largest budget           SB3's default (10^6 frames) would hold
                                                     6 GB of images; no step is ever dropped
other settings          SB3's defaults               what a new user gets (DQN: batch 32, one
                                                     update every 4 steps, epsilon 1 -> 0.05
                                                     over the first 10 %; PPO: 2,048 steps a
                                                     rollout, 10 epochs, batch 64, lr 3e-4)
observation             fast 64x48 path              as Algorithm 1's collection
                                                     (:class:`sfdqn.behaviour.CollectConfig`)
budgets                 N/4, N/2, N, 2N steps        the offline dataset's cost and around it
======================  ===========================  ==========================================
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.online_reading import (
    map_input_references,
    online_findings,
    sfdqn_references,
)
from sfdqn.experiments.online_result import (
    ALGORITHMS,
    STORE_NAME,
    OnlineConfig,
    OnlinePoint,
    OnlineResult,
    _config_json,
)
from sfdqn.experiments.pool import parallel_map
from sfdqn.experiments.store import Store, fingerprint, science_of
from sfdqn.intervals import CONFIDENCE, Interval

if TYPE_CHECKING:
    from sfdqn.env import EnvConfig
    from sfdqn.following import ClosedLoopConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "ALGORITHMS",
    "OnlineConfig",
    "OnlinePoint",
    "OnlineResult",
    "map_input_references",
    "online_findings",
    "online_study",
    "sfdqn_references",
    "stored_online_study",
    "tactile_extractor_class",
]


# ---------------------------------------------------------------------- the network
def tactile_extractor_class() -> type:
    """:class:`TactileExtractor`, built on first use (SB3 is imported only by this study)."""
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from torch import nn

    from sfdqn.networks import conv_stack

    class _TactileExtractor(BaseFeaturesExtractor):
        """Fig. 5's 2-conv image branch and joint branch, concatenated (chapter 5).

        The image arrives scaled to [0, 1] by SB3 (an image space), (B, 1, 48, 64); the joints
        as they are. SB3's head adds the 64-unit layer and the outputs.
        """

        def __init__(self, observation_space: Any, joint_units: int = 32) -> None:
            shape = observation_space["tactile"].shape
            image = conv_stack("shallow", channels=shape[0])
            with torch.no_grad():
                n_image = int(image(torch.zeros(1, *shape)).shape[1])
            super().__init__(observation_space, features_dim=n_image + joint_units)
            self.image = image
            n_joints = observation_space["joints"].shape[0]
            self.joints = nn.Sequential(nn.Linear(n_joints, joint_units), nn.ReLU())

        def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
            return torch.cat([self.image(obs["tactile"]), self.joints(obs["joints"])], dim=1)

    return _TactileExtractor


# ---------------------------------------------------------------------- one run
class _Greedy:
    """A trained SB3 model as a closed-loop controller (:class:`sfdqn.following.Controller`)."""

    def __init__(self, model: Any, name: str) -> None:
        self.model, self.name = model, name

    def reset(self, env: Any) -> None:
        pass

    def __call__(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        batch = {"tactile": obs["tactile"][None, None], "joints": obs["joints"][None]}
        action, _ = self.model.predict(batch, deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])


def _closed_loop_shares(
    controller: Any,
    env_cfg: EnvConfig,
    loop: ClosedLoopConfig,
    surfaces: Sequence[str],
    worlds: Sequence[int],
) -> dict[str, list[float]]:
    from sfdqn.following import run_closed_loop

    return {
        s: [
            run_closed_loop(
                controller, surface=s, seed=w, env_cfg=env_cfg, cfg=loop
            ).metrics.share_in_band
            for w in worlds
        ]
        for s in surfaces
    }


def _make_model(algorithm: str, env: Any, cfg: OnlineConfig, gamma: float, seed: int) -> Any:
    from stable_baselines3 import DQN, PPO

    kwargs = {"features_extractor_class": tactile_extractor_class()}
    if algorithm == "dqn":
        return DQN(
            "MultiInputPolicy",
            env,
            learning_rate=cfg.dqn_learning_rate,
            buffer_size=max(cfg.budgets),
            gamma=gamma,
            target_update_interval=cfg.dqn_target_update,
            policy_kwargs={**kwargs, "net_arch": [64]},
            seed=seed,
            device="cpu",
        )
    return PPO(
        "MultiInputPolicy",
        env,
        n_steps=cfg.ppo_n_steps,
        batch_size=min(64, cfg.ppo_n_steps),
        gamma=gamma,
        policy_kwargs={**kwargs, "net_arch": {"pi": [64], "vf": [64]}},
        seed=seed,
        device="cpu",
    )


def online_task(task: tuple) -> list[dict[str, object]]:
    """One learner and seed trained to every budget, run in closed loop at each (a worker)."""
    import time

    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    from sfdqn.env import ENV_ID

    algorithm, seed, cfg, env_cfg, loop, surfaces, worlds, gamma = task
    torch.set_num_threads(1)
    train_env = gym.make(ENV_ID, cfg=replace(env_cfg, fast_observation=True))
    model = _make_model(algorithm, train_env, cfg, gamma, seed)
    # a logger with no outputs: SB3's default makes a folder /tmp/SB3-<time> per learn() call
    # even when it writes nothing there
    model.set_logger(Logger(folder=None, output_formats=[]))
    points: list[dict[str, object]] = []
    clock = {"train": 0.0, "since": time.perf_counter()}

    class _AtBudgets(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps in cfg.budgets:
                clock["train"] += time.perf_counter() - clock["since"]
                shares = _closed_loop_shares(
                    _Greedy(self.model, algorithm), env_cfg, loop, surfaces, worlds
                )
                point = OnlinePoint(
                    algorithm=algorithm,
                    seed=seed,
                    steps=int(self.num_timesteps),
                    share_in_band=float(np.mean([v for vs in shares.values() for v in vs])),
                    by_surface={s: float(np.mean(v)) for s, v in shares.items()},
                    seconds=clock["train"],
                )
                points.append(point.to_json())
                clock["since"] = time.perf_counter()
            return True

    model.learn(total_timesteps=max(cfg.budgets), callback=_AtBudgets(), progress_bar=False)
    train_env.close()
    return points


# ---------------------------------------------------------------------- the study
def _proportional(
    cfg: ReproduceConfig, surfaces: Sequence[str], worlds: Sequence[int]
) -> dict[str, Interval]:
    """The proportional controller of chapter 7 on the same worlds (deterministic: one value)."""
    from sfdqn.experiments.closed_loop import controllers

    prop = next(c for c in controllers(cfg.env, {}, 0) if c.name == "proportional")
    shares = _closed_loop_shares(prop, cfg.env, cfg.closed_loop, surfaces, worlds)
    values = np.asarray([v for vs in shares.values() for v in vs])
    return {"proportional": Interval(float(values.mean()), np.nan, np.nan, 1, CONFIDENCE)}


class _Constant:
    def __init__(self, action: int) -> None:
        self.action, self.name = action, f"always action {action}"

    def reset(self, env: Any) -> None:
        pass

    def __call__(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return self.action


def _constant_actions(
    cfg: ReproduceConfig, surfaces: Sequence[str], worlds: Sequence[int]
) -> dict[int, dict[str, float]]:
    """Each constant action's share in band per surface, on the same worlds."""
    from sfdqn.actions import NUM_ACTIONS

    out = {}
    for a in range(NUM_ACTIONS):
        shares = _closed_loop_shares(_Constant(a), cfg.env, cfg.closed_loop, surfaces, worlds)
        out[a] = {s: float(np.mean(v)) for s, v in shares.items()}
    return out


def online_study(
    cfg: ReproduceConfig,
    store: Store,
    online: OnlineConfig | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
) -> OnlineResult:
    """Train every learner and seed online, run each budget in closed loop; cached in the store.

    The runs go to ``workers`` processes (default ``cfg.workers``); each is seeded and
    single-threaded, so the result does not depend on their number. Cached as
    :data:`STORE_NAME` under a fingerprint of the configs and the package's source.
    """
    online = OnlineConfig() if online is None else online
    surfaces, worlds = tuple(cfg.closed_loop.surfaces), tuple(cfg.closed_loop_seeds)
    gamma = cfg.dqn.gamma

    def compute() -> dict[str, object]:
        tasks = [
            (a, s, online, cfg.env, cfg.closed_loop, surfaces, worlds, gamma)
            for a in online.algorithms
            for s in online.seeds
        ]
        runs = parallel_map(
            online_task, tasks, workers or cfg.workers, desc="online learners", progress=progress
        )
        result = OnlineResult(
            config=online,
            dataset_units=cfg.dataset.num_units,
            surfaces=surfaces,
            world_seeds=worlds,
            points=tuple(OnlinePoint.from_json(p) for run in runs for p in run),
            references=_proportional(cfg, surfaces, worlds),
            constant_actions=_constant_actions(cfg, surfaces, worlds),
        )
        return result.to_json()

    return OnlineResult.from_json(store.cached_json(STORE_NAME, _key(cfg, online), compute))


def _key(cfg: ReproduceConfig, online: OnlineConfig) -> str:
    import stable_baselines3

    versions = {"stable_baselines3": stable_baselines3.__version__}
    return fingerprint({"cfg": science_of(cfg), "online": _config_json(online), **versions})


def stored_online_study(
    cfg: ReproduceConfig, store: Store, online: OnlineConfig | None = None
) -> OnlineResult | None:
    """The stored result of this question, or None where ``sfdqn online-study`` has not run it.

    A file made for another config, or edited since (its checksum), is not this result: None.
    """
    online = OnlineConfig() if online is None else online
    found = store.stored_json(STORE_NAME, _key(cfg, online))
    return None if found is None else OnlineResult.from_json(found)
