"""Every error of ``sfdqn`` on one line: tyro's boxed message condensed, an exception's text.

A bad command line is a :class:`UsageError` (``sfdqn <command>: error: ... (see ... --help)``);
any other exception is printed by :func:`one_line` (``--debug`` shows the traceback instead).
"""

import os
import re
from collections.abc import Iterator
from contextlib import contextmanager


class UsageError(Exception):
    """A bad command line: printed as ``sfdqn <command>: error: ... (see ... --help)``."""


@contextmanager
def captured_wide_stderr() -> Iterator[list[str]]:
    """Capture stderr, with a terminal too wide for tyro to wrap an error message."""
    import io
    from contextlib import redirect_stderr

    buffer = io.StringIO()
    out: list[str] = []
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100000"
    try:
        with redirect_stderr(buffer):
            yield out
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old
        out.append(buffer.getvalue())


_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_RULE = re.compile(r"^[\s─━-]*$")


def condense(text: str) -> str:
    """Condense tyro's boxed error to one line: the box's first paragraph (its title if empty)."""
    lines = [_ANSI.sub("", line).strip() for line in text.splitlines() if line.strip()]
    title = ""
    body: list[str] = []
    if len(lines) > 1 and not _RULE.match(lines[0]) and _RULE.match(lines[1]):
        title, lines = lines[0], lines[2:]  # the box drawn in ASCII (not a UTF-8 stream)
    for line in lines:
        if line.startswith("╭"):
            title = line.strip("╭╮─ ")
            continue
        if line.startswith("╰"):
            break
        inner = line.strip("│").strip()
        if _RULE.match(inner):
            if body:
                break
            continue
        body.append(inner)
    message = " ".join(body) or title or " ".join(" ".join(lines).split())
    # "Error parsing dqn: DQNConfig.gamma must be ..." -> the config's own message
    return re.sub(r"^Error parsing (?!-)[\w.]+: ", "", message) or "invalid arguments"


def one_line(exc: BaseException) -> str:
    """An exception as one line: its message (the type's name too, for unexpected kinds)."""
    text = " ".join(str(exc).split()) or "no message"
    if isinstance(exc, ValueError | FileNotFoundError | TypeError):
        return text
    return f"{type(exc).__name__}: {text} (--debug for the traceback)"
