"""The collaborators of a UI session, each on its own: playback, notifier, scene view, the
tab's jobs, the widget cadence, the robot posers, and the one viser workaround (``page.py``).
"""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from app.ui.jobs.tab_jobs import TabJobs
from app.ui.notifier import Notifier
from app.ui.playback import FrameLoop, Playback
from app.ui.scene.renderer import ROOT
from app.ui.scene.robot import GraphPoser, JointPoser, RobotView
from app.ui.scene.view import SceneView
from app.ui.server import build_server, stop_server
from app.ui.widgets.cadence import (
    PLOT_BYTES_PER_S,
    PLOT_MAX_PERIOD,
    PLOT_PERIOD,
    TEXT_PERIOD,
    Cadence,
)
from lessons.core.scene import Robot
from lessons.disk_2d import Disk2D
from lessons.phase_plane import PhasePlane
from lessons.robots.puma560 import URDF_PATH as PUMA_URDF
from tests.test_ui import FakeClient


@pytest.fixture(scope="module")
def server():
    srv = build_server(port=0)
    yield srv
    stop_server(srv)


def test_viser_is_the_pinned_version_the_workarounds_were_written_for():
    assert viser.__version__ == "1.1.1"


# -- playback ------------------------------------------------------------------------------------
def test_playback_steps_speed_times_frame_and_carries_fractions():
    pb = Playback(Disk2D())
    dt = pb.lesson.p["dt"]
    pb.set_speed(0.25)
    moved = [pb.advance(dt) for _ in range(4)]  # a quarter step each: the carry adds up
    assert moved == [False, False, False, True]
    assert pb.lesson.k == 1 and pb.playing and not pb.lagging
    pb.set_speed(100.0)
    assert pb.speed == 4.0


def test_playback_transport_and_end_of_run():
    pb = Playback(Disk2D(duration=0.02))
    pb.toggle()
    assert not pb.playing and not pb.advance(0.1)
    assert pb.step(0.005) == 5 and pb.lesson.k == 5
    pb.toggle()
    while pb.advance(1.0 / 30):
        pass
    assert pb.lesson.done and not pb.playing
    pb.toggle()  # a finished run starts again
    assert pb.playing and pb.lesson.k == 0
    pb.pause()
    pb.rewind()
    assert not pb.playing  # a paused run stays paused


def test_playback_seeks_in_slices_and_halt_drops_the_seek():
    pb = Playback(Disk2D())
    pb.seek(0.5)
    assert pb.seeking == 0.5
    while pb.seeking is not None:
        assert pb.advance(1.0 / 30)
    assert pb.lesson.t == pytest.approx(0.5, abs=pb.lesson.p["dt"])
    pb.seek(0.1)
    pb.halt()
    assert pb.seeking is None and not pb.playing


def test_playback_load_plays_the_new_lesson_and_keeps_the_speed():
    pb = Playback(Disk2D())
    pb.set_speed(2.0)
    pb.pause()
    pb.seek(1.0)
    pb.load(PhasePlane())
    assert pb.lesson.id == "phase-plane" and pb.playing and pb.speed == 2.0
    assert pb.seeking is None


def test_frame_loop_ticks_on_its_own_thread_until_stopped():
    ticked = threading.Event()
    loop = FrameLoop(lambda frame_s: ticked.set(), name="cbf-test-loop")
    loop.stop()  # stopping a loop that never started is fine
    loop = FrameLoop(lambda frame_s: ticked.set(), name="cbf-test-loop")
    loop.start()
    assert ticked.wait(5.0) and loop.alive
    loop.stop()
    assert not loop.alive


def test_an_idle_frame_loop_rests_until_woken():
    ticks: list[float] = []
    idle = threading.Event()
    loop = FrameLoop(lambda frame_s: ticks.append(time.monotonic()), name="cbf-test-idle",
                     idle=idle.is_set)
    loop.start()
    try:
        time.sleep(0.5)
        busy = len(ticks)  # ~30 a second while something moves
        idle.set()
        time.sleep(0.3)
        start = len(ticks)
        time.sleep(1.0)
        rested = len(ticks) - start  # ~4 a second at rest
        loop.wake()
        time.sleep(0.1)
        woken = len(ticks) - start - rested
    finally:
        loop.stop()
    assert busy >= 8 and rested <= 6 and woken >= 1


# -- notifier ------------------------------------------------------------------------------------
class NotedClient:
    def __init__(self) -> None:
        self.notes: list[tuple[str, str, str]] = []
        self.gui = None

    def add_notification(self, title: str, body: str, *, color: str, **_: object) -> None:
        self.notes.append((title, body, color))


def test_notifier_fails_once_and_pauses_until_cleared():
    stopped: list[bool] = []
    n = Notifier(NotedClient(), on_stop=lambda: stopped.append(True))
    n.guard(lambda: 1 / 0)
    assert n.failed and stopped == [True]
    assert isinstance(n.errors[0], ZeroDivisionError)
    assert n.client.notes[-1][0] == "The simulation stopped" and n.client.notes[-1][2] == "red"
    n.report(RuntimeError("late"), "The sweep failed")  # background work: no pause
    assert stopped == [True] and len(n.errors) == 2
    n.clear()
    assert not n.failed
    n.notify("hello", "world")
    assert n.notifications[-1] == ("hello", "world")


