"""The settings of the studies that :class:`sfdqn.presets.ReproduceConfig` composes. Chapters 6, 9.

A leaf: it imports no study, so that the presets (which hold these settings) and the studies
(which read the presets) import it without a circle. Each class is re-exported under its old
address: :class:`CeilingConfig` from :mod:`sfdqn.experiments.ceiling` (with the truncation bound
of its rollouts, :func:`truncation_bound`), :class:`BandProbeConfig` from
:mod:`sfdqn.experiments.band_probe`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sfdqn.config import check_ints, check_reals, check_tuple

__all__ = ["BandProbeConfig", "CeilingConfig", "truncation_bound"]


# ------------------------------------------------------------------------ the truncation
def _check_gamma(gamma: Any) -> float:
    if isinstance(gamma, bool) or not isinstance(gamma, int | float | np.integer | np.floating):
        raise TypeError(f"gamma must be a real number, got {gamma!r}")
    if not 0.0 <= float(gamma) < 1.0:
        raise ValueError(f"gamma must lie in [0, 1) for a finite bound, got {gamma}")
    return float(gamma)


def _check_count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be at least {low}, got {value}")
    return int(value)


def truncation_bound(gamma: float, horizon: int, r_max: float) -> float:
    r"""Largest error of a return cut after H rewards: :math:`\gamma^H r_{max} / (1 - \gamma)`.

    With rewards in ``[0, r_max]`` the rewards from step H on add at most
    :math:`\sum_{t \ge H} \gamma^t r_{max}`, so :math:`0 \le Q - Q_H \le` this bound.
    """
    gamma = _check_gamma(gamma)
    horizon = _check_count("horizon", horizon, 0)
    if not math.isfinite(r_max) or r_max < 0:
        raise ValueError(f"r_max must be finite and non-negative, got {r_max}")
    return gamma**horizon * float(r_max) / (1.0 - gamma)


# -------------------------------------------------- the lookahead estimate (chapter 9)
@dataclass(frozen=True)
class CeilingConfig:
    """Settings of :func:`~sfdqn.experiments.ceiling.ceiling_study`. Chapter 9.

    Attributes:
        gamma: Discount of Eq. 3. Assumption: 0.9, the discount the networks learn with
            (:class:`sfdqn.dqn.DQNConfig`; the paper gives none), because the ceiling is that
            of the same objective.
        horizon: Rewards summed per rollout, H (the first action's included). Assumption: 59,
            because it is the smallest H with a truncation bound
            ``gamma^H r_max / (1 - gamma) <= 0.2`` at gamma = 0.9 and r_max = 10
            (:func:`sfdqn.experiments.ceiling.horizon_for_bound`): a fiftieth of one in-band
            reward, five times below ``eps``.
        rollouts: Rollouts per (state, action), K, with K different camera-noise streams shared
            by the 9 actions of a state. Assumption: 2, because it is the fewest that give a
            standard error, and a rollout of 59 steps costs about 0.2 s on one core (the
            common random numbers keep the gaps between actions precise).
        states_per_class: States drawn from D_test's distinct states below, in and above the
            band (fewer when a class has fewer). Assumption: (3, 10, 3), because the band is
            where Eq. 2 and the paper's rule can disagree (outside it both want the moves
            towards the band), and 16 states keep the companion study at about 90 s on one
            core (measured: 0.18 to 0.24 s per state, action and rollout, i.e. 3.2 to 4.4 s
            per state, plus 13 to 14 s to collect the dataset again). Class results are
            weighted back by D_test's class shares.
        eps: An action is Eq. 2-greedy (:func:`sfdqn.experiments.ceiling.strict_good`) when its Q is
            within ``eps`` of the state's best. Assumption: 1.0, a tenth of one in-band reward (Eq.
            2's 10): the value of one reward at least 22 steps ahead (0.9^22 x 10 < 1), far above
            the truncation bound (0.2) and the Monte-Carlo error of the gaps, so that actions a
            learner could not tell apart from a finite dataset count as ties.
        subset_seed: Seed of the random choice of test states.
        rollout_seed: Seed of the rollouts' camera-noise generators (one per state and rollout,
            named by the state's frame, so a state's rollouts do not depend on the subset).
        target_precision: The precision of
            :func:`sfdqn.experiments.ceiling.share_for_precision`. The paper's "80 %"
            (abstract, Sec. V-B), read as :class:`sfdqn.claims.ClaimConfig` reads it.
        gap_edges: Edges of the histogram of in-band Q gaps; the last bin is open above.
            Assumption: fine edges below eps (0.2, 0.5), then steps of about x2 up to two
            in-band rewards (20), because the question is which gaps are ties.
    """

    gamma: float = 0.9
    horizon: int = 59
    rollouts: int = 2
    states_per_class: tuple[int, int, int] = (3, 10, 3)
    eps: float = 1.0
    subset_seed: int = 0
    rollout_seed: int = 0
    target_precision: float = 0.8
    gap_edges: tuple[float, ...] = (0.0, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)

    def __post_init__(self) -> None:
        check_reals(self, "gamma", low=0.0, high=1.0, high_open=True)
        check_ints(self, "horizon", low=1)
        check_ints(self, "rollouts", low=2)
        check_tuple(self, "states_per_class", "int", length=3, low=0)
        if sum(self.states_per_class) < 1:
            raise ValueError("CeilingConfig.states_per_class must ask for at least one state")
        check_reals(self, "eps", low=0.0)
        check_ints(self, "subset_seed", "rollout_seed", low=0)
        check_reals(self, "target_precision", low=0.0, high=1.0, low_open=True)
        check_tuple(self, "gap_edges", "real", min_length=2, low=0.0)
        if np.any(np.diff(self.gap_edges) <= 0):
            raise ValueError(
                f"CeilingConfig.gap_edges must increase strictly, got {self.gap_edges}"
            )

    def truncation_bound(self, r_max: float = 10.0) -> float:
        """:func:`truncation_bound` of this gamma and horizon (r_max: Eq. 2's 10)."""
        return truncation_bound(self.gamma, self.horizon, r_max)

    @classmethod
    def smoke(cls) -> CeilingConfig:
        """One state per class and 8-step rollouts, for tests (bound 43: not a ceiling)."""
        return cls(horizon=8, states_per_class=(1, 1, 1))


# ------------------------------------------------------------ the band probe (chapter 6)
@dataclass(frozen=True)
class BandProbeConfig:
    """The supervised training of the band probe. Chapter 6.

    :func:`sfdqn.experiments.band_probe.band_class_probe` reads it.

    Attributes:
        steps: Gradient steps. Assumption: 3,000, about 190,000 sampled states, many passes
            over D_train's states for a 3-class label.
        batch_size: States per gradient step, drawn with replacement. Assumption: 64, a usual
            minibatch for a small CNN.
        lr: Adam's learning rate. Assumption: 1e-3, Adam's usual rate for fixed labels (ten
            times the paper's 1e-4 for bootstrapped TD targets).
    """

    steps: int = 3_000
    batch_size: int = 64
    lr: float = 1e-3

    def __post_init__(self) -> None:
        check_ints(self, "steps", "batch_size", low=1)
        check_reals(self, "lr", low=0.0, low_open=True)

    @classmethod
    def smoke(cls) -> BandProbeConfig:
        """A tenth of the steps, for tests and ``SFDQN_PRESET=smoke`` notebooks."""
        return cls(steps=300)
