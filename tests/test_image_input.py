"""The network's input as a config choice (NetworkConfig.image_input), end to end.

The collection records each episode's background; ``sfdqn.inputs.dataset_input`` makes the
difference or the mask of a dataset from them; ``sfdqn.dqn.train`` refuses a dataset that does
not hold the images its network reads; the results store transforms the data for such a network
and keys its runs apart, while the keys of every raw run stay what they were
(``sfdqn.config.key_view``); the policy makes the same input from a captured background.
"""

from dataclasses import asdict, fields, replace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sfdqn.config import KEY_NEUTRAL_DEFAULTS, key_view, stored_config
from sfdqn.contact import Background, contact_rate
from sfdqn.dataset import OfflineDataset, synthetic_dataset
from sfdqn.dqn import DQNConfig, train
from sfdqn.env import EnvConfig
from sfdqn.experiments.input_study import check_backgrounds, episode_backgrounds
from sfdqn.experiments.stages import get_dataset, get_split, get_training, run_key
from sfdqn.experiments.store import Store, fingerprint
from sfdqn.fileio import with_digest
from sfdqn.inputs import INPUT_META_KEY, dataset_input, dataset_input_kind, network_input
from sfdqn.networks import PAPER_IMAGE_INPUT, NetworkConfig, QNetwork
from sfdqn.policy import SFDQNPolicy
from sfdqn.presets import ReproduceConfig
from sfdqn.sim.gelsight import GelSightConfig
from sfdqn.sim.youbot import ArmConfig

SMOKE = ReproduceConfig.smoke()
THRESHOLD = SMOKE.env.contact.threshold


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    store = Store(tmp_path_factory.mktemp("image-input"))
    ds = get_dataset(SMOKE, store, progress=False, workers=1)
    return store, ds


# ------------------------------------------------------------------ key-neutral defaults
_PARENTS = {"network": NetworkConfig, "arm": ArmConfig, "gelsight": GelSightConfig}


# the neutral value each field had before it existed; only the network input's default moved
_MOVED_DEFAULTS = {("network", "image_input"): "disc"}


@pytest.mark.parametrize("entry", sorted(KEY_NEUTRAL_DEFAULTS), ids=lambda e: ".".join(e))
def test_each_neutral_value_is_the_fields_default_or_the_presets(entry):
    parent, name = entry
    defaults = {f.name: getattr(_PARENTS[parent](), f.name) for f in fields(_PARENTS[parent])}
    assert name in defaults
    assert defaults[name] == _MOVED_DEFAULTS.get(entry, KEY_NEUTRAL_DEFAULTS[entry])
    if entry in _MOVED_DEFAULTS:  # the presets keep the value the results were stored under
        for preset in (DQNConfig.paper(), DQNConfig.smoke(), ReproduceConfig.companion().dqn):
            assert getattr(preset.network, name) == KEY_NEUTRAL_DEFAULTS[entry]


def test_default_input_is_the_disc_and_the_presets_read_raw():
    assert NetworkConfig().image_input == "disc"
    assert DQNConfig().network.image_input == "disc"
    assert DQNConfig.paper("deep").network.image_input == PAPER_IMAGE_INPUT == "raw"
    for name in ("companion", "paper", "smoke"):
        assert ReproduceConfig.named(name).dqn.network.image_input == "raw"


def test_a_stored_config_without_the_field_reads_as_it_was_stored():
    old = {k: v for k, v in asdict(NetworkConfig(model="deep")).items() if k != "image_input"}
    assert stored_config(NetworkConfig, old, "network").image_input == "raw"
    assert DQNConfig(network=old).network.image_input == "raw"
    new = asdict(NetworkConfig(image_input="mask"))
    assert stored_config(NetworkConfig, new, "network").image_input == "mask"
    with pytest.raises(TypeError, match="dict"):
        stored_config(NetworkConfig, ["shallow"], "network")
    with pytest.raises(TypeError, match="colour"):
        stored_config(NetworkConfig, {**new, "colour": True}, "network")


def test_a_policy_file_without_the_field_loads_as_raw(tmp_path):
    policy = SFDQNPolicy(QNetwork(NetworkConfig(image_input="raw")))
    path = tmp_path / "old.policy.pt"
    policy.save(path)
    obj = torch.load(path, weights_only=True)
    del obj["network"]["image_input"]  # as written before the field existed
    torch.save(with_digest(obj), path)
    assert SFDQNPolicy.load(path).image_input == "raw"


