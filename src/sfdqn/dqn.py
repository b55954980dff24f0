"""Offline deep Q-learning of SFDQN (Algorithm 2, Eq. 5, Sec. III-D, IV-C). Chapter 5.

Algorithm 2, next to the code::

    Initialise Q with random weights theta; Q^ with theta^- = theta      OfflineDQN.__init__
    for timeStep = 1 to M:                                               OfflineDQN.run
        randomly sample T units <s, a, r, s'> from D_train               plan[k] (drawn up front)
        for t = 1 to T:                                                  timestep
            y  = Q(s, a; theta)                                          td_loss
            y^ = max_a' Q^(s', a'; theta^-)                              td_target
            L  = (r + gamma y^ - y)^2; one gradient step on theta         gradient_step
        every C steps theta^- = theta                                    OfflineDQN.sync_target
        every E steps record theta for evaluation on D_test              train, PrecisionEvaluator

The update functions (:func:`td_target`, :func:`td_loss`, :func:`gradient_step`,
:func:`timestep`) are those of :mod:`sfdqn.updates`, re-exported here; this module is the outer
loop (:class:`OfflineDQN`) and :func:`train`.

``update="per_unit"`` (the default) takes one gradient step per sampled unit, as the box reads
(T gradient steps per timeStep); ``update="minibatch"`` takes one step on the mean loss of the T
units, the common reading. A terminal unit (unsafe contact) does not bootstrap: the target is
``r``. A truncated one (time limit, reset) does.

theta^- is fixed from one sync to the next and the units of every timeStep are drawn up front,
so the TD targets of a whole C-window are one batch (:meth:`OfflineDQN.window_targets`); Double
DQN's targets use the online weights of each timeStep and are computed step by step.

*How* the updates of a window run is an engine's business (:mod:`sfdqn.engines`): the
reference runs :func:`timestep` in autograd; the compiled CPU engine runs the same steps in
Numba. Which engine, threads and kernels a run uses is :class:`sfdqn.runtime.RuntimeConfig`,
apart from the science in :class:`DQNConfig`.

What the paper leaves open, and what we chose (appendix B lists every assumption):

===============  =========================  =======================================================
item             our value                  reason (assumption)
===============  =========================  =======================================================
gamma            0.9                        not given. The paper's precision judges one-step moves,
                                            and rewards arrive every step: a 10-step horizon values
                                            staying in the band without Q values of ~1000
loss             squared TD error (Eq. 5)   Eq. 5 as written; ``huber`` is available as an option
optimiser        Adam, lr 1e-4              Sec. V-B gives the "initial learning rate" 1e-4, no
                                            optimiser; Adam, torch's betas (0.9, 0.999), eps 1e-8
sampling         with replacement           "randomly sample T units": i.i.d. uniform indices, drawn
                                            for all M steps up front from a seeded torch.Generator
evaluation       greedy action argmax Q     Sec. V-B; ties go to the lowest action index
test states      distinct frames of s in    each state counted once
                 D_test
===============  =========================  =======================================================
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from sfdqn.actions import ActionSubsets
from sfdqn.checkpoint import resume_run, run_fingerprint, save_run
from sfdqn.config import (
    RewardConfig,
    check_bools,
    check_instance,
    check_ints,
    check_reals,
    stored_config,
)
from sfdqn.dataset import OfflineDataset
from sfdqn.engines import make_engine, resolve_engine
from sfdqn.engines.base import Batch, DataTensors
from sfdqn.greedy_precision import EvaluationLog, PrecisionEvaluator
from sfdqn.networks import PAPER_IMAGE_INPUT, NetworkConfig, QNetwork, build_q_net
from sfdqn.runtime import RuntimeConfig, run_settings
from sfdqn.seeding import child_seed
from sfdqn.updates import (
    Optimiser,
    bootstrap,
    gradient_step,
    make_optimizer,
    td_loss,
    td_target,
    timestep,
)

__all__ = [
    "Batch",
    "DQNConfig",
    "DataTensors",
    "NonFiniteTrainingError",
    "OfflineDQN",
    "Optimiser",
    "TrainHistory",
    "gradient_step",
    "make_optimizer",
    "measure_step_seconds",
    "td_loss",
    "td_target",
    "timestep",
    "train",
    "with_model",
]


MAX_NUM_STEPS: int = 10**8
"""The largest M a config may ask for: 5,000 times the paper's 20,000 (Sec. IV-C). Assumption:
the unit indices of a run are drawn up front (M x T int64, 8 GB at T = 10), so a larger M fails in
the allocator rather than with a message."""


@dataclass(frozen=True)
class DQNConfig:
    """Algorithm 2's schedule and the learning choices the paper leaves open. Chapter 5.

    How a run executes (threads, engine, kernels, checkpoints) is
    :class:`sfdqn.runtime.RuntimeConfig`, not this.

    Attributes:
        num_steps: M, timeSteps. Sec. IV-C: 20,000. At most :data:`MAX_NUM_STEPS`.
        units_per_step: T, units sampled per timeStep. Sec. IV-C: 10.
        target_sync_every: C, timeSteps between ``theta^- = theta``. Sec. IV-C: 500.
        eval_every: E, timeSteps between evaluations of the live weights on D_test. Sec. IV-C:
            100 ("record the weights"); we evaluate instead of storing them.
        lr: Adam's learning rate. Sec. V-B: "initial learning rate ... 0.0001"; kept constant
            (assumption: no schedule is given).
        gamma: Discount factor of Eq. 5. Assumption: 0.9 (module table).
        update: ``per_unit``: one gradient step per sampled unit, T per timeStep (Algorithm 2 as
            written; the default). ``minibatch``: one step on the mean loss of the T units
            (the common reading).
        loss: ``squared``: Eq. 5's squared TD error. ``huber``: smooth L1 (DQN's clipping), an
            option for ablations, not the paper's.
        huber_delta: Huber loss threshold, in reward units. Assumption: 1, the DQN value.
        adam_beta1: Adam's first-moment decay. Assumption: torch's default 0.9.
        adam_beta2: Adam's second-moment decay. Assumption: torch's default 0.999.
        adam_eps: Adam's epsilon. Assumption: torch's default 1e-8.
        network: The Q-network (Fig. 5). The default reads the disc
            (``NetworkConfig.image_input``); :meth:`paper` and :meth:`smoke` read the raw
            image. A dict is read as a stored config (:func:`sfdqn.config.stored_config`:
            a field it lacks takes the value it had before the field existed).
        double_q: Double DQN targets :cite:p:`vanhasselt2016ddqn`: the online network picks
            ``a* = argmax_a' Q(s', a'; theta)`` and Q^ scores it. Not the paper's (off by
            default); a modern alternative compared in chapter 8. In ``per_unit`` mode the
            online choice uses the weights at the start of the timeStep.
        cql_alpha: Weight of the conservative Q-learning penalty :cite:p:`kumar2020cql`,
            ``alpha * (logsumexp_a Q(s, a) - Q(s, a_data))`` added to Eq. 5, which keeps the
            Q values of actions the dataset never took from growing. Not the paper's: 0 (off)
            by default; compared in chapter 8.
    """

    num_steps: int = 20_000
    units_per_step: int = 10
    target_sync_every: int = 500
    eval_every: int = 100
    lr: float = 1e-4
    gamma: float = 0.9
    update: Literal["per_unit", "minibatch"] = "per_unit"
    loss: Literal["squared", "huber"] = "squared"
    huber_delta: float = 1.0
    adam_beta1: float = 0.9
    adam_beta2: float = 0.999
    adam_eps: float = 1e-8
    network: NetworkConfig = field(default_factory=NetworkConfig)
    double_q: bool = False
    cql_alpha: float = 0.0

    def __post_init__(self) -> None:
        check_ints(self, "units_per_step", "target_sync_every", "eval_every", low=1)
        check_ints(self, "num_steps", low=1, high=MAX_NUM_STEPS)
        if self.eval_every > self.num_steps:
            raise ValueError(
                f"DQNConfig.eval_every must not exceed num_steps (no evaluation would run), got "
                f"eval_every={self.eval_every} > num_steps={self.num_steps}"
            )
        if self.update not in ("per_unit", "minibatch"):
            raise ValueError(f"unknown update {self.update!r}: choose per_unit or minibatch")
        if self.loss not in ("squared", "huber"):
            raise ValueError(f"unknown loss {self.loss!r}: choose squared or huber")
        check_reals(self, "gamma", low=0.0, high=1.0)
        check_reals(self, "lr", "huber_delta", "adam_eps", low=0.0, low_open=True)
        check_reals(self, "adam_beta1", "adam_beta2", low=0.0, high=1.0, high_open=True)
        check_reals(self, "cql_alpha", low=0.0)
        check_bools(self, "double_q")
        if isinstance(self.network, dict):
            object.__setattr__(
                self, "network", stored_config(NetworkConfig, self.network, "network")
            )
        check_instance(self, "network", NetworkConfig)

    @classmethod
    def paper(cls, model: str = "shallow", **overrides: Any) -> DQNConfig:
        """The paper's protocol: M=20,000, T=10, C=500, E=100, lr=1e-4 (Sec. IV-C, V-B).

        The network reads the raw image (``NetworkConfig.image_input = "raw"``, the reading of
        Sec. III-A), where the default is the disc.
        """
        network = NetworkConfig(model=model, image_input=PAPER_IMAGE_INPUT)  # type: ignore[arg-type]
        return cls(network=network, **overrides)

    @classmethod
    def smoke(cls, model: str = "shallow", **overrides: Any) -> DQNConfig:
        """A tiny schedule for tests and quick notebook runs (not paper values)."""
        values: dict[str, Any] = {
            "num_steps": 40,
            "units_per_step": 4,
            "target_sync_every": 10,
            "eval_every": 10,
        }
        values.update(overrides)
        network = NetworkConfig(model=model, image_input=PAPER_IMAGE_INPUT)  # type: ignore[arg-type]
        return cls(network=network, **values)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (for checkpoints and history meta)."""
        return asdict(self)


