"""Every engine of sfdqn.engines against the reference: autograd's gradients and trajectory."""

import ast
import copy
import inspect
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

import sfdqn.dqn
from sfdqn.dqn import DQNConfig, OfflineDQN, td_loss
from sfdqn.engines import ENGINE_VERSIONS, Engine, engine_version, make_engine, resolve_engine
from sfdqn.engines.autograd import AdamOnGradients
from sfdqn.engines.base import DataTensors
from sfdqn.engines.compiled import UnitKernel
from sfdqn.networks import build_q_net
from sfdqn.runtime import RuntimeConfig
from sfdqn.updates import make_optimizer
from unit_helpers import LOSS_SETTINGS, random_unit, small_split, standardised_net

ENGINES = sorted(ENGINE_VERSIONS)
"""Every engine: the reference (torch) is checked against itself as a control."""

SETTINGS = {
    "squared": {},
    "huber-small": {"loss": "huber", "huber_delta": 0.5},
    "huber-large": {"loss": "huber", "huber_delta": 50.0},
    "cql": {"cql_alpha": 0.7},
    "double_q": {"double_q": True},
    "minibatch": {"update": "minibatch"},
    "minibatch-cql": {"update": "minibatch", "cql_alpha": 0.7},
}
"""Every loss setting: both Huber branches, the CQL penalty, Double DQN targets, and the
minibatch reading of the update (with and without the penalty)."""


@pytest.fixture(scope="module")
def data():
    return small_split()


def learner(train_ds, cfg, engine, seed=0):
    return OfflineDQN(train_ds, cfg, seed=seed, runtime=RuntimeConfig(engine=engine))


@pytest.mark.parametrize("model", ["shallow", "deep", "shallow_literal"])
@pytest.mark.parametrize(("loss", "huber_delta", "cql_alpha"), LOSS_SETTINGS)
def test_compiled_gradient_equals_autograd(model, loss, huber_delta, cql_alpha):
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


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("update", ["per_unit", "minibatch"])
def test_engine_steps_are_plain_adam_on_the_loss(data, engine, update):
    """Three timeSteps equal torch.optim.Adam + backward() on Eq. 5, unit by unit."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(units_per_step=3, lr=1e-3, update=update)
    run = learner(train_ds, cfg, engine)
    copy = build_q_net(cfg.network)
    copy.load_state_dict(run.q_net.state_dict())
    opt = torch.optim.Adam(copy.parameters(), lr=cfg.lr)
    for k in range(3):
        target = run.window_targets(k)
        b = run.batch(run.plan[k])
        groups = [slice(t, t + 1) for t in range(3)] if update == "per_unit" else [slice(0, 3)]
        for u in groups:
            loss = td_loss(copy, b.obs_image[u], b.obs_joints[u], b.action[u], target[u], cfg)
            opt.zero_grad()
            loss.backward()
            opt.step()
        run.step()
    # a minibatch's mean gradient sums the units in another order than autograd's batch; where
    # it nearly cancels (|g| near Adam's eps) the step's size follows those low digits: 1% of lr
    atol = 1e-6 if update == "per_unit" else 1e-5
    for p, q in zip(run.params, copy.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=atol)
    state = next(iter(run.engine.optimizer.state.values()))
    assert state["step"].item() == (9.0 if update == "per_unit" else 3.0)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("setting", list(SETTINGS))
@pytest.mark.parametrize("model", ["shallow", "deep"])
def test_engine_follows_the_reference_trajectory(data, engine, setting, model):
    train_ds, _ = data
    cfg = DQNConfig.smoke(model, **SETTINGS[setting])
    run, ref = learner(train_ds, cfg, engine), learner(train_ds, cfg, "torch")
    assert (run.engine.name, ref.engine.name) == (engine, "torch")
    for _ in range(12):
        a, b = run.step(), ref.step()
        assert a.item() == pytest.approx(b.item(), rel=1e-3, abs=1e-6)
    for p, q in zip(run.params, ref.params, strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("double_q", [False, True])
def test_run_equals_steps_and_is_deterministic(data, engine, double_q):
    """run(n) crosses C-windows and leaves the bytes of n step() calls, every time."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(num_steps=25, double_q=double_q)  # C = 10: three windows
    stepped, ran, again = (learner(train_ds, cfg, engine, seed=3) for _ in range(3))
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


