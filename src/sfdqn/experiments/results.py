"""``results.json`` as one typed value: each section its study's result. Chapters 4-9.

:func:`sfdqn.reproduce.reproduce` writes ``results.json`` and returns it as a :class:`Results`;
every reader of the book (the claims table, the bottom line, chapter 8's and chapter 9's
answers) takes this value, never the JSON. :meth:`Results.from_json` reads each section with its
study's ``from_json`` (:mod:`sfdqn.experiments.result_json`: each field's presence and type), so
a file whose checksum was made to match but whose content no study would have written (a number
where a table belongs, a field missing) is refused, naming the section; and
:meth:`Results.to_json` gives back the same JSON, number for number.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.ablations import NetworkRow, ScalingRow, ThresholdDeltaRow
from sfdqn.experiments.background import BackgroundResult
from sfdqn.experiments.band_probe import BandProbeResult
from sfdqn.experiments.ceiling.result import CeilingResult
from sfdqn.experiments.closed_loop import ClosedLoopResult
from sfdqn.experiments.dataset_reading import DatasetSummary
from sfdqn.experiments.learning_result import CurveSummary, LearningCurvesResult, References
from sfdqn.experiments.real_frames.result import RealFrameResult
from sfdqn.experiments.speed_limit import SpeedLimitResult
from sfdqn.experiments.tabular import TabularResult

__all__ = ["SECTIONS", "Results"]

T = TypeVar("T")


def _each(reader: Callable[[object, str], T], d: object, what: str) -> dict[str, T]:
    """A JSON object of named entries, each read by ``reader``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{what} must be a JSON object, got {type(d).__name__}")
    return {str(k): reader(v, f"{what} {k!r}") for k, v in d.items()}


SECTIONS: tuple[str, ...] = (
    "references",
    "test_class_shares",
    "dataset",
    "learning_curves",
    "update_modes",
    "band_probe",
    "closed_loop",
    "speed_limit",
    "ablations",
    "network_ablation",
    "input_scaling",
    "offline_alternatives",
    "background",
    "tabular",
    "ceiling",
    "real_frames",
)
"""The sections of ``results.json`` that a study made, in the order ``reproduce`` writes them."""


