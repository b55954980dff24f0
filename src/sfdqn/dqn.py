"""Offline deep Q-learning of SFDQN (Algorithm 2, Eq. 6, Sec. III-D, IV-C). Chapter 5.

Algorithm 2, next to the code of :meth:`OfflineDQN.step`::

    Initialise Q with random weights theta; Q^ with theta^- = theta      OfflineDQN.__init__
    for timeStep = 1 to M:                                               train()
        randomly sample T units <s, a, r, s'> from D_train               plan[k] (drawn up front)
        for t = 1 to T:                                                  _update_per_unit
            y  = Q(s, a; theta)
            y^ = max_a' Q^(s', a'; theta^-)                              td_target (batched: theta^-
            L  = (r + gamma y^ - y)^2; one gradient step on theta         is fixed within the step)
        every C steps theta^- = theta                                    sync_target
        every E steps record theta for evaluation on D_test              PrecisionEvaluator

``update="per_unit"`` (the default) takes one gradient step per sampled unit, as the box reads
(T gradient steps per timeStep); ``update="minibatch"`` takes one step on the mean loss of the T
units, the common reading. A terminal unit (unsafe contact) does not bootstrap:
``y_target = r``. A truncated one (time limit, reset) does.

Every E steps the live weights are evaluated on the whole test set at once (no 200 checkpoint
files); :class:`TrainHistory` keeps the loss of every step, the precision curve, and the best
and last weights.

What the paper leaves open, and what we chose (the deviations chapter copies this table):

===============  =========================  =======================================================
item             our value                  reason (assumption)
===============  =========================  =======================================================
gamma            0.9                        not given. The paper's precision judges one-step moves,
                                            and rewards arrive every step: a 10-step horizon values
                                            staying in the band without Q values of ~1000
loss             squared TD error (Eq. 6)   Eq. 6 as written; ``huber`` is available as an option
optimiser        Adam, lr 1e-4              Sec. V-B gives the "initial learning rate" 1e-4, no
                                            optimiser; Adam, torch's betas (0.9, 0.999), eps 1e-8
sampling         with replacement           "randomly sample T units": i.i.d. uniform indices, drawn
                                            for all M steps up front from a seeded torch.Generator
evaluation       greedy action argmax Q     Sec. V-B; ties go to the lowest action index
test states      distinct frames of s in    each state counted once
                 D_test
===============  =========================  =======================================================

Speed (DESIGN.md, "Fast where it counts"): the dataset is preloaded once as contiguous tensors
(uint8 images, scaled per sampled batch); the sampling plan is drawn up front; Adam is the fused
kernel, called directly on pre-gathered tensor lists (bit-identical to ``torch.optim.Adam(...,
fused=True).step()``, tested); gradients come from ``torch.autograd.grad`` (no ``zero_grad``);
``torch.set_flush_denormal(True)``; the target network's forward for all T units of a step is one
batch.
"""

from __future__ import annotations

import json
import os
import pickle
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np
import torch
from torch import nn

from sfdqn.actions import ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.dataset import OfflineDataset, true_good_actions
from sfdqn.fileio import atomic_write
from sfdqn.metrics import BAND_CLASSES, band_class, paper_good_actions
from sfdqn.networks import IMAGE_SHAPE, NetworkConfig, QNetwork, build_q_net
from sfdqn.seeding import child_seed
from sfdqn.unit_update import FlatParameters, UnitGradient

if TYPE_CHECKING:
    from sfdqn.unit_kernel import UnitKernel

__all__ = [
    "CHECKPOINT_FORMAT",
    "Batch",
    "DQNConfig",
    "DataTensors",
    "OfflineDQN",
    "PrecisionEvaluator",
    "TrainHistory",
    "load_checkpoint",
    "measure_step_seconds",
    "td_loss",
    "td_target",
    "train",
    "with_model",
]

CHECKPOINT_FORMAT: str = "sfdqn-dqn-checkpoint-v1"
"""Tag stored in every checkpoint; anything else is refused."""


