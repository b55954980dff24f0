"""The TorchScript export of the whole pipeline (SFDQNPolicy.export_torchscript).

The exported module runs on a raw frame what ``SFDQNPolicy.decide`` runs. Checked on the real
GelSight frames shipped by ``taxim`` (shallow and deep networks with fixed random weights and
input statistics, for each image the network may read: raw, difference, mask, centred mask),
against hand-computed grayscale and resize values, over every BGR colour and every block sum of
the resize, batch against single calls, and on bad inputs.
"""

import warnings

import numpy as np
import pytest
import torch

from sfdqn.config import ContactConfig
from sfdqn.contact import Background, preprocess, to_grayscale
from sfdqn.inputs import network_input
from sfdqn.networks import NetworkConfig, QNetwork
from sfdqn.policy import SFDQNPolicy
from sfdqn.real_data import real_gelsight

CFG = ContactConfig()
FRAME = CFG.frame_shape  # (480, 640, 3)
IMAGE = CFG.image_shape  # (48, 64)


def _load(path):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*jit.*deprecated", category=DeprecationWarning)
        return torch.jit.load(str(path))


def _t(arr: np.ndarray) -> torch.Tensor:
    """A tensor holding a copy of ``arr`` (the background image is read-only)."""
    return torch.from_numpy(np.array(arr, copy=True))


def _policy(
    model: str,
    images: np.ndarray,
    joints: np.ndarray,
    background=None,
    image_input: str = "raw",
    **kwargs,
):
    """A policy with fixed random weights and input statistics from ``images``, ``joints``."""
    torch.manual_seed(7)
    net = QNetwork(NetworkConfig(model=model, image_input=image_input))
    if image_input != "raw":
        images = network_input(images, background.image, image_input, CFG.threshold)
    net.set_input_stats(torch.as_tensor(images), torch.as_tensor(joints))
    return SFDQNPolicy(net, background=background, **kwargs)


@pytest.fixture(scope="module")
def real():
    return real_gelsight()


@pytest.fixture(scope="module")
def background(real) -> Background:
    return Background.from_frame(real.background)


@pytest.fixture(scope="module")
def joints(real) -> np.ndarray:
    return np.random.default_rng(3).normal(size=(len(real.frames), 10)).astype(np.float32)


@pytest.fixture(
    scope="module",
    params=[
        ("shallow", "raw"),
        ("deep", "raw"),
        ("shallow", "difference"),
        ("shallow", "mask"),
        ("deep", "mask"),
        ("shallow", "centred_mask"),
        ("shallow", "disc"),
    ],
    ids=lambda p: "-".join(p),
)
def exported(request, real, background, joints, tmp_path_factory):
    """(policy, the loaded TorchScript module of its whole pipeline)."""
    model, kind = request.param
    policy = _policy(model, preprocess(real.frames), joints, background, image_input=kind)
    path = tmp_path_factory.mktemp(f"{model}-{kind}") / "policy.ts"
    policy.export_torchscript(path)
    return policy, _load(path)


@pytest.fixture(scope="module")
def module(real, joints, tmp_path_factory):
    """The exported pipeline of a shallow policy (for the arithmetic and the input checks)."""
    policy = _policy("shallow", preprocess(real.frames[:4]), joints[:4])
    path = tmp_path_factory.mktemp("arith") / "policy.ts"
    policy.export_torchscript(path)
    return _load(path)


def _gray_frame(gray: np.ndarray) -> np.ndarray:
    """The BGR frame whose three channels are ``gray`` (its grayscale is ``gray`` again)."""
    return np.repeat(gray[..., None], 3, axis=-1)


