import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sfdqn.actions import ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.dataset import OfflineDataset, synthetic_action_subsets, synthetic_dataset
from sfdqn.metrics import (
    FINAL_EVALUATIONS,
    Interval,
    band_class,
    behaviour_precision,
    bootstrap_interval,
    chance_corrected,
    class_precision,
    class_shares,
    constant_precision,
    curve_final,
    curve_peak,
    oracle_precision,
    paired_bootstrap_interval,
    paper_good_actions,
    precision,
    precision_decomposition,
    random_precision,
    two_sample_bootstrap_interval,
    weighted_precision,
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


# --- the decomposition over ContactRate classes ---------------------------------------------


def test_class_precision_checks_its_inputs():
    good = paper_good_actions([10.0, 30.0], SUBSETS)
    with pytest.raises(ValueError, match="classes must be integers of shape"):
        class_precision([8, 2], good, [0])
    with pytest.raises(ValueError, match=r"classes must lie in 0\.\.2"):
        class_precision([8, 2], good, [0, 3])
    with pytest.raises(ValueError, match=r"lie in 0\.\.8"):
        class_precision([8, 9], good, [0, 1])
    # a class without states is NaN
    np.testing.assert_array_equal(class_precision([8, 5], good, [0, 0]), [0.5, np.nan, np.nan])


def test_class_shares_hand_computed():
    np.testing.assert_array_equal(class_shares([0, 1, 1, 2]), [0.25, 0.5, 0.25])
    np.testing.assert_array_equal(class_shares([1, 1]), [0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="empty"):
        class_shares(np.zeros(0, int))


def test_precision_decomposition_hand_computed():
    rates = [10.0, 30.0, 50.0, 50.0]
    good = paper_good_actions(rates, SUBSETS)
    # hits 1, 0, 1, 0; classes below, in, above, above
    d = precision_decomposition([8, 5, 0, 4], good, band_class(rates))
    np.testing.assert_array_equal(d.shares, [0.25, 0.25, 0.5])
    np.testing.assert_array_equal(d.class_precision, [1.0, 0.0, 0.5])
    # 0.25 * 1 + 0.25 * 0 + 0.5 * 0.5 = 0.5 = precision
    assert d.precision == 0.5
    assert d.precision == precision([8, 5, 0, 4], good)


def test_weighted_precision_empty_class_adds_nothing():
    assert weighted_precision([0.5, 0.0, 0.5], [0.8, np.nan, 0.4]) == pytest.approx(0.6)
    assert np.isnan(weighted_precision([0.5, 0.25, 0.25], [0.8, np.nan, 0.4]))
    with pytest.raises(ValueError, match="sum to 1"):
        weighted_precision([0.5, 0.5, 0.5], [0.8, 0.1, 0.4])
    with pytest.raises(ValueError, match="shape"):
        weighted_precision([1.0], [0.8])


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_decomposition_equals_precision(n, seed):
    gen = np.random.default_rng(seed)
    good = gen.random((n, 9)) < 0.4
    actions = gen.integers(0, 9, n)
    classes = gen.integers(0, 3, n)
    d = precision_decomposition(actions, good, classes)
    assert d.shares.sum() == pytest.approx(1.0)
    assert d.precision == pytest.approx(precision(actions, good), abs=1e-12)


# --- chance-corrected precision ---------------------------------------------------------------


def test_chance_corrected_hand_computed():
    # paper metric: floor 0.25, ceiling 1.0 -> (0.5 - 0.25) / 0.75 = 1/3
    assert chance_corrected(0.5, 0.25, 1.0) == pytest.approx(1 / 3)
    # true metric: floor 0.2, ceiling 0.6 -> (0.4 - 0.2) / 0.4 = 0.5; per seed
    np.testing.assert_allclose(chance_corrected([0.4, 0.2, 0.6], 0.2, 0.6), [0.5, 0.0, 1.0])
    assert chance_corrected(0.1, 0.2, 0.6) == pytest.approx(-0.25)  # worse than chance
    assert isinstance(chance_corrected(0.5, 0.25, 1.0), float)


def test_chance_corrected_undefined_and_invalid():
    assert np.isnan(chance_corrected(0.5, 0.5, 0.5))
    assert np.isnan(chance_corrected([0.5, 0.4], 0.5, 0.5)).all()
    with pytest.raises(ValueError, match="below random"):
        chance_corrected(0.5, 0.6, 0.5)


@given(
    st.floats(0.0, 0.9, allow_nan=False),
    st.floats(0.01, 0.1, allow_nan=False),
)
def test_chance_corrected_maps_floor_to_0_and_ceiling_to_1(random, gap):
    oracle = random + gap
    assert chance_corrected(random, random, oracle) == pytest.approx(0.0, abs=1e-9)
    assert chance_corrected(oracle, random, oracle) == pytest.approx(1.0)


# --- peak and final of a curve ----------------------------------------------------------------


def test_curve_peak_hand_computed():
    steps = [100, 200, 300, 400]
    p = curve_peak(steps, [0.2, 0.8, 0.8, 0.6])
    assert (p.value, p.step) == (0.8, 200)  # the first of equal maxima
    p = curve_peak(steps, [0.2, np.nan, 0.7, 0.6])
    assert (p.value, p.step) == (0.7, 300)  # NaN skipped
    with pytest.raises(ValueError, match="no finite"):
        curve_peak(steps, [np.nan] * 4)
    with pytest.raises(ValueError, match="same length"):
        curve_peak(steps, [0.1])


def test_curve_final_hand_computed():
    assert curve_final([1.0, 2.0, 3.0, 4.0], last=2) == 3.5
    assert curve_final([1.0, 2.0, 3.0, 4.0], last=10) == 2.5  # shorter than n: all of it
    np.testing.assert_array_equal(
        curve_final([[1.0, 2.0, 3.0], [4.0, 5.0, np.nan]], last=2), [2.5, 5.0]
    )
    # the default n is 10: 12 evaluations 0..11 -> mean of 2..11 = 6.5
    assert FINAL_EVALUATIONS == 10
    assert curve_final(np.arange(12.0)) == 6.5
    # an unfinished run: NaN, without a warning (warnings are errors here)
    out = curve_final([[0.5, np.nan, np.nan], [0.5, 0.6, 0.7]], last=2)
    assert np.isnan(out[0])
    assert out[1] == pytest.approx(0.65)
    with pytest.raises(ValueError, match="at least 1"):
        curve_final([1.0], last=0)


# --- bootstrap intervals ----------------------------------------------------------------------


def test_bootstrap_interval_hand_computed():
    # resample means of [0, 0, 0, 1]: 0 with probability (3/4)^4 = 0.32, >= 0.75 with 0.051,
    # 1 with 1/256 = 0.004 -> the 2.5 % and 97.5 % quantiles are 0 and 0.75
    iv = bootstrap_interval([0.0, 0.0, 0.0, 1.0], np.random.default_rng(0))
    assert (iv.estimate, iv.low, iv.high, iv.n, iv.confidence) == (0.25, 0.0, 0.75, 4, 0.95)
    assert iv.has_interval
    assert iv.width == 0.75
    # three seeds 0.7, 0.8, 0.9: each end is reached with probability 1/27 > 2.5 %
    iv = bootstrap_interval([0.7, 0.8, 0.9], np.random.default_rng(1))
    assert (iv.low, iv.estimate, iv.high) == pytest.approx((0.7, 0.8, 0.9))
    # identical seeds: a degenerate interval
    iv = bootstrap_interval([0.6, 0.6, 0.6], np.random.default_rng(2))
    assert (iv.low, iv.high) == (0.6, 0.6)


def test_bootstrap_interval_custom_statistic():
    iv = bootstrap_interval([0.0, 0.0, 0.0, 1.0], np.random.default_rng(0), statistic=np.max)
    # max of a resample is 1 with probability 1 - (3/4)^4 = 0.68
    assert (iv.estimate, iv.low, iv.high) == (1.0, 0.0, 1.0)
    values = np.random.default_rng(5).random(6)
    fast = bootstrap_interval(values, np.random.default_rng(3), n_resamples=500)
    slow = bootstrap_interval(
        values, np.random.default_rng(3), n_resamples=500, statistic=lambda s: float(s.mean())
    )
    assert (slow.low, slow.high) == pytest.approx((fast.low, fast.high))
    # a statistic of (seeds, K) curves: the resamples are rows
    curves = np.array([[0.0, 1.0], [1.0, 0.0]])
    iv = bootstrap_interval(curves, np.random.default_rng(0), statistic=lambda s: s[:, 0].mean())
    assert (iv.estimate, iv.low, iv.high) == (0.5, 0.0, 1.0)


def test_bootstrap_interval_one_seed_has_no_interval():
    gen = np.random.default_rng(0)
    before = gen.bit_generator.state
    iv = bootstrap_interval([0.42], gen)
    assert iv.estimate == 0.42
    assert iv.n == 1
    assert np.isnan(iv.low)
    assert np.isnan(iv.high)
    assert np.isnan(iv.width)
    assert not iv.has_interval
    assert gen.bit_generator.state == before  # nothing drawn


def test_bootstrap_interval_is_deterministic():
    values = np.random.default_rng(7).random(5)

    def ends(seed):
        iv = bootstrap_interval(values, np.random.default_rng(seed), n_resamples=2000)
        return np.array([iv.estimate, iv.low, iv.high]).tobytes()

    assert ends(11) == ends(11)
    assert ends(11) != ends(12)
    a, b = np.random.default_rng(8).random((2, 5))

    def paired_ends(seed):
        iv = paired_bootstrap_interval(a, b, np.random.default_rng(seed), n_resamples=2000)
        return np.array([iv.estimate, iv.low, iv.high]).tobytes()

    assert paired_ends(11) == paired_ends(11)


def test_bootstrap_interval_bad_inputs():
    gen = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least one value"):
        bootstrap_interval([], gen)
    with pytest.raises(ValueError, match="NaN"):
        bootstrap_interval([0.5, np.nan], gen)
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_interval([0.5, 0.6], gen, confidence=1.0)
    with pytest.raises(ValueError, match="n_resamples"):
        bootstrap_interval([0.5, 0.6], gen, n_resamples=0)
    with pytest.raises(ValueError, match="1-D"):
        bootstrap_interval([[0.5, 0.6]], gen)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=2, max_size=8),
    st.integers(0, 2**32 - 1),
)
def test_bootstrap_interval_lies_within_the_values(values, seed):
    iv = bootstrap_interval(values, np.random.default_rng(seed), n_resamples=200)
    assert min(values) - 1e-12 <= iv.low <= iv.high <= max(values) + 1e-12
    assert min(values) - 1e-12 <= iv.estimate <= max(values) + 1e-12
    assert isinstance(iv, Interval)


