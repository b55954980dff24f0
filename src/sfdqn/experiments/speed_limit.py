"""The velocity upper bound of position actions. Chapter 7.

Sec. V-C: with actions that move the joints by a fixed step, the controller can follow a surface
only as fast as one step per action allows. The share of steps in the band is measured against the
base speed (on the sine surface), against the frequency of a moving finger, and, for the
controllers that need no training, against the size of the action step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.closed_loop import ClosedLoopResult, controllers
from sfdqn.experiments.pool import parallel_map
from sfdqn.experiments.store import Store, fingerprint, science_of

if TYPE_CHECKING:
    from sfdqn.experiments.store import TrainRecord
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "DELTA_FACTORS",
    "SpeedLimitResult",
    "speed_limit_findings",
    "speed_limit_result",
    "speed_limit_study",
    "speed_task",
]

DELTA_FACTORS: tuple[float, ...] = (0.25, 1.0, 4.0)
"""Action steps of the sweep, as factors of the world's delta: a quarter, the same, four times."""

_UNTRAINED = ("proportional", "one-step oracle")
"""The controllers that follow the surface without training (the references of the sweep)."""


@dataclass(frozen=True, eq=False)
class SpeedLimitResult:
    """The speed sweep of chapter 7: share of steps in the band against speed and step.

    Attributes:
        base_speeds: (V,) base speeds of the sine surface, mm per action.
        finger_periods: (P,) periods of the moving finger, actions per cycle.
        vs_base_speed: Controller -> (V,) share in band, mean over the world seeds.
        vs_finger_period: Controller -> (P,) share in band against the finger's period.
        delta_factors: (F,) action steps as factors of the world's delta.
        vs_delta: Untrained controller -> (F, V) share in band per step and base speed.
    """

    base_speeds: NDArray[np.float64]
    finger_periods: NDArray[np.float64]
    vs_base_speed: Mapping[str, NDArray[np.float64]]
    vs_finger_period: Mapping[str, NDArray[np.float64]]
    delta_factors: NDArray[np.float64]
    vs_delta: Mapping[str, NDArray[np.float64]]

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def __post_init__(self) -> None:
        v, p, f = len(self.base_speeds), len(self.finger_periods), len(self.delta_factors)
        for sweep, shape in (
            (self.vs_base_speed, (v,)),
            (self.vs_finger_period, (p,)),
            (self.vs_delta, (f, v)),
        ):
            for name, curve in sweep.items():
                if np.shape(curve) != shape:
                    raise ValueError(f"the curve of {name!r} must have shape {shape}")

    def to_json(self) -> dict[str, object]:
        """The layout of ``speed_limit.json`` and ``results.json``'s ``speed_limit``."""
        return {
            "base_speeds": self.base_speeds.tolist(),
            "finger_periods": self.finger_periods.tolist(),
            "vs_base_speed": {k: v.tolist() for k, v in self.vs_base_speed.items()},
            "vs_finger_period": {k: v.tolist() for k, v in self.vs_finger_period.items()},
            "delta_factors": self.delta_factors.tolist(),
            "vs_delta": {k: v.tolist() for k, v in self.vs_delta.items()},
        }

    @classmethod
    def from_json(cls, d: object, where: str = "speed limit") -> SpeedLimitResult:
        """The sweep from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)

        def curves(key: str, ndim: int) -> dict[str, NDArray[np.float64]]:
            found = rj.mapping(d, key, where)
            return {k: rj.array(found, k, f"{where}: {key!r}", ndim) for k in found}

        return cls(
            base_speeds=rj.array(d, "base_speeds", where, 1),
            finger_periods=rj.array(d, "finger_periods", where, 1),
            vs_base_speed=curves("vs_base_speed", 1),
            vs_finger_period=curves("vs_finger_period", 1),
            delta_factors=rj.array(d, "delta_factors", where, 1),
            vs_delta=curves("vs_delta", 2),
        )


def speed_limit_result(found: dict[str, object]) -> SpeedLimitResult:
    """:func:`speed_limit_study`'s JSON as the typed sweep (:meth:`SpeedLimitResult.from_json`)."""
    return SpeedLimitResult.from_json(found)


