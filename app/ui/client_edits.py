"""Which GUI edits a tab may send, and how a failing GUI callback is logged.

viser 1.1.1 applies a ``GuiUpdateMessage`` to whatever attribute of the element's state the
client names (its label, its options, even its callback list) and casts the value with the
element's type, unchecked: a dropdown accepted a value that is none of its options, a slider a
60 kB string. CBF Lab's widgets then failed in their callbacks, and viser printed each failure
with its whole value (5 × 10 MiB of values made 100 MiB of log). So an edit reaches viser only
when (``acceptable``):

* it sets ``value`` and nothing else;
* the value has the element's type: a finite number for a number or slider, a boolean for a
  checkbox or button, text of at most ``MAX_TEXT`` characters for a text input, one of the
  options for a dropdown or button group, a list of as many finite numbers for a vector.

A GUI callback that fails anyway is logged in a few lines (its place in the code and a brief
quote of the error), at most ``MAX_REPORTS`` times a minute (``install_brief_errors``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import viser

log = logging.getLogger("cbf_lab.gui")

MAX_TEXT = 4096  # the page bridge's messages are at most this long
MAX_REPORTS = 10  # failed callbacks logged per minute


def _number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def acceptable(state: Any, updates: object) -> bool:
    """Whether a client may apply ``updates`` to the element whose state is ``state``."""
    if not isinstance(updates, dict) or set(updates) != {"value"}:
        return False
    value, current = updates["value"], state.value
    options = getattr(state.props, "options", None)
    if options is not None:
        return isinstance(value, str) and value in options
    if isinstance(current, bool):
        return isinstance(value, bool)
    if isinstance(current, int | float):
        return _number(value)
    if isinstance(current, str):
        return isinstance(value, str) and len(value) <= MAX_TEXT
    if isinstance(current, tuple):
        return (isinstance(value, list | tuple) and len(value) == len(current)
                and all(_number(x) for x in value))
    return False


def edit_checker(server: viser.ViserServer) -> Callable[[str, object], bool]:
    """``check(uuid, updates)`` for the wire filter: an unknown element passes (viser ignores
    it); a known one must accept the edit."""

    def check(uuid: str, updates: object) -> bool:
        handle = server.gui._gui_input_handle_from_uuid.get(uuid)
        if handle is None:
            for client in server.get_clients().values():
                handle = client.gui._gui_input_handle_from_uuid.get(uuid)
                if handle is not None:
                    break
        return handle is None or acceptable(handle._impl, updates)

    return check


def _brief(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[:limit - 1] + "…"


_reports: list[float] = []
_reports_lock = threading.Lock()


def report(exc: BaseException) -> None:
    """Log a GUI callback's failure briefly (see the module docstring)."""
    now = time.monotonic()
    with _reports_lock:
        _reports[:] = [t for t in _reports if now - t < 60.0]
        if len(_reports) >= MAX_REPORTS:
            return
        _reports.append(now)
    where = "".join(traceback.format_tb(exc.__traceback__, limit=-4))
    log.error("a GUI callback failed: %s: %s\n%s", type(exc).__name__,
              _brief(repr(exc.args[0]) if exc.args else ""), where.rstrip())


def _report_future(future: Future[Any]) -> None:
    if not future.cancelled() and future.exception() is not None:
        report(future.exception())  # type: ignore[arg-type]


def install_brief_errors() -> None:
    """viser reports failed callbacks through ``print_threadpool_errors``, by name from its
    modules: point those names at ``report``."""
    from viser import _gui_api, _scene_api, _viser

    for module in (_gui_api, _scene_api, _viser):
        if hasattr(module, "print_threadpool_errors"):
            module.print_threadpool_errors = _report_future  # type: ignore[attr-defined]
