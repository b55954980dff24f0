"""What every study's reader shares: model names in words, final precision over seeds, comparisons.

Each study module ends with the function that reads its result in words (Markdown); the words
they share live here, so that "final precision" and "the 2-conv model" mean one thing on every
page. Intervals print with :func:`sfdqn.intervals.format_interval`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value
from sfdqn.metrics import curve_final
from sfdqn.seeding import rng

__all__ = [
    "MODEL_LABELS",
    "and_list",
    "compare_words",
    "final_interval",
    "model_label",
    "ordered_models",
    "whole_interval",
    "whole_percent",
]

MODEL_LABELS: dict[str, str] = {"shallow": "2-conv", "deep": "10-conv"}
"""The Q-networks of Fig. 5 by the number of their convolution layers, as the book names them."""


def model_label(model: str) -> str:
    """``"2-conv"`` for ``"shallow"``, ``"10-conv"`` for ``"deep"``; other names as they are."""
    return MODEL_LABELS.get(model, model)


def ordered_models(models: Iterable[str]) -> list[str]:
    """``models`` in the paper's order, the 2-conv one first; unknown names last."""
    order = list(MODEL_LABELS)
    return sorted(models, key=lambda m: order.index(m) if m in order else len(order))


def final_interval(curves: ArrayLike, name: str, seed: int = 0) -> Interval:
    """95 % bootstrap interval over seeds of the *final precision*.

    The final precision of a run is the mean of the last
    :data:`sfdqn.metrics.FINAL_EVALUATIONS` evaluations of its curve, on every page.

    Args:
        curves: (S, K) one precision curve per seed (unfinished seeds, all NaN, are dropped).
        name: Names the bootstrap's generator (``rng(seed, "findings/<name>")``), so the same
            curves give the same interval on every page.
        seed: Root seed of that generator.
    """
    finals = np.atleast_1d(curve_final(np.asarray(curves, dtype=np.float64)))
    return bootstrap_interval(finals[np.isfinite(finals)], rng(seed, f"findings/{name}"))


def compare_words(iv: Interval, value: float) -> str:
    """Where ``value`` lies against ``iv``: above, below or indistinguishable from it.

    ``"indistinguishable from"`` when the value lies inside the interval; without an interval
    the estimate alone is compared (``"above"`` or ``"at or below"``).
    """
    if not iv.has_interval:
        return "above" if iv.estimate > value else "at or below"
    if iv.low > value:
        return "above"
    if iv.high < value:
        return "below"
    return "indistinguishable from"


def and_list(names: Sequence[str]) -> str:
    """Names joined as a sentence lists them: "a", "a and b", "a, b and c"."""
    if not names:
        raise ValueError("names is empty: nothing to list")
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" and {names[-1]}"


def whole_percent(x: float | None) -> str:
    """A share in whole percent, as the summaries write it: ``51 %`` (``n/a`` when missing)."""
    return format_value(x, digits=0)


def whole_interval(iv: Interval) -> str:
    """An interval in whole percent, as the summaries write it: ``51 % [48 %, 54 %]``."""
    return format_interval(iv, digits=0)
