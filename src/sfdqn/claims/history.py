"""The history of every claim rule: literal records of each rule's text as it was written.

Each change of a claim's rule since it was first written is a :class:`RuleChange`: its date,
its commit, the rule's words before and after, as they read on that day, and the reason. The
records are typed as written then, never generated from today's code, so a test can compare the
rule the code applies now with the last record (:func:`history_problems`): a rule changed without
a record fails it. The goal for real frames keeps its own history in the same form
(:data:`sfdqn.experiments.transfer.TRANSFER_RULE_HISTORY`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise

from sfdqn.claims.rules import BY_KEY

__all__ = ["FIRST_WRITTEN", "RULE_HISTORY", "RuleChange", "history_problems", "rule_history_table"]

FIRST_WRITTEN = "(none: first written)"
"""The ``old_rule`` of a rule's first record."""


@dataclass(frozen=True)
class RuleChange:
    """One change of a claim's rule (or its first writing), with the reason.

    Attributes:
        date: Date of the change, ISO 8601 (``YYYY-MM-DD``).
        commit: Short hash (7 hex digits) of the commit that made it.
        claim: Key of the claim in :data:`sfdqn.claims.rules.CLAIMS`, or the name of a goal.
        old_rule: The rule before, as it read then (:data:`FIRST_WRITTEN` for the first record,
            or "(part of ...)" for a rule split off another).
        new_rule: The rule after, as it read then, with the values of the day.
        why: The reason for the change.
    """

    date: str
    commit: str
    claim: str
    old_rule: str
    new_rule: str
    why: str

    def __post_init__(self) -> None:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", self.date):
            raise ValueError(f"a rule change's date must read YYYY-MM-DD, got {self.date!r}")
        if not re.fullmatch(r"[0-9a-f]{7}", self.commit):
            raise ValueError(f"a rule change's commit must be 7 hex digits, got {self.commit!r}")
        for name in ("claim", "old_rule", "new_rule", "why"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"a rule change's {name} must be non-empty text, got {value!r}")
            if "{" in value or "}" in value:
                raise ValueError(f"a rule change's {name} holds a placeholder: {value!r}")


