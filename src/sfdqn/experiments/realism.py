"""The simulated sensor next to the real one. Chapter 3, Sec. III-A and Eq. 1.

The paper's sensor is a real GelSight; the companion's is simulated, so its ContactRate
(Sec. III-A, Eq. 1) is only as good as the simulation. ``taxim`` ships 48 real frames of a ball
pressed into a real GelSight gel, each with its contact centre and radius
(:func:`sfdqn.real_data.real_gelsight`). This module renders the same presses with
:mod:`sfdqn.sim.gelsight` and measures the difference:

* **Fitted.** The ball radius (one for all presses; the data gives only contact radii) by the
  per-pixel error; the press depth of each frame so that the simulated contact has the real
  contact radius (bisection on the contact area); the optical ``response_gain`` so that the
  mean ContactRate of the simulated presses equals that of the real ones.
* **Measured.** Per-pixel error inside the contact disc (mean absolute BGR difference, grey
  levels), beside the same error of the no-contact frame (what "no simulation" would score),
  and ContactRate of sim vs real at the matching radius.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from sfdqn.contact import Background, preprocess
from sfdqn.env import EnvConfig, SurfaceFollowEnv
from sfdqn.real_data import RealGelSight, real_gelsight
from sfdqn.sim.gelsight import (
    EpisodeCamera,
    GelSightConfig,
    Optics,
    ball_indentation,
    contact_from_indentation,
    load_optics,
    render_frame,
)

__all__ = [
    "GainHalf",
    "HeldOutGain",
    "RealismConfig",
    "RealismReport",
    "SurfaceContact",
    "compare_presses",
    "fit_ball_radius",
    "fit_response_gain",
    "held_out_gain",
    "noiseless_camera",
    "press_depth_for_radius",
    "rate_vs_penetration",
    "simulate_press",
    "surface_contact_at",
]


@dataclass(frozen=True)
class RealismConfig:
    """Settings of the sim-vs-real comparison. Chapter 3.

    Attributes:
        ball_radius: Radius of the calibration ball, mm. Fitted by :func:`fit_ball_radius` over
            ``ball_radius_candidates``: 2.0 (Taxim's calibration used a ball of about 4 mm).
        ball_radius_candidates: Radii tried by the fit, mm. Assumption: from the largest
            contact radius in the data (1.98 mm) up to 3 mm.
        depth_bracket: Range searched for the press depth, mm. Assumption: (0, 3).
        bisection_steps: Steps of each bisection. Assumption: 30 (well below 1 um).
        gain_bracket: Range searched for the response gain. Assumption: (0.5, 3).
        press_stride: Use every n-th real press. 1 in the paper preset; 4 in the smoke preset.
    """

    ball_radius: float = 2.0
    ball_radius_candidates: tuple[float, ...] = (2.0, 2.2, 2.5, 3.0)
    depth_bracket: tuple[float, float] = (0.0, 3.0)
    bisection_steps: int = 30
    gain_bracket: tuple[float, float] = (0.5, 3.0)
    press_stride: int = 1

    @classmethod
    def smoke(cls) -> RealismConfig:
        """Every 4th press, fewer bisection steps: for tests and quick notebook runs."""
        return cls(bisection_steps=16, press_stride=4)


class RealismReport(NamedTuple):
    """Sim vs real for each compared press (arrays of shape (n,)).

    Attributes:
        index: Index of the real press.
        radius: Real contact radius, px.
        depth: Fitted press depth, mm.
        real_contact_rate: ContactRate of the real frame (Eq. 1).
        sim_contact_rate: ContactRate of the simulated frame.
        pixel_error: Mean absolute BGR difference sim vs real inside the contact disc, grey
            levels.
        baseline_error: The same for the real no-contact frame instead of the simulation.
    """

    index: NDArray[np.int64]
    radius: NDArray[np.float64]
    depth: NDArray[np.float64]
    real_contact_rate: NDArray[np.float64]
    sim_contact_rate: NDArray[np.float64]
    pixel_error: NDArray[np.float64]
    baseline_error: NDArray[np.float64]

    def summary_row(self) -> dict[str, float]:
        """Chapter 3's one-row table: mean errors, mean ContactRates and their correlation."""
        real, sim = self.real_contact_rate, self.sim_contact_rate
        return {
            "per-pixel error in contact, sim": float(self.pixel_error.mean()),
            "same, no-contact frame": float(self.baseline_error.mean()),
            "ContactRate real (mean)": float(real.mean()),
            "ContactRate sim (mean)": float(sim.mean()),
            "mean |sim - real| ContactRate": float(np.abs(sim - real).mean()),
            "correlation": float(np.corrcoef(real, sim)[0, 1]),
        }


def noiseless_camera(real: RealGelSight, optics: Optics) -> EpisodeCamera:
    """A camera whose only frame is the real no-contact frame: no gain, offset or noise."""
    frames = real.background[None].copy()
    images = preprocess(frames, optics.contact_cfg)
    background = Background.from_frame(real.background, optics.contact_cfg)
    gain = np.ones(3, dtype=np.float32)
    return EpisodeCamera(frames, images, gain, background, real.background)


def press_depth_for_radius(
    center: tuple[float, float],
    radius_px: float,
    ball_radius: float,
    optics: Optics,
    cfg: RealismConfig,
) -> float:
    """Depth (mm) at which the simulated ball's contact area equals a disc of ``radius_px``."""
    target = np.pi * (radius_px * optics.cfg.mm_per_pixel) ** 2
    cell_area = optics.cfg.cell_mm**2
    lo, hi = cfg.depth_bracket
    for _ in range(cfg.bisection_steps):
        mid = 0.5 * (lo + hi)
        area = np.count_nonzero(ball_indentation(center, mid, ball_radius, optics)) * cell_area
        lo, hi = (mid, hi) if area < target else (lo, mid)
    return 0.5 * (lo + hi)


def simulate_press(
    real: RealGelSight,
    index: int,
    optics: Optics,
    cfg: RealismConfig,
    ball_radius: float | None = None,
) -> tuple[NDArray[np.uint8], float]:
    """Render real press ``index`` (same centre, same contact radius) on the real background.

    Returns:
        The simulated frame (480, 640, 3) uint8 and the fitted depth, mm.
    """
    radius = cfg.ball_radius if ball_radius is None else ball_radius
    center = (float(real.touch_center[index][0]), float(real.touch_center[index][1]))
    depth = press_depth_for_radius(center, float(real.touch_radius[index]), radius, optics, cfg)
    contact = contact_from_indentation(ball_indentation(center, depth, radius, optics), optics)
    return render_frame(contact, noiseless_camera(real, optics), 0, optics), depth


def compare_presses(
    cfg: RealismConfig = RealismConfig(),
    gelsight: GelSightConfig | None = None,
    ball_radius: float | None = None,
    indices: Sequence[int] | None = None,
) -> RealismReport:
    """Simulate real presses and measure them against the real frames.

    ``indices``: the presses (default every ``press_stride``-th one).
    """
    real = real_gelsight()
    optics = load_optics(gelsight or GelSightConfig())
    background = Background.from_frame(real.background, optics.contact_cfg)
    rows, cols = np.mgrid[0 : optics.contact_cfg.frame_height, 0 : optics.contact_cfg.frame_width]
    out: dict[str, list] = {name: [] for name in RealismReport._fields}
    if indices is None:
        indices = range(0, len(real.frames), cfg.press_stride)
    for i in indices:
        frame, depth = simulate_press(real, i, optics, cfg, ball_radius)
        (cx, cy), r = real.touch_center[i], float(real.touch_radius[i])
        disc = (cols - cx) ** 2 + (rows - cy) ** 2 <= r**2
        truth = real.frames[i].astype(np.float64)
        out["index"].append(i)
        out["radius"].append(r)
        out["depth"].append(depth)
        out["real_contact_rate"].append(background.contact_rate_of_frame(real.frames[i]))
        out["sim_contact_rate"].append(background.contact_rate_of_frame(frame))
        out["pixel_error"].append(np.abs(frame - truth)[disc].mean())
        out["baseline_error"].append(np.abs(real.background - truth)[disc].mean())
    return RealismReport(**{k: np.asarray(v) for k, v in out.items()})


def fit_ball_radius(
    cfg: RealismConfig = RealismConfig(), gelsight: GelSightConfig | None = None
) -> tuple[float, dict[float, float]]:
    """The candidate ball radius with the smallest mean per-pixel error (gain fixed at 1).

    Returns:
        The best radius (mm) and the mean per-pixel error of each candidate.
    """
    base = replace(gelsight or GelSightConfig(), response_gain=1.0)
    errors = {
        r: float(compare_presses(cfg, base, r).pixel_error.mean())
        for r in cfg.ball_radius_candidates
    }
    return min(errors, key=errors.get), errors


def fit_response_gain(
    cfg: RealismConfig = RealismConfig(),
    gelsight: GelSightConfig | None = None,
    indices: Sequence[int] | None = None,
) -> float:
    """The response gain at which the simulated presses' mean ContactRate equals the real one.

    Bisection: ContactRate grows with the gain. ``indices``: the presses fitted on (default
    every ``press_stride``-th one).
    """
    base = gelsight or GelSightConfig()
    lo, hi = cfg.gain_bracket
    real_mean = None
    for _ in range(max(cfg.bisection_steps // 3, 1)):
        mid = 0.5 * (lo + hi)
        report = compare_presses(cfg, replace(base, response_gain=mid), indices=indices)
        real_mean = report.real_contact_rate.mean() if real_mean is None else real_mean
        lo, hi = (mid, hi) if report.sim_contact_rate.mean() < real_mean else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True, eq=False)
class GainHalf:
    """One half of the presses of :func:`held_out_gain`, simulated with the fitted gain.

    Attributes:
        index: (n,) the real presses of the half.
        real: (n,) their real ContactRate (Eq. 1).
        sim: (n,) the simulated presses' ContactRate.
        mean_abs_error: Mean of ``|sim - real|``.
        mean_error: Mean of ``sim - real``.
        correlation: Pearson correlation of real and simulated ContactRate.
    """

    index: NDArray[np.int64]
    real: NDArray[np.float64]
    sim: NDArray[np.float64]
    mean_abs_error: float
    mean_error: float
    correlation: float

    @classmethod
    def of(cls, rep: RealismReport) -> GainHalf:
        """The half's numbers from its :func:`compare_presses` report."""
        err = rep.sim_contact_rate - rep.real_contact_rate
        return cls(
            index=np.asarray(rep.index, dtype=np.int64),
            real=np.asarray(rep.real_contact_rate, dtype=np.float64),
            sim=np.asarray(rep.sim_contact_rate, dtype=np.float64),
            mean_abs_error=float(np.abs(err).mean()),
            mean_error=float(err.mean()),
            correlation=float(np.corrcoef(rep.real_contact_rate, rep.sim_contact_rate)[0, 1]),
        )

    def to_json(self) -> dict[str, object]:
        """The half as :func:`held_out_gain` returns it."""
        return {
            "index": self.index.tolist(),
            "real": self.real.tolist(),
            "sim": self.sim.tolist(),
            "mean_abs_error": self.mean_abs_error,
            "mean_error": self.mean_error,
            "correlation": self.correlation,
        }


@dataclass(frozen=True, eq=False)
class HeldOutGain:
    """:func:`held_out_gain` typed: the gain fitted on one half, both halves simulated with it.

    Attributes:
        gain: The optical response gain fitted on ``halves["fit"]``.
        halves: ``"fit"`` and ``"held_out"`` -> :class:`GainHalf`.
    """

    gain: float
    halves: Mapping[str, GainHalf]

    def to_json(self) -> dict[str, object]:
        """``{"gain": ..., "fit": {...}, "held_out": {...}}``."""
        return {"gain": self.gain} | {name: h.to_json() for name, h in self.halves.items()}


def held_out_gain(
    cfg: RealismConfig = RealismConfig(),
    gelsight: GelSightConfig | None = None,
    rng: np.random.Generator | None = None,
) -> dict[str, object]:
    """The response gain fitted on half of the real presses, its error on the other half.

    The presses (every ``press_stride``-th) are split at random into a fitting half and a
    held-out half; :func:`fit_response_gain` runs on the first; both halves are then simulated
    with that gain. The held-out half's ContactRate error says how well one gain fitted on some
    presses predicts others: the in-sample fit matches the mean by construction.

    Args:
        cfg: The comparison's settings.
        gelsight: The sensor (its other fields); the gain is replaced by the fit.
        rng: Draws the split; pass it seeded (``np.random.default_rng(0)`` when None).

    Returns:
        :class:`HeldOutGain`'s JSON: ``gain``, ``fit`` and ``held_out`` (each: press ``index``,
        ``real`` and ``sim`` ContactRate lists, ``mean_abs_error``, ``mean_error`` (sim - real)
        and ``correlation``).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    presses = np.arange(0, len(real_gelsight().frames), cfg.press_stride)
    if len(presses) < 4:
        raise ValueError(f"need at least 4 presses to split in halves, got {len(presses)}")
    order = rng.permutation(presses)
    halves = {
        "fit": np.sort(order[: len(order) // 2]),
        "held_out": np.sort(order[len(order) // 2 :]),
    }
    base = gelsight or GelSightConfig()
    gain = fit_response_gain(cfg, base, indices=halves["fit"].tolist())
    sensor = replace(base, response_gain=gain)
    return HeldOutGain(
        gain=gain,
        halves={
            name: GainHalf.of(compare_presses(cfg, sensor, indices=idx.tolist()))
            for name, idx in halves.items()
        },
    ).to_json()


def rate_vs_penetration(
    kind: str,
    penetration: NDArray[np.float64],
    seeds: Sequence[int],
    env_cfg: EnvConfig | None = None,
) -> NDArray[np.float64]:
    """ContactRate of the environment's first frame against the reset penetration.

    The arm stands in its nominal pose; the surface is placed so that its deepest indentation is
    each value of ``penetration`` (mm).

    Returns:
        Shape (len(seeds), len(penetration)).
    """
    env = SurfaceFollowEnv(env_cfg or EnvConfig())
    arm = env.cfg.arm
    out = np.empty((len(seeds), len(penetration)))
    for i, seed in enumerate(seeds):
        for j, p in enumerate(penetration):
            options = {
                "surface": kind,
                "penetration": float(p),
                "joints": (arm.q3_nominal, arm.q4_nominal),
            }
            _, info = env.reset(seed=int(seed), options=options)
            out[i, j] = info["contact_rate"]
    return out


@dataclass(frozen=True)
class SurfaceContact:
    """A simulated contact with a surface of the robot's task, found at a target ContactRate.

    Attributes:
        kind: The surface (:data:`sfdqn.sim.surface.SURFACE_KINDS`).
        penetration: The reset penetration that gives it, mm.
        contact_rate: Its ContactRate (Eq. 1), within the search's tolerance of the target.
        frame: (480, 640, 3) BGR frame of the contact.
    """

    kind: str
    penetration: float
    contact_rate: float
    frame: NDArray[np.uint8]


def surface_contact_at(
    target: float,
    kind: str = "plank",
    seed: int = 0,
    env_cfg: EnvConfig | None = None,
    *,
    tolerance: float = 0.5,
    max_penetration: float = 1.2,
) -> SurfaceContact:
    """The contact of surface ``kind`` whose ContactRate is ``target``.

    The first frame after a reset in the nominal pose, its penetration found by bisection
    (ContactRate rises with it). So a real ball press can be set beside what the robot's sensor
    sees on its own task at the same ContactRate: the same number from another shape of contact.

    Raises:
        ValueError: ``target`` is not positive, or no penetration up to ``max_penetration``
            reaches it (the message gives the largest ContactRate reached).
    """
    if not np.isfinite(target) or target <= 0:
        raise ValueError(f"target must be a positive ContactRate, got {target!r}")
    cfg = replace(env_cfg or EnvConfig(), return_frame=True)
    env = SurfaceFollowEnv(cfg)
    arm = env.cfg.arm

    def at(p: float) -> tuple[float, NDArray[np.uint8]]:
        options = {"surface": kind, "penetration": p, "joints": (arm.q3_nominal, arm.q4_nominal)}
        _, info = env.reset(seed=int(seed), options=options)
        return float(info["contact_rate"]), info["frame"]

    top, frame = at(max_penetration)
    if top < target:
        raise ValueError(
            f"the {kind} surface reaches ContactRate {top:.1f} at {max_penetration} mm, "
            f"below the target {target:.1f}"
        )
    low, high = 0.0, max_penetration
    rate = top
    for _ in range(40):
        mid = 0.5 * (low + high)
        rate, frame = at(mid)
        if abs(rate - target) <= tolerance:
            return SurfaceContact(kind, mid, rate, frame)
        low, high = (mid, high) if rate < target else (low, mid)
    return SurfaceContact(kind, 0.5 * (low + high), rate, frame)
