"""Render every page of the built book in headless Chromium and check what a reader would see.

Run after ``make book`` (any preset)::

    .venv/bin/python tests/check_book.py            # checks _build/html
    .venv/bin/python tests/check_book.py --html path/to/html --chromium /usr/bin/chromium

Needs Chromium (Debian: ``apt-get install chromium``). Each page is loaded from disk with the
network unused, its scripts run (MathJax included), and the rendered DOM is checked for:

* truncated pandas tables (the ``N rows × M columns`` footer, or ``[N rows x M columns]``);
* MathJax errors (``mjx-merror``, "Math input error"), mathematics left as raw TeX, and TeX
  with doubled backslashes (``\\\\frac``: a raw docstring that escaped them), which MathJax
  typesets without an error but wrongly;
* MyST roles shown as text (``{cite}``, ``{doc}``, ...) and raw Sphinx roles (``:cite:p:``);
* MyST directives shown as text (a fence such as ````` ````{admonition} ````` that was not
  parsed: a backtick fence's info string may not hold backticks);
* progress bars (tqdm) in cell outputs;
* scripts and style sheets loaded from the network (the book must work offline);
* in cell outputs, what a reader should never be shown: a study that "has not run", NaN, the
  builder's absolute paths, unfilled ``{placeholder}`` fields, table cells cut short with "…",
  lines wider than the page (:data:`MAX_OUTPUT_COLUMNS`) and printed package source;
* figures without a takeaway: an image in a cell output must be followed, before the next
  figure or h1-h3 heading, by a paragraph or list item of at least :data:`TAKEAWAY_WORDS`
  words, from the Markdown after the cell or from the same cell's output after the image.
* chapters longer than :data:`CHAPTER_WORDS` words as a reader first sees them
  (:func:`visible_words`: code cells and collapsed dropdowns left out, tables counted).

Exit status 0 when every page passes, 1 otherwise (each problem printed with its page). Not
collected by pytest (its name does not start with ``test_``).
"""

from __future__ import annotations

import argparse
import html
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_SCRIPT_STYLE = re.compile(r"<(script|style)\b[^>]*>.*?</\1>", re.DOTALL | re.IGNORECASE)
_TAG = re.compile(r"<[^>]+>")
_TRUNCATED = re.compile(r"\d[\d,]* rows × \d[\d,]* columns|\[\d+ rows x \d+ columns\]")
_RAW_ROLE = re.compile(r"\{(cite|cite:p|cite:t|doc|ref|numref|eq|math|term)\}`|:cite:[pt]?:`")
_RAW_DIRECTIVE = re.compile(r"(`{3,}|:{3,})\{[a-z][a-z-]*\}")  # a fence MyST did not parse
_TQDM = re.compile(r"\d{1,3}%\|[^|\n]{0,80}\|\s*\d+/\d+|\d+(\.\d+)?(it|s)/(s|it)\]")
_CELL_OUTPUT = re.compile(r'class="cell_output[^"]*"')
_NEXT_CELL = re.compile(r'<div class="cell[ "]|<section\b|</section>')
_MATH_SOURCE = re.compile(r'<(span|div) class="math[^"]*">(.*?)</\1>', re.DOTALL)
_DOUBLED_BACKSLASH = re.compile(
    r"\\\\[A-Za-z#{}]"
)  # "\\frac": a doubled backslash in a raw docstring
_REMOTE_SCRIPT = re.compile(
    r'<script\b[^>]*\bsrc="(https?:)?//[^"]+"|<link\b[^>]*\brel="stylesheet"[^>]*\bhref="(https?:)?//[^"]+"',
    re.IGNORECASE,
)


MAX_OUTPUT_COLUMNS = 80
"""Widest output line (characters of a ``<pre>``) that the page shows whole at 1280 px: a
chapter with sections has the page's table of contents on its right, which leaves an output
box about 81 characters of its monospace font (measured in Chromium: 622 px at 7.6 px a
character)."""

_NOT_RUN = re.compile(r"\b(has|have) not (yet )?run\b|\bnot run (here|on this machine)\b", re.I)
_NAN = re.compile(r"(?<![\w.])(nan|NaN)(?![\w(])")
_ABSOLUTE_PATH = re.compile(r"(?<![\w.~])/(work|tmp|home|root|Users|opt|var|srv|mnt)/[\w.+/-]+")
_PLACEHOLDER = re.compile(r"\{[a-z_][a-z0-9_]*\}")
_CUT_CELL = re.compile(r"…\s*</t[dh]>")
_SOURCE_LINE = re.compile(r"^\s*(def|class) \w+[(:]|^\s*@(numba\.)?(njit|jit)\b", re.M)
_PRE = re.compile(r"<pre\b[^>]*>(.*?)</pre>", re.DOTALL | re.IGNORECASE)

TAKEAWAY_WORDS = 8
"""Fewest words of the paragraph or list item that says what a figure shows."""

