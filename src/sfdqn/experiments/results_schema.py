"""``results.json`` read through the studies' typed results: every section checked on read.

``results.json`` carries a checksum of its content (:func:`sfdqn.reproduce.current_results`),
which a file edited by hand fails. :func:`check_results` adds the layout: each section is read
by its study's ``from_json`` (:mod:`sfdqn.experiments.result_json`: each field's presence and
type), so a file whose checksum was made to match but whose content no study would have written
(a number where a table belongs, a field missing) is refused as well, naming the section.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from sfdqn.experiments.ablations import NetworkRow, ScalingRow, ThresholdDeltaRow
from sfdqn.experiments.background import BackgroundResult
from sfdqn.experiments.band_probe import BandProbeResult
from sfdqn.experiments.ceiling import CeilingResult
from sfdqn.experiments.closed_loop import ClosedLoopResult
from sfdqn.experiments.dataset_reading import DatasetSummary
from sfdqn.experiments.learning_result import CurveSummary, References
from sfdqn.experiments.real_frames import RealFrameResult
from sfdqn.experiments.speed_limit import SpeedLimitResult
from sfdqn.experiments.tabular import TabularResult

__all__ = ["SECTION_READERS", "check_results"]


def _each(reader: Callable[[object, str], object], what: str) -> Callable[[object], object]:
    """A reader of a JSON object of named entries, each read by ``reader``."""

    def read(d: object) -> object:
        if not isinstance(d, Mapping):
            raise ValueError(f"{what} must be a JSON object, got {type(d).__name__}")
        return {k: reader(v, f"{what} {k!r}") for k, v in d.items()}

    return read


SECTION_READERS: dict[str, Callable[[object], object]] = {
    "references": References.from_json,
    "dataset": DatasetSummary.from_json,
    "learning_curves": _each(CurveSummary.from_json, "learning curve"),
    "update_modes": _each(CurveSummary.from_json, "update mode"),
    "offline_alternatives": _each(CurveSummary.from_json, "offline alternative"),
    "band_probe": BandProbeResult.from_json,
    "closed_loop": ClosedLoopResult.from_json,
    "speed_limit": SpeedLimitResult.from_json,
    "ablations": _each(ThresholdDeltaRow.from_json, "ablation"),
    "network_ablation": _each(NetworkRow.from_json, "network ablation"),
    "input_scaling": _each(ScalingRow.from_json, "input scaling"),
    "background": BackgroundResult.from_json,
    "tabular": TabularResult.from_json,
    "ceiling": CeilingResult.from_json,
    "real_frames": RealFrameResult.from_json,
}
"""Each section of ``results.json`` and the typed reader of its study."""


def check_results(results: Mapping[str, Any]) -> None:
    """Read every section of ``results`` with its study's reader.

    Raises:
        ValueError: A section is missing, or its study's reader refuses it; the message names
            the section and the field.
    """
    for section, reader in SECTION_READERS.items():
        if section not in results:
            raise ValueError(f"results.json lacks its section {section!r}")
        try:
            reader(results[section])
        except (ValueError, TypeError, KeyError) as exc:
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise ValueError(f"results.json section {section!r}: {text}") from exc
