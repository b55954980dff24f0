import hashlib
import json
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sfdqn.actions import NUM_ACTIONS
from sfdqn.config import RewardConfig
from sfdqn.dataset import (
    DATASET_FORMAT_VERSION,
    DatasetConfig,
    OfflineDataset,
    synthetic_action_subsets,
    synthetic_dataset,
    true_good_actions,
)


@pytest.fixture(scope="module")
def ds() -> OfflineDataset:
    return synthetic_dataset(300, np.random.default_rng(0))


def tiny(num_frames: int = 3) -> dict:
    """A hand-built 2-unit, 3-frame dataset (one episode: f0 -a-> f1 -b-> f2)."""
    return {
        "images": np.zeros((num_frames, 48, 64), np.uint8),
        "joints": np.zeros((num_frames, 10), np.float32),
        "contact_rates": np.array([10.0, 30.0, 50.0], np.float32)[:num_frames],
        "penetration": np.zeros(num_frames, np.float32),
        "probe_contact_rates": np.full((num_frames, 9), np.nan, np.float32),
        "obs_index": np.array([0, 1]),
        "next_obs_index": np.array([1, 2]),
        "action": np.array([3, 8]),
        "reward": np.array([10.0, 0.0], np.float32),
        "terminated": np.array([False, True]),
        "truncated": np.array([False, False]),
        "episode": np.array([0, 0]),
    }


def test_hand_built_dataset_and_views():
    d = OfflineDataset(**tiny(), meta={"seed": 1})
    assert (d.num_frames, d.num_units) == (3, 2)
    np.testing.assert_array_equal(d.contact_rate, [10.0, 30.0])
    np.testing.assert_array_equal(d.next_contact_rate, [30.0, 50.0])
    assert not d.images.flags.writeable


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("images", np.zeros((3, 64, 48), np.uint8), "images must have shape"),
        ("images", np.zeros((3, 48, 64), np.float32), "images must have dtype uint8"),
        ("action", np.array([3, 9]), "action must lie in 0..8"),
        ("obs_index", np.array([0, 3]), "obs_index must lie in"),
        ("episode", np.array([1, 0]), "non-decreasing"),
        ("contact_rates", np.array([10.0, -1.0, 5.0], np.float32), "contact_rates must be"),
        ("joints", np.full((3, 10), np.nan, np.float32), "joints contains NaN"),
        ("reward", np.array([1.0], np.float32), "reward has 1 units"),
    ],
)
def test_invalid_arrays_are_refused(name, value, message):
    arrays = tiny()
    arrays[name] = value
    with pytest.raises(ValueError, match=message):
        OfflineDataset(**arrays)


def test_meta_must_be_json():
    with pytest.raises(ValueError, match="JSON"):
        OfflineDataset(**tiny(), meta={"bad": object()})


def test_synthetic_dataset_structure(ds):
    assert ds.num_units == 300
    # sequential collection: s' of a unit is s of the next one within an episode
    same_episode = ds.episode[1:] == ds.episode[:-1]
    np.testing.assert_array_equal(
        ds.next_obs_index[:-1][same_episode], ds.obs_index[1:][same_episode]
    )
    # ContactRate is the blob area: rewards follow Eq. 2 of ContactRate(s')
    expected = np.where((ds.next_contact_rate >= 20) & (ds.next_contact_rate <= 40), 10.0, 0.0)
    np.testing.assert_array_equal(ds.reward, expected)
    # Algorithm 1's partial rule (units_num = 1, 2, ... with units_num % 10 < 5) never picks
    # from the excluded subset
    subsets = synthetic_action_subsets()
    partial = np.arange(1, 301) % 10 < 5
    high = ds.contact_rate >= RewardConfig().cr_ideal
    assert not np.isin(ds.action[partial & high], list(subsets.increase)).any()
    assert not np.isin(ds.action[partial & ~high], list(subsets.decrease)).any()
    assert ds.meta["action_subsets"]["unchanged"] == sorted(subsets.unchanged)


def test_synthetic_dataset_follows_algorithm_1_phase():
    # units_num counts from 1 (Algorithm 1): units 1-4 partial rule, 5-9 complete, 10-14 partial
    from sfdqn.behaviour import uses_complete_random_rule

    d = synthetic_dataset(2000, np.random.default_rng(11))
    subsets = synthetic_action_subsets()
    units_num = np.arange(1, d.num_units + 1)
    complete = np.array([uses_complete_random_rule(int(n)) for n in units_num])
    np.testing.assert_array_equal(complete[:10], [0, 0, 0, 0, 1, 1, 1, 1, 1, 0])
    # the subset the partial rule excludes: A_ic at or above cr_ideal, A_dc below
    high = d.contact_rate >= RewardConfig().cr_ideal
    excluded = np.where(
        high, np.isin(d.action, list(subsets.increase)), np.isin(d.action, list(subsets.decrease))
    )
    # the partial rule never draws from it; the complete rule does, about a third of the time,
    # on every phase 5..9 of the period
    assert not excluded[~complete].any(), sorted(set((units_num[excluded & ~complete]).tolist()))
    for phase in range(10):
        assert excluded[units_num % 10 == phase].any() == (phase >= 5), phase