_FLOW = re.compile(
    r"<img\b"
    r"|<h(?P<level>[1-3])\b[^>]*>(?P<heading>.*?)</h(?P=level)>"
    r"|<p\b[^>]*>(?P<para>.*?)</p>"
    r"|<li\b[^>]*>(?P<item>.*?)(?=</?li\b|<[uo]l\b|<p\b)",
    re.DOTALL | re.IGNORECASE,
)  # what a reader meets in turn: images, headings, paragraphs, list items (their own text)
_DIV = re.compile(r"<div\b|</div>", re.IGNORECASE)
_DETAILS = re.compile(r"<details\b.*?</details>", re.DOTALL | re.IGNORECASE)
_HEADERLINK = re.compile(r'<a class="headerlink".*?</a>', re.DOTALL)


def _div_end(body: str, start: int) -> int:
    """Where the ``<div>`` opened just before ``start`` closes (the end of the body if never)."""
    depth = 1
    for m in _DIV.finditer(body, start):
        depth += 1 if m.group(0) != "</div>" else -1
        if depth == 0:
            return m.end()
    return len(body)


def check_figures(page: str, body: str) -> list[Problem]:
    """Figures (images in cell outputs) that no sentence follows before the next figure or heading.

    A takeaway is a paragraph or list item of at least :data:`TAKEAWAY_WORDS` words outside every
    cell output (Markdown after the cell) or in the figure's own output after the image; text
    hidden in a ``<details>`` (a code cell's source) does not count.
    """
    outputs = [(m.start(), _div_end(body, m.end())) for m in _CELL_OUTPUT.finditer(body)]
    hidden = [(m.start(), m.end()) for m in _DETAILS.finditer(body)]

    def output_of(pos: int) -> int | None:
        return next((i for i, (a, b) in enumerate(outputs) if a <= pos < b), None)

    problems: list[Problem] = []
    heading = ""
    pending: int | None = None  # the output of the figure still waiting for its takeaway

    def lacking() -> None:
        if pending is not None:
            problems.append(Problem(page, "figure without a takeaway", heading or "(no heading)"))

    for m in _FLOW.finditer(body):
        if m.group(0).lower() == "<img":
            where = output_of(m.start())
            if where is not None:
                lacking()
                pending = where
        elif m.group("heading") is not None:
            lacking()
            pending = None
            inner = _HEADERLINK.sub("", m.group("heading"))
            heading = " ".join(html.unescape(_TAG.sub(" ", inner)).split())
        elif pending is not None and not any(a <= m.start() < b for a, b in hidden):
            text = html.unescape(_TAG.sub(" ", m.group("para") or m.group("item") or ""))
            where = output_of(m.start())
            if len(text.split()) >= TAKEAWAY_WORDS and where in (None, pending):
                pending = None
    lacking()
    return problems


def check_output(page: str, chunk: str) -> list[Problem]:
    """What one cell output (its HTML ``chunk``) must not show a reader."""
    problems: list[Problem] = []
    out = html.unescape(_TAG.sub(" ", chunk))
    for kind, pattern in (
        ("a study that has not run", _NOT_RUN),
        ("NaN in an output", _NAN),
        ("absolute path in an output", _ABSOLUTE_PATH),
        ("unfilled placeholder", _PLACEHOLDER),
    ):
        m = pattern.search(out)
        if m:
            problems.append(Problem(page, kind, _snippet(out, m)))
    cut = re.search("…", out) if _CUT_CELL.search(chunk) else None
    if cut:
        problems.append(Problem(page, "table cell cut short", _snippet(out, cut)))
    for pre in _PRE.finditer(chunk):
        text = html.unescape(_TAG.sub("", pre.group(1)))
        wide = [line for line in text.splitlines() if len(line) > MAX_OUTPUT_COLUMNS]
        if wide:
            problems.append(
                Problem(page, "output wider than the page", f"{len(wide)} lines, {wide[0][:80]}…")
            )
        source = _SOURCE_LINE.search(text)
        if source:
            problems.append(Problem(page, "package source in an output", source.group(0).strip()))
    return problems


@dataclass(frozen=True)
class Problem:
    """One thing wrong on one page."""

    page: str
    kind: str
    detail: str

    def __str__(self) -> str:
        return f"{self.page}: {self.kind}: {self.detail}"


def pages(html_dir: Path) -> list[Path]:
    """The book's pages: every HTML file but Sphinx's own (index of names, search, sources)."""
    skip_dirs = {"_modules", "_sources", "_static", "_images", "_downloads"}
    skip_names = {"genindex.html", "search.html", "py-modindex.html"}
    out = []
    for path in sorted(html_dir.rglob("*.html")):
        rel = path.relative_to(html_dir)
        if rel.parts[0] in skip_dirs or path.name in skip_names:
            continue
        if 'http-equiv="refresh"' in path.read_text(errors="replace")[:2000].lower():
            continue  # a redirect (index.html to the first page)
        out.append(path)
    return out


def render(page: Path, chromium: str, budget_ms: int = 20_000, timeout_s: float = 120.0) -> str:
    """The DOM of ``page`` after its scripts ran, from headless Chromium."""
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        f"--virtual-time-budget={budget_ms}",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    if done.returncode != 0 or not done.stdout.strip():
        raise RuntimeError(f"chromium failed on {page} ({done.returncode}): {done.stderr[-500:]}")
    return done.stdout


