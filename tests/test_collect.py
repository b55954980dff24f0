"""Algorithm 1 in the simulated world: the collected dataset."""

import hashlib

import numpy as np
import pytest

from sfdqn.actions import ActionSubsets
from sfdqn.behaviour import (
    CollectConfig,
    action_effects_by_test,
    allowed_actions,
    collect,
    default_subsets,
    uses_complete_random_rule,
)
from sfdqn.dataset import OfflineDataset

N = 150


@pytest.fixture(scope="module")
def ds() -> OfflineDataset:
    return collect(N, seed=3, progress=False)


def _digest(ds: OfflineDataset, tmp_path) -> str:
    path = tmp_path / "d.npz"
    ds.save(path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_shapes_and_links(ds):
    assert ds.num_units == N
    assert ds.images.shape[1:] == (48, 64)
    # s' of a unit is s of the next unit inside an episode: each frame stored once
    same_episode = ds.episode[1:] == ds.episode[:-1]
    np.testing.assert_array_equal(
        ds.next_obs_index[:-1][same_episode], ds.obs_index[1:][same_episode]
    )
    assert ds.num_frames == N + ds.num_episodes


def test_rewards_follow_eq2(ds):
    from sfdqn.reward import reward

    np.testing.assert_array_equal(ds.reward, reward(ds.next_contact_rate.astype(np.float64)))


def test_partial_rule_never_picks_excluded(ds):
    subsets = ActionSubsets(**ds.meta["action_subsets"])
    for i, (a, cr) in enumerate(zip(ds.action, ds.contact_rate, strict=True)):
        units_num = i + 1
        assert a in allowed_actions(units_num, float(cr), subsets)
        if not uses_complete_random_rule(units_num):
            excluded = subsets.increase if cr >= 30.0 else subsets.decrease
            assert a not in excluded


def test_episode_ends_are_flagged(ds):
    ends = np.flatnonzero(np.diff(ds.episode)) if ds.num_episodes > 1 else np.array([], int)
    assert np.all(ds.terminated[ends] | ds.truncated[ends])
    assert not np.any(ds.terminated & ds.truncated)


def test_probe_is_recorded_for_states(ds):
    probe = ds.probe_contact_rates[ds.obs_index]
    assert np.all(np.isfinite(probe))
    assert np.all((probe >= 0) & (probe <= 1000))


def test_same_seed_same_bytes(tmp_path):
    a = collect(40, seed=11, progress=False)
    b = collect(40, seed=11, progress=False)
    c = collect(40, seed=12, progress=False)
    for x in (a, b, c):  # timing is the only non-deterministic field
        x.meta.pop("collect_seconds")
    da, db, dc = (_digest(x, tmp_path) for x in (a, b, c))
    assert da == db
    assert da != dc


def test_lost_contact_resets():
    cfg = CollectConfig(lost_contact_patience=1, contact_floor=1000.0)  # every unit "loses" contact
    ds = collect(10, seed=0, cfg=cfg, progress=False)
    assert ds.num_episodes == 10
    assert ds.truncated.all()


def test_default_subsets_partition():
    s = default_subsets()
    assert len(s.increase) + len(s.decrease) + len(s.unchanged) == 9
    assert 4 in s.unchanged  # the still action


def test_effects_by_test_agree_with_analysis_on_the_strong_moves():
    _, effects = action_effects_by_test(20, seed=0)
    assert effects.shape == (20, 9)
    # the still action moves nothing but the base and the camera noise
    assert np.abs(effects[:, 4]).mean() < 2.0
    s = default_subsets()
    mean = effects.mean(axis=0)
    assert all(mean[a] >= 0 for a in s.increase)
    assert all(mean[a] <= 0 for a in s.decrease)


def test_bad_num_units():
    with pytest.raises(ValueError, match="num_units"):
        collect(0, seed=0, progress=False)


def test_same_dataset_whatever_the_number_of_processes():
    one = collect(60, seed=4, progress=False, workers=1)
    two = collect(60, seed=4, progress=False, workers=2)
    assert one.checksum() == two.checksum()
    # the streams are contiguous shares of units_num: Algorithm 1's alternation is global
    assert one.meta["collect_cfg"]["streams"] == 2


def test_one_stream_differs_from_two():
    from sfdqn.behaviour import CollectConfig

    a = collect(40, seed=4, progress=False, cfg=CollectConfig(streams=1))
    b = collect(40, seed=4, progress=False)
    assert a.checksum() != b.checksum()
