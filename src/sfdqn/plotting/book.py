"""How the book's chapters print tables and the studies a build did not run.

The helpers the chapters share, so that no chapter restates them (and the introduction's
figure, :func:`plot_at_a_glance`):

- :func:`tidy` rounds a results table and writes its keys in words, as every chapter prints it.
- :class:`FullBookBox` is what a chapter shows in place of a study that only the full book runs
  (``make book-full``): one short box that says what the study would add and the command that
  runs it; never an empty table, a NaN or the builder's paths. :data:`FULL_BOOK_STUDIES` names
  every such study and its command once, for the chapters and for the Makefile's target alike.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from sfdqn.experiments.summary import AtAGlance

__all__ = [
    "BOOK_MINUTES",
    "FULL_BOOK_STUDIES",
    "FullBookBox",
    "assumption_table",
    "breakable",
    "full_book_box",
    "plain",
    "plot_at_a_glance",
    "tidy",
    "words",
]


def words(label: object) -> object:
    """A result's key as a table prints it: ``final_true_precision`` -> ``final true precision``."""
    return label.replace("_", " ") if isinstance(label, str) else label


_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain(text: str) -> str:
    """A docstring's words as a table cell shows them: Sphinx roles and ``literals`` unmarked.

    ``:class:`~sfdqn.contact.ContactConfig``` -> ``sfdqn.contact.ContactConfig``;
    ````threshold```` -> ``threshold``; everything else as it is.

    Raises:
        TypeError: ``text`` is not a string.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a string, got {type(text).__name__}")
    return _LITERAL.sub(r"\1", _ROLE.sub(r"\1", text))


_LONG_TOKEN = re.compile(r"\S{21,}")  # longer than 20 characters
_BREAK_AFTER = re.compile(r"([._/])(?=\S)")


def breakable(text: str) -> str:
    """``text`` with a zero-width space after each ".", "_" and "/" inside its long tokens.

    A dotted name such as ``sfdqn.experiments.ceiling.study.refine_near_ties`` is one word to
    a browser: in a table cell it sets the column's least width, and a register of such cells
    grows wider than the page. The zero-width spaces (U+200B) let the browser break the name at
    its dots and underscores; tokens of at most 20 characters are left as they are.

    Raises:
        TypeError: ``text`` is not a string.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a string, got {type(text).__name__}")
    return _LONG_TOKEN.sub(lambda m: _BREAK_AFTER.sub("\\1\u200b", m.group(0)), text)


def _short(value: str) -> str:
    """A default as the register prints it: a float to 6 significant digits (1/255: 0.00392157)."""
    try:
        return f"{float(value):.6g}" if "." in value else value
    except ValueError:
        return value


def assumption_table(part: str) -> pd.DataFrame:
    """One appendix's register: every assumption of ``part`` (:data:`sfdqn.assumptions.PARTS`).

    One row per config field and per module constant that says "Assumption"
    (:func:`sfdqn.assumptions.all_configs`, :func:`~sfdqn.assumptions.module_assumptions`),
    indexed by config (a constant's module) and field, with its default and its reason in
    plain words (:func:`plain`), long dotted names breakable (:func:`breakable`) so that the
    table fits the page.

    Raises:
        ValueError: ``part`` is not one of the parts (or is ``None``: one appendix, one part).
    """
    from sfdqn.assumptions import all_configs, assumptions_of, module_assumptions

    if part is None:
        raise ValueError("part must name one appendix's part, got None")
    rows = assumptions_of(*all_configs(part)) + module_assumptions(part=part)
    table = pd.DataFrame(
        [
            {
                "config": breakable(r.config),
                "field": breakable(r.field),
                "value": breakable(_short(r.value)),
                "reason": breakable(plain(r.text)),
            }
            for r in rows
        ],
        columns=["config", "field", "value", "reason"],
    )
    return table.set_index(["config", "field"])


def tidy(df: pd.DataFrame, digits: int = 3, axis: str = "columns") -> pd.DataFrame:
    """A results table as printed: numbers rounded, keys in words.

    Numbers (per-seed lists too) are rounded to ``digits``; the keys on ``axis`` (``"columns"``
    or ``"index"``) are written in words (:func:`words`).

    Raises:
        ValueError: ``axis`` is neither ``"columns"`` nor ``"index"``, or ``digits`` is negative.
    """
    if axis not in ("columns", "index"):
        raise ValueError(f"axis must be 'columns' or 'index', got {axis!r}")
    if isinstance(digits, bool) or not isinstance(digits, int) or digits < 0:
        raise ValueError(f"digits must be a non-negative integer, got {digits!r}")

    def rounded(v: object) -> object:
        if isinstance(v, (list, tuple)):
            return [rounded(x) for x in v]
        if isinstance(v, (float, np.floating)):
            return round(float(v), digits)
        return v

    return df.map(rounded).rename(**{axis: words})