def visible_text(dom: str) -> str:
    """Text of the DOM without scripts and style sheets, entities decoded."""
    return html.unescape(_TAG.sub(" ", _SCRIPT_STYLE.sub(" ", dom)))


def _snippet(text: str, match: re.Match[str], width: int = 60) -> str:
    start, end = max(0, match.start() - width), match.end() + width
    return " ".join(text[start:end].split())


CHAPTER_WORDS = 3_000
"""Most words a chapter's page may show a reader (tables included; code cells and collapsed
dropdowns, which open on a click, not): a chapter over it tries to answer more than one question."""


def visible_words(source: str) -> int:
    """Words of a built page's article as a reader first sees it: code cells' sources (hidden
    on a toggle) and the bodies of collapsed dropdowns left out, their titles kept."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(source, "html.parser")
    article = soup.find("article") or soup
    for hidden in article.select(".cell_input, script, style"):
        hidden.decompose()
    for box in article.select(".dropdown"):
        for child in list(box.find_all(recursive=False)):
            if "admonition-title" not in (child.get("class") or []):
                child.decompose()
    return len(article.get_text(" ").split())


def check_dom(page: str, dom: str, source: str = "") -> list[Problem]:
    """Every problem of one rendered page (``source``: the HTML file as built, for scripts)."""
    problems: list[Problem] = []
    body = _SCRIPT_STYLE.sub(" ", dom)
    text = visible_text(dom)
    for m in _TRUNCATED.finditer(text):
        problems.append(Problem(page, "truncated table", _snippet(text, m)))
    if "<mjx-merror" in body or "data-mjx-error" in body:
        for m in re.finditer(r'data-mjx-error="([^"]*)"', body):
            problems.append(Problem(page, "MathJax error", html.unescape(m.group(1))))
        if "data-mjx-error" not in body:
            problems.append(Problem(page, "MathJax error", "mjx-merror element"))
    for m in re.finditer(r"Math input error|Undefined control sequence|Missing open brace", text):
        problems.append(Problem(page, "MathJax error", _snippet(text, m)))
    has_math = re.search(r'class="[^"]*\bmath\b[^"]*"', body) is not None
    if has_math and "<mjx-container" not in body:
        problems.append(
            Problem(page, "raw TeX", "the page has mathematics that MathJax did not typeset")
        )
    for m in _MATH_SOURCE.finditer(source or dom):
        tex = html.unescape(m.group(2))
        if _DOUBLED_BACKSLASH.search(tex):
            problems.append(Problem(page, "doubled backslash in TeX", " ".join(tex.split())[:120]))
    for m in _RAW_ROLE.finditer(text):
        problems.append(Problem(page, "raw role", _snippet(text, m)))
    for m in _RAW_DIRECTIVE.finditer(text):
        problems.append(Problem(page, "raw directive", _snippet(text, m)))
    for start in _CELL_OUTPUT.finditer(body):
        stop = _NEXT_CELL.search(body, start.end())
        chunk = body[start.end() : stop.start() if stop else len(body)]
        out = html.unescape(_TAG.sub(" ", chunk))
        for m in _TQDM.finditer(out):
            problems.append(Problem(page, "progress bar in output", _snippet(out, m)))
            break
        problems += check_output(page, chunk)
    problems += check_figures(page, body)
    if page.startswith("notebooks/") and source:
        words = visible_words(source)
        if words > CHAPTER_WORDS:
            problems.append(
                Problem(page, "chapter too long", f"{words:,} words (at most {CHAPTER_WORDS:,})")
            )
    for m in _REMOTE_SCRIPT.finditer(source or dom):
        problems.append(Problem(page, "loaded from the network", m.group(0)))
    return problems


def find_chromium(given: str | None) -> str | None:
    """The Chromium executable: the one given, else the first of the usual names on PATH."""
    if given:
        return given
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--html", type=Path, default=ROOT / "_build" / "html", help="built book")
    parser.add_argument("--chromium", default=None, help="Chromium executable")
    parser.add_argument("--budget-ms", type=int, default=20_000, help="virtual time per page")
    args = parser.parse_args(argv)
    if not (args.html / "index.html").exists():
        print(f"no built book at {args.html}: run `make book` first", file=sys.stderr)
        return 2
    chromium = find_chromium(args.chromium)
    if chromium is None:
        print("Chromium not found (Debian: apt-get install chromium)", file=sys.stderr)
        return 2
    problems: list[Problem] = []
    found = pages(args.html)
    for page in found:
        rel = str(page.relative_to(args.html))
        dom = render(page, chromium, args.budget_ms)
        mine = check_dom(rel, dom, page.read_text(errors="replace"))
        print(f"{'ok  ' if not mine else 'FAIL'} {rel}")
        problems += mine
    for p in problems:
        print(p)
    print(f"{len(found)} pages checked, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