@pytest.mark.parametrize("engine", ENGINES)
def test_engine_state_round_trips(data, engine):
    """A learner loaded from another's state continues with the same bytes (checkpoints)."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(num_steps=20)
    first, second = learner(train_ds, cfg, engine), learner(train_ds, cfg, engine)
    first.run(8)
    second.load_state(copy.deepcopy(first.state()))  # as read back from a checkpoint file
    first.run(12)
    second.run(12)
    assert torch.equal(first.losses, second.losses)
    for p, q in zip(first.params, second.params, strict=True):
        assert torch.equal(p, q)


def test_resolve_engine():
    auto = RuntimeConfig()
    assert resolve_engine("per_unit", auto) == "numba"
    assert resolve_engine("minibatch", auto) == "numba"
    assert resolve_engine("minibatch", auto, "cpu", "deep") == "numba"
    assert resolve_engine("minibatch", auto, "cpu", "shallow_literal") == "torch"
    assert resolve_engine("per_unit", auto, "cpu", "shallow_literal") == "numba"
    assert resolve_engine("per_unit", auto, "cuda") == "torch"
    assert resolve_engine("minibatch", auto, "cuda") == "torch"
    assert resolve_engine("per_unit", RuntimeConfig(engine="torch")) == "torch"
    numba = RuntimeConfig(engine="numba")
    assert resolve_engine("minibatch", numba, "cpu", "shallow_literal") == "numba"
    with pytest.raises(ValueError, match="CPU"):
        resolve_engine("per_unit", RuntimeConfig(engine="numba"), "cuda")
    assert engine_version("numba").startswith("numba@")
    assert engine_version("numba", double_q=True).startswith(engine_version("numba") + "+double_q@")
    with pytest.raises(ValueError, match="unknown engine"):
        engine_version("numpy")
    with pytest.raises(ValueError, match="unknown engine"):
        make_engine("numpy", None, None, None)


def test_compiled_kernel_refuses_bad_inputs():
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


def test_compiled_minibatch_step_is_the_mean_of_the_unit_gradients(data):
    """One minibatch timeStep: Adam on the mean of the T unit gradients, all at the same weights."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(units_per_step=4, update="minibatch")
    run = learner(train_ds, cfg, "numba")
    kernel = run.engine.kernel
    before = kernel.flat.theta.copy()
    units, targets = run.plan[:1], run.window_targets(0, 1)
    grads, losses = [], []
    for t in range(4):
        unit = int(units[0, t])
        image, joints = run.frames(run.data.obs_index[unit : unit + 1])
        losses.append(
            kernel.gradient(
                image.numpy().reshape(-1),
                joints.numpy()[0],
                int(run.data.action[unit]),
                float(targets[0, t]),
            )
        )
        grads.append(kernel.flat.grad_np.copy())
    kernel.flat.theta[:] = before
    run.step()
    assert run.losses[0].item() == pytest.approx(np.mean(losses), rel=1e-6)
    mean = torch.from_numpy(np.mean(grads, axis=0))
    expected = torch.from_numpy(before).clone()
    opt = torch.optim.Adam([torch.nn.Parameter(expected)], lr=cfg.lr, fused=True)
    opt.param_groups[0]["params"][0].grad = mean
    opt.step()
    np.testing.assert_allclose(
        kernel.flat.theta, opt.param_groups[0]["params"][0].detach().numpy(), rtol=0, atol=2e-6
    )


def test_compiled_greedy_actions_are_the_online_argmax(data):
    """Double DQN's online choice on the compiled engine: argmax_a of the network's Q values."""
    train_ds, _ = data
    run = learner(train_ds, DQNConfig.smoke(double_q=True), "numba")
    run.run(5)  # weights away from the initialisation
    frames = torch.arange(len(run.data.images))
    image, joints = run.frames(frames)
    with torch.no_grad():
        expected = run.q_net.q_values(image, joints).argmax(dim=1)
    assert torch.equal(run.engine.greedy_actions(frames), expected)
    with pytest.raises(ValueError, match="frames must be in"):
        run.engine.greedy_actions(torch.tensor([len(run.data.images)]))


def test_the_image_only_variant_ignores_the_joints_in_both_engines(data):
    """joint_units = 0: no joint input; the compiled gradient still equals autograd's."""
    net = standardised_net("shallow")
    image_only = build_q_net(replace(net.cfg, joint_units=0))
    image, joints, action, target = random_unit(0)
    with torch.no_grad():
        assert torch.equal(
            image_only.q_values(image, joints), image_only.q_values(image, joints * 7)
        )
    cfg = DQNConfig()
    kernel = UnitKernel(image_only)
    expected = td_loss(image_only, image, joints, action, target, cfg)
    wanted = torch.autograd.grad(expected, list(image_only.parameters()))
    got = kernel.gradient(image.numpy().reshape(-1), joints.numpy()[0], int(action), target)
    assert got == pytest.approx(expected.item(), rel=1e-5, abs=1e-6)
    assert [g.numel() for g in wanted if g.numel() == 0] == [0, 0]  # the empty joint layer
    for g_np, g_ref in zip(kernel.flat.grad_views, wanted, strict=True):
        scale = g_ref.abs().amax().item() if g_ref.numel() else 0.0
        np.testing.assert_allclose(g_np, g_ref.numpy(), rtol=0, atol=1e-4 * scale + 1e-12)
    train_ds, _ = data
    cfg = replace(DQNConfig.smoke(), network=replace(DQNConfig.smoke().network, joint_units=0))
    run, ref = (learner(train_ds, cfg, e) for e in ("numba", "torch"))
    for _ in range(5):
        assert run.step().item() == pytest.approx(ref.step().item(), rel=1e-3, abs=1e-6)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("update", ["per_unit", "minibatch"])
