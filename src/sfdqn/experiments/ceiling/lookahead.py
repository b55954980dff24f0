"""The lookahead estimate on many of D_test's states: chapter 9's long study (``sfdqn lookahead``).

The book's lookahead (:func:`~sfdqn.experiments.ceiling.ceiling_study`, in ``sfdqn reproduce``)
rests on 16 states, so its interval over states is wide and its estimate one draw of few. This
study runs the
same estimate (the same horizon, discount, ties and rollout seeds) on a larger stratified
sample of D_test's distinct states, cached apart as :data:`LOOKAHEAD_FILE` so that the book's
16-state result and ``results.json`` stay as they are; chapter 9 and the introduction read it
where it is stored (:func:`stored_lookahead`) and show a box with its command where it is not.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from sfdqn.config import check_ints, check_tuple
from sfdqn.experiments.ceiling.config import CeilingConfig
from sfdqn.experiments.ceiling.result import CeilingResult

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig

__all__ = ["LOOKAHEAD_FILE", "LookaheadConfig", "lookahead_study", "stored_lookahead"]

LOOKAHEAD_FILE = "lookahead.json"
"""The study's file in the preset's results folder; not a stage input of ``reproduce``."""


@dataclass(frozen=True)
class LookaheadConfig:
    """The sample of the long lookahead study (the preset's other settings).

    Every setting but these three is the preset's
    :class:`~sfdqn.experiments.ceiling.CeilingConfig`.

    Attributes:
        states_per_class: D_test's distinct states drawn below, in and above the band (all of a
            class that has fewer). Assumption: (100, 300, 100), 500 states, because 500 is
            the least sample the lookahead should rest on (a fifth of D_test's distinct
            states) and costs minutes on two cores; the band is sampled more, as in the
            book's (3, 10, 3), because there Eq. 2 and the paper's rule can disagree, and
            class results are weighted back by D_test's class shares.
        rollouts: Rollouts per (state, action). Assumption: 2, the book's, so the two estimates
            differ in their states only.
        tie_rollouts: Rollouts in all of a state whose first ``rollouts`` leave a near-tie
            (:func:`~sfdqn.experiments.ceiling.study.refine_near_ties`); 0 for none.
            Assumption: 6, three times as many, which shrinks the standard error of a
            near-tie by a factor of about 1.7 for about twice the cost of the first pass.
    """

    states_per_class: tuple[int, int, int] = (100, 300, 100)
    rollouts: int = 2
    tie_rollouts: int = 6

    def __post_init__(self) -> None:
        check_tuple(self, "states_per_class", "int", length=3, low=0)
        if sum(self.states_per_class) < 1:
            raise ValueError("LookaheadConfig.states_per_class must ask for at least one state")
        check_ints(self, "rollouts", low=2)
        check_ints(self, "tie_rollouts", low=0)
        if 0 < self.tie_rollouts <= self.rollouts:
            raise ValueError(
                f"LookaheadConfig.tie_rollouts must be 0 or more than rollouts ({self.rollouts}), "
                f"got {self.tie_rollouts}"
            )

    @classmethod
    def smoke(cls) -> LookaheadConfig:
        """Two states per class and four rollouts for near-ties, for tests."""
        return cls(states_per_class=(2, 2, 2), tie_rollouts=4)

    @classmethod
    def for_preset(cls, preset: str) -> LookaheadConfig:
        """The sample the book reads for ``preset``: :meth:`smoke`'s for the smoke preset."""
        return cls.smoke() if preset == "smoke" else cls()

    def ceiling(self, base: CeilingConfig) -> CeilingConfig:
        """``base`` (the preset's settings) with this study's sample and rollouts."""
        return replace(base, states_per_class=self.states_per_class, rollouts=self.rollouts)


def lookahead_study(
    cfg: ReproduceConfig,
    store: Store,
    study: LookaheadConfig,
    *,
    workers: int | None = None,
    progress: bool = True,
) -> CeilingResult:
    """The lookahead estimate on ``study``'s sample of the preset's D_test, cached.

    Reused while its key holds (the preset's world and data, D_test, the settings: not the
    number of ``workers``, processes for the rollouts, ``cfg.workers`` by default); the dataset
    is the preset's (collected when missing). The store is locked meanwhile, as by
    ``reproduce``: a run beside another waits for it instead of collecting the dataset twice.
    """
    from dataclasses import replace as with_workers

    from sfdqn.experiments.ceiling.study import ceiling_study
    from sfdqn.experiments.stages import get_dataset, get_split

    if not isinstance(study, LookaheadConfig):
        raise TypeError(f"study must be a LookaheadConfig, got {type(study).__name__}")
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        cfg = with_workers(cfg, workers=workers)
    with store.lock(command="lookahead"):
        ds = get_dataset(cfg, store, progress=progress)
        _, test_ds = get_split(cfg, ds)
        return ceiling_study(
            cfg, store, test_ds, study.ceiling(cfg.ceiling), ds=ds, progress=progress,
            file=LOOKAHEAD_FILE, tie_rollouts=study.tie_rollouts,
        )  # fmt: skip


def stored_lookahead(
    cfg: ReproduceConfig,
    store: Store,
    study: LookaheadConfig | None = None,
    *,
    ds: OfflineDataset | None = None,
) -> CeilingResult | None:
    """The stored long lookahead on the preset's data, or None where it has not run.

    ``study`` defaults to the preset's sample (:meth:`LookaheadConfig.for_preset`); a file made
    with other settings or from other data is not this study (None). ``ds``, the preset's
    dataset where the caller holds it, spares loading it again.
    """
    from sfdqn.experiments.ceiling.study import ceiling_key
    from sfdqn.experiments.stages import get_dataset, get_split

    study = LookaheadConfig.for_preset(cfg.preset) if study is None else study
    if not store.path(LOOKAHEAD_FILE).is_file():
        return None

    ds = get_dataset(cfg, store, progress=False) if ds is None else ds
    _, test_ds = get_split(cfg, ds)
    found = store.stored_json(
        LOOKAHEAD_FILE,
        ceiling_key(cfg, ds, test_ds, study.ceiling(cfg.ceiling), study.tie_rollouts),
    )
    return None if found is None else CeilingResult.from_json(found)
