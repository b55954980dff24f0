"""The NumPy per-unit update (sfdqn.unit_update) against autograd and the torch engine."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from sfdqn.dqn import DQNConfig, OfflineDQN, _resolve_engine, td_loss
from sfdqn.networks import build_q_net
from sfdqn.unit_update import FlatParameters, UnitGradient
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
    flat = FlatParameters(net)
    for p, r in zip(net.parameters(), reference, strict=True):
        assert torch.equal(p, r), "the flat buffer holds the same weights"
    grad = UnitGradient(net, flat, loss=loss, huber_delta=huber_delta, cql_alpha=cql_alpha)
    for seed in range(3):
        image, joints, action, target = random_unit(seed)
        expected = td_loss(net, image, joints, action, target, cfg)
        wanted = torch.autograd.grad(expected, list(net.parameters()))
        got = grad(image.numpy().reshape(-1), joints.numpy()[0], int(action), float(target))
        assert got == pytest.approx(expected.item(), rel=1e-5, abs=1e-6)
        for g_np, g_ref in zip(flat.grad_views, wanted, strict=True):
            scale = g_ref.abs().max().item() + 1e-8
            np.testing.assert_allclose(g_np, g_ref.numpy(), rtol=0, atol=1e-4 * scale)


def test_parameters_are_views_of_the_flat_buffer():
    net = build_q_net("shallow")
    flat = FlatParameters(net)
    flat.theta[:] = 0.5
    assert all(bool((p == 0.5).all()) for p in net.parameters())
    assert flat.flat.shape == (sum(p.numel() for p in net.parameters()),)


def test_engines_run_the_same_algorithm(data):
    train_ds, _ = data
    cfg = DQNConfig.smoke("deep", engine="numpy")
    numpy_engine = OfflineDQN(train_ds, cfg, seed=0)
    torch_engine = OfflineDQN(train_ds, replace(cfg, engine="torch"), seed=0)
    assert (numpy_engine.engine, torch_engine.engine) == ("numpy", "torch")
    for _ in range(12):
        a, b = numpy_engine.step(), torch_engine.step()
        assert a.item() == pytest.approx(b.item(), rel=1e-3, abs=1e-6)
    for p, q in zip(numpy_engine.params, torch_engine.params, strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)
    assert int(numpy_engine.adam.steps[0].item()) == 12 * cfg.units_per_step


def test_engine_choices_are_checked(data):
    train_ds, _ = data
    assert OfflineDQN(train_ds, DQNConfig.smoke(update="minibatch"), seed=0).engine == "torch"
    with pytest.raises(ValueError, match="unknown engine"):
        DQNConfig(engine="jax")
    with pytest.raises(ValueError, match="per_unit"):
        DQNConfig(engine="numpy", update="minibatch")
    with pytest.raises(ValueError, match="CPU"):
        _resolve_engine(DQNConfig(engine="numpy"), torch.device("cuda"))
    assert _resolve_engine(DQNConfig(), torch.device("cuda")) == "torch"


def test_flat_parameters_need_cpu_float32():
    with pytest.raises(ValueError, match="float32"):
        FlatParameters(build_q_net("shallow").double())
