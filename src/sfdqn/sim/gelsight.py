"""The simulated GelSight sensor: gel contact, elastic spread, optics, camera noise. Chapter 3.

The sensor of Sec. IV-A is a GelSight: a camera looks through a clear elastomer whose outer face
carries a reflective membrane lit from the sides :cite:p:`johnson2009gelsight`. This module turns
"the gel pressed against a surface" into the 640x480 BGR frame the pipeline of Sec. III-A starts
from, in four stages:

1. **Indentation.** The undeformed gel is the real sensor's domed gel surface (``gelmap`` of the
   calibration shipped by ``taxim``, about 1.4 mm higher in the centre than in the corners). The
   surface under the gel, seen along the gel's normal, intrudes into it by ``p(u, v) >= 0``, mm.
   Everything runs on a coarse grid of ``cell_px`` x ``cell_px`` frame pixels.
2. **Elastic spread.** As in Taxim :cite:p:`si2022taxim`, the gel's displacement ``w`` is the
   indentation smoothed by a pyramid of Gaussian filters, with the contact core (``p`` above
   ``core_fraction`` of its maximum) re-imposed after each level.
3. **Optics.** The deformed gel's surface normals index Taxim's per-pixel polynomial table
   (normal magnitude and direction bins; 6 coefficients of a quadratic in the pixel position per
   colour channel). The frame is the real no-contact frame plus the *change* of this response
   relative to the undeformed gel, so that a frame without contact is the real background.
4. **Camera.** Per episode: a gain and offset per channel; per frame: white pixel noise and a
   smooth illumination flicker at the scale of the 64x48 image. Frames come from a small bank of
   noisy no-contact frames drawn at reset, so a frame costs a copy plus a redraw of the contact
   region: render cost grows with the contact area, not the frame area.

:func:`fast_image` gives the 64x48 image (and so the ContactRate) from the same contact without
the 640x480 frame, by applying the exact linear map "bilinear upsampling, then 10x10 area
average" to the coarse response; it differs from the full pipeline only by rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from sfdqn.config import ContactConfig, check_ints, check_range_pair, check_reals, check_tuple
from sfdqn.contact import Background, preprocess
from sfdqn.real_data import taxim_calibration
from sfdqn.sim.surface import Surface
from sfdqn.sim.youbot import MM_PER_M, SensorPose

__all__ = [
    "Contact",
    "EpisodeCamera",
    "GelSightConfig",
    "Optics",
    "ball_indentation",
    "check_frame_shape",
    "contact_from_indentation",
    "contacts_from_indentation",
    "draw_camera",
    "fast_image",
    "fast_images",
    "indentation",
    "load_optics",
    "render_frame",
    "surface_contact",
    "surface_contacts",
]

_GRAY_BGR: tuple[float, float, float] = (0.114, 0.587, 0.299)
"""OpenCV's BGR-to-gray weights (the pipeline's :func:`sfdqn.contact.to_grayscale`)."""


@dataclass(frozen=True)
class GelSightConfig:
    """The simulated GelSight sensor. Chapter 3.

    Attributes:
        mm_per_pixel: Size of a frame pixel on the gel, mm. ``taxim`` params.json: 0.0295, so
            the 640x480 frame spans 18.9 x 14.2 mm.
        cell_px: Side of a cell of the coarse contact grid, frame pixels. Assumption: 10
            (0.295 mm, one pixel of the 64x48 image): the gel's elastic spread is 3x wider; 5
            gives the same ContactRate and sim-vs-real error on the real presses at 4x the cost
            (chapter 3). Must divide the 10 frame pixels of an image pixel.
        spread_sigmas: Gaussian pyramid of the elastic spread, mm. From ``taxim`` params.json
            (``deform_pyramid_sigma_rel`` x 640 px x 0.0295 mm/px), without the levels finer
            than half a coarse cell (0.103 mm and below): 0.900, 0.457, 0.236.
        core_fraction: Indentation share that marks the contact core re-imposed after each
            spread level. ``taxim`` params.json ``contact_scale``: 0.4.
        redraw_epsilon: Smallest change of response, grey levels, that the frame redraws.
            Assumption: 0.5 (smaller changes round away).
        slope_epsilon: Smallest change of gel slope the optics evaluates, rad. Assumption: 0.01,
            below the 0.0127 rad width of a magnitude bin: a smaller change moves the normal by
            at most one bin, about one grey level.
        response_gain: Factor on the polynomial response change. Fitted (chapter 3,
            :func:`sfdqn.experiments.realism.fit_response_gain`: 1.566) so that simulated ball
            presses of the same contact radius give the mean ContactRate of the 48 real presses
            (33.7); with gain 1 they give 16.2. The real frames show a dark rim and shadows
            around the contact that the normal-based model lacks.
        young_modulus: Young's modulus of the elastomer, MPa. Assumption: 0.2, a soft silicone
            as in GelSight sensors (Johnson and Adelson, 2009).
        gel_thickness: Thickness of the elastomer, mm. Assumption: 3.0.
        unsafe_penetration: Indentation beyond which the contact damages the membrane, mm.
            Assumption: 1.5, half the gel's thickness (the paper fears damage to the membrane,
            Sec. III-C, without a number).
        gain_sigma: Std of the per-episode camera gain per channel (relative). Assumption: 0.02.
        offset_sigma: Std of the per-episode camera offset per channel, grey levels.
            Assumption: 2.0.
        white_sigma: Std of the per-frame white pixel noise, grey levels. Assumption: 2.0.
        flicker_sigma: Std of the per-frame smooth illumination noise (one value per pixel of
            the 64x48 image, interpolated), grey levels. Assumption: 1.5: the difference of two
            frames then stays below the threshold of 10 (ContactRate ~0 without contact) but
            often crosses 5 (see chapter 3).
        noise_bank_size: Noisy no-contact frames drawn per episode; each step uses one of them.
            Assumption: 4 (a cost/realism trade: frame noise repeats with period 4 at random).
        white_noise_seed: Seed of the fixed bank of white noise the episodes take random slices
            of. Assumption: 0 (a property of the simulated camera, like its fixed pattern).
        background_shift_px: Largest shift, frame pixels, of the real no-contact frame that an
            episode's camera is drawn from: a uniform integer in ``[-s, s]`` along each axis,
            edges mirrored. Assumption: 0, the single real background of ``taxim`` (the paper
            has one sensor).
            Models another mounting of the gel and the camera (Sec. V-D relocates the
            membrane); the episode still stores its own no-contact image at reset, so
            ContactRate stays right. :meth:`randomized`: 20 px (0.6 mm), half the relocation
            chapter 8 shows to spoil a stale background.
        lighting_gradient: Largest amplitude, grey levels, of a linear illumination ramp across
            the frame, per episode: amplitude uniform in ``[0, g]``, direction uniform.
            Assumption: 0, none (one sensor's lighting). Models LEDs of another brightness
            balance; the taxim data have one sensor, so the range is an assumption too.
            :meth:`randomized`: 10 grey levels, the threshold of Eq. 1 across the whole frame.
        noise_scale_range: Range of a per-episode factor on ``white_sigma`` and
            ``flicker_sigma`` (uniform). Assumption: ``(1, 1)``, the noise as fitted. Chapter
            3 measures the real presses' 64x48 image noise away from the contact (std 1.2 to
            2.7 grey levels, median 2.3) against the simulated no-contact noise (about 1.35 at
            factor 1); :meth:`randomized`: ``(1.0, 2.0)``, which spans the real range.
    """

    mm_per_pixel: float = 0.0295
    cell_px: int = 10
    spread_sigmas: tuple[float, ...] = (0.900, 0.457, 0.236)
    core_fraction: float = 0.4
    redraw_epsilon: float = 0.5
    slope_epsilon: float = 0.01
    response_gain: float = 1.57
    young_modulus: float = 0.2
    gel_thickness: float = 3.0
    unsafe_penetration: float = 1.5
    gain_sigma: float = 0.02
    offset_sigma: float = 2.0
    white_sigma: float = 2.0
    flicker_sigma: float = 1.5
    noise_bank_size: int = 4
    white_noise_seed: int = 0
    background_shift_px: int = 0
    lighting_gradient: float = 0.0
    noise_scale_range: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        positive = ("mm_per_pixel", "young_modulus", "gel_thickness", "unsafe_penetration")
        check_reals(self, *positive, "response_gain", low=0.0, low_open=True)
        sigmas = ("gain_sigma", "offset_sigma", "white_sigma", "flicker_sigma")
        check_reals(self, *sigmas, "redraw_epsilon", "slope_epsilon", low=0.0)
        check_tuple(self, "spread_sigmas", "real", min_length=1, low=0.0, low_open=True)
        check_reals(self, "core_fraction", low=0.0, high=1.0, low_open=True, high_open=True)
        check_ints(self, "cell_px", "noise_bank_size", low=1)
        check_ints(self, "white_noise_seed", low=0)
        check_ints(self, "background_shift_px", low=0, high=100)  # a sixth of the frame's height
        check_reals(self, "lighting_gradient", low=0.0, high=255.0)
        check_range_pair(self, "noise_scale_range", low=0.0, low_open=True)
        if self.unsafe_penetration > self.gel_thickness:
            raise ValueError(
                f"GelSightConfig.unsafe_penetration must not exceed gel_thickness (an "
                f"indentation deeper than the gel), got {self.unsafe_penetration} > "
                f"{self.gel_thickness}"
            )

    @classmethod
    def randomized(cls, **overrides: Any) -> GelSightConfig:
        """The sensor with every randomisation on, at the ranges given above.

        A variant, not the paper's (which has one sensor).

        Also doubles the per-episode gain and offset spread (``gain_sigma`` 0.04,
        ``offset_sigma`` 4 grey levels): another sensor's camera is less alike than one
        camera's episodes.
        """
        values: dict[str, Any] = {
            "background_shift_px": 20,
            "lighting_gradient": 10.0,
            "noise_scale_range": (1.0, 2.0),
            "gain_sigma": 0.04,
            "offset_sigma": 4.0,
        }
        return cls(**{**values, **overrides})

    @property
    def randomizes(self) -> bool:
        """Whether any of the three randomisations above is on."""
        return (
            self.background_shift_px > 0
            or self.lighting_gradient > 0
            or self.noise_scale_range != (1.0, 1.0)
        )

    @property
    def cell_mm(self) -> float:
        """Side of a coarse cell, mm."""
        return self.cell_px * self.mm_per_pixel

    @property
    def stiffness(self) -> float:
        """Contact pressure per mm of indentation (a Winkler foundation E / h), N/mm^3."""
        return self.young_modulus / self.gel_thickness


@dataclass(frozen=True, eq=False)
class Optics:
    """Precomputed arrays of the sensor model (read-only; shared between environments).

    Attributes:
        cfg: The sensor configuration.
        contact_cfg: Frame and image geometry.
        background: The real no-contact frame, shape (480, 640, 3), float32 BGR.
        poly: Polynomial table, shape (bins * bins, 3, 6), float32, channels in BGR order,
            row ``mag_bin * bins + dir_bin``.
        features: ``[x^2, y^2, xy, x, y, 1]`` at each cell centre, shape (rows * cols, 6).
        row_table: The polynomial regrouped per coarse row ``r`` (pixel row ``y_r``), shape
            (rows * bins * bins, 9): ``C = c0``, ``B = c3 + c2 y``, ``A = c1 y^2 + c4 y + c5``,
            three BGR values each, so that a cell at pixel column ``x`` responds
            ``A + x (B + x C)``: 9 numbers per cell instead of 18, exactly the same values, in
            one contiguous row (one gather per cell).
        column_x: Pixel column ``x`` of each cell, shape (rows * cols,).
        gel: Undeformed gel surface, mm, <= 0 with its apex at 0 (outward positive), shape
            (rows, cols) of the coarse grid.
        gel_col_max: Highest gel point in each coarse column, mm, shape (cols,).
        rest_slope: Slopes of the undeformed gel along rows and columns, shape (2, rows, cols).
        rest_index: Normal bin of each cell of the undeformed gel, shape (rows, cols).
        rest_response: Polynomial response of the undeformed gel, shape (rows * cols, 3).
        u: Gel coordinate of each coarse column (along travel), mm, shape (cols,).
        v: Gel coordinate of each coarse row (across), mm, shape (rows,).
        num_bins: Number of normal bins of the table.
    """

    cfg: GelSightConfig
    contact_cfg: ContactConfig
    background: NDArray[np.float32]
    poly: NDArray[np.float32]
    features: NDArray[np.float32]
    row_table: NDArray[np.float32]
    column_x: NDArray[np.float32]
    gel: NDArray[np.float32]
    gel_col_max: NDArray[np.float64]
    rest_slope: NDArray[np.float32]
    rest_index: NDArray[np.intp]
    rest_response: NDArray[np.float32]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    num_bins: int

    @property
    def ratio(self) -> int:
        """Coarse cells per pixel of the 64x48 image along each axis."""
        return self.contact_cfg.frame_width // self.contact_cfg.image_width // self.cfg.cell_px

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(rows, cols) of the coarse grid."""
        return self.gel.shape

    def response_change(
        self, slope_rows: NDArray, slope_cols: NDArray, moved: NDArray[np.bool_] | None = None
    ) -> NDArray[np.float32]:
        """Change of the polynomial response (grey levels, BGR) of gel slopes on the grid.

        Taxim's lookup: magnitude bin ``floor(atan(|grad|) / (pi/2 / (bins-1)))``, direction
        bin ``floor((atan2(d/drow, d/dcol) + pi) / (2 pi / (bins-1)))``, then the quadratic in
        the pixel position with that bin's coefficients, per channel. Cells whose bin did not
        change, or that did not move, change by exactly 0.

        Args:
            slope_rows: Slopes along rows, shape (..., rows, cols).
            slope_cols: Slopes along columns, same shape.
            moved: Cells to evaluate (default all); the others keep their rest response.

        Returns:
            Shape ``slope_rows.shape + (3,)``, float32.
        """
        rows, cols = self.grid_shape
        n_bins = self.num_bins * self.num_bins
        index = _bin_index(slope_rows, slope_cols, self.num_bins)  # (..., rows, cols)
        keep = index == self.rest_index
        if moved is not None:
            keep |= ~moved
        # row r of the table block holds the polynomial regrouped for pixel row y_r
        row_offset = (np.arange(rows, dtype=np.intp) * n_bins)[:, None]
        flat = index + row_offset
        x = self.column_x.reshape(rows, cols)
        # one gather of 9 numbers per cell, then the coefficients as planes (contiguous loops)
        table = np.moveaxis(np.take(self.row_table, flat, axis=0), -1, 0).copy()
        new = table[0:3] * x  # C x
        new += table[3:6]  # + B
        new *= x
        new += table[6:9]  # + A
        new = np.moveaxis(new, 0, -1)  # (..., rows, cols, 3)
        new -= self.rest_response.reshape(rows, cols, 3)
        new *= ~keep[..., None]
        return new


