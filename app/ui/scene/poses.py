"""Pose writes to viser scene nodes without viser's own comparison.

viser's ``position`` and ``wxyz`` setters compare the new value with ``np.allclose`` before
they queue it, ~10 µs per assignment: a tenth of a playing tab's server CPU in lesson 2 (a
moving marker, its arrows) and most of posing a robot's joints. Every caller here already sends
a pose only when it changed (the renderer compares exactly, the robot poser by joint angle),
so the message is queued directly: the same value stored on the handle, the same message.
A handle without the internals this relies on (viser 1.1.1's ``_impl`` and
``api._queue_scene_message``) goes through the setter.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from viser import _messages

_MESSAGES = {"position": (_messages.SetPositionMessage, 3),
             "wxyz": (_messages.SetOrientationMessage, 4)}


def set_pose(handle: Any, key: str, value: Any) -> None:
    """``handle.<key> = value`` for ``key`` "position" or "wxyz", queued without the
    comparison; any other key, or a value of the wrong length, takes the ordinary setter
    (which validates it)."""
    impl = getattr(handle, "_impl", None)
    found = _MESSAGES.get(key)
    queue = getattr(getattr(impl, "api", None), "_queue_scene_message", None)
    if found is None or queue is None:
        setattr(handle, key, value)
        return
    kind, length = found
    vals = value.tolist() if isinstance(value, np.ndarray) else list(value)
    if len(vals) != length or (isinstance(value, np.ndarray) and value.ndim != 1):
        setattr(handle, key, value)  # viser raises its own error for this value
        return
    pose = tuple(map(float, vals))
    getattr(impl, key)[:] = pose
    queue(kind(impl.name, pose))
