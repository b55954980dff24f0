"""What the learner and every engine share: D_train on the device, and the kernel choices.

:class:`DataTensors` holds D_train once on one device (frames once, units as indices into
them); :func:`target_values` is the batched forward pass of the target network over a
C-window's units; :func:`conv_backend` picks the convolution kernels of the ``torch`` engine's
updates (:attr:`sfdqn.runtime.RuntimeConfig.conv_backend`). Nothing here imports
:mod:`sfdqn.dqn` or an engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch

from sfdqn.greedy_precision import mkldnn

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.networks import NetworkConfig, QNetwork
    from sfdqn.runtime import RuntimeConfig
    from sfdqn.updates import LearningSettings

__all__ = ["Batch", "DataTensors", "conv_backend", "target_values"]


class Batch(NamedTuple):
    """T sampled units, inputs scaled for the network."""

    obs_image: torch.Tensor  # (T, 1, 48, 64) float
    obs_joints: torch.Tensor  # (T, 10)
    action: torch.Tensor  # (T,) int64
    reward: torch.Tensor  # (T,)
    next_image: torch.Tensor  # (T, 1, 48, 64) float
    next_joints: torch.Tensor  # (T, 10)
    not_terminal: torch.Tensor  # (T,) 1.0, or 0.0 where s' is terminal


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

    @property
    def device(self) -> torch.device:
        """The device the tensors are on."""
        return self.images.device

    def frames(
        self, index: torch.Tensor, network: NetworkConfig
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Images and joints of the frames ``index``, scaled for ``network``."""
        joints = self.joints[index]
        if network.joint_scale != 1.0:
            joints = joints * network.joint_scale
        return self.images[index].float().mul_(network.image_scale), joints

    def batch(self, units: torch.Tensor, network: NetworkConfig) -> Batch:
        """Gather the units ``units`` and scale their inputs for ``network``."""
        obs_image, obs_joints = self.frames(self.obs_index[units], network)
        next_image, next_joints = self.frames(self.next_obs_index[units], network)
        return Batch(
            obs_image,
            obs_joints,
            self.action[units],
            self.reward[units],
            next_image,
            next_joints,
            self.not_terminal[units],
        )


def target_values(
    net: QNetwork, data: DataTensors, frames: torch.Tensor, chunk: int, onednn: bool = True
) -> torch.Tensor:
    """``Q(s, .; net)`` (n, 9) of D_train's frames ``frames`` (n,), without gradients.

    In chunks of ``chunk`` frames (0: all at once), on oneDNN (faster for batches, as in
    evaluations) unless ``onednn`` is False.
    """
    chunk = chunk or len(frames)
    parts = []
    with torch.no_grad(), mkldnn(onednn):
        for first in range(0, len(frames), chunk):
            image, joints = data.frames(frames[first : first + chunk], net.cfg)
            parts.append(net.q_values(image, joints))
    return torch.cat(parts)


def conv_backend(runtime: RuntimeConfig, cfg: LearningSettings, device: torch.device) -> str:
    """The convolution kernels of the ``torch`` engine's updates (RuntimeConfig.conv_backend).

    ``native`` on CUDA; on the CPU ``runtime.conv_backend``, where ``auto`` takes ``onednn``
    (channels-last weights) for minibatch updates of every model but ``shallow``.
    """
    if device.type != "cpu":
        return "native"
    if runtime.conv_backend != "auto":
        return runtime.conv_backend
    minibatch_deep = cfg.update == "minibatch" and cfg.network.model != "shallow"
    return "onednn" if minibatch_deep else "native"