def test_key_view_drops_only_neutral_defaults():
    dqn = asdict(DQNConfig.paper())
    view = key_view({"dqn": dqn})
    assert "image_input" not in view["dqn"]["network"]
    assert view["dqn"]["network"]["model"] == "shallow"
    # the fingerprint of today's default is the one of the config before the field existed
    before = {**dqn, "network": {k: v for k, v in dqn["network"].items() if k != "image_input"}}
    assert fingerprint({"dqn": dqn}) == fingerprint({"dqn": before})
    mask = asdict(replace(DQNConfig.paper(), network=NetworkConfig(image_input="mask")))
    assert key_view(mask)["network"]["image_input"] == "mask"
    assert fingerprint({"dqn": mask}) != fingerprint({"dqn": dqn})
    # the same name under another parent, or another value, is kept
    assert key_view({"other": {"image_input": "raw"}}) == {"other": {"image_input": "raw"}}
    assert key_view({"arm": {"position_noise": 0.001}}) == {"arm": {"position_noise": 0.001}}
    assert key_view({"arm": {"position_noise": 0}}) == {"arm": {}}
    assert key_view({"arm": {"position_noise": False}}) == {"arm": {"position_noise": False}}
    env = key_view(asdict(EnvConfig()))
    assert "background_shift_px" not in env["gelsight"]
    assert "noise_scale_range" not in env["gelsight"]


# ------------------------------------------------------------------ recorded backgrounds
def test_collection_records_each_episodes_background(smoke):
    _, ds = smoke
    assert ds.backgrounds is not None
    assert ds.backgrounds.shape == (int(ds.episode.max()) + 1, 48, 64)
    assert ds.backgrounds.dtype == np.uint8
    assert len(np.unique(ds.backgrounds.reshape(len(ds.backgrounds), -1), axis=0)) == len(
        ds.backgrounds
    )  # each reset draws a new camera
    check_backgrounds(SMOKE, ds)  # Eq. 1 against them gives every stored ContactRate
    # and they are the ones an independent re-collection recovers (it checks ds.backgrounds)
    np.testing.assert_array_equal(episode_backgrounds(SMOKE, ds), ds.backgrounds)


def test_backgrounds_survive_split_and_file(smoke, tmp_path):
    _, ds = smoke
    train_ds, test_ds = get_split(SMOKE, ds)
    for part in (train_ds, test_ds):
        np.testing.assert_array_equal(part.backgrounds, ds.backgrounds)
        bg = part.frame_backgrounds()
        for f in range(0, part.num_frames, 37):
            rate = contact_rate(part.images[f], bg[f], SMOKE.env.contact)
            assert np.float32(rate) == part.contact_rates[f]
    ds.save(tmp_path / "d.npz")
    back = OfflineDataset.load(tmp_path / "d.npz")
    np.testing.assert_array_equal(back.backgrounds, ds.backgrounds)
    assert back.checksum() == ds.checksum()


def test_a_tampered_background_is_refused(smoke, tmp_path):
    _, ds = smoke
    bad = ds.backgrounds.copy()
    bad[0, 0, 0] ^= 1
    path = tmp_path / "d.npz"
    ds.save(path)
    with np.load(path, allow_pickle=False) as npz:
        payload = {k: npz[k] for k in npz.files}
    payload["backgrounds"] = bad
    np.savez(path, **payload)
    with pytest.raises(ValueError, match="checksum mismatch"):
        OfflineDataset.load(path)


def test_bad_backgrounds_are_refused(smoke):
    _, ds = smoke
    with pytest.raises(ValueError, match="uint8"):
        replace(ds, backgrounds=ds.backgrounds.astype(np.int16))
    with pytest.raises(ValueError, match="shape"):
        replace(ds, backgrounds=ds.backgrounds[:, :10])
    with pytest.raises(ValueError, match="episode"):
        replace(ds, backgrounds=ds.backgrounds[:1])
    bare = replace(ds, backgrounds=None)
    with pytest.raises(ValueError, match="no backgrounds"):
        bare.frame_backgrounds()
    with pytest.raises(ValueError, match="no backgrounds"):
        dataset_input(bare, "mask", THRESHOLD)


