"""The lookahead estimate's settings and the truncation of Q (Eq. 3) at a horizon. Chapter 9.

:class:`CeilingConfig` and :func:`truncation_bound` live in the leaf
:mod:`sfdqn.experiments.study_configs` (the presets compose them without importing a study);
they are re-exported here.
"""

from __future__ import annotations

import math

from sfdqn.experiments.study_configs import (
    CeilingConfig,
    _check_count,
    _check_gamma,
    truncation_bound,
)

CEILING_VERSION: int = 2
"""Part of the key of ``ceiling.json``; bump it when the study's arithmetic or output changes.
2: CPU seconds in the cost."""

TIES_VERSION: int = 2
"""Part of the key of a study that refines near-ties (``tie_rollouts`` > 0), beside
:data:`CEILING_VERSION`; bump it when that study's output changes (the book's 16-state key does
not name it). 2: each state's open near-ties stored."""


# ------------------------------------------------------------------------ the truncation
def horizon_for_bound(gamma: float, r_max: float, bound: float) -> int:
    """The smallest horizon H whose :func:`truncation_bound` is at most ``bound``.

    For the book's gamma = 0.9 and Eq. 2's r_max = 10, a bound of 0.2 needs H = 59
    (0.9^59 x 10 / 0.1 = 0.1997; H = 58 gives 0.2219).
    """
    gamma = _check_gamma(gamma)
    if not math.isfinite(bound) or bound <= 0:
        raise ValueError(f"bound must be finite and positive, got {bound}")
    if truncation_bound(gamma, 0, r_max) <= bound:
        return 0
    if gamma == 0.0:
        return 1
    h = max(0, math.ceil(math.log(bound * (1.0 - gamma) / r_max) / math.log(gamma)) - 1)
    while truncation_bound(gamma, h, r_max) > bound:  # exact in floating point
        h += 1
    return h


__all__ = [
    "CEILING_VERSION",
    "TIES_VERSION",
    "CeilingConfig",
    "_check_count",
    "_check_gamma",
    "horizon_for_bound",
    "truncation_bound",
]
