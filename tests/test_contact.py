"""The image pipeline and ContactRate (Sec. III-A, Eq. 1)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sfdqn.config import ContactConfig
from sfdqn.contact import (
    Background,
    contact_rate,
    contact_rate_of_frame,
    downsample,
    preprocess,
    subtract_background,
    threshold_filter,
    threshold_sweep,
    to_grayscale,
)

CFG = ContactConfig()
H, W = CFG.image_shape


def flat_background(level: int = 100) -> Background:
    return Background(np.full((H, W), level, dtype=np.uint8))


# --- hand-computed cases -------------------------------------------------------------------------


def test_contact_rate_hand_computed():
    bg = flat_background(100)
    img = bg.image.copy()
    img[0, :3] = 111  # diff 11 > 10: counts
    img[1, 0] = 110  # diff 10, not > 10: does not count
    img[2, 0] = 89  # diff 11 below the background: counts (absolute difference)
    # 4 of 3072 pixels changed -> 4 / 3072 * 1000 = 1.30208...
    assert contact_rate(img, bg) == pytest.approx(4 / 3072 * 1000)


def test_contact_rate_full_and_empty():
    bg = flat_background(0)
    assert contact_rate(bg.image, bg) == 0.0
    assert contact_rate(np.full((H, W), 255, np.uint8), bg) == 1000.0


def test_contact_rate_batched_matches_single():
    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 256, (2, 3, H, W), dtype=np.uint8)
    bg = Background(rng.integers(0, 256, (H, W), dtype=np.uint8))
    batched = contact_rate(imgs, bg)
    assert batched.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert batched[i, j] == contact_rate(imgs[i, j], bg)


def test_threshold_filter_matches_opencv_tozero():
    import cv2

    rng = np.random.default_rng(1)
    diff = rng.integers(0, 256, (H, W), dtype=np.uint8)
    _, ref = cv2.threshold(diff, 10, 255, cv2.THRESH_TOZERO)
    np.testing.assert_array_equal(threshold_filter(diff, 10), ref)


def test_grayscale_uses_opencv_weights():
    frame = np.zeros(CFG.frame_shape, np.uint8)
    frame[..., 0] = 200  # blue only: 0.114 * 200 = 22.8 -> 23
    assert int(to_grayscale(frame)[0, 0]) == 23
    frame[..., 2] = 100  # plus red: 22.8 + 29.9 = 52.7 -> 53
    assert int(to_grayscale(frame)[0, 0]) == 53


def test_downsample_is_area_average_of_10x10_blocks():
    gray = np.zeros(CFG.frame_shape[:2], np.uint8)
    gray[:10, :10] = 100  # exactly one 10x10 block -> one output pixel of 100
    gray[10:20, :5] = 200  # half a block -> 100
    out = downsample(gray)
    assert out.shape == (48, 64)
    assert out[0, 0] == 100
    assert out[1, 0] == 100
    assert out[0, 1] == 0


def test_preprocess_shape_is_rows_by_cols():
    out = preprocess(np.zeros(CFG.frame_shape, np.uint8))
    assert out.shape == (48, 64)  # the paper's 64x48 is width x height
    assert out.dtype == np.uint8


def test_background_from_frames_median_removes_outlier():
    frames = np.full((3, *CFG.frame_shape), 50, np.uint8)
    frames[0] = 255  # one bad frame
    bg = Background.from_frames(frames)
    assert np.all(bg.image == 50)


def test_background_is_read_only_copy():
    img = np.zeros((H, W), np.uint8)
    bg = Background(img)
    img[0, 0] = 255
    assert bg.image[0, 0] == 0
    with pytest.raises(ValueError, match="read-only"):
        bg.image[0, 0] = 1


def test_threshold_sweep_decreasing():
    rng = np.random.default_rng(2)
    imgs = rng.integers(0, 256, (5, H, W), dtype=np.uint8)
    rates = threshold_sweep(imgs, flat_background(128), [0, 5, 50, 200])
    assert rates.shape == (4, 5)
    assert np.all(np.diff(rates, axis=0) <= 0)


# --- properties ----------------------------------------------------------------------------------

images = arrays(np.uint8, (H, W))


@settings(max_examples=40, deadline=None)
@given(img=images, bg=images)
def test_contact_rate_in_range(img, bg):
    rate = contact_rate(img, Background(bg))
    assert 0.0 <= rate <= 1000.0


@settings(max_examples=40, deadline=None)
@given(bg=images)
def test_contact_rate_zero_for_background_itself(bg):
    assert contact_rate(bg, Background(bg)) == 0.0


@settings(max_examples=40, deadline=None)
@given(
    bg=images,
    perm_seed=st.integers(0, 2**32 - 1),
    k1=st.integers(0, H * W),
    k2=st.integers(0, H * W),
)
def test_contact_rate_monotone_in_changed_pixels(bg, perm_seed, k1, k2):
    order = np.random.default_rng(perm_seed).permutation(H * W)
    k1, k2 = sorted((k1, k2))
    bgobj = Background(bg)

    def changed(k: int) -> np.ndarray:
        img = bg.copy().reshape(-1)
        idx = order[:k]
        img[idx] = np.where(img[idx] < 128, 255, 0)  # each changed pixel moves >= 128 levels
        return img.reshape(H, W)

    r1, r2 = contact_rate(changed(k1), bgobj), contact_rate(changed(k2), bgobj)
    assert r1 <= r2
    assert r2 == pytest.approx(k2 / (H * W) * 1000)


@settings(max_examples=20, deadline=None)
@given(frame=arrays(np.uint8, CFG.frame_shape))
def test_pipeline_shapes_and_range(frame):
    img = preprocess(frame)
    assert img.shape == (48, 64)
    assert img.dtype == np.uint8
    assert 0 <= contact_rate_of_frame(frame, Background(img)) <= 1000


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("frame", "error", "match"),
    [
        (np.zeros((480, 640), np.uint8), ValueError, "grayscale"),
        (np.zeros((3, 480, 640), np.uint8), ValueError, "channel-first"),
        (np.zeros((480, 640, 4), np.uint8), ValueError, "shape"),
        (np.zeros((640, 480, 3), np.uint8), ValueError, "shape"),
        (np.zeros((0, 640, 3), np.uint8), ValueError, "empty"),
        (np.zeros((480, 640, 3), np.float32), TypeError, "uint8"),
        (np.full((480, 640, 3), np.nan), ValueError, "NaN"),
        (np.zeros((480, 640, 3), np.uint16), TypeError, "uint8"),
        ([[0, 1], [2, 3]], TypeError, "ndarray"),
    ],
)
def test_bad_frames_are_refused(frame, error, match):
    with pytest.raises(error, match=match):
        preprocess(frame)


def test_raw_frame_passed_as_image_gets_a_hint():
    with pytest.raises(ValueError, match="preprocess"):
        contact_rate(np.zeros(CFG.frame_shape, np.uint8), flat_background())


def test_background_of_another_size_is_refused():
    with pytest.raises(ValueError, match="background"):
        subtract_background(np.zeros((H, W), np.uint8), np.zeros((24, 32), np.uint8))
    with pytest.raises(ValueError, match="background"):
        Background(np.zeros((24, 32), np.uint8))


def test_background_made_for_other_geometry_is_refused():
    small = ContactConfig(image_height=24, image_width=32)
    bg = Background(np.zeros((24, 32), np.uint8), small)
    with pytest.raises(ValueError, match="shape"):
        bg.contact_rate(np.zeros((H, W), np.uint8))


@pytest.mark.parametrize("threshold", [-1, 255, 1000])
def test_bad_threshold_value(threshold):
    with pytest.raises(ValueError, match="threshold"):
        threshold_filter(np.zeros((H, W), np.uint8), threshold)
    with pytest.raises(ValueError, match="threshold"):
        ContactConfig(threshold=threshold)


@pytest.mark.parametrize("threshold", [10.5, "10", True])
def test_bad_threshold_type(threshold):
    with pytest.raises(TypeError, match="threshold"):
        threshold_filter(np.zeros((H, W), np.uint8), threshold)
