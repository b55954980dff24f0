"""Where a policy's greedy action switches class along ContactRate: its learned band edges.

A policy that reads ContactRate (a table over ContactRate bins, the mask's pixel count, the disc)
effectively draws two boundaries: below one it increases the contact (A_ic), above the other it
decreases it (A_dc), and between them it leaves the contact unchanged (A_uc). Precision (Sec. V-B)
counts a state as right by the band [cr_min, cr_max] of Eq. 2, so the boundaries a policy
learned, read against 20 and 40, say where it loses: a lower boundary above cr_min calls a light
in-band press "increase", which Eq. 2 pays as well as staying (it is indifferent inside the band)
but the paper's precision counts wrong.

:func:`switch_points` fits each boundary as the one threshold on ContactRate that agrees with the
most greedy actions, so it is defined for any policy and any set of states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets

__all__ = ["Switches", "action_classes", "switch_points"]

INCREASE, UNCHANGED, DECREASE = 0, 1, 2
"""The action classes of :func:`action_classes`: A_ic, A_uc, A_dc."""


@dataclass(frozen=True)
class Switches:
    """A policy's learned boundaries on ContactRate (:func:`switch_points`).

    Attributes:
        lower: The ContactRate below which the greedy action is in A_ic (increase), or None
            where the policy never increases.
        upper: The ContactRate above which it is in A_dc (decrease), or None where it never
            decreases.
        agreement: Share of the states whose greedy class the two boundaries reproduce.
    """

    lower: float | None
    upper: float | None
    agreement: float


def action_classes(actions: ArrayLike, subsets: ActionSubsets) -> NDArray[np.int64]:
    """Each action's class: 0 for A_ic (increase), 1 for A_uc (unchanged), 2 for A_dc."""
    if not isinstance(subsets, ActionSubsets):
        raise TypeError(f"subsets must be an ActionSubsets, got {type(subsets).__name__}")
    acts = np.asarray(actions)
    if acts.dtype == np.bool_ or acts.dtype.kind not in "iu":
        raise TypeError(f"actions must be integers in 0..{NUM_ACTIONS - 1}, got {acts.dtype}")
    if acts.size and (acts.min() < 0 or acts.max() >= NUM_ACTIONS):
        raise ValueError(f"actions must lie in 0..{NUM_ACTIONS - 1}")
    table = np.full(NUM_ACTIONS, UNCHANGED, dtype=np.int64)
    table[list(subsets.increase)] = INCREASE
    table[list(subsets.decrease)] = DECREASE
    return table[acts.astype(np.int64)]


def _threshold(rates: NDArray[np.float64], hit: NDArray[np.bool_], below: bool) -> float | None:
    """The cut t whose rule (rate < t if ``below`` else rate > t) best matches ``hit``.

    Cuts lie midway between neighbouring distinct rates (and beyond both ends); among equally good
    cuts, the middle one of the best run. None when no state is a hit.
    """
    if not hit.any():
        return None
    values = np.unique(rates)
    cuts = np.concatenate(([values[0] - 1.0], (values[:-1] + values[1:]) / 2, [values[-1] + 1.0]))
    side = rates[None, :] < cuts[:, None] if below else rates[None, :] > cuts[:, None]
    agree = (side == hit[None, :]).sum(axis=1)
    best = np.flatnonzero(agree == agree.max())
    return float(cuts[best[len(best) // 2]])


def switch_points(contact_rates: ArrayLike, actions: ArrayLike, subsets: ActionSubsets) -> Switches:
    """The ContactRates at which a policy switches from increase to unchanged to decrease.

    Args:
        contact_rates: (n,) ContactRate of each state (Eq. 1).
        actions: (n,) the policy's greedy action on each state.
        subsets: A_ic, A_dc, A_uc (Algorithm 1).

    Returns:
        The lower boundary (best threshold for "increase below"), the upper one (best threshold
        for "decrease above") and the share of states the two reproduce.

    Raises:
        TypeError / ValueError: Actions not integers in 0..8, rates not finite numbers,
            shapes that differ, or no state.
    """
    rates = np.asarray(contact_rates)
    if rates.dtype == np.bool_ or rates.dtype.kind not in "fiu":
        raise TypeError(f"contact_rates must be real numbers, got dtype {rates.dtype}")
    rates = rates.astype(np.float64)
    if rates.ndim != 1 or rates.size == 0:
        raise ValueError(f"contact_rates must be a non-empty 1-D array, got shape {rates.shape}")
    if not np.all(np.isfinite(rates)):
        raise ValueError("contact_rates contains NaN or infinite values")
    classes = action_classes(actions, subsets)
    if classes.shape != rates.shape:
        raise ValueError(f"actions must have shape {rates.shape}, got {classes.shape}")
    lower = _threshold(rates, classes == INCREASE, below=True)
    upper = _threshold(rates, classes == DECREASE, below=False)
    predicted = np.full(len(rates), UNCHANGED)
    if upper is not None:
        predicted[rates > upper] = DECREASE
    if lower is not None:
        predicted[rates < lower] = INCREASE
    return Switches(lower, upper, float(np.mean(predicted == classes)))