# ------------------------------------------------------------------- the real frames
def test_real_frames_match_decide(exported, real, background, joints):
    policy, ts = exported
    bg = _t(background.image)
    np.testing.assert_array_equal(ts.preprocess(_t(real.frames)).numpy(), preprocess(real.frames))
    actions, rates = [], []
    for frame, j in zip(real.frames, joints, strict=True):
        want = policy.decide(frame, j)
        image = ts.preprocess(_t(frame))
        assert image.dtype == torch.uint8
        assert tuple(image.shape) == (1, *IMAGE)
        np.testing.assert_array_equal(image[0].numpy(), preprocess(frame))  # byte for byte
        q, action, rate = ts(_t(frame), bg, _t(j))
        assert q.dtype == torch.float32
        assert tuple(q.shape) == (1, 9)
        assert action.dtype == torch.int64
        assert tuple(action.shape) == (1,)
        assert rate.dtype == torch.float64
        assert tuple(rate.shape) == (1,)
        assert not q.requires_grad
        np.testing.assert_allclose(q[0].numpy(), want.q_values, rtol=1e-6, atol=1e-7)
        assert int(action[0]) == want.action
        assert float(rate[0]) == want.contact_rate  # exactly
        actions.append(want.action)
        rates.append(want.contact_rate)
    # the check means something: the frames give several actions and a spread of ContactRate
    assert len(set(actions)) > 1
    assert min(rates) < 20 < max(rates)


def test_real_grayscale_and_background(module, real, background):
    np.testing.assert_array_equal(
        module.grayscale(_t(real.frames[:6])).numpy(), to_grayscale(real.frames[:6])
    )
    # the module's preprocess makes the background as Background.from_frame does
    np.testing.assert_array_equal(
        module.preprocess(_t(real.background))[0].numpy(), background.image
    )
    images = preprocess(real.frames)
    rates = module.contact_rate(_t(images), _t(background.image)).numpy()
    np.testing.assert_array_equal(rates, background.contact_rate(images))


def test_batch_equals_single_calls(exported, real, background, joints):
    policy, ts = exported
    bg = _t(background.image)
    q, action, rate = ts(_t(real.frames), bg, _t(joints))
    n = len(real.frames)
    assert tuple(q.shape) == (n, 9)
    assert tuple(action.shape) == (n,)
    assert tuple(rate.shape) == (n,)
    singles = [ts(_t(f), bg, _t(j)) for f, j in zip(real.frames, joints, strict=True)]
    np.testing.assert_allclose(
        q.numpy(), np.concatenate([s[0].numpy() for s in singles]), rtol=1e-6, atol=1e-7
    )
    np.testing.assert_array_equal(action.numpy(), [int(s[1][0]) for s in singles])
    np.testing.assert_array_equal(rate.numpy(), [float(s[2][0]) for s in singles])
    # a batch of one (joints (1, 10)) is the single call
    one = ts(_t(real.frames[2:3]), bg, _t(joints[2:3]))
    for got, want in zip(one, singles[2], strict=True):
        np.testing.assert_array_equal(got.numpy(), want.numpy())
    # and the batch is what Python's batch API gives
    np.testing.assert_array_equal(
        action.numpy(), policy.greedy_actions(preprocess(real.frames), joints)
    )


def test_contact_config_is_carried(real, background, joints, tmp_path):
    cfg = ContactConfig(threshold=2, scale=100.0)
    bg = Background(background.image, cfg)
    policy = _policy("shallow", preprocess(real.frames[:4]), joints[:4], bg, contact_cfg=cfg)
    policy.export_torchscript(tmp_path / "p.ts")
    ts = _load(tmp_path / "p.ts")
    for frame, j in zip(real.frames[:4], joints[:4], strict=True):
        _, _, rate = ts(_t(frame), _t(bg.image), _t(j))
        assert float(rate[0]) == policy.decide(frame, j).contact_rate


