"""The compiled per-unit timeSteps (sfdqn.unit_kernel) against autograd and the torch engine."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from sfdqn.dqn import DQNConfig, OfflineDQN, _resolve_engine, td_loss
from sfdqn.networks import build_q_net
from sfdqn.unit_kernel import UnitKernel
from unit_helpers import LOSS_SETTINGS, random_unit, small_split, standardised_net


@pytest.fixture(scope="module")
def data():
    return small_split()


@pytest.mark.parametrize("model", ["shallow", "deep", "shallow_literal"])
@pytest.mark.parametrize(("loss", "huber_delta", "cql_alpha"), LOSS_SETTINGS)
def test_gradient_equals_autograd(model, loss, huber_delta, cql_alpha):
    net = standardised_net(model)
    cfg = DQNConfig(loss=loss, huber_delta=huber_delta, cql_alpha=cql_alpha)
    reference = [p.detach().clone() for p in net.parameters()]
    kernel = UnitKernel(net, loss=loss, huber_delta=huber_delta, cql_alpha=cql_alpha)
    for p, r in zip(net.parameters(), reference, strict=True):
        assert torch.equal(p, r), "the flat buffer holds the same weights"
    for seed in range(3):
        image, joints, action, target = random_unit(seed)
        expected = td_loss(net, image, joints, action, target, cfg)
        wanted = torch.autograd.grad(expected, list(net.parameters()))
        got = kernel.gradient(image.numpy().reshape(-1), joints.numpy()[0], int(action), target)
        assert got == pytest.approx(expected.item(), rel=1e-5, abs=1e-6)
        for g_np, g_ref in zip(kernel.flat.grad_views, wanted, strict=True):
            scale = g_ref.abs().max().item() + 1e-8
            np.testing.assert_allclose(g_np, g_ref.numpy(), rtol=0, atol=1e-4 * scale)


def test_adam_is_torchs_adam(data):
    """Three timeSteps of one unit each equal torch.optim.Adam on the same gradients."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(units_per_step=1, lr=1e-3)
    learner = OfflineDQN(train_ds, cfg, seed=0)
    kernel = learner.unit_kernel
    assert kernel is not None
    copy = build_q_net(cfg.network)
    copy.load_state_dict(learner.q_net.state_dict())
    opt = torch.optim.Adam(copy.parameters(), lr=cfg.lr)
    for k in range(3):
        target = learner.window_targets(k)
        b = learner.batch(learner.plan[k])
        loss = td_loss(copy, b.obs_image, b.obs_joints, b.action, target, cfg)
        opt.zero_grad()
        loss.backward()
        opt.step()
        learner.step()
    for p, q in zip(learner.params, copy.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6)
    assert learner.adam.opt.state[kernel.flat.flat]["step"].item() == 3.0


@pytest.mark.parametrize(
    "overrides",
    [{}, {"loss": "huber"}, {"cql_alpha": 0.5}, {"double_q": True}],
    ids=["squared", "huber", "cql", "double_q"],
)
def test_engines_run_the_same_algorithm(data, overrides):
    train_ds, _ = data
    cfg = DQNConfig.smoke("deep", **overrides)
    numba_engine = OfflineDQN(train_ds, cfg, seed=0)
    torch_engine = OfflineDQN(train_ds, replace(cfg, engine="torch"), seed=0)
    assert (numba_engine.engine, torch_engine.engine) == ("numba", "torch")  # auto: per-unit
    for _ in range(12):
        a, b = numba_engine.step(), torch_engine.step()
        assert a.item() == pytest.approx(b.item(), rel=1e-3, abs=1e-6)
    for p, q in zip(numba_engine.params, torch_engine.params, strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_run_equals_steps_and_is_deterministic(data):
    """run(n) crosses C-windows in compiled calls and leaves the bytes of n step() calls."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(num_steps=25)  # C = 10: three windows
    stepped, ran, again = (OfflineDQN(train_ds, cfg, seed=3) for _ in range(3))
    losses = [stepped.step() for _ in range(25)]
    ran.run(7)
    ran.run(18)
    again.run(25)
    assert torch.equal(torch.stack(losses), ran.losses)
    assert torch.equal(ran.losses, again.losses)
    for p, q, r in zip(stepped.params, ran.params, again.params, strict=True):
        assert torch.equal(p, q)
        assert torch.equal(q, r)
    for p, q in zip(stepped.target_params, ran.target_params, strict=True):
        assert torch.equal(p, q)
    with pytest.raises(ValueError, match="cannot run"):
        ran.run(1)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="per_unit"):
        DQNConfig(engine="numba", update="minibatch")
    with pytest.raises(ValueError, match="CPU"):
        _resolve_engine(DQNConfig(engine="numba"), torch.device("cuda"))
    with pytest.raises(ValueError, match="unknown loss"):
        UnitKernel(build_q_net("shallow"), loss="l1")
    kernel = UnitKernel(build_q_net("shallow"))
    images = np.zeros((4, 48, 64), dtype=np.uint8)
    joints = np.zeros((4, 10), dtype=np.float32)
    index = np.array([0, 3], dtype=np.int64)
    with pytest.raises(RuntimeError, match="set_data"):
        kernel.timesteps(torch.optim.Adam([kernel.flat.flat]), index[None], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="uint8"):
        kernel.set_data(images.astype(np.float32), joints, index, index)
    with pytest.raises(ValueError, match="float32"):
        kernel.set_data(images, joints.astype(np.float64), index, index)
    with pytest.raises(ValueError, match="outside"):
        kernel.set_data(images, joints, np.array([0, 4]), index)
    with pytest.raises(ValueError, match="actions"):
        kernel.set_data(images, joints, index, np.array([0, 9]))
    with pytest.raises(ValueError, match="joint features"):
        kernel.gradient(np.zeros(100, np.float32), np.zeros(10, np.float32), 0, 0.0)
    with pytest.raises(ValueError, match="joint features"):
        kernel.gradient(np.zeros(3072, np.float32), np.zeros(3, np.float32), 0, 0.0)
    with pytest.raises(ValueError, match="action"):
        kernel.gradient(np.zeros(3072, np.float32), np.zeros(10, np.float32), 9, 0.0)
    kernel.set_data(images, joints, index, index)
    adam = torch.optim.Adam([kernel.flat.flat])
    with pytest.raises(ValueError, match="units must be in"):
        kernel.timesteps(adam, np.array([[0, 2]]), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="units must be in"):
        kernel.timesteps(adam, np.array([[-1, 0]]), np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"\(n, T\)"):
        kernel.timesteps(adam, index[None], np.zeros((1, 3)))
    units = np.array([[0, 1]])
    losses = kernel.timesteps(adam, units, np.zeros((1, 2)))  # Adam's state starts at 0
    assert losses.shape == (1,)
    assert adam.state[kernel.flat.flat]["step"].item() == 2.0
    adam.state[kernel.flat.flat]["exp_avg"] = torch.zeros(3)
    with pytest.raises(ValueError, match="exp_avg"):
        kernel.timesteps(adam, units, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="one parameter"):
        kernel.timesteps(
            torch.optim.Adam(build_q_net("shallow").parameters()), index[None], np.zeros((1, 2))
        )
