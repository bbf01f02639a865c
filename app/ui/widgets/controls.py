"""One GUI control per lesson ``Param``, built from its kind, range and unit alone.

The UI never knows a lesson's parameters by name: every control here is derived from the
``Param`` objects, so a new lesson gets its panel for free. A control reports user changes to
``on_change(name, value)``; ``show(value)`` puts a value on screen without reporting it back
(needed to revert a rejected value and to follow drags).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import viser

from lessons.core.params import Param

from ..files import shown_as, upload_named
from ..numeric import nice_step

OnChange = Callable[[str, Any], None]
TYPING_PAUSE_S = 0.6  # typed input is applied once the user stops typing for this long
LOG_RATIO = 1000.0  # a positive range wider than this gets a logarithmic slider
_MANTISSAS = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)


def label_for(param: Param) -> str:
    return f"{param.display} [{param.unit}]" if param.unit else param.display


def hint_for(param: Param) -> str:
    restart = " Changing it restarts the run." if param.resets else ""
    return f"{param.meaning} — {param.range_text()}.{restart}"


def log_ladder(lo: float, hi: float, default: float) -> list[float]:
    """Round values from lo to hi, ~10 per decade, plus the ends and the default."""
    values = {lo, hi, default}
    for decade in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        for m in _MANTISSAS:
            v = float(f"{m * 10.0 ** decade:.6g}")
            if lo <= v <= hi:
                values.add(v)
    return sorted(values)


def linear_step(param: Param) -> float:
    """The slider step: the Param's own, else a 1-2-5 step of ~1/200 of the range that keeps
    the default on the grid."""
    if param.step:
        return float(param.step)
    assert param.min is not None and param.max is not None
    step = nice_step(param.max - param.min, 200)
    for _ in range(4):
        k = (param.default - param.min) / step
        if abs(k - round(k)) < 1e-6:
            break
        step /= 10
    return step


class Control:
    """Base: a parameter, its handles and the suppression flag for programmatic updates."""

    def __init__(self, param: Param, on_change: OnChange) -> None:
        self.param = param
        self.on_change = on_change
        self.handles: list[viser.GuiInputHandle] = []
        self._quiet = False
        self._timer: threading.Timer | None = None

    @property
    def handle(self) -> viser.GuiInputHandle:
        """The main handle (the one a user or a test types into)."""
        return self.handles[0]

    def show(self, value: Any) -> None:
        self._quiet = True
        try:
            self._show(value)
        finally:
            self._quiet = False

    def _show(self, value: Any) -> None:
        self.handle.value = value

    def _report(self, value: Any) -> None:
        if not self._quiet:
            self.on_change(self.param.name, value)

    def _bind(self, handle: viser.GuiInputHandle, convert: Callable[[Any], Any] = lambda v: v,
              typed: bool = False) -> viser.GuiInputHandle:
        """Report the handle's changes. A ``typed`` input (number or text box) sends every
        keystroke from the browser, and "0" on the way to "0.5" would be refused and
        reverted under the user's fingers, so browser edits there wait for a pause in
        typing. Assignments from Python (``event.client is None``) apply at once."""
        self.handles.append(handle)

        def on_update(event: viser.GuiEvent) -> None:
            if typed and event.client is not None and not self._quiet:
                self._later(lambda: self._report(convert(handle.value)))
            else:
                self._report(convert(event.target.value))

        handle.on_update(on_update)
        return handle

    def _later(self, fn: Callable[[], None]) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer = threading.Timer(TYPING_PAUSE_S, fn)
        self._timer.daemon = True
        self._timer.start()

    def remove(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        for h in self.handles:
            h.remove()


def log_label(param: Param) -> str:
    """The label of a logarithmic slider; the page script finds these labels (``.cbf-state``'s
    ``data-log-sliders``) and hides the slider's index box."""
    return f"{param.display}, log scale"


class LogControl(Control):
    """A number box (exact value) over a slider on a logarithmic ladder of round values; the
    page script hides the slider's own index box, which would show a ladder index."""

    def __init__(self, gui: viser.GuiApi, param: Param, value: float,
                 on_change: OnChange) -> None:
        super().__init__(param, on_change)
        assert param.min is not None and param.max is not None
        self.ladder = log_ladder(param.min, param.max, param.default)
        number = gui.add_number(label_for(param), float(value), min=param.min, max=param.max,
                                step=_number_step(value), hint=hint_for(param))
        number.precision = max(number.precision, 4)  # typed values keep their digits
        self._bind(number, float, typed=True)
        marks = _decade_marks(self.ladder)
        self.slider = gui.add_slider(log_label(param), 0, len(self.ladder) - 1, 1,
                                     self._index(value), marks=marks, hint=hint_for(param))
        self.handles.append(self.slider)
        self.slider.on_update(lambda event: self._from_slider(int(event.target.value)))

    def _index(self, value: float) -> int:
        logs = [abs(math.log10(v) - math.log10(max(value, 1e-300))) for v in self.ladder]
        return logs.index(min(logs))

    def _from_slider(self, i: int) -> None:
        if self._quiet:
            return
        value = self.ladder[max(0, min(i, len(self.ladder) - 1))]
        self.show(value)
        self.on_change(self.param.name, value)

    def _show(self, value: Any) -> None:
        self.handle.step = _number_step(float(value))
        self.handle.value = float(value)
        self.slider.value = self._index(float(value))