def test_paired_interval_hand_computed():
    # a is b plus 0.1 on every world seed: the pairs give exactly 0.1, whatever the spread
    b = np.array([0.0, 0.4, 0.8])
    a = b + 0.1
    iv = paired_bootstrap_interval(a, b, np.random.default_rng(0))
    assert (iv.estimate, iv.low, iv.high) == pytest.approx((0.1, 0.1, 0.1))
    # unpaired, the same numbers give an interval across 0
    iv = two_sample_bootstrap_interval(a, b, np.random.default_rng(0))
    assert iv.estimate == pytest.approx(0.1)
    assert iv.low < 0 < iv.high
    # differences 0, 0, 0, 1: as the one-sample case, [0, 0.75]
    iv = paired_bootstrap_interval(
        [1.0, 2.0, 3.0, 5.0], [1.0, 2.0, 3.0, 4.0], np.random.default_rng(0)
    )
    assert (iv.estimate, iv.low, iv.high) == (0.25, 0.0, 0.75)
    # with a statistic: the difference of the medians over resampled pairs
    iv = paired_bootstrap_interval(a, b, np.random.default_rng(0), statistic=np.median)
    assert (iv.low, iv.high) == pytest.approx((0.1, 0.1))


def test_paired_interval_needs_pairs():
    gen = np.random.default_rng(0)
    with pytest.raises(ValueError, match="paired"):
        paired_bootstrap_interval([0.1, 0.2], [0.1], gen)
    iv = paired_bootstrap_interval([0.5], [0.2], gen)
    assert iv.estimate == pytest.approx(0.3)
    assert not iv.has_interval


def test_two_sample_interval_hand_computed():
    # b is all zeros, and a is drawn first: the one-sample interval of a, same generator seed
    iv = two_sample_bootstrap_interval([0.0, 0.0, 0.0, 1.0], [0.0, 0.0], np.random.default_rng(0))
    assert (iv.estimate, iv.low, iv.high, iv.n) == (0.25, 0.0, 0.75, 2)
    iv = two_sample_bootstrap_interval([1.0, 1.0], [0.0], np.random.default_rng(0))
    assert iv.estimate == 1.0
    assert not iv.has_interval
