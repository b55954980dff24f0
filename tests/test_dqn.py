from dataclasses import replace

import numpy as np
import pytest
import torch

from sfdqn.actions import ActionSubsets
from sfdqn.checkpoint import CheckpointMismatchError, load_checkpoint
from sfdqn.config import RewardConfig
from sfdqn.dataset import synthetic_action_subsets, synthetic_dataset
from sfdqn.dqn import DQNConfig, OfflineDQN, td_loss, td_target, train
from sfdqn.greedy_precision import PrecisionEvaluator
from sfdqn.metrics import paper_good_actions, precision
from sfdqn.networks import NetworkConfig, build_q_net
from sfdqn.runtime import RuntimeConfig, flushes_denormals


@pytest.fixture(scope="module")
def data():
    ds = synthetic_dataset(300, np.random.default_rng(0))
    return ds.split(0.25, np.random.default_rng(1), block_units=25)


def constant_net(q_values) -> torch.nn.Module:
    """A Q-network whose output is ``q_values`` for every input (all weights 0, output bias)."""
    net = build_q_net("shallow")
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.head[-1].bias.copy_(torch.as_tensor(q_values, dtype=torch.float32))
    return net


def one_unit(reward=10.0, terminal=False):
    image = torch.zeros(1, 1, 48, 64)
    joints = torch.zeros(1, 10)
    return image, joints, torch.tensor([reward]), torch.tensor([0.0 if terminal else 1.0])


def test_td_target_of_a_hand_built_unit():
    target_net = constant_net(torch.arange(9.0))  # max_a' Q^(s', a') = 8
    image, joints, r, not_terminal = one_unit(reward=10.0)
    y = td_target(target_net, r, image, joints, not_terminal, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([10.0 + 0.9 * 8.0]))


def test_terminal_unit_does_not_bootstrap():
    target_net = constant_net(torch.arange(9.0))
    image, joints, r, not_terminal = one_unit(reward=10.0, terminal=True)
    y = td_target(target_net, r, image, joints, not_terminal, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([10.0]))


def test_td_loss_is_eq6_squared_error():
    q_net = constant_net(torch.arange(9.0))  # Q(s, a) = a
    image, joints, _, _ = one_unit()
    cfg = DQNConfig.smoke()
    loss = td_loss(q_net, image, joints, torch.tensor([3]), torch.tensor([17.2]), cfg)
    torch.testing.assert_close(loss, torch.tensor((17.2 - 3.0) ** 2))
    huber = td_loss(
        q_net, image, joints, torch.tensor([3]), torch.tensor([3.5]), replace(cfg, loss="huber")
    )
    torch.testing.assert_close(huber, torch.tensor(0.5 * 0.5**2))


def test_terminal_flags_reach_the_batch(data):
    train_ds, _ = data
    learner = OfflineDQN(train_ds, DQNConfig.smoke(), seed=0)
    units = torch.arange(train_ds.num_units)
    b = learner.batch(units)
    np.testing.assert_array_equal(b.not_terminal.numpy(), (~train_ds.terminated).astype(np.float32))
    np.testing.assert_array_equal(b.reward.numpy(), train_ds.reward)