@dataclass(frozen=True, eq=False)
class Results:
    """Every study of ``sfdqn reproduce``, typed: what ``results.json`` holds.

    Attributes:
        preset: The preset the results were made with.
        references: Precision of the simple policies and the oracles on D_test (chapter 6).
        test_class_shares: (3,) D_test's share of states below, in and above the band.
        dataset: The dataset of Algorithm 1 and its split (chapter 4).
        learning_curves: Model -> its curves over seeds (chapter 6, Fig. 7).
        update_modes: ``"<model> <update>"`` -> the curves in the other update reading.
        band_probe: The supervised probe of the band (chapter 6).
        closed_loop: Every controller on every surface and world seed (chapter 7).
        speed_limit: Share in band against speed and step (chapter 7).
        ablations: Threshold and delta ablations, by label (chapter 8).
        network_ablation: The network ablation, by model (chapter 8).
        input_scaling: With and without the input standardisation (chapter 8).
        offline_alternatives: Offline learner -> its curves (chapter 8).
        background: The membrane's background shifts (chapter 8).
        tabular: The tabular learners on ContactRate bins (chapter 9).
        ceiling: The lookahead estimate of Eq. 2's greedy precision (chapter 9).
        real_frames: The policies on the real GelSight presses (chapter 12).
        timings: Stage -> seconds it took in the run that made the file.
        total_seconds: Seconds of that run.
        results_key: The key of what the results were made from (config, source, files).
    """

    preset: str
    references: References
    test_class_shares: NDArray[np.float64]
    dataset: DatasetSummary
    learning_curves: Mapping[str, CurveSummary]
    update_modes: Mapping[str, CurveSummary]
    band_probe: BandProbeResult
    closed_loop: ClosedLoopResult
    speed_limit: SpeedLimitResult
    ablations: Mapping[str, ThresholdDeltaRow]
    network_ablation: Mapping[str, NetworkRow]
    input_scaling: Mapping[str, ScalingRow]
    offline_alternatives: Mapping[str, CurveSummary]
    background: BackgroundResult
    tabular: TabularResult
    ceiling: CeilingResult
    real_frames: RealFrameResult
    timings: Mapping[str, float]
    total_seconds: float
    results_key: str

    @property
    def learning(self) -> LearningCurvesResult:
        """Chapter 6's study: the learning curves, the references and D_test's class shares."""
        return LearningCurvesResult(self.learning_curves, self.references, self.test_class_shares)

    @classmethod
    def from_json(cls, d: object, where: str = "results.json") -> Results:
        """The results from ``results.json``'s layout (its checksum is the store's to check).

        Raises:
            ValueError: A section is missing, or its study's reader refuses it; the message names
                the section and the field.
        """
        d = rj.record(d, where)
        for section in SECTIONS:
            if section not in d:
                raise ValueError(f"{where} lacks its section {section!r}")

        def read(section: str, reader: Callable[[object], T]) -> T:
            try:
                return reader(d[section])
            except (ValueError, TypeError, KeyError) as exc:
                text = " ".join(str(exc).split()) or type(exc).__name__
                raise ValueError(f"{where} section {section!r}: {text}") from exc

        shares = read("test_class_shares", lambda v: rj.array({"v": v}, "v", "shares", 1))
        timings = read(
            "timings", lambda v: {k: rj.number(v, k, "timings") for k in rj.record(v, "timings")}
        )
        return cls(
            preset=str(read("preset", lambda v: rj.text({"preset": v}, "preset", where))),
            references=read("references", References.from_json),
            test_class_shares=shares,
            dataset=read("dataset", DatasetSummary.from_json),
            learning_curves=read(
                "learning_curves", lambda v: _each(CurveSummary.from_json, v, "learning curve")
            ),
            update_modes=read(
                "update_modes", lambda v: _each(CurveSummary.from_json, v, "update mode")
            ),
            band_probe=read("band_probe", BandProbeResult.from_json),
            closed_loop=read("closed_loop", ClosedLoopResult.from_json),
            speed_limit=read("speed_limit", SpeedLimitResult.from_json),
            ablations=read(
                "ablations", lambda v: _each(ThresholdDeltaRow.from_json, v, "ablation")
            ),
            network_ablation=read(
                "network_ablation", lambda v: _each(NetworkRow.from_json, v, "network ablation")
            ),
            input_scaling=read(
                "input_scaling", lambda v: _each(ScalingRow.from_json, v, "input scaling")
            ),
            offline_alternatives=read(
                "offline_alternatives",
                lambda v: _each(CurveSummary.from_json, v, "offline alternative"),
            ),
            background=read("background", BackgroundResult.from_json),
            tabular=read("tabular", TabularResult.from_json),
            ceiling=read("ceiling", CeilingResult.from_json),
            real_frames=read("real_frames", RealFrameResult.from_json),
            timings=timings,
            total_seconds=read("total_seconds", lambda v: rj.number({"s": v}, "s", where)),
            results_key=str(read("results_key", lambda v: rj.text({"k": v}, "k", where))),
        )

    def to_json(self) -> dict[str, object]:
        """``results.json``'s layout (without its checksum, which ``reproduce`` adds)."""

        def each(rows: Mapping[str, Any]) -> dict[str, object]:
            return {k: v.to_json() for k, v in rows.items()}

        return {
            "preset": self.preset,
            "references": self.references.to_json(),
            "test_class_shares": self.test_class_shares.tolist(),
            "dataset": self.dataset.to_json(),
            "learning_curves": each(self.learning_curves),
            "update_modes": each(self.update_modes),
            "band_probe": self.band_probe.to_json(),
            "closed_loop": self.closed_loop.to_json(),
            "speed_limit": self.speed_limit.to_json(),
            "ablations": each(self.ablations),
            "network_ablation": each(self.network_ablation),
            "input_scaling": each(self.input_scaling),
            "offline_alternatives": each(self.offline_alternatives),
            "background": self.background.to_json(),
            "tabular": self.tabular.to_json(),
            "ceiling": self.ceiling.to_json(),
            "real_frames": self.real_frames.to_json(),
            "timings": dict(self.timings),
            "total_seconds": self.total_seconds,
            "results_key": self.results_key,
        }
