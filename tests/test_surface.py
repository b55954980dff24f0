import math

import numpy as np
import pytest

from sfdqn.sim.surface import SURFACE_KINDS, Surface, SurfaceConfig, sample_surface

CFG = SurfaceConfig()
X = np.linspace(-30, 30, 121)
Y = np.linspace(-7, 7, 29)


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_each_surface_is_finite_and_seeded(kind):
    a = sample_surface(kind, np.random.default_rng(3), CFG)
    b = sample_surface(kind, np.random.default_rng(3), CFG)
    c = sample_surface(kind, np.random.default_rng(4), CFG)
    assert a == b
    assert a.kind == kind
    h = a.height(X[None, :], Y[:, None], 5)
    assert h.shape == (Y.size, X.size)
    assert np.all(np.isfinite(h))
    assert np.array_equal(h, b.height(X[None, :], Y[:, None], 5))
    if kind != "flat":
        assert a != c


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_profile_bounds_the_texture(kind):
    s = sample_surface(kind, np.random.default_rng(0), CFG).with_offset(2.0)
    h = s.height(X[None, :], Y[:, None], 7)
    assert np.all(h <= s.profile(X, 7)[None, :] + s.texture_amplitude + 1e-12)


def test_flat_and_offset():
    s = Surface("flat").with_offset(1.5)
    assert np.all(s.height(X, 0.0) == 1.5)


def test_tilted_slope():
    s = Surface("tilted", slope=0.05)
    assert s.profile(10.0) - s.profile(0.0) == pytest.approx(10 * math.tan(0.05))


def test_sine_range():
    s = sample_surface("sine", np.random.default_rng(1), CFG)
    z = s.profile(np.linspace(0, 200, 2001))
    assert z.max() == pytest.approx(s.amplitude, rel=1e-2)
    assert CFG.sine_amplitude[0] <= s.amplitude <= CFG.sine_amplitude[1]


def test_plank_has_grain_across_travel():
    s = sample_surface("plank", np.random.default_rng(2), CFG)
    across = s.height(0.0, Y)
    assert np.ptp(across) > 0.5 * s.grain_depth
    assert CFG.grain_depth[0] <= s.grain_depth <= CFG.grain_depth[1]


def test_step_rises_by_its_height():
    s = sample_surface("step", np.random.default_rng(5), CFG, origin=0.0)
    before, after = s.profile(s.origin - 20), s.profile(s.origin + 20)
    assert after - before == pytest.approx(s.amplitude, rel=1e-3)
    assert CFG.step_height[0] <= abs(s.amplitude) <= CFG.step_height[1]


def test_finger_moves_in_time_not_space():
    s = sample_surface("finger", np.random.default_rng(6), CFG)
    heights = [float(s.height(s.origin, 0.0, t)) for t in range(60)]
    assert np.ptp(heights) == pytest.approx(2 * s.amplitude, rel=0.05)
    assert float(s.height(s.origin + 3.0, 0.0, 0)) < heights[0]


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown surface"):
        sample_surface("glass", np.random.default_rng(0), CFG)
    with pytest.raises(TypeError, match="Generator"):
        sample_surface("flat", 42, CFG)
    with pytest.raises(ValueError, match="finite"):
        Surface("flat", offset=float("nan"))
    with pytest.raises(ValueError, match="range"):
        SurfaceConfig(sine_amplitude=(2.0, 1.0))
