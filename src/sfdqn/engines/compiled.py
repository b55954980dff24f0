"""The compiled engine (``numba``): a C-window of Algorithm 2's timeSteps in one call. Chapter 5.

Algorithm 2 as written performs a gradient descent step for each of the T units of a timeStep.
At one unit the Q-network's arithmetic is tiny (about 0.4 M multiply-adds, forward and backward,
for the 2-conv model) and PyTorch's per-operation overhead dominates an autograd update. This
module compiles the same step, the loss of Eq. 5 (or Huber, plus the CQL penalty), its gradient
and the Adam update, with Numba, and runs all the timeSteps of a C-window (whose TD targets are
fixed) in one call. The minibatch reading (one step per timeStep on the mean loss of its T
units) runs the same unit gradients at fixed weights and one Adam step on their mean.

- maps are stored (C, H, W) as in PyTorch, each layer's input inside a zero border of its
  padding, so the last map is already in ``Flatten`` order and no window needs a bounds check;
- a convolution copies its input's windows into a patch matrix (``im2col``, rows in the
  (c, i, j) order of PyTorch's (O, C, k, k) weight, one column per output pixel) and multiplies
  it by the weight matrix (BLAS ``sgemm`` through NumPy's ``dot``); backward, the weight
  gradient is the output gradient times the patches, and the input gradient the weight times
  the output gradient, added back onto the windows (``col2im``);
- Adam is PyTorch's update (``exp_avg`` by ``lerp``, bias corrections from the step count, equal
  to float32 rounding) on the optimiser's own state tensors, so checkpoints and resumes are
  those of ``torch.optim``.

The loss, the input standardisation and Adam are written here a second time, in compiled form;
:func:`sfdqn.updates.td_loss`, :meth:`sfdqn.networks.QNetwork.q_values` and ``torch.optim.Adam`` are
the reference, and ``tests/test_engines.py`` checks this engine against them. Loops may sum in
any order (``fastmath`` reassociation, which lets the compiler use vector instructions): the
gradients agree with autograd to float32 rounding and a run gives the same bytes every time on
one machine.

The code is compiled on first use and cached beside this file (about 10 s, once).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

import numba
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from sfdqn.actions import NUM_ACTIONS
from sfdqn.dataset import IMAGE_SHAPE, NUM_JOINT_FEATURES
from sfdqn.engines.base import DataTensors, target_values
from sfdqn.networks import ConvSpec, QNetwork, conv_specs
from sfdqn.updates import LearningSettings, make_optimizer

if TYPE_CHECKING:
    from sfdqn.runtime import RuntimeConfig

__all__ = ["CompiledEngine", "FlatParameters", "UnitKernel"]

_FASTMATH = {"reassoc", "contract"}
"""Sums in any order and fused multiply-adds, so loops vectorise; no other unsafe math."""

_CACHE = os.environ.get("SFDQN_KERNEL_CACHE", "1") != "0"
"""Cache the compiled code beside this file (``SFDQN_KERNEL_CACHE=0`` recompiles each run)."""

_LOSSES = {"squared": 0, "huber": 1}

# columns of the int64 table of the convolutions (one row per layer)
(
    _K,  # kernel
    _S,  # stride
    _P,  # padding
    _CI,  # input channels, height, width (unpadded)
    _HI,
    _WI,
    _CO,  # output channels, height, width
    _HO,
    _WO,
    _W,  # offsets of the weight and bias in the flat parameters
    _B,
    _IN,  # scratch offsets: padded input map, output map, patches, output gradient
    _OUT,
    _COLS,
    _DOUT,
    _NEXT,  # the next layer's padded input map (-1 for the last layer)
) = range(16)
# entries of the int64 vector of the dense layers
(
    _F,  # image features, joint units, hidden units, actions
    _J,
    _H,
    _A,
    _WJ,  # offsets in the flat parameters
    _BJ,
    _W1,
    _B1,
    _W2,
    _B2,
    _MERGED,  # scratch offsets
    _JOINTS,
    _Z1,
    _Q,
    _DQ,
    _D1,
    _DMERGED,
    _DCOLS,
    _DPAD,
    _WIDE,  # the outputs (or their gradient) in the patch columns' layout
) = range(20)

_JIT = {"cache": _CACHE, "fastmath": _FASTMATH, "error_model": "numpy"}
"""``error_model='numpy'``: no division-by-zero checks, which would stop vectorisation."""


@numba.njit(**_JIT)
def _row_width(st, wp, wo):  # type: ignore[no-untyped-def]
    """Patch columns per output row: the padded width ``wp`` for stride 1, else ``wo``.

    With stride 1 a window row is then one contiguous run of the padded map; the ``wp - wo``
    extra columns of each output row are computed and never used.
    """
    return wp if st == 1 else wo


@numba.njit(**_JIT)
def _im2col(x, ci, hp, wp, k, st, ho, wo, cols):  # type: ignore[no-untyped-def]
    """cols[(c, i, j), (oy, ox)] = x[c, oy st + i, ox st + j] of the padded (ci, hp, wp) map.

    With stride 1 a patch row is ``ho * wp`` consecutive floats of ``x`` (which needs k - 1
    floats of slack after the map); columns ox >= wo of each output row are not outputs.
    """
    rw = _row_width(st, wp, wo)
    nl = ho * rw
    for c in range(ci):
        for i in range(k):
            for j in range(k):
                row = ((c * k + i) * k + j) * nl
                if st == 1:
                    src = (c * hp + i) * wp + j
                    for px in range(nl):
                        cols[row + px] = x[src + px]
                    continue
                for oy in range(ho):
                    dst = row + oy * wo
                    src = (c * hp + oy * st + i) * wp + j
                    for ox in range(wo):
                        cols[dst + ox] = x[src + ox * st]


@numba.njit(**_JIT)
def _col2im(d_cols, ci, hp, wp, k, st, ho, wo, d_x):  # type: ignore[no-untyped-def]
    """The adjoint of :func:`_im2col`: d_x[c, y, x] (padded) = the sum over its windows.

    The columns that are not outputs must hold zeros (they are added to the slack or to
    other windows' places).
    """
    rw = _row_width(st, wp, wo)
    nl = ho * rw
    d_x[:] = np.float32(0.0)
    for c in range(ci):
        for i in range(k):
            for j in range(k):
                row = ((c * k + i) * k + j) * nl
                if st == 1:
                    dst = (c * hp + i) * wp + j
                    for px in range(nl):
                        d_x[dst + px] += d_cols[row + px]
                    continue
                for oy in range(ho):
                    src = row + oy * wo
                    dst = (c * hp + oy * st + i) * wp + j
                    for ox in range(wo):
                        d_x[dst + ox * st] += d_cols[src + ox]


@numba.njit(**_JIT)
def _forward(theta, conv, dense, s):  # type: ignore[no-untyped-def]
    """Q(s, .) of the inputs already in the scratch buffer ``s``; every activation stays in s."""
    zero = np.float32(0.0)
    for n in range(conv.shape[0]):
        k, st, p = conv[n, _K], conv[n, _S], conv[n, _P]
        ci, hi, wi = conv[n, _CI], conv[n, _HI], conv[n, _WI]
        co, ho, wo = conv[n, _CO], conv[n, _HO], conv[n, _WO]
        hp, wp = hi + 2 * p, wi + 2 * p
        rw = _row_width(st, wp, wo)
        nq, nl = ci * k * k, ho * rw
        cols = s[conv[n, _COLS] : conv[n, _COLS] + nq * nl]
        x = s[conv[n, _IN] : conv[n, _IN] + ci * hp * wp + k]  # with its slack
        _im2col(x, ci, hp, wp, k, st, ho, wo, cols)
        w = theta[conv[n, _W] : conv[n, _W] + co * nq].reshape((co, nq))
        out = s[conv[n, _OUT] : conv[n, _OUT] + co * ho * wo]
        # wide[o, :] = sum_q w[o, q] cols[q, :]; without extra columns, straight into out
        at = conv[n, _OUT] if rw == wo else dense[_WIDE]
        wide = s[at : at + co * nl].reshape((co, nl))
        np.dot(w, cols.reshape((nq, nl)), wide)
        nxt = conv[n, _NEXT]
        pn = conv[n + 1, _P] if nxt >= 0 else 0
        hn, wn = ho + 2 * pn, wo + 2 * pn
        for o in range(co):  # bias, ReLU, the (C, H, W) map and the next layer's padded input
            bias = theta[conv[n, _B] + o]
            for oy in range(ho):
                for ox in range(wo):
                    v = wide[o, oy * rw + ox] + bias
                    v = v if v > zero else zero
                    out[(o * ho + oy) * wo + ox] = v
                    if nxt >= 0:
                        s[nxt + (o * hn + oy + pn) * wn + ox + pn] = v
    nf, nj, nh, na = dense[_F], dense[_J], dense[_H], dense[_A]
    nm = nf + nj
    merged = s[dense[_MERGED] : dense[_MERGED] + nm]
    joints = s[dense[_JOINTS] : dense[_JOINTS] + NUM_JOINT_FEATURES]
    wj = theta[dense[_WJ] : dense[_WJ] + nj * NUM_JOINT_FEATURES]
    for u in range(nj):  # the joint branch, after the image features
        acc = theta[dense[_BJ] + u]
        for i in range(NUM_JOINT_FEATURES):
            acc += wj[u * NUM_JOINT_FEATURES + i] * joints[i]
        merged[nf + u] = acc if acc > zero else zero
    z1 = s[dense[_Z1] : dense[_Z1] + nh]
    np.dot(theta[dense[_W1] : dense[_W1] + nh * nm].reshape((nh, nm)), merged, z1)
    for h in range(nh):
        v = z1[h] + theta[dense[_B1] + h]
        z1[h] = v if v > zero else zero
    w2 = theta[dense[_W2] : dense[_W2] + na * nh]
    q_values = s[dense[_Q] : dense[_Q] + na]
    for a in range(na):
        acc = theta[dense[_B2] + a]
        for h in range(nh):
            acc += w2[a * nh + h] * z1[h]
        q_values[a] = acc


@numba.njit(**_JIT)
def _loss_gradient(theta, grad, conv, dense, s, action, target, loss_kind, delta, alpha):  # type: ignore[no-untyped-def]
    """The unit's loss; its gradient is written into ``grad`` (inputs already in ``s``)."""
    f32 = np.float32
    zero = f32(0.0)
    _forward(theta, conv, dense, s)
    nf, nj, nh, na = dense[_F], dense[_J], dense[_H], dense[_A]
    nm = nf + nj
    q_values = s[dense[_Q] : dense[_Q] + na]
    dq = s[dense[_DQ] : dense[_DQ] + na]
    err = float(q_values[action]) - target
    dq[:] = zero
    if loss_kind == 0:  # Eq. 5: the squared TD error
        loss = err * err
        dq[action] = f32(2.0 * err)
    elif abs(err) < delta:  # Huber, quadratic part
        loss = 0.5 * err * err / delta
        dq[action] = f32(err / delta)
    else:
        loss = abs(err) - 0.5 * delta
        dq[action] = f32(1.0) if err > 0 else f32(-1.0)
    if alpha > 0.0:  # CQL: alpha * (logsumexp_a Q(s, a) - Q(s, a_data))
        top = q_values[0]
        for a in range(1, na):
            top = max(top, q_values[a])
        total = 0.0
        for a in range(na):
            total += math.exp(float(q_values[a] - top))
        loss += alpha * (float(top) + math.log(total) - float(q_values[action]))
        for a in range(na):
            dq[a] += f32(alpha * math.exp(float(q_values[a] - top)) / total)
        dq[action] -= f32(alpha)
    # the dense layers
    merged = s[dense[_MERGED] : dense[_MERGED] + nm]
    z1 = s[dense[_Z1] : dense[_Z1] + nh]
    w2 = theta[dense[_W2] : dense[_W2] + na * nh]
    g_w2 = grad[dense[_W2] : dense[_W2] + na * nh]
    d1 = s[dense[_D1] : dense[_D1] + nh]
    d1[:] = zero
    for a in range(na):
        grad[dense[_B2] + a] = dq[a]
        for h in range(nh):
            g_w2[a * nh + h] = dq[a] * z1[h]
            d1[h] += dq[a] * w2[a * nh + h]
    for h in range(nh):  # through the ReLU
        if z1[h] <= zero:
            d1[h] = zero
        grad[dense[_B1] + h] = d1[h]
    g_w1 = grad[dense[_W1] : dense[_W1] + nh * nm]
    for h in range(nh):  # the outer product d1 merged^T
        dh = d1[h]
        for m in range(nm):
            g_w1[h * nm + m] = dh * merged[m]
    d_merged = s[dense[_DMERGED] : dense[_DMERGED] + nm]
    np.dot(d1, theta[dense[_W1] : dense[_W1] + nh * nm].reshape((nh, nm)), d_merged)
    joints = s[dense[_JOINTS] : dense[_JOINTS] + NUM_JOINT_FEATURES]
    g_wj = grad[dense[_WJ] : dense[_WJ] + nj * NUM_JOINT_FEATURES]
    for u in range(nj):
        du = d_merged[nf + u] if merged[nf + u] > zero else zero
        grad[dense[_BJ] + u] = du
        for i in range(NUM_JOINT_FEATURES):
            g_wj[u * NUM_JOINT_FEATURES + i] = du * joints[i]
    # the convolutions, last to first; d_merged[:nf] is the last map's gradient
    for n in range(conv.shape[0] - 1, -1, -1):
        k, st, p = conv[n, _K], conv[n, _S], conv[n, _P]
        ci, hi, wi = conv[n, _CI], conv[n, _HI], conv[n, _WI]
        co, ho, wo = conv[n, _CO], conv[n, _HO], conv[n, _WO]
        hp, wp = hi + 2 * p, wi + 2 * p
        rw = _row_width(st, wp, wo)
        nq, nl = ci * k * k, ho * rw
        out = s[conv[n, _OUT] : conv[n, _OUT] + co * ho * wo]
        d_out = s[conv[n, _DOUT] : conv[n, _DOUT] + co * ho * wo]
        # through the ReLU, into the patch columns' layout (in place without extra columns)
        wide = d_out if rw == wo else s[dense[_WIDE] : dense[_WIDE] + co * nl]
        if rw != wo:
            wide[:] = zero  # the columns that are not outputs stay 0
        for o in range(co):
            bias = zero
            for oy in range(ho):
                for ox in range(wo):
                    i = (o * ho + oy) * wo + ox
                    d = d_out[i] if out[i] > zero else zero
                    wide[o * nl + oy * rw + ox] = d
                    bias += d
            grad[conv[n, _B] + o] = bias
        d_mat = wide.reshape((co, nl))
        cols = s[conv[n, _COLS] : conv[n, _COLS] + nq * nl].reshape((nq, nl))
        g_w = grad[conv[n, _W] : conv[n, _W] + co * nq].reshape((co, nq))
        np.dot(d_mat, cols.T, g_w)  # g_w[o, q] = sum_px d_out[o, px] cols[q, px]
        if n == 0:
            break
        # the input gradient: d_cols = w^T d_out, added back onto the windows, then unpadded
        w = theta[conv[n, _W] : conv[n, _W] + co * nq].reshape((co, nq))
        d_cols = s[dense[_DCOLS] : dense[_DCOLS] + nq * nl]
        np.dot(w.T, d_mat, d_cols.reshape((nq, nl)))
        d_pad = s[dense[_DPAD] : dense[_DPAD] + ci * hp * wp + k]  # with its slack
        _col2im(d_cols, ci, hp, wp, k, st, ho, wo, d_pad)
        d_in = s[conv[n - 1, _DOUT] : conv[n - 1, _DOUT] + ci * hi * wi]
        for c in range(ci):
            for y in range(hi):
                for x in range(wi):
                    d_in[(c * hi + y) * wi + x] = d_pad[(c * hp + y + p) * wp + x + p]
    return loss


@numba.njit(**_JIT)
def _load_inputs(conv, dense, s, image, joints, norm, scale):  # type: ignore[no-untyped-def]
    """The scaling of DataTensors.frames and QNetwork.q_values, into the scratch buffer.

    ``norm`` holds the mean image, the joint means and the joint gains; ``scale`` the image
    scale, the image gain and the joint scale (identities where a step is off). The image goes
    inside the first layer's zero border.
    """
    mean, joint_mean, joint_gain = norm
    image_scale, image_gain, joint_scale = scale[0], scale[1], scale[2]
    hi, wi, p = conv[0, _HI], conv[0, _WI], conv[0, _P]
    wp = wi + 2 * p
    x = s[conv[0, _IN] :]
    for y in range(hi):
        for i in range(wi):
            v = (np.float32(image[y * wi + i]) * image_scale - mean[y * wi + i]) * image_gain
            x[(y + p) * wp + i + p] = v
    j = s[dense[_JOINTS] : dense[_JOINTS] + NUM_JOINT_FEATURES]
    for i in range(NUM_JOINT_FEATURES):
        j[i] = (joints[i] * joint_scale - joint_mean[i]) * joint_gain[i]


@numba.njit(**_JIT)
def _adam(theta, grad, exp_avg, exp_avg_sq, step, lr, beta1, beta2, eps):  # type: ignore[no-untyped-def]
    """One step of PyTorch's Adam (no weight decay, no amsgrad) on the flat parameters."""
    step[0] += 1.0
    n = float(step[0])
    step_size = np.float32(lr / (1.0 - beta1**n))
    inv_c2 = np.float32(1.0 / math.sqrt(1.0 - beta2**n))  # 1 / sqrt(bias correction 2)
    one_minus_beta1 = np.float32(1.0 - beta1)
    b2, one_minus_beta2 = np.float32(beta2), np.float32(1.0 - beta2)
    e = np.float32(eps)
    for i in range(theta.size):
        g = grad[i]
        m = exp_avg[i] + one_minus_beta1 * (g - exp_avg[i])
        v = b2 * exp_avg_sq[i] + one_minus_beta2 * g * g
        exp_avg[i] = m
        exp_avg_sq[i] = v
        theta[i] -= step_size * m / (np.sqrt(v) * inv_c2 + e)


@numba.njit(**_JIT)
def _timesteps(  # type: ignore[no-untyped-def]
    params, adam, layout, data, units, targets, losses, norm, scale, hyper, loss_kind, minibatch
):
    """Algorithm 2's inner loop for the timeSteps of ``units`` (n, T) and ``targets`` (n, T).

    Per unit (``minibatch`` false): for each timeStep, for t = 1..T, the loss of unit t, its
    gradient and one Adam step, with the weights left by unit t-1. Minibatch: the gradient of
    the mean loss of the T units (the mean of their gradients, all at the same weights), then
    one Adam step. ``losses[k]`` is the mean loss of the k-th timeStep's units.
    """
    theta, grad, summed = params
    exp_avg, exp_avg_sq, step = adam
    conv, dense, s = layout
    images, joints, obs_index, action = data
    lr, beta1, beta2, eps, delta, alpha = hyper[0], hyper[1], hyper[2], hyper[3], hyper[4], hyper[5]
    n, t_units = units.shape
    inv_t = np.float32(1.0 / t_units)
    for k in range(n):
        total = 0.0
        if minibatch:
            summed[:] = np.float32(0.0)
        for t in range(t_units):
            unit = units[k, t]
            frame = obs_index[unit]
            _load_inputs(conv, dense, s, images[frame], joints[frame], norm, scale)
            total += _loss_gradient(
                theta, grad, conv, dense, s, action[unit], targets[k, t], loss_kind, delta, alpha
            )
            if minibatch:
                for i in range(theta.size):
                    summed[i] += grad[i]
            else:
                _adam(theta, grad, exp_avg, exp_avg_sq, step, lr, beta1, beta2, eps)
        if minibatch:
            for i in range(theta.size):
                grad[i] = summed[i] * inv_t
            _adam(theta, grad, exp_avg, exp_avg_sq, step, lr, beta1, beta2, eps)
        losses[k] = total / t_units


@numba.njit(**_JIT)
def _greedy_actions(theta, layout, data, frames, norm, scale, out):  # type: ignore[no-untyped-def]
    """out[i] = argmax_a Q(s, a; theta) of frame ``frames[i]`` (the first on ties, as torch)."""
    conv, dense, s = layout
    images, joints = data[0], data[1]
    na = dense[_A]
    for i in range(frames.size):
        frame = frames[i]
        _load_inputs(conv, dense, s, images[frame], joints[frame], norm, scale)
        _forward(theta, conv, dense, s)
        q = s[dense[_Q] : dense[_Q] + na]
        best = 0
        for a in range(1, na):
            if q[a] > q[best]:
                best = a
        out[i] = best


@numba.njit(**_JIT)
def _unit_gradient(  # type: ignore[no-untyped-def]
    params, layout, image, joints, action, target, norm, scale, loss_kind, delta, alpha
):
    """The loss of one unit and its gradient in ``params[1]`` (no Adam step)."""
    theta, grad = params
    conv, dense, s = layout
    _load_inputs(conv, dense, s, image, joints, norm, scale)
    return _loss_gradient(theta, grad, conv, dense, s, action, target, loss_kind, delta, alpha)


class FlatParameters:
    """A network's parameters as views of one flat float32 buffer (CPU only).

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


class UnitKernel:
    """The compiled per-unit steps of Algorithm 2 for one :class:`QNetwork`.

    The network's parameters become views of one flat buffer (:class:`FlatParameters`), which
    the kernel updates in place, so evaluation, target syncs and checkpoints see every step.
    The input statistics (``image_mean``, the gains) are read once, here: set them on the
    network first. The compiled code does no bounds checks; the methods check their inputs.
    """

    def __init__(
        self,
        net: QNetwork,
        *,
        loss: str = "squared",
        huber_delta: float = 1.0,
        cql_alpha: float = 0.0,
    ) -> None:
        if loss not in _LOSSES:
            raise ValueError(f"unknown loss {loss!r}: choose squared or huber")
        self.flat = FlatParameters(net)
        self.num_actions = NUM_ACTIONS
        self.loss_kind = _LOSSES[loss]
        self.huber_delta, self.cql_alpha = float(huber_delta), float(cql_alpha)
        sizes = [p.numel() for p in net.parameters()]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        specs = conv_specs(net.cfg.model)
        top = 0  # the scratch buffer, allocated in order

        def take(size: int) -> int:
            nonlocal top
            top += size
            return top - size

        def padded_map(c: int, h: int, w: int, spec: ConvSpec) -> int:
            """A layer's padded input, with the k floats of slack its stride-1 patches read."""
            return take(c * (h + 2 * spec.padding) * (w + 2 * spec.padding) + spec.kernel)

        height, width, channels = *IMAGE_SHAPE, 1
        rows: list[list[int]] = []
        in_at = padded_map(channels, height, width, specs[0])
        max_cols = max_pad = max_wide = 1
        for n, spec in enumerate(specs):
            k, st, p = spec.kernel, spec.stride, spec.padding
            h_out, w_out = (height + 2 * p - k) // st + 1, (width + 2 * p - k) // st + 1
            size = spec.out_channels * h_out * w_out
            nq = channels * k * k
            nl = h_out * (width + 2 * p if st == 1 else w_out)  # patch columns (_row_width)
            max_cols = max(max_cols, nq * nl)
            max_pad = max(max_pad, channels * (height + 2 * p) * (width + 2 * p) + k)
            max_wide = max(max_wide, spec.out_channels * nl)
            rows.append(
                [
                    *(k, st, p, channels, height, width, spec.out_channels, h_out, w_out),
                    *(int(offsets[2 * n]), int(offsets[2 * n + 1])),
                    *(in_at, take(size), take(nq * nl), take(size), -1),
                ]
            )
            height, width, channels = h_out, w_out, spec.out_channels
            if n + 1 < len(specs):  # the next layer's padded input
                in_at = padded_map(channels, height, width, specs[n + 1])
                rows[-1][_NEXT] = in_at
        nf = height * width * channels
        nj, nh = net.cfg.joint_units, net.cfg.hidden_units
        merged_at, dmerged_at = take(nf + nj), take(nf + nj)
        rows[-1][_OUT], rows[-1][_DOUT] = merged_at, dmerged_at  # the last map is in merged
        base = 2 * len(specs)
        self.conv = np.array(rows, dtype=np.int64)
        self.dense = np.array(
            [
                *(nf, nj, nh, NUM_ACTIONS),
                *(int(offsets[base + i]) for i in range(6)),
                *(merged_at, take(NUM_JOINT_FEATURES), take(nh)),
                *(take(NUM_ACTIONS), take(NUM_ACTIONS), take(nh)),
                *(dmerged_at, take(max_cols), take(max_pad), take(max_wide)),
            ],
            dtype=np.int64,
        )
        self.scratch = np.zeros(top, dtype=np.float32)
        self.summed = np.zeros_like(self.flat.theta)  # a minibatch's summed gradient
        # the input standardisation of QNetwork.q_values (identities where it is off)
        mean, self.image_gain, joint_mean, joint_gain = net.input_standardisation()
        self.norm = (mean, joint_mean, joint_gain)
        self.image_scale, self.joint_scale = net.cfg.image_scale, net.cfg.joint_scale
        self.data: (
            tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int64], NDArray[np.int64]]
            | None
        ) = None

    @property
    def layout(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float32]]:
        """The convolution table, the dense vector and the scratch buffer."""
        return self.conv, self.dense, self.scratch

    def set_data(
        self,
        images: NDArray[np.uint8],
        joints: NDArray[np.float32],
        obs_index: NDArray[np.int64],
        action: NDArray[np.int64],
    ) -> None:
        """D_train as :class:`~sfdqn.engines.base.DataTensors` holds it (NumPy views, not copies).

        Args:
            images: uint8 frames (F, 48, 64).
            joints: float32 joint features of the frames (F, 10).
            obs_index: The frame of each unit's state s (N,).
            action: Each unit's action (N,).
        """
        if images.dtype != np.uint8 or images.ndim != 3 or images.shape[1:] != IMAGE_SHAPE:
            raise ValueError(f"images must be uint8 (F, 48, 64), got {images.dtype} {images.shape}")
        if joints.dtype != np.float32 or joints.shape != (len(images), 10):
            raise ValueError(f"joints must be float32 ({len(images)}, 10), got {joints.shape}")
        if obs_index.dtype != np.int64 or action.dtype != np.int64:
            raise ValueError("obs_index and action must be int64")
        if obs_index.shape != action.shape or obs_index.ndim != 1:
            raise ValueError("obs_index and action must be 1-d arrays of the same length")
        if len(obs_index) and (obs_index.min() < 0 or obs_index.max() >= len(images)):
            raise ValueError("obs_index points outside the frames")
        if len(action) and (action.min() < 0 or action.max() >= self.num_actions):
            raise ValueError(f"actions must be in 0..{self.num_actions - 1}")
        self.data = (images.reshape(len(images), -1), joints, obs_index, action)

    def gradient(
        self, image: NDArray[np.float32], joints: NDArray[np.float32], action: int, target: float
    ) -> float:
        """The loss of one unit; its gradient is left in ``self.flat.grad_np``.

        ``image``: the scaled 48 x 64 frame (as :meth:`QNetwork.prepare` gives), flattened;
        ``joints``: its 10 joint features, scaled.
        """
        image = np.ascontiguousarray(image, dtype=np.float32).reshape(-1)
        joints = np.ascontiguousarray(joints, dtype=np.float32).reshape(-1)
        if image.size != IMAGE_SHAPE[0] * IMAGE_SHAPE[1] or joints.size != NUM_JOINT_FEATURES:
            raise ValueError(
                f"a unit is a {IMAGE_SHAPE[0]}x{IMAGE_SHAPE[1]} image and "
                f"{NUM_JOINT_FEATURES} joint features, got {image.size} and {joints.size} values"
            )
        if not 0 <= int(action) < self.num_actions:
            raise ValueError(f"action must be in 0..{self.num_actions - 1}, got {action}")
        return float(
            _unit_gradient(
                (self.flat.theta, self.flat.grad_np),
                self.layout,
                image,
                joints,
                int(action),
                float(target),
                self.norm,
                np.array([1.0, self.image_gain, 1.0], dtype=np.float32),
                self.loss_kind,
                self.huber_delta,
                self.cql_alpha,
            )
        )

    def greedy_actions(self, frames: NDArray[np.int64]) -> NDArray[np.int64]:
        """argmax_a Q(s, a; theta) of D_train's frames ``frames`` (n,), with the live weights.

        Double DQN's online action choice (:meth:`sfdqn.dqn.OfflineDQN.double_q_targets`),
        the forward pass of :meth:`timesteps` without a gradient.
        """
        if self.data is None:
            raise RuntimeError("call set_data first")
        frames = np.ascontiguousarray(frames, dtype=np.int64).reshape(-1)
        if frames.size and (frames.min() < 0 or frames.max() >= len(self.data[0])):
            raise ValueError(f"frames must be in 0..{len(self.data[0]) - 1}")
        out = np.empty(frames.size, dtype=np.int64)
        _greedy_actions(
            self.flat.theta,
            self.layout,
            self.data,
            frames,
            self.norm,
            np.array([self.image_scale, self.image_gain, self.joint_scale], dtype=np.float32),
            out,
        )
        return out

    def timesteps(
        self,
        adam: torch.optim.Adam,
        units: NDArray[np.int64],
        targets: NDArray[np.float32],
        *,
        minibatch: bool = False,
    ) -> NDArray[np.float64]:
        """Run the timeSteps whose sampled units are the rows of ``units`` (n, T).

        For each timeStep, for t = 1..T: a gradient step on unit t (its TD target
        ``targets[k, t]``) with ``adam``'s settings and state; ``adam`` must hold :attr:`flat`'s
        parameter alone. With ``minibatch``, one step per timeStep on the mean loss of its T
        units instead. Returns the mean loss of each timeStep (per unit: each unit's loss
        computed with the weights left by the unit before it).
        """
        if self.data is None:
            raise RuntimeError("call set_data first")
        if units.ndim != 2 or targets.shape != units.shape:
            raise ValueError(f"units {units.shape} and targets {targets.shape} must be (n, T)")
        group = adam.param_groups[0]
        params = group["params"]
        if len(adam.param_groups) != 1 or len(params) != 1 or params[0] is not self.flat.flat:
            raise ValueError("adam must hold one parameter: this kernel's flat.flat")
        if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
            raise ValueError("the compiled Adam has no weight decay, amsgrad or maximize")
        state = adam.state[self.flat.flat]
        if not state:  # what torch's Adam sets up on its first step
            state["step"] = torch.zeros((), dtype=torch.float32)
            state["exp_avg"] = torch.zeros_like(self.flat.flat)
            state["exp_avg_sq"] = torch.zeros_like(self.flat.flat)
        if state["step"].dtype != torch.float32 or state["step"].ndim != 0:
            raise ValueError("adam's step must be a 0-d float32 tensor (torch's fused Adam)")
        for name in ("exp_avg", "exp_avg_sq"):
            moment = state[name]
            if moment.dtype != torch.float32 or moment.shape != self.flat.flat.shape:
                raise ValueError(f"adam's {name} must be float32 of the parameters' shape")
            if not moment.is_contiguous():
                raise ValueError(f"adam's {name} must be contiguous")
        units = np.ascontiguousarray(units, dtype=np.int64)
        if units.size and (units.min() < 0 or units.max() >= len(self.data[2])):
            raise ValueError(f"units must be in 0..{len(self.data[2]) - 1}")
        beta1, beta2 = group["betas"]
        hyper = np.array(
            [group["lr"], beta1, beta2, group["eps"], self.huber_delta, self.cql_alpha]
        )
        losses = np.empty(len(units), dtype=np.float64)
        _timesteps(
            (self.flat.theta, self.flat.grad_np, self.summed),
            (
                state["exp_avg"].numpy(),
                state["exp_avg_sq"].numpy(),
                state["step"].numpy().reshape(1),
            ),
            self.layout,
            self.data,
            units,
            np.ascontiguousarray(targets, dtype=np.float64),
            losses,
            self.norm,
            np.array([self.image_scale, self.image_gain, self.joint_scale], dtype=np.float32),
            hyper,
            self.loss_kind,
            minibatch,
        )
        return losses


