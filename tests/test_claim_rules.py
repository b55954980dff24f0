"""The claim rules and the metric each claim reads, pinned; their history cannot drift from them.

A change of a rule value, a metric or a rule makes a test here fail until both this file and
``sfdqn.claims.RULE_HISTORY`` record it: the history is a list of literal records, and the rule the
code applies now must read as its newest record.
"""

import re
from dataclasses import asdict, fields
from itertools import pairwise

import pytest

from sfdqn.assumptions import field_docs
from sfdqn.claims import (
    CLAIMS,
    RULE_HISTORY,
    ClaimRules,
    RuleChange,
    history_problems,
    rule_history_table,
    rules_table,
)

PINNED_RULE_VALUES = {
    "peak_tolerance": 0.02,
    "peak_window": (2_500, 7_500),
    "precision_tolerance": 0.05,
    "stable_after": 5_000,
    "even_ratio": 1.25,
    "speed_drop": 0.2,
    "precision_target": 0.8,
    "max_share": 0.8,
    "membrane_rate": 20.0,
    "final_evaluations": 10,
    "confidence": 0.95,
    "n_resamples": 10_000,
}

PINNED_METRICS = {
    "precision": "paper precision on D_test (Sec. V-B), final: mean of the last 10 evaluations "
    "of each seed; mean over seeds",
    "peak": "step of the peak of the mean paper-precision curve over seeds: its first evaluation "
    "within 0.02 of its maximum",
    "theoretical_maximum": "final paper precision (mean of the last 10 evaluations of each seed) "
    "/ the paper metric's ceiling (the share of D_test states that have a proper action, "
    "100 % where every state has its class of proper actions); mean over seeds",
    "theoretical_maximum_true": "final true precision (mean of the last 10 evaluations of each "
    "seed) / the true metric's ceiling (the share of D_test states where some action is truly "
    "good); mean over seeds",
    "stability": "per seed, the standard deviation of the paper precision over the evaluations "
    "after step 5,000 (the second half of a shorter run); shallow minus deep, mean over seeds",
    "even_actions": "action counts of the dataset: most / least frequent action",
    "no_high_contact": "dataset states with ContactRate above 300",
    "wood_surface": "closed loop on the plank surface: share of steps in band per world seed "
    "(mean over the policy seeds), paired by world seed with random, the behaviour policy and the "
    "proportional controller",
    "velocity_bound": "share of steps in band on the sine surface at the slowest and the fastest "
    "base speed, mean over world seeds; the SFDQN controllers",
    "velocity_bound_untrained": "share of steps in band on the sine surface at the slowest and "
    "the fastest base speed, mean over world seeds; the proportional controller and the one-step "
    "oracle (the same action step, no training)",
    "membrane": "ContactRate of real frames without contact after the largest sideways shift of "
    "the membrane (gain 1), against the stale background",
    "real_robot": "none: the companion simulates the robot and the sensor",
}

PINNED_RULES = {
    "precision": "reproduced when the 95% bootstrap interval over seeds overlaps 0.80 ± 0.05; "
    "with one seed, when the value lies in that range",
    "peak": "reproduced when the 95% bootstrap interval over seeds (seeds resampled, mean curve "
    "recomputed) overlaps [2,500, 7,500] steps; with one seed, when the step lies in that range",
    "theoretical_maximum": "reproduced when the 95% bootstrap interval over seeds reaches above "
    "0.80 (its upper end is above it); with one seed, when the value is above 0.80",
    "theoretical_maximum_true": "reproduced when the 95% bootstrap interval over seeds reaches "
    "above 0.80 (its upper end is above it); with one seed, when the value is above 0.80",
    "stability": "reproduced when the 95% bootstrap interval of the difference (each model's "
    "seeds resampled on their own) lies above 0; with one seed of a model, when the difference is "
    "above 0",
    "even_actions": "reproduced when the most frequent action is taken at most 1.25 times as "
    "often as the least frequent; one dataset, no interval",
    "no_high_contact": "reproduced when there are none; one dataset, no interval",
    "wood_surface": "reproduced when the 95% paired bootstrap intervals over world seeds of its "
    "share in band minus random's and minus the behaviour policy's both lie above 0; the "
    "difference to the proportional controller is reported, not judged; with one world seed, "
    "when both differences are above 0",
    "velocity_bound": "reproduced when the share at the fastest base speed is at least 0.2 below "
    "the share at the slowest; the results hold means over world seeds only, no interval",
    "velocity_bound_untrained": "reproduced when the share at the fastest base speed is at least "
    "0.2 below the share at the slowest; the results hold means over world seeds only, no "
    "interval",
    "membrane": "reproduced when it is at least 20 (such a frame would count as contact); one "
    "measurement, no interval",
    "real_robot": "not testable in simulation",
}

PINNED_PLACES = {
    "precision": ("about 80 %", "abstract, Sec. V-B"),
    "peak": ("5,000 steps", "Sec. V-B, Fig. 7"),
    "theoretical_maximum": ("more than 80 %", "Sec. VI"),
    "theoretical_maximum_true": ("more than 80 %", "Sec. VI"),
    "stability": ("deep more stable", "Sec. V-B"),
    "even_actions": ("even", "Sec. V-A, Fig. 6"),
    "no_high_contact": ("none", "Sec. V-A"),
    "wood_surface": ("qualitative", "Sec. V-C"),
    "velocity_bound": ("qualitative", "Sec. V-C"),
    "velocity_bound_untrained": ("qualitative", "Sec. V-C"),
    "membrane": ("qualitative", "Sec. V-D"),
    "real_robot": ("real robot", "Sec. IV"),
}