def with_model(cfg: DQNConfig, model: str) -> DQNConfig:
    """``cfg`` with another network model (a convenience for comparisons)."""
    return replace(cfg, network=replace(cfg.network, model=model))


# ------------------------------------------------------------------ the learner: the outer loop
class OfflineDQN:
    """The learner of Algorithm 2: Q, Q^, the data, the sampling plan and an engine.

    :func:`train` drives it with :meth:`run`; tests also call :meth:`step`.
    """

    def __init__(
        self,
        dataset_train: OfflineDataset,
        cfg: DQNConfig,
        *,
        seed: int,
        runtime: RuntimeConfig | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if dataset_train.num_units == 0:
            raise ValueError("dataset_train is empty: Algorithm 2 needs units to sample")
        self.cfg = cfg
        self.runtime = RuntimeConfig() if runtime is None else runtime
        self.device = _device(device)
        with torch.random.fork_rng(devices=[]):  # seeded, and the global RNG is left alone
            torch.manual_seed(child_seed(seed, "q_net_init"))
            self.q_net = build_q_net(cfg.network).to(self.device)  # Q with random weights theta
            target_net = build_q_net(cfg.network).to(self.device)
        self.data = DataTensors.from_dataset(dataset_train, self.device)
        # the input centring and standardisation of NetworkConfig, from D_train's frames
        self.q_net.set_input_stats(self.data.images, self.data.joints)
        target_net.requires_grad_(False)
        target_net.load_state_dict(self.q_net.state_dict())  # Q^ with theta^- = theta
        self.engine_name = resolve_engine(cfg.update, self.runtime, self.device, cfg.network.model)
        self.engine = make_engine(self.engine_name, self.q_net, cfg, self.data, self.runtime)
        self.target_net = self.engine.prepare(target_net)
        self.params = list(self.q_net.parameters())  # after the engine: they may be views
        self.target_params = list(self.target_net.parameters())
        generator = torch.Generator(device="cpu")
        generator.manual_seed(child_seed(seed, "unit_replay"))
        self.plan = torch.randint(
            dataset_train.num_units, (cfg.num_steps, cfg.units_per_step), generator=generator
        ).to(self.device)
        self.steps_done = 0
        self.losses = torch.zeros(cfg.num_steps, dtype=torch.float32, device=self.device)
        self._window: tuple[int, torch.Tensor, torch.Tensor] | None = None  # (start, Q^, y)

    @property
    def backend(self) -> str:
        """The convolution kernels of the updates (``native`` or ``onednn``)."""
        return self.engine.backend

    def frames(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images and joints of D_train's frames ``index``, scaled for the network."""
        return self.data.frames(index, self.cfg.network)

    def batch(self, units: torch.Tensor) -> Batch:
        """Gather the sampled units and scale their inputs."""
        return self.data.batch(units, self.cfg.network)

    def run(self, n: int) -> None:
        """``n`` timeSteps of Algorithm 2, a C-window (or, for Double DQN, a step) at a time."""
        cfg, end = self.cfg, self.steps_done + n
        if n < 0 or end > cfg.num_steps:
            raise ValueError(
                f"cannot run {n} timeSteps: {self.steps_done} of M = {cfg.num_steps} are done"
            )
        while self.steps_done < end:
            k = self.steps_done
            if cfg.double_q:  # the online choice moves with theta: one step at a time
                stop, targets = k + 1, self.double_q_targets(k)
            else:  # up to the end of the window: its targets are fixed
                stop = min(end, k - k % cfg.target_sync_every + cfg.target_sync_every)
                targets = self.window_targets(k, stop)
            # for t = 1 to T: a gradient step on Eq. 5 (the engine runs the window's steps)
            self.losses[k:stop] = self.engine.run(self.plan[k:stop], targets)
            self.steps_done = stop
            if stop % cfg.target_sync_every == 0:  # every C steps theta^- = theta
                self.sync_target()

    def step(self) -> torch.Tensor:
        """One timeStep of Algorithm 2; returns the mean loss of its T units (a 0-d tensor)."""
        if self.steps_done >= self.cfg.num_steps:
            raise RuntimeError(f"all M = {self.cfg.num_steps} timeSteps are done")
        self.run(1)
        return self.losses[self.steps_done - 1].clone()

    def window_targets(self, k: int, stop: int | None = None) -> torch.Tensor:
        """Eq. 5's targets ``r + gamma max_a' Q^(s', a'; theta^-)`` (T,) of timeStep ``k``.

        With ``stop``, the targets (stop - k, T) of timeSteps k..stop-1 (one C-window), from the
        window's table (:meth:`window`).
        """
        start, _, targets = self.window(k)
        if stop is None:
            return targets[k - start]
        if not k < stop <= start + self.cfg.target_sync_every:
            raise ValueError(f"timeSteps {k}..{stop - 1} are not in one C-window")
        return targets[k - start : stop - start]

    def double_q_targets(self, k: int) -> torch.Tensor:
        """Double DQN targets (1, T) of timeStep ``k``, from the online weights of this step.

        ``r + gamma * Q^(s', argmax_a' Q(s', a'; theta); theta^-)``: the online choice is the
        engine's forward pass; ``Q^(s', .; theta^-)`` comes from the C-window's table or from
        this step's own pass, as the engine computes it (``Engine.double_q_table``).
        """
        d, units = self.data, self.plan[k]
        frames = d.next_obs_index[units]
        best = self.engine.greedy_actions(frames)
        if self.engine.double_q_table:
            start, values, _ = self.window(k)
            values = values[k - start]
        else:
            values = self.engine.target_values(self.target_net, frames, batched=False)
        next_q = values.gather(1, best.unsqueeze(1)).squeeze(1)
        return bootstrap(d.reward[units], d.not_terminal[units], next_q, self.cfg.gamma)[None]

    def window(self, k: int) -> tuple[int, torch.Tensor, torch.Tensor]:
        """The C-window of timeStep ``k``: its first step, ``Q^(s', .; theta^-)`` and targets.

        ``Q^`` (n, T, 9) and Eq. 5's targets (n, T) of the units of the window's n timeSteps
        are computed at its first use (theta^- is fixed until the next sync), in chunks of
        ``runtime.eval_chunk`` units from the window's start (the same chunks after a resume).
        """
        cfg = self.cfg
        start = k - k % cfg.target_sync_every
        if self._window is None or self._window[0] != start:
            units = self.plan[start : min(start + cfg.target_sync_every, cfg.num_steps)]
            d = self.data
            table = self.engine.target_values(self.target_net, d.next_obs_index[units.reshape(-1)])
            values = table.view(*units.shape, *table.shape[1:])
            next_q = values.amax(dim=-1)  # y^ = max_a' Q^(s', a'; theta^-)
            targets = bootstrap(d.reward[units], d.not_terminal[units], next_q, cfg.gamma)
            self._window = (start, values, targets)
        return self._window

    @torch.no_grad()
    def sync_target(self) -> None:
        """theta^- = theta (and the targets of the next window are computed anew)."""
        torch._foreach_copy_(self.target_params, self.params)
        self._window = None

    def eval_net(self) -> QNetwork:
        """The live weights theta in a network laid out for evaluation."""
        return self.engine.eval_net()

    def state(self) -> dict[str, Any]:
        """Everything needed to continue: weights, optimiser, step, losses (tensors only)."""
        return {
            "q_net": _cpu_state(self.q_net.state_dict()),
            "target_net": _cpu_state(self.target_net.state_dict()),
            "optimizer": self.engine.optimizer.state_dict(),
            "steps_done": self.steps_done,
            "losses": self.losses.cpu(),
            "torch_rng_state": torch.get_rng_state(),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state`'s output."""
        self.q_net.load_state_dict(state["q_net"])
        self.target_net.load_state_dict(state["target_net"])
        self.engine.optimizer.load_state_dict(state["optimizer"])
        self.steps_done = int(state["steps_done"])
        self._window = None
        self.losses.copy_(state["losses"].to(self.device))
        torch.set_rng_state(state["torch_rng_state"])


def measure_step_seconds(
    dataset_train: OfflineDataset,
    cfg: DQNConfig,
    *,
    steps: int,
    warmup: int,
    seed: int = 0,
    device: str = "cpu",
    runtime: RuntimeConfig | None = None,
) -> float:
    """Mean wall time of one timeStep of Algorithm 2 (``cfg.update`` mode), in seconds.

    Runs ``warmup`` untimed steps first, then ``steps`` as :func:`train` runs them. Short runs
    never reach the point where denormals slow a CPU without ``flush_denormal`` (DESIGN.md);
    ``benchmarks/bench_train.py`` measures past it.
    """
    runtime = RuntimeConfig() if runtime is None else runtime
    total = warmup + steps  # no evaluation runs here: E only has to fit in M
    cfg = dataclasses.replace(cfg, num_steps=total, eval_every=min(cfg.eval_every, total))
    with run_settings(runtime):
        learner = OfflineDQN(dataset_train, cfg, seed=seed, runtime=runtime, device=device)
        learner.run(warmup)
        start = time.perf_counter()
        learner.run(steps)
        if learner.device.type == "cuda":
            torch.cuda.synchronize()
        return (time.perf_counter() - start) / steps


# ------------------------------------------------------------------ train()
@dataclass
class TrainHistory:
    """What :func:`train` returns: curves and tests read the same data.

    Attributes:
        loss: (M,) mean TD loss of the units of each timeStep.
        eval_steps: (K,) timeSteps at which the live weights were evaluated (E, 2E, ..., M).
        precision: (K,) paper precision (Sec. V-B) on D_test at each evaluation.
        true_precision: (K,) precision against the simulator's ground truth (NaN without it).
        class_precision: (K, 3) paper precision for states below / in / above the band.
        action_counts: (K, 9) greedy actions over the test states.
        val_precision: (K,) paper precision on D_val, the set "best" weights are chosen on (NaN
            without one).
        best_step: timeStep of the highest paper precision on the selection set (D_val when
            given, else D_test; earliest on ties); 0 before any evaluation.
        best_precision: Paper precision on D_test at ``best_step`` (chosen on D_val, reported
            on D_test: no leakage when D_val is given).
        best_state_dict: Weights at ``best_step``.
        last_state_dict: Weights after the last step run.
        steps_done: timeSteps run so far (M when complete).
        meta: Seed, config, runtime, resolved engine, device, thread count, versions, wall time.
    """

    loss: np.ndarray
    eval_steps: np.ndarray
    precision: np.ndarray
    true_precision: np.ndarray
    class_precision: np.ndarray
    action_counts: np.ndarray
    val_precision: np.ndarray
    best_step: int
    best_precision: float
    best_state_dict: dict[str, torch.Tensor]
    last_state_dict: dict[str, torch.Tensor]
    steps_done: int
    meta: dict[str, Any]

    @property
    def complete(self) -> bool:
        """Whether all M timeSteps ran."""
        return self.steps_done == self.meta["config"]["num_steps"]


def train(
    dataset_train: OfflineDataset,
    dataset_test: OfflineDataset,
    cfg: DQNConfig,
    *,
    seed: int,
    runtime: RuntimeConfig | None = None,
    subsets: ActionSubsets | None = None,
    reward_cfg: RewardConfig | None = None,
    dataset_val: OfflineDataset | None = None,
    device: str = "cpu",
    progress: bool = True,
    checkpoint_path: str | os.PathLike[str] | None = None,
    resume: bool = True,
    stop_after: int | None = None,
) -> TrainHistory:
    """Train SFDQN offline with Algorithm 2 and evaluate its precision every E steps.

    Args:
        dataset_train: D_train.
        dataset_test: D_test; precision is measured on its distinct states.
        cfg: Schedule, learning choices and network.
        seed: Seeds the network's initialisation and the unit-replay plan (named child streams).
        runtime: Threads, engine, kernels, chunks, checkpoint period (speed only); defaults.
        subsets: A_ic, A_dc, A_uc for the paper's good actions; default
            ``dataset_test.meta['action_subsets']``.
        reward_cfg: The band; the paper's [20, 40] by default.
        dataset_val: D_val, a validation split of the data (disjoint from D_train and D_test):
            the "best" weights are those of the evaluation with the highest paper precision on
            it. Without it they are chosen on D_test, which flatters them; ``meta["selected_on"]``
            says which.
        device: ``cpu`` (default) or ``cuda``.
        progress: Show a tqdm progress bar.
        checkpoint_path: Save a checkpoint every ``runtime.checkpoint_every`` steps and at the
            end.
        resume: Continue from ``checkpoint_path`` if it exists; the result is bit-identical to
            an uninterrupted run on the same device and thread count.
        stop_after: Stop after this many timeSteps of this call (checkpointing first), e.g. to
            split a long run; the returned history has ``complete == False``.

    The losses and weights are checked for NaN and infinite values at every evaluation and
    checkpoint boundary and at the end (not at every step, which would cost time): a run that
    diverges stops there, before an evaluation, a checkpoint or the returned history can keep
    its weights.

    Returns:
        The :class:`TrainHistory`.

    Raises:
        CheckpointMismatchError: ``checkpoint_path`` holds a checkpoint of another run (config,
            runtime, seed or datasets differ).
        CheckpointError: ``checkpoint_path`` holds a damaged or incomplete checkpoint, or one of
            another format.
        NonFiniteTrainingError: The loss or the weights became NaN or infinite; the message
            names the timeStep.
        ValueError: A dataset does not hold the images the network reads
            (``cfg.network.image_input``; transform it with :func:`sfdqn.inputs.dataset_input`).
    """
    from tqdm.auto import tqdm

    _check_image_input(
        cfg.network.image_input, train=dataset_train, test=dataset_test, val=dataset_val
    )
    runtime = RuntimeConfig() if runtime is None else runtime
    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    subsets = _subsets_from(dataset_test) if subsets is None else subsets
    dev = _device(device)
    with run_settings(runtime):
        learner = OfflineDQN(dataset_train, cfg, seed=seed, runtime=runtime, device=dev)
        evaluator = PrecisionEvaluator(dataset_test, subsets, reward_cfg, dev, runtime.eval_chunk)
        selector = (
            None
            if dataset_val is None
            else PrecisionEvaluator(dataset_val, subsets, reward_cfg, dev, runtime.eval_chunk)
        )
        key = run_fingerprint(
            cfg, runtime, learner.engine_name, seed, dataset_train, dataset_test, dataset_val
        )
        path = None if checkpoint_path is None else Path(checkpoint_path)
        run = None if path is None or not resume else resume_run(path, key, learner)
        if run is None:
            run = EvaluationLog.start(cfg.num_steps // cfg.eval_every, learner.q_net.state_dict())
        resumed_from = learner.steps_done
        end = cfg.num_steps if stop_after is None else min(cfg.num_steps, resumed_from + stop_after)
        started = time.perf_counter()
        bar = tqdm(total=cfg.num_steps, initial=resumed_from, disable=not progress, desc="SFDQN")
        while learner.steps_done < end:
            first = learner.steps_done  # on to the next evaluation or checkpoint
            k = min(
                end,
                _next_multiple(first, cfg.eval_every),
                _next_multiple(first, runtime.checkpoint_every),
            )
            learner.run(k - first)
            _check_finite(learner, first, k)  # before any evaluation or checkpoint keeps them
            if k % cfg.eval_every == 0:  # every E steps: evaluate the live weights on D_test
                net = learner.eval_net()
                result = evaluator(net)
                val = None if selector is None else selector(net)["precision"]
                run.record(k // cfg.eval_every - 1, k, result, val, learner.q_net.state_dict)
                bar.set_postfix(precision=f"{result['precision']:.3f}", refresh=False)
            if path is not None and (k % runtime.checkpoint_every == 0 or k == end):
                save_run(path, key, learner, run)
            bar.update(k - first)
        bar.close()
        meta = {
            "seed": seed,
            "config": cfg.to_dict(),
            "runtime": runtime.to_dict(),
            "engine": learner.engine_name,
            "device": str(dev),
            "num_threads": torch.get_num_threads(),
            "torch_version": torch.__version__,
            "num_train_units": dataset_train.num_units,
            "num_test_states": evaluator.num_states,
            "num_val_states": 0 if selector is None else selector.num_states,
            "selected_on": "test" if selector is None else "validation",
            "resumed_from_step": resumed_from,
            "seconds_this_call": time.perf_counter() - started,
            "subsets": {
                k: sorted(getattr(subsets, k)) for k in ("increase", "decrease", "unchanged")
            },
        }
        return _history(run, learner, meta)


def _history(run: EvaluationLog, learner: OfflineDQN, meta: dict[str, Any]) -> TrainHistory:
    """The :class:`TrainHistory` of a run: its losses, evaluations, best and last weights."""
    c, n = run.curves, len(run.curves["precision"])
    return TrainHistory(
        loss=learner.losses.cpu().numpy().astype(np.float64)[: learner.steps_done],
        eval_steps=np.arange(1, n + 1, dtype=np.int64) * learner.cfg.eval_every,
        precision=c["precision"].numpy(),
        true_precision=c["true_precision"].numpy(),
        class_precision=c["class_precision"].numpy(),
        action_counts=c["action_counts"].numpy(),
        val_precision=c["val_precision"].numpy(),
        best_step=run.best_step,
        best_precision=run.test_precision_at_best(learner.cfg.eval_every),
        best_state_dict=run.best_state,
        last_state_dict=_cpu_state(learner.q_net.state_dict()),
        steps_done=learner.steps_done,
        meta=meta,
    )


class NonFiniteTrainingError(FloatingPointError):
    """Training diverged: the TD loss or the weights became NaN or infinite."""


def _check_finite(learner: OfflineDQN, first: int, stop: int) -> None:
    """Raise :class:`NonFiniteTrainingError` if timeSteps ``first..stop-1`` went non-finite."""
    losses = learner.losses[first:stop]
    bad = torch.nonzero(~torch.isfinite(losses))
    if len(bad):
        step = first + int(bad[0, 0]) + 1  # timeSteps count from 1
        raise NonFiniteTrainingError(
            f"training diverged: the TD loss of timeStep {step} is {float(losses[bad[0, 0]])} "
            f"(lr = {learner.cfg.lr}); no weights of this run were kept"
        )
    with torch.no_grad():
        for name, value in learner.q_net.state_dict().items():
            if value.is_floating_point() and not bool(torch.isfinite(value).all()):
                raise NonFiniteTrainingError(
                    f"training diverged: weight {name} holds NaN or infinite values after "
                    f"timeStep {stop} (lr = {learner.cfg.lr}); no weights of this run were kept"
                )


def _check_image_input(kind: str, **datasets: OfflineDataset | None) -> None:
    """Each dataset holds the images of ``kind`` (``NetworkConfig.image_input``)."""
    from sfdqn.inputs import dataset_input_kind

    for name, ds in datasets.items():
        if ds is not None and dataset_input_kind(ds) != kind:
            raise ValueError(
                f"the network reads {kind!r} images but the {name} dataset holds "
                f"{dataset_input_kind(ds)!r} images: transform it with "
                "sfdqn.inputs.dataset_input(ds, network.image_input, threshold)"
            )


def _next_multiple(k: int, every: int) -> int:
    """The smallest multiple of ``every`` above ``k``."""
    return (k // every + 1) * every


def _device(device: str | torch.device) -> torch.device:
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} requested but CUDA is not available")
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"unsupported device {device!r}: choose cpu or cuda")
    return dev


def _subsets_from(ds: OfflineDataset) -> ActionSubsets:
    found = ds.meta.get("action_subsets")
    if not isinstance(found, dict):
        raise ValueError(
            "no action subsets: pass subsets=ActionSubsets(...) or store "
            "meta['action_subsets'] = {'increase': [...], 'decrease': [...], 'unchanged': [...]}"
        )
    return ActionSubsets(**{k: frozenset(found[k]) for k in ("increase", "decrease", "unchanged")})


def _cpu_state(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu", copy=True).contiguous() for k, v in state.items()}