def speed_limit_study(
    cfg: ReproduceConfig,
    store: Store,
    policies: dict[str, TrainRecord],
    *,
    key: str,
    progress: bool = True,
) -> dict[str, object]:
    """Share in band against base speed (sine surface), finger frequency and action step.

    ``policies`` maps a model to the training run whose final policy is swept (the first
    seed). Each curve is the mean over the closed-loop world seeds; ``key`` is a fingerprint of
    the policies, as for :func:`sfdqn.experiments.closed_loop.closed_loop_study`. The runs go
    to ``cfg.workers`` processes. The result is :class:`SpeedLimitResult`'s JSON.
    """

    def compute() -> dict[str, object]:
        sfdqn = [("sfdqn", m, str(r.policy_path)) for m, r in policies.items()]
        refs = [("reference", name, "") for name in _UNTRAINED]
        base = (cfg.closed_loop, cfg.runtime)
        fingers = [
            replace(cfg.env, surface=replace(cfg.env.surface, finger_period=(p, p)))
            for p in cfg.finger_periods
        ]
        steps = [
            replace(cfg.env, arm=replace(cfg.env.arm, delta=cfg.env.arm.delta * f))
            for f in DELTA_FACTORS
        ]
        worlds = cfg.closed_loop_seeds
        tasks = {}  # (sweep, controller, i, world, j) -> task
        for c in refs + sfdqn:
            for w in worlds:
                for j, v in enumerate(cfg.base_speeds):
                    tasks["speed", c[1], 0, w, j] = (cfg.env, *base, "sine", w, v, c)
                for j, env in enumerate(fingers):
                    tasks["finger", c[1], 0, w, j] = (env, *base, "finger", w, None, c)
        for c in refs:  # the action step: the controllers that need no training
            for i, env in enumerate(steps):
                for w in worlds:
                    for j, v in enumerate(cfg.base_speeds):
                        tasks["delta", c[1], i, w, j] = (env, *base, "sine", w, v, c)
        keys = list(tasks)
        shares = parallel_map(
            speed_task, [tasks[k] for k in keys], cfg.workers, desc="speed limit", progress=progress
        )
        found = dict(zip(keys, shares, strict=True))

        def curve(sweep: str, name: str, i: int, n: int) -> NDArray[np.float64]:
            grid = [[found[sweep, name, i, w, j] for j in range(n)] for w in worlds]
            return np.mean(grid, axis=0)

        names = [c[1] for c in refs + sfdqn]
        label = {c[1]: c[1] if c[0] == "reference" else f"SFDQN ({c[1]})" for c in refs + sfdqn}
        n_speed, n_finger = len(cfg.base_speeds), len(cfg.finger_periods)
        return SpeedLimitResult(
            base_speeds=np.asarray(cfg.base_speeds, dtype=np.float64),
            finger_periods=np.asarray(cfg.finger_periods, dtype=np.float64),
            vs_base_speed={label[n]: curve("speed", n, 0, n_speed) for n in names},
            vs_finger_period={label[n]: curve("finger", n, 0, n_finger) for n in names},
            delta_factors=np.asarray(DELTA_FACTORS, dtype=np.float64),
            vs_delta={
                c[1]: np.array(
                    [curve("delta", c[1], i, n_speed) for i in range(len(DELTA_FACTORS))]
                )
                for c in refs
            },
        ).to_json()

    return store.cached_json(
        "speed_limit.json", fingerprint({"cfg": science_of(cfg), "policies": key}), compute
    )


def speed_task(task: tuple) -> float:
    """Share in band of one run of :func:`speed_limit_study` (runs in a worker process).

    ``(env_cfg, loop_cfg, runtime, surface, world, base_speed, controller)`` where
    ``controller`` is ``("reference", name, "")`` or ``("sfdqn", model, policy file)``.
    """
    from sfdqn.following import SFDQNController, run_closed_loop
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.runtime import run_settings

    env_cfg, loop_cfg, runtime, surface, world, speed, (kind, name, path) = task
    with run_settings(runtime):
        if kind == "reference":
            ctrl = next(c for c in controllers(env_cfg, {}, world) if c.name == name)
        else:
            ctrl = SFDQNController(SFDQNPolicy.load(path), name=f"SFDQN ({name})")
        run = run_closed_loop(
            ctrl, surface=surface, seed=world, env_cfg=env_cfg, base_speed=speed, cfg=loop_cfg
        )
    return float(run.metrics.share_in_band)


def speed_limit_findings(
    speed: SpeedLimitResult, loop: ClosedLoopResult, base_speed: float, sweep_seed: int
) -> str:
    """Chapter 7's reading of the speed sweep, beside the closed-loop table it differs from.

    The sweep follows one policy per model (training seed ``sweep_seed``'s final weights) on the
    sine surface only, so its share in band at the book's ``base_speed`` is set beside that
    policy's own sine-surface runs in ``loop`` (the same worlds) and beside the table's mean
    over every seed and surface; then the finger test's range over the frequencies tried,
    against the proportional controller's.

    Raises:
        ValueError: ``base_speed`` is not one of the sweep's speeds.
    """
    speeds = list(map(float, speed.base_speeds))
    if float(base_speed) not in speeds:
        raise ValueError(f"base_speed {base_speed} is not one of the sweep's speeds {speeds}")
    at = speeds.index(float(base_speed))

    def pct(x: float) -> str:
        return f"{100 * x:.0f} %" if np.isfinite(x) else "–"

    def loop_share(name: str, *, seed: int | None, surface: str | None) -> float:
        found = [
            r.metrics.share_in_band
            for r in loop.rows
            if r.controller == name
            and (seed is None or r.policy_seed == seed)
            and (surface is None or r.surface == surface)
        ]
        return float(np.mean(found)) if found else float("nan")

    finger_ref = speed.vs_finger_period.get("proportional")
    lines = []
    for name, curve in speed.vs_base_speed.items():
        if not name.startswith("SFDQN"):
            continue
        one = loop_share(name, seed=sweep_seed, surface="sine")
        every = loop_share(name, seed=None, surface=None)
        n_seeds = len({r.policy_seed for r in loop.rows if r.controller == name})
        finger = speed.vs_finger_period.get(name)
        text = (
            f"- {name}: the sweep follows one policy (training seed {sweep_seed}, final weights) "
            f"on the sine surface; at the book's base speed ({base_speed:g} mm/action) it keeps "
            f"{pct(curve[at])} of the steps in the band, where the closed-loop table gives the "
            f"same policy {pct(one)} on the sine surface and its {n_seeds} seeds "
            f"{pct(every)} over every surface: the sweep is one seed on one surface, so read "
            "its shape against speed, not its level against the table."
        )
        if finger is not None and len(finger):
            text += (
                f" Under a still base with the finger moving, it keeps {pct(min(finger))} to "
                f"{pct(max(finger))} of the steps in band over the frequencies tried"
                + (
                    f", the proportional controller {pct(min(finger_ref))} to "
                    f"{pct(max(finger_ref))}."
                    if finger_ref is not None and len(finger_ref)
                    else "."
                )
            )
        lines.append(text)
    return "\n".join(lines) if lines else "- The sweep holds no SFDQN policy."
