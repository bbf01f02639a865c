"""The lesson base class: what every face (UI, CLI, API, tests) drives.

A lesson owns validated parameters, a simulation state, a safety filter and a ``History``. Its
``step`` advances one dt and records one row; ``scene`` describes what to draw now; ``live``
holds the last filter step for the equation panel. Subclasses supply the science in ``_setup``
and ``_step``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .barriers import Row
from .claims import Claim
from .diagnosis import REASONS
from .params import Param, ParamError, ParamSet
from .records import History
from .safety_filter import BAD, FilterResult
from .scene import Scene
from .verdict import Tolerance

MAX_STEPS = 1_000_000  # a run longer than this is refused: it would tie a process up for minutes


@dataclass(frozen=True)
class Plot:
    """One live plot: which columns against time, with a unit for the y axis.

    ``colors`` (RGB, one per series) are the colours the scene draws the same things in, so a
    plot and the 3-D view read alike; without them the UI's palette is used. ``symlog`` > 0
    makes the y axis symmetric-logarithmic, linear within ±symlog: for barrier values whose
    dips below zero are tiny next to their range (a few mm of a metre)."""

    title: str
    series: tuple[str, ...]
    unit: str = ""
    labels: tuple[str, ...] = ()
    log_y: bool = False
    colors: tuple[tuple[int, int, int], ...] = ()
    symlog: float = 0.0


class Comparison(NamedTuple):
    """One whole run at another value of ``compare_param``: its trail for the scene and, when
    the lesson names a ``compare_signal``, that signal over time for a plot (Figures 8, 13)."""

    value: float
    trail: np.ndarray  # (N, 3)
    t: np.ndarray
    signal: np.ndarray


@dataclass(frozen=True)
class XYPlot:
    """A plot whose x axis is not time (e.g. Figure 12's (ḋ, d) plane): x must be sorted;
    each series is y over x, NaN where it has no point."""

    title: str
    x_label: str
    y_label: str
    x: np.ndarray
    series: dict[str, np.ndarray]


class Live:
    """The last filter step, evaluated term by term for the equation panel.

    Lessons with many rows may ``defer_rows`` (and ``defer_extra``): the objects are then
    built only when a face actually reads them (a few times a second), not on every 1 ms
    step."""

    def __init__(self) -> None:
        self._rows: list[Row] = []
        self._factory: Callable[[], list[Row]] | None = None
        self.result: FilterResult | None = None
        self._extra: dict[str, float] = {}
        self._extra_factory: Callable[[], dict[str, float]] | None = None

    @property
    def extra(self) -> dict[str, float]:
        """Lesson-specific live terms (e.g. each term of the energy condition), by name."""
        if self._extra_factory is not None:
            self._extra, self._extra_factory = self._extra_factory(), None
        return self._extra

    @extra.setter
    def extra(self, values: dict[str, float]) -> None:
        self._extra, self._extra_factory = values, None

    def defer_extra(self, factory: Callable[[], dict[str, float]]) -> None:
        self._extra_factory = factory

    @property
    def rows(self) -> list[Row]:
        if self._factory is not None:
            self._rows, self._factory = self._factory(), None
        return self._rows

    @rows.setter
    def rows(self, rows: list[Row]) -> None:
        self._rows, self._factory = rows, None

    def defer_rows(self, factory: Callable[[], list[Row]]) -> None:
        self._factory = factory


class Lesson(ABC):
    """Base class; see the module docstring."""

    id: ClassVar[str]
    title: ClassVar[str]
    summary: ClassVar[str]
    text: ClassVar[str]  # Markdown with $$...$$ display math, written for this project
    PARAMS: ClassVar[tuple[Param, ...]]
    plots: ClassVar[tuple[Plot, ...]] = ()
    compare_param: ClassVar[str | None] = "gamma"
    compare_values: ClassVar[tuple[float, ...]] = ()
    compare_signal: ClassVar[str | None] = None  # a column to plot for every comparison run
    # "Find where it breaks": sweep compare_param over sweep_values, one curve of sweep_metric
    # per variant (parameter overrides); lesson 4 compares its kinematic and energy filters.
    sweep_values: ClassVar[tuple[float, ...]] = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
    sweep_metric: ClassVar[str] = "h_min"
    sweep_variants: ClassVar[dict[str, dict[str, Any]]] = {"current settings": {}}
    # What "below zero" means here (sweeps, summaries, guides and tests judge with it).
    tolerance: ClassVar[Tolerance | None] = None
    # The sentences the lesson states as facts, each checked against its runs (claims.py).
    claims: ClassVar[tuple[Claim, ...]] = ()
    # Lessons with a ``reason`` column write these codes on infeasible steps (diagnosis.py).
    reasons: ClassVar[dict[int, str]] = REASONS

    def __init__(self, **values: Any) -> None:
        self.params = ParamSet(self.PARAMS, values)
        self.reset()

    # -- parameters -------------------------------------------------------------------------
    @property
    def p(self) -> dict[str, Any]:
        return self.params.values

    def set(self, **changes: Any) -> bool:
        """Apply validated changes. Initial-state parameters restart the run (returns True);
        the others act on the running simulation at once. A change the lesson refuses
        (out of range, or a combination it cannot run) raises ParamError and loses nothing:
        the current run and its parameters stay as they were."""
        before = dict(self.params.values)
        self.params.update(changes)  # validates every value first; raises before changing
        if any(self.params.by_name[n].resets for n in changes):
            state = dict(self.__dict__)  # reset() rebinds attributes: a shallow copy restores
            try:
                self.reset()
            except Exception:
                self.__dict__.clear()
                self.__dict__.update(state)
                self.params.values = before
                raise
            return True
        try:
            self._apply_live(set(changes))
        except Exception:
            self.params.values = before
            self._apply_live(set(changes))
            raise
        return False

    def _apply_live(self, names: set[str]) -> None:
        """Rebuild what depends on live parameters; by default the whole controller."""
        self._configure()

    # -- running ----------------------------------------------------------------------------
    @classmethod
    def planned_duration(cls, values: Mapping[str, Any]) -> float:
        """Simulated seconds a run with these (validated) values lasts; lessons whose length
        depends on data (a recording) override it. Known before anything is built, so a server
        can refuse an oversized run before paying for it."""
        return float(values["duration"])

    @classmethod
    def planned_steps(cls, values: Mapping[str, Any]) -> int:
        return math.ceil(cls.planned_duration(values) / values["dt"] - 1e-9)

    def reset(self) -> None:
        """Back to t = 0 with the current parameters. On failure the lesson is left half
        built; ``set`` restores the previous state around it."""
        steps = self.planned_steps(self.p)
        if steps > MAX_STEPS:
            raise ParamError("duration", f"{steps} steps of dt={self.p['dt']:g} s exceed the "
                             f"limit of {MAX_STEPS}; shorten duration or enlarge dt")
        self.duration = steps * self.p["dt"]
        self.n_steps = steps
        self.k = 0
        self.t = 0.0
        self.live = Live()
        self.history = History(self.columns(), capacity=steps + 1)
        self._setup()
        self._configure()

    @property
    def done(self) -> bool:
        return self.k >= self.n_steps

    def step(self) -> bool:
        """Advance one dt; False when the run is over."""
        if self.done:
            return False
        self._step()
        self.k += 1
        self.t = self.k * self.p["dt"]
        return True

    def run(self) -> History:
        """Run headless to the end (from wherever the run is now)."""
        while self.step():
            pass
        return self.history

    def metadata(self) -> dict[str, Any]:
        """What a file of this run records first: the code's version, the lesson, every
        parameter."""
        from ..version import VERSION

        return {"cbf_lab_version": VERSION, "lesson": self.id, **self.p}

    def infeasible_count(self) -> int:
        return sum(1 for s in self.history.status if s in BAD)

    def filter_times(self) -> np.ndarray:
        return self.history["filter_us"] if "filter_us" in self.history.index else np.zeros(0)

    def metrics(self) -> dict[str, float]:
        """Summary numbers of the run so far; lessons add their own."""
        times = self.filter_times()
        out: dict[str, float] = {"steps": float(len(self.history)),
                                 "infeasible_steps": float(self.infeasible_count())}
        if len(times):
            out["filter_us_median"] = float(np.median(times))
            out["filter_us_p99"] = float(np.percentile(times, 99))
        return out

    def judged(self, metrics: dict[str, float]) -> dict[str, float]:
        """``metrics`` plus ``within_tolerance`` (1 or 0) from the lesson's stated tolerance;
        lessons call it last in their ``metrics``."""
        tol = self.tolerance
        if tol is not None and tol.metric in metrics:
            metrics["within_tolerance"] = 1.0 if tol.judge(metrics) else 0.0
        return metrics

    def live_note(self) -> str:
        """What this lesson's rows add to the plain form ḣ + α(h) ≥ 0 the live QP panel
        states (a robust margin, say); "" when nothing."""
        return ""

    def live_reason(self) -> str:
        """Why the last step was infeasible, in words ("" when it was feasible, or when the
        lesson records no ``reason`` column): faces show this, never the code."""
        h = self.history
        if not len(h) or "reason" not in h.index:
            return ""
        code = int(h["reason"][-1])
        return self.reasons.get(code, f"reason {code}") if code else ""

    def minima(self, **columns: str) -> dict[str, float]:
        """The smallest value of each column so far, by metric name: minima(h_min="h")."""
        if not len(self.history):
            return {}
        return {name: float(self.history[col].min()) for name, col in columns.items()}

    def comparison(self, values: Sequence[float] | None = None,
                   overrides: Mapping[str, Any] | None = None,
                   max_points: int = 2000) -> list[Comparison]:
        """Whole headless runs for several values of ``compare_param`` (Figures 3, 4, 8, 13),
        downsampled to ``max_points`` so they travel cheaply between processes."""
        if self.compare_param is None:
            return []
        out = []
        for v in values or self.compare_values:
            other = type(self)(**{**self.p, **(overrides or {}), self.compare_param: v})
            other.run()
            step = max(1, len(other.history) // max_points)
            trail = other.trail()[::step]
            t = other.history["t"][::step].copy()
            col = self.compare_signal
            signal = other.history[col][::step].copy() if col else np.zeros(0)
            out.append(Comparison(v, trail, t, signal))
        return out

    def live_compare(self) -> float | None:
        """The live run's value of ``compare_param`` (its comparison run draws under it)."""
        if self.compare_param is None or self.compare_param not in self.p:
            return None
        value = self.p[self.compare_param]
        return float(value) if isinstance(value, int | float) else None

    def xy_plots(self) -> list[XYPlot]:
        """Plots against something other than time, evaluated now; none by default."""
        return []

    def seek(self, t: float) -> None:
        """Move the run to time t (the replay timeline): forward by stepping, backward by
        restarting, since every run is deterministic."""
        t = min(max(t, 0.0), self.duration)
        if t < self.t - 1e-12:
            self.reset()
        while self.t < t - 1e-12 and self.step():
            pass

    # -- for subclasses -----------------------------------------------------------------------
    @abstractmethod
    def columns(self) -> tuple[str, ...]:
        """Numeric CSV columns, ``t`` first; ``status`` is appended by History."""

    @abstractmethod
    def _setup(self) -> None:
        """Initial state from the parameters."""

    def _configure(self) -> None:  # noqa: B027 - optional hook, most lessons override it
        """Filter and controller from the live parameters (called after setup and on change)."""

    @abstractmethod
    def _step(self) -> None:
        """Filter at the current state, append its History row (time t), integrate one dt."""

    @abstractmethod
    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        """What to draw now; ``comparison`` are runs from ``comparison()`` to overlay."""

    @abstractmethod
    def trail(self) -> np.ndarray:
        """(N, 3) points of the run so far, for comparison trails."""
