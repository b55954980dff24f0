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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.config import check_ints, check_names, check_reals, check_tuple
from sfdqn.experiments import result_json as rj
from sfdqn.experiments.pool import parallel_map
from sfdqn.experiments.store import Store, fingerprint, science_of
from sfdqn.intervals import (
    CONFIDENCE,
    Interval,
    bootstrap_interval,
    format_interval,
    format_value,
)
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.env import EnvConfig
    from sfdqn.experiments.closed_loop import ClosedLoopResult
    from sfdqn.following import ClosedLoopConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "ALGORITHMS",
    "OnlineConfig",
    "OnlinePoint",
    "OnlineResult",
    "online_findings",
    "online_study",
    "sfdqn_references",
    "stored_online_study",
    "tactile_extractor_class",
]

ALGORITHMS: tuple[str, ...] = ("dqn", "ppo")
"""The Stable-Baselines3 learners of the study."""

STORE_NAME = "online.json"
"""The study's file in the preset's results folder."""


@dataclass(frozen=True)
class OnlineConfig:
    """What the online study runs (the module's table gives the reasons).

    Attributes:
        algorithms: Stable-Baselines3 learners, from :data:`ALGORITHMS`.
        seeds: Training seeds of each learner. Assumption: 3, the fewest that give an interval.
        budgets: Environment steps at which the policy is run in closed loop; the run trains to
            the largest. Assumption: N/4, N/2, N and 2N for N = 12,000 (Sec. IV-C).
        dqn_target_update: Steps between DQN target syncs: Sec. IV-C's C = 500.
        dqn_learning_rate: DQN's Adam step: Sec. V-B's 0.0001.
        ppo_n_steps: Environment steps of one PPO rollout. Assumption: SB3's default, 2,048;
            the smoke preset's 64 lets PPO update within its budgets.
    """

    algorithms: tuple[str, ...] = ALGORITHMS
    seeds: tuple[int, ...] = (0, 1, 2)
    budgets: tuple[int, ...] = (3_000, 6_000, 12_000, 24_000)
    dqn_target_update: int = 500
    dqn_learning_rate: float = 1e-4
    ppo_n_steps: int = 2048

    def __post_init__(self) -> None:
        check_names(self, "algorithms", ALGORITHMS)
        check_tuple(self, "seeds", "int", min_length=1, low=0, distinct=True)
        check_tuple(self, "budgets", "int", min_length=1, low=1, high=10**7, distinct=True)
        check_ints(self, "dqn_target_update", low=1)
        check_ints(self, "ppo_n_steps", low=2)
        check_reals(self, "dqn_learning_rate", low=0.0, low_open=True)
        if list(self.budgets) != sorted(self.budgets):
            raise ValueError(f"OnlineConfig.budgets must increase, got {self.budgets}")

    @classmethod
    def smoke(cls) -> OnlineConfig:
        """Seconds: one seed, two small budgets."""
        return cls(seeds=(0,), budgets=(64, 128), dqn_target_update=32, ppo_n_steps=64)