def test_an_engine_is_built_from_a_network_settings_and_data_alone(data, engine, update):
    """No learner: a Q-network, the config and D_train's tensors run the learner's steps."""
    train_ds, _ = data
    cfg = DQNConfig.smoke(update=update)
    runtime = RuntimeConfig(engine=engine)
    run = learner(train_ds, cfg, engine)
    net = build_q_net(cfg.network)
    net.load_state_dict(run.q_net.state_dict())  # the learner's initial weights
    alone = make_engine(engine, net, cfg, DataTensors.from_dataset(train_ds, "cpu"), runtime)
    assert alone.name == engine
    assert not any(isinstance(v, OfflineDQN) for v in vars(alone).values())
    units, targets = run.plan[:4], run.window_targets(0, 4)
    losses = alone.run(units, targets)
    run.run(4)
    assert torch.equal(losses, run.losses[:4])
    for p, q in zip(net.parameters(), run.params, strict=True):
        assert torch.equal(p, q)
    frames = torch.arange(6)
    assert torch.equal(alone.greedy_actions(frames), run.engine.greedy_actions(frames))
    assert torch.equal(
        alone.target_values(net, frames), run.engine.target_values(run.q_net, frames)
    )


def _protocol_members() -> set[str]:
    return {name for name in (*Engine.__annotations__, *vars(Engine)) if not name.startswith("_")}


def test_the_engine_protocol_has_everything_the_learner_asks_of_an_engine(data):
    """Every ``.engine.<name>`` the learner reads is in the protocol; every engine has them all."""
    tree = ast.parse(Path(inspect.getfile(sfdqn.dqn)).read_text())
    used = {
        node.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Attribute)
        and node.value.attr == "engine"
    }
    members = _protocol_members()
    assert used, "the learner reaches its engine through .engine"
    assert used <= members, f"not in the Engine protocol: {sorted(used - members)}"
    train_ds, _ = data
    for engine in ENGINES:
        built = learner(train_ds, DQNConfig.smoke(), engine).engine
        missing = [m for m in members if not hasattr(built, m)]
        assert not missing, f"{engine} lacks {missing}"


def test_adam_on_gradients_matches_torch_adam():
    torch.manual_seed(0)
    net_a = build_q_net("shallow")
    net_b = copy.deepcopy(net_a)
    cfg = DQNConfig.smoke()
    fast = AdamOnGradients(make_optimizer(list(net_a.parameters()), cfg))
    ref = torch.optim.Adam(net_b.parameters(), lr=cfg.lr, fused=True)
    image, joints = torch.rand(4, 1, 48, 64), torch.rand(4, 10)
    for _ in range(5):
        grads = torch.autograd.grad(net_a(image, joints).square().sum(), list(net_a.parameters()))
        fast.step(grads)
        ref.zero_grad()
        net_b(image, joints).square().sum().backward()
        ref.step()
    for pa, pb in zip(net_a.parameters(), net_b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    with pytest.raises(ValueError, match="gradients for"):
        fast.step(grads[:1])


def test_adam_on_gradients_gives_the_bits_of_the_fused_kernel_called_directly():
    """The public ``Adam(fused=True).step()`` is the fused kernel on the same tensors, bit for bit.

    (Stored runs were trained with ``torch._fused_adam_`` called on gradient lists directly.)
    """
    torch.manual_seed(1)
    net_a = build_q_net("deep")
    net_b = copy.deepcopy(net_a)
    cfg = DQNConfig.smoke(lr=1e-3)
    public = AdamOnGradients(make_optimizer(list(net_a.parameters()), cfg))
    opt_b = make_optimizer(list(net_b.parameters()), cfg)
    params = list(net_b.parameters())
    state = [opt_b.state[p] for p in params]
    image, joints = torch.rand(3, 1, 48, 64), torch.rand(3, 10)
    for _ in range(4):
        grads = torch.autograd.grad(net_a(image, joints).sum(), list(net_a.parameters()))
        public.step(grads)
        grads_b = torch.autograd.grad(net_b(image, joints).sum(), params)
        with torch.no_grad():
            torch._foreach_add_([s["step"] for s in state], 1)
            torch._fused_adam_(
                params,
                list(grads_b),
                [s["exp_avg"] for s in state],
                [s["exp_avg_sq"] for s in state],
                [],
                [s["step"] for s in state],
                amsgrad=False,
                lr=cfg.lr,
                beta1=cfg.adam_beta1,
                beta2=cfg.adam_beta2,
                weight_decay=0.0,
                eps=cfg.adam_eps,
                maximize=False,
                grad_scale=None,
                found_inf=None,
            )
    for pa, pb in zip(net_a.parameters(), params, strict=True):
        assert torch.equal(pa, pb)
