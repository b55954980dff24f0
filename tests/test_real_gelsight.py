"""The pipeline on real GelSight frames shipped by taxim (chapter 1)."""

import numpy as np
import pytest

from sfdqn.config import ContactConfig, RewardConfig
from sfdqn.contact import (
    Background,
    choose_threshold,
    off_contact_rate,
    preprocess,
    sensitive_zone,
)
from sfdqn.real_data import real_gelsight, taxim_calibration


@pytest.fixture(scope="module")
def real():
    return real_gelsight()


@pytest.fixture(scope="module")
def images(real):
    return preprocess(real.frames)


def test_real_data_shapes(real):
    assert real.background.shape == (480, 640, 3)
    assert real.background.dtype == np.uint8
    n = real.frames.shape[0]
    assert real.frames.shape == (n, 480, 640, 3)
    assert n >= 40
    assert real.touch_center.shape == (n, 2)
    assert real.touch_radius.shape == (n,)
    assert real.mm_per_pixel == pytest.approx(0.0295)


def test_every_real_press_well_above_no_contact(real, images):
    bg = Background.from_frame(real.background)
    no_contact = bg.contact_rate_of_frame(real.background)
    rates = bg.contact_rate(images)
    assert no_contact == 0.0
    assert rates.min() > 10.0  # every press: at least half of cr_min
    assert np.all(rates > no_contact + 10.0)


def test_threshold_puts_real_presses_near_band(real, images):
    bg = Background.from_frame(real.background)
    rates = bg.contact_rate(images)
    band = RewardConfig()
    near = (rates >= band.cr_min / 2) & (rates <= band.cr_max * 1.5)
    assert near.mean() >= 0.9  # most presses near [20, 40]
    assert band.cr_min <= np.median(rates) <= band.cr_max


def test_default_threshold_is_the_rule_applied_to_real_frames(real, images):
    bg = Background.from_frame(real.background)
    chosen = choose_threshold(images, bg, real.touch_center, real.touch_radius)
    assert chosen == ContactConfig().threshold


def test_off_contact_rate_falls_with_threshold(real, images):
    bg = Background.from_frame(real.background)
    rates = off_contact_rate(images, bg, real.touch_center, real.touch_radius, [0, 5, 10, 20])
    assert np.all(np.diff(rates) <= 0)
    assert rates[0] > 100  # at threshold 0 any noise counts
    assert rates[2] <= 2.0


def test_sensitive_zone_covers_presses_only(real):
    zone = sensitive_zone(
        real.frames[:6], real.background, real.touch_center[:6], real.touch_radius[:6]
    )
    assert zone.shape == (480, 640)
    assert np.isnan(zone[0, 0])  # a corner no press reached
    cx, cy = real.touch_center[0].astype(int)
    assert np.isfinite(zone[cy, cx])
    assert zone[cy, cx] > 0


def test_sensitive_zone_bad_input(real):
    with pytest.raises(ValueError, match="one centre"):
        sensitive_zone(
            real.frames[:2], real.background, real.touch_center[:3], real.touch_radius[:2]
        )
    with pytest.raises(ValueError, match="positive"):
        sensitive_zone(real.frames[:1], real.background, real.touch_center[:1], np.array([0.0]))


def test_calibration_loads_without_pickle():
    cal = taxim_calibration()
    assert cal.grad_r.shape == cal.grad_g.shape == cal.grad_b.shape
    assert cal.grad_r.shape[-1] == 6
    assert cal.gelmap.shape == (480, 640)
    assert cal.params["sensor"]["pixmm"] == pytest.approx(0.0295)


def test_unknown_sensor():
    with pytest.raises(ValueError, match="unknown sensor"):
        real_gelsight("digit")
