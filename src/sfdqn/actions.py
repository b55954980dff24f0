"""The 9 actions of Sec. III-B and the action subsets of Algorithm 1. Chapters 3 and 4.

"Each joint can move forward, backward and remain still ... we use 2 joints": joints 3 and 4 of
the youBot each move by ``-delta``, ``0`` or ``+delta``, giving 3**2 = 9 actions. The paper's
Fig. 4 defines the numbering in a drawing we do not have; here action ``a`` moves

* joint 3 by ``STEPS[a // 3] * delta`` and
* joint 4 by ``STEPS[a % 3] * delta``,

so action 4 is "stay still" and action 8 moves both joints forward (assumption: the numbering is
ours, the set of actions is the paper's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["NUM_ACTIONS", "STEPS", "ActionSubsets", "joint_steps"]

NUM_ACTIONS: int = 9
"""Sec. III-B: 3 moves for each of 2 joints, 3**2 = 9 actions."""

STEPS: tuple[int, int, int] = (-1, 0, 1)
"""Backward, still, forward, in units of the action step ``delta``."""


def joint_steps(action: int) -> tuple[int, int]:
    """Signs ``(s3, s4)`` in {-1, 0, 1} of the moves of joints 3 and 4 for ``action`` in 0..8."""
    if isinstance(action, bool) or not isinstance(action, int | np.integer):
        raise TypeError(f"action must be an integer in 0..8, got {action!r}")
    if not 0 <= action < NUM_ACTIONS:
        raise ValueError(f"action must be in 0..{NUM_ACTIONS - 1}, got {action}")
    return STEPS[int(action) // 3], STEPS[int(action) % 3]


@dataclass(frozen=True)
class ActionSubsets:
    """A_ic, A_dc and A_uc of Algorithm 1.

    The actions that increase, decrease and leave unchanged the ContactRate. Together they
    partition the 9 actions.

    Attributes:
        increase: A_ic.
        decrease: A_dc.
        unchanged: A_uc.
    """

    increase: frozenset[int]
    decrease: frozenset[int]
    unchanged: frozenset[int]

    def __post_init__(self) -> None:
        for name in ("increase", "decrease", "unchanged"):
            object.__setattr__(self, name, frozenset(int(a) for a in getattr(self, name)))
        sets = (self.increase, self.decrease, self.unchanged)
        union = frozenset().union(*sets)
        if union != frozenset(range(NUM_ACTIONS)) or sum(len(s) for s in sets) != NUM_ACTIONS:
            raise ValueError(
                "A_ic, A_dc and A_uc must partition the actions 0..8, got "
                f"increase={sorted(self.increase)}, decrease={sorted(self.decrease)}, "
                f"unchanged={sorted(self.unchanged)}"
            )

    def mask(self, which: str) -> NDArray[np.bool_]:
        """Boolean mask of shape (9,) of the subset ``which`` in {increase, decrease, unchanged}."""
        if which not in ("increase", "decrease", "unchanged"):
            raise ValueError(f"unknown subset {which!r}: choose increase, decrease or unchanged")
        m = np.zeros(NUM_ACTIONS, dtype=bool)
        m[list(getattr(self, which))] = True
        return m
