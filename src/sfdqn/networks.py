"""The SFDQN Q-networks of Fig. 5 (Sec. III-D, IV-C). Chapter 5.

Fig. 5: the preprocessed 64x48 GelSight image goes through convolutional layers (ReLU after
each), the joint positions and velocities through one dense layer; the two are concatenated and
followed by 2 dense layers that output one Q value per action (9). Sec. IV-C: the *shallow* model
has 2 conv layers (8 filters 4x4, then 16 filters 3x3), the *deep* model 10 (five 4x4, then five
3x3). "The fully connected layers use default settings."

What the paper leaves open, and what we chose (appendix B copies this table):

===================  ============================  ================================================
item                 our value                     reason (assumption)
===================  ============================  ================================================
conv strides         shallow (4, 2); deep          no stride/padding given. Stride 1 with no
                     (4, 1, 1, 1, 1, 2, 1, ...)    pooling gives ~40,000 image features and a first
                                                   dense layer of millions of weights; strided
                                                   convs, as in the DQN the paper builds on, cut
                                                   the cost by an order of magnitude. The first 4x4
                                                   layer uses stride 4 (non-overlapping patches):
                                                   the contact blob spans tens of pixels, and 12x16
                                                   cells still resolve its area to a few per mille.
                                                   (Halving the deep maps again at layer 2 made its
                                                   step 1.5x faster, but it then learned on 0 of 2
                                                   seeds of the synthetic data in 8,000 steps
                                                   against 1 of 2 for this one: not taken.)
conv padding         4x4 s4: 0; 4x4 s1: 1; 3x3: 1  keeps the deep stack's maps >= 4x6
deep model channels  8 (4x4 layers), 16 (3x3)      Sec. IV-C gives channels only for the shallow
                                                   model; the deep one repeats them
joint branch         Linear(10, 32) + ReLU         "a fully connected layer", width not given
dense layers         Linear(., 64) + ReLU,         "2 dense layers" after the concatenation, the
                     Linear(64, 9)                 second being the 9 Q values; 64 is a small width
                                                   that keeps per-step cost low
image input          uint8 / 255 -> [0, 1],        standard scaling; the network sees the raw 64x48
                     minus the mean training       grayscale frame (not the subtraction image),
                     image                         centred by the mean frame of D_train (a buffer
                                                   in the state_dict, so a deployed policy carries
                                                   it): the frame is mostly the gel's static
                                                   background. On the synthetic data at lr 1e-4,
                                                   uncentred inputs still gave a constant greedy
                                                   action after 8,000 minibatch steps; centred ones
                                                   reached 0.68 precision
joint input          as is (rad, rad/s)            values are O(1) already
literal variants     ``shallow_literal``,          every conv with stride 1 and no padding, for the
                     ``deep_literal``              ablation against the paper's text
===================  ============================  ================================================
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import torch
from torch import nn

from sfdqn.actions import NUM_ACTIONS
from sfdqn.config import check_bools, check_choice, check_ints, check_reals
from sfdqn.dataset import IMAGE_SHAPE, NUM_JOINT_FEATURES
from sfdqn.inputs import INPUT_KINDS, InputKind

__all__ = [
    "IMAGE_SHAPE",
    "MODEL_NAMES",
    "NUM_JOINT_FEATURES",
    "PAPER_IMAGE_INPUT",
    "ConvSpec",
    "NetworkConfig",
    "QNetwork",
    "build_q_net",
    "conv_specs",
    "conv_stack",
    "count_parameters",
]

_MEAN_CHUNK_FRAMES = 1024
"""Frames summed at a time for the mean image (memory only; the result does not depend on it)."""

_CONSTANT_STD = 1e-6
"""A training standard deviation at or below this leaves the input unscaled (it never varies)."""

ModelName = Literal["shallow", "deep", "shallow_literal", "deep_literal"]
MODEL_NAMES: tuple[str, ...] = get_args(ModelName)


@dataclass(frozen=True)
class ConvSpec:
    """One convolutional layer: ``out_channels`` filters of ``kernel`` x ``kernel``."""

    out_channels: int
    kernel: int
    stride: int
    padding: int


# Sec. IV-C filters; strides and paddings are assumptions (module table).
_SHALLOW = (ConvSpec(8, 4, 4, 0), ConvSpec(16, 3, 2, 1))
_DEEP = (  # maps: 48x64 -> 12x16 -> 11x15 -> 10x14 -> 9x13 -> 8x12 -> 4x6 (3x3 layers at 4x6)
    ConvSpec(8, 4, 4, 0),
    *(ConvSpec(8, 4, 1, 1) for _ in range(4)),
    ConvSpec(16, 3, 2, 1),
    *(ConvSpec(16, 3, 1, 1) for _ in range(4)),
)


def _literal(specs: tuple[ConvSpec, ...]) -> tuple[ConvSpec, ...]:
    return tuple(ConvSpec(s.out_channels, s.kernel, 1, 0) for s in specs)


_CONV_SPECS: dict[str, tuple[ConvSpec, ...]] = {
    "shallow": _SHALLOW,
    "deep": _DEEP,
    "shallow_literal": _literal(_SHALLOW),
    "deep_literal": _literal(_DEEP),
}


def conv_specs(model: str) -> tuple[ConvSpec, ...]:
    """The conv layers of ``model`` (one of :data:`MODEL_NAMES`)."""
    if model not in _CONV_SPECS:
        raise ValueError(f"unknown model {model!r}: choose one of {', '.join(MODEL_NAMES)}")
    return _CONV_SPECS[model]


PAPER_IMAGE_INPUT: InputKind = "raw"
"""The network input of the paper presets: the 64x48 grayscale image, the reading of Sec. III-A
("prior to feeding these images into the SFDQN", the colour is removed and the image resized).
``NetworkConfig``'s default is another (``disc``, chosen by chapter 11's numbers)."""


@dataclass(frozen=True)
class NetworkConfig:
    """The Q-network of Fig. 5. Chapter 5.

    Attributes:
        model: ``shallow`` (2 conv layers) or ``deep`` (10), Sec. IV-C; ``*_literal`` runs the
            same layers with stride 1 and no padding (the ablation). Strides are an assumption
            (module table).
        joint_units: Width of the joint branch's dense layer. Assumption: not given ("default
            settings"); 32 is ample for 10 inputs. 0 is the image-only variant (not the
            paper's Fig. 5): the joints are read and ignored, for a robot whose joint readings
            lie outside the training range (chapter 7 measures how much they move the action).
        hidden_units: Width of the first dense layer after the concatenation (the second dense
            layer outputs the 9 Q values). Assumption: not given; 64 keeps a step cheap.
        image_scale: Factor from uint8 grey level to network input. Assumption: 1/255, the
            usual scaling to [0, 1].
        joint_scale: Factor on joint positions (rad) and velocities (rad/s). Assumption: 1,
            they are O(1) already.
        center_images: Subtract the mean scaled training image (the ``image_mean`` buffer, set
            by training from D_train) before the first convolution. Assumption (module table).
        standardize_inputs: Multiply the centred image by ``image_gain`` (1 / the standard
            deviation of the training images about their mean, one number for all pixels) and
            map each joint feature to ``(x - joint_mean) * joint_gain`` (its training mean and
            1 / standard deviation; a feature that never varies is only centred). The buffers
            are set from D_train by :meth:`QNetwork.set_input_stats`. Assumption: the paper
            gives no input scaling. On the simulated data a state differs from another by about
            0.015 of the [0, 1] image range and by 0.01 rad in the joints; unscaled, the network
            sees nearly the same input everywhere and fits the mean reward only (chapter 6).
        image_input: Which image the network reads, one of
            :data:`sfdqn.inputs.INPUT_KINDS`: ``raw`` (the 64x48 grayscale image),
            ``difference`` (``|I - B|`` against the stored no-contact image), ``mask`` (the
            threshold filter's pixels, 255 or 0), ``centred_mask`` (the mask moved so that its
            centroid lies on the image centre) or ``disc`` (the mask's pixel count drawn as a
            disc on the centre: ContactRate as an image). The last two are not readings of
            the paper but choices for a real sensor, whose contacts lie anywhere on the gel and
            look unlike the simulated ones (:mod:`sfdqn.inputs`). Sec. III-D feeds "the
            preprocessed image" without saying which stage. The paper presets
            (:meth:`sfdqn.dqn.DQNConfig.paper`, ``smoke``, and so every
            :class:`~sfdqn.presets.ReproduceConfig` preset) read ``raw``, because Sec. III-A
            says that "prior to feeding these images into the SFDQN" it removes the colour and
            resizes to 64x48, and only then turns to the background and ContactRate: the
            reading chapters 5-7 and the claims are judged on. The default is ``disc``, the
            input for a policy of one's own and for a real sensor. Assumption, chosen by
            chapter 11's input study (:mod:`sfdqn.experiments.input_study`), which measures
            every input on the 48 real presses, on simulated states of the same ContactRate
            and in closed loop (the numbers are there, computed, not here). The disc is a
            hand-made contact-area feature, not the paper's end-to-end reading of the image.
            At the larger step delta = 0.001 the conditions map compares it with the mask.
            Training needs the
            datasets' backgrounds (:func:`sfdqn.inputs.dataset_input`) and deployment a
            captured background (:class:`sfdqn.policy.SFDQNPolicy`).
    """

    model: ModelName = "shallow"
    joint_units: int = 32
    hidden_units: int = 64
    image_scale: float = 1.0 / 255.0
    joint_scale: float = 1.0
    center_images: bool = True
    standardize_inputs: bool = True
    image_input: InputKind = "disc"

    def __post_init__(self) -> None:
        if not isinstance(self.model, str):
            raise TypeError(f"NetworkConfig.model must be a model name, got {self.model!r}")
        conv_specs(self.model)
        check_ints(self, "joint_units", low=0)
        check_ints(self, "hidden_units", low=1)
        check_reals(self, "image_scale", "joint_scale", low=0.0, low_open=True)
        check_bools(self, "center_images", "standardize_inputs")
        check_choice(self, "image_input", INPUT_KINDS)


class QNetwork(nn.Module):
    """Q(s, .; theta): image and joints in, 9 Q values out (Fig. 5).

    ``set_input_stats`` stores the training statistics that ``center_images`` and
    ``standardize_inputs`` use (buffers: part of the ``state_dict``).

    ``forward(image, joints)`` takes ``image`` (B, 48, 64) or (B, 1, 48, 64), uint8 grey levels
    or floats already scaled, and ``joints`` (B, 10) float; it returns (B, 9).
    """

    image_mean: torch.Tensor
    image_gain: torch.Tensor
    joint_mean: torch.Tensor
    joint_gain: torch.Tensor

    def __init__(self, cfg: NetworkConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.image_branch = conv_stack(cfg.model)
        with torch.no_grad():
            num_image_features = self.image_branch(torch.zeros(1, 1, *IMAGE_SHAPE)).shape[1]
        if num_image_features < 1:
            raise ValueError(f"model {cfg.model!r} leaves no image features at {IMAGE_SHAPE}")
        self.num_image_features = int(num_image_features)
        # mean scaled training image (zeros until training sets it); part of the state_dict
        self.register_buffer("image_mean", torch.zeros(1, 1, *IMAGE_SHAPE))
        # input standardisation (ones and zeros until training sets them)
        self.register_buffer("image_gain", torch.ones(1))
        self.register_buffer("joint_mean", torch.zeros(NUM_JOINT_FEATURES))
        self.register_buffer("joint_gain", torch.ones(NUM_JOINT_FEATURES))
        with warnings.catch_warnings():  # joint_units = 0 (image only): an empty layer
            warnings.filterwarnings("ignore", "Initializing zero-element", UserWarning)
            joint = nn.Linear(NUM_JOINT_FEATURES, cfg.joint_units)
        self.joint_branch = nn.Sequential(joint, nn.ReLU())
        self.head = nn.Sequential(
            nn.Linear(self.num_image_features + cfg.joint_units, cfg.hidden_units),
            nn.ReLU(),
            nn.Linear(cfg.hidden_units, NUM_ACTIONS),
        )

    @torch.no_grad()
    def set_image_mean(self, images: torch.Tensor) -> None:
        """Set ``image_mean`` from uint8 training images (F, 48, 64) or (F, 1, 48, 64)."""
        if images.ndim == 3:
            images = images.unsqueeze(1)
        if len(images) == 0:
            raise ValueError("cannot take the mean of no images")
        total = torch.zeros_like(self.image_mean, dtype=torch.float64)
        for start in range(0, len(images), _MEAN_CHUNK_FRAMES):  # bounded float64 memory
            total += images[start : start + _MEAN_CHUNK_FRAMES].sum(dim=0, dtype=torch.float64)
        self.image_mean.copy_(total / len(images) * self.cfg.image_scale)

    @torch.no_grad()
    def set_input_stats(self, images: torch.Tensor, joints: torch.Tensor) -> None:
        """Set ``image_mean``, ``image_gain``, ``joint_mean`` and ``joint_gain`` from D_train.

        Args:
            images: uint8 training images (F, 48, 64) or (F, 1, 48, 64).
            joints: Their joint features (F, 10), float.
        """
        if joints.ndim != 2 or joints.shape[1] != NUM_JOINT_FEATURES or len(joints) != len(images):
            raise ValueError(
                f"joints must have shape ({len(images)}, {NUM_JOINT_FEATURES}), got "
                f"{tuple(joints.shape)}"
            )
        self.set_image_mean(images)
        if images.ndim == 3:
            images = images.unsqueeze(1)
        mean = self.image_mean.double() / self.cfg.image_scale  # grey levels
        squares = torch.zeros((), dtype=torch.float64)
        for start in range(0, len(images), _MEAN_CHUNK_FRAMES):
            chunk = images[start : start + _MEAN_CHUNK_FRAMES].double() - mean
            squares += chunk.square().sum()
        std = float(squares / images.numel()) ** 0.5 * self.cfg.image_scale
        self.image_gain.fill_(1.0 / std if std > _CONSTANT_STD else 1.0)
        scaled = joints.double() * self.cfg.joint_scale
        self.joint_mean.copy_(scaled.mean(dim=0))
        joint_std = scaled.std(dim=0, correction=0)
        self.joint_gain.copy_(
            torch.where(joint_std > _CONSTANT_STD, 1.0 / joint_std, torch.ones_like(joint_std))
        )

    def prepare(
        self, image: torch.Tensor, joints: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Check shapes and scale inputs: (B, 1, 48, 64) float image, (B, 10) float joints."""
        if image.ndim == 3:
            image = image.unsqueeze(1)
        if image.ndim != 4 or tuple(image.shape[1:]) != (1, *IMAGE_SHAPE):
            raise ValueError(
                f"image must have shape (B, {IMAGE_SHAPE[0]}, {IMAGE_SHAPE[1]}) or "
                f"(B, 1, {IMAGE_SHAPE[0]}, {IMAGE_SHAPE[1]}), got {tuple(image.shape)}"
            )
        if joints.ndim != 2 or joints.shape[1] != NUM_JOINT_FEATURES or len(joints) != len(image):
            raise ValueError(
                f"joints must have shape ({len(image)}, {NUM_JOINT_FEATURES}), got "
                f"{tuple(joints.shape)}"
            )
        if image.dtype == torch.uint8:
            image = image.float().mul_(self.cfg.image_scale)
        if self.cfg.joint_scale != 1.0:
            joints = joints * self.cfg.joint_scale
        return image, joints

    def input_standardisation(self) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        """The centring and scaling :meth:`q_values` applies, as NumPy float32 values.

        Returns the mean image (flat; zeros without ``center_images``), the image gain, the joint
        means and the joint gains (1, zeros and ones without ``standardize_inputs``). The
        compiled engine (:mod:`sfdqn.engines.compiled`) reads them here, once.
        """
        mean = self.image_mean.detach().cpu().numpy().reshape(-1).astype(np.float32)
        joint_mean = self.joint_mean.detach().cpu().numpy().astype(np.float32)
        joint_gain = self.joint_gain.detach().cpu().numpy().astype(np.float32)
        if not self.cfg.center_images:
            mean = np.zeros_like(mean)
        if not self.cfg.standardize_inputs:
            return mean, 1.0, np.zeros_like(joint_mean), np.ones_like(joint_gain)
        return mean, float(self.image_gain.item()), joint_mean, joint_gain

    def merged_features(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """The concatenated image and joint branches (Fig. 5) of inputs :meth:`prepare` made.

        Centred and standardised first, as the network's config says; :meth:`q_values` puts
        the dense layers on top (another library's heads can too).
        """
        if self.cfg.center_images:
            image = image - self.image_mean
        if self.cfg.standardize_inputs:
            image = image * self.image_gain
            joints = (joints - self.joint_mean) * self.joint_gain
        return torch.cat([self.image_branch(image), self.joint_branch(joints)], dim=1)

    def q_values(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """Q values from inputs already prepared by :meth:`prepare` (no checks: the fast path)."""
        return self.head(self.merged_features(image, joints))

    def forward(self, image: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """Q(s, a) for every action: (B, 9)."""
        return self.q_values(*self.prepare(image, joints))


def conv_stack(model: str, channels: int = 1) -> nn.Sequential:
    """Fig. 5's image branch of ``model``: its conv layers, a ReLU after each, then a flatten.

    The layers are made in that order (so a seeded torch draws their weights alike wherever
    the branch is built: :class:`QNetwork`, Stable-Baselines3's feature extractor of
    :mod:`sfdqn.experiments.online`).
    """
    layers: list[nn.Module] = []
    for spec in conv_specs(model):
        layers += [
            nn.Conv2d(channels, spec.out_channels, spec.kernel, spec.stride, spec.padding),
            nn.ReLU(),
        ]
        channels = spec.out_channels
    return nn.Sequential(*layers, nn.Flatten())


def build_q_net(cfg: NetworkConfig | str = "shallow") -> QNetwork:
    """A Q-network for ``cfg`` (or a model name with the other fields at their defaults)."""
    if isinstance(cfg, str):
        cfg = NetworkConfig(model=cfg)  # type: ignore[arg-type]
    return QNetwork(cfg)


def count_parameters(net: nn.Module) -> int:
    """Trainable parameters of ``net``."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
