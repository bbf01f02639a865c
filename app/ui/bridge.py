"""The page bridge: how a tab's session and CBF Lab's page script (``app/web/static/app.js``)
talk, beyond viser's widgets.

Page -> server: the script writes small JSON objects into one hidden text input labelled
``cbf-bridge``; viser delivers each as an edit of that input. Every such message is untrusted
input: at most ``MAX_MESSAGE`` characters, a JSON object whose ``kind`` is known and whose
fields have the expected types and sizes, or it is ignored (logged at debug level, never an
error shown to anyone):

    boot   {query: str, width: number, height: number}   once, when the bridge appears;
           the query opens its lesson and sets its parameters (``read_query``)
    ready  {open: str}                                   the lesson text of open #N rendered
    key    {key: "space" | "reset" | "step" | "back"}   a shortcut outside text fields

Server -> page: attributes of one hidden ``.cbf-state`` element (an HTML widget):

    data-open         "N": the number of the lesson opened last (the lesson text carries the
                      same ``data-open``, so the script knows when *that* text has rendered)
    data-started      "N" once open #N plays (the script stops re-sending ``ready``)
    data-query        "lesson=ID&gamma=20": the lesson and its edited parameters; the page
                      keeps its address bar on it (a reload or a copied link reopens the run)
    data-log-sliders  JSON list of the labels of logarithmic sliders, whose index box the
                      script hides (their number box above shows the real value)

Clients without the script (protocol clients, tests) never send ``ready``; the session starts
them after a timeout instead (``Session``).
"""

from __future__ import annotations

import html
import json
import logging
import math
import threading
from collections import deque
from collections.abc import Callable, Collection, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qs, urlencode

import viser

from lessons.core.params import ParamError, ParamSet

log = logging.getLogger(__name__)

LABEL = "cbf-bridge"
MAX_MESSAGE = 4096  # characters of one message
MAX_QUERY = 2000
MAX_FIELDS = 32  # fields of a page address
KEYS = ("space", "reset", "step", "back")
_FIELDS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "boot": {"query": str, "width": (int, float), "height": (int, float)},
    "ready": {"open": str},
    "key": {"key": str},
}


@dataclass(frozen=True)
class Message:
    kind: str
    fields: dict[str, Any] = field(default_factory=dict)


def parse(text: object) -> Message | None:
    """A bridge message, or None for anything that is not a well-formed one."""
    if not isinstance(text, str) or not text or len(text) > MAX_MESSAGE:
        return None
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("kind"), str):
        return None
    spec = _FIELDS.get(data["kind"])
    if spec is None:
        return None
    fields = {}
    for name, kinds in spec.items():
        value = data.get(name)
        if value is None and name in ("width", "height"):
            continue  # optional
        if isinstance(value, bool) or not isinstance(value, kinds):
            return None
        if isinstance(value, float) and not math.isfinite(value):
            return None
        fields[name] = value
    if data["kind"] == "boot" and len(fields["query"]) > MAX_QUERY:
        return None
    if data["kind"] == "ready" and not (fields["open"].isdigit() and len(fields["open"]) < 10):
        return None
    if data["kind"] == "key" and fields["key"] not in KEYS:
        return None
    return Message(data["kind"], fields)


_POOL = ThreadPoolExecutor(8, thread_name_prefix="cbf-bridge")


class _SerialQueue:
    """Acts on a tab's messages one at a time, on a shared thread pool (no thread per tab),
    and holds at most a few: only the newest ``boot`` and ``ready`` matter (each replaces a
    pending one), and at most ``MAX_KEYS`` shortcuts wait. A tab that sends thousands of
    messages costs a handful of actions, and nothing is left to run once it has closed."""

    MAX_KEYS = 4

    def __init__(self, handle: Callable[[Message], object]) -> None:
        self.handle = handle
        self._latest: dict[str, Message] = {}
        self._keys: deque[Message] = deque(maxlen=self.MAX_KEYS)
        self._lock = threading.Lock()
        self._draining = False
        self._closed = False
        self.coalesced = 0  # messages replaced or dropped before they ran (tests)

    def put(self, message: Message) -> None:
        with self._lock:
            if self._closed:
                return
            if message.kind == "key":
                self.coalesced += len(self._keys) == self.MAX_KEYS
                self._keys.append(message)
            else:
                self.coalesced += message.kind in self._latest
                self._latest[message.kind] = message
            if self._draining:
                return
            self._draining = True
        _POOL.submit(self._drain)

    def close(self) -> None:
        """The tab closed: forget what waits; nothing more is taken."""
        with self._lock:
            self._closed = True
            self._latest.clear()
            self._keys.clear()

    @property
    def pending(self) -> int:
        with self._lock:
            return len(self._latest) + len(self._keys)

    def _next(self) -> Message | None:
        with self._lock:
            if "boot" in self._latest:  # the address first, then keys, then "rendered"
                return self._latest.pop("boot")
            if self._keys:
                return self._keys.popleft()
            if self._latest:
                return self._latest.pop(next(iter(self._latest)))
            self._draining = False
            return None

    def _drain(self) -> None:
        while (item := self._next()) is not None:
            try:
                self.handle(item)
            except Exception:  # one message's failure must not stop the next ones
                log.exception("a page message failed")


