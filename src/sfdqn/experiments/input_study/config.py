"""The input study's settings: its files, version, seeds, sensors and flags (chapter 11).

:func:`study_dqn` is the network each input trains (the first model of the preset, reading that
image), :func:`study_file` the study's file in the store, :class:`InputStudyConfig` the flags of
``sfdqn input-study``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from sfdqn.inputs import INPUT_KINDS, InputKind

if TYPE_CHECKING:
    from sfdqn.dqn import DQNConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "BENCHMARK_SETS",
    "DEFAULT_SEEDS",
    "INPUTS_VERSION",
    "SENSORS",
    "STUDY_FILE",
    "THRESHOLD_SHIFTS",
    "InputStudyConfig",
    "check_args",
    "study_dqn",
    "study_file",
]

STUDY_FILE = "inputs.json"
"""The study's file in the store (beside the sweeps, outside ``results.json``'s key)."""

INPUTS_VERSION: int = 7
"""Part of the key of ``inputs.json``; bump it when the study's arithmetic or output changes.
2: each kind trains a network whose config names it (``NetworkConfig.image_input``), on the
dataset's recorded backgrounds; the real presses go through the policy's own pipeline.
3: "final" precision is the book's (:func:`sfdqn.metrics.curve_final`, the mean of the last
evaluations), as the learning curves and the map read it; the last evaluation is kept as
``last_precision``.
4: each run's training key covers the contact config its policy files carry.
5: each run holds its weights' learned boundaries on D_test (``boundaries``,
:func:`sfdqn.experiments.boundaries.switch_points`).
6: each weights' greedy action on every real press (``actions``) and its scores with the
threshold filter moved by each of :data:`THRESHOLD_SHIFTS` (``thresholds``).
7: each shifted score also holds the class-balanced precision on the D_test states matched to
the presses by their ContactRate at the moved threshold (``simulated_real``): the goal's gap
at each threshold, not its real-press half alone."""

THRESHOLD_SHIFTS: tuple[int, ...] = (-1, 1)
"""Grey levels by which the study moves the threshold filter of Sec. III-A (the whole pipeline:
each real press's ContactRate, so its band class, and the policy's own input) to see how far a
real-frame score rests on the threshold chapter 1 chose. Assumption: one grey level either way,
the least change of the filter; a press a changed pixel from a band edge can change its class."""


BENCHMARK_SETS: tuple[str, ...] = ("real", "semi-real", "simulated", "simulated-real")
"""The sets of :func:`sfdqn.experiments.real_frames.real_frame_benchmark` the study keeps."""

SENSORS: tuple[str, ...] = ("default", "randomized")
"""The simulated sensors the study can collect with: the preset's, or
:meth:`sfdqn.sim.gelsight.GelSightConfig.randomized` (each episode's camera drawn from a
shifted, re-lit real background with scaled noise)."""


def study_dqn(
    cfg: ReproduceConfig,
    num_steps: int | None = None,
    *,
    image_only: bool = False,
    kind: str | None = None,
) -> DQNConfig:
    """``cfg.dqn`` for the first model of ``cfg.models``, with M = ``num_steps`` when given.

    With ``image_only``, the network without its joint input (``joint_units = 0``); with
    ``kind``, the network that reads that image (``NetworkConfig.image_input``).
    """
    network = replace(cfg.dqn.network, model=cfg.models[0])
    if kind is not None:
        network = replace(network, image_input=kind)
    if image_only:
        network = replace(network, joint_units=0)
    dqn = replace(cfg.dqn, network=network)
    return dqn if num_steps is None else replace(dqn, num_steps=int(num_steps))


DEFAULT_SEEDS: tuple[int, ...] = (0, 1, 2)
"""The study's training seeds unless told otherwise (chapter 11's table)."""


def study_file(image_only: bool = False, seeds: Sequence[int] = DEFAULT_SEEDS) -> str:
    """The study's file in the store: :data:`STUDY_FILE` or its image-only variant's.

    Seeds other than :data:`DEFAULT_SEEDS` get a file of their own (``inputs-seeds-0-9.json``
    for seeds 0 to 9), so a longer study does not replace chapter 11's table.
    """
    name = STUDY_FILE.replace(".json", "-image-only.json") if image_only else STUDY_FILE
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds is empty: a study needs at least one training seed")
    if seeds == DEFAULT_SEEDS:
        return name
    if seeds == tuple(range(seeds[0], seeds[0] + len(seeds))):
        tag = f"{seeds[0]}-{seeds[-1]}"
    else:
        tag = "-".join(str(s) for s in seeds)
    return name.replace(".json", f"-seeds-{tag}.json")


def check_args(kinds: Any, seeds: Any, num_steps: Any) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """``kinds`` and ``seeds`` checked and as tuples; ``num_steps`` checked (None or M >= 1).

    Raises:
        TypeError: ``kinds`` or ``seeds`` is not a non-empty sequence.
        ValueError: An unknown or repeated kind, a negative or repeated seed, a bad M.
    """
    if isinstance(kinds, str) or not isinstance(kinds, Sequence) or len(kinds) == 0:
        raise TypeError(f"kinds must be a non-empty sequence of {INPUT_KINDS}, got {kinds!r}")
    unknown = [k for k in kinds if k not in INPUT_KINDS]
    if unknown:
        raise ValueError(f"unknown network input(s) {unknown}: choose from {INPUT_KINDS}")
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"kinds must be distinct, got {list(kinds)}")
    if isinstance(seeds, str) or not isinstance(seeds, Sequence) or len(seeds) == 0:
        raise TypeError(f"seeds must be a non-empty sequence of integers, got {seeds!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {list(seeds)}")
    if num_steps is not None and (
        isinstance(num_steps, bool) or not isinstance(num_steps, int | np.integer) or num_steps < 1
    ):
        raise ValueError(f"num_steps must be a positive integer or None, got {num_steps!r}")
    return tuple(str(k) for k in kinds), tuple(int(s) for s in seeds)


@dataclass(frozen=True)
class InputStudyConfig:
    """The arguments of :func:`input_study` that ``sfdqn input-study`` takes as flags.

    The command runs :func:`input_study` with them on the preset's config and store (the store's
    ``sensor-randomized`` folder for ``sensor = "randomized"``, :func:`sensor_variant`).

    Attributes:
        steps: M of every run (default: the preset's dqn.num_steps).
        seeds: Training seeds, distinct and non-negative; seeds other than 0 1 2 write a file
            of their own (inputs-seeds-0-9.json for 0 to 9).
        kinds: The network inputs to compare, distinct (Sec. III-A): the raw image I,
            the difference ``|I - B|``, the threshold mask, the mask centred on its contact, or its
            area drawn as a disc.
        image_only: Train the image-only network (joint_units = 0: the joints are ignored)
            instead of Fig. 5's; its own file (inputs-image-only.json).
        sensor: The simulated sensor to collect with: default, the preset's; randomized, each
            episode's camera drawn from a shifted, re-lit real background, its dataset and
            results in the results folder's sensor-randomized/.
    """

    steps: int | None = None
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    kinds: tuple[InputKind, ...] = INPUT_KINDS  # type: ignore[assignment]
    image_only: bool = False
    sensor: Literal["default", "randomized"] = "default"

    def __post_init__(self) -> None:
        steps = self.steps
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)):
            raise TypeError(f"steps must be an int or None, got {steps!r}")
        if steps is not None and steps < 1:
            raise ValueError(f"steps must be a positive integer (M), got {steps}")
        kinds, seeds = check_args(self.kinds, self.seeds, steps)
        if self.sensor not in SENSORS:
            raise ValueError(f"unknown sensor {self.sensor!r}: choose one of {SENSORS}")
        if not isinstance(self.image_only, bool):
            raise TypeError(f"image_only must be a bool, got {self.image_only!r}")
        object.__setattr__(self, "kinds", kinds)
        object.__setattr__(self, "seeds", seeds)
