"""The page side of a tab's session: what its address asks for and what its page script says
(``bridge.py``), as a part of ``Session``.

A deep link (``/?lesson=energy-cbf&gamma=20``) reaches the server twice: in the websocket
handshake's ``cbf-link`` cookie (``app.web.gate.link_of``), read before the tab's first GUI is
built, so the tab opens straight on the linked lesson with the link's values; and in the page
script's ``boot`` message once that GUI is there, which changes nothing then (it matters for
clients whose handshake had no cookie, and after a reconnect). A tab whose handshake carried
the cookie has the page script, so its run waits for the page's ``ready`` (the lesson text
has rendered) however long a loaded machine takes, instead of starting after a timeout while
nothing is on screen yet.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from lessons.core.lesson import Lesson
from lessons.core.params import ParamSet

from .bridge import link_query, link_values, read_query
from .edits import check_budget
from .playback import STEP_BUTTON_S

if TYPE_CHECKING:
    from .notifier import Notifier
    from .playback import Playback
    from .scene.view import SceneView
    from .widgets.panels import LessonPanels
    from .widgets.shell import Shell

PAGE_START_AFTER_S = 60.0  # a tab with the page script: its ready is resent every second


def linked_lesson(registry: Mapping[str, type[Lesson]], first: str, link: str | None
                  ) -> tuple[Lesson, dict[str, str], list[str]]:
    """The lesson a link opens with its values: (lesson, the link's parameter texts, a line
    per refused one). An unknown lesson in the link leaves ``first``; values the lesson
    refuses together leave its defaults (each refused value is named)."""
    wanted, texts = read_query(link or "", registry)
    cls = registry[wanted or first]
    good, bad = link_values(ParamSet(cls.PARAMS, {}), texts)
    if good:
        try:
            check_budget(cls, {**ParamSet(cls.PARAMS, {}).values, **good})
            return cls(**good), texts, bad
        except Exception as exc:  # a combination the lesson refuses: its defaults, said why
            bad = [*bad, f"{getattr(exc, 'name', 'values')}: {getattr(exc, 'message', exc)}"]
    return cls(), texts, bad[:8]


class PageSide:
    """Session methods for the page bridge and the address (mixed into ``Session``, which
    also provides ``apply``, ``seek`` and ``_invalidate``)."""

    lock: threading.RLock
    lesson: Lesson
    opened: int
    playback: Playback
    panels: LessonPanels | None
    shell: Shell
    notifier: Notifier
    registry: dict[str, type[Lesson]]
    bridge: Any
    view: SceneView
    _linked: dict[str, str] | None  # the link's values, applied when the tab was built

    def _link_refused(self, bad: list[str]) -> None:
        if bad:
            self.notifier.notify("Some parameters of the link were not used",
                                 "\n".join(bad), color="yellow")

    def _show_state(self) -> None:
        assert self.panels is not None
        self.bridge.show(self.opened, not self.playback.waiting,
                         link_query(self.lesson.id, self.lesson.params.changed_text()),
                         self.panels.log_slider_labels)

    def _apply_link(self, values: dict[str, str]) -> None:
        """Parameters a page address carries (``&gamma=20``), read and validated like typed
        values; the valid ones apply together, the others are named in one notice. The
        values the tab was built with (its handshake's link) are not applied again."""
        with self.lock:
            if self._linked is not None and values == self._linked:
                self._linked = None
                return
            self._linked = None
            good, bad = link_values(self.lesson.params, values)
            if good:
                self.apply(good)
            self._link_refused(bad)

    def _unknown_lesson(self, asked: str) -> None:
        """The address names a lesson that does not exist (a typo in a link)."""
        with self.lock:
            self.notifier.notify(f"There is no lesson {asked!r}",
                                 f"Known lessons: {', '.join(self.registry)}. Showing "
                                 f"{self.lesson.title} instead.", color="yellow")

    def _page_ready(self, opened: str) -> None:
        """The page rendered the text of opening ``opened``: if it is still the open lesson,
        its run starts."""
        with self.lock:
            if opened != str(self.opened):
                return
            self.view.settle()  # the panels are in place now: frame for the real canvas
            if self.playback.start():
                self._show_state()
            self._invalidate()

    def _fit(self, width: float) -> None:
        with self.lock:
            self.shell.fit(width)

    def _step_back(self) -> None:
        with self.lock:
            self.seek(max(0.0, self.playback.target - STEP_BUTTON_S))
