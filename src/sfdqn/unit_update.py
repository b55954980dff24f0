"""One gradient step on one unit, written out in NumPy: the fast per-unit path of Algorithm 2.

Algorithm 2 as written performs a gradient descent step for each of the T units of a timeStep
(chapter 5). At a batch of one unit the Q-network's arithmetic is tiny (about 0.1 M multiply-adds
for the 2-conv model, 1 M for the 10-conv one) and PyTorch's per-operation overhead (autograd
bookkeeping, dispatch, oneDNN set-up) dominates an update. This module computes the same loss
and the same gradients with a handful of NumPy calls:

- every convolution is a copy of its input's windows into a patch matrix (``im2col``) and one
  matrix product; its input gradient is the transposed convolution, again the windows (of the
  zero-spread output gradient) and one product;
- the dense layers, ReLUs and the loss of Eq. 6 (or Huber, plus the CQL penalty) by hand.

The parameters live in one flat float32 buffer; the :class:`~sfdqn.networks.QNetwork`'s
parameters are views of it, so evaluation, target syncs and checkpoints see every update. Adam
runs as PyTorch's fused kernel on the flat buffer. Gradients agree with autograd to float32
rounding (``tests/test_unit_update.py``).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray
from torch import nn

from sfdqn.networks import IMAGE_SHAPE, ConvSpec, QNetwork, conv_specs

__all__ = ["FlatParameters", "UnitGradient", "input_standardisation"]


class _Conv:
    """One convolution on a (H, W, C) map, with its zero-padded work buffers.

    The maps are stored row-major as (H, W, C), so the ``k`` entries of a kernel row over all
    channels are ``k C`` contiguous floats. Forward, the padded input's windows are gathered,
    ``k`` such runs each, into the patch matrix (``im2col``, columns in (i, j, c) order) and
    multiplied by the weight laid out to match. Backward, the output gradient is spread
    with ``stride - 1`` zeros between entries and padded by ``k - 1 - padding`` (plus the rows
    and columns no forward window reached); its windows times the flipped kernel give the input
    gradient: the transposed convolution.
    """

    def __init__(self, spec: ConvSpec, height: int, width: int, channels: int) -> None:
        k, s, p = spec.kernel, spec.stride, spec.padding
        if p > k - 1:
            raise ValueError(f"padding {p} > kernel - 1 = {k - 1} is not supported")
        self.k, self.s, self.p, self.q = k, s, p, k - 1 - p
        self.c_in, self.c_out = channels, spec.out_channels
        self.h_in, self.w_in = height, width
        self.h_out, self.w_out = (height + 2 * p - k) // s + 1, (width + 2 * p - k) // s + 1
        self.inp = np.zeros((height + 2 * p, (width + 2 * p) * channels), dtype=np.float32)
        rest_h = height - ((self.h_out - 1) * s + k - 2 * p)  # rows no forward window reached
        rest_w = width - ((self.w_out - 1) * s + k - 2 * p)
        grad_h = (self.h_out - 1) * s + 1 + 2 * self.q + rest_h
        grad_w = (self.w_out - 1) * s + 1 + 2 * self.q + rest_w
        self.grad = np.zeros((grad_h, grad_w, self.c_out), dtype=np.float32)
        # row r of a runs view: the k C (k O) floats from element r C (r O) of the flat buffer
        self.inp_runs = _runs(self.inp.reshape(-1), k * channels, channels)
        self.grad_runs = _runs(self.grad.reshape(-1), k * self.c_out, self.c_out)
        wp = width + 2 * p
        oy, ox, i = np.ix_(np.arange(self.h_out), np.arange(self.w_out), np.arange(k))
        self.inp_index = ((oy * s + i) * wp + ox * s).reshape(-1, k)
        y, x, i = np.ix_(np.arange(height), np.arange(width), np.arange(k))
        self.grad_index = ((y + i) * grad_w + x).reshape(-1, k)

    def patches(self, h: NDArray[np.float32]) -> NDArray[np.float32]:
        """im2col of the map ``h`` (H W C,): shape (H_out W_out, k k C)."""
        p, c = self.p, self.c_in
        self.inp[p : p + self.h_in, p * c : (p + self.w_in) * c] = h.reshape(self.h_in, -1)
        return np.take(self.inp_runs, self.inp_index, axis=0).reshape(len(self.inp_index), -1)

    def matrix(self, weight: NDArray[np.float32]) -> NDArray[np.float32]:
        """The (O, C, k, k) weight as (O, k k C), the column order of :meth:`patches`."""
        return weight.transpose(0, 2, 3, 1).reshape(self.c_out, -1)

    def weight_gradient(
        self, d_out: NDArray[np.float32], cols: NDArray[np.float32], out: NDArray[np.float32]
    ) -> None:
        """Write dL/d(weight) (O, C, k, k) into ``out`` from dL/d(output) and the patches."""
        grad = d_out.T @ cols  # (O, k k C)
        out[...] = grad.reshape(self.c_out, self.k, self.k, self.c_in).transpose(0, 3, 1, 2)

    def input_gradient(
        self, d_out: NDArray[np.float32], weight: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """dL/d(input) (H W, C) from dL/d(output) (H_out W_out, O) and the (O, C, k, k) weight."""
        q, s, o = self.q, self.s, self.c_out
        span_h, span_w = (self.h_out - 1) * s + 1, (self.w_out - 1) * s + 1
        self.grad[q : q + span_h : s, q : q + span_w : s] = d_out.reshape(self.h_out, self.w_out, o)
        windows = np.take(self.grad_runs, self.grad_index, axis=0)  # (H W, k, k O)
        # M[(i', j', o), c] = weight[o, c, k-1-i', k-1-j']
        flipped = weight[:, :, ::-1, ::-1].transpose(2, 3, 0, 1).reshape(-1, self.c_in)
        return windows.reshape(len(self.grad_index), -1) @ flipped


def _runs(flat: NDArray[np.float32], length: int, step: int) -> NDArray[np.float32]:
    """Read-only overlapping view: row r is ``flat[r * step : r * step + length]``."""
    rows = (flat.size - length) // step + 1
    return as_strided(flat, shape=(rows, length), strides=(step * 4, 4), writeable=False)


def _convs(model: str) -> tuple[list[_Conv], tuple[int, int, int]]:
    """The convolutions of ``model`` and the (H, W, C) of the last feature map."""
    height, width, channels = *IMAGE_SHAPE, 1
    convs = []
    for spec in conv_specs(model):
        conv = _Conv(spec, height, width, channels)
        convs.append(conv)
        height, width, channels = conv.h_out, conv.w_out, conv.c_out
    return convs, (height, width, channels)


def input_standardisation(
    net: QNetwork,
) -> tuple[NDArray[np.float32], float, NDArray[np.float32], NDArray[np.float32]]:
    """The centring and scaling of :meth:`QNetwork.q_values` as NumPy values.

    Returns the mean image (flat, zeros without ``center_images``), the image gain, the joint
    means and the joint gains (1, zeros and ones without ``standardize_inputs``).
    """
    cfg = net.cfg
    mean = net.image_mean.detach().numpy().reshape(-1).astype(np.float32)
    joint_mean = net.joint_mean.detach().numpy().astype(np.float32)
    joint_gain = net.joint_gain.detach().numpy().astype(np.float32)
    if not cfg.center_images:
        mean = np.zeros_like(mean)
    if not cfg.standardize_inputs:
        return mean, 1.0, np.zeros_like(joint_mean), np.ones_like(joint_gain)
    return mean, float(net.image_gain.item()), joint_mean, joint_gain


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
        self.convs, (height, width, channels) = _convs(net.cfg.model)
        self.feature_shape = (height * width, channels)
        self.mean, image_gain, self.joint_mean, self.joint_gain = input_standardisation(net)
        self.image_gain = np.float32(image_gain)
        self.flat = flat
        self.loss, self.huber_delta, self.cql_alpha = loss, float(huber_delta), float(cql_alpha)

    def __call__(
        self, image: NDArray[np.float32], joints: NDArray[np.float32], action: int, target: float
    ) -> float:
        """The loss of the unit; its gradient is left in ``self.flat.grad_np``."""
        p, g = self.flat.views, self.flat.grad_views
        n_conv = len(self.convs)
        h = image.reshape(-1) - self.mean
        if self.image_gain != 1.0:
            h *= self.image_gain
        joints = (joints - self.joint_mean) * self.joint_gain
        cache = []
        for n, conv in enumerate(self.convs):  # forward: im2col, product, bias, ReLU
            cols = conv.patches(h)
            out = cols @ conv.matrix(p[2 * n]).T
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
            conv = self.convs[n]
            cols, out = cache[n]
            d_out = d_h * (out > 0)
            conv.weight_gradient(d_out, cols, g[2 * n])
            d_out.sum(axis=0, out=g[2 * n + 1])
            if n:  # the input gradient: a transposed convolution
                d_h = conv.input_gradient(d_out, p[2 * n])
        return loss
