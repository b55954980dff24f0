"""The book's shared table helper and the boxes that stand in for the full book's studies."""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfdqn.plotting.book import FULL_BOOK_STUDIES, FullBookBox, full_book_box, tidy, words

ROOT = Path(__file__).resolve().parents[1]


def test_tidy_rounds_and_names_by_hand():
    df = pd.DataFrame(
        {"final_precision": [0.123456, np.float32(0.5)], "per_seed": [[0.11111, 2], "x"]}
    )
    out = tidy(df, digits=2)
    assert list(out.columns) == ["final precision", "per seed"]
    assert out["final precision"].tolist() == [0.12, 0.5]
    assert out["per seed"].tolist() == [[0.11, 2], "x"]
    rows = tidy(df.T, axis="index")
    assert list(rows.index) == ["final precision", "per seed"]
    assert words(3) == 3
    with pytest.raises(ValueError, match="axis must be 'columns' or 'index'"):
        tidy(df, axis="rows")
    with pytest.raises(ValueError, match="digits must be a non-negative integer"):
        tidy(df, digits=-1)


def test_a_box_says_what_it_adds_and_its_command():
    box = full_book_box("The input study", "smoke")
    assert box.command == "sfdqn input-study --preset smoke"
    text = box.text()
    assert box.adds in text
    assert "`make book-full`" in text
    assert box.command in text
    assert "has not run" not in text  # the book's checks refuse that phrase
    html = FullBookBox("a <b>", "adds & more", "cmd --x '<y>'", 3)._repr_html_()
    assert "<b>" not in html
    assert "&lt;b&gt;" in html
    assert "&amp;" in html
    with pytest.raises(KeyError, match="no full-book study 'nope'; known"):
        full_book_box("nope")
    with pytest.raises(ValueError, match="preset must be one of"):
        full_book_box("The input study", "nope")
    with pytest.raises(ValueError, match=r"FullBookBox\.adds must be a non-empty string"):
        FullBookBox("t", " ", "c", 1)
    with pytest.raises(ValueError, match=r"FullBookBox\.minutes must be a positive integer"):
        FullBookBox("t", "a", "c", 0)


def book_full_recipe() -> str:
    text = (ROOT / "Makefile").read_text()
    return re.search(r"^book-full:.*?(?=^\S|\Z)", text, re.S | re.M).group(0)


def test_make_book_full_runs_every_box_command():
    recipe = book_full_recipe()
    for box in FULL_BOOK_STUDIES.values():
        for command in full_book_box(box.title).command.split(" && "):
            if command.startswith("make "):  # a prerequisite of the target
                assert command.split()[1] in recipe.splitlines()[0], command
            else:
                assert (
                    command.replace(".venv-d3rlpy/bin/", "").replace("sfdqn ", "", 1) in recipe
                ), command


def test_every_box_a_chapter_asks_for_exists():
    asked = set()
    for path in [*sorted((ROOT / "notebooks").glob("*.ipynb")), ROOT / "book" / "intro.md"]:
        text = path.read_text()
        if path.suffix == ".ipynb":
            text = "".join("".join(c["source"]) for c in json.loads(text)["cells"])
        asked |= set(re.findall(r'full_book_box\("([^"]+)"', text))
    assert asked, "no chapter shows a box"
    assert asked <= set(FULL_BOOK_STUDIES), asked - set(FULL_BOOK_STUDIES)
    assert set(FULL_BOOK_STUDIES) <= asked, set(FULL_BOOK_STUDIES) - asked  # none unused


def test_plain_unmarks_roles_and_literals_by_hand():
    from sfdqn.plotting.book import plain

    text = "use ``threshold`` of :class:`~sfdqn.contact.ContactConfig` (see :meth:`a.b`)"
    assert plain(text) == "use threshold of sfdqn.contact.ContactConfig (see a.b)"
    assert plain("no markup, 10 % of `x`") == "no markup, 10 % of `x`"
    with pytest.raises(TypeError, match="text must be a string"):
        plain(None)


def test_every_code_cell_hides_its_input():
    """A reader sees outputs; the code is one click away (the hide-input tag's toggle)."""
    shown = [
        f"{path.name}:{cell.get('id')}"
        for path in sorted((ROOT / "notebooks").glob("*.ipynb"))
        for cell in json.loads(path.read_text())["cells"]
        if cell["cell_type"] == "code"
        and "hide-input" not in cell.get("metadata", {}).get("tags", [])
    ]
    assert not shown, f"code cells shown to the reader: {shown}"
