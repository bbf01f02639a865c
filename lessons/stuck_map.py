"""Lesson 7's map of stuck starts: a grid of headless runs from different starts, each judged
reached, stuck (at rest short of the target) or still moving at the end.

One map is a few dozen runs of the lesson as it is set (cheap: the lesson's default period is
10 ms and a run stops once it has arrived), cached by those settings, so drawing it again or
reading its metrics costs nothing.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .core.scene import Points

REACH = 0.05  # m: a run that ends this close to the target has reached it
STILL = 1e-3  # m/s: a run that ends slower than this, short of the target, is stuck
REST = 1.0  # s: a map run at rest this long short of the target is stuck (ends early)
AREA = ((-1.0, 5.0), (-2.5, 2.5))  # the map's rectangle in x and y [m]
STUCK, REACHED, MOVING = 2, 1, 0
COLORS = {STUCK: (200, 40, 120), REACHED: (90, 190, 110), MOVING: (170, 170, 170)}
_CACHE: OrderedDict[tuple, StuckMap] = OrderedDict()
_CACHE_SIZE = 16


def final_state(history, target: np.ndarray) -> dict[str, float]:
    """final_error (m), reached and stuck (0/1) of a run, from its last row."""
    last = history.last()
    error = math.dist((last["x"], last["y"]), target)
    speed = math.hypot(last["vx"], last["vy"])
    return {"final_error": error, "reached": float(error <= REACH),
            "stuck": float(error > REACH and speed < STILL)}


def grid(n: int) -> np.ndarray:
    """n × n starts at the cell centres of ``AREA``."""
    (x0, x1), (y0, y1) = AREA
    xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    return np.array([(x, y) for y in ys for x in xs])


@dataclass(frozen=True)
class StuckMap:
    key: tuple
    starts: np.ndarray  # (N, 2), starts outside every obstacle
    outcome: np.ndarray  # (N,) STUCK, REACHED or MOVING

    @staticmethod
    def key_of(values: Mapping[str, Any]) -> tuple:
        return tuple((k, tuple(v) if isinstance(v, (list, tuple)) else v)
                     for k, v in sorted(values.items()) if k != "x0")

    def metrics(self) -> dict[str, float]:
        n = max(len(self.outcome), 1)
        return {"map_starts": float(len(self.outcome)),
                "stuck_fraction": float((self.outcome == STUCK).sum()) / n,
                "reached_fraction": float((self.outcome == REACHED).sum()) / n}

    def points(self) -> Points:
        colors = np.array([COLORS[int(o)] for o in self.outcome], np.uint8).reshape(-1, 3)
        pts = np.column_stack([self.starts, np.full(len(self.starts), -0.01)])
        return Points("stuck_map", COLORS[STUCK], points=pts.reshape(-1, 3), size=0.07,
                      colors=colors, label="starts: stuck (magenta), reached (green)")


def outcome_of(lesson) -> int:
    """Run ``lesson`` to its end (or until it has arrived and slowed down) and judge it."""
    target, still_since = lesson.target, None
    while lesson.step():
        last = lesson.history.last()
        error = math.dist((last["x"], last["y"]), target)
        speed = math.hypot(last["vx"], last["vy"])
        if error < 0.5 * REACH and speed < 0.1:
            return REACHED  # arrived and settling: the P law takes it in from here
        if speed >= STILL or error <= REACH:
            still_since = None
        elif still_since is None:
            still_since = lesson.t
        elif lesson.t - still_since >= REST:
            return STUCK  # at rest short of the target for REST seconds
    state = final_state(lesson.history, target)
    return STUCK if state["stuck"] else REACHED if state["reached"] else MOVING


def stuck_map(cls, values: Mapping[str, Any]) -> StuckMap:
    """The map for these settings (computed once; the ``map_grid`` starts per side)."""
    key = StuckMap.key_of(values)
    found = _CACHE.get(key)
    if found is not None:
        _CACHE.move_to_end(key)
        return found
    n = int(values["map_grid"])
    starts, outcome = [], []
    for start in grid(n):
        run = cls(**{**values, "x0": tuple(start), "map_grid": 0})
        if np.any(np.linalg.norm(start - run.centers, axis=1) <= run.radii):
            continue  # inside an obstacle: no safe start
        starts.append(start)
        outcome.append(outcome_of(run))
    found = StuckMap(key, np.array(starts).reshape(-1, 2), np.array(outcome, int))
    _CACHE[key] = found
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return found
