"""Pure-numpy geometry the renderer needs: downsampled polylines, segments, dashes, fans.

Kept apart from the viser calls so it can be tested (and reasoned about) without a scene.
"""

from __future__ import annotations

import numpy as np

from ..numeric import downsample_indices

MAX_POLYLINE_POINTS = 2000


def downsample(points: np.ndarray, limit: int = MAX_POLYLINE_POINTS) -> np.ndarray:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return points[downsample_indices(len(points), limit)]


def segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) polyline -> (N-1, 2, 3) line segments."""
    return np.stack([points[:-1], points[1:]], axis=1)


def dashes(points: np.ndarray, dash: float, gap: float, max_dashes: int = 4000) -> np.ndarray:
    """(M, 2, 3) dash segments along a polyline, dash/gap lengths in world units. Dashes are
    placed by arc length (vectorised); a dash across a vertex is drawn straight, which is
    invisible at dash sizes. Very long lines get longer periods instead of more dashes."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros((0, 2, 3))
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    total = float(cum[-1])
    period = max(dash + gap, total / max_dashes, 1e-12)
    dash = period * dash / (dash + gap)
    starts = np.arange(0.0, total, period)
    ends = np.minimum(starts + dash, total)

    def at(s: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(s, cum, points[:, i]) for i in range(3)])

    return np.stack([at(starts), at(ends)], axis=1)


def fan(polygon: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a polygon star-shaped about its centroid (fan from it)."""
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(poly) > 1 and np.allclose(poly[0], poly[-1]):
        poly = poly[:-1]
    n = len(poly)
    center = poly.mean(axis=0)
    verts = np.vstack([np.append(center, z), np.column_stack([poly, np.full(n, z)])])
    i = np.arange(n)
    faces = np.column_stack([np.zeros(n, int), 1 + i, 1 + (i + 1) % n])
    return verts.astype(np.float32), faces.astype(np.uint32)
