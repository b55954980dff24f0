"""What ``sfdqn reproduce`` runs: the presets of the book, the paper and the tests. Chapters 4-9.

:class:`ReproduceConfig` holds every setting of every stage; :data:`PRESETS` names its three
runs. It imports no study (the settings of the studies it composes come from
:mod:`sfdqn.experiments.study_configs`), so every module of the package reads it from here, and
:mod:`sfdqn.reproduce`, which runs the studies, sits above them all.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields

from sfdqn.config import check_counts, check_instance, check_ints, check_names, check_tuple
from sfdqn.dataset import DatasetConfig
from sfdqn.dqn import DQNConfig
from sfdqn.env import EnvConfig
from sfdqn.experiments.study_configs import BandProbeConfig, CeilingConfig
from sfdqn.following import ClosedLoopConfig
from sfdqn.networks import MODEL_NAMES
from sfdqn.runtime import RuntimeConfig

__all__ = ["PRESETS", "ReproduceConfig"]

PRESETS: tuple[str, ...] = ("companion", "paper", "smoke")
"""``companion``: the book; ``paper``: the paper's values, delta 0.2 rad too; ``smoke``: tests."""


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``sfdqn reproduce`` runs. ``companion()`` is the book; ``smoke()`` is for tests.

    "paper" means one thing across the configs: the paper's values where it gives them
    (``ArmConfig.paper()``, ``EnvConfig.paper()``, ``DatasetConfig.paper()``,
    ``DQNConfig.paper()``). The book's run is not that: it keeps every value the paper gives but
    the action step, delta = 0.0003 rad instead of Sec. III-B's 0.2 rad (with rigid contact
    0.2 rad moves the sensor by centimetres against a gel a few millimetres thick; chapter 8
    measures both), so its preset is called ``companion``. ``paper()`` runs the same pipeline
    with 0.2 rad.

    Attributes:
        preset: ``companion``, ``paper`` or ``smoke``; names the results folder.
        dataset: N and the split (Sec. IV-C: N = 12,000).
        env: The simulated world of the dataset and the closed-loop tests.
        dqn: Algorithm 2's schedule (Sec. IV-C: M = 20,000, T = 10, C = 500, E = 100).
        models: The Q-networks of Fig. 5 to train.
        seeds: Training seeds of the learning curves (every model unless ``model_seeds`` says
            fewer). Not the paper's: it shows one run per model. Assumption: 10, enough for
            a 95 % bootstrap interval over seeds of the final precision a few points wide.
        model_seeds: Models trained with fewer seeds than ``seeds``: (model, n) takes the first
            n. Assumption: 5 for the 10-conv model, whose runs cost about 4x the 2-conv ones.
        data_seed: Seed of the dataset collection and the split.
        closed_loop: Steps and surfaces of the closed-loop tests (Sec. V-C).
        closed_loop_seeds: World seeds of the closed-loop tests; every controller gets the same.
        base_speeds: Base speeds of the speed-limit sweep, mm per step.
        finger_periods: Periods of the moving finger of the speed-limit sweep, steps.
        ablation_seeds: Seeds (the first of ``seeds``) of every ablation, offline alternative
            and the other update mode, each at the paper's M. Assumption: 3, the fewest that
            give an interval.
        literal_steps: M of the literal-network ablation (tens of ms a step). Assumption: 1,000:
            the full M would cost more than the rest of the book.
        literal_eval_every: E of the literal-network ablation. Assumption: 200, twice
            Sec. IV-C's E: one evaluation of a literal network on D_test and D_val costs
            seconds, most of the ablation's time at E = 100.
        ablation_units: N of the datasets of the threshold and delta ablations. Assumption:
            4,000, a third of the paper's N, to keep the whole run in minutes.
        workers: Runtime, not science: training runs at a time, each in its own process.
            Results do not depend on it. Default: 2, the cores of the reference machine.
        ceiling: Subset, horizon and rollouts of the lookahead estimate of chapter 9
            (:class:`sfdqn.experiments.ceiling.CeilingConfig`).
        band_probe: The supervised probe of chapter 6
            (:class:`sfdqn.experiments.band_probe.BandProbeConfig`).
        runtime: Runtime, not science: how every training run executes (threads, engine,
            kernels, checkpoints; :class:`sfdqn.runtime.RuntimeConfig`). It moves the low
            digits of the weights, so stored runs are keyed by it. The smoke preset
            checkpoints every 20 timeSteps.
    """

    preset: str = "companion"
    dataset: DatasetConfig = field(default_factory=DatasetConfig.paper)
    env: EnvConfig = field(default_factory=EnvConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig.paper)
    models: tuple[str, ...] = ("shallow", "deep")
    seeds: tuple[int, ...] = tuple(range(10))
    model_seeds: tuple[tuple[str, int], ...] = (("deep", 5),)
    data_seed: int = 0
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    closed_loop_seeds: tuple[int, ...] = (100, 101, 102)
    base_speeds: tuple[float, ...] = (0.1, 0.2, 0.4, 0.8, 1.6)
    finger_periods: tuple[float, ...] = (80.0, 40.0, 20.0, 10.0, 5.0)
    ablation_seeds: int = 3
    literal_steps: int = 1_000
    literal_eval_every: int = 200
    ablation_units: int = 4_000
    workers: int = 2
    ceiling: CeilingConfig = field(default_factory=CeilingConfig)
    band_probe: BandProbeConfig = field(default_factory=BandProbeConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}: choose one of {PRESETS}")
        for part in fields(self):  # each config part is of its default's type
            if part.default_factory is not MISSING:
                check_instance(self, part.name, type(part.default_factory()))
        check_names(self, "models", MODEL_NAMES)
        for name in ("seeds", "closed_loop_seeds"):
            check_tuple(self, name, "int", min_length=1, low=0, distinct=True)
        for name in ("base_speeds", "finger_periods"):
            check_tuple(self, name, "real", min_length=1, low=0.0, low_open=True)
        check_ints(self, "data_seed", low=0)
        check_ints(self, "ablation_units", "workers", low=1)
        check_ints(self, "literal_eval_every", low=1)
        check_ints(self, "literal_steps", low=self.literal_eval_every)  # one evaluation at least
        check_ints(self, "ablation_seeds", low=1, high=len(self.seeds))
        check_counts(self, "model_seeds", MODEL_NAMES, high=len(self.seeds))

    def seeds_of(self, model: str) -> tuple[int, ...]:
        """The training seeds of ``model``'s learning curves."""
        n = dict(self.model_seeds).get(model, len(self.seeds))
        return self.seeds[:n]

    @property
    def ablation_seed_list(self) -> tuple[int, ...]:
        """The seeds of the ablations and offline alternatives: the first ``ablation_seeds``."""
        return self.seeds[: self.ablation_seeds]

    @classmethod
    def companion(cls) -> ReproduceConfig:
        """The book's run: the paper's N, M, T, C, E in the companion's world (delta 0.0003 rad)."""
        return cls(env=EnvConfig.companion())

    @classmethod
    def paper(cls) -> ReproduceConfig:
        """The paper's values wherever it gives them, delta = 0.2 rad included (Sec. III-B)."""
        return cls(preset="paper", env=EnvConfig.paper())

    @classmethod
    def smoke(cls) -> ReproduceConfig:
        """A run of seconds for tests and ``SFDQN_PRESET=smoke`` notebooks (no paper values)."""
        return cls(
            preset="smoke",
            dataset=DatasetConfig.smoke(),
            env=EnvConfig.smoke(),
            dqn=DQNConfig.smoke(),
            seeds=(0, 1, 2),
            model_seeds=(("deep", 2),),
            ablation_seeds=2,
            closed_loop=ClosedLoopConfig(steps=20, surfaces=("flat", "plank")),
            closed_loop_seeds=(100,),
            base_speeds=(0.2, 1.6),
            finger_periods=(40.0, 10.0),
            literal_steps=20,
            literal_eval_every=10,
            ablation_units=200,
            ceiling=CeilingConfig.smoke(),
            band_probe=BandProbeConfig.smoke(),
            runtime=RuntimeConfig(checkpoint_every=20),
        )

    @classmethod
    def named(cls, preset: str) -> ReproduceConfig:
        """The preset called ``preset``."""
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}: choose one of {PRESETS}")
        return {"companion": cls.companion, "paper": cls.paper, "smoke": cls.smoke}[preset]()
