"""tests/check_book.py's checks of cell outputs, each shown failing on a page with the defect."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def check():
    spec = importlib.util.spec_from_file_location("check_book", ROOT / "tests" / "check_book.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["check_book"] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def page(output: str) -> str:
    """A rendered page with one cell whose output is ``output`` (HTML)."""
    return (
        '<html><body><section><div class="cell docutils container">'
        '<div class="cell_input">x = 1</div>'
        f'<div class="cell_output docutils container">{output}</div>'
        "</div></section></body></html>"
    )


CLEAN = page(
    "<table><tr><td>0.50 [0.40, 0.60]</td><td>2-conv</td></tr></table>"
    "<p>The 2-conv model ends at 50 % (10 seeds).</p><pre>short line\nanother</pre>"
)


@pytest.mark.parametrize(
    ("output", "kind"),
    [
        ("<p>The input study has not run here.</p>", "a study that has not run"),
        ("<p>78.4 % [nan %, nan %]</p>", "NaN in an output"),
        ("<table><tr><td>NaN</td></tr></table>", "NaN in an output"),
        ("<p>see /work/main/data/companion/inputs.json</p>", "absolute path in an output"),
        ("<table><tr><td>the {model} at its best</td></tr></table>", "unfilled placeholder"),
        ("<table><tr><td>reproduced when the final…</td></tr></table>", "table cell cut short"),
        (f"<pre>{'x' * 101}</pre>", "output wider than the page"),
        ("<pre>@njit\ndef kernel(a):\n    return a</pre>", "package source in an output"),
    ],
)
def test_each_output_check_fails_on_its_defect(check, output, kind):
    problems = check.check_dom("ch.html", page(output))
    assert kind in {p.kind for p in problems}, problems
    assert all(p.page == "ch.html" for p in problems)


def test_a_clean_output_passes(check):
    assert check.check_dom("ch.html", CLEAN) == []


def test_a_directive_shown_as_text_fails(check):
    """A fence MyST did not parse (its title held backticks) shows its markup to the reader."""
    shown = "<p>````{admonition} <code>run</code> the loop :class: dropdown</p>"
    dom = f"<html><body>{shown}</body></html>"
    assert {p.kind for p in check.check_dom("ch.html", dom)} == {"raw directive"}
    parsed = "<html><body><details><summary>the loop</summary><pre>x</pre></details></body></html>"
    assert check.check_dom("ch.html", parsed) == []


def test_a_chapter_over_its_words_fails(check):
    """Words a reader sees count; a code cell's source and a collapsed dropdown's body do not."""
    many = " ".join(["word"] * check.CHAPTER_WORDS)
    hidden = (
        f'<div class="cell_input">{many}</div>'
        f'<div class="admonition dropdown"><p class="admonition-title">the loop</p>'
        f"<pre>{many}</pre></div>"
    )
    shown = " ".join(["word"] * (check.CHAPTER_WORDS - 2))  # and the dropdown's two-word title
    fits = f"<html><body><article><p>{shown}</p>{hidden}</article></body></html>"
    assert check.visible_words(fits) == check.CHAPTER_WORDS
    dom = "<html><body></body></html>"
    assert check.check_dom("notebooks/ch.html", dom, fits) == []
    over = fits.replace("<p>word", "<p>more word")
    assert {p.kind for p in check.check_dom("notebooks/ch.html", dom, over)} == {"chapter too long"}
    assert check.check_dom("book/api.html", dom, over) == []  # reference pages may be long


def test_prose_outside_outputs_may_name_nan_and_paths(check):
    """The API page documents NaN and example paths in prose: only outputs are held to it."""
    dom = "<html><body><p>NaN for a class with no states; data in /tmp/x.</p></body></html>"
    assert check.check_dom("api.html", dom) == []
    assert len(f"{'x' * check.MAX_OUTPUT_COLUMNS}") == check.MAX_OUTPUT_COLUMNS
    assert check.check_dom("ch.html", page(f"<pre>{'x' * check.MAX_OUTPUT_COLUMNS}</pre>")) == []


FIGURE = '<img alt="fig" src="../_images/fig.png">'
TAKEAWAY = "<p>The share in the band falls as the base moves faster than a step allows.</p>"


def chapter(*cells: str) -> str:
    """A rendered chapter: a section "Speed" of ``cells`` (HTML), each a code cell or Markdown."""
    return f"<html><body><section><h2>Speed</h2>{''.join(cells)}</section></body></html>"


def figure_cell(*after: str) -> str:
    """A code cell whose output is a figure, then ``after`` (HTML) in the same output."""
    return (
        '<div class="cell docutils container"><div class="cell_input">plot()</div>'
        f'<div class="cell_output docutils container"><div class="output">{FIGURE}</div>'
        f"{''.join(after)}</div></div>"
    )


@pytest.mark.parametrize(
    "cells",
    [
        (figure_cell(), figure_cell(), TAKEAWAY),  # the first figure: another figure next
        (figure_cell(), "<h3>Slopes</h3>", TAKEAWAY),  # a heading next
        (figure_cell(), "<p>Too short to say anything.</p>"),  # under eight words
        (figure_cell(), '<div class="cell"><div class="cell_output">' + TAKEAWAY + "</div></div>"),
        (figure_cell(), "<details><summary>code</summary>" + TAKEAWAY + "</details>"),
        (figure_cell(),),  # the page ends
    ],
)
def test_a_figure_without_a_takeaway_fails(check, cells):
    """Only Markdown after the cell, or the figure's own output, may carry its takeaway."""
    problems = check.check_dom("ch.html", chapter(*cells))
    assert [(p.kind, p.detail) for p in problems] == [("figure without a takeaway", "Speed")]


@pytest.mark.parametrize(
    "cells",
    [
        (figure_cell(), TAKEAWAY, figure_cell(), TAKEAWAY),  # a Markdown cell after each
        (figure_cell(f"<div class='output text_markdown'>{TAKEAWAY}</div>"),),  # its own output
        (figure_cell(), "<ul><li>A list item that says what the figure shows.</li></ul>"),
        (TAKEAWAY, figure_cell(), f"<ul><li>{TAKEAWAY}</li></ul>"),  # a paragraph in an item
    ],
)
def test_a_figure_followed_by_a_sentence_passes(check, cells):
    assert check.check_dom("ch.html", chapter(*cells)) == []


def test_images_outside_outputs_are_not_figures(check):
    """A logo or a Markdown image is not a cell's figure, and an input holds no figure."""
    logo = '<header><img src="logo.png"></header><h1>Book</h1>'
    code = f'<div class="cell"><div class="cell_input">{FIGURE}</div></div>'
    dom = logo + chapter(f"<p>{FIGURE}</p>", code, "<h3>Next</h3>")
    assert check.check_dom("ch.html", dom) == []