@pytest.mark.parametrize("engine", ["torch", "numba"])
def test_per_unit_with_one_unit_equals_minibatch(data, engine):
    train_ds, _ = data
    cfg = DQNConfig.smoke(units_per_step=1, num_steps=10)
    runtime = RuntimeConfig(engine=engine)
    a = OfflineDQN(train_ds, cfg, seed=3, runtime=runtime)
    b = OfflineDQN(train_ds, replace(cfg, update="minibatch"), seed=3, runtime=runtime)
    for _ in range(10):
        a.step()
        b.step()
    for pa, pb in zip(a.q_net.parameters(), b.q_net.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_per_unit_takes_t_gradient_steps(data):
    train_ds, _ = data
    cfg = DQNConfig.smoke(units_per_step=4, num_steps=3, eval_every=3)
    per_unit = OfflineDQN(train_ds, cfg, seed=0)
    minibatch = OfflineDQN(train_ds, replace(cfg, update="minibatch"), seed=0)
    per_unit.step()
    minibatch.step()

    def steps(learner):
        state = learner.engine.optimizer.state
        return int(next(iter(state.values()))["step"].item())

    assert (steps(per_unit), steps(minibatch)) == (4, 1)


def test_target_sync_every_c(data):
    train_ds, _ = data
    learner = OfflineDQN(
        train_ds, DQNConfig.smoke(target_sync_every=3, num_steps=9, eval_every=9), seed=0
    )
    same = lambda: all(  # noqa: E731
        torch.equal(p, q) for p, q in zip(learner.params, learner.target_params, strict=True)
    )
    assert same(), "theta^- = theta at the start"
    synced = []
    for _ in range(9):
        learner.step()
        synced.append(same())
    assert synced == [False, False, True] * 3


def test_evaluation_every_e_steps(data):
    train_ds, test_ds = data
    cfg = DQNConfig.smoke(num_steps=30, eval_every=10)
    h = train(train_ds, test_ds, cfg, seed=0, progress=False)
    np.testing.assert_array_equal(h.eval_steps, [10, 20, 30])
    assert np.all(np.isfinite(h.precision))
    assert np.all(np.isfinite(h.true_precision))
    assert h.loss.shape == (30,)
    assert h.complete
    assert h.action_counts.sum(axis=1).tolist() == [h.meta["num_test_states"]] * 3
    assert h.best_step in (10, 20, 30)
    assert h.best_precision == pytest.approx(h.precision.max())
    assert h.meta["num_threads"] == RuntimeConfig().num_threads
    assert h.meta["runtime"] == RuntimeConfig().to_dict()


def test_precision_evaluator_hand_built():
    ds = synthetic_dataset(120, np.random.default_rng(5))
    subsets = synthetic_action_subsets()
    evaluator = PrecisionEvaluator(ds, subsets, RewardConfig(), "cpu")
    q = torch.zeros(9)
    q[8] = 1.0  # always action 8, which increases ContactRate
    result = evaluator(constant_net(q))
    frames = np.unique(ds.obs_index)
    good = paper_good_actions(ds.contact_rates[frames], subsets)
    assert result["precision"] == pytest.approx(precision(np.full(len(frames), 8), good))
    assert result["precision"] == pytest.approx(np.mean(ds.contact_rates[frames] < 20))
    assert result["action_counts"][8] == len(frames)


def weights(state):
    return {k: v.clone() for k, v in state.items()}


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_same_seed_same_weights(data):
    train_ds, test_ds = data
    cfg = DQNConfig.smoke()
    a = train(train_ds, test_ds, cfg, seed=11, progress=False)
    b = train(train_ds, test_ds, cfg, seed=11, progress=False)
    c = train(train_ds, test_ds, cfg, seed=12, progress=False)
    assert_same(a.last_state_dict, b.last_state_dict)
    np.testing.assert_array_equal(a.loss, b.loss)
    assert not torch.equal(a.last_state_dict["head.2.bias"], c.last_state_dict["head.2.bias"])


@pytest.mark.parametrize(
    ("model", "update"), [("shallow", "per_unit"), ("shallow", "minibatch"), ("deep", "minibatch")]
)
def test_resume_ends_where_an_uninterrupted_run_ends(data, tmp_path, model, update):
    train_ds, test_ds = data
    cfg = DQNConfig.smoke(model, update=update, num_steps=40)
    rt = RuntimeConfig(checkpoint_every=15)
    full = train(train_ds, test_ds, cfg, seed=5, progress=False, runtime=rt)
    path = tmp_path / "run.pt"
    part = train(
        train_ds, test_ds, cfg, seed=5, progress=False, checkpoint_path=path, stop_after=23,
        runtime=rt,
    )  # fmt: skip
    assert part.steps_done == 23
    assert not part.complete
    rest = train(train_ds, test_ds, cfg, seed=5, progress=False, checkpoint_path=path, runtime=rt)
    assert rest.meta["resumed_from_step"] == 23
    assert rest.complete
    assert_same(full.last_state_dict, rest.last_state_dict)
    assert_same(full.best_state_dict, rest.best_state_dict)
    np.testing.assert_array_equal(full.loss, rest.loss)
    np.testing.assert_array_equal(full.precision, rest.precision)
    assert full.best_step == rest.best_step
    assert not list(tmp_path.glob("*.tmp"))


def test_checkpoint_round_trip(data, tmp_path):
    train_ds, test_ds = data
    path = tmp_path / "run.pt"
    h = train(train_ds, test_ds, DQNConfig.smoke(), seed=0, progress=False, checkpoint_path=path)
    ckpt = load_checkpoint(path)
    assert ckpt["learner"]["steps_done"] == 40
    net = build_q_net(NetworkConfig())
    net.load_state_dict(ckpt["learner"]["q_net"])
    assert_same(net.state_dict(), h.last_state_dict)
    assert ckpt["learner"]["optimizer"]["state"]


def test_checkpoint_of_another_run_is_refused(data, tmp_path):
    train_ds, test_ds = data
    path = tmp_path / "run.pt"
    train(train_ds, test_ds, DQNConfig.smoke(), seed=0, progress=False, checkpoint_path=path)
    with pytest.raises(CheckpointMismatchError, match="checkpoint of another run"):
        train(train_ds, test_ds, DQNConfig.smoke(), seed=1, progress=False, checkpoint_path=path)
    other_runtime = RuntimeConfig(eval_chunk=7)  # the runtime is part of a run too
    with pytest.raises(CheckpointMismatchError):
        train(train_ds, test_ds, DQNConfig.smoke(), seed=0, progress=False, checkpoint_path=path,
              runtime=other_runtime)  # fmt: skip
    h = train(train_ds, test_ds, DQNConfig.smoke(), seed=1, progress=False, checkpoint_path=path,
              resume=False)  # fmt: skip
    assert h.meta["resumed_from_step"] == 0


class Payload:
    """Any pickled object: loading it with plain pickle would run its code."""

    def __reduce__(self):
        return (print, ("this code ran while loading a checkpoint",))


def test_pickled_object_disguised_as_checkpoint_is_refused(data, tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"format": "sfdqn-dqn-checkpoint-v2", "learner": Payload()}, path)
    with pytest.raises(ValueError, match="refused: not a plain-data checkpoint"):
        load_checkpoint(path)
    train_ds, test_ds = data
    with pytest.raises(ValueError, match="refused"):
        train(train_ds, test_ds, DQNConfig.smoke(), seed=0, progress=False, checkpoint_path=path)
    plain = tmp_path / "plain.pt"
    torch.save({"format": "something else"}, plain)
    with pytest.raises(ValueError, match="not an sfdqn checkpoint"):
        load_checkpoint(plain)


