"""The reference engine (``torch``): Algorithm 2's updates in plain autograd. Chapter 5.

Each timeStep is :func:`sfdqn.dqn.timestep`, the update as the algorithm box reads it: the loss
of Eq. 5 on the sampled units, its gradient by autograd, one Adam step (per unit, or once for the
minibatch). Runs on the CPU and on CUDA. The only speed-up is Adam's: :class:`FusedAdam` calls
the fused kernel that ``torch.optim.Adam(fused=True).step()`` calls, on tensor lists gathered
once (bit-identical, tested), skipping the per-step Python bookkeeping that dominates for small
networks.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

__all__ = ["AutogradEngine", "FusedAdam"]


class FusedAdam:
    """``torch.optim.Adam(fused=True)`` whose step is called on gradients directly.

    The optimiser object keeps the state (so ``state_dict`` and checkpoints are the standard
    ones); :meth:`step` calls the same fused kernel ``Adam.step`` calls.
    """

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        group = optimizer.param_groups[0]
        if len(optimizer.param_groups) != 1 or not group["fused"]:
            raise ValueError("FusedAdam needs a fused torch.optim.Adam with one parameter group")
        self.opt = optimizer
        self.params: list[nn.Parameter] = list(group["params"])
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
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        torch._foreach_add_(self.steps, 1)
        torch._fused_adam_(
            self.params,
            list(grads),
            self.exp_avgs,
            self.exp_avg_sqs,
            [],
            self.steps,
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=0.0,
            eps=group["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


class AutogradEngine:
    """The ``torch`` engine of :mod:`sfdqn.engines`: :func:`sfdqn.dqn.timestep`, step by step."""

    name = "torch"

    def __init__(self, learner: Any) -> None:
        from sfdqn.dqn import make_optimizer

        self.learner = learner
        self.optimizer = make_optimizer(list(learner.q_net.parameters()), learner.cfg)
        self.adam = FusedAdam(self.optimizer)

    def run(self, units: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The updates of the timeSteps ``units`` (k, T) with TD targets ``targets`` (k, T)."""
        from sfdqn.dqn import timestep

        learner = self.learner
        d = learner.data
        losses = torch.empty(len(units), dtype=torch.float32, device=learner.device)
        for i in range(len(units)):
            image, joints = learner.frames(d.obs_index[units[i]])
            losses[i] = timestep(
                learner.q_net, self.adam, image, joints, d.action[units[i]], targets[i], learner.cfg
            )
        return losses

    def refresh(self) -> None:
        """Re-read Adam's state tensors (after the optimiser's state was loaded)."""
        self.adam.refresh()
