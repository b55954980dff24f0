"""A trained SFDQN as a surface-following action generator (Sec. IV, V-C). Chapter 7.

"When the learned model is ready to be assessed, we fix its weights and modify it to be a surface
following action generator" (Sec. IV). :class:`SFDQNPolicy` is that generator for your own
control loop: give it a raw 640x480 BGR GelSight frame and the arm's joint readings, get one of
the 9 actions (:mod:`sfdqn.actions`). It runs the paper's pipeline on the frame (Sec. III-A),
so it works the same on a real sensor as on the simulated one.

The background (the no-contact frame) must come from *your* sensor: capture it with
:meth:`SFDQNPolicy.capture_background` while the sensor touches nothing. It gives ContactRate
(Eq. 1), which the policy reports with every action so that a control loop can monitor the
contact and stop on overload. The network reads the image its config names
(:class:`~sfdqn.networks.NetworkConfig` ``image_input``, :mod:`sfdqn.inputs`): the 64x48
grayscale image itself (``raw``), or, made against the captured background, the subtraction
image ``|I - B|`` (``difference``) or the threshold filter's mask (``mask``); the latter two
depend on the sensor's own background, not on the one the simulator was drawn from, and need
it captured before the first decision.

Policy files hold only plain data (the network and contact configs, the weights and, for a
policy a training run wrote, the run it came from: :class:`PolicyRun`) and a SHA-256 of that
content (:mod:`sfdqn.fileio`); they are read with ``torch.load(weights_only=True)``, and a
file whose checksum fails or whose weights are not finite is refused, as is a file that states
one run and is stored under another run's name.
:meth:`SFDQNPolicy.export_torchscript` writes a TorchScript module for use outside Python (C++
``torch::jit::load``) that runs the same pipeline: raw frame, background image and joints in;
Q values, action and ContactRate out, as :meth:`SFDQNPolicy.decide` gives them.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray

from sfdqn.actions import NUM_ACTIONS
from sfdqn.config import ContactConfig, stored_config
from sfdqn.contact import Background, contact_rate, preprocess
from sfdqn.dataset import NUM_JOINT_FEATURES
from sfdqn.fileio import atomic_write, nonfinite_entries, verify_digest, with_digest
from sfdqn.networks import NetworkConfig, QNetwork

__all__ = ["POLICY_FORMAT", "PolicyOutput", "PolicyRun", "SFDQNPolicy"]

POLICY_FORMAT: str = "sfdqn-policy-4"
"""Format tag of a policy file; bump on any change of its layout. 2: a SHA-256 of the content
(:mod:`sfdqn.fileio`) is stored with it and checked on load; 3: the contact config; 4: the
training run the weights came from (:class:`PolicyRun`, or none)."""

READ_FORMATS: tuple[str, ...] = ("sfdqn-policy-3", POLICY_FORMAT)
"""The formats :meth:`SFDQNPolicy.load` reads: a format-3 file states no run (its store's
record still names it by SHA-256, :func:`sfdqn.experiments.store.load_record`)."""

POLICY_SUFFIX: str = ".policy.pt"
"""How a store names a run's final weights (``<run>.policy.pt``; the best ``<run>.best.policy.pt``).
A file that states its run must carry that run's name if it is named so."""

WeightsRole = Literal["final", "best"]