def test_bad_inputs(data):
    train_ds, test_ds = data
    with pytest.raises(ValueError, match="unknown model 'resnet'"):
        DQNConfig.paper("resnet")
    empty = train_ds.subset([])
    with pytest.raises(ValueError, match="dataset_train is empty"):
        train(empty, test_ds, DQNConfig.smoke(), seed=0, progress=False)
    with pytest.raises(ValueError, match="dataset_test is empty"):
        train(train_ds, empty, DQNConfig.smoke(), seed=0, progress=False)
    with pytest.raises(ValueError, match="units_per_step must be >= 1"):
        DQNConfig.smoke(units_per_step=0)
    with pytest.raises(ValueError, match="unknown update"):
        DQNConfig.smoke(update="batch")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            train(train_ds, test_ds, DQNConfig.smoke(), seed=0, progress=False, device="cuda")


def test_missing_subsets_are_reported(data):
    train_ds, test_ds = data
    bare = replace(test_ds, meta={})
    with pytest.raises(ValueError, match="no action subsets"):
        train(train_ds, bare, DQNConfig.smoke(), seed=0, progress=False)
    subsets = ActionSubsets(**{k: set(v) for k, v in test_ds.meta["action_subsets"].items()})
    h = train(train_ds, bare, DQNConfig.smoke(), seed=0, progress=False, subsets=subsets)
    assert h.complete


