"""The reference engine (``torch``): Algorithm 2's updates in plain autograd. Chapter 5.

Each timeStep is :func:`sfdqn.updates.timestep`, the update as the algorithm box reads it: the
loss of Eq. 5 on the sampled units, its gradient by autograd, one step of
``torch.optim.Adam(fused=True)`` per unit, or once for the minibatch (:class:`AdamOnGradients`).
Runs on the CPU and on CUDA. On the CPU the updates' convolutions are torch's own kernels or
oneDNN's with channels-last weights (:func:`sfdqn.engines.base.conv_backend`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn
from torch.optim.adam import adam

from sfdqn.engines.base import DataTensors, conv_backend, target_values
from sfdqn.greedy_precision import mkldnn
from sfdqn.networks import QNetwork, build_q_net
from sfdqn.updates import LearningSettings, make_optimizer, timestep

if TYPE_CHECKING:
    from sfdqn.runtime import RuntimeConfig

__all__ = ["AdamOnGradients", "AutogradEngine"]


class AdamOnGradients:
    """A ``torch.optim.Adam`` stepped with given gradients (:class:`sfdqn.updates.Optimiser`).

    :meth:`step` is ``Adam.step()``'s update: the public functional ``torch.optim.adam.adam``
    with the group's settings on the optimiser's own state tensors (``fused=True``: the same
    fused kernel, the same bits, tested), without ``Adam.step``'s per-call bookkeeping (hooks,
    the profiler, gathering the gradients from ``.grad``), which costs more than the update
    for small networks. The optimiser keeps its standard state (``state_dict``, checkpoints).
    """

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        group = optimizer.param_groups[0]
        if len(optimizer.param_groups) != 1 or group["amsgrad"] or group["differentiable"]:
            raise ValueError(
                "AdamOnGradients needs a torch.optim.Adam with one parameter group, "
                "without amsgrad or differentiable"
            )
        self.opt = optimizer
        self.params: list[nn.Parameter] = list(group["params"])

    @torch.no_grad()
    def step(self, grads: tuple[torch.Tensor, ...]) -> None:
        """One Adam step of the parameters with ``grads`` (one per parameter, in order)."""
        if len(grads) != len(self.params):
            raise ValueError(f"{len(grads)} gradients for {len(self.params)} parameters")
        group = self.opt.param_groups[0]
        state = [self.opt.state[p] for p in self.params]  # as loaded, after load_state_dict
        beta1, beta2 = group["betas"]
        adam(
            self.params,
            list(grads),
            [s["exp_avg"] for s in state],
            [s["exp_avg_sq"] for s in state],
            [],
            [s["step"] for s in state],
            amsgrad=False,
            beta1=beta1,
            beta2=beta2,
            lr=group["lr"],
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=group["maximize"],
            foreach=group["foreach"],
            capturable=group["capturable"],
            differentiable=False,
            fused=group["fused"],
            decoupled_weight_decay=group["decoupled_weight_decay"],
        )


class AutogradEngine:
    """The ``torch`` engine of :mod:`sfdqn.engines`: :func:`sfdqn.updates.timestep`, step by step.

    Built from the Q-network whose weights it updates, the learning settings, D_train on the
    device and the runtime (its convolution kernels and chunks). With oneDNN kernels the
    network's weights are laid out channels-last and evaluations read a contiguous copy.
    """

    name = "torch"
    double_q_table = False

    def __init__(
        self,
        q_net: QNetwork,
        cfg: LearningSettings,
        data: DataTensors,
        runtime: RuntimeConfig,
        device: torch.device,
    ) -> None:
        self.q_net, self.cfg, self.data, self.device = q_net, cfg, data, device
        self.eval_chunk = runtime.eval_chunk
        self.backend = conv_backend(runtime, cfg, device)
        self._eval_net: QNetwork | None = None
        if self.backend == "onednn":  # speed only (RuntimeConfig.conv_backend)
            self._eval_net = build_q_net(cfg.network).to(device).requires_grad_(False)
            self._eval_net.load_state_dict(q_net.state_dict())
            self.prepare(q_net)
        self.optimizer = make_optimizer(list(q_net.parameters()), cfg)
        self.adam = AdamOnGradients(self.optimizer)

    def prepare(self, net: QNetwork) -> QNetwork:
        """Lay out another network (Q^) for this engine's kernels: channels-last for oneDNN."""
        if self.backend == "onednn":
            net.to(memory_format=torch.channels_last)
        return net

    def run(self, units: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The updates of the timeSteps ``units`` (k, T) with TD targets ``targets`` (k, T)."""
        d = self.data
        losses = torch.empty(len(units), dtype=torch.float32, device=self.device)
        with mkldnn(self.backend == "onednn"):
            for i in range(len(units)):
                image, joints = d.frames(d.obs_index[units[i]], self.cfg.network)
                losses[i] = timestep(
                    self.q_net, self.adam, image, joints, d.action[units[i]], targets[i], self.cfg
                )
        return losses

    def greedy_actions(self, frames: torch.Tensor) -> torch.Tensor:
        """argmax_a Q(s, a; theta) (n,) of D_train's frames ``frames`` (n,), live weights."""
        with torch.no_grad(), mkldnn(self.backend == "onednn"):
            image, joints = self.data.frames(frames, self.cfg.network)
            return self.q_net.q_values(image, joints).argmax(dim=1)

    def target_values(
        self, net: QNetwork, frames: torch.Tensor, *, batched: bool = True
    ) -> torch.Tensor:
        """``Q(s, .; net)`` (n, 9) of D_train's frames, without gradients.

        ``batched``: in chunks of ``runtime.eval_chunk`` on oneDNN (a C-window's targets);
        otherwise in one pass on the updates' kernels (one timeStep's Double DQN targets).
        """
        if batched:
            return target_values(net, self.data, frames, self.eval_chunk)
        return target_values(net, self.data, frames, 0, onednn=self.backend == "onednn")

    @torch.no_grad()
    def eval_net(self) -> QNetwork:
        """The live weights theta in a network laid out for evaluation (contiguous tensors)."""
        if self._eval_net is None:
            return self.q_net
        torch._foreach_copy_(list(self._eval_net.parameters()), list(self.q_net.parameters()))
        return self._eval_net