def read_query(query: str, known: Iterable[str]) -> tuple[str | None, dict[str, str]]:
    """What a page address asks for: the lesson (``lesson=ID``, if it is one of ``known``) and
    the other fields as text (``gamma=20``), one value each, for the lesson to validate like
    any other input. A field given twice counts as not given (which one would the user mean?)."""
    try:
        values = parse_qs(query[:MAX_QUERY], max_num_fields=MAX_FIELDS)
    except ValueError:
        return None, {}
    single = {k: v[0] for k, v in values.items() if len(v) == 1 and len(k) <= 64}
    wanted = single.pop("lesson", None)
    return (wanted if wanted in set(known) else None), single


def asked_lesson(query: str) -> str | None:
    """The lesson id a page address names, known or not (at most 40 characters of it)."""
    try:
        values = parse_qs(query[:MAX_QUERY], max_num_fields=MAX_FIELDS).get("lesson", [])
    except ValueError:
        return None
    return values[0][:40] if len(values) == 1 else None


def query_lesson(query: str, known: Iterable[str]) -> str | None:
    """The lesson a page address asks for (``lesson=ID``), if it is one of ``known``."""
    return read_query(query, known)[0]


def link_values(params: ParamSet, values: Mapping[str, str]
                ) -> tuple[dict[str, Any], list[str]]:
    """A link's parameters read as typed text: (the valid values, a line per refused one)."""
    good: dict[str, Any] = {}
    bad: list[str] = []
    for name, text in values.items():
        try:
            good |= params.parse_assignments([f"{name}={text}"])
        except ParamError as err:
            bad.append(f"{err.name[:64]}: {err.message}")
    return good, bad[:8]


def link_query(lesson_id: str, changed: Mapping[str, str]) -> str:
    """The address that reopens a lesson with its edited parameters: ``lesson=ID&gamma=20``."""
    return urlencode({"lesson": lesson_id, **changed}, safe=",")


def state_html(open_n: int, started: bool, query: str, log_sliders: Iterable[str]) -> str:
    attrs = {"data-open": str(open_n), "data-started": str(open_n) if started else "",
             "data-query": query, "data-log-sliders": json.dumps(list(log_sliders))}
    body = " ".join(f'{k}="{html.escape(v, quote=True)}"' for k, v in attrs.items())
    return f'<div class="cbf-state" {body}></div>'


@dataclass
class PageActions:
    """What the page's messages do; the session provides these."""

    lessons: Collection[str]  # the lesson ids a page address may name
    open_lesson: Callable[[str], None]
    apply_link: Callable[[dict[str, str]], None]  # parameters from the address, as text
    fit: Callable[[float], None]  # the browser window is this many px wide
    ready: Callable[[str], None]  # the text of this opening has rendered
    keys: Mapping[str, Callable[[], None]]  # one action per name in KEYS
    unknown: Callable[[str], None] | None = None  # the address names no known lesson


class PageBridge:
    """The hidden input and the hidden state element of one tab. Messages arrive on
    viser's thread pool; each well-formed one becomes a call of ``actions``."""

    def __init__(self, gui: viser.GuiApi, actions: PageActions) -> None:
        self.actions = actions
        self.ignored = 0  # malformed messages (tests, diagnostics)
        self.input = gui.add_text(LABEL, "", order=1000, hint="used by the page script")
        self.state = gui.add_html(state_html(0, False, "", ()), order=1001)
        self._queue = _SerialQueue(self._act)
        self.input.on_update(self._edited)

    async def _edited(self, event: viser.GuiEvent) -> None:
        """On viser's event loop, right after it stored the new value: read it now. (A plain
        callback runs later on a thread and reads whatever value is current by then, so of two
        messages in quick succession, boot then ready, it would see ready twice.) The work
        itself goes to a thread, in the order the messages came."""
        if event.client is not None:  # not our own assignment: the page
            message = self._parse(self.input.value)
            if message is not None:
                self._queue.put(message)

    def close(self) -> None:
        """The tab closed: messages still waiting are dropped."""
        self._queue.close()

    def _parse(self, text: object) -> Message | None:
        message = parse(text)
        if message is None:
            self.ignored += 1
            log.debug("ignored a malformed bridge message")
        return message

    def receive(self, text: object) -> bool:
        """Act on one message as the page sent it, now; False (and nothing done) if
        malformed."""
        message = self._parse(text)
        if message is None:
            return False
        self._act(message)
        return True

    def _act(self, message: Message) -> None:
        fields, act = message.fields, self.actions
        if message.kind == "boot":
            if "width" in fields:
                act.fit(float(fields["width"]))
            wanted, values = read_query(fields["query"], act.lessons)
            if wanted is not None:
                act.open_lesson(wanted)
            elif (asked := asked_lesson(fields["query"])) and act.unknown is not None:
                act.unknown(asked)
            if values:
                act.apply_link(values)
        elif message.kind == "ready":
            act.ready(fields["open"])
        else:
            act.keys[fields["key"]]()

    def show(self, open_n: int, started: bool, query: str, log_sliders: Iterable[str]) -> None:
        self.state.content = state_html(open_n, started, query, log_sliders)
