"""The registered environment as libraries see it: a channel axis, a spec that serialises."""

import dataclasses
import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env

from sfdqn.env import ENV_ID, ENV_ID_V0, EnvConfig, SurfaceFollowEnv, env_config
from sfdqn.sim.youbot import ArmConfig


def test_registered_tactile_has_a_channel_axis():
    env = gym.make(ENV_ID, cfg=EnvConfig.smoke())
    assert env.observation_space["tactile"].shape == (1, 48, 64)
    obs, _ = env.reset(seed=3)
    assert obs["tactile"].shape == (1, 48, 64)
    assert obs["tactile"].dtype == np.uint8
    assert env.observation_space.contains(obs)
    plain = SurfaceFollowEnv(EnvConfig.smoke())  # the package's own shape
    base, _ = plain.reset(seed=3)
    assert base["tactile"].shape == (48, 64)
    np.testing.assert_array_equal(obs["tactile"][0], base["tactile"])
    for action in (0, 8, 4):
        a, b = env.step(action)[0], plain.step(action)[0]
        np.testing.assert_array_equal(a["tactile"][0], b["tactile"])
        np.testing.assert_array_equal(a["joints"], b["joints"])


def test_first_version_keeps_its_shape():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # "v0 is out of date"
        env = gym.make(ENV_ID_V0, cfg=EnvConfig.smoke())
    assert env.observation_space["tactile"].shape == (48, 64)
    assert env.reset(seed=0)[0]["tactile"].shape == (48, 64)


def test_gymnasium_check_env_with_channel_axis():
    env = gym.make(ENV_ID, cfg=EnvConfig.smoke(), render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


def test_spec_serialises_and_makes_the_same_env():
    cfg = EnvConfig(arm=ArmConfig(delta=0.0005), surface_kind="sine", base_speed=0.4)
    env = gym.make(ENV_ID, cfg=cfg)
    text = env.spec.to_json()
    json.loads(text)  # plain JSON
    again = gym.make(EnvSpec.from_json(text))
    assert again.unwrapped.cfg == cfg
    assert again.unwrapped.channel_axis is True
    a, b = env.reset(seed=5)[0], again.reset(seed=5)[0]
    np.testing.assert_array_equal(a["tactile"], b["tactile"])


def test_env_config_from_plain_data():
    cfg = EnvConfig.smoke()
    plain = json.loads(json.dumps(dataclasses.asdict(cfg)))  # tuples come back as lists
    assert env_config(plain) == cfg
    assert env_config({}) == EnvConfig()
    with pytest.raises(TypeError, match=r"cfg\.arm: ArmConfig has no field"):
        env_config({"arm": {"dleta": 0.1}})
    with pytest.raises(TypeError, match=r"cfg\.gelsight must be a dict"):
        env_config({"gelsight": 3})
    with pytest.raises(ValueError, match="base_speed"):
        env_config({"base_speed": -1.0})


def test_bad_channel_axis_and_cfg_are_refused():
    with pytest.raises(TypeError, match="channel_axis must be a bool"):
        SurfaceFollowEnv(channel_axis=1)
    with pytest.raises(TypeError, match="cfg must be an EnvConfig or a dict"):
        SurfaceFollowEnv(cfg=3)


def test_stable_baselines3_check_env_sees_an_image():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.preprocessing import is_image_space

    env = gym.make(ENV_ID, cfg=EnvConfig.smoke())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warns about every space it cannot use as is
        sb3_check_env(env.unwrapped, warn=True)
    assert is_image_space(env.observation_space["tactile"], check_channels=True)
    assert not is_image_space(SurfaceFollowEnv(EnvConfig.smoke()).observation_space["tactile"])
