"""A background that is no longer right, and surfaces that tilt. Chapter 8, Sec. V-D.

The paper's discussion (Sec. V-D) names two weaknesses of ContactRate (Eq. 1). It is measured
against a separate background image, so a relocated membrane means retraining; and on surfaces of
high slope the sensor's edge is less sensitive than its centre, so "contact on the edge tend[s]
to be underestimated". :func:`background_shift_study` measures the first on the real GelSight
frames and on a trained policy; :func:`slope_response` measures ContactRate against indentation
on tilted surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.learning_curves import policy_precision

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store, TrainRecord
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "BACKGROUND_CHANGES",
    "BackgroundResult",
    "BackgroundRow",
    "background_shift_study",
    "background_study",
    "slope_response",
]

BACKGROUND_CHANGES: tuple[tuple[int, float], ...] = (
    (0, 1.0),
    (5, 1.0),
    (10, 1.0),
    (20, 1.0),
    (40, 1.0),
    (0, 0.95),
    (0, 0.9),
    (0, 1.1),
)
"""``(shift_px, gain)`` of :func:`background_shift_study`: the membrane moved sideways by up to
40 px, the light dimmed or brightened by up to 10 %; ``(0, 1.0)`` is the unchanged sensor."""


@dataclass(frozen=True)
class BackgroundRow:
    """One change of the sensor against its stale background (Sec. V-D).

    Attributes:
        shift_px: Pixels the membrane moved sideways.
        gain: Factor on the light's brightness.
        no_contact_rate: ContactRate (Eq. 1) of the changed no-contact frame.
        median_press_rate: Median ContactRate of the changed real presses.
        precision: Paper precision of the trained SFDQN on the changed test images.
        true_precision: Its true precision there.
    """

    shift_px: int
    gain: float
    no_contact_rate: float
    median_press_rate: float
    precision: float
    true_precision: float

    def to_json(self) -> dict[str, float | int]:
        """The row as ``background.json`` holds it."""
        return {
            "shift_px": self.shift_px,
            "gain": self.gain,
            "no_contact_rate": self.no_contact_rate,
            "median_press_rate": self.median_press_rate,
            "precision": self.precision,
            "true_precision": self.true_precision,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "background row") -> BackgroundRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        names = ("gain", "no_contact_rate", "median_press_rate", "precision", "true_precision")
        return cls(
            shift_px=rj.integer(d, "shift_px", where), **{k: rj.number(d, k, where) for k in names}
        )


@dataclass(frozen=True)
class BackgroundResult:
    """:func:`background_shift_study`'s rows, one per :data:`BACKGROUND_CHANGES` entry.

    Attributes:
        rows: A :class:`BackgroundRow` per change, ``(0, 1.0)`` the unchanged sensor.
    """

    rows: tuple[BackgroundRow, ...]

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> dict[str, list[dict[str, float | int]]]:
        """The layout of ``background.json`` and ``results.json``'s ``background``."""
        return {"rows": [r.to_json() for r in self.rows]}

    @classmethod
    def from_json(cls, d: object, where: str = "background") -> BackgroundResult:
        """The study from :meth:`to_json`'s layout; ValueError naming a bad row or field."""
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)
        rows = rj.records(d.get("rows"), f"{where}: 'rows'")
        return cls(
            tuple(BackgroundRow.from_json(r, f"{where} row {i}") for i, r in enumerate(rows))
        )


def background_study(
    cfg: ReproduceConfig, store: Store, policy: TrainRecord, test_ds: OfflineDataset, *, key: str
) -> dict[str, list[dict[str, float | int]]]:
    """:func:`background_shift_study` of ``policy``'s final weights, cached.

    Stored as ``background.json`` while ``key`` (the runs' fingerprints) and D_test hold;
    :meth:`BackgroundResult.from_json` types it.
    """
    from sfdqn.experiments.store import fingerprint

    return store.cached_json(
        "background.json",
        fingerprint({"key": key, "test": test_ds.checksum()}),
        lambda: background_shift_study(cfg, policy.policy(), test_ds),
    )


def background_shift_study(
    cfg: ReproduceConfig, policy: SFDQNPolicy, test_ds: OfflineDataset
) -> dict[str, list[dict[str, float | int]]]:
    """A background that is no longer right (Sec. V-D): the membrane moved or the light changed.

    On the real taxim frames: the stored background stays, the sensor's own no-contact image
    shifts by ``k`` pixels or its brightness scales by ``g``; ContactRate of the no-contact
    frame and of the real presses is measured against the stale background. On the policy: the
    same change is added to the test images (frame = background + contact signal), and the
    precision of the trained SFDQN is measured.
    """
    from sfdqn.contact import Background, preprocess
    from sfdqn.real_data import real_gelsight

    real = real_gelsight()
    stale = Background.from_frame(real.background, cfg.env.contact)
    base_img = preprocess(real.background, cfg.env.contact).astype(np.int16)
    press = preprocess(real.frames, cfg.env.contact).astype(np.int16)
    frames = np.unique(test_ds.obs_index)
    test_images = test_ds.images[frames].astype(np.int16)

    def variant(shift_px: int, gain: float) -> np.ndarray:
        moved = np.roll(real.background, shift_px, axis=1).astype(np.float64) * gain
        return preprocess(np.clip(moved, 0, 255).astype(np.uint8), cfg.env.contact).astype(np.int16)

    rows = []
    for shift_px, gain in BACKGROUND_CHANGES:
        new_bg = variant(shift_px, gain)
        change = new_bg - base_img
        idle = np.clip(new_bg, 0, 255).astype(np.uint8)
        presses = np.clip(press + change, 0, 255).astype(np.uint8)
        moved_test = np.clip(test_images + change, 0, 255).astype(np.uint8)
        prec = policy_precision(policy, test_ds, images=moved_test)
        rows.append(
            BackgroundRow(
                shift_px=shift_px,
                gain=gain,
                no_contact_rate=float(stale.contact_rate(idle)),
                median_press_rate=float(np.median(stale.contact_rate(presses))),
                precision=prec["precision"],
                true_precision=prec["true_precision"],
            )
        )
    return BackgroundResult(tuple(rows)).to_json()


def slope_response(
    cfg: ReproduceConfig, slopes: tuple[float, ...], penetrations: tuple[float, ...], seeds: int = 8
) -> list[dict[str, float]]:
    """ContactRate against indentation on tilted surfaces of growing slope (Sec. V-D).

    For each largest slope and indentation, ``seeds`` episodes start on a tilted surface (the
    slope drawn within +-slope) at that indentation; each row is one start.
    """
    from sfdqn.env import SurfaceFollowEnv

    rows = []
    for slope in slopes:
        env_cfg = replace(cfg.env, surface=replace(cfg.env.surface, slope_max=slope))
        env = SurfaceFollowEnv(replace(env_cfg, fast_observation=True))
        for p in penetrations:
            for k in range(seeds):
                _, info = env.reset(seed=1000 + k, options={"surface": "tilted", "penetration": p})
                actual = env.unwrapped.get_state().world.surface.slope
                rows.append(
                    {
                        "slope_max": slope,
                        "slope": abs(float(actual)),
                        "penetration": p,
                        "contact_rate": float(info["contact_rate"]),
                    }
                )
        env.close()
    return rows
