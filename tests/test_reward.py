"""The reward of Eq. 2 and the band of Sec. IV-C."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfdqn.config import RewardConfig
from sfdqn.reward import in_band, reward


@pytest.mark.parametrize(
    ("rate", "expected"),
    [(0.0, 0.0), (19.99, 0.0), (20.0, 10.0), (30.0, 10.0), (40.0, 10.0), (40.01, 0.0), (1000, 0.0)],
)
def test_eq2_band_inclusive(rate, expected):
    assert reward(rate) == expected


def test_vectorised():
    out = reward(np.array([[10.0, 20.0], [40.0, 50.0]]))
    np.testing.assert_array_equal(out, [[0.0, 10.0], [10.0, 0.0]])


def test_values_from_config():
    cfg = RewardConfig(cr_min=5, cr_max=6, reward_in_band=1.0, reward_outside=-1.0)
    np.testing.assert_array_equal(reward([4, 5, 6, 7], cfg), [-1, 1, 1, -1])
    assert cfg.cr_ideal == 5.5
    assert RewardConfig().cr_ideal == 30.0


@given(st.floats(0, 1000))
def test_reward_is_ten_exactly_in_band(rate):
    assert reward(rate) == (10.0 if 20 <= rate <= 40 else 0.0)
    assert in_band(rate) == (20 <= rate <= 40)


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (np.nan, ValueError),
        (-1.0, ValueError),
        (1001, ValueError),
        ("30", TypeError),
        (True, TypeError),
    ],
)
def test_bad_input(bad, error):
    with pytest.raises(error):
        reward(bad)


def test_bad_band():
    with pytest.raises(ValueError, match="cr_min"):
        RewardConfig(cr_min=50, cr_max=40)
