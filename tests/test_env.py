import subprocess
import sys
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sfdqn.env import ENV_ID, EnvConfig, SurfaceFollowEnv
from sfdqn.sim.surface import SURFACE_KINDS

FAST_TOLERANCE = 3.0


@pytest.fixture
def env():
    e = SurfaceFollowEnv(EnvConfig.smoke())
    yield e
    e.close()


def test_check_env():
    env = gym.make(ENV_ID, cfg=EnvConfig.smoke(), render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_registered_with_time_limit():
    e = gym.make(ENV_ID, cfg=EnvConfig.smoke())
    assert e.spec.max_episode_steps == 200
    e.reset(seed=0)
    truncated = False
    for _ in range(200):
        _, _, terminated, truncated, _ = e.step(4)
        assert not terminated
    assert truncated
    e.close()


def test_import_sfdqn_does_not_register():
    code = "import gymnasium, sfdqn; print('sfdqn/SurfaceFollow-v1' in gymnasium.registry)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_spaces_and_info(env):
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["tactile"].shape == (48, 64)
    assert obs["tactile"].dtype == np.uint8
    assert obs["joints"].shape == (10,)
    assert obs["joints"].dtype == np.float32
    for key in ("contact_rate", "penetration", "contact_force", "limit_hit", "unsafe"):
        assert key in info
    assert info["penetration"] > 0  # starts in contact
    obs, reward, _, truncated, info = env.step(4)
    assert reward in (0.0, 10.0)
    assert reward == (10.0 if 20 <= info["contact_rate"] <= 40 else 0.0)
    assert info["reward_band"] is (20 <= info["contact_rate"] <= 40)
    assert not truncated


def test_frame_option_matches_observation():
    e = SurfaceFollowEnv(EnvConfig(return_frame=True))
    obs, info = e.reset(seed=3)
    assert info["frame"].shape == (480, 640, 3)
    from sfdqn.contact import preprocess

    assert np.array_equal(preprocess(info["frame"]), obs["tactile"])
    assert (
        e.unwrapped.get_state().world.camera.background.contact_rate(obs["tactile"])
        == info["contact_rate"]
    )


def _rollout(seed, actions, kind="plank"):
    e = SurfaceFollowEnv(EnvConfig(return_frame=True))
    _, info = e.reset(seed=seed, options={"surface": kind})
    frames = [info["frame"].tobytes()]
    for a in actions:
        _, _, _, _, info = e.step(a)
        frames.append(info["frame"].tobytes())
    return frames


def test_same_seed_identical_frames():
    actions = [8, 0, 4, 2, 6, 7, 1]
    assert _rollout(11, actions) == _rollout(11, actions)
    assert _rollout(11, actions) != _rollout(12, actions)


def test_save_restore_is_exact(env):
    env.reset(seed=5, options={"surface": "sine"})
    for a in (8, 8, 3):
        env.step(a)
    snap = env.get_state()
    first = [env.step(a) for a in (6, 2, 4, 7)]
    env.set_state(snap)
    second = [env.step(a) for a in (6, 2, 4, 7)]
    for (o1, r1, t1, _, i1), (o2, r2, t2, _, i2) in zip(first, second, strict=True):
        assert np.array_equal(o1["tactile"], o2["tactile"])
        assert np.array_equal(o1["joints"], o2["joints"])
        assert (r1, t1, i1["contact_rate"], i1["penetration"]) == (
            r2,
            t2,
            i2["contact_rate"],
            i2["penetration"],
        )


def test_probe_actions_restores_state_and_predicts_steps(env):
    env.reset(seed=9, options={"penetration": 0.5})
    snap = env.get_state()
    rates = env.probe_actions()
    assert rates.shape == (9,)
    assert rates.dtype == np.float64
    assert np.array_equal(rates, env.probe_actions())  # deterministic, no randomness consumed
    for a in range(9):
        env.set_state(snap)
        _, _, _, _, info = env.step(a)
        assert abs(info["contact_rate"] - rates[a]) <= FAST_TOLERANCE
    env.set_state(snap)
    env.probe_actions()
    assert env.get_state().rng_state == snap.rng_state
    # pressing (joint 3 forward) raises ContactRate, lifting lowers it
    assert rates[7] > rates[4] > rates[1]


def test_step_after_probe_reuses_it_byte_for_byte():
    cfg = EnvConfig(fast_observation=True)
    probed, plain = SurfaceFollowEnv(cfg), SurfaceFollowEnv(cfg)
    for e in (probed, plain):
        e.reset(seed=4, options={"penetration": 0.5})
    for a in (7, 0, 4, 8, 3):
        rates = probed.probe_actions()
        obs_p, r_p, term_p, _, info_p = probed.step(a)
        obs_q, r_q, term_q, _, info_q = plain.step(a)
        assert obs_p["tactile"].tobytes() == obs_q["tactile"].tobytes()
        assert obs_p["joints"].tobytes() == obs_q["joints"].tobytes()
        assert (r_p, term_p) == (r_q, term_q)
        assert info_p == info_q
        assert info_p["contact_rate"] == rates[a]
    # a reset or set_state between probe and step drops the probe
    snap = probed.get_state()
    probed.probe_actions()
    probed.set_state(snap)
    plain.set_state(snap)
    assert probed.step(2)[0]["tactile"].tobytes() == plain.step(2)[0]["tactile"].tobytes()


def test_fast_observation_agrees():
    full = SurfaceFollowEnv(EnvConfig())
    fast = SurfaceFollowEnv(EnvConfig(fast_observation=True))
    for e in (full, fast):
        e.reset(seed=2, options={"penetration": 0.5})
    for a in (8, 4, 0, 7):
        _, _, _, _, i_full = full.step(a)
        _, _, _, _, i_fast = fast.step(a)
        assert abs(i_full["contact_rate"] - i_fast["contact_rate"]) <= FAST_TOLERANCE


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_every_surface_runs(env, kind):
    _, info = env.reset(seed=1, options={"surface": kind})
    assert info["surface"] == kind
    for a in (8, 4, 0):
        *_, info = env.step(a)
        assert np.isfinite(info["contact_rate"])


def test_unsafe_contact_terminates(env):
    env.reset(seed=0, options={"penetration": 1.4, "surface": "flat"})
    terminated = False
    for _ in range(40):
        _, _, terminated, _, info = env.step(7)  # press
        if terminated:
            break
    assert terminated
    assert info["unsafe"]
    assert info["penetration"] > env.cfg.gelsight.unsafe_penetration


def test_losing_contact_does_not_terminate(env):
    env.reset(seed=0, options={"penetration": 0.3})
    for _ in range(30):
        _, _, terminated, _, info = env.step(1)  # lift
        assert not terminated
    assert info["penetration"] == 0.0
    assert info["contact_rate"] <= 1.0


def test_options(env):
    _, info = env.reset(
        seed=0, options={"joints": (1.31, 1.25), "base_speed": 0.0, "penetration": 0.4}
    )
    assert info["penetration"] == pytest.approx(0.4, abs=1e-6)
    x0 = info["sensor_pose"][0]
    _, _, _, _, info = env.step(4)
    assert info["sensor_pose"][0] == pytest.approx(x0)
    obs, _ = env.reset(seed=0, options={"joints": (1.31, 1.25)})
    assert obs["joints"][2:4] == pytest.approx([1.31, 1.25])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"options": {"surface": "glass"}}, ValueError, "unknown surface"),
        ({"options": {"joints": (float("nan"), 1.0)}}, ValueError, "finite"),
        ({"options": {"joints": (1.0,)}}, ValueError, "pair"),
        ({"options": {"joints": (9.0, 1.0)}}, ValueError, "limits"),
        ({"options": {"base_speed": float("nan")}}, ValueError, "finite"),
        ({"options": {"base_speed": "fast"}}, TypeError, "number"),
        ({"options": {"base_speed": -1e9}}, ValueError, r"must lie in \[0, 20\] mm per step"),
        ({"options": {"base_speed": 1e9}}, ValueError, r"must lie in \[0, 20\] mm per step"),
        ({"options": {"joints": ("0.1", "0.2")}}, TypeError, "angles in rad"),
        ({"options": {"joints": (True, False)}}, TypeError, "angles in rad"),
        ({"options": {"joints": np.array([True, False])}}, TypeError, "angles in rad"),
        ({"options": {"penetration": 5.0}}, ValueError, "penetration"),
        ({"options": {"colour": 1}}, ValueError, "unknown reset option"),
        ({"seed": "7"}, TypeError, "seed"),
        ({"seed": 1.5}, TypeError, "seed"),
    ],
)
def test_bad_reset(env, kwargs, error, match):
    with pytest.raises(error, match=match):
        env.reset(**kwargs)


