"""The online study's config and its typed result (:mod:`sfdqn.experiments.online`, chapter 7).

:class:`OnlineConfig` is the study's science, :class:`OnlineResult` what ``online.json`` holds:
per learner, seed and budget the greedy policy's closed-loop shares in band, beside the
references on the same worlds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.config import check_ints, check_names, check_reals, check_tuple
from sfdqn.experiments import result_json as rj
from sfdqn.intervals import (
    Interval,
    bootstrap_interval,
)
from sfdqn.seeding import rng

if TYPE_CHECKING:
    pass

__all__ = ["ALGORITHMS", "STORE_NAME", "OnlineConfig", "OnlinePoint", "OnlineResult"]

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
