"""The book's dataset in numbers and in words: Algorithm 1's data against Sec. V-A. Chapter 4.

:func:`sfdqn.experiments.stages.dataset_summary` stores the numbers of the dataset
(``results.json``'s ``dataset``); :class:`DatasetSummary` is that record typed, and
:func:`dataset_findings` reads it in words.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.claims.rules import ClaimRules
from sfdqn.experiments import result_json as rj
from sfdqn.intervals import format_value
from sfdqn.metrics import BAND_CLASSES

__all__ = ["DatasetSummary", "dataset_findings"]


@dataclass(frozen=True, eq=False)
class DatasetSummary:
    """The numbers of the book's dataset that chapter 4 and the claims read (Sec. V-A).

    Attributes:
        num_units: Units ``<s, a, r, s'>`` collected (N of Algorithm 1).
        num_episodes: Episodes they came from.
        collect_seconds: Seconds the collection took (None where unknown).
        action_counts: (9,) how often each action was taken (Fig. 6).
        max_contact_rate: The largest ContactRate of a state.
        states_above_300: States above ContactRate 300.
        share_reward: Share of units with a positive reward (Eq. 2).
        train_units: Units of D_train (D_val included).
        test_units: Units of D_test.
        val_units: Units of D_train given to D_val (None in results without it).
    """

    num_units: int
    num_episodes: int
    collect_seconds: float | None
    action_counts: NDArray[np.int64]
    max_contact_rate: float
    states_above_300: int
    share_reward: float
    train_units: int
    test_units: int
    val_units: int | None = None

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> dict[str, object]:
        """The layout of ``results.json``'s ``dataset``."""
        out: dict[str, object] = {
            "num_units": self.num_units,
            "num_episodes": self.num_episodes,
            "collect_seconds": self.collect_seconds,
            "action_counts": self.action_counts.tolist(),
            "max_contact_rate": self.max_contact_rate,
            "states_above_300": self.states_above_300,
            "share_reward": self.share_reward,
            "train_units": self.train_units,
            "test_units": self.test_units,
        }
        if self.val_units is not None:
            out["val_units"] = self.val_units
        return out

    @classmethod
    def from_json(cls, d: object, where: str = "dataset") -> DatasetSummary:
        """The summary from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)
        return cls(
            num_units=rj.integer(d, "num_units", where),
            num_episodes=rj.integer(d, "num_episodes", where),
            collect_seconds=rj.optional_number(d, "collect_seconds", where),
            action_counts=rj.array(d, "action_counts", where, 1, integers=True),
            max_contact_rate=rj.number(d, "max_contact_rate", where),
            states_above_300=rj.integer(d, "states_above_300", where),
            share_reward=rj.number(d, "share_reward", where),
            train_units=rj.integer(d, "train_units", where),
            test_units=rj.integer(d, "test_units", where),
            val_units=rj.optional_integer(d, "val_units", where),
        )


def _pct(x: float) -> str:
    return format_value(x, "percent", 0)


def dataset_findings(
    ds: DatasetSummary, class_shares: ArrayLike | None = None, rules: ClaimRules = ClaimRules()
) -> str:
    """Chapter 4: the dataset of Algorithm 1 against what Sec. V-A says of it.

    Args:
        ds: The dataset's numbers.
        class_shares: (3,) shares of D_test's distinct states below, in and above the band
            (:func:`sfdqn.experiments.learning_curves.class_shares`); left out where None.
        rules: The claim rules whose ``even_ratio`` judges Fig. 6's evenness.
    """
    counts = ds.action_counts.astype(np.float64)
    ratio = counts.max() / max(counts.min(), 1.0)
    lines = [
        f"- Algorithm 1 collected {ds.num_units:,} units in {ds.num_episodes} episodes. "
        f"The most frequent action was taken {ratio:.2f} times as often as the least frequent: "
        + (
            "as even as the paper's Fig. 6 shows."
            if ratio <= rules.even_ratio
            else "less even than the paper's Fig. 6 shows (the claim rule of `sfdqn.claims` "
            f"allows at most {rules.even_ratio})."
        ),
        f"- {ds.states_above_300} states lie above ContactRate 300 (the largest is "
        f"{ds.max_contact_rate:.0f}), "
        + (
            "as Sec. V-A reports of the real data."
            if ds.states_above_300 == 0
            else "where Sec. V-A reports none."
        ),
        f"- {_pct(ds.share_reward)} of the units carry Eq. 2's reward (the next contact in the "
        "band).",
    ]
    if class_shares is not None:
        shares = np.asarray(class_shares, dtype=np.float64)
        if shares.shape != (len(BAND_CLASSES),):
            raise ValueError(f"class_shares must hold {len(BAND_CLASSES)} shares, got {shares}")
        below, inside, above = shares
        lines.append(
            f"- Of D_test's distinct states {_pct(below)} lie below the band, {_pct(inside)} in "
            f"it and {_pct(above)} above it. These shares weight the per-class precisions into "
            "the paper's precision (chapter 6): a policy that always chooses an 'unchanged' "
            f"action is right on the in-band {_pct(inside)} without reading the image."
        )
    if ds.val_units is not None:
        lines.append(
            f"- D_train ({ds.train_units:,} units) gives {ds.val_units:,} of them to D_val, "
            f"on which each run's best weights are chosen; D_test holds {ds.test_units:,}."
        )
    return "\n".join(lines)
