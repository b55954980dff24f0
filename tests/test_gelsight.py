from dataclasses import replace

import numpy as np
import pytest

from sfdqn.config import ContactConfig
from sfdqn.contact import preprocess
from sfdqn.real_data import real_gelsight
from sfdqn.sim import gelsight as gs

OPTICS = gs.load_optics()
FAST_TOLERANCE = 3.0
"""Stated tolerance of the fast path: |ContactRate fast - full| <= 3 (about 9 pixels of 3072)."""


@pytest.fixture(scope="module")
def camera():
    return gs.draw_camera(np.random.default_rng(0), OPTICS)


def test_optics_shapes():
    rows, cols = OPTICS.grid_shape
    assert (rows, cols) == (48, 64)
    assert OPTICS.poly.shape == (125 * 125, 3, 6)
    assert OPTICS.gel.max() == 0.0
    assert -1.6 < OPTICS.gel.min() < -1.2  # the real gel's dome, ~1.4 mm
    assert not OPTICS.gel.flags.writeable


def test_no_contact_frame_is_the_camera_frame(camera):
    empty = gs.contact_from_indentation(np.zeros(OPTICS.grid_shape), OPTICS)
    assert not empty.in_contact
    assert not np.any(empty.delta)
    frame = gs.render_frame(empty, camera, 1, OPTICS)
    assert np.array_equal(frame, camera.frames[1])
    assert np.array_equal(gs.fast_image(empty, camera, 1, OPTICS), camera.images[1])


def test_camera_noise_threshold_matters(camera):
    rates = camera.background.contact_rate(camera.images)
    assert np.all(rates <= 1.0)  # threshold 10: no contact reads ~0
    low = replace(ContactConfig(), threshold=3)
    from sfdqn.contact import contact_rate

    noisy = contact_rate(camera.images, preprocess(camera.background_frame, low), low)
    assert np.mean(noisy) > 5.0  # threshold 3 counts noise


def test_camera_is_seeded():
    a = gs.draw_camera(np.random.default_rng(7), OPTICS)
    b = gs.draw_camera(np.random.default_rng(7), OPTICS)
    assert np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.background.image, b.background.image)
    c = gs.draw_camera(np.random.default_rng(8), OPTICS)
    assert not np.array_equal(a.frames, c.frames)


def test_contact_rate_rises_with_ball_depth_then_saturates(camera):
    center = (320.0, 240.0)
    rates = []
    for depth in np.linspace(0.2, 1.4, 7):
        c = gs.contact_from_indentation(gs.ball_indentation(center, depth, 2.0, OPTICS), OPTICS)
        rates.append(
            camera.background.contact_rate(preprocess(gs.render_frame(c, camera, 0, OPTICS)))
        )
    assert np.all(np.diff(rates) >= 0)
    assert rates[-1] > 20


def test_force_and_penetration_grow_with_depth():
    shallow = gs.contact_from_indentation(gs.ball_indentation((320, 240), 0.3, 2.0, OPTICS), OPTICS)
    deep = gs.contact_from_indentation(gs.ball_indentation((320, 240), 0.9, 2.0, OPTICS), OPTICS)
    assert deep.max_penetration > shallow.max_penetration > 0
    assert deep.force > shallow.force > 0
    assert deep.area > shallow.area


def test_fast_path_matches_full_render(camera):
    rng = np.random.default_rng(1)
    real = real_gelsight()
    errors = []
    for _ in range(12):
        center = tuple(real.touch_center[rng.integers(len(real.touch_center))])
        depth = rng.uniform(0.2, 1.5)
        c = gs.contact_from_indentation(
            gs.ball_indentation(center, depth, rng.uniform(2, 6), OPTICS), OPTICS
        )
        k = int(rng.integers(len(camera.frames)))
        full = preprocess(gs.render_frame(c, camera, k, OPTICS))
        fast = gs.fast_image(c, camera, k, OPTICS)
        assert np.abs(full.astype(int) - fast).max() <= 2
        errors.append(
            abs(camera.background.contact_rate(full) - camera.background.contact_rate(fast))
        )
    assert max(errors) <= FAST_TOLERANCE


def test_redraw_touches_only_the_contact_region(camera):
    c = gs.contact_from_indentation(gs.ball_indentation((200, 150), 0.6, 2.0, OPTICS), OPTICS)
    frame = gs.render_frame(c, camera, 0, OPTICS)
    changed = np.any(frame != camera.frames[0], axis=2)
    rows, cols = np.nonzero(changed)
    assert rows.size > 0
    assert np.hypot(cols.mean() - 200, rows.mean() - 150) < 40
    assert changed.mean() < 0.5


def test_batch_equals_single(camera):
    p = np.stack([gs.ball_indentation((300, 200), d, 2.0, OPTICS) for d in (0.0, 0.5, 1.0)])
    batch = gs.contacts_from_indentation(p, OPTICS)
    for pi, cb in zip(p, batch, strict=True):
        cs = gs.contact_from_indentation(pi, OPTICS)
        assert np.array_equal(cs.delta, cb.delta)
    images = gs.fast_images(batch, camera, 0, OPTICS)
    assert images.shape == (3, 48, 64)


def test_bad_inputs():
    with pytest.raises(ValueError, match="shape"):
        gs.contacts_from_indentation(np.zeros((2, 10, 10)), OPTICS)
    with pytest.raises(ValueError, match="unsafe_penetration"):
        gs.GelSightConfig(unsafe_penetration=0)
    with pytest.raises(ValueError, match="core_fraction"):
        gs.GelSightConfig(core_fraction=1.5)
    with pytest.raises(ValueError, match="cell_px"):
        gs.load_optics(gs.GelSightConfig(cell_px=3))