def _bin_index(slope_rows: NDArray, slope_cols: NDArray, num_bins: int) -> NDArray[np.intp]:
    """Flat index ``mag_bin * num_bins + dir_bin`` of Taxim's normal bins."""
    mag = np.arctan(np.sqrt(slope_rows * slope_rows + slope_cols * slope_cols))
    direction = np.arctan2(slope_rows, slope_cols)
    last = num_bins - 1
    i_mag = np.minimum((mag * (last / (0.5 * math.pi))).astype(np.intp), last)
    i_dir = np.minimum(((direction + math.pi) * (last / (2 * math.pi))).astype(np.intp), last)
    return i_mag * num_bins + i_dir


def _response(poly_flat: NDArray, features: NDArray, index: NDArray) -> NDArray[np.float32]:
    """Response (n, 3) of cells with bin ``index`` (n,) and position features (n, 6)."""
    coef = np.take(poly_flat, index, axis=0)  # (n, 3, 6)
    return np.einsum("nck,nk->nc", coef, features).astype(np.float32)


@lru_cache(maxsize=4)
def check_frame_shape(contact_cfg: ContactConfig) -> None:
    """A ValueError naming the fields unless ``contact_cfg``'s frame is taxim's (what renders)."""
    shape = taxim_calibration().background.shape
    if tuple(shape) != tuple(contact_cfg.frame_shape):
        raise ValueError(
            f"ContactConfig.frame_height x frame_width = {contact_cfg.frame_height} x "
            f"{contact_cfg.frame_width} (--env.contact.frame-height / --env.contact.frame-width), "
            f"but the simulated sensor renders taxim's {shape[0]} x {shape[1]} frames"
        )


