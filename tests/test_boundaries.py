"""sfdqn.experiments.boundaries: a policy's learned band edges along ContactRate, by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sfdqn.actions import ActionSubsets
from sfdqn.experiments.boundaries import action_classes, switch_points

PAPER = ActionSubsets(
    increase=frozenset({6, 7, 8}), decrease=frozenset({0, 1, 2}), unchanged=frozenset({3, 4, 5})
)


def test_classes_by_hand():
    np.testing.assert_array_equal(action_classes([6, 3, 0, 8, 5, 1], PAPER), [0, 1, 2, 0, 1, 2])
    with pytest.raises(ValueError, match=r"0\.\.8"):
        action_classes([9], PAPER)
    with pytest.raises(TypeError, match="integers"):
        action_classes([0.5], PAPER)
    with pytest.raises(TypeError, match="ActionSubsets"):
        action_classes([0], None)


def test_a_clean_rule_is_found_midway():
    # increase below 25, unchanged in [25, 35], decrease above: cuts midway between neighbours
    rates = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    sw = switch_points(rates, [6, 6, 3, 0, 0], PAPER)
    assert sw.lower == 25.0
    assert sw.upper == 35.0
    assert sw.agreement == 1.0


def test_the_paper_band_rule_and_a_policy_that_never_moves():
    rates = np.array([15.0, 25.0, 35.0, 45.0])
    never = switch_points(rates, [4, 4, 4, 4], PAPER)
    assert never.lower is None
    assert never.upper is None
    assert never.agreement == 1.0
    always_up = switch_points(rates, [7, 7, 7, 7], PAPER)
    assert always_up.lower == 46.0  # beyond the largest rate
    assert always_up.upper is None


def test_a_noisy_policy_gets_the_threshold_of_fewest_disagreements():
    # one "increase" at 30 among unchanged: the best cut stays at 15 (one disagreement)
    rates = np.array([10.0, 20.0, 30.0, 40.0])
    sw = switch_points(rates, [6, 3, 6, 3], PAPER)
    assert sw.lower in (15.0, 35.0)  # both cuts leave one state wrong: the middle of the run
    assert sw.agreement == 0.75


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="shape"):
        switch_points([1.0, 2.0], [0], PAPER)
    with pytest.raises(ValueError, match="NaN"):
        switch_points([np.nan], [0], PAPER)
    with pytest.raises(ValueError, match="non-empty"):
        switch_points([], [], PAPER)


@settings(max_examples=50, deadline=None)
@given(
    lo=st.floats(5, 30),
    width=st.floats(1, 30),
    rates=st.lists(st.floats(0, 80), min_size=2, max_size=60),
)
def test_a_threshold_policy_is_reproduced(lo, width, rates):
    """A policy that is itself two thresholds is read back without a disagreement."""
    r = np.array(rates)
    hi = lo + width
    actions = np.where(r < lo, 6, np.where(r > hi, 0, 3))
    sw = switch_points(r, actions, PAPER)
    assert sw.agreement == 1.0
    if sw.lower is not None:
        assert np.all((r < sw.lower) == (actions == 6))
    if sw.upper is not None:
        assert np.all((r > sw.upper) == (actions == 0))
