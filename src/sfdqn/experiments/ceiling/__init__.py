r"""The lookahead estimate on D_test (the "ceiling" study): what Eq. 2's greedy policy picks.

SFDQN learns Q(s, a) of Eq. 3 with the reward of Eq. 2 (10 when the ContactRate of s', Eq. 1, is
in the band [cr_min, cr_max] = [20, 40] of Sec. IV-C, else 0) and is judged by the precision of
Sec. V-B: below the band the actions of A_ic are good, inside it those of A_uc, above it those
of A_dc (:func:`sfdqn.metrics.paper_good_actions`). The two need not agree: inside the band Eq. 2
pays every action that keeps ContactRate in the band, not only the "unchanged" ones. This module
asks the simulator itself what a perfect learner of Eq. 2 would do on the states of D_test:

* :func:`rollout_q`: a Monte-Carlo estimate of Q(s, a) from the exact simulator state, the first
  action ``a`` followed by a near-optimal controller (the one-step oracle of chapter 7,
  :class:`sfdqn.following.OracleController`) for ``horizon`` steps in all,

  .. math:: Q_H(s, a) = r(s, a) + \sum_{t=1}^{H-1} \gamma^t r_t ,

  averaged over rollouts that differ in the camera noise only (the env's random generator);
  unsafe contact (termination) ends a rollout and pays nothing after it. Since
  :math:`0 \le r \le r_{max}`, the truncation error is bounded,
  :math:`0 \le Q - Q_H \le \gamma^H r_{max} / (1 - \gamma)` (:func:`truncation_bound`).
  With the oracle as the follow-up this is the value of that controller, a lower bound of
  :math:`Q^\star`; where the oracle is optimal from s' on (it aims at cr_ideal, the middle of
  the band) it is :math:`Q^\star` itself up to the bound.
* :func:`q_table_for_states`: that Q for every action of every state of a list of snapshots,
  with the same rollout generators for the 9 actions of a state (common random numbers), so
  that the gaps between the actions carry little Monte-Carlo noise.
* :func:`strict_good`: the Eq. 2-greedy actions, ``Q(s, a) >= max_a Q(s, a) - eps``.
* :func:`tie_break_hits`: the paper precision of the Eq. 2-greedy policy when its near-ties are
  broken uniformly, at best, or at worst.
* :func:`share_for_precision`: the in-band share of test states at which a policy perfect
  outside the band and Eq. 2-greedy inside it reaches a precision target (the paper's 80 %).
* :func:`ceiling_study`: all of it on a seeded random subset of D_test's distinct states, whose
  exact simulator states are recovered by collecting Algorithm 1's dataset again with a hook
  (:func:`sfdqn.behaviour.collect`'s ``on_frame``) and checked byte for byte against it.
* :func:`lookahead_study`: the same on a larger sample (500 states), ``sfdqn lookahead``, stored
  apart (:func:`stored_lookahead`).
"""

from __future__ import annotations

from sfdqn.experiments.ceiling.config import (
    CEILING_VERSION,
    TIES_VERSION,
    CeilingConfig,
    horizon_for_bound,
    truncation_bound,
)
from sfdqn.experiments.ceiling.greedy import (
    ShareSolve,
    TieBreakHits,
    class_summary,
    in_band_gaps,
    share_for_precision,
    strict_good,
    tie_break_hits,
)
from sfdqn.experiments.ceiling.lookahead import (
    LOOKAHEAD_FILE,
    LookaheadConfig,
    lookahead_study,
    stored_lookahead,
)
from sfdqn.experiments.ceiling.reading import (
    ceiling_cost,
    ceiling_findings,
    ceiling_tables,
    lookahead_interval,
    more_states_findings,
    open_tie_bracket,
    open_tie_span,
    open_tie_words,
)
from sfdqn.experiments.ceiling.result import (
    CeilingCost,
    CeilingResult,
    CeilingState,
    ClassScores,
    InBandGaps,
    MonteCarlo,
    ShareForTarget,
    ShareSolveRecord,
    TieBreaks,
)
from sfdqn.experiments.ceiling.rollouts import (
    QEstimate,
    RolloutQ,
    q_table_for_states,
    rollout_q,
    rollout_rng_states,
)
from sfdqn.experiments.ceiling.study import (
    RECOLLECTED_ARRAYS,
    ceiling_study,
    recollect,
    recollect_snapshots,
    select_states,
    split_frame_origins,
)

__all__ = [
    "CEILING_VERSION",
    "LOOKAHEAD_FILE",
    "RECOLLECTED_ARRAYS",
    "TIES_VERSION",
    "CeilingConfig",
    "CeilingCost",
    "CeilingResult",
    "CeilingState",
    "ClassScores",
    "InBandGaps",
    "LookaheadConfig",
    "MonteCarlo",
    "QEstimate",
    "RolloutQ",
    "ShareForTarget",
    "ShareSolve",
    "ShareSolveRecord",
    "TieBreakHits",
    "TieBreaks",
    "ceiling_cost",
    "ceiling_findings",
    "ceiling_study",
    "ceiling_tables",
    "class_summary",
    "horizon_for_bound",
    "in_band_gaps",
    "lookahead_interval",
    "lookahead_study",
    "more_states_findings",
    "open_tie_bracket",
    "open_tie_span",
    "open_tie_words",
    "q_table_for_states",
    "recollect",
    "recollect_snapshots",
    "rollout_q",
    "rollout_rng_states",
    "select_states",
    "share_for_precision",
    "split_frame_origins",
    "stored_lookahead",
    "strict_good",
    "tie_break_hits",
    "truncation_bound",
]