MAX_MARKS = 5  # decade labels under a log slider; more would overlap in a narrow panel


def mark_text(x: float) -> str:
    """A short tick label: 0.01, 1, 100, then 10⁴, 10⁵ (five digits do not fit under a
    slider of a narrow panel)."""
    if x >= 1e4 or x < 1e-3:
        e = round(math.log10(x))
        if math.isclose(x, 10.0 ** e, rel_tol=1e-9):
            return "10" + str(e).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"{x:g}"


def _decade_marks(ladder: list[float]) -> tuple[tuple[int, str], ...]:
    """Slider marks at the powers of ten (every other one when there are many), plus an end
    when it is far from any of them."""
    logs = [math.log10(v) for v in ladder]
    marks = [i for i, x in enumerate(logs) if math.isclose(x, round(x), abs_tol=1e-9)]
    room = 0.45  # decades between an end and the nearest mark for the end to get a label
    if len(marks) > MAX_MARKS:
        marks, room = marks[::2], 1.5
    for end in (0, len(ladder) - 1):
        if all(abs(logs[end] - logs[i]) > room for i in marks):
            marks.append(end)
    return tuple((i, mark_text(ladder[i])) for i in sorted(marks))


def _number_step(value: float) -> float:
    """Arrow-key step of a number box: two significant digits of the current value."""
    if value <= 0 or not math.isfinite(value):
        return 0.01
    return 10.0 ** (math.floor(math.log10(value)) - 1)


def build_control(gui: viser.GuiApi, param: Param, value: Any,
                  on_change: OnChange) -> Control:
    """The control that fits ``param``'s kind and range, showing ``value``."""
    kind = param.kind
    label, hint = label_for(param), hint_for(param)
    c = Control(param, on_change)
    bounded = param.min is not None and param.max is not None
    if kind == "float" and bounded and param.min > 0 and param.max / param.min >= LOG_RATIO:
        return LogControl(gui, param, value, on_change)
    if kind == "float" and bounded:
        c._bind(gui.add_slider(label, float(param.min), float(param.max), linear_step(param),
                               float(value), hint=hint), float)
    elif kind == "int" and bounded:
        c._bind(gui.add_slider(label, int(param.min), int(param.max), int(param.step or 1),
                               int(value), hint=hint), int)
    elif kind in ("float", "int"):
        c._bind(gui.add_number(label, value, min=param.min, max=param.max,
                               step=param.step or (1 if kind == "int" else None), hint=hint),
                typed=True)
    elif kind == "vector" and param.size in (2, 3):
        c._bind(_vector(gui, param, value, label, hint), tuple, typed=True)
    elif kind == "vector":
        c = _TextVector(param, on_change)
        # Raw text: the lesson parses it, so a malformed entry is a ParamError like any other.
        c._bind(gui.add_text(label, _vector_text(value), hint=hint), str, typed=True)
    elif kind == "bool":
        c._bind(gui.add_checkbox(label, bool(value), hint=hint), bool)
    elif kind == "choice":
        c._bind(gui.add_dropdown(label, param.choices, initial_value=value, hint=hint))
    else:  # a recording: the shipped ones, plus the current one if it was uploaded
        c = _RecordingChoice(param, on_change, value)
        c._bind(gui.add_dropdown(label, c.options(), initial_value=c.text(), hint=hint),
                c.value_of)
    return c


class _RecordingChoice(Control):
    """A dropdown of recordings; an upload adds an option named by its file name (its
    storage reference stays on the server: ``files.shown_as``)."""

    def __init__(self, param: Param, on_change: OnChange, value: str) -> None:
        super().__init__(param, on_change)
        self.upload = value if value and value not in param.choices else ""

    def options(self) -> tuple[str, ...]:
        extra = (shown_as(self.upload, self.param.choices),) if self.upload else ()
        return tuple(self.param.choices) + extra

    def text(self) -> str:
        return shown_as(self.upload, self.param.choices) if self.upload else \
            self.param.choices[0]

    def value_of(self, text: Any) -> Any:
        return upload_named(str(text), self.upload, self.param.choices)

    def _show(self, value: Any) -> None:
        if value and value not in self.param.choices:
            self.upload = value
        self.handle.options = self.options()
        self.handle.value = shown_as(value, self.param.choices) if value else \
            self.param.choices[0]


def _vector(gui: Any, param: Param, value: Any, label: str, hint: str) -> Any:
    n = param.size
    lo = None if param.min is None else (float(param.min),) * n
    hi = None if param.max is None else (float(param.max),) * n
    step = param.step or (nice_step(param.max - param.min, 200) if lo and hi else 0.01)
    add = gui.add_vector2 if n == 2 else gui.add_vector3
    return add(label, tuple(float(v) for v in value), min=lo, max=hi, step=step, hint=hint)


def _vector_text(value: Any) -> str:
    return ", ".join(f"{float(v):g}" for v in value)


class _TextVector(Control):
    """Vectors longer than 3 as comma-separated text."""

    def _show(self, value: Any) -> None:
        self.handle.value = _vector_text(value)