def test_the_base_speed_has_a_physical_bound():
    from dataclasses import replace

    from sfdqn.env import MAX_BASE_SPEED, EnvConfig

    assert replace(EnvConfig(), base_speed=MAX_BASE_SPEED).base_speed == MAX_BASE_SPEED
    with pytest.raises(ValueError, match="base_speed"):
        replace(EnvConfig(), base_speed=1e300)


def test_bad_actions(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"0\.\.8"):
        env.step(9)
    with pytest.raises(ValueError, match="action"):
        env.step(-1)
    with pytest.raises(TypeError):
        env.step(2.5)
    with pytest.raises(TypeError):
        env.set_state("state")
    with pytest.raises(TypeError, match="EnvConfig"):
        SurfaceFollowEnv(cfg={"delta": 0.1})


def test_step_before_reset():
    with pytest.raises(RuntimeError, match="reset"):
        SurfaceFollowEnv(EnvConfig.smoke()).step(4)


def test_render_view():
    e = SurfaceFollowEnv(EnvConfig.smoke(), render_mode="rgb_array")
    e.reset(seed=0)
    e.step(8)
    view = e.render()
    assert view.dtype == np.uint8
    assert view.shape[0] == 480 + 52  # the two panels, then the band of text
    assert view.shape[1] == 480 + 640
    assert view.shape[2] == 3


