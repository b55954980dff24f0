"""How fast the simulated sensor renders. Chapter 3; ``benchmarks/bench_render.py``.

Not a question of the paper, whose frames come from a real camera: the simulated world has to
render a frame, its image pipeline (Sec. III-A) and Eq. 1 for every state of the dataset and a
probe of all 9 actions per unit (Sec. III-C), so its speed bounds the size of the dataset.

Typical contact: states of the default environment with ContactRate near the band of Eq. 2,
drawn from seeded resets on the flat and plank surfaces. Each path is timed over the same
states, on whatever threads the caller allows (the benchmark pins one core).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sfdqn.contact import preprocess
from sfdqn.env import EnvConfig, EnvSnapshot, SurfaceFollowEnv
from sfdqn.sim.gelsight import MM_PER_M, fast_image, render_frame, surface_contact
from sfdqn.sim.world import WorldState, sensor_pose

__all__ = ["SpeedConfig", "height_map", "measure", "typical_states"]


@dataclass(frozen=True)
class SpeedConfig:
    """Benchmark settings.

    Attributes:
        num_states: Distinct contact states timed. Assumption: 16.
        repeats: Passes over the states per path. Assumption: 20 (320 frames).
        penetration: Range of reset penetrations, mm. Assumption: (0.4, 0.6), ContactRate ~20-60
            on the flat board (chapter 3's curve).
        surfaces: Surfaces the states come from.
        seed: Seed of the first reset.
    """

    num_states: int = 16
    repeats: int = 20
    penetration: tuple[float, float] = (0.4, 0.6)
    surfaces: tuple[str, ...] = ("flat", "plank")
    seed: int = 0

    @classmethod
    def smoke(cls) -> SpeedConfig:
        """A few frames only."""
        return cls(num_states=4, repeats=3)


def typical_states(cfg: SpeedConfig, env: SurfaceFollowEnv) -> list[EnvSnapshot]:
    """Seeded reset states in typical contact (snapshots of ``env``)."""
    rng = np.random.default_rng(cfg.seed)
    states = []
    for i in range(cfg.num_states):
        options = {
            "surface": cfg.surfaces[i % len(cfg.surfaces)],
            "penetration": float(rng.uniform(*cfg.penetration)),
        }
        env.reset(seed=cfg.seed + i, options=options)
        states.append(env.get_state())
    return states


def height_map(state: WorldState, env: SurfaceFollowEnv) -> NDArray[np.float32]:
    """The surface under the gel as a 480x640 height map: the peer's input for the same contact.

    Taxim's convention: mm from the gel's apex plane, positive away from the camera.
    """
    optics, cc = env.optics, env.cfg.contact
    pose = sensor_pose(state, env.cfg.arm)
    mmpp = optics.cfg.mm_per_pixel
    u = (np.arange(cc.frame_width) - (cc.frame_width - 1) / 2.0) * mmpp
    v = (np.arange(cc.frame_height) - (cc.frame_height - 1) / 2.0) * mmpp
    cos_t, sin_t = math.cos(pose.tilt), math.sin(pose.tilt)
    x_u = pose.x * MM_PER_M + u * cos_t
    z_u = pose.z * MM_PER_M + u * sin_t
    heights = state.surface.height(x_u[None, :], v[:, None], state.t)
    return (-(heights - z_u[None, :]) * cos_t).astype(np.float32)


def _time(fn: Callable[[WorldState], object], states: list[WorldState], repeats: int) -> float:
    fn(states[0])  # warm caches
    start = time.perf_counter()
    for _ in range(repeats):
        for s in states:
            fn(s)
    return len(states) * repeats / (time.perf_counter() - start)


def measure(cfg: SpeedConfig = SpeedConfig(), env_cfg: EnvConfig | None = None) -> dict[str, float]:
    """Frames per second of each path, on the same typical-contact states.

    Returns:
        ``full`` (contact + 640x480 render + Sec. III-A pipeline + Eq. 1), ``render`` (the same
        from a computed contact), ``fast`` (contact + fast 64x48 path + Eq. 1), ``step``
        (``env.step``) and ``unit`` (``env.step`` + ``probe_actions``, per second), plus the
        ``mean_contact_rate`` of the states.
    """
    env = SurfaceFollowEnv(env_cfg or EnvConfig())
    snapshots = typical_states(cfg, env)
    states = [snap.world for snap in snapshots]
    arm, optics = env.cfg.arm, env.optics
    k = 0

    def contact(s: WorldState):
        return surface_contact(sensor_pose(s, arm), s.surface, s.t, optics)

    def full(s: WorldState) -> float:
        frame = render_frame(contact(s), s.camera, k, optics)
        return s.camera.background.contact_rate(preprocess(frame))

    contacts = {id(s): contact(s) for s in states}

    def render_only(s: WorldState) -> float:
        frame = render_frame(contacts[id(s)], s.camera, k, optics)
        return s.camera.background.contact_rate(preprocess(frame))

    def fast(s: WorldState) -> float:
        return s.camera.background.contact_rate(fast_image(contact(s), s.camera, k, optics))

    snapshot_of = {id(snap.world): snap for snap in snapshots}

    def step(s: WorldState) -> None:
        env.set_state(snapshot_of[id(s)])
        env.step(4)

    def unit(s: WorldState) -> None:
        env.set_state(snapshot_of[id(s)])
        env.step(4)
        env.probe_actions()

    rates = [full(s) for s in states]
    return {
        "full": _time(full, states, cfg.repeats),
        "render": _time(render_only, states, cfg.repeats),
        "fast": _time(fast, states, cfg.repeats),
        "step": _time(step, states, cfg.repeats),
        "unit": _time(unit, states, cfg.repeats),
        "mean_contact_rate": float(np.mean(rates)),
    }
