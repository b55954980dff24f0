"""One gradient step on one unit, written out in NumPy: the fast per-unit path of Algorithm 2.

Algorithm 2 as written performs a gradient descent step for each of the T units of a timeStep
(chapter 5). At a batch of one unit the Q-network's arithmetic is tiny (about 0.1 M multiply-adds
for the 2-conv model, 1 M for the 10-conv one) and PyTorch's per-operation overhead (autograd
bookkeeping, dispatch, oneDNN set-up) dominates an update. This module computes the same loss
and the same gradients with a handful of NumPy calls:

- every convolution is a gather of its input patches into a matrix (``im2col``, with a zero
  slot for the padding) and one matrix product; its input gradient is the transposed
  convolution, again a gather (of the output gradient) and one product;
- the dense layers, ReLUs and the loss of Eq. 6 (or Huber, plus the CQL penalty) by hand.

The parameters live in one flat float32 buffer; the :class:`~sfdqn.networks.QNetwork`'s
parameters are views of it, so evaluation, target syncs and checkpoints see every update. Adam
runs as PyTorch's fused kernel on the flat buffer. Gradients agree with autograd to float32
rounding (``tests/test_unit_update.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from sfdqn.networks import IMAGE_SHAPE, QNetwork, conv_specs

__all__ = ["FlatParameters", "UnitGradient"]


@dataclass(frozen=True)
class _ConvPlan:
    """Gather indices of one convolution on a (H, W, C) input flattened row-major."""

    forward: NDArray[np.intp]  # (L, C k k): input element of each patch entry, or the zero slot
    backward: NDArray[np.intp]  # (H W, k k O): output-gradient element feeding each input
    pad_forward: bool  # some patch entries read the zero slot
    pad_backward: bool
    out_channels: int
    in_channels: int


def _conv_plans(model: str) -> tuple[list[_ConvPlan], tuple[int, int, int]]:
    """The plans of ``model``'s convolutions and the (H, W, C) of the last feature map."""
    height, width, channels = *IMAGE_SHAPE, 1
    plans = []
    for spec in conv_specs(model):
        k, s, p, o = spec.kernel, spec.stride, spec.padding, spec.out_channels
        h_out, w_out = (height + 2 * p - k) // s + 1, (width + 2 * p - k) // s + 1
        oy, ox, c, i, j = np.ix_(
            np.arange(h_out), np.arange(w_out), np.arange(channels), np.arange(k), np.arange(k)
        )
        y, x = oy * s - p + i, ox * s - p + j
        inside = (y >= 0) & (y < height) & (x >= 0) & (x < width)
        at = (np.clip(y, 0, height - 1) * width + np.clip(x, 0, width - 1)) * channels + c
        forward = np.where(inside, at, height * width * channels).reshape(h_out * w_out, -1)
        # input (y, x) receives from output (oy, ox) = ((y + p - i) / s, (x + p - j) / s)
        yy, xx, ii, jj, oo = np.ix_(
            np.arange(height), np.arange(width), np.arange(k), np.arange(k), np.arange(o)
        )
        ny, nx = yy + p - ii, xx + p - jj
        hit = (ny % s == 0) & (ny >= 0) & (ny // s < h_out) & (nx % s == 0) & (nx >= 0)
        hit = hit & (nx // s < w_out)
        src = ((ny // s) * w_out + nx // s) * o + oo
        backward = np.where(hit, src, h_out * w_out * o)
        backward = np.broadcast_to(backward, (height, width, k, k, o)).reshape(height * width, -1)
        plans.append(
            _ConvPlan(
                forward=np.ascontiguousarray(forward, dtype=np.intp),
                backward=np.ascontiguousarray(backward, dtype=np.intp),
                pad_forward=bool((forward == height * width * channels).any()),
                pad_backward=bool((backward == h_out * w_out * o).any()),
                out_channels=o,
                in_channels=channels,
            )
        )
        height, width, channels = h_out, w_out, o
    return plans, (height, width, channels)


class FlatParameters:
    """The Q-network's parameters as views of one flat float32 buffer (CPU only).

    Attributes:
        flat: The buffer as an ``nn.Parameter`` (what Adam updates), shape (P,).
        grad: Its gradient buffer, a tensor sharing memory with :attr:`grad_np`.
        theta: ``flat`` as a NumPy array (the same memory).
        views: One NumPy view per parameter, in ``net.parameters()`` order.
        grad_views: The matching views of the gradient buffer.
    """

    def __init__(self, net: nn.Module) -> None:
        params = list(net.parameters())
        if any(p.device.type != "cpu" or p.dtype != torch.float32 for p in params):
            raise ValueError("FlatParameters needs float32 parameters on the CPU")
        sizes = [p.numel() for p in params]
        self.theta = np.empty(sum(sizes), dtype=np.float32)
        self.grad_np = np.zeros_like(self.theta)
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.views: list[NDArray[np.float32]] = []
        self.grad_views: list[NDArray[np.float32]] = []
        with torch.no_grad():
            for p, a, b in zip(params, offsets[:-1], offsets[1:], strict=True):
                view = self.theta[a:b].reshape(tuple(p.shape))
                view[...] = p.detach().numpy()
                p.data = torch.from_numpy(view)  # the module now reads the flat buffer
                self.views.append(view)
                self.grad_views.append(self.grad_np[a:b].reshape(tuple(p.shape)))
        self.flat = nn.Parameter(torch.from_numpy(self.theta))
        self.grad = torch.from_numpy(self.grad_np)


class UnitGradient:
    """Loss of one unit and its gradient with respect to a :class:`QNetwork`'s parameters.

    Call it with the unit's scaled image (48 x 64 floats, as :meth:`QNetwork.prepare` gives),
    joints (10,), action and TD target; it writes the gradient into ``flat.grad_np`` and returns
    the loss. The loss is Eq. 6's squared TD error, or Huber with ``huber_delta``, plus
    ``cql_alpha * (logsumexp_a Q(s, a) - Q(s, a_data))``, as in :func:`sfdqn.dqn.td_loss`.
    """

    def __init__(
        self,
        net: QNetwork,
        flat: FlatParameters,
        *,
        loss: str = "squared",
        huber_delta: float = 1.0,
        cql_alpha: float = 0.0,
    ) -> None:
        if loss not in ("squared", "huber"):
            raise ValueError(f"unknown loss {loss!r}: choose squared or huber")
        self.plans, (height, width, channels) = _conv_plans(net.cfg.model)
        self.feature_shape = (height * width, channels)
        mean = net.image_mean.detach().numpy().reshape(-1).astype(np.float32)
        self.mean = mean if net.cfg.center_images else np.zeros_like(mean)
        self.flat = flat
        self.loss, self.huber_delta, self.cql_alpha = loss, float(huber_delta), float(cql_alpha)
        self._zero = np.zeros(1, dtype=np.float32)

    def __call__(
        self, image: NDArray[np.float32], joints: NDArray[np.float32], action: int, target: float
    ) -> float:
        """The loss of the unit; its gradient is left in ``self.flat.grad_np``."""
        p, g = self.flat.views, self.flat.grad_views
        n_conv = len(self.plans)
        h = image.reshape(-1) - self.mean
        cache = []
        for n, plan in enumerate(self.plans):  # forward: im2col, product, bias, ReLU
            inp = np.concatenate([h, self._zero]) if plan.pad_forward else h
            cols = inp[plan.forward]
            out = cols @ p[2 * n].reshape(plan.out_channels, -1).T
            out += p[2 * n + 1]
            np.maximum(out, 0.0, out=out)
            cache.append((cols, out))
            h = out.reshape(-1)
        spatial, channels = self.feature_shape
        feature = h.reshape(spatial, channels).T.reshape(-1)  # torch's Flatten order (c, y, x)
        k = 2 * n_conv
        w_j, b_j, w_1, b_1, w_2, b_2 = p[k : k + 6]
        z_j = w_j @ joints + b_j
        np.maximum(z_j, 0.0, out=z_j)
        merged = np.concatenate([feature, z_j])
        z_1 = w_1 @ merged + b_1
        np.maximum(z_1, 0.0, out=z_1)
        q = w_2 @ z_1 + b_2
        # the loss and dL/dQ(s, .)
        err = float(q[action]) - float(target)
        dq = np.zeros_like(q)
        if self.loss == "squared":
            loss = err * err
            dq[action] = 2.0 * err
        elif abs(err) < self.huber_delta:
            loss = 0.5 * err * err / self.huber_delta
            dq[action] = err / self.huber_delta
        else:
            loss = abs(err) - 0.5 * self.huber_delta
            dq[action] = math.copysign(1.0, err)
        if self.cql_alpha > 0.0:
            top = float(q.max())
            e = np.exp(q - top)
            loss += self.cql_alpha * (top + math.log(float(e.sum())) - float(q[action]))
            dq += self.cql_alpha * (e / e.sum())
            dq[action] -= self.cql_alpha
        # backward through the dense layers
        np.outer(dq, z_1, out=g[k + 4])
        g[k + 5][...] = dq
        d_1 = (dq @ w_2) * (z_1 > 0)
        np.outer(d_1, merged, out=g[k + 2])
        g[k + 3][...] = d_1
        d_merged = d_1 @ w_1
        d_j = d_merged[feature.size :] * (z_j > 0)
        np.outer(d_j, joints, out=g[k])
        g[k + 1][...] = d_j
        d_h = d_merged[: feature.size].reshape(channels, spatial).T  # (L, C)
        for n in range(n_conv - 1, -1, -1):  # backward through the convolutions
            plan = self.plans[n]
            cols, out = cache[n]
            d_out = d_h * (out > 0)
            np.matmul(d_out.T, cols, out=g[2 * n].reshape(plan.out_channels, -1))
            d_out.sum(axis=0, out=g[2 * n + 1])
            if n:  # the input gradient: a transposed convolution
                w_t = p[2 * n].transpose(2, 3, 0, 1).reshape(-1, plan.in_channels)
                flat = d_out.reshape(-1)
                src = np.concatenate([flat, self._zero]) if plan.pad_backward else flat
                d_h = src[plan.backward] @ w_t
        return loss
