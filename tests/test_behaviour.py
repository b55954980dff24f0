"""Algorithm 1: the behaviour policy's rules (Sec. III-C)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfdqn.actions import ActionSubsets
from sfdqn.behaviour import allowed_actions, select_action, uses_complete_random_rule

SUBSETS = ActionSubsets(increase={0, 1, 2}, decrease={6, 7, 8}, unchanged={3, 4, 5})


def test_alternation_five_and_five():
    # units_num counts from 1: 1-4 partial, 5-9 complete, 10-14 partial, 15-19 complete ...
    rules = [uses_complete_random_rule(n) for n in range(1, 21)]
    assert rules == [False] * 4 + [True] * 5 + [False] * 5 + [True] * 5 + [False]


def test_partial_rule_excludes_the_wrong_subset():
    assert allowed_actions(1, 30.0, SUBSETS) == (3, 4, 5, 6, 7, 8)  # cr >= cr_ideal: no A_ic
    assert allowed_actions(1, 29.9, SUBSETS) == (0, 1, 2, 3, 4, 5)  # cr < cr_ideal: no A_dc
    assert allowed_actions(5, 30.0, SUBSETS) == tuple(range(9))


@given(units_num=st.integers(1, 10_000), cr=st.floats(0, 1000), seed=st.integers(0, 2**32 - 1))
def test_partial_rule_never_picks_excluded(units_num, cr, seed):
    a = select_action(units_num, cr, SUBSETS, np.random.default_rng(seed))
    assert 0 <= a < 9
    if not uses_complete_random_rule(units_num):
        excluded = SUBSETS.increase if cr >= 30.0 else SUBSETS.decrease
        assert a not in excluded


def test_uniform_over_allowed():
    rng = np.random.default_rng(0)
    picks = np.array([select_action(5, 0.0, SUBSETS, rng) for _ in range(9000)])
    counts = np.bincount(picks, minlength=9)
    assert counts.min() > 850  # uniform over 9: 1000 each
    assert counts.max() < 1150


def test_same_seed_same_actions():
    a = [select_action(n, 25.0, SUBSETS, np.random.default_rng(7)) for n in range(1, 50)]
    b = [select_action(n, 25.0, SUBSETS, np.random.default_rng(7)) for n in range(1, 50)]
    assert a == b


@pytest.mark.parametrize(
    ("units_num", "error"), [(0, ValueError), (1.5, TypeError), (True, TypeError)]
)
def test_bad_units_num(units_num, error):
    with pytest.raises(error):
        uses_complete_random_rule(units_num)


def test_bad_rng_and_rate():
    with pytest.raises(TypeError, match="Generator"):
        select_action(1, 10.0, SUBSETS, np.random)
    with pytest.raises(ValueError, match="finite"):
        select_action(1, float("nan"), SUBSETS, np.random.default_rng(0))


def test_subsets_must_partition():
    with pytest.raises(ValueError, match="partition"):
        ActionSubsets(increase={0, 1}, decrease={1, 2}, unchanged={3, 4, 5, 6, 7, 8})
