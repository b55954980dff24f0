"""The paper's claims, stated as questions and answered from the results. Chapters 6-8, intro.

Each claim of the paper is one :class:`Claim` in :data:`CLAIMS` (:mod:`sfdqn.claims.rules`): the
paper's words and where it says them, the *metric* the companion reads for it, the *rule* in
words and its *judge*, the same rule applied to the measured value. The values in the rules are
the fields of :class:`ClaimRules`; rules and metrics are first written before their runs,
and every change of a rule since it was first written is a literal :class:`RuleChange` in
:data:`RULE_HISTORY` (:mod:`sfdqn.claims.history`), with its reason. :func:`claims_table`
(:mod:`sfdqn.claims.table`) reads the typed results of :func:`sfdqn.reproduce.reproduce`
(:class:`~sfdqn.experiments.results.Results`) and returns the "paper vs companion" table of the
introduction, every headline number with its bootstrap interval over seeds
(:mod:`sfdqn.intervals`); :func:`holds_under`
(:mod:`sfdqn.claims.holds`) judges the learning-curve claims cell by cell in the conditions map.
"""

from sfdqn.claims.history import RULE_HISTORY, RuleChange, history_problems, rule_history_table
from sfdqn.claims.holds import MAP_CLAIMS, NOT_A_MAP_CLAIM, holds_under
from sfdqn.claims.measures import peak_step, seed_stability, stability
from sfdqn.claims.rules import CLAIMS, VERDICTS, Claim, ClaimRules, rules_table
from sfdqn.claims.table import claims_table

__all__ = [
    "CLAIMS",
    "MAP_CLAIMS",
    "NOT_A_MAP_CLAIM",
    "RULE_HISTORY",
    "VERDICTS",
    "Claim",
    "ClaimRules",
    "RuleChange",
    "claims_table",
    "history_problems",
    "holds_under",
    "peak_step",
    "rule_history_table",
    "rules_table",
    "seed_stability",
    "stability",
]