def test_paper_preset():
    cfg = DQNConfig.paper("deep")
    assert (cfg.num_steps, cfg.units_per_step, cfg.target_sync_every, cfg.eval_every) == (
        20_000,
        10,
        500,
        100,
    )
    assert cfg.lr == 1e-4
    assert cfg.update == "per_unit"
    assert cfg.network.model == "deep"


def test_seed_streams_are_named_and_independent():
    from sfdqn.seeding import child_seed, rng

    assert child_seed(1, "a") == child_seed(1, "a")
    assert len({child_seed(1, "a"), child_seed(1, "b"), child_seed(2, "a")}) == 3
    assert rng(1, "a").integers(1 << 30) == rng(1, "a").integers(1 << 30)
    with pytest.raises(ValueError, match="non-negative integer"):
        child_seed(-1, "a")


def test_learning_figures_render(data):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sfdqn.plotting.learning import (
        plot_action_counts,
        plot_class_precision,
        plot_learning_curves,
        plot_loss,
    )

    train_ds, test_ds = data
    runs = {
        "2-conv": [
            train(train_ds, test_ds, DQNConfig.smoke(), seed=s, progress=False) for s in (0, 1)
        ]
    }
    figs = [
        plot_learning_curves(runs, references={"random": 0.3}),
        plot_loss(runs, window=5),
        plot_class_precision(runs["2-conv"][0]),
        plot_action_counts(runs["2-conv"][0]),
    ]
    for fig in figs:
        fig.canvas.draw()
        plt.close(fig)


def test_training_leaves_the_denormal_flag_as_it_was():
    # the flag is process-wide: left on, it breaks float code elsewhere (numpy, hypothesis)
    import numpy as np

    from sfdqn.dataset import synthetic_dataset
    from sfdqn.dqn import DQNConfig, train

    ds = synthetic_dataset(80, np.random.default_rng(0))
    before = flushes_denormals()
    train(ds, ds, DQNConfig.smoke(num_steps=10, eval_every=5), seed=0, progress=False)
    assert flushes_denormals() == before
    assert np.float32(1e-39) * np.float32(1.0) != 0.0 or before


class _FixedQ:
    """A stand-in network whose Q values are given."""

    def __init__(self, q):
        import torch

        self.q = torch.tensor(q, dtype=torch.float32)

    def q_values(self, image, joints):
        return self.q


def test_double_q_target_hand_computed():
    import torch

    from sfdqn.dqn import td_target

    target = _FixedQ([[1.0, 5.0, 2.0]])  # Q^(s', .)
    online = _FixedQ([[0.0, 0.0, 9.0]])  # Q(s', .): picks a* = 2
    r, nt = torch.tensor([10.0]), torch.tensor([1.0])
    plain = td_target(target, r, None, None, nt, 0.5)
    double = td_target(target, r, None, None, nt, 0.5, online_net=online)
    assert plain.item() == pytest.approx(10 + 0.5 * 5)  # max of Q^
    assert double.item() == pytest.approx(10 + 0.5 * 2)  # Q^ at the online argmax
    terminal = td_target(target, r, None, None, torch.tensor([0.0]), 0.5, online_net=online)
    assert terminal.item() == 10.0