def test_paper_preset_runs():
    e = SurfaceFollowEnv(EnvConfig.paper())
    e.reset(seed=0)
    _, _, terminated, _, info = e.step(8)
    assert info["limit_hit"] or terminated or info["penetration"] == 0.0 or info["unsafe"]


def test_gel_length_hand_computed():
    # the frame's width on the gel: 640 px x 0.0295 mm/px (taxim's calibration) = 18.88 mm
    cfg = EnvConfig()
    assert (cfg.contact.frame_width, cfg.gelsight.mm_per_pixel) == (640, 0.0295)
    assert cfg.gel_length == pytest.approx(0.01888, rel=1e-12)
    narrow = replace(cfg, contact=replace(cfg.contact, frame_width=320))
    assert narrow.gel_length == pytest.approx(0.00944, rel=1e-12)
    finer = replace(cfg, gelsight=replace(cfg.gelsight, mm_per_pixel=0.01))
    assert finer.gel_length == pytest.approx(0.0064, rel=1e-12)


_PROPERTY_ENV = SurfaceFollowEnv(EnvConfig.smoke())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    kind=st.sampled_from(SURFACE_KINDS),
    actions=st.lists(st.integers(0, 8), min_size=1, max_size=30),
)
def test_random_actions_keep_invariants(seed, kind, actions):
    env = _PROPERTY_ENV
    obs, info = env.reset(seed=seed, options={"surface": kind})
    lower, upper = env.cfg.arm.lower, env.cfg.arm.upper
    for a in actions:
        obs, reward, terminated, _, info = env.step(a)
        joints = obs["joints"].astype(np.float64)
        assert np.all(np.isfinite(joints))
        assert np.all(joints[:5] >= lower - 1e-6)
        assert np.all(joints[:5] <= upper + 1e-6)
        assert env.observation_space.contains(obs)
        assert 0.0 <= info["contact_rate"] <= 1000.0
        assert np.isfinite(info["penetration"])
        assert np.isfinite(info["contact_force"])
        assert reward in (0.0, 10.0)
        if terminated:
            break
    rates = env.probe_actions()
    assert np.all((rates >= 0) & (rates <= 1000))


def test_limit_hit_is_reported(env):
    upper4 = env.cfg.arm.joint_upper[3]
    env.reset(seed=0, options={"joints": (env.cfg.arm.q3_nominal, upper4 - 1e-5)})
    obs, _, _, _, info = env.step(5)  # joint 4 forward, past its limit
    assert info["limit_hit"]
    assert obs["joints"][3] == pytest.approx(upper4)
    _, _, _, _, info = env.step(3)
    assert not info["limit_hit"]


def test_contact_rate_rises_with_penetration_then_flattens():
    from sfdqn.experiments.realism import rate_vs_penetration

    penetration = np.linspace(0.0, 1.4, 8)
    rates = rate_vs_penetration("flat", penetration, [0], EnvConfig.smoke())[0]
    assert rates[0] <= 1.0  # first touch: nothing yet
    assert np.all(np.diff(rates) >= -2.0)  # monotone up to noise
    assert rates.max() > 40.0  # through the band
    early, late = np.diff(rates)[2:4].mean(), np.diff(rates)[-2:].mean()
    assert late < early  # flattens once the whole gel touches


def test_a_failed_reset_leaves_the_environment_unchanged():
    a, b = SurfaceFollowEnv(EnvConfig.smoke()), SurfaceFollowEnv(EnvConfig.smoke())
    a.reset(seed=3)
    b.reset(seed=3)
    a.step(8)
    b.step(8)
    with pytest.raises(ValueError, match="limits"):  # joints checked after the generator moved
        a.reset(seed=99, options={"joints": (9.0, 1.0)})
    for action in (0, 4, 8):
        obs_a, reward_a, *_, info_a = a.step(action)
        obs_b, reward_b, *_, info_b = b.step(action)
        np.testing.assert_array_equal(obs_a["tactile"], obs_b["tactile"])
        np.testing.assert_array_equal(obs_a["joints"], obs_b["joints"])
        assert reward_a == reward_b
        assert info_a["t"] == info_b["t"]
    np.testing.assert_array_equal(a.reset()[0]["tactile"], b.reset()[0]["tactile"])