def load_optics(
    cfg: GelSightConfig = GelSightConfig(), contact_cfg: ContactConfig = ContactConfig()
) -> Optics:
    """Load ``taxim``'s real calibration and precompute the coarse model (cached).

    Args:
        cfg: Sensor configuration.
        contact_cfg: Frame geometry.

    Returns:
        The read-only :class:`Optics`.
    """
    calib = taxim_calibration()
    height, width = contact_cfg.frame_height, contact_cfg.frame_width
    check_frame_shape(contact_cfg)
    c = cfg.cell_px
    block = width // contact_cfg.image_width
    if (
        block * contact_cfg.image_width != width
        or block * contact_cfg.image_height != height
        or block % c
    ):
        raise ValueError(
            f"cell_px={c} must divide the {block} frame pixels of one 64x48 image pixel"
        )
    rows, cols = height // c, width // c
    # BGR order: taxim notes that grad_r and grad_b are swapped, so grad_r drives blue
    poly = np.stack([calib.grad_r, calib.grad_g, calib.grad_b], axis=2).astype(np.float32)
    bins = poly.shape[0]
    poly = np.ascontiguousarray(poly.reshape(bins * bins, 3, 6))
    yc = (np.arange(rows) * c + (c - 1) / 2.0).astype(np.float64)
    xc = (np.arange(cols) * c + (c - 1) / 2.0).astype(np.float64)
    yy, xx = np.meshgrid(yc, xc, indexing="ij")
    features = np.stack([xx * xx, yy * yy, xx * yy, xx, yy, np.ones_like(xx)], axis=-1)
    features = features.reshape(rows * cols, 6).astype(np.float32)
    gel_px = cv2.resize(calib.gelmap.astype(np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
    gel = (gel_px - gel_px.max()) * cfg.mm_per_pixel  # mm, apex at 0, outward positive
    slope = np.stack(np.gradient(-gel.astype(np.float64), cfg.cell_mm)).astype(np.float32)
    rest_index = _bin_index(slope[0], slope[1], bins)
    rest = _response(poly, features, rest_index.ravel())
    y = yc[:, None, None].astype(np.float32)  # (rows, 1, 1)
    coef = poly[None]  # (1, bins^2, 3, 6)
    table_a = coef[..., 1] * y**2 + coef[..., 4] * y + coef[..., 5]
    table_b = coef[..., 3] + coef[..., 2] * y
    table_c = np.broadcast_to(coef[..., 0], table_a.shape)
    row_table = np.concatenate([table_c, table_b, table_a], axis=-1).reshape(-1, 9)
    column_x = np.tile(xc, rows).astype(np.float32)
    u = (xc - (width - 1) / 2.0) * cfg.mm_per_pixel
    v = (yc - (height - 1) / 2.0) * cfg.mm_per_pixel
    arrays = dict(
        background=calib.background.astype(np.float32),
        poly=poly,
        features=features,
        row_table=np.ascontiguousarray(row_table, dtype=np.float32),
        column_x=column_x,
        gel=gel.astype(np.float32),
        gel_col_max=gel.max(axis=0).astype(np.float64),
        rest_slope=slope,
        rest_index=rest_index,
        rest_response=rest,
        u=u,
        v=v,
    )
    for arr in arrays.values():
        arr.setflags(write=False)
    return Optics(cfg=cfg, contact_cfg=contact_cfg, num_bins=int(bins), **arrays)


class Contact(NamedTuple):
    """The gel's state against a surface, on the coarse grid (rows, cols).

    Attributes:
        indentation: Geometric indentation ``p``, mm, shape (rows, cols).
        displacement: Gel displacement ``w`` after the elastic spread, mm, same shape.
        delta: Change of optical response against the undeformed gel, grey levels, BGR, shape
            (rows, cols, 3).
        max_penetration: Largest indentation, mm.
        force: Normal contact force, N (Winkler foundation: pressure = E p / h).
        area: Contact area (``p > 0``), mm^2.
    """

    indentation: NDArray[np.float32]
    displacement: NDArray[np.float32]
    delta: NDArray[np.float32]
    max_penetration: float
    force: float
    area: float

    @property
    def in_contact(self) -> bool:
        """Whether any part of the gel touches."""
        return self.max_penetration > 0


def _spread(p: NDArray[np.float32], optics: Optics) -> NDArray[np.float32]:
    """Taxim's elastic spread on a batch (B, rows, cols).

    A Gaussian pyramid with the contact core re-imposed after each level. The batch is stacked
    into one tall image with zero gaps wider than the filters, so each level is one OpenCV call.
    """
    cfg = optics.cfg
    batch, rows, cols = p.shape
    sigmas = [s / cfg.cell_mm for s in cfg.spread_sigmas]
    gap = math.ceil(_KERNEL_RADIUS_SIGMAS * max(sigmas)) + 1
    p_max = p.reshape(batch, -1).max(axis=1)
    core = p > (cfg.core_fraction * p_max)[:, None, None]
    core_values = p[core]
    canvas = np.zeros((batch, rows + gap, cols), dtype=np.float32)
    canvas[:, :rows] = p
    for sigma in sigmas:
        flat = cv2.GaussianBlur(
            canvas.reshape(-1, cols), (0, 0), sigma, borderType=cv2.BORDER_CONSTANT
        )
        canvas = flat.reshape(batch, rows + gap, cols)
        canvas[:, rows:] = 0.0
        w = canvas[:, :rows]
        w[core] = core_values
    return np.ascontiguousarray(canvas[:, :rows])


_KERNEL_RADIUS_SIGMAS = 4.0
"""OpenCV's Gaussian kernel for float images reaches 4 sigma; the batch gaps are wider."""


def contacts_from_indentation(p: NDArray[np.floating], optics: Optics) -> list[Contact]:
    """Elastic spread and optical response of a batch of indentation maps.

    Args:
        p: Indentation, mm, >= 0, shape (B, rows, cols) of the coarse grid.
        optics: The sensor model.

    Returns:
        One :class:`Contact` per map.
    """
    cfg = optics.cfg
    p = np.ascontiguousarray(p, dtype=np.float32)
    if p.ndim != 3 or p.shape[1:] != optics.grid_shape:
        raise ValueError(f"indentation must have shape (B, {optics.grid_shape}), got {p.shape}")
    w = _spread(p, optics)
    dw_rows, dw_cols = np.gradient(w, cfg.cell_mm, axis=(1, 2))
    moved = (np.abs(dw_rows) + np.abs(dw_cols)) >= cfg.slope_epsilon
    delta = optics.response_change(
        optics.rest_slope[0] + dw_rows, optics.rest_slope[1] + dw_cols, moved
    )
    if cfg.response_gain != 1.0:
        delta *= cfg.response_gain
    cell_area = cfg.cell_mm**2
    p_max = p.reshape(len(p), -1).max(axis=1)
    sums = p.reshape(len(p), -1).sum(axis=1, dtype=np.float64)
    counts = np.count_nonzero(p.reshape(len(p), -1), axis=1)
    return [
        Contact(
            p[i],
            w[i],
            delta[i],
            float(p_max[i]),
            float(sums[i]) * cell_area * cfg.stiffness,
            float(counts[i]) * cell_area,
        )
        for i in range(len(p))
    ]


def contact_from_indentation(p: NDArray[np.floating], optics: Optics) -> Contact:
    """:func:`contacts_from_indentation` for one map of shape (rows, cols)."""
    return contacts_from_indentation(np.asarray(p)[None], optics)[0]


def indentation(
    poses: Sequence[SensorPose], surface: Surface, t: float, optics: Optics
) -> NDArray[np.float32]:
    """Indentation of the gel at each pose against ``surface`` at step ``t``, mm.

    A gel point at gel coordinates ``(u, v)`` (mm; ``u`` along travel) sits at
    ``x = X + u cos(tilt)``, ``z = Z + u sin(tilt)`` on the plane through the apex; the surface
    intrudes into the undeformed (domed) gel by
    ``p = max(0, (height(x, v) - z) cos(tilt) + gel(u, v))``.

    Args:
        poses: Sensor poses in world coordinates (x, z in m; tilt in rad).
        surface: The surface.
        t: Control step (the finger moves in time).
        optics: The sensor model.

    Returns:
        Shape (len(poses), rows, cols).
    """
    x = np.array([pose.x for pose in poses]) * MM_PER_M
    z = np.array([pose.z for pose in poses]) * MM_PER_M
    tilt = np.array([pose.tilt for pose in poses])
    cos_t, sin_t = np.cos(tilt)[:, None], np.sin(tilt)[:, None]
    x_u = x[:, None] + optics.u[None, :] * cos_t  # (B, cols)
    z_u = z[:, None] + optics.u[None, :] * sin_t
    heights = surface.height(x_u[:, None, :], optics.v[None, :, None], t)
    p = (heights - z_u[:, None, :]) * cos_t[:, :, None] + optics.gel[None]
    np.maximum(p, 0.0, out=p)
    return p.astype(np.float32)


def surface_contacts(
    poses: Sequence[SensorPose], surface: Surface, t: float, optics: Optics
) -> list[Contact]:
    """The gel's contact at each of ``poses`` (see :func:`indentation`)."""
    return contacts_from_indentation(indentation(poses, surface, t, optics), optics)


def surface_contact(pose: SensorPose, surface: Surface, t: float, optics: Optics) -> Contact:
    """The gel's contact at one ``pose`` (see :func:`indentation`)."""
    return surface_contacts([pose], surface, t, optics)[0]


def ball_indentation(
    center_px: tuple[float, float], depth: float, radius: float, optics: Optics
) -> NDArray[np.float32]:
    """Indentation of a ball pressed into the gel, on the coarse grid (mm).

    The ball's lowest point lies ``depth`` mm beyond the gel's apex plane, above the frame pixel
    ``center_px = (x, y)``, as in Taxim's ``press_depth``.

    Args:
        center_px: Contact centre (column, row), frame pixels.
        depth: Press depth past the gel's apex, mm.
        radius: Ball radius, mm.
        optics: The sensor model.

    Returns:
        Indentation ``p``, shape (rows, cols), mm.
    """
    mmpp = optics.cfg.mm_per_pixel
    cx = (center_px[0] - (optics.contact_cfg.frame_width - 1) / 2.0) * mmpp
    cy = (center_px[1] - (optics.contact_cfg.frame_height - 1) / 2.0) * mmpp
    r2 = (optics.u[None, :] - cx) ** 2 + (optics.v[:, None] - cy) ** 2
    sag = radius - np.sqrt(np.maximum(radius**2 - r2, 0.0))
    sag = np.where(r2 < radius**2, sag, np.inf)
    return np.maximum(depth - sag + optics.gel, 0.0).astype(np.float32)


@dataclass(frozen=True, eq=False)
class EpisodeCamera:
    """The camera of one episode: its noisy no-contact frames and the stored background.

    Attributes:
        frames: Noisy no-contact frames, shape (K, 480, 640, 3), uint8, read-only.
        images: Their preprocessed 64x48 images, shape (K, 48, 64), uint8, read-only.
        gain: Per-channel gain of this episode (BGR), shape (3,).
        background: The no-contact image stored at reset (Sec. III-A), from a further noisy
            frame.
        background_frame: That frame, shape (480, 640, 3), uint8.
    """

    frames: NDArray[np.uint8]
    images: NDArray[np.uint8]
    gain: NDArray[np.float32]
    background: Background
    background_frame: NDArray[np.uint8]


@lru_cache(maxsize=2)
def _white_noise_bank(size: int, sigma: float, seed: int) -> NDArray[np.float32]:
    rng = np.random.default_rng(seed)
    bank = (rng.standard_normal(2 * size, dtype=np.float32) * sigma).astype(np.float32)
    bank.setflags(write=False)
    return bank


def _noisy_frame(
    rng: np.random.Generator,
    base: NDArray[np.float32],
    bank: NDArray[np.float32],
    optics: Optics,
    noise_scale: float = 1.0,
) -> NDArray[np.uint8]:
    cc, cfg = optics.contact_cfg, optics.cfg
    n = base.size
    start = int(rng.integers(0, bank.size - n))
    flicker = rng.standard_normal(cc.image_shape, dtype=np.float32) * cfg.flicker_sigma
    white = bank[start : start + n].reshape(base.shape)
    if noise_scale != 1.0:  # (the default skips the products: the same bytes as without)
        flicker = flicker * np.float32(noise_scale)
        white = white * np.float32(noise_scale)
    flicker = np.repeat(flicker[..., None], 3, axis=2)  # common to the three colours
    flicker = cv2.resize(flicker, (cc.frame_width, cc.frame_height), interpolation=cv2.INTER_LINEAR)
    out = cv2.add(cv2.add(base, white), flicker)
    # saturating, rounding conversion (values below 0 are clamped first)
    return cv2.convertScaleAbs(cv2.max(out, 0.0))


def draw_camera(rng: np.random.Generator, optics: Optics) -> EpisodeCamera:
    """Draw one episode's camera: gain/offset, the frame bank and the stored background.

    Args:
        rng: The episode's random generator.
        optics: The sensor model.

    Returns:
        The :class:`EpisodeCamera`.
    """
    cfg, cc = optics.cfg, optics.contact_cfg
    gain = (1.0 + cfg.gain_sigma * rng.standard_normal(3)).astype(np.float32)
    offset = (cfg.offset_sigma * rng.standard_normal(3)).astype(np.float32)
    source, noise_scale = optics.background, 1.0
    if cfg.randomizes:  # the randomised sensor draws after the gain and offset, only when on
        source, noise_scale = _randomized_background(rng, optics)
    base = cv2.add(cv2.multiply(source, (*gain.tolist(), 0.0)), (*offset.tolist(), 0.0))
    bank = _white_noise_bank(base.size, cfg.white_sigma, cfg.white_noise_seed)
    frames = np.stack(
        [_noisy_frame(rng, base, bank, optics, noise_scale) for _ in range(cfg.noise_bank_size)]
    )
    background_frame = _noisy_frame(rng, base, bank, optics, noise_scale)
    images = preprocess(frames, cc)
    for arr in (frames, images, gain, background_frame):
        arr.setflags(write=False)
    return EpisodeCamera(
        frames, images, gain, Background.from_frame(background_frame, cc), background_frame
    )


def _randomized_background(
    rng: np.random.Generator, optics: Optics
) -> tuple[NDArray[np.float32], float]:
    """One episode's draw of the randomised sensor: the shifted, re-lit background, noise factor.

    ``GelSightConfig.background_shift_px``, ``lighting_gradient`` and ``noise_scale_range``;
    draws from ``rng`` only for the randomisations that are on.
    """
    cfg, cc = optics.cfg, optics.contact_cfg
    source = optics.background
    s = cfg.background_shift_px
    if s > 0:
        dx, dy = (int(v) for v in rng.integers(-s, s + 1, size=2))
        shift = np.float32([[1.0, 0.0, dx], [0.0, 1.0, dy]])
        size = (cc.frame_width, cc.frame_height)
        source = cv2.warpAffine(
            source, shift, size, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT_101
        )
    if cfg.lighting_gradient > 0:
        amplitude = float(rng.uniform(0.0, cfg.lighting_gradient))
        angle = float(rng.uniform(0.0, 2.0 * math.pi))
        x = np.linspace(-0.5, 0.5, cc.frame_width, dtype=np.float32)[None, :]
        y = np.linspace(-0.5, 0.5, cc.frame_height, dtype=np.float32)[:, None]
        ramp = np.float32(amplitude) * (
            np.float32(math.cos(angle)) * x + np.float32(math.sin(angle)) * y
        )
        source = source + ramp[..., None]
    lo, hi = cfg.noise_scale_range
    noise_scale = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
    return np.ascontiguousarray(source, dtype=np.float32), noise_scale


def _redraw_block(contact: Contact, optics: Optics) -> tuple[int, int, int, int] | None:
    """Cells ``[a:b, c:d]`` whose response changed, plus one cell of zeros around them."""
    if not contact.in_contact:
        return None
    changed = np.abs(contact.delta).max(axis=2) >= optics.cfg.redraw_epsilon
    if not changed.any():
        return None
    rr = np.flatnonzero(changed.any(axis=1))
    cc = np.flatnonzero(changed.any(axis=0))
    h, w = changed.shape
    return (
        max(int(rr[0]) - 1, 0),
        min(int(rr[-1]) + 2, h),
        max(int(cc[0]) - 1, 0),
        min(int(cc[-1]) + 2, w),
    )


def render_frame(
    contact: Contact, camera: EpisodeCamera, k: int, optics: Optics
) -> NDArray[np.uint8]:
    """The 640x480 BGR frame: noisy no-contact frame ``k`` with the contact region redrawn.

    Only the block of cells whose response changed is upsampled (bilinear) and added, so the
    cost beyond one frame copy grows with the contact area. The change is rounded to whole grey
    levels per cell before the upsampling (OpenCV's fixed-point int16 resize).

    Args:
        contact: The gel's contact.
        camera: The episode's camera.
        k: Index into the frame bank.
        optics: The sensor model.

    Returns:
        Frame of shape (480, 640, 3), uint8.
    """
    frame = camera.frames[k].copy()
    block = _redraw_block(contact, optics)
    if block is None:
        return frame
    a, b, c, d = block
    cell = optics.cfg.cell_px
    size = ((d - c) * cell, (b - a) * cell)
    delta = np.rint(contact.delta[a:b, c:d] * camera.gain).astype(np.int16)
    up = cv2.resize(delta, size, interpolation=cv2.INTER_LINEAR)
    rs, cs = slice(a * cell, b * cell), slice(c * cell, d * cell)
    up += frame[rs, cs]
    np.clip(up, 0, 255, out=up)
    frame[rs, cs] = up
    return frame


@lru_cache(maxsize=4)
def _area_weights(cell_px: int, block_px: int) -> tuple[float, ...]:
    """Weights of the cells ``-1 .. ratio`` in one image pixel (one axis).

    The pixel is the area average over ``block_px`` frame pixels of a bilinear upsampling by
    ``cell_px``.
    """
    ratio = block_px // cell_px
    weights = [0.0] * (ratio + 2)
    for j in range(block_px):
        src = (j + 0.5) / cell_px - 0.5  # OpenCV's INTER_LINEAR source coordinate
        lo = math.floor(src)
        frac = src - lo
        weights[lo + 1] += (1 - frac) / block_px
        weights[lo + 2] += frac / block_px
    return tuple(weights)


def fast_images(
    contacts: Sequence[Contact], camera: EpisodeCamera, k: int, optics: Optics
) -> NDArray[np.uint8]:
    """The 64x48 images of the frames :func:`render_frame` would give, without rendering them.

    Applies to the coarse response the same linear map the full path applies (per-channel gain,
    gray weights, bilinear upsampling, 10x10 area average) and adds it to the preprocessed
    no-contact image ``k``. Differs from ``preprocess(render_frame(...))`` only by rounding and
    by the cells below ``redraw_epsilon`` that the full path leaves out.

    Args:
        contacts: The gel's contacts.
        camera: The episode's camera.
        k: Index into the frame bank.
        optics: The sensor model.

    Returns:
        Images of shape (len(contacts), 48, 64), uint8.
    """
    cc = optics.contact_cfg
    cell = optics.cfg.cell_px
    ratio = optics.ratio
    wts = _area_weights(cell, cc.frame_width // cc.image_width)
    delta = np.stack([c.delta for c in contacts])  # (B, rows, cols, 3)
    gray = delta @ (camera.gain * np.asarray(_GRAY_BGR, dtype=np.float32))
    _, h, w = gray.shape
    gray = np.pad(gray, ((0, 0), (ratio, ratio), (ratio, ratio)))  # zeros beyond the gel
    # separable: image pixel i covers cells ratio*i .. ratio*i + ratio - 1, plus one each side
    rows = sum(wt * gray[:, ratio - 1 + j : ratio - 1 + j + h : ratio] for j, wt in enumerate(wts))
    img = sum(
        wt * rows[:, :, ratio - 1 + j : ratio - 1 + j + w : ratio] for j, wt in enumerate(wts)
    )
    out = img + camera.images[k].astype(np.float32)
    out += 0.5
    np.clip(out, 0, 255, out=out)
    return out.astype(np.uint8)


def fast_image(
    contact: Contact, camera: EpisodeCamera, k: int, optics: Optics
) -> NDArray[np.uint8]:
    """:func:`fast_images` for one contact: shape (48, 64), uint8."""
    return fast_images([contact], camera, k, optics)[0]
