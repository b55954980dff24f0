import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from sfdqn.env import EnvConfig, SurfaceFollowEnv
from sfdqn.plotting import world
from sfdqn.sim.youbot import ArmConfig


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_plot_arm():
    assert world.plot_arm(ArmConfig(), ArmConfig.paper()) is not None


def test_plot_surfaces():
    x = np.linspace(0, 10, 50)
    assert world.plot_surfaces({"flat": (x, 0 * x), "sine": (x, np.sin(x))}) is not None


def test_plot_contact_model():
    p = np.random.default_rng(0).random((48, 64))
    frame = np.zeros((480, 640, 3), np.uint8)
    assert world.plot_contact_model(p, p, p - 0.5, frame) is not None


def test_plot_sim_vs_real():
    frames = [np.zeros((480, 640, 3), np.uint8)] * 2
    assert (
        world.plot_sim_vs_real(frames, frames, np.array([10.0, 30.0]), np.array([12.0, 28.0]))
        is not None
    )


def test_plot_rate_vs_penetration():
    pen = np.linspace(0, 1, 5)
    assert world.plot_rate_vs_penetration(pen, {"flat": np.vstack([pen, 2 * pen]) * 50}) is not None


def test_plot_rollout_with_real_views():
    env = SurfaceFollowEnv(EnvConfig.smoke(), render_mode="rgb_array")
    env.reset(seed=0)
    views, rates, rewards = [], [], []
    for a in (8, 4):
        _, r, _, _, info = env.step(a)
        views.append(env.render())
        rates.append(info["contact_rate"])
        rewards.append(r)
    assert world.plot_rollout(views, np.array(rates), np.array(rewards)) is not None


def test_plot_benchmark():
    assert world.plot_benchmark({"full": 900.0, "fast": 2000.0, "taxim": 2.0}) is not None
