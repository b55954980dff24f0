import numpy as np
import pytest

from sfdqn.actions import ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.dataset import OfflineDataset, synthetic_action_subsets, synthetic_dataset
from sfdqn.metrics import (
    band_class,
    behaviour_precision,
    class_precision,
    constant_precision,
    oracle_precision,
    paper_good_actions,
    precision,
    random_precision,
)

SUBSETS = ActionSubsets(increase={5, 7, 8}, decrease={0, 1, 3}, unchanged={2, 4, 6})


def test_band_classes_inclusive_ends():
    np.testing.assert_array_equal(band_class([19.9, 20, 30, 40, 40.1]), [0, 1, 1, 1, 2])


def test_paper_good_actions_by_band():
    good = paper_good_actions([10.0, 30.0, 50.0], SUBSETS, RewardConfig())
    np.testing.assert_array_equal(np.flatnonzero(good[0]), [5, 7, 8])  # below: A_ic
    np.testing.assert_array_equal(np.flatnonzero(good[1]), [2, 4, 6])  # inside: A_uc
    np.testing.assert_array_equal(np.flatnonzero(good[2]), [0, 1, 3])  # above: A_dc


def test_precision_hand_computed():
    good = paper_good_actions([10.0, 30.0, 50.0, 50.0], SUBSETS)
    # state 0 picks 8 (good), 1 picks 5 (bad), 2 picks 0 (good), 3 picks 4 (bad) -> 2/4
    assert precision([8, 5, 0, 4], good) == 0.5
    np.testing.assert_array_equal(
        class_precision([8, 5, 0, 4], good, band_class([10.0, 30.0, 50.0, 50.0])), [1.0, 0.0, 0.5]
    )


def test_random_and_oracle_precision_hand_computed():
    good = np.zeros((4, 9), bool)
    good[0, :3] = True  # 3 good actions
    good[1, :] = True  # 9
    good[2, 4] = True  # 1
    # state 3 has none
    assert random_precision(good) == pytest.approx((3 + 9 + 1 + 0) / 4 / 9)
    assert oracle_precision(good) == 0.75
    # action 0 is good in states 0 and 1, action 4 in states 1 and 2: best constant 2/4
    assert constant_precision(good) == 0.5
    with pytest.raises(ValueError, match="empty"):
        constant_precision(np.zeros((0, 9), bool))
    # a random policy's empirical precision approaches the expectation
    rng = np.random.default_rng(0)
    tiled = np.tile(good, (5000, 1))
    assert precision(rng.integers(0, 9, len(tiled)), tiled) == pytest.approx(13 / 36, abs=0.01)


def test_behaviour_precision_uses_the_frame_of_s():
    ds = synthetic_dataset(200, np.random.default_rng(0))
    good = paper_good_actions(ds.contact_rates, synthetic_action_subsets())
    manual = np.mean([good[o, a] for o, a in zip(ds.obs_index, ds.action, strict=True)])
    assert behaviour_precision(ds, good) == pytest.approx(manual)
    assert isinstance(ds, OfflineDataset)


def test_bad_inputs():
    good = paper_good_actions([10.0], SUBSETS)
    with pytest.raises(ValueError, match="bool array of shape"):
        precision([0], good.astype(int))
    with pytest.raises(ValueError, match=r"lie in 0\.\.8"):
        precision([9], good)
    with pytest.raises(ValueError, match="empty"):
        precision(np.zeros(0, int), np.zeros((0, 9), bool))


def test_curve_summary_hand_computed():
    from sfdqn.metrics import curve_summary

    steps = np.array([100, 200, 300, 400])
    s = curve_summary(steps, [0.2, 0.78, 0.8, 0.6], reach_fraction=0.95, tail_fraction=0.5)
    assert (s.peak_precision, s.peak_step, s.reach_step) == (0.8, 300, 200)
    assert s.final_mean == pytest.approx(0.7)
    assert s.final_std == pytest.approx(0.1)
    assert s.volatility == pytest.approx(0.2)
    with pytest.raises(ValueError, match="NaN"):
        curve_summary(steps, [0.1, np.nan, 0.2, 0.3])
