"""A lesson run as one self-contained HTML file that replays its scene offline.

viser can record what a server sends to its scene and write it, with its whole browser client
inlined, as one HTML page with a playback bar (``get_scene_serializer().as_html()``). Here a
private, loopback-only viser server with no clients stands in for a tab: the lesson runs
headless from t = 0, and every ``1/fps`` simulated seconds its ``Scene`` is drawn through the
same renderer the UI uses and a pause is recorded. A teacher can post the file; it opens in any
browser with no server and fetches nothing.

The UI's "Export replay" button and ``cbf-lab export`` both call ``replay_html``; runs are
deterministic, so re-running the lesson gives exactly the run the tab showed. The lesson's
plots, up to the last frame, are inlined beside the replay as static SVG (``export_plots.py``).
"""

from __future__ import annotations

import contextlib
import html
import io
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import viser

from lessons.core.lesson import Lesson
from lessons.core.scene import BLACK, Label, Scene
from lessons.version import VERSION

from .export_plots import plots_panel
from .jobs import LessonRef
from .runs import show_value
from .ui.scene.backdrop import Backdrop
from .ui.scene.camera import Canvas, camera_pose
from .ui.scene.renderer import SceneRenderer

MAX_FRAMES = 3000  # 100 s at 30 fps; a longer run is replayed at a lower frame rate


def _frame_times(duration: float, fps: float, upto: float | None) -> np.ndarray:
    end = duration if upto is None else min(max(upto, 0.0), duration)
    fps = min(fps, MAX_FRAMES / max(end, 1e-9))
    return np.linspace(0.0, end, max(2, math.floor(end * fps) + 1))


def _for_replay(lesson: Lesson, scene: Scene) -> Scene:
    """Nothing can be dragged in a replay: no drag handles, no "(drag)" captions; a title
    instead."""
    for el in scene.elements:
        el.drag = None
        el.label = el.label.replace(" (drag)", "")
    c = np.asarray(scene.center, float)
    offset = np.array([-0.5, 0.55, 0.0]) * scene.extent if scene.view == "2d" else np.array(
        [0.0, 0.0, 0.6 * scene.extent])
    # the time is the playback bar's: viser's replay client keeps a label's first text
    scene.elements.append(Label("replay_title", BLACK, position=c + offset,
                                text=f"{lesson.title} · replay (time on the bar below)"))
    return scene


def _aim(server: viser.ViserServer, scene: Scene, canvas: Canvas) -> None:
    pose = camera_pose(scene, canvas)
    cam = server.initial_camera
    cam.fov = pose["fov"]
    cam.near = pose["near"]
    cam.up = pose["up_direction"]
    cam.position = pose["position"]
    cam.look_at = pose["look_at"]


def replay_html(cls: type[Lesson], values: Mapping[str, Any], fps: float = 20.0,
                upto: float | None = None, canvas: Canvas | None = None) -> str:
    """The run of ``cls(**values)`` from 0 to ``upto`` (default: the end) as an HTML replay."""
    lesson = cls(**values)
    canvas = canvas or Canvas(1280, 800)
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner is no part of a file
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        renderer = SceneRenderer(server)  # type: ignore[arg-type]  # a server has .scene too
        backdrop = Backdrop(server.scene)
        first = lesson.scene()
        _aim(server, first, canvas)
        recorder = server.get_scene_serializer()
        times = _frame_times(lesson.duration, fps, upto)
        previous = 0.0
        for t in times:
            lesson.seek(float(t))
            scene = _for_replay(lesson, lesson.scene())
            renderer.update(scene)
            backdrop.update(scene, canvas, renderer.floor_z)
            recorder.insert_sleep(float(t) - previous)
            previous = float(t)
        page = recorder.as_html()
        # the plots show what the frames showed: the run up to the last frame
        page = page.replace("</body>", plots_panel(lesson) + "</body>", 1)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    title = html.escape(f"CBF Lab · {cls.title}")
    made = html.escape(f"made by CBF Lab {VERSION}: cbf-lab export {cls.id} "
                       + " ".join(f"--set {k}={show_value(v)}" for k, v in lesson.p.items()))
    return page.replace("<title>Viser</title>",
                        f"<title>{title}</title>\n<meta name=\"generator\" content=\"{made}\">",
                        1)


def replay_file(ref: LessonRef, values: Mapping[str, Any], fps: float = 20.0
                ) -> tuple[str, bytes]:
    """(file name, content) of a whole run's replay: a job for a worker process (the UI's
    "Export replay" button), which names its lesson by reference."""
    cls = ref.load()
    return f"{cls.id}-replay.html", replay_html(cls, values, fps=fps).encode()