# ---------------------------------------------------------------- hand-built frames
@pytest.mark.parametrize(
    ("bgr", "gray"),
    [
        # (3735 B + 19235 G + 9798 R + 16384) >> 15, by hand (OpenCV's 15-bit fixed point)
        ((0, 0, 0), 0),  # 16384 >> 15 = 0
        ((255, 255, 255), 255),  # the weights sum to 32768: (255 * 32768 + 16384) >> 15 = 255
        ((255, 0, 0), 29),  # 952425 + 16384 = 968809; / 32768 = 29.57
        ((0, 255, 0), 150),  # 4904925 + 16384 = 4921309; / 32768 = 150.18
        ((0, 0, 255), 76),  # 2498490 + 16384 = 2514874; / 32768 = 76.75
        ((0, 1, 0), 1),  # 19235 + 16384 = 35619 >= 32768
        ((0, 0, 1), 0),  # 9798 + 16384 = 26182 < 32768
        # 933750 + 16384 = 950134 < 29 * 32768 = 950272: 28, where 0.114 * 250 = 28.5 and the
        # 14-bit weights (1868 B + 8192) >> 14 would give 29
        ((250, 0, 0), 28),
        ((200, 100, 50), 96),  # 747000 + 1923500 + 489900 + 16384 = 3176784; / 32768 = 96.95
    ],
)
def test_constant_colour_by_hand(module, bgr, gray):
    frame = np.empty(FRAME, np.uint8)
    frame[...] = bgr
    assert np.all(module.grayscale(_t(frame)).numpy() == gray)
    # every 10x10 block sums to 100 * gray: the image is gray everywhere
    image = module.preprocess(_t(frame))[0].numpy()
    np.testing.assert_array_equal(image, np.full(IMAGE, gray, np.uint8))
    np.testing.assert_array_equal(image, preprocess(frame))


def test_bright_block_by_hand(module):
    frame = np.zeros(FRAME, np.uint8)
    frame[20:30, 30:40] = 255  # exactly the image pixel (2, 3)
    want = np.zeros(IMAGE, np.uint8)
    want[2, 3] = 255
    np.testing.assert_array_equal(module.preprocess(_t(frame))[0].numpy(), want)
    np.testing.assert_array_equal(preprocess(frame), want)
    frame = np.zeros(FRAME, np.uint8)
    frame[25:35, 35:45] = 255  # 5x5 of it in each of the pixels (2..3, 3..4): 6375 / 100
    want = np.zeros(IMAGE, np.uint8)
    want[2:4, 3:5] = 64  # 63.75 rounds to 64
    np.testing.assert_array_equal(module.preprocess(_t(frame))[0].numpy(), want)
    np.testing.assert_array_equal(preprocess(frame), want)


def test_block_mean_rounding_by_hand(module):
    gray = np.zeros(FRAME[:2], np.uint8)
    # the first pixels of the blocks of image row 0, row-major in the block: 50 ones, 50 threes,
    # 50 fives, 50 sevens, 51 ones, 49 threes and a 2 -> sums 50, 150, 250, 350, 51, 149
    fills = [[1] * 50, [3] * 50, [5] * 50, [7] * 50, [1] * 51, [3] * 49 + [2]]
    for col, fill in enumerate(fills):
        block = np.zeros(100, np.uint8)
        block[: len(fill)] = fill
        gray[:10, col * 10 : col * 10 + 10] = block.reshape(10, 10)
    # 0.5, 1.5, 2.5, 3.5 round half to even; 0.51 and 1.49 to the nearest
    want = np.zeros(IMAGE, np.uint8)
    want[0, :6] = [0, 2, 2, 4, 1, 1]
    frame = _gray_frame(gray)
    np.testing.assert_array_equal(module.preprocess(_t(frame))[0].numpy(), want)
    np.testing.assert_array_equal(preprocess(frame), want)


def test_every_block_sum(module):
    """All block sums 0..25500: round half to even of sum / 100, as preprocess gives."""
    cells = IMAGE[0] * IMAGE[1]
    sums = np.arange(0, 255 * 100 + 1)
    sums = np.concatenate([sums, np.zeros(-len(sums) % cells, np.int64)])
    low, rest = np.divmod(sums, 100)
    # pixel k of a block: low + 1 for the first `rest` pixels, low for the others
    pixels = (low[:, None] + (np.arange(100)[None, :] < rest[:, None])).astype(np.uint8)
    n = len(sums) // cells
    gray = (
        pixels.reshape(n, IMAGE[0], IMAGE[1], 10, 10)
        .transpose(0, 1, 3, 2, 4)
        .reshape(n, *FRAME[:2])
    )
    half_even = low + ((rest > 50) | ((rest == 50) & (low % 2 == 1)))
    want = half_even.reshape(n, *IMAGE).astype(np.uint8)
    frames = _gray_frame(gray)
    np.testing.assert_array_equal(preprocess(frames), want)
    np.testing.assert_array_equal(module.preprocess(_t(frames)).numpy(), want)


