r"""The reward of Eq. 2. Chapter 2.

.. math:: reward = 10 \text{ if } ContactRate(s') \in [cr\_min, cr\_max] \text{, else } 0

with the band [20, 40] of Sec. IV-C; both ends are inclusive, as Eq. 2's closed interval says.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.config import RewardConfig

__all__ = ["MAX_CONTACT_RATE", "in_band", "reward"]

MAX_CONTACT_RATE: float = 1000.0
"""Eq. 1 is a per-mille share, so ContactRate lies in [0, 1000]."""

_DEFAULT = RewardConfig()


def _as_rates(contact_rate: ArrayLike) -> NDArray[np.float64]:
    if isinstance(contact_rate, bool | np.bool_):
        raise TypeError("contact_rate must be a number or an array of numbers, got a bool")
    rates = np.asarray(contact_rate)
    if rates.dtype.kind not in "iuf":
        raise TypeError(f"contact_rate must be numeric, got dtype {rates.dtype}")
    rates = rates.astype(np.float64)
    if not np.all(np.isfinite(rates)):
        raise ValueError("contact_rate contains NaN or infinite values")
    if np.any(rates < 0) or np.any(rates > MAX_CONTACT_RATE):
        raise ValueError("contact_rate must lie in [0, 1000] (Eq. 1 is a per-mille share)")
    return rates


def in_band(contact_rate: ArrayLike, cfg: RewardConfig = _DEFAULT) -> NDArray[np.bool_] | bool:
    """Whether ContactRate lies in the desired band ``[cr_min, cr_max]`` (inclusive, Eq. 2).

    Args:
        contact_rate: ContactRate (Eq. 1), a number or an array.
        cfg: The band.

    Returns:
        A bool for a scalar input, else a bool array of the input's shape.
    """
    rates = _as_rates(contact_rate)
    inside = (rates >= cfg.cr_min) & (rates <= cfg.cr_max)
    return bool(inside) if inside.ndim == 0 else inside


def reward(contact_rate: ArrayLike, cfg: RewardConfig = _DEFAULT) -> NDArray[np.float64] | float:
    """Eq. 2: ``reward_in_band`` (10) when ContactRate of s' is in the band, else 0.

    Args:
        contact_rate: ContactRate of the state after the action, a number or an array.
        cfg: Band and reward values.

    Returns:
        A float for a scalar input, else an array of the input's shape.
    """
    out = np.where(in_band(contact_rate, cfg), cfg.reward_in_band, cfg.reward_outside)
    return float(out) if out.ndim == 0 else out.astype(np.float64)
