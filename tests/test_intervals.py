import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfdqn import metrics
from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value


def test_metrics_reexports_the_one_interval_type():
    assert metrics.Interval is Interval
    assert metrics.bootstrap_interval is bootstrap_interval


def test_format_value_by_hand():
    assert format_value(0.512) == "51.2 %"
    assert format_value(0.512, digits=0) == "51 %"
    assert format_value(0.031, "points") == "+3.1 points"
    assert format_value(-0.031, "points") == "-3.1 points"
    assert format_value(0.5123, "number") == "0.512"
    assert format_value(0.012, "signed") == "+0.012"
    assert format_value(1300.2, "count") == "1,300"
    assert format_value(None) == "n/a"
    assert format_value(math.nan) == "n/a"


def test_format_interval_by_hand():
    iv = Interval(0.512, 0.48, 0.543, 10, 0.95)
    assert format_interval(iv) == "51.2 % [48.0 %, 54.3 %]"
    assert iv.format("number") == "0.512 [0.480, 0.543]"
    one = Interval(0.5, math.nan, math.nan, 1, 0.95)
    assert format_interval(one) == "50.0 % (1 seed, no interval)"


def test_format_refuses_bad_input():
    with pytest.raises(ValueError, match="unit"):
        format_value(0.5, "percents")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="digits"):
        format_value(0.5, digits=-1)
    with pytest.raises(TypeError, match="Interval"):
        format_interval({"estimate": 0.5})  # type: ignore[arg-type]


def test_json_round_trip_keeps_missing_ends():
    one = Interval(0.5, math.nan, math.nan, 1, 0.95)
    d = one.to_json()
    assert d["low"] is None
    assert d["high"] is None
    back = Interval.from_json(d)
    assert back.estimate == 0.5
    assert not back.has_interval
    assert back.n == 1


def test_from_json_names_the_problem():
    with pytest.raises(ValueError, match="estimate"):
        Interval.from_json({"low": 0.1})
    with pytest.raises(ValueError, match="'low'"):
        Interval.from_json({"estimate": 0.5, "low": "0.1", "high": 0.6})
    with pytest.raises(ValueError, match="'n'"):
        Interval.from_json({"estimate": 0.5, "n": 2.5})


@given(st.lists(st.floats(0, 1), min_size=2, max_size=8), st.integers(0, 2**32 - 1))
def test_json_round_trip_is_exact(values, seed):
    iv = bootstrap_interval(values, np.random.default_rng(seed), n_resamples=50)
    assert Interval.from_json(iv.to_json()) == iv


# ------------------------------------------------------------- the other interval methods
def test_t_intervals_by_hand():
    """Student's t, paired t and Welch's interval, against their formulas with scipy's quantile."""
    from scipy import stats

    from sfdqn.intervals import paired_bootstrap_interval, two_sample_bootstrap_interval

    rng = np.random.default_rng(0)
    x = np.array([0.4, 0.5, 0.6])  # mean 0.5, sd 0.1
    half = stats.t.ppf(0.975, 2) * 0.1 / math.sqrt(3)  # 4.303 * 0.0577 = 0.2484
    iv = bootstrap_interval(x, rng, method="t")
    assert iv.estimate == pytest.approx(0.5)
    assert (iv.low, iv.high) == pytest.approx((0.5 - half, 0.5 + half))
    assert half == pytest.approx(0.2484, abs=1e-4)
    d = paired_bootstrap_interval(x, x - 0.1, rng, method="t")  # every difference 0.1: zero width
    assert (d.estimate, d.low, d.high) == pytest.approx((0.1, 0.1, 0.1))
    a, b = np.array([1.0, 2.0, 3.0]), np.array([1.0, 3.0])  # var/n: 1/3 and 2/2
    w = two_sample_bootstrap_interval(a, b, rng, method="t")
    se = math.sqrt(1 / 3 + 1.0)
    df = (1 / 3 + 1.0) ** 2 / ((1 / 3) ** 2 / 2 + 1.0**2 / 1)
    assert w.estimate == pytest.approx(0.0)
    assert w.high == pytest.approx(stats.t.ppf(0.975, df) * se)


def test_bca_is_scipys_and_degenerate_data_give_zero_width():
    from scipy import stats

    x = np.array([0.41, 0.55, 0.47, 0.52, 0.6])
    ours = bootstrap_interval(x, np.random.default_rng(3), method="BCa", n_resamples=2000)
    theirs = stats.bootstrap(
        (x,), np.mean, method="BCa", n_resamples=2000, random_state=np.random.default_rng(3)
    ).confidence_interval
    assert (ours.low, ours.high) == pytest.approx((theirs.low, theirs.high), abs=1e-12)
    same = bootstrap_interval([0.5, 0.5, 0.5], np.random.default_rng(0), method="BCa")
    assert (same.low, same.high) == (0.5, 0.5)  # SciPy alone would give NaN and a warning


def test_the_methods_refuse_what_they_cannot_do():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="method must be one of"):
        bootstrap_interval([0.1, 0.2], rng, method="studentized")
    with pytest.raises(ValueError, match="method 't' is an interval of a mean"):
        bootstrap_interval([0.1, 0.2], rng, method="t", statistic=np.median)


@given(
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=12),
    st.sampled_from(["percentile", "BCa", "t"]),
)
def test_every_method_brackets_the_mean_or_says_it_cannot(values, method):
    iv = bootstrap_interval(values, np.random.default_rng(0), method=method, n_resamples=200)
    assert iv.n == len(values)
    if iv.has_interval:
        assert iv.low <= iv.high
        if method == "t":  # symmetric about the mean
            assert iv.low <= iv.estimate + 1e-12
            assert iv.estimate <= iv.high + 1e-12


def test_coverage_study_is_deterministic_and_reads_its_rows():
    from sfdqn.experiments.interval_coverage import CoverageConfig, interval_coverage

    cfg = CoverageConfig(seed_counts=(3, 10), reps=30, n_resamples=200)
    a, b = interval_coverage(cfg), interval_coverage(cfg)
    assert a == b
    assert len(a.rows) == 6
    assert a.of(3, "t").mean_width > a.of(3, "percentile").mean_width  # t is the widest at n=3
    assert all(0.0 <= r.coverage <= 1.0 for r in a.rows)
    words = a.words()
    assert f"with 3 seeds percentile {100 * a.of(3, 'percentile').coverage:.0f} %" in words
    with pytest.raises(KeyError, match="no row for n=5"):
        a.of(5, "t")
    with pytest.raises(ValueError, match="seed_counts"):
        CoverageConfig(seed_counts=(1,))


def test_coverage_words_follow_the_numbers():
    """The 'markedly less often' sentence appears only where the rules' coverage is below 90 %."""
    from sfdqn.experiments.interval_coverage import (
        CoverageConfig,
        CoverageResult,
        CoverageRow,
    )

    def result(percentile, bca, t):
        rows = (
            CoverageRow(3, "percentile", percentile, 0.1),
            CoverageRow(3, "BCa", bca, 0.1),
            CoverageRow(3, "t", t, 0.2),
        )
        return CoverageResult(CoverageConfig(seed_counts=(3,)), 0.95, rows)

    low = result(0.76, 0.72, 0.96).words()
    assert "With 3 seeds the rules" in low
    assert "markedly less often" in low
    assert "Student's t comes near its label" in low
    assert "markedly less often" not in result(0.94, 0.95, 0.95).words()
    assert "do not close that gap" not in result(0.80, 0.93, 0.95).words()
