"""The real presses through Sec. III-A's pipeline, where the contacts lie, and the sensors.

:func:`real_inputs` preprocesses the 48 real GelSight ball presses (:class:`RealInputs`),
:func:`contact_centroids` finds the contacts' centroids, real and simulated, and
:func:`sensor_variant` gives the config and store of a simulated sensor of :data:`SENSORS`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments.input_study.config import SENSORS

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig

__all__ = ["RealInputs", "contact_centroids", "real_inputs", "sensor_variant"]


@dataclass(frozen=True)
class RealInputs:
    """The 48 real ball presses through Sec. III-A's pipeline (:func:`real_inputs`).

    Attributes:
        images: (48, 48, 64) uint8, the preprocessed presses.
        background: (48, 64), the preprocessed real no-contact image.
        rates: (48,) float64, each press's ContactRate (Eq. 1) against it.
        digest: A SHA-256 of the raw frames (32 hex digits), part of the study's key.
    """

    images: NDArray[np.uint8]
    background: NDArray[np.uint8]
    rates: NDArray[np.float64]
    digest: str


def real_inputs(cfg: ReproduceConfig, real: Any = None) -> RealInputs:
    """The 48 real ball presses through Sec. III-A's pipeline, with their ContactRate (Eq. 1).

    Returns the preprocessed ``images`` (48, 48, 64), the preprocessed ``background`` (48, 64),
    ``rates`` (48,) against it at ``cfg.env.contact``'s threshold, and ``digest``, a SHA-256 of
    the raw frames (:class:`RealInputs`).
    """
    from sfdqn.contact import Background, preprocess

    if real is None:
        from sfdqn.real_data import real_gelsight

        real = real_gelsight()
    contact = cfg.env.contact
    background = Background.from_frame(real.background, contact)
    images = preprocess(real.frames, contact)
    digest = hashlib.sha256(real.background.tobytes())
    digest.update(real.frames.tobytes())
    return RealInputs(
        images=images,
        background=np.asarray(background.image),
        rates=np.asarray(background.contact_rate(images), dtype=np.float64),
        digest=digest.hexdigest()[:32],
    )


def contact_centroids(
    cfg: ReproduceConfig, ds: OfflineDataset, real: Any = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where the contacts lie: the centroid (row, column) of each mask, real and simulated.

    Real: the 48 real presses' masks against the real no-contact image (:func:`real_inputs`);
    simulated: every frame of ``ds`` whose ContactRate lies within half the band's width of the
    band (the states the real presses resemble), against its episode's background. Rows of the
    48 x 64 image; frames without a changed pixel are left out.

    Returns:
        ``(real, simulated)``, arrays of shape (n, 2) and (m, 2).
    """
    from sfdqn.inputs import network_input

    threshold, band = cfg.env.contact.threshold, cfg.env.reward
    found = real_inputs(cfg, real)
    margin = (band.cr_max - band.cr_min) / 2.0
    near = (ds.contact_rates >= band.cr_min - margin) & (ds.contact_rates <= band.cr_max + margin)
    frames = np.flatnonzero(near)
    sim = network_input(ds.images[frames], ds.frame_backgrounds()[frames], "mask", threshold)
    real_masks = network_input(found.images, found.background, "mask", threshold)

    def centroids(masks: NDArray[np.uint8]) -> NDArray[np.float64]:
        out = []
        for m in masks:
            rows, cols = np.nonzero(m)
            if len(rows):
                out.append((rows.mean(), cols.mean()))
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    return centroids(real_masks), centroids(sim)


def sensor_variant(cfg: ReproduceConfig, store: Store, sensor: str) -> tuple[Any, Any]:
    """``cfg`` and ``store`` for a simulated sensor of :data:`SENSORS`.

    ``default`` returns them as they are; ``randomized`` sets ``cfg.env.gelsight`` to
    :meth:`~sfdqn.sim.gelsight.GelSightConfig.randomized` (keeping the preset's noise bank) and
    puts its dataset and results in the store's ``sensor-randomized`` folder, beside the
    preset's own.
    """
    from sfdqn.experiments.store import Store
    from sfdqn.sim.gelsight import GelSightConfig

    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}: choose one of {SENSORS}")
    if sensor == "default":
        return cfg, store
    bank = cfg.env.gelsight.noise_bank_size
    env = replace(cfg.env, gelsight=GelSightConfig.randomized(noise_bank_size=bank))
    return replace(cfg, env=env), Store(store.root / f"sensor-{sensor}")