@dataclass(frozen=True)
class PolicyRun:
    """The training run a policy file came from, as the file itself states it.

    A store names each run's weights ``<name>.policy.pt`` (final) and
    ``<name>.best.policy.pt`` (best on D_val); a valid policy of another run copied over one of
    them (two seeds swapped, a deep model over a shallow one, the final weights over the best)
    would otherwise read as that run. The model, network input and threshold travel in the
    file's network and contact configs; this names the rest.

    Attributes:
        name: The run's name in its store, e.g. ``shallow-per_unit-s0``.
        weights: ``final`` (the weights after M timeSteps) or ``best`` (the best evaluation).
        seed: The training seed.
        key: The run's training key (:func:`sfdqn.experiments.stages.training_key`): a
            fingerprint of everything the weights were made from.
    """

    name: str
    weights: WeightsRole
    seed: int
    key: str

    def __post_init__(self) -> None:
        for attr in ("name", "key"):
            value = getattr(self, attr)
            if not isinstance(value, str) or not value or "/" in value or "\0" in value:
                raise ValueError(f"PolicyRun.{attr} must be a non-empty file name, got {value!r}")
        if self.weights not in ("final", "best"):
            raise ValueError(f"PolicyRun.weights must be 'final' or 'best', got {self.weights!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"PolicyRun.seed must be an int >= 0, got {self.seed!r}")

    @property
    def file_name(self) -> str:
        """The name its store gives the file: ``<name>.policy.pt`` or ``<name>.best.policy.pt``."""
        return f"{self.name}{'.best' if self.weights == 'best' else ''}{POLICY_SUFFIX}"

    def describe(self) -> str:
        """One phrase: ``run shallow-per_unit-s0 (seed 0, final weights)``."""
        return f"run {self.name} (seed {self.seed}, {self.weights} weights)"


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
        run: The training run the weights came from, or None (weights made otherwise);
            :meth:`save` writes it into the file and :meth:`load` checks it.
    """

    q_net: QNetwork
    background: Background | None = None
    contact_cfg: ContactConfig = field(default_factory=ContactConfig)
    run: PolicyRun | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.q_net, QNetwork):
            raise TypeError(f"q_net must be a sfdqn QNetwork, got {type(self.q_net).__name__}")
        if self.run is not None and not isinstance(self.run, PolicyRun):
            raise TypeError(f"run must be a PolicyRun or None, got {type(self.run).__name__}")
        _check_finite(self.q_net.state_dict())
        self.q_net.eval()

    # ----------------------------------------------------------------- files
    @classmethod
    def from_state_dict(
        cls, state_dict: dict[str, torch.Tensor], network: NetworkConfig, **kwargs: Any
    ) -> SFDQNPolicy:
        """A policy from trained weights (e.g. ``TrainHistory.best_state_dict``).

        Raises:
            ValueError: A weight is NaN or infinite.
        """
        _check_finite(state_dict)
        net = QNetwork(network)
        net.load_state_dict(state_dict)
        return cls(net, **kwargs)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the network and contact configs, weights and their checksum (plain data, atomic).

        The contact config (threshold and ContactRate scale, Sec. III-A) travels with the weights:
        the network's input (the mask, the disc) and every ContactRate the policy reports depend on
        it, so :meth:`load` restores it. So does :attr:`run`, the training run that made them.

        Raises:
            ValueError: A weight is NaN or infinite (such a policy is never written), or the
                policy states a run and ``path`` is named as another run's file
                (``<other>.policy.pt``).
        """
        _check_finite(self.q_net.state_dict())
        _check_file_name(Path(path), self.run)
        obj = with_digest(
            {
                "format": POLICY_FORMAT,
                "network": asdict(self.q_net.cfg),
                "contact": asdict(self.contact_cfg),
                "run": None if self.run is None else asdict(self.run),
                "state_dict": {k: v.detach().cpu() for k, v in self.q_net.state_dict().items()},
            }
        )
        atomic_write(Path(path), lambda handle: torch.save(obj, handle))

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        contact_cfg: ContactConfig | None = None,
        *,
        run: PolicyRun | None = None,
        **kwargs: Any,
    ) -> SFDQNPolicy:
        """Read a policy file written by :meth:`save`, refusing anything but plain data.

        The policy keeps the contact config it was trained with (stored in the file).
        ``contact_cfg``, when given, must equal it: a policy read at another threshold would
        make another input from the same frame and report other ContactRates. A file that
        states its training run (:class:`PolicyRun`) and is named as a store names a run's
        weights (``<name>.policy.pt``, ``<name>.best.policy.pt``) must carry its own run's
        name; ``run``, when given, must equal the stated run (a store passes the run it expects).

        Raises:
            FileNotFoundError: No file at ``path``.
            ValueError: The file is not a plain-data policy file of a format this code reads,
                fails its checksum, is incomplete, or holds non-finite weights; ``contact_cfg``
                disagrees with the stored one; or the stated run is not the one the file's name
                or ``run`` asks for. The message names the file.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no policy file at {path}")
        try:
            obj = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # any failure to parse the file: damaged or not plain data
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{path}: refused: not a plain-data policy file ({first})") from exc
        if not isinstance(obj, dict) or obj.get("format") not in READ_FORMATS:
            found = obj.get("format") if isinstance(obj, dict) else None
            if isinstance(found, str) and found.startswith("sfdqn-policy-"):
                raise ValueError(
                    f"{path}: policy format {found}, this code reads {POLICY_FORMAT}: save "
                    "or train it again"
                )
            raise ValueError(f"{path}: refused: not an sfdqn policy file ({POLICY_FORMAT})")
        obj = verify_digest(obj, path, "policy file")
        try:
            network = stored_config(NetworkConfig, obj["network"], "network")
            contact = stored_config(ContactConfig, obj["contact"], "contact")
            state = obj["state_dict"]
            if not isinstance(state, dict):
                raise TypeError(f"state_dict is a {type(state).__name__}, not a dict")
            stated = obj.get("run")  # None: weights no training run stated (and format 3)
            if stated is not None:
                if not isinstance(stated, dict):
                    raise TypeError(f"run is a {type(stated).__name__}, not a dict")
                stated = stored_config(PolicyRun, stated, "run")
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            raise ValueError(f"{path}: policy file is damaged: {_one_line(exc)}") from exc
        _check_file_name(path, stated)
        if run is not None:
            if not isinstance(run, PolicyRun):
                raise TypeError(f"run must be a PolicyRun, got {type(run).__name__}")
            if stated is not None and stated != run:
                differ = _differences(stated, run, "expected", quote=True)
                raise ValueError(
                    f"{path}: the file states another run than the one it stands for: {differ}"
                )
        if contact_cfg is not None and contact_cfg != contact:
            if not isinstance(contact_cfg, ContactConfig):
                raise TypeError(f"contact_cfg must be a ContactConfig, got {contact_cfg!r}")
            differ = _differences(contact, contact_cfg, "given")
            raise ValueError(
                f"{path}: the policy was trained with contact {differ}: load it without "
                "contact_cfg (it keeps its own) or train it at the contact config you use"
            )
        try:
            return cls.from_state_dict(state, network, contact_cfg=contact, run=stated, **kwargs)
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            raise ValueError(f"{path}: policy file is damaged: {_one_line(exc)}") from exc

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

    @property
    def image_input(self) -> str:
        """The image the network reads (``NetworkConfig.image_input``, :mod:`sfdqn.inputs`)."""
        return self.q_net.cfg.image_input

    # ------------------------------------------------------------ decisions
    def decide(self, frame: NDArray[np.uint8], joints: NDArray[np.floating]) -> PolicyOutput:
        """The greedy action for a raw frame and joint readings, with its Q values.

        Args:
            frame: Raw BGR GelSight frame, (480, 640, 3) uint8.
            joints: Joint 1..5 positions (rad) then velocities (rad/s), shape (10,).

        Returns:
            The action, the 9 Q values and ContactRate of the frame (NaN without a background).

        Raises:
            TypeError: The frame is not a uint8 array.
            ValueError: The frame is not a BGR frame of the sensor's shape, ``joints`` are not
                10 finite numbers, or the network reads the difference or the mask and no
                background has been captured.
        """
        image = preprocess(frame, self.contact_cfg)
        j = _joints(joints, single=True)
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
        self,
        images: NDArray[np.uint8],
        joints: NDArray[np.floating],
        backgrounds: NDArray[np.uint8] | None = None,
    ) -> NDArray[np.float32]:
        """Q values (n, 9) for preprocessed 64x48 images (n, 48, 64) and joints (n, 10).

        Args:
            images: uint8 grey levels, the output of :func:`sfdqn.contact.preprocess`, n >= 1.
            joints: Finite joint readings, 5 positions (rad) then 5 velocities (rad/s) per row.
            backgrounds: For a network that reads the difference or the mask: the no-contact
                image, (48, 64), or one per image, (n, 48, 64); by default the captured
                :attr:`background`. Unused by a raw-image network.

        Raises:
            ValueError: A shape, a dtype or a value is not as above (NaN or infinite joints
                included), or the network needs a background and has none; the network never
                sees such inputs.
        """
        imgs = self.network_images(images, backgrounds)
        j = _joints(joints, single=False)
        if len(j) != len(imgs):
            raise ValueError(f"got {len(imgs)} images but {len(j)} rows of joints")
        with torch.inference_mode():
            q = self.q_net(torch.as_tensor(imgs), torch.as_tensor(j))
        out = q.numpy().astype(np.float32)
        if out.shape[-1] != NUM_ACTIONS:  # pragma: no cover - QNetwork guarantees 9 outputs
            raise RuntimeError(f"network gave {out.shape[-1]} Q values, expected {NUM_ACTIONS}")
        if not np.all(np.isfinite(out)):  # pragma: no cover - finite weights and inputs
            raise RuntimeError("the network gave NaN or infinite Q values")
        return out

    def greedy_actions(
        self,
        images: NDArray[np.uint8],
        joints: NDArray[np.floating],
        backgrounds: NDArray[np.uint8] | None = None,
    ) -> NDArray[np.int64]:
        """Greedy actions (n,) for a batch of preprocessed images and joints (see q_values)."""
        return self.q_values(images, joints, backgrounds).argmax(axis=1).astype(np.int64)

    def network_images(
        self, images: NDArray[np.uint8], backgrounds: NDArray[np.uint8] | None = None
    ) -> NDArray[np.uint8]:
        """What the network reads for preprocessed images (n, 48, 64): see :attr:`image_input`.

        The images themselves (``raw``), or :func:`sfdqn.inputs.network_input` of them against
        ``backgrounds`` (one (48, 64) image or one per image), by default the captured
        :attr:`background`, at the threshold of :attr:`contact_cfg`.

        Raises:
            ValueError: The images are not a batch of preprocessed images, or the network needs
                a background and none is given or captured.
        """
        from sfdqn.inputs import network_input

        imgs = self._images(images)
        kind = self.image_input
        if kind == "raw":
            return imgs
        if backgrounds is None:
            if self.background is None:
                raise ValueError(
                    f"this policy's network reads the {kind!r} image, made against the sensor's "
                    "no-contact image: capture it first (capture_background) or pass backgrounds"
                )
            backgrounds = self.background.image
        bg = np.asarray(backgrounds)
        if bg.dtype != np.uint8:
            raise ValueError(f"backgrounds must be uint8 preprocessed images, got {bg.dtype}")
        return network_input(imgs, bg, kind, self.contact_cfg.threshold)

    def _images(self, images: Any) -> NDArray[np.uint8]:
        """``images`` checked as a batch of preprocessed uint8 images (n, 48, 64), n >= 1."""
        arr = np.asarray(images)
        shape = self.contact_cfg.image_shape
        if arr.dtype != np.uint8:
            raise ValueError(
                f"images must be uint8 grey levels (the output of sfdqn.contact.preprocess), "
                f"got dtype {arr.dtype}"
            )
        if arr.ndim != 3 or arr.shape[1:] != shape or len(arr) == 0:
            raise ValueError(
                f"images must be a batch (n, {shape[0]}, {shape[1]}) of preprocessed images with "
                f"n >= 1, got shape {arr.shape}"
            )
        return arr

    # ------------------------------------------------------------- export
    def export_torchscript(self, path: str | os.PathLike[str], *, pipeline: bool = True) -> None:
        """Write a TorchScript module for use outside Python (C++ ``torch::jit::load``).

        With ``pipeline=True`` (the default) the module runs what :meth:`decide` runs, from the
        raw frame on: ``forward(frame, background, joints)`` returns ``(q_values, action,
        contact_rate)``.

        * ``frame``: raw BGR frame, uint8, (480, 640, 3), or a batch (B, 480, 640, 3).
        * ``background``: the preprocessed no-contact image, uint8 (48, 64), as in
          :attr:`Background.image <sfdqn.contact.Background>`; the module's ``preprocess``
          method makes it from an idle frame (``preprocess(frame)[0]``).
        * ``joints``: float32, (10,) for one frame or (B, 10) for a batch.
        * ``q_values``: float32 (B, 9), as :meth:`decide` gives them (B = 1 for one frame); a
          batch may differ from single calls in the last bits (batched convolutions sum in
          another order).
        * ``action``: int64 (B,), the argmax of the Q values, the first one on ties (as
          ``np.argmax``).
        * ``contact_rate``: float64 (B,), ContactRate (Eq. 1) of the frame against
          ``background``, computed as :func:`sfdqn.contact.contact_rate` does, so it equals
          :meth:`decide`'s value exactly.

        The module reproduces :func:`sfdqn.contact.preprocess` byte for byte in torch ops, with
        OpenCV's arithmetic: the fixed-point grayscale ``(3735 B + 19235 G + 9798 R + 2^14) >>
        15`` in integers, then the ``INTER_AREA`` resize to 48x64, which for a frame that is a
        whole multiple of the image is the integer sum of each 10x10 block times
        ``float32(1 / 100)`` in float32, rounded half to even.
        Its threshold and ContactRate scale are those of :attr:`contact_cfg` at export. It also
        has the methods ``grayscale(frame)`` -> uint8 (B, 480, 640), ``preprocess(frame)`` ->
        uint8 (B, 48, 64) and ``contact_rate(image, background)`` -> float64 (B,) for
        preprocessed images (B, 48, 64). An input of the wrong dtype or shape, or non-finite
        joints, raises a ``ValueError`` in the scripted code, which names the input: it reaches
        Python as ``torch.jit.Error`` and C++ as ``torch::jit::JITException`` (a
        ``std::runtime_error``), the message ending in ``builtins.ValueError: ...``.

        The network reads the image of :attr:`image_input`: the module makes the difference or
        the mask from the preprocessed frame and ``background`` as :meth:`network_images` does
        (integer ``|I - B|``; 255 where it exceeds the threshold, else 0; the centred mask's
        shift in the same integer arithmetic, :func:`sfdqn.inputs.centre_shift`; the disc from
        the mask's pixel count and :data:`sfdqn.inputs.DISC_RANK`), so the Q
        values and the action equal :meth:`decide`'s for every input choice.

        With ``pipeline=False`` the module maps the network's images to Q values only:
        ``forward(image, joints)`` with ``image`` uint8 (B, 48, 64) (the output of
        :meth:`network_images`: the preprocessed images themselves for a raw-image network) and
        ``joints`` float32 (B, 10) returns float32 (B, 9); it does not check its inputs.

        Args:
            path: The file to write (atomically; its folder is created if missing).
            pipeline: Export the whole pipeline (True) or the network on preprocessed images.

        Raises:
            ValueError: ``pipeline=True`` and the frame of :attr:`contact_cfg` is not a whole
                multiple of its image, or is twice the image in each direction (2x2 blocks,
                which OpenCV resizes by another path that rounds half up; the module does not
                reproduce it).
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
                module = torch.jit.trace(_Exportable(self.q_net), example)
                if pipeline:
                    module = torch.jit.script(_Pipeline(module, self.contact_cfg, self.image_input))
            atomic_write(Path(path), lambda handle: torch.jit.save(module, handle))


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


_GRAY_WEIGHTS: tuple[int, int, int] = (3735, 19235, 9798)
"""OpenCV's fixed-point BGR-to-gray weights for uint8: 0.114, 0.587, 0.299 times 2^15, rounded
(``BY15``, ``GY15``, ``RY15``); they sum to 2^15, so a grey pixel keeps its level."""

_GRAY_SHIFT: int = 15
"""The binary point of :data:`_GRAY_WEIGHTS`; OpenCV adds ``2^14`` before the shift (rounding)."""


class _Pipeline(torch.nn.Module):
    """Raw frame, background and joints to Q values, action and ContactRate, for scripting.

    The TorchScript form of :meth:`SFDQNPolicy.decide` (see :meth:`SFDQNPolicy.export_torchscript`
    for its inputs and outputs). The resize is OpenCV's ``INTER_AREA`` for a frame that is a
    whole multiple of the image (its "fast" path: block sum times ``float32(1 / area)``,
    rounded half to even); a 2x2 block is excluded, as OpenCV rounds it differently (half up).

    Raises:
        ValueError: The frame of ``cfg`` is not a whole multiple of its image, or the blocks
            are 2x2.
    """

    def __init__(self, net: torch.nn.Module, cfg: ContactConfig, image_input: str = "raw") -> None:
        super().__init__()
        from sfdqn.inputs import CENTRE, DISC_RANK, INPUT_KINDS

        if image_input not in INPUT_KINDS:
            raise ValueError(f"unknown network input {image_input!r}: choose one of {INPUT_KINDS}")
        rows, cols = cfg.frame_height // cfg.image_height, cfg.frame_width // cfg.image_width
        whole = (rows * cfg.image_height, cols * cfg.image_width) == cfg.frame_shape[:2]
        if not whole or (rows, cols) == (2, 2):
            raise ValueError(
                f"the exported pipeline reproduces the resize of a frame that is a whole "
                f"multiple (other than 2x2) of the image; ContactConfig has frame "
                f"{cfg.frame_shape[:2]} and image {cfg.image_shape}"
            )
        self.net = net
        self.frame_height = cfg.frame_height
        self.frame_width = cfg.frame_width
        self.image_height = cfg.image_height
        self.image_width = cfg.image_width
        self.block_rows = rows
        self.block_cols = cols
        # OpenCV: float scale = 1.f / area; a float32 value, held exactly by a Python float
        self.area_scale = float(np.float32(1.0) / np.float32(rows * cols))
        self.threshold = cfg.threshold
        self.input_kind = INPUT_KINDS.index(image_input)  # 0 raw, 1 diff, 2 mask, 3 centred, 4 disc
        self.centre_row, self.centre_col = CENTRE
        self.register_buffer("disc_rank", torch.from_numpy(np.array(DISC_RANK)), persistent=False)
        self.pixels = float(cfg.image_height * cfg.image_width)
        self.scale = float(cfg.scale)
        self.weight_b, self.weight_g, self.weight_r = _GRAY_WEIGHTS
        self.gray_shift = _GRAY_SHIFT
        self.gray_half = 1 << (_GRAY_SHIFT - 1)
        self.joint_features = NUM_JOINT_FEATURES

    def forward(
        self, frame: torch.Tensor, background: torch.Tensor, joints: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        image = self.preprocess(frame)
        if joints.dtype != torch.float32:
            raise ValueError("joints must be float32 (5 positions in rad, 5 velocities in rad/s)")
        if joints.dim() == 1:
            joints = joints.unsqueeze(0)
        n = self.joint_features
        if joints.dim() != 2 or joints.size(1) != n or joints.size(0) != image.size(0):
            raise ValueError(
                "joints must have shape ("
                + str(n)
                + ",) for one frame or (B, "
                + str(n)
                + ") for B frames; got "
                + str(joints.shape)
                + " for "
                + str(image.size(0))
                + " frame(s)"
            )
        if not bool(torch.isfinite(joints).all()):
            raise ValueError("joints must be finite, got NaN or infinite values")
        rate = self.contact_rate(image, background)  # checks the background
        seen = image
        if self.input_kind > 0:
            diff = (image.to(torch.int32) - background.to(torch.int32)).abs()
            if self.input_kind == 1:
                seen = diff.to(torch.uint8)
            else:
                seen = torch.where(diff > self.threshold, 255, 0).to(torch.uint8)
            if self.input_kind == 3:
                seen = self.centred(seen)
            if self.input_kind == 4:
                seen = self.disc(seen)
        with torch.no_grad():  # a deployed policy: no autograd graph for the caller to free
            q = self.net(seen, joints)
        return q, torch.argmax(q, dim=1), rate

    @torch.jit.export
    def centred(self, mask: torch.Tensor) -> torch.Tensor:
        """:func:`sfdqn.inputs.network_input`'s ``centred_mask`` of masks (B, 48, 64), uint8."""
        out = torch.zeros_like(mask)
        for b in range(mask.size(0)):
            where = torch.nonzero(mask[b] > 0)
            n = where.size(0)
            if n > 0:
                rows, cols = where[:, 0], where[:, 1]
                dr = torch.div(
                    2 * self.centre_row * n - 2 * rows.sum() + n, 2 * n, rounding_mode="floor"
                )
                dc = torch.div(
                    2 * self.centre_col * n - 2 * cols.sum() + n, 2 * n, rounding_mode="floor"
                )
                rows, cols = rows + dr, cols + dc
                keep = (rows >= 0) & (rows < mask.size(1)) & (cols >= 0) & (cols < mask.size(2))
                plane = out[b]
                plane[rows[keep], cols[keep]] = 255
        return out

    @torch.jit.export
    def disc(self, mask: torch.Tensor) -> torch.Tensor:
        """:func:`sfdqn.inputs.network_input`'s ``disc`` of masks (B, 48, 64), uint8."""
        counts = (mask > 0).sum(dim=(1, 2)).view(-1, 1, 1)
        return torch.where(self.disc_rank.unsqueeze(0) < counts, 255, 0).to(torch.uint8)

    @torch.jit.export
    def grayscale(self, frame: torch.Tensor) -> torch.Tensor:
        """OpenCV's BGR-to-gray of uint8 frames (B, H, W, 3) or (H, W, 3): uint8 (B, H, W)."""
        if frame.dtype != torch.uint8:
            raise ValueError("frame must be uint8 (a raw 8-bit BGR camera frame)")
        if frame.dim() == 3:
            frame = frame.unsqueeze(0)
        if (
            frame.dim() != 4
            or frame.size(1) != self.frame_height
            or frame.size(2) != self.frame_width
            or frame.size(3) != 3
        ):
            raise ValueError(
                "frame must have shape ("
                + str(self.frame_height)
                + ", "
                + str(self.frame_width)
                + ", 3) (rows, cols, BGR) or a batch (B, "
                + str(self.frame_height)
                + ", "
                + str(self.frame_width)
                + ", 3); got "
                + str(frame.shape)
            )
        if frame.size(0) == 0:
            raise ValueError("frame is an empty batch")
        bgr = frame.to(torch.int32)
        total = (
            bgr[..., 0] * self.weight_b
            + bgr[..., 1] * self.weight_g
            + bgr[..., 2] * self.weight_r
            + self.gray_half
        )
        return torch.bitwise_right_shift(total, self.gray_shift).to(torch.uint8)

    @torch.jit.export
    def preprocess(self, frame: torch.Tensor) -> torch.Tensor:
        """:func:`sfdqn.contact.preprocess` of uint8 frames: uint8 images (B, 48, 64)."""
        gray = self.grayscale(frame).to(torch.int32)
        blocks = gray.reshape(
            gray.size(0), self.image_height, self.block_rows, self.image_width, self.block_cols
        )
        sums = blocks.sum(dim=[2, 4]).to(torch.float32)
        return torch.round(sums * self.area_scale).to(torch.uint8)

    @torch.jit.export
    def contact_rate(self, image: torch.Tensor, background: torch.Tensor) -> torch.Tensor:
        """ContactRate (Eq. 1) of preprocessed images (B, 48, 64): float64 (B,)."""
        if background.dtype != torch.uint8:
            raise ValueError("background must be uint8 (the preprocessed no-contact image)")
        if (
            background.dim() != 2
            or background.size(0) != self.image_height
            or background.size(1) != self.image_width
        ):
            raise ValueError(
                "background must be the preprocessed no-contact image of shape ("
                + str(self.image_height)
                + ", "
                + str(self.image_width)
                + "); got "
                + str(background.shape)
            )
        if image.dtype != torch.uint8:
            raise ValueError("image must be uint8 (preprocessed images)")
        if (
            image.dim() != 3
            or image.size(1) != self.image_height
            or image.size(2) != self.image_width
        ):
            raise ValueError(
                "image must be preprocessed images of shape (B, "
                + str(self.image_height)
                + ", "
                + str(self.image_width)
                + "); got "
                + str(image.shape)
            )
        diff = (image.to(torch.int32) - background.to(torch.int32)).abs()
        changed = (diff > self.threshold).sum(dim=[1, 2])
        return changed.to(torch.float64) / self.pixels * self.scale


def _differences(stored: Any, asked: Any, word: str, *, quote: bool = False) -> str:
    """The fields where dataclass ``stored`` differs from ``asked``: ``threshold 30 (given 10)``."""
    show = repr if quote else str
    return ", ".join(
        f"{k} {show(v)} ({word} {show(getattr(asked, k))})"
        for k, v in asdict(stored).items()
        if getattr(asked, k) != v
    )


def _check_file_name(path: Path, run: PolicyRun | None) -> None:
    """Refuse a policy of ``run`` named as another run's file (``<other>[.best].policy.pt``)."""
    if run is None or not path.name.endswith(POLICY_SUFFIX) or path.name == run.file_name:
        return
    raise ValueError(
        f"{path}: the file states {run.describe()}, whose file is named {run.file_name}: it is "
        f"not the policy its name stands for (swapped or copied over); give it its own name, or "
        f"a name that does not end in {POLICY_SUFFIX}"
    )


def _check_finite(state_dict: dict[str, torch.Tensor]) -> None:
    """Raise ValueError naming the weights that hold NaN or infinite values, if any."""
    bad = nonfinite_entries(state_dict)
    if bad:
        raise ValueError(f"weights hold NaN or infinite values: {', '.join(bad)}")


def _joints(joints: Any, *, single: bool) -> NDArray[np.float32]:
    """Joint readings checked as finite real numbers: shape (10,), or (n, 10) with n >= 1."""
    what = f"{NUM_JOINT_FEATURES} finite numbers (5 positions in rad, then 5 velocities in rad/s)"
    arr = np.asarray(joints)
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"joints must be {what}, got dtype {arr.dtype}")
    if single and arr.shape != (NUM_JOINT_FEATURES,):
        raise ValueError(f"joints must be {what}, got shape {arr.shape}")
    if not single and (arr.ndim != 2 or arr.shape[1] != NUM_JOINT_FEATURES or len(arr) == 0):
        raise ValueError(f"joints must be {what} per row, (n, 10) with n >= 1, got {arr.shape}")
    out = arr.astype(np.float32)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"joints must be {what}, got NaN or infinite values")
    return out


def _one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
