"""A tabular learner on the same data: fitted Q iteration over ContactRate bins. Chapter 9.

SFDQN learns Q(s, a) of Eq. 5 from the image and the joints with a network. Whether its gap to
the paper's precision comes from the network (the representation) or from Eq. 2 and the data
(the objective) is a question a table can answer: here the state is only its ContactRate, in
bins of :attr:`TabularConfig.bin_width`, and Q is a 9-column table.

Two tables, both iterated to their fixed point (value iteration on an empirical model):

* :func:`fitted_q_iteration` learns from D_train's logged units ``<s, a, r, s'>`` only, as
  Algorithm 2 does: ``Q(b, a) <- mean over the units of (b, a) of r + gamma max_a' Q(b', a')``
  (``0`` after a terminal unit). Pairs the data never took stay NaN and are never chosen.
* :func:`probe_q_iteration` learns from the simulator's probes: every state's ContactRate after
  each of the 9 actions (the ground truth of chapter 6), so every pair is seen. The reward is
  Eq. 2 of the probed ContactRate. It is the Eq. 2-optimal policy under the ContactRate
  abstraction with one-step probes as the model: an estimate of what a perfect learner of
  Eq. 2 could reach, not a simulator rollout of each exact state.

Either table's greedy policy is scored on D_test like a network (:func:`score_table`): paper
precision, true precision and the precision per band class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.config import RewardConfig, check_ints, check_reals
from sfdqn.experiments import result_json as rj

if TYPE_CHECKING:
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import OfflineDataset
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "CLEAR_GAP",
    "TABULAR_BIN_WIDTHS",
    "QTable",
    "TabularConfig",
    "TabularResult",
    "TabularRow",
    "fitted_q_iteration",
    "probe_q_iteration",
    "q_iteration",
    "score_table",
    "tabular_result",
    "tabular_study",
]


@dataclass(frozen=True)
class TabularConfig:
    """The tabular learner's settings.

    Attributes:
        bin_width: Width of a ContactRate bin. Assumption: 2, a quarter of the ~8.5 that one
            action moves ContactRate at the companion's delta, so one step crosses bins.
        gamma: Discount of Eq. 5. Sec. IV-C: 0.9, as the networks'.
        max_iterations: Value-iteration sweeps at most. Assumption: 2,000; gamma^2000 is 0.
        tolerance: Stop when no entry moves more than this. Assumption: 1e-9.
    """

    bin_width: float = 2.0
    gamma: float = 0.9
    max_iterations: int = 2_000
    tolerance: float = 1e-9

    def __post_init__(self) -> None:
        check_reals(self, "bin_width", low=0.0, low_open=True)
        check_reals(self, "gamma", low=0.0, high=1.0, high_open=True)
        check_ints(self, "max_iterations", low=1)
        check_reals(self, "tolerance", low=0.0, low_open=True)


@dataclass(frozen=True)
class QTable:
    """Q over ContactRate bins x actions, NaN where the data hold no unit of the pair.

    Attributes:
        q: (bins, actions) values.
        bin_width: Width of a bin; bin ``b`` holds ContactRates in ``[b w, (b + 1) w)``.
        iterations: Value-iteration sweeps done.
        converged: Whether the last sweep moved no entry more than the tolerance.
    """

    q: NDArray[np.float64]
    bin_width: float
    iterations: int
    converged: bool

    def bins(self, contact_rates: ArrayLike) -> NDArray[np.int64]:
        """The bin of each ContactRate (the last bin holds every larger one)."""
        rates = np.asarray(contact_rates, dtype=np.float64)
        return np.clip(np.floor(rates / self.bin_width), 0, len(self.q) - 1).astype(np.int64)

    def greedy(self, contact_rates: ArrayLike) -> NDArray[np.int64]:
        """argmax_a Q(bin(cr), a) per state, over the actions the table knows in that bin.

        A bin with no known action takes the nearest bin that has one (ties: the lower bin);
        ties between actions take the lowest index, as ``argmax`` does.
        """
        known = ~np.isnan(self.q).all(axis=1)
        if not known.any():
            raise ValueError("the Q-table is empty: no unit was seen")
        where = np.flatnonzero(known)
        b = self.bins(contact_rates)
        nearest = where[np.abs(where[None, :] - b[:, None]).argmin(axis=1)]
        filled = np.where(np.isnan(self.q), -np.inf, self.q)
        return filled[nearest].argmax(axis=1)


def q_iteration(
    bins: ArrayLike,
    actions: ArrayLike,
    rewards: ArrayLike,
    next_bins: ArrayLike,
    terminal: ArrayLike,
    num_bins: int,
    num_actions: int,
    cfg: TabularConfig | None = None,
) -> tuple[NDArray[np.float64], int, bool]:
    """Value iteration on the empirical model of transitions ``(b, a, r, b', done)``.

    ``Q(b, a) = mean_{units of (b, a)} [r + gamma (1 - done) max_a' Q(b', a')]``, the max over
    the pairs seen (a next bin with none seen counts 0). Returns ``(Q, sweeps, converged)``,
    ``Q`` NaN where no unit has the pair.
    """
    cfg = TabularConfig() if cfg is None else cfg
    b = np.asarray(bins, dtype=np.int64)
    a = np.asarray(actions, dtype=np.int64)
    r = np.asarray(rewards, dtype=np.float64)
    nb = np.asarray(next_bins, dtype=np.int64)
    cont = 1.0 - np.asarray(terminal, dtype=np.float64)
    n = len(b)
    if not (len(a) == len(r) == len(nb) == len(cont) == n) or n == 0:
        raise ValueError("need the same, non-zero number of bins, actions, rewards, next bins")
    if b.min() < 0 or nb.min() < 0 or max(b.max(), nb.max()) >= num_bins:
        raise ValueError(f"bins must lie in [0, {num_bins})")
    if a.min() < 0 or a.max() >= num_actions:
        raise ValueError(f"actions must lie in [0, {num_actions})")
    cell = b * num_actions + a
    counts = np.bincount(cell, minlength=num_bins * num_actions).astype(np.float64)
    seen = (counts > 0).reshape(num_bins, num_actions)
    mean_reward = np.bincount(cell, r, minlength=counts.size) / np.maximum(counts, 1)
    q = np.zeros((num_bins, num_actions))
    sweeps, converged = 0, False
    for sweeps in range(1, cfg.max_iterations + 1):  # noqa: B007 - the count is returned
        v = np.where(seen, q, -np.inf).max(axis=1)
        v[~seen.any(axis=1)] = 0.0
        future = np.bincount(cell, cont * v[nb], minlength=counts.size) / np.maximum(counts, 1)
        new = (mean_reward + cfg.gamma * future).reshape(num_bins, num_actions)
        new[~seen] = 0.0
        change = float(np.max(np.abs(new - q)))
        q = new
        if change <= cfg.tolerance:
            converged = True
            break
    return np.where(seen, q, np.nan), sweeps, converged


def _num_bins(width: float, *rates: NDArray[np.float64]) -> int:
    top = max(float(np.nanmax(r)) for r in rates if r.size)
    return int(np.floor(top / width)) + 1


def fitted_q_iteration(
    train_ds: OfflineDataset,
    cfg: TabularConfig | None = None,
    reward_cfg: RewardConfig | None = None,
) -> QTable:
    """Fitted Q iteration on D_train's logged units, states binned by ContactRate.

    The reward of each unit is the dataset's (Eq. 2 at collection); ``reward_cfg`` is unused
    here and accepted for symmetry with :func:`probe_q_iteration`.
    """
    from sfdqn.actions import NUM_ACTIONS

    cfg = TabularConfig() if cfg is None else cfg
    cr = train_ds.contact_rates.astype(np.float64)
    now, then = cr[train_ds.obs_index], cr[train_ds.next_obs_index]
    num_bins = _num_bins(cfg.bin_width, now, then)
    table = QTable(np.zeros((num_bins, NUM_ACTIONS)), cfg.bin_width, 0, False)
    q, sweeps, converged = q_iteration(
        table.bins(now),
        train_ds.action,
        train_ds.reward,
        table.bins(then),
        train_ds.terminated,
        num_bins,
        NUM_ACTIONS,
        cfg,
    )
    return QTable(q, cfg.bin_width, sweeps, converged)


def probe_q_iteration(
    ds: OfflineDataset, cfg: TabularConfig | None = None, reward_cfg: RewardConfig | None = None
) -> QTable:
    """Q-iteration on the probes: every state, every action, Eq. 2 of the probed ContactRate.

    Uses each distinct state of ``ds`` (its frames of the units' states) with its 9 probed
    next ContactRates (chapter 6's ground truth); a NaN probe is left out. No transition is
    terminal (the probes do not say which would be unsafe).
    """
    from sfdqn.actions import NUM_ACTIONS
    from sfdqn.reward import reward

    cfg = TabularConfig() if cfg is None else cfg
    frames = np.unique(ds.obs_index)
    cr = ds.contact_rates[frames].astype(np.float64)
    probes = ds.probe_contact_rates[frames].astype(np.float64)
    ok = ~np.isnan(probes)
    if not ok.any():
        raise ValueError("the dataset has no probes: collect it with probes to use them")
    state, action = np.nonzero(ok)
    then = probes[state, action]
    rewards = reward(then) if reward_cfg is None else reward(then, reward_cfg)
    num_bins = _num_bins(cfg.bin_width, cr, then)
    table = QTable(np.zeros((num_bins, NUM_ACTIONS)), cfg.bin_width, 0, False)
    q, sweeps, converged = q_iteration(
        table.bins(cr[state]),
        action,
        rewards,
        table.bins(then),
        np.zeros(len(state), dtype=bool),
        num_bins,
        NUM_ACTIONS,
        cfg,
    )
    return QTable(q, cfg.bin_width, sweeps, converged)


def score_table(
    table: QTable, test_ds: OfflineDataset, reward_cfg: RewardConfig | None = None
) -> dict[str, float | list[float] | list[int] | None]:
    """The table's greedy policy on D_test's distinct states, scored as a network is.

    Returns ``precision`` (the paper's rule), ``true_precision`` (the probes), ``class_precision``
    (below, in, above the band), ``action_counts`` (9,) and the table's learned band edges on
    those states, ``lower_switch`` and ``upper_switch`` (:func:`sfdqn.experiments.boundaries.
    switch_points`; None where it never increases or never decreases).
    """
    from sfdqn.actions import NUM_ACTIONS, ActionSubsets
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import true_good_actions
    from sfdqn.experiments.boundaries import switch_points
    from sfdqn.metrics import band_class, class_precision, paper_good_actions, precision

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    frames = np.unique(test_ds.obs_index)
    cr = test_ds.contact_rates[frames].astype(np.float64)
    actions = table.greedy(cr)
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])
    paper = paper_good_actions(cr, subsets, reward_cfg)
    true = true_good_actions(test_ds.probe_contact_rates[frames], cr, reward_cfg)
    switches = switch_points(cr, actions, subsets)
    return {
        "precision": precision(actions, paper),
        "true_precision": precision(actions, true),
        "class_precision": class_precision(actions, paper, band_class(cr, reward_cfg)).tolist(),
        "action_counts": np.bincount(actions, minlength=NUM_ACTIONS).tolist(),
        "lower_switch": switches.lower,
        "upper_switch": switches.upper,
    }


TABULAR_BIN_WIDTHS: tuple[float, ...] = (1.0, 2.0, 4.0)
"""Bin widths of :func:`tabular_study`: the default (2) and one finer and one coarser, to show
how much the answer depends on the discretisation."""


FITTED = "fitted Q iteration (the units)"
"""The row name of :func:`fitted_q_iteration` in :func:`tabular_study`."""

PROBES = "Q iteration on the probes (every action)"
"""The row name of :func:`probe_q_iteration` in :func:`tabular_study`."""


@dataclass(frozen=True, eq=False)
class TabularRow:
    """One learner at one bin width, scored on D_test (:func:`score_table`).

    Attributes:
        learner: :data:`FITTED` or :data:`PROBES`.
        bin_width: The ContactRate bin width.
        sweeps: Value-iteration sweeps to convergence.
        precision: Paper precision of the table's greedy policy (Sec. V-B).
        true_precision: Its true precision (the probes).
        class_precision: (3,) precision below, in and above the band.
        action_counts: (9,) how often each action is the table's choice on D_test.
        lower_switch: The ContactRate below which the table increases the contact (its learned
            lower band edge, :func:`sfdqn.experiments.boundaries.switch_points`), or None.
        upper_switch: The ContactRate above which it decreases the contact, or None.
    """

    learner: str
    bin_width: float
    sweeps: int
    precision: float
    true_precision: float
    class_precision: NDArray[np.float64]
    action_counts: NDArray[np.int64]
    lower_switch: float | None
    upper_switch: float | None

    def to_json(self) -> dict[str, object]:
        """The row as ``results.json``'s ``tabular`` holds it."""
        return {
            "learner": self.learner,
            "bin_width": self.bin_width,
            "sweeps": self.sweeps,
            "precision": self.precision,
            "true_precision": self.true_precision,
            "class_precision": self.class_precision.tolist(),
            "action_counts": self.action_counts.tolist(),
            "lower_switch": self.lower_switch,
            "upper_switch": self.upper_switch,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "tabular row") -> TabularRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        return cls(
            learner=rj.text(d, "learner", where),
            bin_width=rj.number(d, "bin_width", where),
            sweeps=rj.integer(d, "sweeps", where),
            precision=rj.number(d, "precision", where),
            true_precision=rj.number(d, "true_precision", where),
            class_precision=rj.array(d, "class_precision", where, 1),
            action_counts=rj.array(d, "action_counts", where, 1, integers=True),
            lower_switch=rj.optional_number(d, "lower_switch", where),
            upper_switch=rj.optional_number(d, "upper_switch", where),
        )


@dataclass(frozen=True, eq=False)
class TabularResult:
    """The study of chapter 9's "a table, not a network" (:func:`tabular_study`).

    Attributes:
        gamma: The discount the tables were iterated with (the networks').
        rows: A :class:`TabularRow` per learner and bin width.
    """

    gamma: float
    rows: tuple[TabularRow, ...]

    SCHEMA = 2
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads (2: the switches)."""

    def to_json(self) -> dict[str, object]:
        """The layout of ``results.json``'s ``tabular``."""
        return {"gamma": self.gamma, "rows": [r.to_json() for r in self.rows]}

    @classmethod
    def from_json(cls, d: object, where: str = "tabular") -> TabularResult:
        """The study from :meth:`to_json`'s layout; ValueError naming a bad row or field."""
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)
        rows = rj.records(d.get("rows"), f"{where}: 'rows'")
        return cls(
            gamma=rj.number(d, "gamma", where),
            rows=tuple(TabularRow.from_json(r, f"{where} row {i}") for i, r in enumerate(rows)),
        )

    def row(self, learner: str, bin_width: float = TabularConfig.bin_width) -> TabularRow | None:
        """The row of ``learner`` (a prefix of its name will do) at ``bin_width``, if it ran."""
        return next(
            (r for r in self.rows if r.bin_width == bin_width and r.learner.startswith(learner)),
            None,
        )


def tabular_result(found: dict[str, object]) -> TabularResult:
    """:func:`tabular_study`'s JSON as the typed study (:meth:`TabularResult.from_json`)."""
    return TabularResult.from_json(found)


def tabular_study(
    cfg: ReproduceConfig, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> dict[str, object]:
    """Both tables on the networks' data, scored on D_test: chapter 9's "a table, not a network".

    The tables fit on D_train less D_val (the units every network fits on; a table selects
    nothing, so D_val is left out) with the preset's gamma and band, for each of
    :data:`TABULAR_BIN_WIDTHS`. Returns ``{"gamma": ..., "rows": [...]}``, a row per learner and
    width with :func:`score_table`'s numbers and the sweeps to convergence: the JSON of
    :class:`TabularResult`.
    """
    from sfdqn.experiments.stages import validation_split

    fit_ds, _ = validation_split(cfg, train_ds)
    rows = []
    for width in TABULAR_BIN_WIDTHS:
        tab = TabularConfig(bin_width=width, gamma=cfg.dqn.gamma)
        learners = {
            FITTED: fitted_q_iteration(fit_ds, tab),
            PROBES: probe_q_iteration(fit_ds, tab, cfg.env.reward),
        }
        for name, table in learners.items():
            score = score_table(table, test_ds, cfg.env.reward)
            rows.append(
                TabularRow(
                    learner=name,
                    bin_width=width,
                    sweeps=table.iterations,
                    precision=score["precision"],  # type: ignore[arg-type]
                    true_precision=score["true_precision"],  # type: ignore[arg-type]
                    class_precision=np.asarray(score["class_precision"], dtype=np.float64),
                    action_counts=np.asarray(score["action_counts"], dtype=np.int64),
                    lower_switch=score["lower_switch"],  # type: ignore[arg-type]
                    upper_switch=score["upper_switch"],  # type: ignore[arg-type]
                )
            )
    return TabularResult(gamma=cfg.dqn.gamma, rows=tuple(rows)).to_json()


# ------------------------------------------------------------------------------- reading
CLEAR_GAP: float = 0.05
"""A difference of precision this large (5 points) is read as a difference."""
