"""The offline dataset as a Minari dataset: every array, every boundary, the env spec."""

import os
from dataclasses import replace

import minari
import numpy as np
import pytest

from sfdqn.behaviour import CollectConfig, collect
from sfdqn.cli import main
from sfdqn.env import EnvConfig
from sfdqn.minari_export import (
    check_round_trip,
    default_dataset_id,
    episode_units,
    export_minari,
    load_minari,
)

ENV = EnvConfig.smoke()


@pytest.fixture(scope="module")
def dataset():
    """Algorithm 1 in the smoke world: 90 units in episodes of at most 20, two streams."""
    cfg = CollectConfig(episode_units=20, probe=False)
    return collect(90, seed=4, env_cfg=ENV, cfg=cfg, progress=False, workers=1)


@pytest.fixture(scope="module")
def exported(dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    made = export_minari(dataset, "sfdqn/test-v0", root, env_cfg=ENV)
    return root, made


def test_every_array_and_boundary_round_trips(dataset, exported):
    root, made = exported
    assert (made.episodes, made.steps) == (dataset.num_episodes, 90)
    with pytest.MonkeyPatch.context() as mp:  # as a reader would: two lines
        mp.setenv("MINARI_DATASETS_PATH", str(root))
        loaded = minari.load_dataset("sfdqn/test-v0")
    episodes = list(loaded.iterate_episodes())
    lengths = [len(ep.actions) for ep in episodes]
    assert lengths == list(np.bincount(dataset.episode))  # the episode boundaries
    np.testing.assert_array_equal(np.concatenate([ep.actions for ep in episodes]), dataset.action)
    np.testing.assert_array_equal(np.concatenate([ep.rewards for ep in episodes]), dataset.reward)
    for name, want in (("terminations", dataset.terminated), ("truncations", dataset.truncated)):
        np.testing.assert_array_equal(np.concatenate([getattr(ep, name) for ep in episodes]), want)
    start = 0
    for ep, n in zip(episodes, lengths, strict=True):
        units = np.arange(start, start + n)
        s, s_next = dataset.obs_index[units], dataset.next_obs_index[units]
        tactile = ep.observations["tactile"]
        assert tactile.shape == (n + 1, 1, 48, 64)
        assert tactile.dtype == np.uint8
        np.testing.assert_array_equal(tactile[:-1, 0], dataset.images[s])  # s
        np.testing.assert_array_equal(tactile[1:, 0], dataset.images[s_next])  # s'
        np.testing.assert_array_equal(ep.observations["joints"][1:], dataset.joints[s_next])
        np.testing.assert_array_equal(ep.infos["contact_rate"][1:], dataset.contact_rates[s_next])
        assert ep.terminations[-1] or ep.truncations[-1]
        start += n
    meta = list(loaded.storage.get_episode_metadata(range(len(episodes))))
    for e, info in enumerate(meta):
        np.testing.assert_array_equal(info["background"], dataset.backgrounds[e])
    assert loaded.storage.metadata["sfdqn_dataset_checksum"] == dataset.checksum()
    assert loaded.storage.metadata["sfdqn_version"]
    assert loaded.spec.observation_space["tactile"].shape == (1, 48, 64)


def test_recovered_environment_is_the_collection_world(exported):
    root, _ = exported
    loaded = load_minari("sfdqn/test-v0", root)
    env = loaded.recover_environment()
    assert env.unwrapped.cfg == ENV
    obs, _ = env.reset(seed=0)
    assert loaded.spec.observation_space.contains(obs)


def test_the_datasets_folder_is_left_as_it_was(tmp_path, dataset):
    os.environ.pop("MINARI_DATASETS_PATH", None)
    export_minari(dataset, "sfdqn/here-v0", tmp_path, env_cfg=ENV)
    assert "MINARI_DATASETS_PATH" not in os.environ
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sfdqn"]  # no temporary folder left


def test_round_trip_check_names_what_differs(dataset, exported):
    root, _ = exported
    loaded = load_minari("sfdqn/test-v0", root)
    check_round_trip(dataset, loaded)
    changed = replace(dataset, action=(dataset.action + 1) % 9)
    with pytest.raises(ValueError, match="another offline dataset's checksum"):
        check_round_trip(changed, loaded)


def test_existing_id_refused_unless_overwrite(dataset, exported):
    root, _ = exported
    with pytest.raises(FileExistsError, match="--overwrite"):
        export_minari(dataset, "sfdqn/test-v0", root, env_cfg=ENV)


def test_not_a_chain_is_refused(dataset):
    with pytest.raises(ValueError, match=r"not a chain|several runs"):
        list(episode_units(dataset.subset(np.r_[0:5, 7:20])))
    with pytest.raises(ValueError, match="termination or truncation"):
        list(episode_units(dataset.subset(np.arange(5))))


@pytest.mark.parametrize("bad", ["plain", "a/b/c-v0", "sfdqn/no-version", "sfdqn/x y-v0"])
def test_bad_dataset_id_is_refused(dataset, tmp_path, bad):
    with pytest.raises(ValueError, match="id"):
        export_minari(dataset, bad, tmp_path, env_cfg=ENV)


def test_default_ids():
    assert default_dataset_id("companion") == "sfdqn/companion-v0"
    assert default_dataset_id("smoke", "dataset-n400-s1") == "sfdqn/smoke-dataset-n400-s1-v0"


def test_command_writes_and_refuses_twice(tmp_path, capsys):
    args = ["export-minari", "--preset", "smoke", "--quiet", "--data-dir", str(tmp_path)]
    args += ["--units", "60"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "minari.load_dataset(" in out
    loaded = load_minari("sfdqn/smoke-dataset-n60-s0-v0", tmp_path / "minari")
    assert loaded.total_steps == 60
    assert main(args) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main([*args, "--overwrite"]) == 0