@dataclass(frozen=True)
class DQNConfig:
    """Algorithm 2's schedule and the learning choices the paper leaves open. Chapter 5.

    Attributes:
        num_steps: M, timeSteps. Sec. IV-C: 20,000.
        units_per_step: T, units sampled per timeStep. Sec. IV-C: 10.
        target_sync_every: C, timeSteps between ``theta^- = theta``. Sec. IV-C: 500.
        eval_every: E, timeSteps between evaluations of the live weights on D_test. Sec. IV-C:
            100 ("record the weights"); we evaluate instead of storing them.
        lr: Adam's learning rate. Sec. V-B: "initial learning rate ... 0.0001"; kept constant
            (assumption: no schedule is given).
        gamma: Discount factor of Eq. 6. Assumption: 0.9 (module table).
        update: ``per_unit``: one gradient step per sampled unit, T per timeStep (Algorithm 2 as
            written; the default). ``minibatch``: one step on the mean loss of the T units
            (the common reading).
        loss: ``squared``: Eq. 6's squared TD error. ``huber``: smooth L1 (DQN's clipping), an
            option for ablations, not the paper's.
        huber_delta: Huber loss threshold, in reward units. Assumption: 1, the DQN value.
        adam_beta1: Adam's first-moment decay. Assumption: torch's default 0.9.
        adam_beta2: Adam's second-moment decay. Assumption: torch's default 0.999.
        adam_eps: Adam's epsilon. Assumption: torch's default 1e-8.
        num_threads: Torch intra-op threads for the run, and the cap on the BLAS threads the
            ``numba`` engine's products use; ``None`` keeps the process settings.
            Assumption: 1. The networks are small and batches tiny: a second thread costs
            more in synchronisation than it saves (measured in ``benchmarks/bench_train.py``),
            and it leaves a core for other work. Results depend on the thread count in the low
            digits, so it is recorded in the history.
        checkpoint_every: timeSteps between checkpoints when a path is given. Assumption: 1,000.
        eval_chunk: States per forward pass in an evaluation; 0 = the whole test set at once.
            Assumption: 256. Chunks that fit the cache evaluated ~2x faster than one pass over
            thousands of states on this CPU (DESIGN.md suggests 64-128); the result is the same.
        conv_backend: Convolution kernels of the training updates (speed only: the algorithm
            is the same, the low digits of the weights differ). ``native``: torch's own CPU
            convolutions on contiguous tensors. ``onednn``: oneDNN with channels-last weights.
            ``auto``: ``onednn`` for minibatch updates of every model but ``shallow``,
            ``native`` otherwise (and on CUDA). Assumption, measured on this 2-core CPU in
            interleaved A/B runs: at batches of 1-10 oneDNN's per-call overhead dominates and
            native kernels made per-unit steps 1.3-1.5x and shallow minibatch steps 1.2-1.5x
            faster, while oneDNN in channels-last made deep minibatch steps 1.25x faster.
            Evaluations and the TD targets of a C-window (batches without gradients) always use
            oneDNN, evaluations on a contiguous copy of the weights.
        engine: How a ``per_unit`` update computes its gradient (speed only: the algorithm and
            the loss are the same, the low digits of the weights differ). ``torch``: autograd.
            ``numpy``: the forward and backward pass written out for one unit
            (:mod:`sfdqn.unit_update`), with PyTorch's fused Adam on the flat parameters.
            ``numba``: the same step and Adam compiled, all the timeSteps of a C-window in one
            call (:mod:`sfdqn.unit_kernel`). ``auto``: ``numba`` for ``per_unit`` updates on
            the CPU, ``torch`` otherwise. Measured on this 2-core CPU, the two engines in one
            process (benchmarks README): per-unit timeSteps of the 2-conv model in 1.0 ms
            (``numba``) against 4.0-4.7 ms (``numpy``), of the 10-conv model in 4.8 ms against
            7.3-8.2 ms; a plain autograd loop takes 18-32 ms and 44-73 ms.
        flush_denormal: ``torch.set_flush_denormal(True)`` for the run (DESIGN.md: denormals in
            Adam's moments slow the CPU 2.6x; the loss is unchanged to 7 digits).
        network: The Q-network (Fig. 4).
        double_q: Double DQN targets {cite}`vanhasselt2016ddqn`: the online network picks
            ``a* = argmax_a' Q(s', a'; theta)`` and Q^ scores it. Not the paper's (off by
            default); a modern alternative compared in chapter 8. In ``per_unit`` mode the
            online choice uses the weights at the start of the timeStep.
        cql_alpha: Weight of the conservative Q-learning penalty {cite}`kumar2020cql`,
            ``alpha * (logsumexp_a Q(s, a) - Q(s, a_data))`` added to Eq. 6, which keeps the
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
    num_threads: int | None = 1
    checkpoint_every: int = 1_000
    eval_chunk: int = 256
    conv_backend: Literal["auto", "native", "onednn"] = "auto"
    engine: Literal["auto", "torch", "numpy", "numba"] = "auto"
    flush_denormal: bool = True
    network: NetworkConfig = field(default_factory=NetworkConfig)
    double_q: bool = False
    cql_alpha: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "num_steps",
            "units_per_step",
            "target_sync_every",
            "eval_every",
            "checkpoint_every",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"DQNConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.update not in ("per_unit", "minibatch"):
            raise ValueError(f"unknown update {self.update!r}: choose per_unit or minibatch")
        if self.loss not in ("squared", "huber"):
            raise ValueError(f"unknown loss {self.loss!r}: choose squared or huber")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"DQNConfig.gamma must be in [0, 1], got {self.gamma}")
        if self.lr <= 0:
            raise ValueError(f"DQNConfig.lr must be positive, got {self.lr}")
        if self.num_threads is not None and self.num_threads < 1:
            raise ValueError(f"DQNConfig.num_threads must be >= 1, got {self.num_threads}")
        if not (self.cql_alpha >= 0.0):
            raise ValueError(f"DQNConfig.cql_alpha must be >= 0, got {self.cql_alpha}")
        if self.conv_backend not in ("auto", "native", "onednn"):
            raise ValueError(
                f"unknown conv_backend {self.conv_backend!r}: choose auto, native or onednn"
            )
        if self.engine not in ("auto", "torch", "numpy", "numba"):
            raise ValueError(f"unknown engine {self.engine!r}: choose auto, torch, numpy or numba")
        if self.engine in ("numpy", "numba") and self.update != "per_unit":
            raise ValueError(
                f"engine={self.engine!r} computes per-unit updates: set update='per_unit'"
            )
        if self.eval_chunk < 0:
            raise ValueError(f"DQNConfig.eval_chunk must be >= 0, got {self.eval_chunk}")
        if isinstance(self.network, dict):
            object.__setattr__(self, "network", NetworkConfig(**self.network))

    @classmethod
    def paper(cls, model: str = "shallow", **overrides: Any) -> DQNConfig:
        """The paper's protocol: M=20,000, T=10, C=500, E=100, lr=1e-4 (Sec. IV-C, V-B)."""
        return cls(network=NetworkConfig(model=model), **overrides)  # type: ignore[arg-type]

    @classmethod
    def smoke(cls, model: str = "shallow", **overrides: Any) -> DQNConfig:
        """A tiny schedule for tests and quick notebook runs (not paper values)."""
        values: dict[str, Any] = {
            "num_steps": 40,
            "units_per_step": 4,
            "target_sync_every": 10,
            "eval_every": 10,
            "checkpoint_every": 20,
        }
        values.update(overrides)
        return cls(network=NetworkConfig(model=model), **values)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (for checkpoints and history meta)."""
        return asdict(self)


class DataTensors(NamedTuple):
    """A dataset preloaded on one device: frames once, units as indices into them."""

    images: torch.Tensor  # (F, 1, 48, 64) uint8
    joints: torch.Tensor  # (F, 10) float32
    obs_index: torch.Tensor  # (N,) int64
    next_obs_index: torch.Tensor  # (N,) int64
    action: torch.Tensor  # (N,) int64
    reward: torch.Tensor  # (N,) float32
    not_terminal: torch.Tensor  # (N,) float32, 0 where s' is terminal

    @classmethod
    def from_dataset(cls, ds: OfflineDataset, device: torch.device | str) -> DataTensors:
        """Copy ``ds`` to ``device`` once, as contiguous tensors."""

        def put(x: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.array(x, copy=True)).to(device)

        return cls(
            images=put(ds.images).unsqueeze(1).contiguous(),
            joints=put(ds.joints),
            obs_index=put(ds.obs_index),
            next_obs_index=put(ds.next_obs_index),
            action=put(ds.action),
            reward=put(ds.reward),
            not_terminal=put((~ds.terminated).astype(np.float32)),
        )


class Batch(NamedTuple):
    """T sampled units, inputs scaled for the network."""

    obs_image: torch.Tensor  # (T, 1, 48, 64) float
    obs_joints: torch.Tensor  # (T, 10)
    action: torch.Tensor  # (T,) int64
    reward: torch.Tensor  # (T,)
    next_image: torch.Tensor  # (T, 1, 48, 64) float
    next_joints: torch.Tensor  # (T, 10)
    not_terminal: torch.Tensor  # (T,) 1.0, or 0.0 where s' is terminal


def td_target(
    target_net: QNetwork,
    reward: torch.Tensor,
    next_image: torch.Tensor,
    next_joints: torch.Tensor,
    not_terminal: torch.Tensor,
    gamma: float,
    online_net: QNetwork | None = None,
) -> torch.Tensor:
    """The Q-learning target of Eq. 6: ``r + gamma * max_a' Q^(s', a'; theta^-)``.

    Where s' is terminal the target is ``r``. No gradient flows into ``theta^-``. With
    ``online_net`` (Double DQN), ``a* = argmax_a' Q(s', a'; theta)`` and the target is
    ``r + gamma * Q^(s', a*; theta^-)``.

    Args:
        target_net: Q^ with weights theta^-.
        reward: (T,) r.
        next_image: (T, 1, 48, 64) s' images, scaled (see :meth:`QNetwork.prepare`).
        next_joints: (T, 10) s' joints.
        not_terminal: (T,) 1.0 where s' bootstraps, 0.0 where it is terminal.
        gamma: Discount factor.
        online_net: Q with weights theta, for Double DQN targets; None for Eq. 6's max.
    """
    with torch.no_grad():
        target_q = target_net.q_values(next_image, next_joints)
        if online_net is None:
            next_q = target_q.amax(dim=1)  # max_a' Q^(s', a')
        else:
            best = online_net.q_values(next_image, next_joints).argmax(dim=1, keepdim=True)
            next_q = target_q.gather(1, best).squeeze(1)  # Q^(s', argmax_a' Q(s', a'))
        return reward + gamma * not_terminal * next_q


def td_loss(
    q_net: QNetwork,
    obs_image: torch.Tensor,
    obs_joints: torch.Tensor,
    action: torch.Tensor,
    target: torch.Tensor,
    cfg: DQNConfig,
) -> torch.Tensor:
    """Eq. 6: the mean over the units of ``(y_target - Q(s, a; theta))^2`` (or Huber).

    With ``cfg.cql_alpha > 0`` the CQL(H) penalty ``alpha * mean(logsumexp_a Q(s, a) - Q(s, a))``
    is added.
    """
    all_q = q_net.q_values(obs_image, obs_joints)
    q = all_q.gather(1, action.unsqueeze(1)).squeeze(1)
    if cfg.loss == "huber":
        loss = nn.functional.smooth_l1_loss(q, target, beta=cfg.huber_delta)
    else:
        loss = (target - q).square().mean()
    if cfg.cql_alpha > 0.0:
        loss = loss + cfg.cql_alpha * (torch.logsumexp(all_q, dim=1) - q).mean()
    return loss


class _FusedAdam:
    """``torch.optim.Adam(fused=True)`` whose step is called on gradients directly.

    The optimiser object keeps the state (so ``state_dict`` and checkpoints are the standard
    ones); :meth:`step` calls the same fused kernel ``Adam.step`` calls, on tensor lists gathered
    once, skipping the per-step Python bookkeeping that dominates for small networks.
    """

    def __init__(self, params: list[nn.Parameter], cfg: DQNConfig) -> None:
        self.params = params
        self.cfg = cfg
        self.opt = torch.optim.Adam(
            params, lr=cfg.lr, betas=(cfg.adam_beta1, cfg.adam_beta2), eps=cfg.adam_eps, fused=True
        )
        for p in params:  # the lazy initialisation Adam.step would do on its first call
            self.opt.state[p] = {
                "step": torch.zeros((), dtype=torch.float32, device=p.device),
                "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format),
            }
        self.refresh()

    def refresh(self) -> None:
        """Gather the state tensors again (after ``load_state_dict``)."""
        state = [self.opt.state[p] for p in self.params]
        self.steps = [s["step"] for s in state]
        self.exp_avgs = [s["exp_avg"] for s in state]
        self.exp_avg_sqs = [s["exp_avg_sq"] for s in state]

    @torch.no_grad()
    def step(self, grads: tuple[torch.Tensor, ...]) -> None:
        """One Adam step of the parameters with ``grads`` (one per parameter, in order)."""
        if len(self.steps) == 1:  # one flat parameter (sfdqn.unit_update): a plain add is cheaper
            self.steps[0].add_(1)
        else:
            torch._foreach_add_(self.steps, 1)
        torch._fused_adam_(
            self.params,
            list(grads),
            self.exp_avgs,
            self.exp_avg_sqs,
            [],
            self.steps,
            amsgrad=False,
            lr=self.cfg.lr,
            beta1=self.cfg.adam_beta1,
            beta2=self.cfg.adam_beta2,
            weight_decay=0.0,
            eps=self.cfg.adam_eps,
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )

    def state_dict(self) -> dict[str, Any]:
        """The standard ``torch.optim.Adam`` state dict."""
        return self.opt.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Load a state dict saved by :meth:`state_dict`."""
        self.opt.load_state_dict(state)
        self.refresh()


class PrecisionEvaluator:
    """Precision of the greedy policy on the test states (Sec. V-B), computed on device.

    The good-action masks of the test states (paper: from ContactRate and the action subsets;
    true: from the simulator's probes) are built once; an evaluation is one forward pass of the
    whole test set under ``inference_mode``, an argmax and a gather.
    """

    def __init__(
        self,
        test: OfflineDataset,
        subsets: ActionSubsets,
        reward_cfg: RewardConfig,
        device: torch.device | str,
        chunk: int = 0,
    ) -> None:
        if test.num_units == 0:
            raise ValueError("dataset_test is empty: no states to evaluate precision on")
        frames = np.unique(test.obs_index)  # each test state once
        rates = test.contact_rates[frames]
        self.num_states = len(frames)
        self.images = torch.from_numpy(test.images[frames]).unsqueeze(1).to(device)
        self.joints = torch.from_numpy(test.joints[frames]).to(device)
        self.paper_good = torch.from_numpy(paper_good_actions(rates, subsets, reward_cfg)).to(
            device
        )
        probes = test.probe_contact_rates[frames]
        self.has_truth = bool(np.any(~np.isnan(probes)))
        self.true_good = torch.from_numpy(true_good_actions(probes, rates, reward_cfg)).to(device)
        self.classes = torch.from_numpy(band_class(rates, reward_cfg)).to(device)
        self.chunk = chunk if chunk > 0 else self.num_states

    def greedy_actions(self, q_net: QNetwork) -> torch.Tensor:
        """argmax_a Q(s, a) for every test state, (n,)."""
        out = []
        with torch.inference_mode(), _mkldnn(True):  # oneDNN is faster on large batches
            for start in range(0, self.num_states, self.chunk):
                image = self.images[start : start + self.chunk].float().mul_(q_net.cfg.image_scale)
                joints = self.joints[start : start + self.chunk] * q_net.cfg.joint_scale
                out.append(q_net.q_values(image, joints).argmax(dim=1))
        return torch.cat(out)

    def __call__(self, q_net: QNetwork) -> dict[str, Any]:
        """Evaluate the greedy policy of ``q_net`` on the test states.

        Returns:
            ``precision``, ``true_precision`` (NaN without probes), ``class_precision`` (3,),
            ``action_counts`` (9,).
        """
        actions = self.greedy_actions(q_net)
        rows = torch.arange(self.num_states, device=actions.device)
        hits = self.paper_good[rows, actions].float()
        per_class = [
            hits[self.classes == k].mean().item() if bool((self.classes == k).any()) else np.nan
            for k in range(len(BAND_CLASSES))
        ]
        true = self.true_good[rows, actions].float().mean().item() if self.has_truth else np.nan
        return {
            "precision": hits.mean().item(),
            "true_precision": true,
            "class_precision": per_class,
            "action_counts": torch.bincount(actions, minlength=9).cpu().numpy(),
        }


@dataclass
class TrainHistory:
    """What :func:`train` returns: curves and tests read the same data.

    Attributes:
        loss: (M,) mean TD loss of the units of each timeStep.
        eval_steps: (K,) timeSteps at which the live weights were evaluated (E, 2E, ..., M).
        precision: (K,) paper precision (Sec. V-B) at each evaluation.
        true_precision: (K,) precision against the simulator's ground truth (NaN without it).
        class_precision: (K, 3) paper precision for states below / in / above the band.
        action_counts: (K, 9) greedy actions over the test states.
        best_step: timeStep of the highest paper precision (earliest on ties); 0 before any.
        best_precision: That precision.
        best_state_dict: Weights at ``best_step``.
        last_state_dict: Weights after the last step run.
        steps_done: timeSteps run so far (M when complete).
        meta: Seed, config, device, thread count, versions, wall time.
    """

    loss: np.ndarray
    eval_steps: np.ndarray
    precision: np.ndarray
    true_precision: np.ndarray
    class_precision: np.ndarray
    action_counts: np.ndarray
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


class OfflineDQN:
    """The learner of Algorithm 2: Q, Q^, Adam, the data and the sampling plan.

    :func:`train` drives it; tests drive :meth:`step` directly.
    """

    def __init__(
        self,
        dataset_train: OfflineDataset,
        cfg: DQNConfig,
        *,
        seed: int,
        device: str | torch.device = "cpu",
    ) -> None:
        if dataset_train.num_units == 0:
            raise ValueError("dataset_train is empty: Algorithm 2 needs units to sample")
        self.cfg = cfg
        self.device = _device(device)
        with torch.random.fork_rng(devices=[]):  # seeded, and the global RNG is left alone
            torch.manual_seed(child_seed(seed, "q_net_init"))
            self.q_net = build_q_net(cfg.network).to(self.device)
            self.target_net = build_q_net(cfg.network).to(self.device)
        self.data = DataTensors.from_dataset(dataset_train, self.device)
        # the input centring and standardisation of NetworkConfig, from D_train's frames
        self.q_net.set_input_stats(self.data.images, self.data.joints)
        self.target_net.requires_grad_(False)
        self.target_net.load_state_dict(self.q_net.state_dict())  # theta^- = theta
        self.engine = _resolve_engine(cfg, self.device)
        # the numpy and numba engines run no torch convolution in their updates
        self.backend = (
            "native" if self.engine in ("numpy", "numba") else _resolve_backend(cfg, self.device)
        )
        self._eval_net: QNetwork | None = None
        if self.backend == "onednn":  # speed only (DQNConfig.conv_backend)
            self._eval_net = build_q_net(cfg.network).to(self.device).requires_grad_(False)
            self._eval_net.load_state_dict(self.q_net.state_dict())
            self.q_net.to(memory_format=torch.channels_last)
            self.target_net.to(memory_format=torch.channels_last)
        self.unit_gradient: UnitGradient | None = None
        if self.engine == "numpy":  # speed only (DQNConfig.engine)
            flat = FlatParameters(self.q_net)  # q_net's parameters become views of flat.theta
            self.unit_gradient = UnitGradient(
                self.q_net,
                flat,
                loss=cfg.loss,
                huber_delta=cfg.huber_delta,
                cql_alpha=cfg.cql_alpha,
            )
        self.unit_kernel: UnitKernel | None = None
        if self.engine == "numba":  # speed only (DQNConfig.engine)
            from sfdqn.unit_kernel import UnitKernel  # imports numba: only when used

            self.unit_kernel = UnitKernel(
                self.q_net, loss=cfg.loss, huber_delta=cfg.huber_delta, cql_alpha=cfg.cql_alpha
            )
            d = self.data
            self.unit_kernel.set_data(
                d.images.numpy().reshape(len(d.images), *IMAGE_SHAPE),
                d.joints.numpy(),
                d.obs_index.numpy(),
                d.action.numpy(),
            )
        self.params = list(self.q_net.parameters())
        self.target_params = list(self.target_net.parameters())
        if self.unit_gradient is not None:
            adam_params = [self.unit_gradient.flat.flat]
        elif self.unit_kernel is not None:
            adam_params = [self.unit_kernel.flat.flat]
        else:
            adam_params = self.params
        self.adam = _FusedAdam(adam_params, cfg)
        generator = torch.Generator(device="cpu")
        generator.manual_seed(child_seed(seed, "unit_replay"))
        self.plan = torch.randint(
            dataset_train.num_units,
            (cfg.num_steps, cfg.units_per_step),
            generator=generator,
        ).to(self.device)
        self.steps_done = 0
        self.losses = torch.zeros(cfg.num_steps, dtype=torch.float32, device=self.device)
        self._window: tuple[int, torch.Tensor] | None = None  # (first step, its TD targets)

    # ------------------------------------------------------------------ Algorithm 2
    def frames(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images and joints of the frames ``index``, scaled for the network."""
        d, net = self.data, self.cfg.network
        joints = d.joints[index]
        if net.joint_scale != 1.0:
            joints = joints * net.joint_scale
        return d.images[index].float().mul_(net.image_scale), joints

    def batch(self, units: torch.Tensor) -> Batch:
        """Gather the sampled units and scale their inputs."""
        d = self.data
        obs_image, obs_joints = self.frames(d.obs_index[units])
        next_image, next_joints = self.frames(d.next_obs_index[units])
        return Batch(
            obs_image=obs_image,
            obs_joints=obs_joints,
            action=d.action[units],
            reward=d.reward[units],
            next_image=next_image,
            next_joints=next_joints,
            not_terminal=d.not_terminal[units],
        )

    def step(self) -> torch.Tensor:
        """One timeStep of Algorithm 2; returns the mean loss of its T units (a 0-d tensor)."""
        with _mkldnn(self.backend == "onednn"):
            return self._step()

    @torch.no_grad()
    def eval_net(self) -> QNetwork:
        """The live weights theta in a network laid out for evaluation (contiguous tensors)."""
        if self._eval_net is None:
            return self.q_net
        torch._foreach_copy_(list(self._eval_net.parameters()), self.params)
        return self._eval_net

    def window_targets(self, k: int, stop: int | None = None) -> torch.Tensor:
        """TD targets (T,) of the units of timeStep ``k``, from the targets of its C-window.

        With ``stop``, the targets (stop - k, T) of timeSteps k..stop-1 (one window).

        theta^- is fixed from one sync to the next (C timeSteps) and the units of every step are
        drawn in advance (:attr:`plan`), so the targets of a whole window are computed at its
        first step, in chunks of ``eval_chunk`` units from the window's start (the same chunks
        after a resume). Not for Double DQN, whose targets use the online weights of each step.
        """
        cfg = self.cfg
        start = k - k % cfg.target_sync_every
        if self._window is None or self._window[0] != start:
            units = self.plan[start : min(start + cfg.target_sync_every, cfg.num_steps)]
            flat = units.reshape(-1)
            chunk = cfg.eval_chunk or len(flat)
            d = self.data
            parts = []
            with _mkldnn(True):  # a batch without gradients: oneDNN is faster, as in evaluations
                for first in range(0, len(flat), chunk):
                    u = flat[first : first + chunk]
                    image, joints = self.frames(d.next_obs_index[u])
                    parts.append(
                        td_target(
                            self.target_net,
                            d.reward[u],
                            image,
                            joints,
                            d.not_terminal[u],
                            cfg.gamma,
                        )
                    )
            self._window = (start, torch.cat(parts).view(units.shape))
        if stop is not None:
            if not k < stop <= start + cfg.target_sync_every:
                raise ValueError(f"timeSteps {k}..{stop - 1} are not in one C-window")
            return self._window[1][k - start : stop - start]
        return self._window[1][k - start]

    def run(self, n: int) -> None:
        """``n`` timeSteps of Algorithm 2: the same weights and losses as ``n`` calls of step().

        With the ``numba`` engine (and no Double DQN) the timeSteps of each C-window run as one
        call of the compiled loop; otherwise :meth:`step` runs ``n`` times.
        """
        cfg = self.cfg
        end = self.steps_done + n
        if n < 0 or end > cfg.num_steps:
            raise ValueError(
                f"cannot run {n} timeSteps: {self.steps_done} of M = {cfg.num_steps} are done"
            )
        if self.unit_kernel is None or cfg.double_q:
            for _ in range(n):
                self.step()
            return
        while self.steps_done < end:
            k = self.steps_done
            stop = min(end, k - k % cfg.target_sync_every + cfg.target_sync_every)
            losses = self.unit_kernel.timesteps(
                self.adam.opt, self.plan[k:stop].numpy(), self.window_targets(k, stop).numpy()
            )
            self.losses[k:stop] = torch.from_numpy(losses)
            self.steps_done = stop
            if stop % cfg.target_sync_every == 0:  # every C steps theta^- = theta
                self.sync_target()

    def _step(self) -> torch.Tensor:
        k = self.steps_done
        if k >= self.cfg.num_steps:
            raise RuntimeError(f"all M = {self.cfg.num_steps} timeSteps are done")
        if self.unit_kernel is not None and not self.cfg.double_q:
            self.run(1)
            return self.losses[k].clone()
        units = self.plan[k]  # the T units randomly sampled from D_train for this step
        if self.cfg.double_q:  # the online choice a* uses this step's weights theta
            b = self.batch(units)
            image, joints = b.obs_image, b.obs_joints
            target = td_target(
                self.target_net,
                b.reward,
                b.next_image,
                b.next_joints,
                b.not_terminal,
                self.cfg.gamma,
                online_net=self.q_net,
            )
        else:  # theta^- is fixed within a C-window: the targets of its units are one batch
            image, joints = self.frames(self.data.obs_index[units])
            target = self.window_targets(k)
        action = self.data.action[units]
        if self.cfg.update == "per_unit":
            loss = self._update_per_unit(image, joints, action, target, units)
        else:
            loss = self._update(image, joints, action, target)
        self.losses[k] = loss
        self.steps_done = k + 1
        if self.steps_done % self.cfg.target_sync_every == 0:  # every C steps theta^- = theta
            self.sync_target()
        return loss

    def _update(
        self, image: torch.Tensor, joints: torch.Tensor, action: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        """One gradient step on the loss of Eq. 6 over the given units."""
        loss = td_loss(self.q_net, image, joints, action, target, self.cfg)
        grads = torch.autograd.grad(loss, self.params)
        self.adam.step(grads)
        return loss.detach()

    def _update_per_unit(
        self,
        image: torch.Tensor,
        joints: torch.Tensor,
        action: torch.Tensor,
        target: torch.Tensor,
        units: torch.Tensor,
    ) -> torch.Tensor:
        """For t = 1..T: one gradient step on unit t, with the weights left by unit t-1."""
        if self.unit_kernel is not None:  # the same steps, compiled (sfdqn.unit_kernel)
            losses = self.unit_kernel.timesteps(
                self.adam.opt, units.numpy()[None], target.numpy()[None]
            )
            return torch.tensor(losses[0], dtype=torch.float32)
        if self.unit_gradient is not None:  # the same steps, gradients by sfdqn.unit_update
            grad = (self.unit_gradient.flat.grad,)
            images, joints_np = image.numpy().reshape(len(target), -1), joints.numpy()
            actions, targets = action.tolist(), target.tolist()
            losses = []
            for t in range(len(targets)):
                losses.append(self.unit_gradient(images[t], joints_np[t], actions[t], targets[t]))
                self.adam.step(grad)
            return torch.tensor(sum(losses) / len(losses), dtype=torch.float32)
        total = torch.zeros((), device=self.device)
        for t in range(len(target)):
            unit = slice(t, t + 1)
            total += self._update(image[unit], joints[unit], action[unit], target[unit])
        return total / len(target)

    @torch.no_grad()
    def sync_target(self) -> None:
        """theta^- = theta (and the targets of the window are computed anew)."""
        torch._foreach_copy_(self.target_params, self.params)
        self._window = None

    # ------------------------------------------------------------------ state
    def state(self) -> dict[str, Any]:
        """Everything needed to continue: weights, optimiser, step, losses (tensors only)."""
        return {
            "q_net": _cpu_state(self.q_net.state_dict()),
            "target_net": _cpu_state(self.target_net.state_dict()),
            "optimizer": self.adam.state_dict(),
            "steps_done": self.steps_done,
            "losses": self.losses.cpu(),
            "torch_rng_state": torch.get_rng_state(),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state`'s output."""
        self.q_net.load_state_dict(state["q_net"])
        self.target_net.load_state_dict(state["target_net"])
        self.adam.load_state_dict(state["optimizer"])
        self.steps_done = int(state["steps_done"])
        self._window = None
        self.losses.copy_(state["losses"].to(self.device))
        torch.set_rng_state(state["torch_rng_state"])


@contextmanager
def _mkldnn(enabled: bool) -> Iterator[None]:
    """Switch oneDNN convolutions on or off, restoring the previous setting."""
    before = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = enabled
    try:
        yield
    finally:
        torch.backends.mkldnn.enabled = before


def _resolve_engine(cfg: DQNConfig, device: torch.device) -> str:
    """The gradient engine ``cfg.engine`` asks for on ``device``."""
    if cfg.engine in ("numpy", "numba") and device.type != "cpu":
        raise ValueError(f"engine={cfg.engine!r} runs on the CPU only: use engine='torch' on CUDA")
    if cfg.engine != "auto":
        return cfg.engine
    return "numba" if cfg.update == "per_unit" and device.type == "cpu" else "torch"


def _resolve_backend(cfg: DQNConfig, device: torch.device) -> str:
    """The convolution kernels ``cfg.conv_backend`` asks for on ``device``."""
    if device.type != "cpu":
        return "native"
    if cfg.conv_backend != "auto":
        return cfg.conv_backend
    return "onednn" if cfg.update == "minibatch" and cfg.network.model != "shallow" else "native"


def _cpu_state(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu", copy=True).contiguous() for k, v in state.items()}


def _save_atomic(obj: dict[str, Any], path: Path) -> None:
    atomic_write(path, lambda handle: torch.save(obj, handle))


def load_checkpoint(path: str | os.PathLike[str], device: str = "cpu") -> dict[str, Any]:
    """Read a checkpoint of :func:`train` with ``torch.load(weights_only=True)``.

    Only tensors, numbers, strings and containers of them are accepted: a file holding any other
    pickled object (code that would run on loading) is refused.

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: The file is not a plain-data sfdqn checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as exc:
        raise ValueError(
            f"{path}: refused: not a plain-data checkpoint (weights_only load failed: "
            f"{str(exc).splitlines()[0]})"
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: refused: not an sfdqn checkpoint (format {CHECKPOINT_FORMAT})")
    return ckpt


def _fingerprint(
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    cfg: DQNConfig,
    seed: int,
    engine: str,
) -> str:
    return json.dumps(
        {
            "config": cfg.to_dict(),
            "engine": engine,  # what "auto" resolved to: engines differ in the low digits
            "seed": seed,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
        },
        sort_keys=True,
    )


def train(
    dataset_train: OfflineDataset,
    dataset_test: OfflineDataset,
    cfg: DQNConfig,
    *,
    seed: int,
    subsets: ActionSubsets | None = None,
    reward_cfg: RewardConfig | None = None,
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
        subsets: A_ic, A_dc, A_uc for the paper's good actions; default
            ``dataset_test.meta['action_subsets']``.
        reward_cfg: The band; the paper's [20, 40] by default.
        device: ``cpu`` (default) or ``cuda``.
        progress: Show a tqdm progress bar.
        checkpoint_path: Save a checkpoint every ``cfg.checkpoint_every`` steps and at the end.
        resume: Continue from ``checkpoint_path`` if it exists (same config, seed and data, else
            ``ValueError``); the result is bit-identical to an uninterrupted run on the same
            device and thread count.
        stop_after: Stop after this many timeSteps of this call (checkpointing first), e.g. to
            split a long run; the returned history has ``complete == False``.

    Returns:
        The :class:`TrainHistory`.
    """
    from tqdm.auto import tqdm

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    subsets = _subsets_from(dataset_test) if subsets is None else subsets
    dev = _device(device)
    saved = _apply_run_settings(cfg)
    try:
        learner = OfflineDQN(dataset_train, cfg, seed=seed, device=dev)
        evaluator = PrecisionEvaluator(dataset_test, subsets, reward_cfg, dev, cfg.eval_chunk)
        num_evals = cfg.num_steps // cfg.eval_every
        curves: dict[str, torch.Tensor] = {
            "precision": torch.full((num_evals,), float("nan"), dtype=torch.float64),
            "true_precision": torch.full((num_evals,), float("nan"), dtype=torch.float64),
            "class_precision": torch.full((num_evals, 3), float("nan"), dtype=torch.float64),
            "action_counts": torch.zeros((num_evals, 9), dtype=torch.int64),
        }
        best = {"step": 0, "precision": -1.0, "state": _cpu_state(learner.q_net.state_dict())}
        fingerprint = _fingerprint(dataset_train, dataset_test, cfg, seed, learner.engine)
        path = None if checkpoint_path is None else Path(checkpoint_path)
        resumed_from = 0
        if path is not None and resume and path.exists():
            ckpt = load_checkpoint(path)
            if ckpt["fingerprint"] != fingerprint:
                raise ValueError(
                    f"{path}: checkpoint of another run (config, seed or datasets differ); "
                    "delete it or pass resume=False"
                )
            learner.load_state(ckpt["learner"])
            curves = {k: v.clone() for k, v in ckpt["curves"].items()}
            best = {
                "step": int(ckpt["best_step"]),
                "precision": float(ckpt["best_precision"]),
                "state": ckpt["best_state_dict"],
            }
            resumed_from = learner.steps_done

        def checkpoint() -> None:
            if path is None:
                return
            _save_atomic(
                {
                    "format": CHECKPOINT_FORMAT,
                    "fingerprint": fingerprint,
                    "learner": learner.state(),
                    "curves": curves,
                    "best_step": best["step"],
                    "best_precision": best["precision"],
                    "best_state_dict": best["state"],
                },
                path,
            )

        end = cfg.num_steps
        if stop_after is not None:
            end = min(end, learner.steps_done + stop_after)
        started = time.perf_counter()
        bar = tqdm(
            total=cfg.num_steps, initial=learner.steps_done, disable=not progress, desc="SFDQN"
        )
        while learner.steps_done < end:
            first = learner.steps_done
            # on to the next evaluation or checkpoint (the numba engine: one call per C-window)
            k = min(
                end,
                _next_multiple(first, cfg.eval_every),
                _next_multiple(first, cfg.checkpoint_every),
            )
            learner.run(k - first)
            if k % cfg.eval_every == 0:  # every E steps: evaluate the live weights on D_test
                result = evaluator(learner.eval_net())
                row = k // cfg.eval_every - 1
                curves["precision"][row] = result["precision"]
                curves["true_precision"][row] = result["true_precision"]
                curves["class_precision"][row] = torch.tensor(result["class_precision"])
                curves["action_counts"][row] = torch.from_numpy(result["action_counts"])
                if result["precision"] > best["precision"]:
                    best = {
                        "step": k,
                        "precision": result["precision"],
                        "state": _cpu_state(learner.q_net.state_dict()),
                    }
                bar.set_postfix(precision=f"{result['precision']:.3f}", refresh=False)
            if k % cfg.checkpoint_every == 0 or k == end:
                checkpoint()
            bar.update(k - first)
        bar.close()
        elapsed = time.perf_counter() - started
        return TrainHistory(
            loss=learner.losses.cpu().numpy().astype(np.float64)[: learner.steps_done],
            eval_steps=np.arange(1, num_evals + 1, dtype=np.int64) * cfg.eval_every,
            precision=curves["precision"].numpy(),
            true_precision=curves["true_precision"].numpy(),
            class_precision=curves["class_precision"].numpy(),
            action_counts=curves["action_counts"].numpy(),
            best_step=int(best["step"]),
            best_precision=float(max(best["precision"], 0.0)),
            best_state_dict=best["state"],
            last_state_dict=_cpu_state(learner.q_net.state_dict()),
            steps_done=learner.steps_done,
            meta={
                "seed": seed,
                "config": cfg.to_dict(),
                "device": str(dev),
                "num_threads": torch.get_num_threads(),
                "engine": learner.engine,
                "torch_version": torch.__version__,
                "num_train_units": dataset_train.num_units,
                "num_test_states": evaluator.num_states,
                "resumed_from_step": resumed_from,
                "seconds_this_call": elapsed,
                "subsets": {
                    k: sorted(getattr(subsets, k)) for k in ("increase", "decrease", "unchanged")
                },
            },
        )
    finally:
        _restore_run_settings(saved)


def _next_multiple(k: int, every: int) -> int:
    """The smallest multiple of ``every`` above ``k``."""
    return (k // every + 1) * every


def measure_step_seconds(
    dataset_train: OfflineDataset,
    cfg: DQNConfig,
    *,
    steps: int,
    warmup: int,
    seed: int = 0,
    device: str = "cpu",
) -> float:
    """Mean wall time of one timeStep of Algorithm 2 (``cfg.update`` mode), in seconds.

    Runs ``warmup`` untimed steps first. Short runs never reach the point where denormals slow a
    CPU without ``flush_denormal`` (DESIGN.md); ``benchmarks/bench_train.py`` measures past it.
    """
    cfg = replace(cfg, num_steps=warmup + steps)
    saved = _apply_run_settings(cfg)
    try:
        learner = OfflineDQN(dataset_train, cfg, seed=seed, device=device)
        learner.run(warmup)
        start = time.perf_counter()
        learner.run(steps)  # as train() runs them (the numba engine: in one call)
        if learner.device.type == "cuda":
            torch.cuda.synchronize()
        return (time.perf_counter() - start) / steps
    finally:
        _restore_run_settings(saved)


def _apply_run_settings(cfg: DQNConfig) -> tuple[int, bool, Any]:
    """Set the run's thread counts and denormal flushing; return what to restore.

    ``num_threads`` caps torch's threads and those of the BLAS libraries loaded in the process
    (the compiled engine's matrix products call SciPy's OpenBLAS, loaded here first).
    """
    import scipy.linalg.cython_blas  # noqa: F401  (the BLAS sfdqn.unit_kernel calls)
    from threadpoolctl import threadpool_limits

    saved = (torch.get_num_threads(), _flushes_denormals(), None)
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
        saved = (*saved[:2], threadpool_limits(limits=cfg.num_threads, user_api="blas"))
    if cfg.flush_denormal:
        torch.set_flush_denormal(True)
    return saved


def _restore_run_settings(saved: tuple[int, bool, Any]) -> None:
    """Undo :func:`_apply_run_settings` (the settings are process-wide; numpy sees the flag)."""
    torch.set_num_threads(saved[0])
    torch.set_flush_denormal(saved[1])
    if saved[2] is not None:
        saved[2].restore_original_limits()


def _flushes_denormals() -> bool:
    """Whether the CPU currently flushes denormal floats to zero (torch has no getter)."""
    tiny = torch.tensor([1e-39], dtype=torch.float32)  # below float32's smallest normal
    return bool((tiny * 1.0).item() == 0.0)


def with_model(cfg: DQNConfig, model: str) -> DQNConfig:
    """``cfg`` with another network model (a convenience for comparisons)."""
    return replace(cfg, network=replace(cfg.network, model=model))
