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


# --- the action subsets ----------------------------------------------------------------------


def test_classify_actions_hand_built():
    from sfdqn.behaviour import SubsetConfig, classify_actions

    effects = [-10, -9, -1, 0.5, 0, 2.4, 3, 9, 10]  # tol = 0.25 * 10 = 2.5
    s = classify_actions(effects, SubsetConfig(relative_tolerance=0.25))
    assert s.increase == {6, 7, 8}
    assert s.decrease == {0, 1}
    assert s.unchanged == {2, 3, 4, 5}


def test_classify_actions_bad_input():
    from sfdqn.behaviour import classify_actions

    with pytest.raises(ValueError, match="9 finite"):
        classify_actions([1.0] * 8)
    with pytest.raises(ValueError, match="9 finite"):
        classify_actions([np.nan] * 9)


def test_analytic_subsets_at_nominal_pose():
    from sfdqn.behaviour import analytic_penetration_change, classify_actions
    from sfdqn.env import EnvConfig

    env_cfg = EnvConfig()
    arm = env_cfg.arm
    eff = analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, env_cfg.gel_length, arm)
    assert eff[4] == 0.0  # the still action changes nothing
    # joint 3 forward lowers the sensor onto the surface in the nominal pose
    s = classify_actions(eff)
    assert s.increase == {6, 7, 8}
    assert s.decrease == {0, 1, 2}
    assert s.unchanged == {3, 4, 5}


def test_analytic_effect_inverts_on_the_other_side():
    # Sec. V-A: with the arm on the other side of the platform an action's effect inverts.
    # Mirroring the arm (q2 -> -q2, q3 -> -q3, q4 -> -q4) mirrors the pose, so joint 3's
    # forward step now lifts the sensor.
    from dataclasses import replace

    from sfdqn.behaviour import analytic_penetration_change, classify_actions
    from sfdqn.env import EnvConfig

    env_cfg = EnvConfig()
    arm = env_cfg.arm
    mirrored = replace(arm, q2=-arm.q2, q3_nominal=-arm.q3_nominal, q4_nominal=-arm.q4_nominal)
    eff = analytic_penetration_change(
        mirrored.q3_nominal, mirrored.q4_nominal, env_cfg.gel_length, mirrored
    )
    s = classify_actions(eff)
    assert s.increase == {0, 1, 2}
    assert s.decrease == {6, 7, 8}