RULE_HISTORY: tuple[RuleChange, ...] = (
    RuleChange(
        "2026-12-14",
        "891ba08",
        "precision",
        "(none: first written)",
        "reproduced when the final paper precision (the mean of the last 10 evaluations, the "
        "seeds pooled) is within 0.05 of 0.8; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "peak",
        "(none: first written)",
        "reproduced when the step of the peak of the mean curve over seeds (its first "
        "evaluation within 0.02 of its maximum) lies in [2,500, 7,500]; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "theoretical_maximum",
        "(none: first written)",
        "reproduced when the final paper precision divided by references['oracle'] (the share "
        "of test states with a truly good action) is above 0.8; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "stability",
        "(none: first written)",
        "reproduced when the mean over seeds of the standard deviation of the paper precision "
        "after step 5,000 is lower for the deep model than for the shallow one; point estimates",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "even_actions",
        "(none: first written)",
        "reproduced when the most frequent action is taken at most 1.25 times as often as the "
        "least frequent; one dataset, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "no_high_contact",
        "(none: first written)",
        "reproduced when there are none; one dataset, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "wood_surface",
        "(none: first written)",
        "judged on the first SFDQN controller by name: reproduced when its mean share of steps "
        "in band on the plank is above random's; point estimates",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "velocity_bound",
        "(none: first written)",
        "judged on the first SFDQN controller by name: reproduced when its share in band at the "
        "fastest base speed is at least 0.2 below the share at the slowest",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "membrane",
        "(none: first written)",
        "reproduced when it is at least 20 (such a frame would count as contact); one "
        "measurement, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "real_robot",
        "(none: first written)",
        "not testable in simulation",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "c65a545",
        "theoretical_maximum",
        "reproduced when the final paper precision divided by references['oracle'] (the share "
        "of test states with a truly good action) is above 0.8; point estimate",
        "reproduced when the final true precision divided by references['oracle'] is above "
        "0.8; point estimate",
        "The commit gives no reason beyond its title ('theoretical maximum judged on the true "
        "precision'). references['oracle'] is the true metric's ceiling, so the first rule "
        "divided one metric by the other's maximum; the change put both on the true metric by "
        "changing the numerator, and so judged a number the paper never reported.",
    ),
    RuleChange(
        "2026-12-14",
        "538c5cd",
        "wood_surface",
        "judged on the first SFDQN controller by name: reproduced when its mean share of steps "
        "in band on the plank is above random's; point estimates",
        "judged on every SFDQN controller: reproduced when its mean share of steps in band on "
        "the plank is above both random's and the behaviour policy's; point estimates",
        "No reason given (a commit about the book and its introduction's table); each SFDQN "
        "model got its own row, and the behaviour policy became a second reference.",
    ),
    RuleChange(
        "2026-12-14",
        "538c5cd",
        "velocity_bound",
        "judged on the first SFDQN controller by name: reproduced when its share in band at the "
        "fastest base speed is at least 0.2 below the share at the slowest",
        "judged on every SFDQN controller: reproduced when its share in band at the fastest "
        "base speed is at least 0.2 below the share at the slowest",
        "No reason given (a commit about the book and its introduction's table); each SFDQN "
        "model got its own row.",
    ),
    RuleChange(
        "2026-12-14",
        "9ddafd7",
        "velocity_bound",
        "judged on every SFDQN controller: reproduced when its share in band at the fastest "
        "base speed is at least 0.2 below the share at the slowest",
        "judged on every SFDQN controller, the proportional controller and the one-step "
        "oracle: reproduced when its share in band at the fastest base speed is at least 0.2 "
        "below the share at the slowest",
        "The code's comment: the claim is about position-step actions, so it is judged on every "
        "controller that uses them well as well as on SFDQN.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "precision",
        "reproduced when the final paper precision (the mean of the last 10 evaluations, the "
        "seeds pooled) is within 0.05 of 0.8; point estimate",
        "reproduced when the 95% bootstrap interval over seeds overlaps 0.80 ± 0.05; with one "
        "seed, when the value lies in that range",
        "A mean of three seeds with a standard deviation beside it does not say how far the "
        "number could move; the verdict now reads the 95 % bootstrap interval over seeds, and "
        "'final' is taken per seed before the mean.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "peak",
        "reproduced when the step of the peak of the mean curve over seeds (its first "
        "evaluation within 0.02 of its maximum) lies in [2,500, 7,500]; point estimate",
        "reproduced when the 95% bootstrap interval over seeds (seeds resampled, mean curve "
        "recomputed) overlaps [2,500, 7,500] steps; with one seed, when the step lies in that "
        "range",
        "Judged on the interval over seeds, as every headline number.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "theoretical_maximum",
        "reproduced when the final true precision divided by references['oracle'] is above "
        "0.8; point estimate",
        "reproduced when the 95% bootstrap interval over seeds reaches above 0.80 (its upper "
        "end is above it); with one seed, when the value is above 0.80",
        "Back to the paper's metric. Sec. VI's 'theoretical maximum' is the ceiling of the "
        "performance the paper measured, its precision of Sec. V-B, whose ceiling is 1.0 (every "
        "state has a paper-good action): references['oracle_paper']. Commit c65a545 removed the "
        "mixed ratio by changing the numerator, which changed the claim being judged; the "
        "denominator is changed instead. The true-precision ratio stays, labelled as a reading "
        "(theoretical_maximum_true). Judged on the interval over seeds.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "theoretical_maximum_true",
        "(part of theoretical_maximum since c65a545: the final true precision divided by "
        "references['oracle'] is above 0.8; point estimate)",
        "reproduced when the 95% bootstrap interval over seeds reaches above 0.80 (its upper "
        "end is above it); with one seed, when the value is above 0.80",
        "Kept as an alternative reading, in a row of its own, beside the paper's metric.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "stability",
        "reproduced when the mean over seeds of the standard deviation of the paper precision "
        "after step 5,000 is lower for the deep model than for the shallow one; point estimates",
        "reproduced when the 95% bootstrap interval of the difference (each model's seeds "
        "resampled on their own) lies above 0; with one seed of a model, when the difference "
        "is above 0",
        "A comparison of two means of three seeds: the verdict now needs the interval of the "
        "difference to exclude 0.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "wood_surface",
        "judged on every SFDQN controller: reproduced when its mean share of steps in band on "
        "the plank is above both random's and the behaviour policy's; point estimates",
        "reproduced when the 95% paired bootstrap intervals over world seeds of its share in "
        "band minus random's and minus the behaviour policy's both lie above 0; the difference "
        "to the proportional controller is reported, not judged; with one world seed, when both "
        "differences are above 0",
        "Every controller runs on the same world seeds, so the differences are paired and "
        "judged on their intervals. The proportional controller needs no training and shows "
        "what the world allows; the paper does not claim to beat it, so it is reported beside "
        "the verdict, not in it.",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "velocity_bound",
        "judged on every SFDQN controller, the proportional controller and the one-step "
        "oracle: reproduced when its share in band at the fastest base speed is at least 0.2 "
        "below the share at the slowest",
        "reproduced when the share at the fastest base speed is at least 0.2 below the share at "
        "the slowest; the results hold means over world seeds only, no interval",
        "Back to the SFDQN controllers. The paper's claim is about its own system, the trained "
        "network sending position actions (Sec. V-C); a proportional controller or an oracle "
        "with the same action step shows the cause but is not the claim, and since 9ddafd7 "
        "their rows could carry the verdict for a network that showed no bound. They stay as "
        "rows labelled as a reading (velocity_bound_untrained).",
    ),
    RuleChange(
        "2026-12-15",
        "fc86ec6",
        "velocity_bound_untrained",
        "(part of velocity_bound since 9ddafd7)",
        "reproduced when the share at the fastest base speed is at least 0.2 below the share at "
        "the slowest; the results hold means over world seeds only, no interval",
        "The untrained controllers' rows, kept as a labelled reading of the claim.",
    ),
)
"""Every change of a claim's rule, oldest first, each text as written then; the newest entry of
a claim is its rule now (a test compares them). Before fc86ec6 the rules were code without words
(891ba08 to 9ddafd7): their texts were written in fc86ec6, from that code, and are kept as
written there."""


