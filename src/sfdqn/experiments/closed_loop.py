"""Every controller on every test surface: SFDQN against its references. Chapter 7.

Sec. V-C tests the trained network on a real wood surface and against a moving finger, in words.
Here every controller (random, the behaviour policy, a proportional controller, the one-step
oracle and every seed of each trained SFDQN) follows the flat board the networks trained on and
each unseen test surface of the simulated world from the same world seeds, and the closed-loop
metrics of :mod:`sfdqn.following` are recorded per run.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.pool import parallel_map
from sfdqn.experiments.store import Store, TrainRecord, fingerprint, science_of
from sfdqn.following import ClosedLoopMetrics
from sfdqn.intervals import format_interval, format_value, paired_bootstrap_interval
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.env import EnvConfig
    from sfdqn.following import Controller
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "REFERENCES",
    "ClosedLoopResult",
    "ClosedLoopRow",
    "closed_loop_findings",
    "closed_loop_pairs",
    "closed_loop_result",
    "closed_loop_study",
    "closed_loop_task",
    "controllers",
]

REFERENCES: tuple[str, ...] = ("behaviour policy", "proportional", "random")
"""The references chapter 7 pairs every SFDQN policy with, in the order its reading names them."""


@dataclass(frozen=True, eq=False)
class ClosedLoopRow:
    """One closed-loop run of one controller on one surface from one world seed (Sec. V-C).

    Attributes:
        controller: The controller's name (``"random"``, ..., ``"SFDQN (shallow)"``).
        surface: The test surface (:data:`sfdqn.sim.surface.SURFACE_KINDS`).
        seed: The world seed; every controller runs from the same ones (paired).
        policy_seed: The training seed of an SFDQN policy; None for the references.
        metrics: The run's :class:`sfdqn.following.ClosedLoopMetrics`.
        trace: (steps,) ContactRate after each action, to 2 decimals.
    """

    controller: str
    surface: str
    seed: int
    policy_seed: int | None
    metrics: ClosedLoopMetrics
    trace: NDArray[np.float64]

    def to_json(self) -> dict[str, object]:
        """The row as ``closed_loop.json`` and ``results.json`` hold it (metrics flat)."""
        return (
            {
                "controller": self.controller,
                "surface": self.surface,
                "seed": self.seed,
                "policy_seed": self.policy_seed,
            }
            | asdict(self.metrics)
            | {"trace": self.trace.tolist()}
        )

    @classmethod
    def from_json(cls, d: object, where: str = "closed-loop row") -> ClosedLoopRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        metrics = {
            f.name: rj.integer(d, f.name, where)
            if f.type in ("int", int)
            else rj.number(d, f.name, where)
            for f in fields(ClosedLoopMetrics)
        }
        return cls(
            controller=rj.text(d, "controller", where),
            surface=rj.text(d, "surface", where),
            seed=rj.integer(d, "seed", where),
            policy_seed=rj.optional_integer(d, "policy_seed", where),
            metrics=ClosedLoopMetrics(**metrics),  # type: ignore[arg-type]
            trace=rj.array(d, "trace", where, 1),
        )


@dataclass(frozen=True, eq=False)
class ClosedLoopResult:
    """The study of chapter 7: every controller on every surface and world seed.

    Attributes:
        rows: One :class:`ClosedLoopRow` per run.
    """

    rows: tuple[ClosedLoopRow, ...]

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> list[dict[str, object]]:
        """The rows as ``closed_loop.json`` and ``results.json``'s ``closed_loop`` hold them."""
        return [r.to_json() for r in self.rows]

    @classmethod
    def from_json(cls, rows: object) -> ClosedLoopResult:
        """The study from :meth:`to_json`'s list; ValueError naming a bad row and field."""
        found = rj.records(rows, "closed loop")
        return cls(
            tuple(ClosedLoopRow.from_json(r, f"closed-loop row {i}") for i, r in enumerate(found))
        )

    @property
    def surfaces(self) -> list[str]:
        """The surfaces of the runs, sorted."""
        return sorted({r.surface for r in self.rows})

    def sfdqn_controllers(self) -> list[str]:
        """The SFDQN controllers of the runs, the 2-conv model first."""
        names = {r.controller for r in self.rows if r.controller.startswith("SFDQN")}
        return sorted(names, key=lambda n: ("deep" in n, n))

    def pairs(
        self, controller: str, reference: str, surfaces: Sequence[str]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:func:`closed_loop_pairs` of these runs."""
        return closed_loop_pairs(self.rows, controller, reference, surfaces)


def closed_loop_result(rows: list[dict[str, object]]) -> ClosedLoopResult:
    """:func:`closed_loop_study`'s rows as the typed study (:meth:`ClosedLoopResult.from_json`)."""
    return ClosedLoopResult.from_json(rows)


def _row_key(row: ClosedLoopRow | Mapping[str, object]) -> tuple[object, object, object, float]:
    if isinstance(row, ClosedLoopRow):
        return row.controller, row.surface, row.seed, row.metrics.share_in_band
    return row["controller"], row["surface"], row["seed"], float(row["share_in_band"])  # type: ignore[arg-type]


def closed_loop_pairs(
    rows: Iterable[ClosedLoopRow | Mapping[str, object]],
    controller: str,
    reference: str,
    surfaces: Sequence[str],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Paired shares in band of two controllers on the same (surface, world seed) runs.

    A controller with several policy seeds is averaged over them first. ``rows`` are typed
    (:class:`ClosedLoopRow`) or as stored (JSON objects with ``controller``, ``surface``,
    ``seed`` and ``share_in_band``). Returns the two controllers' shares, one per common
    (surface, world seed), in sorted order.
    """
    keyed = [_row_key(r) for r in rows]

    def table(name: str) -> dict[tuple[str, int], float]:
        found: dict[tuple[str, int], list[float]] = {}
        for who, surface, seed, share in keyed:
            if who == name and surface in surfaces:
                found.setdefault((surface, seed), []).append(share)  # type: ignore[arg-type]
        return {k: float(np.mean(v)) for k, v in found.items()}

    a, b = table(controller), table(reference)
    keys = sorted(set(a) & set(b))
    return np.array([a[k] for k in keys]), np.array([b[k] for k in keys])


def controllers(
    env_cfg: EnvConfig, policies: dict[str, SFDQNPolicy], seed: int
) -> list[Controller]:
    """The controllers of chapter 7 for world ``env_cfg``, seeded by ``seed``.

    Random, the behaviour policy (Algorithm 1's rule, Sec. III-C), a proportional controller on
    the analytic effects of the actions, the one-step oracle, and one SFDQN controller per entry
    of ``policies`` (named ``SFDQN (<name>)``).
    """
    from sfdqn.behaviour import analytic_penetration_change, default_subsets
    from sfdqn.following import (
        BehaviourController,
        OracleController,
        ProportionalController,
        RandomController,
        SFDQNController,
    )
    from sfdqn.seeding import rng

    arm = env_cfg.arm
    effects = analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, env_cfg.gel_length, arm)
    subsets = default_subsets(env_cfg)
    out: list[Controller] = [
        RandomController(rng(seed, "random-controller")),
        BehaviourController(subsets, rng(seed, "behaviour-controller")),
        ProportionalController(int(np.argmax(effects)), int(np.argmin(effects)), arm.delta),
        OracleController(effects),
    ]
    out += [SFDQNController(p, name=f"SFDQN ({name})") for name, p in policies.items()]
    return out


def closed_loop_study(
    cfg: ReproduceConfig,
    store: Store,
    policies: dict[str, list[TrainRecord]],
    *,
    key: str,
    progress: bool = True,
) -> list[dict[str, object]]:
    """Every controller on every surface and world seed: one row per run (chapter 7).

    ``policies`` maps a model to its training runs: every seed's final policy runs on every
    surface (the flat board the networks trained on and the unseen ones) from every world seed,
    as do the four references, so that controllers are compared on the same worlds (paired).
    Rows carry ``policy_seed`` (the training seed of an SFDQN policy; None for the others).
    ``key`` is a fingerprint of the policies' training runs; the rows are reused while it and
    the configuration hold. The runs go to ``cfg.workers`` processes. The rows are
    :class:`ClosedLoopRow`'s JSON (:func:`closed_loop_result` types them).
    """

    def compute() -> list[dict[str, object]]:
        base = (cfg.env, cfg.closed_loop, cfg.runtime)
        tasks = []
        for surface in cfg.closed_loop.surfaces:
            for world in cfg.closed_loop_seeds:
                tasks.append((*base, surface, world, None))
                for model, recs in policies.items():
                    for rec in recs:
                        policy = (model, int(rec.meta["seed"]), str(rec.policy_path))
                        tasks.append((*base, surface, world, policy))
        out = parallel_map(
            closed_loop_task, tasks, cfg.workers, desc="closed loop", progress=progress
        )
        return [row for rows in out for row in rows]

    return store.cached_json(
        "closed_loop.json", fingerprint({"cfg": science_of(cfg), "policies": key}), compute
    )


def closed_loop_task(task: tuple) -> list[dict[str, object]]:
    """The rows of one task of :func:`closed_loop_study` (runs in a worker process).

    ``(env_cfg, loop_cfg, runtime, surface, world, policy)``: the four references when
    ``policy`` is None, else the SFDQN policy ``(model, training seed, policy file)``.
    """
    from sfdqn.following import SFDQNController, run_closed_loop
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.runtime import run_settings

    env_cfg, loop_cfg, runtime, surface, world, policy = task
    with run_settings(runtime):  # one thread: the same greedy actions in any process
        if policy is None:
            ctrls, seed = controllers(env_cfg, {}, world), None
        else:
            model, seed, path = policy
            ctrls = [SFDQNController(SFDQNPolicy.load(path), name=f"SFDQN ({model})")]
        rows = []
        for ctrl in ctrls:
            run = run_closed_loop(ctrl, surface=surface, seed=world, env_cfg=env_cfg, cfg=loop_cfg)
            row = ClosedLoopRow(
                controller=ctrl.name,
                surface=surface,
                seed=world,
                policy_seed=seed,
                metrics=run.metrics,
                trace=run.contact_rates.round(2).astype(np.float64),
            )
            rows.append(row.to_json())
    return rows


# ------------------------------------------------------------------------------- reading
def _pct(x: float) -> str:
    return format_value(x, "percent", 0)


class SpeedCurves(Protocol):
    """The part of the speed sweep the reader takes (a :class:`~.speed_limit.SpeedLimitResult`)."""

    @property
    def vs_base_speed(self) -> Mapping[str, Sequence[float]]:
        """Share of steps in band per controller, one value per base speed, slowest first."""
        ...


def closed_loop_findings(loop: ClosedLoopResult, speed: SpeedCurves | None = None) -> str:
    """Chapter 7: SFDQN against its references, paired on the same worlds, flat and unseen.

    Args:
        loop: The closed-loop study (:func:`closed_loop_result`).
        speed: The speed sweep (:func:`sfdqn.experiments.speed_limit.speed_limit_result`);
            its SFDQN curves are read at the slowest and fastest base speed where given.
    """
    if not loop.rows:
        return "- No closed-loop runs in these results."
    surfaces = loop.surfaces
    unseen = [s for s in surfaces if s != "flat"]
    sfdqn = loop.sfdqn_controllers()
    lines = []
    for group, label in ((["flat"], "the flat board they trained on"), (unseen, "unseen surfaces")):
        if not set(group) & set(surfaces):
            continue
        for name in sfdqn:
            parts = []
            for ref in REFERENCES:
                a, b = loop.pairs(name, ref, group)
                if len(a) == 0:
                    continue
                iv = paired_bootstrap_interval(a, b, rng(0, f"findings/{name}/{ref}/{label}"))
                parts.append(
                    f"{ref} {_pct(float(np.mean(b)))} (difference "
                    f"{format_interval(iv, 'points', 0)})"
                )
            mine = [r for r in loop.rows if r.controller == name]
            own = [r.metrics.share_in_band for r in mine if r.surface in group]
            seeds = len({r.policy_seed for r in mine})
            lines.append(
                f"- On {label}, {name} ({seeds} policy seeds) keeps {_pct(float(np.mean(own)))} of "
                f"steps in the band; paired on the same worlds: {'; '.join(parts)}."
            )
    a, b = loop.pairs(sfdqn[0], "behaviour policy", unseen) if sfdqn else ([], [])
    if len(a):
        iv = paired_bootstrap_interval(a, b, rng(0, "findings/summary"))
        verdict = "better than" if iv.low > 0 else "worse than" if iv.high < 0 else "no better than"
        _, p = loop.pairs(sfdqn[0], "proportional", unseen)
        prop = paired_bootstrap_interval(a, p, rng(0, "findings/summary/proportional"))
        versus = (
            "a proportional controller on the same ContactRate signal does better still"
            if prop.high < 0
            else "a proportional controller on the same ContactRate signal does not beat it"
        )
        lines.append(
            f"- In words: on unseen surfaces {sfdqn[0]} does {verdict} the behaviour policy "
            f"that generated its data, and {versus}."
        )
    curves = {} if speed is None else speed.vs_base_speed
    for name in [k for k in curves if k.startswith("SFDQN")]:
        ys = curves[name]
        lines.append(
            f"- The speed sweep: {name} keeps {_pct(ys[0])} of steps in the band at the slowest "
            f"base speed and {_pct(ys[-1])} at the fastest (one policy seed, mean over worlds)."
        )
    return "\n".join(lines)