def test_notifier_survives_a_client_without_notifications():
    n = Notifier(SimpleNamespace(gui=None), on_stop=lambda: None)
    n.notify("t", "b")
    assert n.notifications == [("t", "b")]


# -- widget cadence ------------------------------------------------------------------------------
def test_cadence_sends_plots_on_a_byte_budget_and_text_at_its_rate():
    c = Cadence()
    assert c.plots_due(10.0) and c.text_due(10.0) and c.clock_due(10.0)
    c.plots_sent(10.0, 1000)  # a small push: due again after the shortest period
    assert not c.plots_due(10.0 + PLOT_PERIOD / 2) and not c.text_due(10.0 + TEXT_PERIOD / 2)
    assert c.plots_due(10.0 + PLOT_PERIOD) and c.text_due(10.0 + TEXT_PERIOD)
    c.plots_sent(20.0, PLOT_BYTES_PER_S)  # a big push waits as long as the budget says
    assert not c.plots_due(20.9) and c.plots_due(21.0)
    c.plots_sent(30.0, 100 * PLOT_BYTES_PER_S)  # but never longer than the longest period
    assert c.plots_due(30.0 + PLOT_MAX_PERIOD)
    assert c.plots_due(30.1, force=True)
    c.redrawn(10.0 + TEXT_PERIOD)
    assert c.text_due(10.0 + TEXT_PERIOD + 0.05)


# -- scene view ----------------------------------------------------------------------------------
def test_scene_view_draws_only_when_stale(server):
    view = SceneView(FakeClient(server), on_drag=lambda *a: None, limits_for=lambda s: (
        (-5.0, 5.0), (-5.0, 5.0), (-5.0, 5.0)))
    lesson = Disk2D()
    try:
        view.open(lesson.scene())
        scene = view.draw(lesson.scene, throttle=False)
        assert scene is not None and f"{ROOT}/obstacle" in view.renderer.names
        assert view.backdrop.handles
        assert view.draw(lesson.scene, throttle=False) is None  # nothing changed
        view.invalidate()
        assert view.draw(lesson.scene, throttle=False) is not None
        assert view.draw(lesson.scene, throttle=False, force=True) is not None
        assert isinstance(view.legend, list)
    finally:
        view.renderer.clear()
        view.backdrop.clear()


# -- the tab's jobs ------------------------------------------------------------------------------
def test_tab_jobs_deliver_the_comparison_and_drop_it_when_switched_off():
    lock = threading.RLock()
    results: list[bool] = []
    errors: list[str] = []
    jobs = TabJobs(lock, on_result=lambda: results.append(True),
                   on_error=lambda exc, what: errors.append(what), processes=False)
    try:
        lesson = Disk2D(duration=0.05)
        jobs.request_comparison(lesson)
        deadline = time.monotonic() + 20.0
        while jobs.comparison is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert jobs.comparison is not None and len(jobs.comparison) == len(Disk2D.compare_values)
        assert results == [True] and not errors
        jobs.set_compare(False, lesson)
        assert jobs.shown is None and jobs.comparison is None
        assert not jobs.start_sweep(lesson, None)  # disk-2d has no sweep panel
    finally:
        jobs.close()


# -- robots --------------------------------------------------------------------------------------
def test_graph_poser_and_joint_poser_put_the_frames_in_the_same_place(server):
    views = [RobotView(server.scene, f"/poser_test_{i}", Robot(f"r{i}", urdf=PUMA_URDF,
                                                                 q=np.zeros(6)))
             for i in range(2)]
    try:
        joint, graph = views
        assert isinstance(joint.poser, JointPoser)
        graph.poser = GraphPoser(graph.urdf, graph.frames)
        q = np.array([0.3, -0.7, 1.1, 0.4, -0.2, 0.9])
        joint.poser.pose(q)
        assert graph.poser.pose(q) == len(graph.frames)
        for a, b in zip(joint.frames, graph.frames, strict=True):
            w, v = np.asarray(a.wxyz), np.asarray(b.wxyz)
            assert min(abs(w - v).max(), abs(w + v).max()) < 1e-9
            assert np.allclose(a.position, b.position)
    finally:
        for v in views:
            v.remove()


def test_a_dragged_position_is_kept_to_a_tenth_of_a_millimetre():
    """Values written by a drag go into the page's link: 1.2346, not 1.2345678901234567."""
    from app.ui.scene.drag import drag_changes
    from lessons.disk_2d import Disk2D

    params = {p.name: p for p in Disk2D.PARAMS}
    out = drag_changes("obstacle", np.array([1.2345678901234567, -0.98765432109, 0.0]), params)
    assert out == {"obstacle": (1.2346, -0.9877)}