def test_cql_penalty_hand_computed():
    import math

    import torch

    from sfdqn.dqn import DQNConfig, td_loss

    net = _FixedQ([[0.0, 1.0, 2.0] + [0.0] * 6])
    action, target = torch.tensor([1]), torch.tensor([3.0])
    base = td_loss(net, None, None, action, target, DQNConfig())
    assert base.item() == pytest.approx((3.0 - 1.0) ** 2)
    cql = td_loss(net, None, None, action, target, DQNConfig(cql_alpha=0.5))
    lse = math.log(math.exp(0) * 7 + math.exp(1) + math.exp(2))
    assert cql.item() == pytest.approx(4.0 + 0.5 * (lse - 1.0), rel=1e-6)
    with pytest.raises(ValueError, match="cql_alpha"):
        DQNConfig(cql_alpha=-1.0)


def test_conv_backends_run_the_same_algorithm(data):
    train_ds, _ = data
    native = OfflineDQN(
        train_ds,
        DQNConfig.smoke("deep", update="minibatch"),
        seed=0,
        runtime=RuntimeConfig(engine="torch", conv_backend="native"),
    )
    onednn = OfflineDQN(
        train_ds,
        DQNConfig.smoke("deep", update="minibatch"),
        seed=0,
        runtime=RuntimeConfig(engine="torch"),
    )
    assert (native.backend, onednn.backend) == ("native", "onednn")  # auto: deep minibatch
    assert OfflineDQN(train_ds, DQNConfig.smoke("deep"), seed=0).backend == "native"
    for _ in range(10):
        native.step()
        onednn.step()
    for a, b in zip(native.params, onednn.params, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    eval_net = onednn.eval_net()
    assert all(p.is_contiguous() for p in eval_net.parameters())
    x, j = torch.rand(3, 1, 48, 64), torch.rand(3, 10)
    torch.testing.assert_close(eval_net.q_values(x, j), onednn.q_net.q_values(x, j))
    with pytest.raises(ValueError, match="unknown conv_backend"):
        RuntimeConfig(conv_backend="cudnn")


def test_window_targets_equal_the_targets_of_each_step(data):
    train_ds, _ = data
    learner = OfflineDQN(train_ds, DQNConfig.smoke(target_sync_every=4, num_steps=12), seed=0)
    for k in range(12):
        b = learner.batch(learner.plan[k])
        expected = td_target(
            learner.target_net,
            b.reward,
            b.next_image,
            b.next_joints,
            b.not_terminal,
            learner.cfg.gamma,
        )
        torch.testing.assert_close(learner.window_targets(k), expected, rtol=1e-5, atol=1e-5)
        learner.step()
    assert learner._window is None  # step 12 synced theta^-: the next window starts afresh


def test_training_restores_the_thread_count(data):
    train_ds, test_ds = data
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        h = train(train_ds, test_ds, DQNConfig.smoke(num_steps=10), seed=0, progress=False)
        assert h.meta["num_threads"] == 1  # RuntimeConfig's default, during the run
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_runtime_config_refuses_nonsense():
    for bad in ({"num_threads": 0}, {"num_threads": 1.5}, {"eval_chunk": -1},
                {"checkpoint_every": 0}, {"engine": "numpy"}):  # fmt: skip
        with pytest.raises(ValueError, match=r"RuntimeConfig|engine"):
            RuntimeConfig(**bad)
    with pytest.raises(TypeError, match="flush_denormal"):
        RuntimeConfig(flush_denormal="yes")


def test_best_weights_are_chosen_on_validation_and_reported_on_test(data):
    train_ds, test_ds = data
    fit, val = train_ds.split(0.3, np.random.default_rng(2), block_units=25)
    cfg = DQNConfig.smoke(num_steps=60, eval_every=10)
    h = train(fit, test_ds, cfg, seed=4, progress=False, dataset_val=val)
    assert h.meta["selected_on"] == "validation"
    assert np.all(np.isfinite(h.val_precision))
    row = int(np.argmax(h.val_precision))  # the earliest best on D_val
    assert h.best_step == h.eval_steps[row]
    assert h.best_precision == pytest.approx(h.precision[row])  # reported on D_test
    net = build_q_net(cfg.network)
    net.load_state_dict(h.best_state_dict)
    bare = train(fit, test_ds, cfg, seed=4, progress=False)
    assert bare.meta["selected_on"] == "test"
    assert np.all(np.isnan(bare.val_precision))
    np.testing.assert_array_equal(bare.precision, h.precision)  # selection changes nothing else


@pytest.mark.parametrize("update", ["per_unit", "minibatch"])
def test_a_diverging_run_stops_naming_the_step_and_keeps_nothing(data, tmp_path, update):
    from sfdqn.dqn import NonFiniteTrainingError

    train_ds, test_ds = data
    path = tmp_path / "run.ckpt.pt"
    cfg = DQNConfig.smoke(lr=1e6, update=update)
    with pytest.raises(NonFiniteTrainingError, match=r"TD loss of timeStep \d+ is (nan|inf)"):
        train(train_ds, test_ds, cfg, seed=0, progress=False, checkpoint_path=path)
    assert not path.exists()  # the first check comes before the first checkpoint


def test_nonfinite_weights_stop_training_by_name(data):
    from sfdqn.dqn import NonFiniteTrainingError, _check_finite

    learner = OfflineDQN(data[0], DQNConfig.smoke(), seed=0)
    learner.run(10)
    _check_finite(learner, 0, 10)
    with torch.no_grad():
        learner.q_net.head[0].weight[0, 0] = float("inf")
    with pytest.raises(NonFiniteTrainingError, match=r"weight head\.0\.weight .* timeStep 10"):
        _check_finite(learner, 0, 10)


def test_step_costs_time_every_mode_of_a_model(data):
    from sfdqn.experiments.step_cost import StepCost, step_cost_rows, step_costs

    costs = step_costs(data[0], ["shallow"], steps=1)
    assert [(c.update, c.engine) for c in costs] == [
        ("minibatch", "torch"),
        ("per_unit", "numba"),
        ("per_unit", "torch"),
    ]
    assert all(c.seconds > 0 and c.num_steps == DQNConfig.paper().num_steps for c in costs)
    by_hand = StepCost("m", "per_unit", "torch", seconds=0.03, num_steps=20_000)
    assert by_hand.paper_minutes == pytest.approx(10.0)  # 0.03 s x 20,000 / 60
    assert step_cost_rows([by_hand])[0]["ms per timeStep"] == pytest.approx(30.0)
    with pytest.raises(ValueError, match="steps must be a positive integer"):
        step_costs(data[0], ["shallow"], steps=0)
    with pytest.raises(ValueError, match="models is empty"):
        step_costs(data[0], [], steps=1)


def test_step_cost_findings_read_the_ratios_by_hand():
    from sfdqn.experiments.step_cost import StepCost, step_cost_findings

    def cost(model, update, engine, ms):
        return StepCost(model, update, engine, seconds=ms / 1e3, num_steps=20_000)

    costs = [
        cost("shallow", "minibatch", "torch", 0.5),
        cost("shallow", "per_unit", "numba", 0.3),  # 0.3 ms x 20,000 = 6 s = 0.1 min
        cost("shallow", "per_unit", "torch", 3.0),
        cost("shallow_literal", "minibatch", "torch", 10.0),
    ]
    text = step_cost_findings(costs)
    assert "runs a timeStep 10.0 times as fast as `torch` for shallow" in text
    assert "the paper's protocol takes 0.1 min for shallow that way." in text
    assert "a minibatch timeStep costs 20.0 times the strided one for shallow_literal" in text
    assert step_cost_findings(costs[:1]) == ""  # no pair to compare
    with pytest.raises(ValueError, match="seconds must be positive"):
        step_cost_findings([cost("shallow", "minibatch", "torch", 0.0)])