def test_synthetic_is_deterministic():
    a = synthetic_dataset(200, np.random.default_rng(7))
    b = synthetic_dataset(200, np.random.default_rng(7))
    c = synthetic_dataset(200, np.random.default_rng(8))
    assert a.checksum() == b.checksum() != c.checksum()


def test_same_seed_same_file_bytes(tmp_path):
    paths = [tmp_path / "a.npz", tmp_path / "b.npz"]
    for path in paths:
        synthetic_dataset(100, np.random.default_rng(3)).save(path)
    digests = {hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}
    assert len(digests) == 1


def test_round_trip(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    back = OfflineDataset.load(path)
    for name, value in ds.arrays().items():
        np.testing.assert_array_equal(getattr(back, name), value)
        assert getattr(back, name).dtype == value.dtype
    assert back.meta == ds.meta
    assert back.checksum() == ds.checksum()
    assert not list(tmp_path.glob("*.tmp")), "the temporary file must be renamed away"


def test_save_is_atomic_on_failure(ds, tmp_path, monkeypatch):
    path = tmp_path / "d.npz"
    ds.save(path)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        ds.save(path)
    assert path.read_bytes() == before
    assert not list(tmp_path.glob(".*.tmp"))


def test_truncated_file_is_refused(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        OfflineDataset.load(path)


@pytest.mark.parametrize("where", [0.3, 0.6, 0.9])
def test_flipped_byte_is_refused(ds, tmp_path, where):
    path = tmp_path / "d.npz"
    ds.save(path)
    data = bytearray(path.read_bytes())
    data[int(len(data) * where)] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"corrupt|checksum|invalid"):
        OfflineDataset.load(path)


def rewrite(path: Path, change) -> None:
    """Rewrite the npz at ``path`` after ``change(dict_of_arrays)``."""
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    change(arrays)
    np.savez(path, **arrays)


def test_wrong_version_is_refused(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    rewrite(path, lambda a: a.update(__format_version__=np.asarray(DATASET_FORMAT_VERSION + 1)))
    with pytest.raises(ValueError, match=f"format version {DATASET_FORMAT_VERSION + 1}"):
        OfflineDataset.load(path)


def test_rewritten_meta_fails_the_checksum(ds, tmp_path):
    # the meta holds the action subsets that training reads: the checksum covers it
    path = tmp_path / "d.npz"
    ds.save(path)

    def change(a):
        meta = json.loads(a["__meta__"].tobytes())
        meta["action_subsets"]["increase"] = [0]
        a["__meta__"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8)

    rewrite(path, change)
    with pytest.raises(ValueError, match=f"{path}: checksum mismatch"):
        OfflineDataset.load(path)


def test_version_1_files_are_refused_with_the_reason(ds, tmp_path):
    # version 1: the checksum covered the arrays only
    path = tmp_path / "d.npz"
    ds.save(path)
    rewrite(
        path,
        lambda a: a.update(
            __format_version__=np.asarray(1),
            __checksum__=np.frombuffer(ds.checksum().encode(), np.uint8),
        ),
    )
    with pytest.raises(ValueError, match=r"version 1 \(its checksum does not cover the meta"):
        OfflineDataset.load(path)


def test_first_byte_flipped_is_not_a_zip(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    data = bytearray(path.read_bytes())
    data[0] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="does not start as a zip archive"):
        OfflineDataset.load(path)


def test_missing_array_is_refused(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    rewrite(path, lambda a: a.pop("reward"))
    with pytest.raises(ValueError, match=r"missing array\(s\) \['reward'\]"):
        OfflineDataset.load(path)


def test_changed_values_fail_the_checksum(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)

    def change(a):
        a["action"] = a["action"].copy()
        a["action"][0] = (a["action"][0] + 1) % NUM_ACTIONS

    rewrite(path, change)  # a consistent zip whose content changed
    with pytest.raises(ValueError, match="checksum mismatch"):
        OfflineDataset.load(path)


def test_not_a_dataset_file(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(ValueError, match="not an sfdqn dataset"):
        OfflineDataset.load(path)
    with pytest.raises(FileNotFoundError):
        OfflineDataset.load(tmp_path / "nope.npz")


def test_pickled_meta_cannot_sneak_in(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    rewrite(path, lambda a: a.update(__meta__=np.array([{"x": 1}], dtype=object)))
    with pytest.raises(ValueError, match="truncated or corrupt"):
        OfflineDataset.load(path)


def test_file_is_a_plain_zip_of_npy(ds, tmp_path):
    path = tmp_path / "d.npz"
    ds.save(path)
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        meta = json.loads(np.load(path)["__meta__"].tobytes())
    assert "images.npy" in names
    assert meta["source"] == "synthetic"


def test_subset_reindexes_frames(ds):
    sub = ds.subset([5, 6, 7])
    assert sub.num_units == 3
    np.testing.assert_array_equal(sub.contact_rate, ds.contact_rate[5:8])
    np.testing.assert_array_equal(sub.next_contact_rate, ds.next_contact_rate[5:8])
    np.testing.assert_array_equal(sub.images[sub.obs_index], ds.images[ds.obs_index[5:8]])
    assert sub.num_frames <= 6
    with pytest.raises(ValueError, match="duplicates"):
        ds.subset([1, 1])
    with pytest.raises(ValueError, match="must lie in"):
        ds.subset([ds.num_units])


def test_split_is_disjoint_and_complete(ds):
    # tag every frame with its index (joint 1's position) so units can be traced after the split
    joints = ds.joints.copy()
    joints[:, 0] = np.arange(ds.num_frames)
    tagged = replace(ds, joints=joints)
    train, test = tagged.split(0.2, np.random.default_rng(0), block_units=20)

    def units(d):
        return {int(d.joints[o, 0]) for o in d.obs_index}

    assert train.num_units + test.num_units == ds.num_units
    assert 0.15 <= test.num_units / ds.num_units <= 0.35
    assert not units(train) & units(test)
    assert units(train) | units(test) == set(ds.obs_index.tolist())
    # groups (episodes cut into blocks) stay whole
    groups = tagged.split_groups(20)
    in_test = np.array([int(o) in units(test) for o in ds.obs_index])
    for g in np.unique(groups):
        assert len(set(in_test[groups == g])) == 1


def test_split_groups_follow_episodes_and_blocks():
    d = OfflineDataset(
        **{
            **tiny(),
            "obs_index": np.array([0, 1, 0, 1, 0]),
            "next_obs_index": np.array([1, 2, 1, 2, 1]),
            "action": np.zeros(5, np.int64),
            "reward": np.zeros(5, np.float32),
            "terminated": np.zeros(5, bool),
            "truncated": np.zeros(5, bool),
            "episode": np.array([0, 0, 0, 1, 1]),
        }
    )
    np.testing.assert_array_equal(d.split_groups(2), [0, 0, 1, 2, 2])
    np.testing.assert_array_equal(d.split_groups(100), [0, 0, 0, 1, 1])


def test_split_is_deterministic_and_seed_dependent(ds):
    a = ds.split(0.2, np.random.default_rng(1), block_units=20)[1].checksum()
    b = ds.split(0.2, np.random.default_rng(1), block_units=20)[1].checksum()
    c = ds.split(0.2, np.random.default_rng(2), block_units=20)[1].checksum()
    assert a == b != c


def test_split_needs_two_groups():
    d = OfflineDataset(**tiny())
    with pytest.raises(ValueError, match="need at least 2"):
        d.split(0.5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="test_fraction"):
        d.split(1.5, np.random.default_rng(0))


def test_true_good_actions_hand_computed():
    rates = np.array([10.0, 30.0, 50.0])
    probe = np.full((3, 9), np.nan)
    probe[0, :3] = [5.0, 15.0, 45.0]  # below: closer to the band is good; 45 is 5 away, not < 10
    probe[1, :3] = [19.0, 30.0, 40.0]  # inside: staying inside is good
    probe[2, :3] = [60.0, 45.0, 10.0]  # above: 45 is closer; 10 is 10 away, same as 50: not good
    good = true_good_actions(probe, rates, RewardConfig())
    np.testing.assert_array_equal(good[:, :3], [[0, 1, 1], [0, 1, 1], [0, 1, 0]])
    assert not good[:, 3:].any(), "NaN probes are never good"


def test_true_good_actions_of_a_dataset(ds):
    good = true_good_actions(ds)
    assert good.shape == (ds.num_frames, 9)
    # in the synthetic world, below the band every increasing action is truly good
    below = ds.contact_rates < 20
    inc = sorted(synthetic_action_subsets().increase)
    assert good[below][:, inc].all()
    with pytest.raises(ValueError, match="contact_rates is required"):
        true_good_actions(ds.probe_contact_rates)


def test_dataset_config_presets():
    assert DatasetConfig.paper().num_units == 12_000
    assert DatasetConfig.smoke().num_units < 1_000
    with pytest.raises(ValueError, match="test_fraction"):
        replace(DatasetConfig(), test_fraction=0.0)
