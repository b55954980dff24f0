"""Real GelSight data shipped by the ``taxim`` package (MIT licence). Chapters 1 and 3.

``taxim`` ships, under ``taxim/calib/gelsight/``, a real no-contact frame and 48 real frames of a
ball pressed into a GelSight gel, with the contact centre and radius of each press, and the
optical calibration of the same sensor. These files are read in place through
``importlib.resources``; nothing is copied into this repository. Every file is read with
``allow_pickle=False``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["RealGelSight", "TaximCalibration", "real_gelsight", "taxim_calibration"]

Sensor = Literal["gelsight", "gelsight_mini"]


@dataclass(frozen=True)
class RealGelSight:
    """Real frames of one GelSight sensor.

    Attributes:
        background: The no-contact frame ``f0``, shape (480, 640, 3), BGR uint8.
        frames: Ball-press frames, shape (n, 480, 640, 3), BGR uint8.
        touch_center: Contact centre of each press, shape (n, 2), (x, y) = (column, row), px.
        touch_radius: Contact radius of each press, shape (n,), px.
        mm_per_pixel: Size of one frame pixel on the gel, mm.
    """

    background: NDArray[np.uint8]
    frames: NDArray[np.uint8]
    touch_center: NDArray[np.float64]
    touch_radius: NDArray[np.int64]
    mm_per_pixel: float


@dataclass(frozen=True)
class TaximCalibration:
    """The optical calibration of a GelSight sensor, as measured by the Taxim authors.

    Attributes:
        grad_r: Per-bin quadratic polynomial coefficients for the red channel, shape
            (bins, bins, 6), indexed by surface-normal bins (magnitude, direction).
        grad_g: Same for green.
        grad_b: Same for blue.
        gelmap: Height map of the undeformed gel surface, shape (480, 640).
        background: The no-contact frame, shape (480, 640, 3), BGR uint8.
        params: The sensor's ``params.json`` (``sensor.pixmm``, ``sensor.num_bins``, ...).
    """

    grad_r: NDArray[np.float64]
    grad_g: NDArray[np.float64]
    grad_b: NDArray[np.float64]
    gelmap: NDArray[np.float64]
    background: NDArray[np.uint8]
    params: dict


def _calib_dir(sensor: Sensor):
    if sensor not in ("gelsight", "gelsight_mini"):
        raise ValueError(f"unknown sensor {sensor!r}: choose 'gelsight' or 'gelsight_mini'")
    try:
        return resources.files("taxim") / "calib" / sensor
    except ModuleNotFoundError as err:  # pragma: no cover - taxim is a hard dependency
        msg = "the real GelSight data needs the 'taxim' package: pip install taxim"
        raise ModuleNotFoundError(msg) from err


def _load_npz(path) -> dict[str, NDArray]:
    with resources.as_file(path) as p, np.load(p, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files if k != "names"}


def _params(sensor: Sensor) -> dict:
    return json.loads((_calib_dir(sensor) / "params.json").read_text())


def real_gelsight(sensor: Sensor = "gelsight") -> RealGelSight:
    """Load the real no-contact frame and ball-press frames shipped by ``taxim``.

    Args:
        sensor: ``"gelsight"`` (the 640x480 GelSight the paper's sensor resembles) or
            ``"gelsight_mini"``.

    Returns:
        The frames, contact centres and radii.
    """
    d = _load_npz(_calib_dir(sensor) / "dataPack.npz")
    frames = d["imgs"]
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"unexpected frames in dataPack.npz: {frames.shape} {frames.dtype}")
    return RealGelSight(
        background=d["f0"],
        frames=frames,
        touch_center=d["touch_center"].astype(np.float64),
        touch_radius=d["touch_radius"].astype(np.int64),
        mm_per_pixel=float(_params(sensor)["sensor"]["pixmm"]),
    )


def taxim_calibration(sensor: Sensor = "gelsight") -> TaximCalibration:
    """Load the optical calibration (polynomial table, gel map, background) shipped by ``taxim``."""
    root = _calib_dir(sensor)
    poly = _load_npz(root / "polycalib.npz")
    with resources.as_file(root / "gelmap.npy") as p:
        gelmap = np.load(p, allow_pickle=False)
    return TaximCalibration(
        grad_r=poly["grad_r"],
        grad_g=poly["grad_g"],
        grad_b=poly["grad_b"],
        gelmap=np.asarray(gelmap, dtype=np.float64),
        background=_load_npz(root / "dataPack.npz")["f0"],
        params=_params(sensor),
    )
