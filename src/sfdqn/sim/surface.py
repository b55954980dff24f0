"""Surfaces for the sensor to follow (Sec. V-C). Chapter 3.

A surface is a seeded height field ``z = height(x, y, t)`` in millimetres, with ``x`` along the
mobile base's direction of travel, ``y`` across it (the gel's rows) and ``t`` the control step.
The kinds mirror the paper's tests and a few harder ones:

=========  ================================================================================
flat       ``z = 0`` (plus the board's grain-like finish, as every kind but the finger)
tilted     a plane rising by ``tan(slope)`` per mm of travel
sine       a sinusoidal undulation along the travel direction
plank      a wood-like plank: slow warp along x plus grain grooves running along the plank
           (Sec. V-C: the real test followed "a real wood surface")
step       a rounded step up or down ahead of the start
finger     a rounded pad (a fingertip) moving up and down in time under a still base (Sec. V-C:
           "touching the sensor with finger while moving the finger up and down")
=========  ================================================================================

Every random parameter is drawn from a range in :class:`SurfaceConfig` with the episode's ``rng``.
The vertical placement ``offset`` is set by the environment so that the episode starts in
contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.config import check_range_pair, check_reals

__all__ = ["SURFACE_KINDS", "Surface", "SurfaceConfig", "SurfaceKind", "sample_surface"]

SurfaceKind = Literal["flat", "tilted", "sine", "plank", "step", "finger"]
SURFACE_KINDS: tuple[str, ...] = get_args(SurfaceKind)


@dataclass(frozen=True)
class SurfaceConfig:
    """Ranges of the random surface parameters. Chapter 3.

    All are assumptions, chosen so that the arm can follow the surface at the default step size.

    Attributes:
        slope_max: Largest slope of a tilted surface, rad. Assumption: 0.05 (about 3 deg).
        sine_amplitude: Range of the sine's amplitude, mm. Assumption: (0.2, 1.0).
        sine_wavelength: Range of the sine's wavelength, mm. Assumption: (40, 100): the
            steepest sine (slope 0.16) asks for 0.03 mm of height per 0.2 mm step of travel,
            just within one joint-3 step.
        plank_warp_amplitude: Range of the plank's slow warp amplitude, mm. Assumption:
            (0.1, 0.6).
        plank_warp_wavelength: Range of the warp's wavelength, mm. Assumption: (60, 150).
        grain_depth: Range of the depth of the plank's grain grooves, mm. Assumption:
            (0.12, 0.2), rough-sawn pine.
        grain_spacing: Range of the distance between grain lines, mm. Assumption: (1.5, 3.0).
        grain_wobble: Range of the sideways wobble of the grain lines, mm. Assumption:
            (0.5, 2.0).
        grain_wobble_wavelength: Wavelength of that wobble along the plank, mm. Assumption: 25.
        step_distance: Range of the distance from the start to the step, mm. Assumption: (5, 20).
        step_height: Range of the step's height (sign drawn at random), mm. Assumption:
            (0.2, 0.6).
        step_width: Width over which the step's edge is rounded, mm. Assumption: 2.0.
        finger_radius: Range of the fingertip's radius of curvature, mm. Assumption: (8, 12).
        finger_amplitude: Range of the finger's up-down amplitude, mm. Assumption: (0.1, 0.4).
        finger_period: Range of the finger's period, control steps. Assumption: (20, 60).
        finish_depth: Range of the depth of the grain-like finish of the board every surface but
            the finger is cut from, mm. Assumption: (0.06, 0.12). The grayscale image barely
            changes where the gel's normals tilt by less than ~0.3 rad (the calibrated RGB
            response is colour-opponent, chapter 3), so a smooth plate pressed into the domed gel
            stays below the threshold of 10 until the whole gel touches; the paper's surface was
            wood, whose grain imprints steep groove walls.
        finish_spacing: Range of the distance between the finish's grooves, mm. Assumption:
            (1.5, 2.5).
        roughness: Range of the amplitude of an optional smooth egg-crate finish, mm. Default
            (0, 0): such a finish does not register in the gray image (chapter 3).
        roughness_wavelength: Range of that finish's wavelengths, mm. Assumption: (0.6, 1.5).
    """

    slope_max: float = 0.05
    sine_amplitude: tuple[float, float] = (0.2, 1.0)
    sine_wavelength: tuple[float, float] = (40.0, 100.0)
    plank_warp_amplitude: tuple[float, float] = (0.1, 0.6)
    plank_warp_wavelength: tuple[float, float] = (60.0, 150.0)
    grain_depth: tuple[float, float] = (0.12, 0.2)
    grain_spacing: tuple[float, float] = (1.5, 3.0)
    grain_wobble: tuple[float, float] = (0.5, 2.0)
    grain_wobble_wavelength: float = 25.0
    step_distance: tuple[float, float] = (5.0, 20.0)
    step_height: tuple[float, float] = (0.2, 0.6)
    step_width: float = 2.0
    finger_radius: tuple[float, float] = (8.0, 12.0)
    finger_amplitude: tuple[float, float] = (0.1, 0.4)
    finger_period: tuple[float, float] = (20.0, 60.0)
    finish_depth: tuple[float, float] = (0.06, 0.12)
    finish_spacing: tuple[float, float] = (1.5, 2.5)
    roughness: tuple[float, float] = (0.0, 0.0)
    roughness_wavelength: tuple[float, float] = (0.6, 1.5)

    def __post_init__(self) -> None:
        # lengths that divide (wavelengths, spacings, radii, widths, periods) must be positive
        positive = {
            "sine_wavelength",
            "plank_warp_wavelength",
            "grain_spacing",
            "grain_wobble_wavelength",
            "step_width",
            "finger_radius",
            "finger_period",
            "finish_spacing",
            "roughness_wavelength",
        }
        check_reals(self, "slope_max", low=0.0, high=math.pi / 2, high_open=True)
        for name in ("grain_wobble_wavelength", "step_width"):
            check_reals(self, name, low=0.0, low_open=True)
        for f in fields(self):
            if isinstance(f.default, tuple):
                check_range_pair(self, f.name, low=0.0, low_open=f.name in positive)


@dataclass(frozen=True)
class Surface:
    """A surface's height field (all lengths in mm, world frame, ``t`` in control steps).

    Build one with :func:`sample_surface`; unused parameters of other kinds stay 0.

    Attributes:
        kind: One of :data:`SURFACE_KINDS`.
        offset: Height of the surface's reference level, mm.
        origin: Travel position where the surface's features are anchored (step, finger), mm.
        slope: Slope of a tilted surface, rad.
        amplitude: Sine amplitude, plank warp amplitude, finger up-down amplitude, or step
            height (signed), mm.
        wavelength: Sine or warp wavelength, mm; finger period in steps; step edge width, mm.
        phase: Phase of sine/warp/finger, rad.
        radius: Fingertip radius, mm.
        grain_depth: Depth of the plank's grain, mm.
        grain_spacing: Distance between grain lines, mm.
        grain_wobble: Sideways wobble of the grain lines, mm.
        grain_wobble_wavelength: Wavelength of the wobble, mm.
        grain_phase: Phase of the grain, rad.
        roughness: Amplitude of the fine finish, mm: ``roughness * (cos(x-wave 1) cos(y-wave 1)
            + cos(x-wave 2) cos(y-wave 2)) / 2``.
        roughness_wavelengths: Wavelengths ``(x1, y1, x2, y2)`` of the finish, mm.
        roughness_phases: Phases ``(x1, y1, x2, y2)`` of the finish, rad.
    """

    kind: SurfaceKind
    offset: float = 0.0
    origin: float = 0.0
    slope: float = 0.0
    amplitude: float = 0.0
    wavelength: float = 1.0
    phase: float = 0.0
    radius: float = 1.0
    grain_depth: float = 0.0
    grain_spacing: float = 1.0
    grain_wobble: float = 0.0
    grain_wobble_wavelength: float = 1.0
    grain_phase: float = 0.0
    roughness: float = 0.0
    roughness_wavelengths: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    roughness_phases: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in SURFACE_KINDS:
            raise ValueError(f"unknown surface {self.kind!r}: choose one of {SURFACE_KINDS}")
        for name, value in self.__dict__.items():
            values = value if isinstance(value, tuple) else (value,)
            if name != "kind" and not all(math.isfinite(v) for v in values):
                raise ValueError(f"Surface.{name} must be finite, got {value}")
        if len(self.roughness_wavelengths) != 4 or len(self.roughness_phases) != 4:
            raise ValueError("Surface.roughness_wavelengths and roughness_phases need 4 values")
        if self.roughness < 0 or any(w <= 0 for w in self.roughness_wavelengths):
            raise ValueError("Surface.roughness must be >= 0 and its wavelengths positive")
        for name in ("wavelength", "radius", "grain_spacing", "grain_wobble_wavelength"):
            if getattr(self, name) <= 0:
                raise ValueError(f"Surface.{name} must be positive, got {getattr(self, name)}")

    def with_offset(self, offset: float) -> Surface:
        """The same surface moved vertically so that its reference level is ``offset`` mm."""
        return replace(self, offset=float(offset))

    @property
    def texture_amplitude(self) -> float:
        """Largest height the texture adds above :meth:`profile`, mm.

        It bounds the contact search; the grain only cuts grooves.
        """
        return self.roughness

    def profile(self, x: ArrayLike, t: float = 0.0) -> NDArray[np.float64]:
        """Height along the travel direction without the texture, mm, shape of ``x``."""
        x = np.asarray(x, dtype=np.float64)
        rel = x - self.origin
        if self.kind == "flat":
            z = np.zeros_like(x)
        elif self.kind == "tilted":
            z = rel * math.tan(self.slope)
        elif self.kind in ("sine", "plank"):
            z = self.amplitude * np.sin(2 * math.pi * rel / self.wavelength + self.phase)
        elif self.kind == "step":
            z = self.amplitude * 0.5 * (1.0 + np.tanh(rel / (0.5 * self.wavelength)))
        else:  # finger: a spherical pad moving up and down
            lift = self.amplitude * math.sin(2 * math.pi * t / self.wavelength + self.phase)
            r2 = np.minimum(rel**2, self.radius**2)
            z = lift - (self.radius - np.sqrt(self.radius**2 - r2))
        return self.offset + z

    def height(self, x: ArrayLike, y: ArrayLike, t: float = 0.0) -> NDArray[np.float64]:
        """Height ``z(x, y, t)``, mm, broadcasting ``x`` (along travel) against ``y`` (across)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.kind == "finger":
            rel = x - self.origin
            r2 = np.minimum(rel**2 + y**2, self.radius**2)
            lift = self.amplitude * math.sin(2 * math.pi * t / self.wavelength + self.phase)
            z = self.offset + lift - (self.radius - np.sqrt(self.radius**2 - r2))
        else:
            z = self.profile(x, t)
        if self.roughness > 0:
            two_pi = 2 * math.pi
            lx1, ly1, lx2, ly2 = self.roughness_wavelengths
            px1, py1, px2, py2 = self.roughness_phases
            finish = np.cos(two_pi * x / lx1 + px1) * np.cos(two_pi * y / ly1 + py1)
            finish = finish + np.cos(two_pi * x / lx2 + px2) * np.cos(two_pi * y / ly2 + py2)
            z = z + (0.5 * self.roughness) * finish
        if self.grain_depth > 0:
            wobble = self.grain_wobble * np.sin(2 * math.pi * x / self.grain_wobble_wavelength)
            across = 2 * math.pi * y / self.grain_spacing + self.grain_phase
            along = 2 * math.pi * wobble / self.grain_spacing
            # cos(across + along), with the trigonometry on the 1-D factors only
            cos_arg = np.cos(across) * np.cos(along) - np.sin(across) * np.sin(along)
            # grooves: the surface dips by up to grain_depth between the grain lines
            z = z - (0.5 * self.grain_depth) * (1.0 - cos_arg) ** 2
        shape = np.broadcast_shapes(x.shape, y.shape)
        return z if z.shape == shape else np.broadcast_to(z, shape).astype(np.float64)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def sample_surface(
    kind: str, rng: np.random.Generator, cfg: SurfaceConfig, origin: float = 0.0
) -> Surface:
    """Draw a surface of ``kind`` with parameters from the ranges of ``cfg``.

    Args:
        kind: One of :data:`SURFACE_KINDS`.
        rng: The episode's random generator.
        cfg: Parameter ranges.
        origin: Travel position of the sensor at the start, mm; steps and the finger are placed
            relative to it.

    Returns:
        The surface, with ``offset`` 0 (the environment places it).

    Raises:
        ValueError: For an unknown kind.
        TypeError: If ``rng`` is not a ``numpy.random.Generator``.
    """
    if not isinstance(kind, str) or kind not in SURFACE_KINDS:
        raise ValueError(f"unknown surface {kind!r}: choose one of {SURFACE_KINDS}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    two_pi = 2 * math.pi
    finish = {
        "roughness": _uniform(rng, cfg.roughness),
        "roughness_wavelengths": tuple(
            float(w) for w in rng.uniform(*cfg.roughness_wavelength, size=4)
        ),
        "roughness_phases": tuple(float(p) for p in rng.uniform(0, two_pi, size=4)),
        "grain_depth": _uniform(rng, cfg.finish_depth),
        "grain_spacing": _uniform(rng, cfg.finish_spacing),
        "grain_wobble": _uniform(rng, cfg.grain_wobble),
        "grain_wobble_wavelength": cfg.grain_wobble_wavelength,
        "grain_phase": float(rng.uniform(0, two_pi)),
    }
    if kind == "flat":
        return Surface("flat", origin=origin, **finish)
    if kind == "tilted":
        return Surface(
            "tilted", origin=origin, slope=float(rng.uniform(-1, 1)) * cfg.slope_max, **finish
        )
    if kind == "sine":
        return Surface(
            "sine",
            origin=origin,
            amplitude=_uniform(rng, cfg.sine_amplitude),
            wavelength=_uniform(rng, cfg.sine_wavelength),
            phase=float(rng.uniform(0, two_pi)),
            **finish,
        )
    if kind == "plank":
        return Surface(
            "plank",
            origin=origin,
            amplitude=_uniform(rng, cfg.plank_warp_amplitude),
            wavelength=_uniform(rng, cfg.plank_warp_wavelength),
            phase=float(rng.uniform(0, two_pi)),
            **{
                **finish,
                "grain_depth": _uniform(rng, cfg.grain_depth),
                "grain_spacing": _uniform(rng, cfg.grain_spacing),
            },
        )
    if kind == "step":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return Surface(
            "step",
            origin=origin + _uniform(rng, cfg.step_distance),
            amplitude=sign * _uniform(rng, cfg.step_height),
            wavelength=cfg.step_width,
            **finish,
        )
    return Surface(
        "finger",
        origin=origin,
        amplitude=_uniform(rng, cfg.finger_amplitude),
        wavelength=_uniform(rng, cfg.finger_period),
        phase=float(rng.uniform(0, two_pi)),
        radius=_uniform(rng, cfg.finger_radius),
        roughness=finish["roughness"],
        roughness_wavelengths=finish["roughness_wavelengths"],
        roughness_phases=finish["roughness_phases"],
    )
