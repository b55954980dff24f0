r"""Algorithm 1's two rules and their alternation: the behaviour policy itself (Sec. III-C).

For ``units_num`` = 1 .. N (counted from 1 as in the algorithm box): when
``units_num % 10 >= 5`` the complete random rule, ``a ~ Uniform(A)``; else the partial random
rule, ``a ~ Uniform(A \ A_ic)`` when ``cr >= cr_ideal`` and ``a ~ Uniform(A \ A_dc)`` below it.

A leaf: the collection in the simulator (:func:`sfdqn.behaviour.collect`), the toy world's
data (:func:`sfdqn.dataset.synthetic_dataset`) and the closed-loop controllers
(:mod:`sfdqn.following`) draw their actions from it. :mod:`sfdqn.behaviour` re-exports every
name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import RewardConfig, check_ints

__all__ = ["BehaviourConfig", "allowed_actions", "select_action", "uses_complete_random_rule"]


@dataclass(frozen=True)
class BehaviourConfig:
    """The alternation of Algorithm 1.

    Attributes:
        period: Length of one partial+complete cycle, units. Algorithm 1: ``units_num % 10``.
        random_from: Units with ``units_num % period >= random_from`` use the complete random
            rule. Algorithm 1: 5.
    """

    period: int = 10
    random_from: int = 5

    def __post_init__(self) -> None:
        check_ints(self, "period", "random_from", low=1)
        if not 0 < self.random_from <= self.period:
            raise ValueError(
                f"BehaviourConfig needs 0 < random_from <= period, got {self.random_from}, "
                f"{self.period}"
            )


def uses_complete_random_rule(units_num: int, cfg: BehaviourConfig = BehaviourConfig()) -> bool:
    """Whether unit ``units_num`` (counted from 1) uses the complete random rule (Algorithm 1)."""
    if isinstance(units_num, bool) or not isinstance(units_num, int | np.integer):
        raise TypeError(f"units_num must be an integer, got {units_num!r}")
    if units_num < 1:
        raise ValueError(f"units_num counts from 1 (Algorithm 1), got {units_num}")
    return units_num % cfg.period >= cfg.random_from


def allowed_actions(
    units_num: int,
    contact_rate: float,
    subsets: ActionSubsets,
    reward_cfg: RewardConfig = RewardConfig(),
    cfg: BehaviourConfig = BehaviourConfig(),
) -> tuple[int, ...]:
    r"""The set Algorithm 1 draws from for this unit, in increasing order.

    Complete random rule: all of A. Partial random rule: ``A \ A_ic`` when
    ``contact_rate >= cr_ideal``, else ``A \ A_dc``.
    """
    if not np.isfinite(contact_rate):
        raise ValueError(f"contact_rate must be finite, got {contact_rate}")
    if uses_complete_random_rule(units_num, cfg):
        return tuple(range(NUM_ACTIONS))
    excluded = subsets.increase if contact_rate >= reward_cfg.cr_ideal else subsets.decrease
    return tuple(a for a in range(NUM_ACTIONS) if a not in excluded)


def select_action(
    units_num: int,
    contact_rate: float,
    subsets: ActionSubsets,
    rng: np.random.Generator,
    reward_cfg: RewardConfig = RewardConfig(),
    cfg: BehaviourConfig = BehaviourConfig(),
) -> int:
    """One action of the behaviour policy (Algorithm 1, lines 6-16).

    Args:
        units_num: Index of the unit being collected, counted from 1.
        contact_rate: ContactRate of the current state s (Eq. 1).
        subsets: A_ic, A_dc, A_uc.
        rng: The source of randomness.
        reward_cfg: The band, for ``cr_ideal``.
        cfg: The alternation of the two rules.

    Returns:
        An action in 0..8, uniform over :func:`allowed_actions`.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    choices = allowed_actions(units_num, contact_rate, subsets, reward_cfg, cfg)
    return int(choices[rng.integers(len(choices))])
