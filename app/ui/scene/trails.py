"""Polylines drawn as chunks, so that a growing trail sends only what it gained.

A lesson's trail is the whole run so far, rebuilt every frame. Resending it whole (up to 2000
points as float32 segments, ~48 kB) thirty times a second was most of a tab's traffic. Here a
polyline is thinned by arc length (one point per ``TOLERANCE × extent`` of path travelled, so
the drawn line is within half that of the true one) and split into

- *finished chunks*, each its own viser node, sent once. ``CHUNK`` thinned points make a
  chunk; ``FANOUT`` chunks of one size merge into one of the next size (a few nodes however
  long the run, each point resent only a few times);
- the live *tail*: the points since the last finished chunk, plus the newest raw point so the
  line reaches the moving marker. Only the tail is updated per frame.

A polyline that is not the previous one grown (a restart, a recomputed run, a new comparison)
is recognised by its first point and each chunk's last point, and drawn afresh. Dashed lines
keep their dash phase across chunks (the pattern is anchored at arc length 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from lessons.core.scene import Polyline

from . import geometry as geo

# Thinned points per smallest finished chunk. Every new node costs the server far more than a
# longer tail (viser builds each handle's type hints afresh; at 48 points, finishing chunks
# was a tenth of a playing tab's server CPU), so chunks are finished rarely: the tail, a few
# kB, is resent only every ``renderer.TRAIL_PERIOD`` while a run plays.
CHUNK = 128
FANOUT = 8  # chunks of one size that merge into one of the next size
TOLERANCE = 0.003  # of the scene extent: path length per kept point
_HIDDEN = np.zeros((1, 2, 3), np.float32)


@dataclass(frozen=True)
class Style:
    """What every node of one polyline shares; a change redraws it from scratch."""

    color: tuple[int, int, int]
    width: float
    dashed: bool
    z: float  # painter's-order lift of a flat view
    step: float  # path length per kept point
    dash: float
    gap: float


@dataclass
class _Chunk:
    handle: viser.LineSegmentsHandle
    kept: np.ndarray  # raw indices, the first shared with the chunk before
    arc0: float  # arc length (of the thinned line) at the first point
    end: np.ndarray  # the raw point at kept[-1], to recognise the same line next frame


class Trail:
    """One polyline element under ``path``: finished chunks and a live tail."""

    def __init__(self, api: viser.SceneApi, path: str) -> None:
        self.api = api
        self.path = path
        self.levels: list[list[_Chunk]] = []
        self.tail: viser.LineSegmentsHandle | None = None
        self.style: Style | None = None
        self._serial = 0
        self._restart()

    def _restart(self) -> None:
        for level in self.levels:
            for chunk in level:
                chunk.handle.remove()
        self.levels = []
        self._first: np.ndarray | None = None
        self._kept: list[int] = []  # the tail's thinned raw indices
        self._scanned = 0  # raw points looked at
        self._s = 0.0  # raw arc length at the last scanned point
        self._last: np.ndarray | None = None  # the last scanned raw point
        self._arc0 = 0.0  # thinned arc length at the tail's first point

    @property
    def chunks(self) -> list[_Chunk]:
        return [c for level in self.levels for c in level]

    def update(self, el: Polyline, style: Style) -> None:
        pts = np.asarray(el.points, float).reshape(-1, 3)
        if style != self.style:
            self._restart()
            if self.tail is not None:
                self.tail.remove()
                self.tail = None
            self.style = style
        elif self._unchanged(pts):
            return  # a line at rest (bounds, a comparison run): nothing to send or rebuild
        elif not self._continues(pts):
            self._restart()
        self._scan(pts)
        while len(self._kept) > CHUNK:
            self._finish(pts)
        tail = self._kept + ([len(pts) - 1] if self._kept and self._kept[-1] != len(pts) - 1
                             else [])
        segs, _ = self._segments(pts[tail], self._arc0)
        if self.tail is None:
            self.tail = self.api.add_line_segments(
                self.path, segs if len(segs) else _HIDDEN, colors=style.color,
                thickness=style.width, thickness_units="screen", visible=len(segs) > 0)
        else:
            if len(segs):
                self.tail.points = segs
            if self.tail.visible != (len(segs) > 0):  # viser resends a visibility each time
                self.tail.visible = len(segs) > 0

    def remove(self) -> None:
        self._restart()
        if self.tail is not None:
            self.tail.remove()
            self.tail = None

    # -- internals ----------------------------------------------------------------------------
    def _unchanged(self, pts: np.ndarray) -> bool:
        """Whether ``pts`` is the line drawn last time (same length, same ends, same chunks)."""
        return (self.tail is not None and self._last is not None and len(pts) == self._scanned
                and np.array_equal(pts[-1], self._last) and self._continues(pts))

    def _continues(self, pts: np.ndarray) -> bool:
        """Whether ``pts`` is the line drawn so far, grown."""
        if self._first is None:
            return True
        if len(pts) < self._scanned or not np.array_equal(pts[0], self._first):
            return False
        return all(np.array_equal(pts[c.kept[-1]], c.end) for c in self.chunks)

    def _scan(self, pts: np.ndarray) -> None:
        """Thin the raw points not looked at yet: keep one wherever the path length crosses
        another multiple of the step."""
        n = len(pts)
        if n == 0 or n == self._scanned:
            return
        assert self.style is not None
        step = self.style.step
        if self._scanned == 0:
            self._first = pts[0].copy()
            self._kept = [0]
            self._scanned, self._s = 1, 0.0
            self._last = pts[0].copy()
        start = self._scanned
        if start >= n:
            return
        seg = np.linalg.norm(np.diff(pts[start - 1:], axis=0), axis=1)
        s = self._s + np.cumsum(seg)
        bins = np.floor(np.concatenate([[self._s], s]) / step)
        self._kept.extend((start + np.flatnonzero(np.diff(bins) > 0)).tolist())
        self._scanned, self._s = n, float(s[-1])
        self._last = pts[-1].copy()

    def _finish(self, pts: np.ndarray) -> None:
        """The first CHUNK thinned points of the tail become a finished chunk."""
        kept = np.asarray(self._kept[: CHUNK + 1])
        self._kept = self._kept[CHUNK:]
        arc = self._add(0, kept, self._arc0, pts)
        self._arc0 = arc
        level = 0
        while len(self.levels[level]) >= FANOUT:  # merge a full level into one chunk above
            group = self.levels[level]
            merged = np.concatenate([group[0].kept, *(c.kept[1:] for c in group[1:])])
            for c in group:
                c.handle.remove()
            self.levels[level] = []
            self._add(level + 1, merged, group[0].arc0, pts)
            level += 1

    def _add(self, level: int, kept: np.ndarray, arc0: float, pts: np.ndarray) -> float:
        assert self.style is not None
        segs, arc = self._segments(pts[kept], arc0)
        self._serial += 1
        handle = self.api.add_line_segments(
            f"{self.path}__c{self._serial}", segs if len(segs) else _HIDDEN,
            colors=self.style.color, thickness=self.style.width, thickness_units="screen",
            visible=len(segs) > 0)
        while len(self.levels) <= level:
            self.levels.append([])
        self.levels[level].append(_Chunk(handle, kept, arc0, pts[kept[-1]].copy()))
        return arc

    def _segments(self, points: np.ndarray, arc0: float) -> tuple[np.ndarray, float]:
        """Segments of a run of thinned points starting at arc length ``arc0``, lifted; and
        the arc length at its end."""
        assert self.style is not None
        st = self.style
        if len(points) < 2:
            return np.zeros((0, 2, 3), np.float32), arc0
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        if st.dashed:
            segs = geo.dashes(points, st.dash, st.gap, offset=arc0)
        else:
            segs = geo.segments(points)
        lift = np.array([0.0, 0.0, st.z])
        return (segs + lift).astype(np.float32), arc0 + length


def trail_style(el: Polyline, flat: bool, extent: float, z: float) -> Style:
    """The style of a polyline in a view of this extent (``z``: its painter's-order lift)."""
    return Style(tuple(int(c) for c in el.color), float(el.width), bool(el.dashed), z,  # type: ignore[arg-type]
                 TOLERANCE * extent, 0.012 * extent, 0.009 * extent)