# ------------------------------------------------------------------ the transformed data
def test_dataset_input_by_hand(smoke):
    _, ds = smoke
    assert dataset_input(ds, "raw", THRESHOLD) is ds
    mask = dataset_input(ds, "mask", THRESHOLD)
    diff = dataset_input(ds, "difference", THRESHOLD)
    assert dataset_input_kind(ds) == "raw"
    assert mask.meta[INPUT_META_KEY] == "mask"
    assert dataset_input_kind(diff) == "difference"
    frames = ds.frame_backgrounds()
    for f in (0, ds.num_frames // 2, ds.num_frames - 1):
        by_hand = np.abs(ds.images[f].astype(int) - frames[f].astype(int))
        np.testing.assert_array_equal(diff.images[f], by_hand)
        np.testing.assert_array_equal(mask.images[f], np.where(by_hand > THRESHOLD, 255, 0))
        # the mask's pixels are exactly what Eq. 1 counts
        assert np.count_nonzero(mask.images[f]) / mask.images[f].size * 1000 == pytest.approx(
            float(ds.contact_rates[f]), abs=1e-3
        )
    for name in ("joints", "contact_rates", "action", "reward", "episode"):
        np.testing.assert_array_equal(getattr(mask, name), getattr(ds, name))
    assert mask.checksum() != ds.checksum() != diff.checksum()
    assert dataset_input(mask, "mask", THRESHOLD) is mask
    with pytest.raises(ValueError, match="holds 'mask' images"):
        dataset_input(mask, "difference", THRESHOLD)
    with pytest.raises(ValueError, match="unknown network input"):
        dataset_input(ds, "edges", THRESHOLD)


def test_train_refuses_data_of_another_input():
    ds = synthetic_dataset(300, np.random.default_rng(0))
    train_ds, test_ds = ds.split(0.3, np.random.default_rng(0), block_units=20)
    cfg = DQNConfig.smoke(num_steps=4, eval_every=2)
    mask_cfg = replace(cfg, network=replace(cfg.network, image_input="mask"))
    with pytest.raises(ValueError, match="reads 'mask' images but the train dataset holds 'raw'"):
        train(train_ds, test_ds, mask_cfg, seed=0, progress=False)
    tagged = replace(test_ds, meta={**test_ds.meta, INPUT_META_KEY: "mask"})
    with pytest.raises(ValueError, match="reads 'raw' images but the test dataset holds 'mask'"):
        train(train_ds, tagged, cfg, seed=0, progress=False)


def test_store_trains_a_mask_network_on_the_mask(smoke):
    store, ds = smoke
    train_ds, test_ds = get_split(SMOKE, ds)
    dqn = replace(SMOKE.dqn, num_steps=20, eval_every=10)
    mask = replace(dqn, network=replace(dqn.network, image_input="mask"))
    raw_key = run_key(SMOKE, dqn, 0, train_ds, test_ds)
    mask_key = run_key(SMOKE, mask, 0, train_ds, test_ds)
    assert raw_key != mask_key
    rec = get_training(SMOKE, store, train_ds, test_ds, mask, seed=0, name="m", progress=False)
    assert rec.meta["fingerprint"] == mask_key
    policy = rec.policy()
    assert policy.image_input == "mask"
    # the stored network was fitted to the mask: its image statistics are the mask's
    fit = dataset_input(train_ds, "mask", THRESHOLD)
    assert float(policy.q_net.image_mean.mean()) == pytest.approx(
        float(fit.images.mean()) / 255.0, rel=0.05
    )
    # the same call finds it again, and drops a checkpoint left by a kill after the record
    stale = store.path("m.ckpt.pt")
    stale.write_bytes(b"left by a killed run")
    again = get_training(SMOKE, store, train_ds, test_ds, mask, seed=0, name="m", progress=False)
    assert again.meta["fingerprint"] == mask_key
    assert not stale.exists()


# ------------------------------------------------------------------ the policy
def _policy(kind: str, background=None) -> SFDQNPolicy:
    torch.manual_seed(0)
    return SFDQNPolicy(QNetwork(NetworkConfig(image_input=kind)), background=background)


def test_policy_makes_its_input_from_the_background():
    rng = np.random.default_rng(1)
    bg = rng.integers(0, 200, size=(48, 64), dtype=np.uint8)
    images = np.clip(bg.astype(int) + rng.integers(-30, 30, size=(5, 48, 64)), 0, 255).astype(
        np.uint8
    )
    joints = np.zeros((5, 10), dtype=np.float32)
    raw = _policy("raw")
    np.testing.assert_array_equal(raw.network_images(images), images)
    for kind in ("difference", "mask"):
        policy = _policy(kind)
        with pytest.raises(ValueError, match=f"reads the '{kind}' image"):
            policy.q_values(images, joints)
        want = network_input(images, bg, kind, THRESHOLD)
        np.testing.assert_array_equal(policy.network_images(images, bg), want)
        policy.background = Background(bg)
        np.testing.assert_array_equal(policy.network_images(images), want)
        with torch.inference_mode():
            direct = policy.q_net(torch.as_tensor(want), torch.as_tensor(joints)).numpy()
        np.testing.assert_allclose(policy.q_values(images, joints), direct, rtol=1e-6)
        # one background per image
        per_image = np.repeat(bg[None], 5, axis=0)
        np.testing.assert_array_equal(policy.network_images(images, per_image), want)


def test_decide_needs_a_background_for_the_mask():
    frame = np.full((480, 640, 3), 120, dtype=np.uint8)
    with pytest.raises(ValueError, match="capture it first"):
        _policy("mask").decide(frame, np.zeros(10))
    policy = _policy("mask")
    policy.capture_background(frame)
    out = policy.decide(frame, np.zeros(10))
    assert out.contact_rate == 0.0
    assert 0 <= out.action < 9


def test_policy_file_keeps_the_input(tmp_path):
    _policy("difference").save(tmp_path / "p.pt")
    assert SFDQNPolicy.load(tmp_path / "p.pt").image_input == "difference"


def test_closed_loop_controller_captures_the_episode_background():
    from sfdqn.env import SurfaceFollowEnv
    from sfdqn.following import SFDQNController

    env = SurfaceFollowEnv(EnvConfig.smoke())
    obs, info = env.reset(seed=3, options={"penetration": 0.5})
    policy = _policy("mask")
    controller = SFDQNController(policy)
    with pytest.raises(ValueError, match="capture it first"):
        controller(obs, info)  # before reset: no background yet
    controller.reset(env)
    bg = env.background_image
    want = policy.greedy_actions(obs["tactile"][None], obs["joints"][None], bg)[0]
    assert controller(obs, info) == want
    mask = network_input(obs["tactile"], bg, "mask", THRESHOLD)
    assert np.count_nonzero(mask) / mask.size * 1000 == pytest.approx(info["contact_rate"])
    raw = SFDQNController(_policy("raw"))
    raw.reset(env)
    assert 0 <= raw(obs, info) < 9
    env.close()


# ------------------------------------------------------------------ the centred mask
def _frame_with(pixels):
    """A background of 100 and an image with the given pixels raised by 50."""
    bg = np.full((48, 64), 100, dtype=np.uint8)
    img = bg.copy()
    for r, c in pixels:
        img[r, c] = 150
    return img, bg


def test_centred_mask_by_hand():
    from sfdqn.inputs import CENTRE, centre_shift

    assert CENTRE == (24, 32)
    img, bg = _frame_with([(0, 0), (1, 0), (2, 0)])  # centroid (1, 0)
    out = network_input(img, bg, "centred_mask", THRESHOLD)
    assert sorted(zip(*np.nonzero(out), strict=True)) == [(23, 32), (24, 32), (25, 32)]
    # a half-pixel centroid rounds half up: rows 0 and 1 (mean 0.5) move by 24 - 0.5 -> 24
    img, bg = _frame_with([(0, 5), (1, 5)])
    mask = network_input(img, bg, "mask", THRESHOLD)
    assert centre_shift(mask) == (24, 27)
    out = network_input(img, bg, "centred_mask", THRESHOLD)
    assert sorted(zip(*np.nonzero(out), strict=True)) == [(24, 32), (25, 32)]
    # pixels moved past the edge are dropped; an empty mask stays empty
    img, bg = _frame_with([(0, 0), (47, 63)])  # centroid (23.5, 31.5): shift (1, 1)
    out = network_input(img, bg, "centred_mask", THRESHOLD)
    assert sorted(zip(*np.nonzero(out), strict=True)) == [(1, 1)]
    empty = network_input(bg, bg, "centred_mask", THRESHOLD)
    assert not empty.any()
    assert centre_shift(empty) == (0, 0)


@settings(max_examples=40, deadline=None)
@given(
    rows=st.integers(0, 47),
    cols=st.integers(0, 63),
    h=st.integers(1, 12),
    w=st.integers(1, 12),
)
def test_centred_mask_keeps_a_blob_and_centres_it(rows, cols, h, w):
    pixels = [
        (r, c) for r in range(rows, min(rows + h, 48)) for c in range(cols, min(cols + w, 64))
    ]
    img, bg = _frame_with(pixels)
    mask = network_input(img, bg, "mask", THRESHOLD)
    out = network_input(img, bg, "centred_mask", THRESHOLD)
    # a blob no larger than the image keeps every pixel (the shift moves it inside)
    assert np.count_nonzero(out) == np.count_nonzero(mask) == len(pixels)
    r, c = np.nonzero(out)
    assert abs(r.mean() - 24) <= 0.5
    assert abs(c.mean() - 32) <= 0.5
    # the same blob anywhere gives the same centred mask
    shifted, bg2 = _frame_with([(p - rows, q - cols) for p, q in pixels])
    np.testing.assert_array_equal(network_input(shifted, bg2, "centred_mask", THRESHOLD), out)


def test_disc_by_hand():
    from sfdqn.inputs import DISC_RANK

    assert DISC_RANK[24, 32] == 0  # the centre first
    # then its four neighbours at distance 1, row by row, left to right
    assert [DISC_RANK[23, 32], DISC_RANK[24, 31], DISC_RANK[24, 33], DISC_RANK[25, 32]] == [
        1,
        2,
        3,
        4,
    ]
    assert sorted(DISC_RANK.ravel().tolist()) == list(range(48 * 64))
    img, bg = _frame_with([(0, 0), (47, 63), (10, 40)])  # 3 pixels anywhere
    out = network_input(img, bg, "disc", THRESHOLD)
    assert sorted(zip(*np.nonzero(out), strict=True)) == [(23, 32), (24, 31), (24, 32)]
    assert set(np.unique(out)) == {0, 255}
    img, bg = _frame_with([(5, c) for c in range(5)])  # 5 pixels: the centre and its cross
    out = network_input(img, bg, "disc", THRESHOLD)
    assert sorted(zip(*np.nonzero(out), strict=True)) == [
        (23, 32),
        (24, 31),
        (24, 32),
        (24, 33),
        (25, 32),
    ]
    assert not network_input(bg, bg, "disc", THRESHOLD).any()
    full = np.full((48, 64), 200, np.uint8)
    assert network_input(full, bg, "disc", THRESHOLD).all()  # every pixel in contact


@settings(max_examples=40, deadline=None)
@given(
    pixels=st.sets(st.tuples(st.integers(0, 47), st.integers(0, 63)), max_size=300),
    shuffle=st.randoms(use_true_random=False),
)
def test_disc_keeps_the_area_and_forgets_the_shape(pixels, shuffle):
    img, bg = _frame_with(sorted(pixels))
    out = network_input(img, bg, "disc", THRESHOLD)
    mask = network_input(img, bg, "mask", THRESHOLD)
    # the same pixel count, so the same ContactRate (Eq. 1)
    assert np.count_nonzero(out) == np.count_nonzero(mask) == len(pixels)
    rate = contact_rate(img, bg, SMOKE.env.contact)
    assert rate == pytest.approx(np.count_nonzero(out) / out.size * 1000)
    # any other set of as many pixels gives the same disc; a batch equals image by image
    other = shuffle.sample([(r, c) for r in range(48) for c in range(64)], len(pixels))
    img2, bg2 = _frame_with(other)
    np.testing.assert_array_equal(network_input(img2, bg2, "disc", THRESHOLD), out)
    batch = network_input(np.stack([img, img2]), bg, "disc", THRESHOLD)
    np.testing.assert_array_equal(batch, np.stack([out, out]))


def test_contact_centroids(smoke):
    from sfdqn.experiments.input_study import contact_centroids

    _, ds = smoke
    real, sim = contact_centroids(SMOKE, ds)
    assert real.shape == (48, 2)  # every real press changes pixels
    assert sim.shape[1] == 2
    assert 0 < len(sim) <= ds.num_frames
    for where in (real, sim):
        assert np.all((where >= 0) & (where <= [47, 63]))
