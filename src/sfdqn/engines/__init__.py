"""How Algorithm 2's updates run fast, behind one seam. Chapter 5.

:mod:`sfdqn.dqn` says *what* a timeStep computes (the TD targets and loss of Eq. 5 of
:mod:`sfdqn.updates`, one gradient step per unit or per minibatch, Adam); an engine says *how*:
it runs the updates of k timeSteps of one C-window, whose sampled units and TD targets the
learner hands it, and returns their losses. It also gives the learner the forward passes the
targets need (the target network's values, Double DQN's online choice) and the network
evaluations read. d3rlpy's split of an algorithm from its implementation is the model.

An engine is built from what it needs (:func:`make_engine`): the Q-network whose weights it
updates, the learning settings, D_train on the device (:class:`~sfdqn.engines.base.DataTensors`)
and the runtime; it imports nothing from :mod:`sfdqn.dqn`. The kernel choices (oneDNN,
channels-last weights) are the engines' (:func:`sfdqn.engines.base.conv_backend`).

- :class:`~sfdqn.engines.autograd.AutogradEngine` (``torch``): the reference, plain autograd
  and ``torch.optim.Adam(fused=True)``; the only engine on CUDA.
- :class:`~sfdqn.engines.compiled.CompiledEngine` (``numba``): the per-unit step (or the
  minibatch's mean gradient), its gradient and Adam compiled with Numba, all the timeSteps of a
  window in one call; the CPU default.

Every engine is checked against the reference, loss by loss and weight by weight, in
``tests/test_engines.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import torch

    from sfdqn.engines.base import DataTensors
    from sfdqn.networks import QNetwork
    from sfdqn.runtime import RuntimeConfig
    from sfdqn.updates import LearningSettings

__all__ = [
    "DOUBLE_Q_VERSIONS",
    "ENGINE_VERSIONS",
    "Engine",
    "engine_version",
    "make_engine",
    "resolve_engine",
]

ENGINE_VERSIONS: dict[str, str] = {"torch": "1", "numba": "1"}
"""Version of each engine's arithmetic; bump it when a change moves the low digits of the weights
(stored runs are keyed by it, so they retrain)."""

DOUBLE_Q_VERSIONS: dict[str, str] = {"torch": "1", "numba": "2"}
"""Version of each engine's Double DQN targets. numba 2: the online argmax is the compiled
forward pass and the target network's values come from one table per C-window."""


class Engine(Protocol):
    """Everything :class:`~sfdqn.dqn.OfflineDQN` asks of an engine.

    Attributes:
        name: ``torch`` or ``numba``.
        backend: The updates' convolution kernels: ``native`` or ``onednn``.
        optimizer: The ``torch.optim.Adam`` whose state the engine updates (checkpoints save
            its standard ``state_dict``).
        double_q_table: Where Double DQN's ``Q^(s', .; theta^-)`` comes from: one table per
            C-window (:meth:`target_values` of its units, at its first step) or each timeStep's
            own pass (``batched=False``). Part of the engine's arithmetic
            (:data:`DOUBLE_Q_VERSIONS`).
    """

    name: str
    backend: str
    optimizer: torch.optim.Adam
    double_q_table: bool

    def prepare(self, net: QNetwork) -> QNetwork:
        """Lay out another network of these weights (Q^) for the engine's kernels; returns it."""
        ...

    def run(self, units: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The updates of len(units) timeSteps of one C-window.

        Args:
            units: (k, T) int64 indices of the units sampled for each timeStep.
            targets: (k, T) float32 TD targets of those units (theta^- fixed in the window).

        Returns:
            (k,) float32: the mean loss of the T units of each timeStep.
        """
        ...

    def greedy_actions(self, frames: torch.Tensor) -> torch.Tensor:
        """argmax_a Q(s, a; theta) (n,) of D_train's frames (n,), live weights (Double DQN)."""
        ...

    def target_values(
        self, net: QNetwork, frames: torch.Tensor, *, batched: bool = True
    ) -> torch.Tensor:
        """``Q(s, .; net)`` (n, 9) of D_train's frames (n,), without gradients.

        ``batched``: in chunks of ``RuntimeConfig.eval_chunk`` on oneDNN, as a C-window's
        targets are computed; otherwise in one pass on the updates' kernels.
        """
        ...

    def eval_net(self) -> QNetwork:
        """The live weights theta in a network laid out for evaluation."""
        ...


def resolve_engine(
    update: str, runtime: RuntimeConfig, device: Any = "cpu", model: str = "shallow"
) -> str:
    """The engine ``runtime.engine`` asks for, for ``update`` updates of ``model`` on ``device``.

    ``auto`` takes ``numba`` on the CPU, but for minibatch updates of ``shallow_literal``: its
    stride-1 convolutions over the full 48x64 map run faster as oneDNN's batched kernels
    (measured 17 against 40 ms per timeStep on one core); ``torch`` on CUDA.

    Raises:
        ValueError: ``numba`` on a GPU.
    """
    import torch

    kind = torch.device(device).type
    if runtime.engine == "numba":
        if kind != "cpu":
            raise ValueError("engine='numba' runs on the CPU only: use engine='torch' on CUDA")
        return "numba"
    if runtime.engine == "torch" or kind != "cpu":
        return "torch"
    return "torch" if update == "minibatch" and model == "shallow_literal" else "numba"


def engine_version(name: str, double_q: bool = False) -> str:
    """``name@version`` of an engine's arithmetic, for the keys of stored runs.

    With ``double_q``, the version of its Double DQN targets follows (:data:`DOUBLE_Q_VERSIONS`).
    """
    if name not in ENGINE_VERSIONS:
        raise ValueError(f"unknown engine {name!r}: choose one of {sorted(ENGINE_VERSIONS)}")
    version = f"{name}@{ENGINE_VERSIONS[name]}"
    return f"{version}+double_q@{DOUBLE_Q_VERSIONS[name]}" if double_q else version


def make_engine(
    name: str,
    q_net: QNetwork,
    cfg: LearningSettings,
    data: DataTensors,
    runtime: RuntimeConfig | None = None,
) -> Engine:
    """Build engine ``name`` for ``q_net`` on ``data``'s device (imports it lazily).

    Args:
        name: ``torch`` or ``numba`` (:func:`resolve_engine`).
        q_net: The Q-network whose weights the engine updates (the compiled engine makes its
            parameters views of one flat buffer; oneDNN kernels lay them out channels-last).
        cfg: The learning settings (:class:`sfdqn.dqn.DQNConfig`).
        data: D_train on the device the engine runs on.
        runtime: Kernels and chunks; the defaults without it.
    """
    from sfdqn.runtime import RuntimeConfig

    if name not in ENGINE_VERSIONS:
        raise ValueError(f"unknown engine {name!r}: choose one of {sorted(ENGINE_VERSIONS)}")
    runtime = RuntimeConfig() if runtime is None else runtime
    if name == "torch":
        from sfdqn.engines.autograd import AutogradEngine

        return AutogradEngine(q_net, cfg, data, runtime, data.device)
    from sfdqn.engines.compiled import CompiledEngine

    return CompiledEngine(q_net, cfg, data, runtime, data.device)
