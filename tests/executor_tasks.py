"""Module-level tasks for the executor tests (worker processes import them by name)."""

import os
import time
from pathlib import Path


def square(x):
    """x * x; raises on 3."""
    if x == 3:
        raise ValueError("three is refused")
    return x * x


def flaky(arg):
    """Fails on its first call (marker file absent), succeeds on the second."""
    marker = Path(arg)
    if not marker.exists():
        marker.write_text("tried")
        raise RuntimeError("first attempt fails")
    return "second attempt"


def dies_once(arg):
    """Its worker process dies on the first call (marker file absent); returns on the next."""
    folder, value = arg
    marker = Path(folder) / f"died-{value}"
    if not marker.exists():
        marker.write_text("died")
        os._exit(9)
    return value


def always_dies(arg):
    """Its worker process dies every time."""
    os._exit(9)


def slow_write(arg):
    """Record this worker's pid, sleep, then write a result file (which must never appear)."""
    folder, i, seconds = arg
    Path(folder, f"pid-{i}").write_text(str(os.getpid()))
    time.sleep(seconds)
    Path(folder, f"result-{i}").write_text("written")
    return i


def pid(_):
    """The worker's process id."""
    time.sleep(0.2)
    return os.getpid()
