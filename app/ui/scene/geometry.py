"""Pure-numpy geometry the renderer needs: segments, dashes, fans, limb poses.

Kept apart from the viser calls so it can be tested (and reasoned about) without a scene.
"""

from __future__ import annotations

import math

import numpy as np


def segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) polyline -> (N-1, 2, 3) line segments."""
    return np.stack([points[:-1], points[1:]], axis=1)


def dashes(points: np.ndarray, dash: float, gap: float, max_dashes: int = 4000,
           offset: float = 0.0) -> np.ndarray:
    """(M, 2, 3) dash segments along a polyline, dash/gap lengths in world units. Dashes are
    placed by arc length (vectorised), the pattern anchored at arc length ``-offset`` (so a
    line drawn in pieces keeps its phase: give each piece the arc length where it starts); a
    dash across a vertex is drawn straight, which is invisible at dash sizes. Very long
    lines get longer periods instead of more dashes."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros((0, 2, 3))
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    total = float(cum[-1])
    period = max(dash + gap, total / max_dashes, 1e-12)
    dash = period * dash / (dash + gap)
    first = math.floor(offset / period) * period - offset  # <= 0: a dash may start before
    starts = np.arange(first, total, period)
    ends = np.minimum(starts + dash, total)
    starts = np.maximum(starts, 0.0)
    keep = ends > starts
    starts, ends = starts[keep], ends[keep]

    def at(s: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(s, cum, points[:, i]) for i in range(3)])

    return np.stack([at(starts), at(ends)], axis=1)


def _same_point(a: list[float], b: list[float]) -> bool:
    """``np.allclose(a, b)`` for two points, in plain floats (a region is drawn every frame)."""
    return all(abs(x - y) <= 1e-8 + 1e-5 * abs(y) for x, y in zip(a, b, strict=True))


def fan(polygon: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a polygon star-shaped about its centroid (fan from it)."""
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(poly) > 1 and _same_point(poly[0].tolist(), poly[-1].tolist()):
        poly = poly[:-1]
    n = len(poly)
    center = poly.mean(axis=0)
    verts = np.vstack([np.append(center, z), np.column_stack([poly, np.full(n, z)])])
    i = np.arange(n)
    faces = np.column_stack([np.zeros(n, int), 1 + i, 1 + (i + 1) % n])
    return verts.astype(np.float32), faces.astype(np.uint32)


def z_to(direction: np.ndarray) -> tuple[float, float, float, float]:
    """The (w, x, y, z) rotation that turns +z onto ``direction`` (a cylinder's axis)."""
    d = np.asarray(direction, float)
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    d = d / n
    w = 1.0 + float(d[2])
    if w < 1e-9:  # pointing down: half a turn about x
        return (0.0, 1.0, 0.0, 0.0)
    q = np.array([w, -float(d[1]), float(d[0]), 0.0])
    q /= np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
