"""What a tab tells its user when something goes wrong, and the "failed" pause.

A failure inside the lesson is caught, logged, recorded and shown to this tab's user; it never
reaches the server or other tabs. A failure that would repeat every frame (the simulation
stopped) also *fails* the session: ``on_stop`` pauses the playback and ``failed`` stays set
until the user acts, so a persistent error is reported once, not thirty times a second.
Refusals of something the user gave (a file) open a modal that stays until closed, because
its message says how to fix the file.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Callable

import viser

from lessons.core.params import ParamError

log = logging.getLogger(__name__)

NOTIFICATION_S = 6.0


def error_modal(gui: viser.GuiApi, title: str, message: str) -> viser.GuiModalHandle:
    """A modal that says what is wrong with something the user gave."""
    with gui.add_modal(title) as modal:
        gui.add_html(f'<div class="cbf-error">{html.escape(message)}</div>')
        gui.add_button("Close").on_click(lambda _: modal.close())
    return modal


class Notifier:
    """Notifications, errors and the failed flag of one tab. ``client`` needs ``gui`` and
    ideally ``add_notification`` (a viser ClientHandle has both)."""

    def __init__(self, client: viser.ClientHandle, on_stop: Callable[[], None]) -> None:
        self.client = client
        self.on_stop = on_stop
        self.notifications: list[tuple[str, str]] = []  # (title, body), everything shown
        self.errors: list[BaseException] = []
        self.failed = False  # set by a stopping error; cleared by any user action

    def clear(self) -> None:
        """The user acted: the session may run again."""
        self.failed = False

    def notify(self, title: str, body: str, color: str = "blue") -> None:
        self.notifications.append((title, body))
        add = getattr(self.client, "add_notification", None)
        if add is None:
            return
        try:
            add(title, body, auto_close_seconds=NOTIFICATION_S, color=color)
        except Exception:  # a closing connection must not turn one error into two
            log.debug("notification not delivered", exc_info=True)

    def fail(self, exc: BaseException, title: str, stop: bool = True) -> None:
        """Log, record and tell the user; ``stop`` pauses the session until the user acts."""
        log.error("%s (session %s)", title, getattr(self.client, "client_id", "?"),
                  exc_info=exc)
        self.errors.append(exc)
        if stop:
            self.failed = True
            self.on_stop()
        self.notify(title, f"{type(exc).__name__}: {exc}", color="red")

    def report(self, exc: BaseException, title: str) -> None:
        """A failure of background work: told, but the live run goes on."""
        self.fail(exc, title, stop=False)

    def guard(self, fn: Callable[[], object], title: str = "The simulation stopped") -> None:
        """Run ``fn``; an exception fails the session instead of escaping."""
        try:
            fn()
        except Exception as exc:
            self.fail(exc, title)

    def refused_change(self, exc: Exception, on_refused: Callable[[str], None] | None) -> None:
        """The lesson refused a change with ``exc``. ``on_refused(message)``, when given,
        reports it instead of the usual notification (the message names the parameter), and
        then any error counts as a refusal (an uploaded file the lesson chokes on must not
        stop the run); otherwise an invalid value is notified and any other error fails the
        session."""
        invalid = isinstance(exc, ParamError)
        if on_refused is not None:
            if not invalid:
                log.warning("change refused by an error", exc_info=exc)
            on_refused(str(exc) if invalid else f"{type(exc).__name__}: {exc}")
        elif isinstance(exc, ParamError):
            self.notify(f"{exc.name}: value refused", exc.message, color="red")
        else:
            self.fail(exc, "The lesson failed to apply the change")

    def refuse(self, title: str, heading: str, message: str) -> None:
        """Something the user gave was refused: recorded under ``title``, explained in a
        modal headed ``heading``."""
        self.notifications.append((title, message))
        error_modal(self.client.gui, heading, message)