@dataclass(frozen=True)
class OnlinePoint:
    """One learner, one seed, one budget: its closed-loop share of steps in the band.

    Attributes:
        algorithm: ``dqn`` or ``ppo``.
        seed: Training seed.
        steps: Environment steps trained (units of Algorithm 1).
        share_in_band: Mean over the surfaces and world seeds of chapter 7.
        by_surface: The same mean per surface.
        seconds: Wall time of training to this budget (evaluation excluded).
    """

    algorithm: str
    seed: int
    steps: int
    share_in_band: float
    by_surface: Mapping[str, float]
    seconds: float

    def to_json(self) -> dict[str, object]:
        """The point as ``online.json`` holds it."""
        return {
            "algorithm": self.algorithm,
            "seed": self.seed,
            "steps": self.steps,
            "share_in_band": self.share_in_band,
            "by_surface": dict(self.by_surface),
            "seconds": self.seconds,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "online point") -> OnlinePoint:
        """A point from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        surfaces = rj.mapping(d, "by_surface", where)
        return cls(
            algorithm=rj.text(d, "algorithm", where),
            seed=rj.integer(d, "seed", where),
            steps=rj.integer(d, "steps", where),
            share_in_band=rj.number(d, "share_in_band", where),
            by_surface={k: rj.number(surfaces, k, where) for k in surfaces},
            seconds=rj.number(d, "seconds", where),
        )


@dataclass(frozen=True, eq=False)
class OnlineResult:
    """The online study: every learner's curve and the references on the same worlds.

    Attributes:
        config: What ran.
        dataset_units: N, the offline dataset's size (the cost of SFDQN's data).
        surfaces: The closed-loop surfaces; world_seeds: their world seeds.
        points: One :class:`OnlinePoint` per learner, seed and budget.
        references: Closed-loop share in band of the proportional controller on the same
            worlds (one value: it is deterministic). Chapter 7's SFDQN runs are read beside it
            (:func:`sfdqn_references`), not stored here: they have their own cache.
        constant_actions: For each of the 9 actions, the closed-loop share in band of the
            controller that always takes it, per surface (mean over the world seeds): the
            floor a learner must clear, and a learner whose shares equal one of these on every
            surface acts as that constant action there (:meth:`constant_points`).
    """

    config: OnlineConfig
    dataset_units: int
    surfaces: tuple[str, ...]
    world_seeds: tuple[int, ...]
    points: tuple[OnlinePoint, ...]
    references: Mapping[str, Interval] = field(default_factory=dict)
    constant_actions: Mapping[int, Mapping[str, float]] = field(default_factory=dict)

    SCHEMA = 2

    def curve(self, algorithm: str) -> tuple[list[int], list[Interval]]:
        """``(budgets, share in band over seeds at each)`` of one learner."""
        steps = sorted({p.steps for p in self.points if p.algorithm == algorithm})
        out = []
        for s in steps:
            shares = [
                p.share_in_band for p in self.points if (p.algorithm, p.steps) == (algorithm, s)
            ]
            out.append(bootstrap_interval(np.asarray(shares), rng(s, f"online-{algorithm}")))
        return steps, out

    def to_json(self) -> dict[str, object]:
        """The result as ``online.json`` holds it."""
        return {
            "schema": self.SCHEMA,
            "config": _config_json(self.config),
            "dataset_units": self.dataset_units,
            "surfaces": list(self.surfaces),
            "world_seeds": list(self.world_seeds),
            "points": [p.to_json() for p in self.points],
            "references": {k: v.to_json() for k, v in self.references.items()},
            "constant_actions": {str(a): dict(v) for a, v in self.constant_actions.items()},
        }

    @classmethod
    def from_json(cls, d: object) -> OnlineResult:
        """The result from :meth:`to_json`'s layout; ValueError naming a bad field."""
        where = "online study"
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)
        c = rj.record(d.get("config"), f"{where} config")
        config = OnlineConfig(
            algorithms=tuple(str(a) for a in c["algorithms"]),  # type: ignore[union-attr]
            seeds=tuple(int(s) for s in c["seeds"]),  # type: ignore[union-attr]
            budgets=tuple(int(b) for b in c["budgets"]),  # type: ignore[union-attr]
            dqn_target_update=rj.integer(c, "dqn_target_update", where),
            dqn_learning_rate=rj.number(c, "dqn_learning_rate", where),
            ppo_n_steps=rj.integer(c, "ppo_n_steps", where),
        )
        refs = rj.mapping(d, "references", where)
        return cls(
            config=config,
            dataset_units=rj.integer(d, "dataset_units", where),
            surfaces=tuple(str(s) for s in d["surfaces"]),  # type: ignore[union-attr]
            world_seeds=tuple(int(s) for s in d["world_seeds"]),  # type: ignore[union-attr]
            points=tuple(
                OnlinePoint.from_json(p, f"online point {i}")
                for i, p in enumerate(rj.records(d.get("points"), where))
            ),
            references={k: Interval.from_json(rj.record(v, k)) for k, v in refs.items()},
            constant_actions={
                int(a): {s: rj.number(rj.record(v, a), s, a) for s in rj.record(v, a)}
                for a, v in rj.mapping(d, "constant_actions", where).items()
            },
        )

    def best_constant(self) -> tuple[int, float]:
        """The constant action with the highest mean share over the surfaces, and that share."""
        means = {a: float(np.mean(list(v.values()))) for a, v in self.constant_actions.items()}
        best = max(means, key=lambda a: (means[a], -a))
        return best, means[best]

    def constant_points(self) -> list[tuple[OnlinePoint, int]]:
        """The points whose per-surface shares equal a constant action's, with that action.

        Equal to 1e-9 on every surface: the greedy policy behaved, on these worlds, exactly as
        one action taken at every step.
        """
        out = []
        for p in self.points:
            for a, shares in sorted(self.constant_actions.items()):
                if set(shares) == set(p.by_surface) and all(
                    abs(shares[s] - p.by_surface[s]) < 1e-9 for s in shares
                ):
                    out.append((p, a))
                    break
        return out


