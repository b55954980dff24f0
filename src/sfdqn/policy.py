"""A trained SFDQN as a surface-following action generator (Sec. IV, V-C). Chapter 7.

"When the learned model is ready to be assessed, we fix its weights and modify it to be a surface
following action generator" (Sec. IV). :class:`SFDQNPolicy` is that generator for your own
control loop: give it a raw 640x480 BGR GelSight frame and the arm's joint readings, get one of
the 9 actions (:mod:`sfdqn.actions`). It runs the paper's pipeline on the frame (Sec. III-A),
so it works the same on a real sensor as on the simulated one.

The background (the no-contact frame) must come from *your* sensor: capture it with
:meth:`SFDQNPolicy.capture_background` while the sensor touches nothing. The network reads the
64x48 grayscale image; the background gives ContactRate (Eq. 1), which the policy reports with
every action so that a control loop can monitor the contact and stop on overload.

Policy files hold only plain data (the network config and weights) and are read with
``torch.load(weights_only=True)``; :meth:`SFDQNPolicy.export_torchscript` writes a TorchScript
module for use outside Python (C++ ``torch::jit::load``).
"""

from __future__ import annotations

import os
import pickle
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray

from sfdqn.actions import NUM_ACTIONS
from sfdqn.config import ContactConfig
from sfdqn.contact import Background, contact_rate, preprocess
from sfdqn.dataset import NUM_JOINT_FEATURES
from sfdqn.fileio import atomic_write
from sfdqn.networks import NetworkConfig, QNetwork

__all__ = ["POLICY_FORMAT", "PolicyOutput", "SFDQNPolicy"]

POLICY_FORMAT: str = "sfdqn-policy-1"
"""Format tag of a policy file; bump on any change of its layout."""


class PolicyOutput(NamedTuple):
    """One decision of the policy.

    Attributes:
        action: The greedy action, 0..8.
        q_values: Q(s, a) for the 9 actions, shape (9,).
        contact_rate: ContactRate (Eq. 1) of the frame, or NaN without a background.
    """

    action: int
    q_values: NDArray[np.float32]
    contact_rate: float