def rule_history_table(history: Sequence[RuleChange] | None = None) -> list[dict[str, str]]:
    """A rule history as rows for the book, oldest first: :data:`RULE_HISTORY` when None.

    A claim's rows name it by its :attr:`~sfdqn.claims.rules.Claim.title`; the goal for real frames
    keeps its own history (:data:`sfdqn.experiments.transfer.TRANSFER_RULE_HISTORY`), whose rows
    name the goal.
    """
    return [
        {
            "date": h.date,
            "commit": h.commit,
            "claim": BY_KEY[h.claim].title if h.claim in BY_KEY else h.claim,
            "old rule": h.old_rule,
            "new rule": h.new_rule,
            "why": h.why,
        }
        for h in (RULE_HISTORY if history is None else history)
    ]


def history_problems(history: Sequence[RuleChange], live: Mapping[str, str]) -> list[str]:
    """What is wrong with a rule history, given the rules the code applies now.

    Args:
        history: The records, oldest first.
        live: Claim key (or goal name) -> the rule's words now.

    Returns:
        One line per problem, empty when none: a live rule without a record or a record of no
        live rule; a newest record whose ``new_rule`` is not the live rule (a rule changed
        without a record); a first record that does not start from :data:`FIRST_WRITTEN` or
        "(part of "; a record whose ``old_rule`` is not the ``new_rule`` before it, or that
        changes nothing; dates out of order.
    """
    problems = []
    keys = {h.claim for h in history}
    problems += [f"{k}: the rule has no record" for k in sorted(set(live) - keys)]
    problems += [f"{k}: records of no rule the code has" for k in sorted(keys - set(live))]
    for key in sorted(keys & set(live)):
        entries = [h for h in history if h.claim == key]
        first = entries[0].old_rule
        if first != FIRST_WRITTEN and not first.startswith("(part of "):
            problems.append(f"{key}: the first record starts from {first!r}")
        for before, after in pairwise(entries):
            if after.old_rule != before.new_rule:
                problems.append(f"{key}: the record of {after.commit} starts from another rule")
            if after.new_rule == before.new_rule:
                problems.append(f"{key}: the record of {after.commit} changes nothing")
        if entries[-1].new_rule != live[key]:
            problems.append(
                f"{key}: the rule now differs from its newest record ({entries[-1].commit}):\n"
                f"  now:      {live[key]}\n  recorded: {entries[-1].new_rule}"
            )
    dates = [h.date for h in history]
    if dates != sorted(dates):
        problems.append("the records are not in date order")
    return problems