def test_every_colour(module):
    """All 2^24 BGR colours: the module's grayscale is OpenCV's, byte for byte."""
    pixels = FRAME[0] * FRAME[1]
    codes = np.arange(0, 1 << 24, dtype=np.int64)
    codes = np.concatenate([codes, np.zeros(-len(codes) % pixels, np.int64)])
    bgr = np.stack([codes & 255, (codes >> 8) & 255, codes >> 16], axis=-1).astype(np.uint8)
    frames = bgr.reshape(-1, *FRAME)
    for start in range(0, len(frames), 11):
        chunk = frames[start : start + 11]
        np.testing.assert_array_equal(module.grayscale(_t(chunk)).numpy(), to_grayscale(chunk))


# -------------------------------------------------------------------------- bad input
def _raises(match: str):
    """The scripted ``raise ValueError`` reaches Python as a torch.jit.Error naming it."""
    return pytest.raises(torch.jit.Error, match=rf"ValueError: {match}")


def test_bad_inputs_raise(module, real, background):
    frame = _t(real.frames[0])
    bg = _t(background.image)
    j = torch.zeros(10)
    with _raises("frame must be uint8"):
        module(frame.to(torch.float32), bg, j)
    for shape in [(479, 640, 3), (480, 640), (3, 480, 640), (480, 640, 4), (1, 1, 480, 640, 3)]:
        with _raises("frame must have shape"):
            module(torch.zeros(shape, dtype=torch.uint8), bg, j)
    with _raises("frame is an empty batch"):
        module(torch.zeros((0, *FRAME), dtype=torch.uint8), bg, torch.zeros(0, 10))
    with _raises("background must be"):
        module(frame, bg.to(torch.float32), j)
    with _raises("background must be"):
        module(frame, bg.T.contiguous(), j)
    with _raises("background must be"):
        module(frame, bg[None], j)
    with _raises("joints must be float32"):
        module(frame, bg, j.to(torch.float64))
    for bad in [torch.zeros(9), torch.zeros(2, 10), torch.zeros(1, 10, 1)]:
        with _raises("joints must have shape"):
            module(frame, bg, bad)
    with _raises("joints must have shape"):  # 2 frames, 3 rows of joints
        module(_t(real.frames[:2]), bg, torch.zeros(3, 10))
    with _raises("joints must be finite"):
        module(frame, bg, torch.full((10,), float("nan")))
    with _raises("image must be"):
        module.contact_rate(torch.zeros(IMAGE, dtype=torch.uint8), bg)


def test_unsupported_geometry_writes_nothing(tmp_path):
    # why 2x2 blocks are refused: there OpenCV rounds a block mean of 0.5, 1.5, 2.5 half up
    cfg = ContactConfig(frame_height=96, frame_width=128)
    gray = np.zeros(cfg.frame_shape[:2], np.uint8)
    gray[0, :6] = [1, 1, 3, 3, 5, 5]  # block sums 2, 6, 10 over 4 pixels
    np.testing.assert_array_equal(preprocess(_gray_frame(gray), cfg)[0, :3], [1, 2, 3])
    for cfg in [
        ContactConfig(frame_height=96, frame_width=128),  # 2x2 blocks: OpenCV rounds half up
        ContactConfig(frame_height=500, frame_width=640),  # not a whole multiple
    ]:
        torch.manual_seed(0)
        policy = SFDQNPolicy(QNetwork(NetworkConfig()), contact_cfg=cfg)
        with pytest.raises(ValueError, match="whole multiple"):
            policy.export_torchscript(tmp_path / "p.ts")
        assert not (tmp_path / "p.ts").exists()
        policy.export_torchscript(tmp_path / "net.ts", pipeline=False)  # the network alone


def test_network_only_export(real, joints, tmp_path):
    policy = _policy("deep", preprocess(real.frames), joints)
    policy.export_torchscript(tmp_path / "net.ts", pipeline=False)
    ts = _load(tmp_path / "net.ts")
    images = preprocess(real.frames[:5])
    with torch.no_grad():
        q = ts(_t(images), _t(joints[:5])).numpy()
    np.testing.assert_allclose(q, policy.q_values(images, joints[:5]), rtol=1e-6, atol=1e-7)