@dataclass
class SFDQNPolicy:
    """Greedy actions of a trained Q-network from raw GelSight frames.

    Attributes:
        q_net: The trained Q-network (Fig. 5), in eval mode.
        background: The no-contact image of the sensor in use, or None until captured.
        contact_cfg: Frame geometry and threshold of the pipeline (Sec. III-A).
    """

    q_net: QNetwork
    background: Background | None = None
    contact_cfg: ContactConfig = field(default_factory=ContactConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.q_net, QNetwork):
            raise TypeError(f"q_net must be a sfdqn QNetwork, got {type(self.q_net).__name__}")
        self.q_net.eval()

    # ----------------------------------------------------------------- files
    @classmethod
    def from_state_dict(
        cls, state_dict: dict[str, torch.Tensor], network: NetworkConfig, **kwargs: Any
    ) -> SFDQNPolicy:
        """A policy from trained weights (e.g. ``TrainHistory.best_state_dict``)."""
        net = QNetwork(network)
        net.load_state_dict(state_dict)
        return cls(net, **kwargs)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the network config and weights (plain data, atomically)."""
        obj = {
            "format": POLICY_FORMAT,
            "network": asdict(self.q_net.cfg),
            "state_dict": {k: v.detach().cpu() for k, v in self.q_net.state_dict().items()},
        }
        atomic_write(Path(path), lambda handle: torch.save(obj, handle))

    @classmethod
    def load(cls, path: str | os.PathLike[str], **kwargs: Any) -> SFDQNPolicy:
        """Read a policy file written by :meth:`save`, refusing anything but plain data."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no policy file at {path}")
        try:
            obj = torch.load(path, map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{path}: refused: not a plain-data policy file ({first})") from exc
        if not isinstance(obj, dict) or obj.get("format") != POLICY_FORMAT:
            raise ValueError(f"{path}: refused: not an sfdqn policy file ({POLICY_FORMAT})")
        try:
            return cls.from_state_dict(obj["state_dict"], NetworkConfig(**obj["network"]), **kwargs)
        except (KeyError, TypeError, RuntimeError) as exc:
            raise ValueError(f"{path}: policy file is damaged: {exc}") from exc

    # ------------------------------------------------------------- the sensor
    def capture_background(self, frames: NDArray[np.uint8]) -> Background:
        """Store the no-contact image from live frames of the idle sensor.

        Args:
            frames: One BGR frame (480, 640, 3) or several (n, 480, 640, 3); with several, the
                per-pixel median removes most camera noise.

        Returns:
            The stored :class:`Background`.
        """
        arr = np.asarray(frames)
        if arr.ndim == 4:
            self.background = Background.from_frames(arr, self.contact_cfg)
        else:
            self.background = Background.from_frame(arr, self.contact_cfg)
        return self.background

    # ------------------------------------------------------------ decisions
    def decide(self, frame: NDArray[np.uint8], joints: NDArray[np.floating]) -> PolicyOutput:
        """The greedy action for a raw frame and joint readings, with its Q values.

        Args:
            frame: Raw BGR GelSight frame, (480, 640, 3) uint8.
            joints: Joint 1..5 positions (rad) then velocities (rad/s), shape (10,).

        Returns:
            The action, the 9 Q values and ContactRate of the frame.
        """
        image = preprocess(frame, self.contact_cfg)
        j = np.asarray(joints, dtype=np.float32)
        if j.shape != (NUM_JOINT_FEATURES,) or not np.all(np.isfinite(j)):
            raise ValueError(
                f"joints must be {NUM_JOINT_FEATURES} finite numbers (5 positions in rad, then 5 "
                f"velocities in rad/s), got shape {j.shape}"
            )
        q = self.q_values(image[None], j[None])[0]
        rate = (
            float("nan")
            if self.background is None
            else float(contact_rate(image, self.background, self.contact_cfg))
        )
        return PolicyOutput(int(np.argmax(q)), q, rate)

    def act(self, frame: NDArray[np.uint8], joints: NDArray[np.floating]) -> int:
        """The greedy action (0..8) for a raw frame and joint readings."""
        return self.decide(frame, joints).action

    def q_values(
        self, images: NDArray[np.uint8], joints: NDArray[np.floating]
    ) -> NDArray[np.float32]:
        """Q values for preprocessed 64x48 images (n, 48, 64) and joints (n, 10)."""
        with torch.inference_mode():
            q = self.q_net(torch.as_tensor(images), torch.as_tensor(joints, dtype=torch.float32))
        out = q.numpy().astype(np.float32)
        if out.shape[-1] != NUM_ACTIONS:  # pragma: no cover - QNetwork guarantees 9 outputs
            raise RuntimeError(f"network gave {out.shape[-1]} Q values, expected {NUM_ACTIONS}")
        return out

    def greedy_actions(
        self, images: NDArray[np.uint8], joints: NDArray[np.floating]
    ) -> NDArray[np.int64]:
        """Greedy actions for a batch of preprocessed images and joints."""
        return self.q_values(images, joints).argmax(axis=1).astype(np.int64)

    # ------------------------------------------------------------- export
    def export_torchscript(self, path: str | os.PathLike[str]) -> None:
        """Write a TorchScript module mapping (image, joints) to Q values.

        Inputs: ``image`` uint8 (B, 48, 64), ``joints`` float32 (B, 10); output (B, 9).
        """
        example = (
            torch.zeros(1, *self.contact_cfg.image_shape, dtype=torch.uint8),
            torch.zeros(1, NUM_JOINT_FEATURES),
        )
        with warnings.catch_warnings():
            # torch 2.x marks TorchScript as deprecated in favour of torch.export; it is still
            # the format that C++ (torch::jit::load) and older runtimes read.
            warnings.filterwarnings(
                "ignore", message=".*jit.*deprecated", category=DeprecationWarning
            )
            with torch.no_grad():
                scripted = torch.jit.trace(_Exportable(self.q_net), example)
            atomic_write(Path(path), lambda handle: torch.jit.save(scripted, handle))


class _Exportable(torch.nn.Module):
    """The Q-network with its input scaling, in a traceable form."""

    def __init__(self, q_net: QNetwork) -> None:
        super().__init__()
        self.q_net = q_net
        self.image_scale = float(q_net.cfg.image_scale)
        self.joint_scale = float(q_net.cfg.joint_scale)

    def forward(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        x = image.to(torch.float32).unsqueeze(1) * self.image_scale
        return self.q_net.q_values(x, joints * self.joint_scale)
