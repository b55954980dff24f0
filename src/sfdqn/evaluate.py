"""Closed-loop surface following: metrics of a run (Sec. V-C). Chapter 7.

The paper judged its real-surface test by eye: the system "is able to perform the surface
following action properly although the GelSight sensor left the test surface occasionally"
(Sec. V-C). In simulation the same run can be measured. A run is a trace of ContactRate (and the
unsafe-contact flag) after every action; :func:`closed_loop_metrics` turns it into numbers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from sfdqn.config import RewardConfig

__all__ = ["ClosedLoopConfig", "ClosedLoopMetrics", "closed_loop_metrics"]


@dataclass(frozen=True)
class ClosedLoopConfig:
    """What counts as contact in a closed-loop run.

    Attributes:
        contact_floor: ContactRate at or below which the sensor has left the surface, per mille.
            Assumption: 2 = cr_min / 10, the noise level the threshold was chosen to stay under
            (chapter 1), so noise alone never counts as contact.
    """

    contact_floor: float = 2.0


@dataclass(frozen=True)
class ClosedLoopMetrics:
    """Numbers of one closed-loop run.

    Attributes:
        steps: Number of actions taken.
        share_in_band: Share of steps whose ContactRate lies in [cr_min, cr_max].
        mean_abs_error: Mean of ``|ContactRate - cr_ideal|`` over the steps.
        contact_losses: Number of times the sensor left the surface (ContactRate fell to the
            contact floor from above it; a run that starts off the surface counts once).
        share_no_contact: Share of steps at or below the contact floor.
        unsafe_contacts: Number of steps flagged as unsafe contact.
        max_contact_rate: Largest ContactRate of the run.
    """

    steps: int
    share_in_band: float
    mean_abs_error: float
    contact_losses: int
    share_no_contact: float
    unsafe_contacts: int
    max_contact_rate: float

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (for tables)."""
        return asdict(self)


def closed_loop_metrics(
    contact_rates: ArrayLike,
    unsafe: ArrayLike | None = None,
    reward_cfg: RewardConfig = RewardConfig(),
    cfg: ClosedLoopConfig = ClosedLoopConfig(),
) -> ClosedLoopMetrics:
    """Metrics of a trace of ContactRate after each action.

    Args:
        contact_rates: ContactRate after each step, shape (steps,).
        unsafe: Unsafe-contact flag of each step, shape (steps,); all False when omitted.
        reward_cfg: The desired band and cr_ideal (Sec. IV-C, Algorithm 1).
        cfg: The contact floor.

    Returns:
        The run's :class:`ClosedLoopMetrics`.
    """
    rates = np.asarray(contact_rates, dtype=np.float64)
    if rates.ndim != 1 or rates.size == 0:
        raise ValueError(f"contact_rates must be a non-empty 1-D trace, got shape {rates.shape}")
    if not np.all(np.isfinite(rates)) or np.any(rates < 0) or np.any(rates > 1000):
        raise ValueError("contact_rates must be finite and in [0, 1000]")
    flags = np.zeros(rates.shape, bool) if unsafe is None else np.asarray(unsafe)
    if flags.shape != rates.shape or flags.dtype != bool:
        raise ValueError(f"unsafe must be a bool array of shape {rates.shape}, got {flags.shape}")
    lost = rates <= cfg.contact_floor
    in_band = (rates >= reward_cfg.cr_min) & (rates <= reward_cfg.cr_max)
    losses = int(lost[0]) + int(np.count_nonzero(lost[1:] & ~lost[:-1]))
    return ClosedLoopMetrics(
        steps=int(rates.size),
        share_in_band=float(in_band.mean()),
        mean_abs_error=float(np.abs(rates - reward_cfg.cr_ideal).mean()),
        contact_losses=losses,
        share_no_contact=float(lost.mean()),
        unsafe_contacts=int(np.count_nonzero(flags)),
        max_contact_rate=float(rates.max()),
    )