BOOK_MINUTES = 20
"""The time ``make book`` keeps within from a fresh clone on the 2-core machine: the studies
that would take it past this run in ``make book-full`` instead."""


@dataclass(frozen=True)
class FullBookBox:
    """A study only ``make book-full`` runs, as the default book shows it.

    Attributes:
        title: The study, as the chapter names it.
        adds: One sentence: what its result would add to the chapter.
        command: The command that runs it (then ``make book-full`` or ``make book`` shows it);
            in :data:`FULL_BOOK_STUDIES` it may hold ``{preset}``, which :func:`full_book_box`
            fills in.
        minutes: About how long it takes on the 2-core reference machine (an AMD EPYC with
            AVX-512, one ``make book-full`` timed step by step under light load, rounded up);
            a machine without AVX-512 or with other work running takes longer.
    """

    title: str
    adds: str
    command: str
    minutes: int

    def __post_init__(self) -> None:
        for name in ("title", "adds", "command"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"FullBookBox.{name} must be a non-empty string, got {value!r}")
        if isinstance(self.minutes, bool) or not isinstance(self.minutes, int) or self.minutes < 1:
            raise ValueError(
                f"FullBookBox.minutes must be a positive integer, got {self.minutes!r}"
            )

    def text(self) -> str:
        """The box as one paragraph of Markdown (for readers that print text)."""
        return (
            f"**{self.title}: in the full book.** {self.adds} It takes about {self.minutes} "
            f"minutes on a 2-core machine; `make book`, which keeps within {BOOK_MINUTES} "
            f"minutes, leaves it out; `make book-full` runs it (alone: `{self.command}`), "
            "and this place then shows its result."
        )

    def _repr_markdown_(self) -> str:
        return self.text()

    def _repr_html_(self) -> str:
        e = html.escape
        return (
            '<div class="admonition note sfdqn-full-book">'
            f'<p class="admonition-title">{e(self.title)}: in the full book</p>'
            f"<p>{e(self.adds)}</p>"
            f"<p>About {self.minutes} minutes on a 2-core machine; <code>make book</code>, "
            f"which keeps within {BOOK_MINUTES} minutes, leaves it out; "
            f"<code>make book-full</code> runs it (alone: <code>{e(self.command)}</code>), "
            "and this place then shows its result.</p></div>"
        )

    def __str__(self) -> str:
        return self.text()


FULL_BOOK_STUDIES: dict[str, FullBookBox] = {
    box.title: box
    for box in (
        FullBookBox(
            "The learner sweep",
            "DQN and CQL in both readings of Algorithm 2's update (one gradient step per unit, "
            "one per minibatch), 3 seeds each: whether the conservative learner's gain holds "
            "under either reading.",
            "sfdqn sweep sweeps/learner-readings.toml",
            2,
        ),
        FullBookBox(
            "The full conditions map",
            "60 runs over the step, the discount, the network's input and the arm's noise, "
            "3 seeds a cell, in place of the reduced map's one seed: where, if anywhere, the "
            "paper's ~80 % holds, with intervals.",
            "sfdqn sweep sweeps/conditions-map.toml",
            10,
        ),
        FullBookBox(
            "The map in closed loop",
            "Each cell of the full map following chapter 7's surfaces beside the proportional "
            "controller on the same worlds, and scored on the real presses: whether a cell's "
            "offline precision is also its control.",
            "sfdqn map-closed-loop sweeps/conditions-map.toml --workers 2",
            4,
        ),
        FullBookBox(
            "The finish-depth sweep",
            "The simulated board's grain halved and doubled: how much the results lean on "
            "this assumption of the simulated surface.",
            "sfdqn sweep sweeps/finish-depth.toml",
            2,
        ),
        FullBookBox(
            "The input study",
            "The 2-conv network trained on each of the five inputs with 3 seeds (and on the "
            "image alone, and with a randomised sensor), scored in simulation and on the 48 "
            "real presses: which image the network should read.",
            "sfdqn input-study --preset {preset}",
            5,
        ),
        FullBookBox(
            "The image-only variant",
            "The 2-conv network on the raw frame, the mask and the centred mask without its "
            "joint input, 3 seeds each: whether the joints help the network or mislead it on "
            "the real presses.",
            "sfdqn input-study --preset {preset} --kinds raw mask centred_mask --image-only",
            3,
        ),
        FullBookBox(
            "The randomised-sensor study",
            "The same inputs on a dataset collected with a randomised simulated sensor (its "
            "background shifted, a lighting gradient, more camera noise, a wider gain and "
            "offset spread): whether a varied simulation carries better to the real presses.",
            "sfdqn input-study --preset {preset} --sensor randomized",
            7,
        ),
        FullBookBox(
            "The ten-seed transfer runs",
            "The two candidate inputs (the centred mask and the disc) with ten seeds each, "
            "judged by the real-sensor rule written before they ran.",
            "sfdqn input-study --preset {preset} --kinds centred_mask disc "
            "--seeds 0 1 2 3 4 5 6 7 8 9",
            7,
        ),
        FullBookBox(
            "The d3rlpy comparison",
            "d3rlpy's DQN, DoubleDQN and DiscreteCQL on this chapter's split with Fig. 5's "
            "network, 3 seeds each, beside Algorithm 2 with the squared and the Huber loss: "
            "whether the DQN coded here is the DQN a library gives.",
            "make d3rlpy-env && .venv-d3rlpy/bin/python benchmarks/d3rlpy/compare.py "
            "--preset {preset} --workers 2",
            14,
        ),
        FullBookBox(
            "The lookahead on 500 states",
            "The same lookahead estimate on 500 of D_test's distinct states (100 below, 300 in "
            "and 100 above the band) in place of the book's 16: where this estimate of Eq. 2's "
            "greedy precision lies against the paper's ~80 %, with an interval a few states "
            "cannot give, six rollouts for every state whose two leave a near-tie, and the "
            "estimate's span with the near-ties still open decided either way.",
            "sfdqn lookahead --preset {preset}",
            17,
        ),
        FullBookBox(
            "The online study",
            "Stable-Baselines3's DQN and PPO learning online in the same world at four budgets, "
            "3 seeds each, on this chapter's surfaces and world seeds: what the offline dataset "
            "bought.",
            "sfdqn online-study --preset {preset} --workers 2",
            6,
        ),
    )
}
"""Every study the default book leaves out, by the title its chapter gives it."""