class CompiledEngine:
    """The ``numba`` engine of :mod:`sfdqn.engines`: per-unit or minibatch updates, by C-window.

    Built from the Q-network whose weights it updates, the learning settings, D_train on the
    CPU and the runtime (its chunks): the network's parameters become views of the kernel's flat
    buffer and D_train's frames are handed to the kernel once (views, not copies). Adam is a
    ``torch.optim.Adam`` on the flat parameter (``fused=True``, as the reference's), whose state
    tensors the compiled loop updates in place. Double DQN's online choice is the compiled
    forward pass; the target network's values come from one table per C-window
    (:attr:`double_q_table`).
    """

    name = "numba"
    backend = "native"
    double_q_table = True

    def __init__(
        self,
        q_net: QNetwork,
        cfg: LearningSettings,
        data: DataTensors,
        runtime: RuntimeConfig,
        device: torch.device,
    ) -> None:
        if device.type != "cpu" or data.device.type != "cpu":
            raise ValueError("the numba engine runs on the CPU only: use engine='torch'")
        self.q_net, self.data, self.eval_chunk = q_net, data, runtime.eval_chunk
        self.minibatch = cfg.update == "minibatch"
        self.kernel = UnitKernel(
            q_net, loss=cfg.loss, huber_delta=cfg.huber_delta, cql_alpha=cfg.cql_alpha
        )
        self.kernel.set_data(
            data.images.numpy().reshape(len(data.images), *IMAGE_SHAPE),
            data.joints.numpy(),
            data.obs_index.numpy(),
            data.action.numpy(),
        )
        self.optimizer = make_optimizer([self.kernel.flat.flat], cfg)

    def prepare(self, net: QNetwork) -> QNetwork:
        """Another network (Q^) for this engine: it runs on torch's own layout, unchanged."""
        return net

    def run(self, units: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The updates of the timeSteps ``units`` (k, T) with TD targets ``targets`` (k, T)."""
        losses = self.kernel.timesteps(
            self.optimizer, units.numpy(), targets.numpy(), minibatch=self.minibatch
        )
        return torch.from_numpy(losses).to(torch.float32)

    def greedy_actions(self, frames: torch.Tensor) -> torch.Tensor:
        """argmax_a Q(s, a; theta) of D_train's frames ``frames`` (n,) (Double DQN's choice)."""
        return torch.from_numpy(self.kernel.greedy_actions(frames.numpy()))

    def target_values(
        self, net: QNetwork, frames: torch.Tensor, *, batched: bool = True
    ) -> torch.Tensor:
        """``Q(s, .; net)`` (n, 9) of D_train's frames, without gradients, by torch.

        ``batched``: in chunks of ``runtime.eval_chunk`` on oneDNN (a C-window's targets);
        otherwise in one pass on torch's own kernels.
        """
        return target_values(net, self.data, frames, self.eval_chunk if batched else 0, batched)

    def eval_net(self) -> QNetwork:
        """The live weights theta (the network reads the kernel's flat buffer)."""
        return self.q_net
