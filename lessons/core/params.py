"""Typed lesson parameters.

Every face (UI sliders, CLI ``--set``, REST schema, tests) reads the same ``Param`` objects, so
units, ranges and meanings are written once, here in the lesson definition.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

Kind = Literal["float", "int", "vector", "bool", "choice", "recording"]

#: The id of content a user handed over (an uploaded recording): never a file name.
UPLOAD_REF = re.compile(r"upload-[0-9a-f]{32}")
_ECHO = 40  # at most this many characters of a refused value are quoted back


class LocalFiles(Protocol):
    """Files a command-line user named (trusted and local) that a choice accepts besides its
    choices: ``register`` checks one and returns the value that now stands for it. Only the
    command line registers; no face that serves clients does, so to them it stays a choice."""

    def register(self, text: str) -> str: ...

    def __contains__(self, value: object) -> bool: ...


class ParamError(ValueError):
    """A parameter value that cannot be accepted; names the parameter and what is allowed."""

    def __init__(self, name: str, message: str) -> None:
        name = name if len(name) <= _ECHO else name[: _ECHO - 1] + "…"  # a client's key, maybe
        super().__init__(f"{name}: {message}")
        self.name = name
        self.message = message

    def __reduce__(self) -> tuple:  # crosses from a worker process intact
        return (ParamError, (self.name, self.message))


def _number_text(x: float) -> str:
    """The shortest text that reads back as the same float."""
    return repr(float(x)).removesuffix(".0")


def _shown(value: Any) -> str:
    """A refused value as quoted back in a message: short, whatever the client sent."""
    text = repr(value)
    return text if len(text) <= _ECHO else text[: _ECHO - 1] + "…"


@dataclass(frozen=True)
class Param:
    """One lesson parameter: its type, unit, range, default and one-line meaning.

    ``resets`` marks initial-state parameters: changing them restarts the run, while the others
    act on the running simulation at once.
    """

    name: str
    default: Any
    meaning: str
    unit: str = ""
    kind: Kind = "float"
    min: float | None = None
    max: float | None = None
    size: int = 1
    choices: tuple[str, ...] = ()
    resets: bool = False
    step: float | None = None
    label: str = ""
    # A vector whose length follows something else (one number per joint of the chosen
    # robot): the lengths it may have; the lesson checks the one it needs.
    sizes: tuple[int, int] | None = None
    local: LocalFiles | None = None  # a choice: command-line files it also accepts

    def __post_init__(self) -> None:
        # The default must itself be valid, otherwise every fresh lesson would be broken.
        self.validate(self.default)

    @property
    def display(self) -> str:
        return self.label or self.name

    def range_text(self) -> str:
        if self.kind == "choice":
            files = " (or, on the command line, a local file)" if self.local else ""
            return "one of " + ", ".join(self.choices) + files
        if self.kind == "bool":
            return "true or false"
        if self.kind == "recording":
            return ("empty for the default, a shipped recording (" + ", ".join(self.choices)
                    + ") or the id of an uploaded one (upload-…)")
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        count = f"{self.sizes[0]} to {self.sizes[1]}" if self.sizes else f"{self.size}"
        each = f"{count} numbers, each " if self.kind == "vector" else ""
        unit = f" {self.unit}" if self.unit else ""
        return f"{each}in [{lo}, {hi}]{unit}"

    def _check_number(self, x: Any, where: str = "") -> float:
        if isinstance(x, bool):
            raise ParamError(self.name, f"{where}{_shown(x)} is not a number; "
                             f"allowed: {self.range_text()}")
        if not isinstance(x, (int, float)):
            try:
                x = float(x)
            except (TypeError, ValueError, OverflowError):
                raise ParamError(self.name, f"{where}{_shown(x)} is not a number; "
                                 f"allowed: {self.range_text()}") from None
        try:
            x = float(x)
        except OverflowError:  # an integer beyond float range, e.g. 10**400 from JSON
            x = math.inf
        if not math.isfinite(x):
            raise ParamError(self.name, f"{where}{x} is not finite; allowed: {self.range_text()}")
        if (self.min is not None and x < self.min) or (self.max is not None and x > self.max):
            raise ParamError(self.name, f"{where}{x:g} is out of range; "
                             f"allowed: {self.range_text()}")
        return x

    def validate(self, value: Any) -> Any:
        """Return the value in canonical form or raise ``ParamError``."""
        if self.kind == "float":
            return self._check_number(value)
        if self.kind == "int":
            x = self._check_number(value)
            if x != int(x):
                raise ParamError(self.name, f"{x:g} is not a whole number")
            return int(x)
        if self.kind == "vector":
            if isinstance(value, str):
                return self.parse(value)
            try:
                items = list(value)
            except TypeError:
                raise ParamError(self.name, f"{_shown(value)} is not a list of {self.size} "
                                 "numbers") from None
            lo, hi = self.sizes or (self.size, self.size)
            if not lo <= len(items) <= hi:
                count = f"{lo} to {hi}" if lo != hi else f"{lo}"
                raise ParamError(self.name, f"needs {count} numbers, got {len(items)}")
            return tuple(self._check_number(v, f"item {i + 1}: ") for i, v in enumerate(items))
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, str):
                return self.parse(value)
            raise ParamError(self.name, f"{_shown(value)} is not true or false")
        if self.kind == "choice":
            if value not in self.choices and not (self.local is not None
                                                   and value in self.local):
                raise ParamError(self.name, f"{_shown(value)} is not allowed; {self.range_text()}")
            return value
        if self.kind == "recording":
            return self._check_ref(value)
        raise AssertionError(self.kind)

    def _check_ref(self, value: Any) -> str:
        """A recording reference: '' (the default), a shipped name or an upload id. Anything
        else is refused without touching the file system, so no client can name a file."""
        if isinstance(value, str) and (value == "" or value in self.choices
                                       or UPLOAD_REF.fullmatch(value)):
            return value
        raise ParamError(self.name, f"{_shown(value)} is not a known recording; "
                         f"allowed: {self.range_text()}")

    def parse(self, text: str) -> Any:
        """Read a value from command-line text: ``1,2`` for vectors, ``true`` for booleans."""
        text = text.strip()
        if self.kind == "vector":
            parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
            return self.validate([self._check_number(p.strip(), f"item {i + 1}: ")
                                  for i, p in enumerate(parts)])
        if self.kind == "bool":
            low = text.lower()
            if low in ("true", "1", "yes", "on"):
                return True
            if low in ("false", "0", "no", "off"):
                return False
            raise ParamError(self.name, f"{_shown(text)} is not true or false")
        return self.validate(text)

    def text(self, value: Any) -> str:
        """``value`` as command-line text that ``parse`` reads back to the same value (a link's
        ``gamma=20``, a vector's ``1,1.2``)."""
        if self.kind == "vector":
            return ",".join(_number_text(v) for v in value)
        if self.kind == "bool":
            return "true" if value else "false"
        if self.kind in ("float", "int"):
            return _number_text(value)
        return str(value)

    def schema(self) -> dict[str, Any]:
        """A JSON-friendly description (CLI ``lessons --json`` and the REST API)."""
        out: dict[str, Any] = {"name": self.name, "kind": self.kind, "unit": self.unit,
                               "default": list(self.default) if self.kind == "vector"
                               else self.default,
                               "meaning": self.meaning, "resets": self.resets}
        if self.kind in ("float", "int", "vector"):
            out |= {"min": self.min, "max": self.max}
        if self.kind == "vector":
            out["size"] = self.size
            if self.sizes:
                out["sizes"] = list(self.sizes)
        if self.kind in ("choice", "recording"):
            out["choices"] = list(self.choices)
        if self.kind == "recording":
            out["pattern"] = UPLOAD_REF.pattern
        return out


@dataclass
class ParamSet:
    """Validated values for one lesson's parameters."""

    params: tuple[Param, ...]
    values: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.by_name = {p.name: p for p in self.params}
        given = dict(self.values)
        self.values = {p.name: p.default for p in self.params}
        self.update(given)

    def update(self, changes: Mapping[str, Any]) -> None:
        """Validate all changes first, then apply: a bad value changes nothing."""
        checked = {}
        for name, value in changes.items():
            if name not in self.by_name:
                known = ", ".join(self.by_name)
                raise ParamError(name, f"unknown parameter; known: {known}")
            checked[name] = self.by_name[name].validate(value)
        self.values.update(checked)

    def parse_assignments(self, items: Iterable[str]) -> dict[str, Any]:
        """Turn ``NAME=VALUE`` strings into validated values."""
        out = {}
        for item in items:
            name, sep, text = item.partition("=")
            name = name.strip()
            if not sep:
                raise ParamError(name or item, "expected NAME=VALUE")
            if name not in self.by_name:
                raise ParamError(name, "unknown parameter; known: " + ", ".join(self.by_name))
            out[name] = self.by_name[name].parse(text)
        return out

    def changed_text(self) -> dict[str, str]:
        """The values that differ from their defaults, as text (``Param.text``)."""
        return {p.name: p.text(self.values[p.name]) for p in self.params
                if self.values[p.name] != p.default}

    def __getitem__(self, name: str) -> Any:
        return self.values[name]


def whole_steps(values: Mapping[str, Any], name: str, step: str = "dt") -> int:
    """A period or delay ``values[name]`` in simulation steps of ``values[step]``; a lesson
    that holds commands over whole steps refuses one that is not a whole number of them."""
    n = values[name] / values[step]
    if abs(n - round(n)) > 1e-6:
        raise ParamError(name, f"{values[name]:g} s is not a multiple of {step} = "
                         f"{values[step]:g} s")
    return round(n)