def full_book_box(title: str, preset: str = "companion") -> FullBookBox:
    """The box of the study ``title`` (a key of :data:`FULL_BOOK_STUDIES`).

    Its command names ``preset``, the results it would add to.

    Raises:
        KeyError: No such study; the message lists the known titles.
        ValueError: ``preset`` is not one of the presets (:data:`sfdqn.presets.PRESETS`).
    """
    from sfdqn.presets import PRESETS

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    try:
        box = FULL_BOOK_STUDIES[title]
    except KeyError:
        raise KeyError(
            f"no full-book study {title!r}; known: {sorted(FULL_BOOK_STUDIES)}"
        ) from None
    return replace(box, command=box.command.replace("{preset}", preset))


def plot_at_a_glance(glance: AtAGlance, target: float = 0.8) -> Figure:
    """The introduction's figure: the headline and the closed loop, each against its references.

    Left, each model's final paper precision with its interval over seeds beside the best
    constant action, a random policy and the paper's ``target`` (about 80 %, Sec. V-B); right,
    the share of steps in the band on unseen surfaces, SFDQN beside the proportional controller
    and the behaviour policy on the same runs, each with its interval over those runs.
    ``glance`` is
    :func:`sfdqn.experiments.summary.at_a_glance`'s result.
    """
    import matplotlib.pyplot as plt

    from sfdqn.plotting import FONT_SIZE, PAGE_WIDTH

    panels = 2 if glance.closed_loop else 1
    fig, axes = plt.subplots(1, panels, figsize=(PAGE_WIDTH, 2.9), layout="constrained",
                             squeeze=False)  # fmt: skip
    ax = axes[0, 0]
    names = list(glance.precision)
    est = [glance.precision[n].estimate for n in names]
    err = [
        [
            max(0.0, e - iv.low) if iv.has_interval else 0.0,
            max(0.0, iv.high - e) if iv.has_interval else 0.0,
        ]
        for e, iv in zip(est, (glance.precision[n] for n in names), strict=True)
    ]
    y = np.arange(len(names))
    ax.barh(y, est, xerr=np.array(err).T, color="tab:blue", capsize=4)
    ax.axvline(target, color="k", ls=":", lw=1.2, label=f"the paper's ~{target:.0%}")
    styles = {"best constant action": "--", "random policy": "-."}
    for label, value in glance.floors.items():
        ax.axvline(value, color="tab:gray", ls=styles.get(label, "-"), lw=1.2, label=label)
    ax.set_yticks(y, [f"SFDQN {n}" for n in names])
    ax.invert_yaxis()  # the 2-conv model on top, as the text reads
    ax.set_xlim(0, 1)
    ax.set_xlabel("final paper precision on D_test")
    fig.legend(fontsize=FONT_SIZE - 1, loc="outside upper center", ncols=3)
    if panels == 2:
        ax = axes[0, 1]
        loop = dict(glance.closed_loop)
        names = list(loop)
        colors = ["tab:blue" if n.startswith("SFDQN") else "tab:gray" for n in names]
        y = np.arange(len(names))
        shares = [loop[n].estimate for n in names]
        spread = [
            [max(0.0, e - iv.low), max(0.0, iv.high - e)] if iv.has_interval else [0.0, 0.0]
            for e, iv in zip(shares, (loop[n] for n in names), strict=True)
        ]
        ax.barh(y, shares, xerr=np.array(spread).T, color=colors, capsize=4)
        ax.set_yticks(y, names)
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_xlabel("share of steps in the band\n(unseen surfaces)")
    return fig