READINGS = {"theoretical_maximum_true", "velocity_bound_untrained"}


def test_rule_values_are_pinned():
    assert asdict(ClaimRules()) == PINNED_RULE_VALUES


def test_the_metric_of_each_claim_is_pinned():
    assert {c.key: c.metric_for() for c in CLAIMS} == PINNED_METRICS


def test_the_rule_of_each_claim_is_pinned():
    assert {c.key: c.rule_for() for c in CLAIMS} == PINNED_RULES


def test_the_paper_words_and_places_are_pinned():
    assert {c.key: (c.paper, c.where) for c in CLAIMS} == PINNED_PLACES


def test_alternative_readings_are_labelled():
    for c in CLAIMS:
        assert c.claim.startswith("reading:") == (c.key in READINGS), c.key


def test_every_rule_value_is_an_assumption_with_a_reason():
    docs = field_docs(ClaimRules)
    assert set(docs) == {f.name for f in fields(ClaimRules)}
    for name, text in docs.items():
        assert "Assumption" in text, name


def test_the_newest_history_entry_of_each_claim_is_its_rule_now():
    keys = [c.key for c in CLAIMS]
    assert len(set(keys)) == len(keys)
    live = {c.key: c.rule_for(ClaimRules()) for c in CLAIMS}
    assert history_problems(RULE_HISTORY, live) == []


def test_a_rule_changed_without_a_record_is_found():
    first = RuleChange("2026-01-01", "abcdef0", "x", "(none: first written)", "rule a", "first")
    second = RuleChange("2026-01-02", "abcdef1", "x", "rule a", "rule b", "changed")
    assert history_problems((first, second), {"x": "rule b"}) == []
    (unrecorded,) = history_problems((first, second), {"x": "rule c"})
    assert unrecorded.startswith("x: the rule now differs from its newest record (abcdef1)")
    assert history_problems((first,), {"x": "rule a", "y": "rule"}) == ["y: the rule has no record"]
    assert history_problems((first,), {}) == ["x: records of no rule the code has"]
    broken = RuleChange("2026-01-02", "abcdef1", "x", "rule z", "rule a", "changed")
    assert history_problems((first, broken), {"x": "rule a"}) == [
        "x: the record of abcdef1 starts from another rule",
        "x: the record of abcdef1 changes nothing",
    ]
    assert history_problems((second, first), {"x": "rule a"})[-1] == (
        "the records are not in date order"
    )


def test_a_record_is_literal_text():
    with pytest.raises(ValueError, match="placeholder"):
        RuleChange("2026-01-01", "abcdef0", "x", "(none: first written)", "{model} rule", "why")
    with pytest.raises(ValueError, match="date"):
        RuleChange("15.12.2026", "abcdef0", "x", "(none: first written)", "rule", "why")
    with pytest.raises(ValueError, match="commit"):
        RuleChange("2026-12-15", "(this commit)", "x", "(none: first written)", "rule", "why")
    with pytest.raises(ValueError, match="why"):
        RuleChange("2026-12-15", "abcdef0", "x", "(none: first written)", "rule", " ")


def test_history_rows_name_the_claims_without_placeholders():
    for row in rule_history_table() + rules_table():
        for value in row.values():
            assert "{" not in value, row
            assert "}" not in value, row
    titles = {c.key: c.title for c in CLAIMS}
    for c in CLAIMS:
        if "{" not in c.claim:
            assert c.title == c.claim, c.key
        assert c.title.startswith("reading:") == (c.key in READINGS), c.key
    assert titles["precision"] == "shallow and deep model: share of proper actions"
    rows = rule_history_table()
    assert rows[0]["claim"] == titles["precision"]


def test_each_change_starts_from_the_rule_before():
    for key in {h.claim for h in RULE_HISTORY}:
        entries = [h for h in RULE_HISTORY if h.claim == key]
        first = entries[0].old_rule
        assert first == "(none: first written)" or first.startswith("(part of "), key
        for before, after in pairwise(entries):
            assert after.old_rule == before.new_rule, key
            assert after.new_rule != before.new_rule, key


def test_history_is_dated_and_ordered():
    dates = [h.date for h in RULE_HISTORY]
    assert all(re.fullmatch(r"\d{4}-\d{2}-\d{2}", d) for d in dates)
    assert dates == sorted(dates)
    for h in RULE_HISTORY:
        assert h.why.strip()
        assert re.fullmatch(r"[0-9a-f]{7}", h.commit), h.commit
    # the two rules changed after they were first written, and back
    commits = {(h.commit, h.claim) for h in RULE_HISTORY}
    assert ("c65a545", "theoretical_maximum") in commits
    assert ("9ddafd7", "velocity_bound") in commits


def test_tables_for_the_book():
    rows = rules_table()
    assert [r["key"] for r in rows] == [c.key for c in CLAIMS]
    assert rows[0]["rule"] == PINNED_RULES["precision"]
    history = rule_history_table()
    assert len(history) == len(RULE_HISTORY)
    assert list(history[0]) == ["date", "commit", "claim", "old rule", "new rule", "why"]
