"""The update of Algorithm 2's inner loop in plain autograd: Eq. 5 and one gradient step. Chapter 5.

The reference every engine (:mod:`sfdqn.engines`) is checked against. :mod:`sfdqn.dqn` drives
these functions (and re-exports them); the engines import them from here, so neither side
imports the other.

- :func:`td_target`: ``y^ = max_a' Q^(s', a'; theta^-)`` and Eq. 5's target ``r + gamma y^``
  (:func:`bootstrap`);
- :func:`td_loss`: ``L = (r + gamma y^ - y)^2`` with ``y = Q(s, a; theta)`` (Eq. 5);
- :func:`gradient_step`: one gradient descent step on ``L`` with Adam;
- :func:`timestep`: the T steps of one timeStep (``per_unit``), or one on their mean
  (``minibatch``).
"""

from __future__ import annotations

from typing import Protocol

import torch
from torch import nn

from sfdqn.networks import NetworkConfig, QNetwork

__all__ = [
    "LearningSettings",
    "Optimiser",
    "bootstrap",
    "gradient_step",
    "make_optimizer",
    "td_loss",
    "td_target",
    "timestep",
]


class LearningSettings(Protocol):
    """The learning choices an update reads; :class:`sfdqn.dqn.DQNConfig` is one.

    Attributes:
        update: ``per_unit`` (one gradient step per unit) or ``minibatch``.
        loss: ``squared`` (Eq. 5) or ``huber``.
        huber_delta: Huber loss threshold.
        cql_alpha: Weight of the CQL penalty (0: off).
        lr: Adam's learning rate.
        adam_beta1: Adam's first-moment decay.
        adam_beta2: Adam's second-moment decay.
        adam_eps: Adam's epsilon.
        network: The Q-network's config (its input scales).
    """

    update: str
    loss: str
    huber_delta: float
    cql_alpha: float
    lr: float
    adam_beta1: float
    adam_beta2: float
    adam_eps: float
    network: NetworkConfig


def bootstrap(
    reward: torch.Tensor, not_terminal: torch.Tensor, next_q: torch.Tensor, gamma: float
) -> torch.Tensor:
    """Eq. 5's target ``r + gamma * y^`` from ``y^`` (``next_q``); ``r`` where s' is terminal."""
    return reward + gamma * not_terminal * next_q


def td_target(
    target_net: QNetwork,
    reward: torch.Tensor,
    next_image: torch.Tensor,
    next_joints: torch.Tensor,
    not_terminal: torch.Tensor,
    gamma: float,
    online_net: QNetwork | None = None,
) -> torch.Tensor:
    """The Q-learning target of Eq. 5: ``r + gamma * max_a' Q^(s', a'; theta^-)``.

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
        online_net: Q with weights theta, for Double DQN targets; None for Eq. 5's max.
    """
    with torch.no_grad():
        target_q = target_net.q_values(next_image, next_joints)
        if online_net is None:
            next_q = target_q.amax(dim=1)  # max_a' Q^(s', a')
        else:
            best = online_net.q_values(next_image, next_joints).argmax(dim=1, keepdim=True)
            next_q = target_q.gather(1, best).squeeze(1)  # Q^(s', argmax_a' Q(s', a'))
        return bootstrap(reward, not_terminal, next_q, gamma)


def td_loss(
    q_net: QNetwork,
    obs_image: torch.Tensor,
    obs_joints: torch.Tensor,
    action: torch.Tensor,
    target: torch.Tensor,
    cfg: LearningSettings,
) -> torch.Tensor:
    """Eq. 5: the mean over the units of ``(y_target - Q(s, a; theta))^2`` (or Huber).

    With ``cfg.cql_alpha > 0`` the CQL(H) penalty ``alpha * mean(logsumexp_a Q(s, a) - Q(s, a))``
    is added.
    """
    all_q = q_net.q_values(obs_image, obs_joints)
    q = all_q.gather(1, action.unsqueeze(1)).squeeze(1)  # y = Q(s, a; theta)
    if cfg.loss == "huber":
        loss = nn.functional.smooth_l1_loss(q, target, beta=cfg.huber_delta)
    else:
        loss = (target - q).square().mean()
    if cfg.cql_alpha > 0.0:
        loss = loss + cfg.cql_alpha * (torch.logsumexp(all_q, dim=1) - q).mean()
    return loss


class Optimiser(Protocol):
    """Anything that takes one step of the parameters from their gradients (Adam here)."""

    def step(self, grads: tuple[torch.Tensor, ...]) -> None:
        """Update the parameters with ``grads``, one per parameter, in order."""
        ...


def make_optimizer(params: list[nn.Parameter], cfg: LearningSettings) -> torch.optim.Adam:
    """Adam with ``cfg``'s settings (fused), its state set up as its first step would."""
    opt = torch.optim.Adam(
        params, lr=cfg.lr, betas=(cfg.adam_beta1, cfg.adam_beta2), eps=cfg.adam_eps, fused=True
    )
    for p in params:
        opt.state[p] = {
            "step": torch.zeros((), dtype=torch.float32, device=p.device),
            "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
            "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format),
        }
    return opt


def gradient_step(
    q_net: QNetwork,
    adam: Optimiser,
    image: torch.Tensor,
    joints: torch.Tensor,
    action: torch.Tensor,
    target: torch.Tensor,
    cfg: LearningSettings,
) -> torch.Tensor:
    """One gradient descent step on the loss of Eq. 5 over the given units; returns the loss."""
    loss = td_loss(q_net, image, joints, action, target, cfg)
    adam.step(torch.autograd.grad(loss, list(q_net.parameters())))
    return loss.detach()


def timestep(
    q_net: QNetwork,
    adam: Optimiser,
    image: torch.Tensor,
    joints: torch.Tensor,
    action: torch.Tensor,
    target: torch.Tensor,
    cfg: LearningSettings,
) -> torch.Tensor:
    """The update of one timeStep on its T sampled units; returns their mean loss.

    ``per_unit``: for t = 1..T, one gradient step on unit t with the weights left by unit t-1
    (Algorithm 2's inner loop). ``minibatch``: one step on the mean loss of the T units.
    """
    if cfg.update == "minibatch":
        return gradient_step(q_net, adam, image, joints, action, target, cfg)
    total = torch.zeros((), device=target.device)
    for t in range(len(target)):
        unit = slice(t, t + 1)
        total += gradient_step(
            q_net, adam, image[unit], joints[unit], action[unit], target[unit], cfg
        )
    return total / len(target)
