"""Waiting in tests for what another thread, process or the browser does next: the condition is
polled, and once the time is up the test fails naming what it waited for. A fixed sleep is a
guess that a slow or busy machine outruns; this waits only as long as it must."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_until(predicate: Callable[[], object], timeout: float = 15.0,
               what: str = "condition") -> None:
    """Return once ``predicate()`` is true; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)