def _config_json(online: OnlineConfig) -> dict[str, object]:
    return {
        "algorithms": list(online.algorithms),
        "seeds": list(online.seeds),
        "budgets": list(online.budgets),
        "dqn_target_update": online.dqn_target_update,
        "dqn_learning_rate": online.dqn_learning_rate,
        "ppo_n_steps": online.ppo_n_steps,
    }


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

    from sfdqn.env import ENV_ID

    algorithm, seed, cfg, env_cfg, loop, surfaces, worlds, gamma = task
    torch.set_num_threads(1)
    train_env = gym.make(ENV_ID, cfg=replace(env_cfg, fast_observation=True))
    model = _make_model(algorithm, train_env, cfg, gamma, seed)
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


def sfdqn_references(result: OnlineResult, loop: ClosedLoopResult) -> dict[str, Interval]:
    """Chapter 7's SFDQN controllers on the study's surfaces and world seeds, over their seeds.

    Each training seed's mean share in band over the same surfaces and world seeds as the
    online learners, then the mean over seeds with its 95 % bootstrap interval. A controller
    that did not run on every one of those worlds is left out (not the same question).
    """
    out: dict[str, Interval] = {}
    worlds = {(s, w) for s in result.surfaces for w in result.world_seeds}
    for name in loop.sfdqn_controllers():
        per_seed: dict[int, dict[tuple[str, int], float]] = {}
        for r in loop.rows:
            if r.controller == name and (r.surface, r.seed) in worlds:
                per_seed.setdefault(int(r.policy_seed or 0), {})[(r.surface, r.seed)] = (
                    r.metrics.share_in_band
                )
        complete = [
            np.mean(list(v.values())) for _, v in sorted(per_seed.items()) if set(v) == worlds
        ]
        if complete:
            out[name] = bootstrap_interval(np.asarray(complete), rng(0, f"online-ref-{name}"))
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


def _share(iv: Interval) -> str:
    """An interval over seeds, or the plain value of a deterministic controller."""
    return format_interval(iv) if iv.n > 1 else format_value(iv.estimate)


def online_findings(result: OnlineResult, sfdqn: Mapping[str, Interval] | None = None) -> str:
    """The study in words: each learner at N and at its largest budget, against the references.

    The references ran on the same worlds (surfaces and world seeds): the proportional
    controller, and ``sfdqn`` (:func:`sfdqn_references`) where given.
    """
    n = result.dataset_units
    prop = result.references.get("proportional")
    references = {**result.references, **(sfdqn or {})}
    lines = []
    for algorithm in result.config.algorithms:
        steps, ivs = result.curve(algorithm)
        at = {s: iv for s, iv in zip(steps, ivs, strict=True)}
        last = steps[-1]
        first = (
            f"{algorithm.upper()}: {format_interval(at[last])} of steps in the band after "
            f"{last:,} steps"
        )
        if n in at and n != last:
            first += f" ({format_interval(at[n])} after N = {n:,}, the offline dataset's size)"
        lines.append(first)
    refs = ", ".join(f"{name} {_share(iv)}" for name, iv in references.items())
    text = "; ".join(lines) + f". On the same worlds: {refs}."
    if result.constant_actions:
        action, share = result.best_constant()
        constant = result.constant_points()
        text += (
            f" The best constant action ({action}, taken at every step) keeps "
            f"{format_value(share)}; {len(constant)} of the {len(result.points)} online points "
            "give exactly the shares of one constant action on every surface: there the greedy "
            "policy acted as that one action."
        )
    if prop is not None:
        best = max(
            (iv.estimate for a in result.config.algorithms for iv in result.curve(a)[1]),
            default=float("nan"),
        )
        verdict = "reaches" if best >= prop.estimate else "stays below"
        text += (
            f" The best online point {verdict} the proportional controller "
            f"({format_value(best)} against {format_value(prop.estimate)})."
        )
    last = max(result.config.budgets)
    tops = [ivs[-1] for ivs in (result.curve(a)[1] for a in result.config.algorithms)]
    bought = []
    for name, iv in (sfdqn or {}).items():
        above = all(iv.low > t.high for t in tops if t.has_interval) and all(
            iv.estimate > t.estimate for t in tops
        )
        bought.append(
            f"{name} keeps {format_interval(iv)}, "
            + ("above every online learner's interval" if above else "not clearly above them")
        )
    if bought:
        text += (
            f" What the offline dataset bought: trained offline on the N = {n:,} units of "
            f"Algorithm 1, {'; '.join(bought)} after {last:,} of their own steps (SB3's "
            "defaults, untuned, but for the network, gamma and the target sync)."
        )
    return text
