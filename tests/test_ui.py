"""The web UI without a browser: sessions driven through their real viser GUI handles.

A ``FakeClient`` lends a session the server-wide ``gui`` and ``scene`` of a real (port 0)
viser server, so every control, plot and scene node is a genuine viser handle; setting
``handle.value`` runs its callbacks exactly as a browser edit would (with ``client=None``).
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from viser import UploadedFile
from viser.transforms import SO3

import lessons
from app.ui.jobs.comparison_runs import ComparisonWorker
from app.ui.scene import geometry as geo
from app.ui.scene.renderer import ROOT, SceneRenderer
from app.ui.scene.trails import CHUNK
from app.ui.server import SessionRegistry, build_server, sessions_of, stop_server
from app.ui.session import Session
from app.ui.tally import StatusTally
from app.ui.widgets.charts import css
from app.ui.widgets.comparison_plot import trail_colors
from app.ui.widgets.controls import LogControl, log_ladder
from app.ui.widgets.live_plots import plot_arrays
from app.ui.widgets.mathml import latex_to_mathml, markdown_with_math, split_display
from app.ui.widgets.readouts import critical_rows, equation_html, extra_html, num, status_html
from lessons import recordings
from lessons.core.barriers import Row
from lessons.core.lesson import Comparison, Plot
from lessons.core.records import History
from lessons.core.scene import (
    TRAIL_PALETTE,
    Arrow,
    Label,
    Point,
    Points,
    Polyline,
    Region,
    Robot,
    Scene,
    Sphere,
)
from lessons.disk_2d import Disk2D
from lessons.energy_cbf import MODE_COLORS, EnergyCBF
from lessons.robots.cobot import ur5_package_root, ur5_urdf_path
from lessons.robots.puma560 import URDF_PATH as PUMA_URDF
from tests.waiting import wait_until

FRAME = 1 / 30
ERD = Path(__file__).resolve().parents[1] / (
    ".venv/lib/python3.11/site-packages/cmeel.prefix/share")
UR5 = ERD / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


@pytest.fixture(scope="module")
def server():
    srv = build_server(port=0)
    yield srv
    stop_server(srv)


class FakeClient:
    """Just what a Session uses of a viser ClientHandle, on a real server's scene and GUI."""

    _ids = iter(range(10_000, 100_000))

    def __init__(self, srv) -> None:
        self.client_id = next(self._ids)
        self.gui = srv.gui
        self.scene = srv.scene
        self.atomic = srv.atomic
        self.camera = SimpleNamespace()
        self.notes: list[tuple[str, str]] = []
        self.downloads: list[tuple[str, bytes]] = []

    def add_notification(self, title: str, body: str, **_: object) -> None:
        self.notes.append((title, body))

    def send_file_download(self, filename: str, content: bytes, **_: object) -> None:
        self.downloads.append((filename, content))


@pytest.fixture
def make_session():
    """Sessions on their own viser servers, so two of them never share scene names."""
    made: list[tuple[Session, object]] = []

    def make(lesson_id: str = "phase-plane", **kw) -> Session:
        srv = build_server(port=0)
        kw.setdefault("start_after", 0.0)  # no page script here: play at once
        s = Session(FakeClient(srv), lesson_id, start_loop=kw.pop("start_loop", False), **kw)
        made.append((s, srv))
        return s

    yield make
    for s, srv in made:
        s.close()
        stop_server(srv)


def run_frames(session: Session, n: int) -> None:
    for _ in range(n):
        session.tick(FRAME)


# -- server ------------------------------------------------------------------------------------
def test_build_server_port_zero_gives_a_free_port_and_a_registry(server):
    assert server.get_port() > 0
    assert isinstance(sessions_of(server), SessionRegistry)


# -- parameters drive the running lesson --------------------------------------------------------
def test_gamma_acts_live_without_restarting(make_session):
    s = make_session("phase-plane")
    run_frames(s, 5)
    k = s.lesson.k
    assert k > 0
    s.panels.controls["gamma"].handle.value = 20.0
    assert s.lesson.p["gamma"] == 20.0
    assert s.lesson.k == k  # live parameter: the run continues
    run_frames(s, 3)
    assert s.lesson.k > k


def test_log_slider_sets_a_round_value_and_updates_the_box(make_session):
    s = make_session("disk-2d")
    control = s.panels.controls["gamma"]
    assert isinstance(control, LogControl)
    i = control.ladder.index(5.0)
    control.slider.value = i
    assert s.lesson.p["gamma"] == 5.0
    assert control.handle.value == 5.0


def test_initial_state_parameter_resets_the_run(make_session):
    s = make_session("phase-plane")
    run_frames(s, 5)
    assert s.lesson.k > 0
    s.panels.controls["p0"].handle.value = 0.5
    assert s.lesson.p["p0"] == 0.5
    assert s.lesson.k == 0


def test_refused_value_notifies_and_reverts_the_control(make_session):
    s = make_session("disk-2d")
    box = s.panels.controls["gamma"].handle
    box.value = 1e6  # above max = 200
    assert s.lesson.p["gamma"] == 1.0
    assert box.value == 1.0
    assert s.client.notes and "gamma" in s.client.notes[-1][0]


def _browser_edit(handle, value) -> None:
    """What viser does for a value typed in the browser: store it, run the callbacks with a
    client set (Python assignments run them with client=None)."""
    handle._impl.value = value
    for cb in handle._impl.update_cb:
        cb(SimpleNamespace(client=object(), client_id=1, target=handle))


def test_typed_numbers_wait_for_a_pause_instead_of_refusing_keystrokes(make_session):
    s = make_session("disk-2d")
    box = s.panels.controls["gamma"].handle
    _browser_edit(box, 0.0)  # "0" on the way to "0.5": below the minimum 0.01
    _browser_edit(box, 0.5)
    assert s.lesson.p["gamma"] == 1.0  # nothing applied while typing
    wait_until(lambda: s.lesson.p["gamma"] != 1.0, what="the typed value, after the pause")
    assert s.lesson.p["gamma"] == 0.5
    assert not s.client.notes


def test_malformed_vector_text_is_refused_after_the_pause(make_session):
    s = make_session("puma-wrist")
    control = next(c for c in s.panels.controls.values()
                   if c.param.kind == "vector" and c.param.size > 3)
    before = s.lesson.p[control.param.name]
    shown = ", ".join(f"{v:g}" for v in before)
    _browser_edit(control.handle, "1, 0")
    # the refusal is noted, then the box is put back (on the pause's timer thread)
    wait_until(lambda: s.client.notes and control.handle.value == shown,
               what="the refusal and the revert, after the pause")
    assert s.lesson.p[control.param.name] == before
    assert control.param.name in s.client.notes[-1][0]


def test_drag_writes_clamped_parameter_and_gizmo_follows_reset(make_session):
    s = make_session("disk-2d")
    drags = s.view.renderer.drags
    assert {"obstacle", "target", "start"} <= set(drags.controls)
    event = SimpleNamespace(target=SimpleNamespace(position=np.array([9.0, 1.5, 0.0])))
    drags._callback("obstacle", "obstacle")(event)
    assert s.lesson.p["obstacle"] == (5.0, 1.5)  # x clamped to the Param max
    s.panels.controls["x0"].handle.value = (0.5, -0.5)
    drags._last_event.clear()  # the user is not dragging "start"
    run_frames(s, 1)
    assert np.allclose(drags.controls["start"].position, [0.5, -0.5, 0.0])


def test_tuple_drag_sets_one_parameter_per_axis(make_session):
    s = make_session("phase-plane")
    s.view.renderer.drags.on_drag("start", ("p0", "v0"), np.array([0.25, -7.0, 0.0]))
    assert (s.lesson.p["p0"], s.lesson.p["v0"]) == (0.25, -5.0)
    assert s.lesson.k == 0


# -- transport ---------------------------------------------------------------------------------
def test_transport_play_pause_step_reset_and_end_of_run(make_session):
    s = make_session("phase-plane")
    s.play_pause()
    assert not s.playback.playing
    k = s.lesson.k
    run_frames(s, 3)
    assert s.lesson.k == k  # paused
    s.step_once()
    assert s.lesson.k == k + 10  # 10 ms of 1 ms steps
    s.reset()
    assert s.lesson.k == 0 and not s.playback.playing  # a paused run stays paused
    s.apply({"duration": 0.05})
    s.playback.playing = True
    run_frames(s, 30)
    assert s.lesson.done and not s.playback.playing
    assert s.shell.play.label == "Play again"
    s.play_pause()
    assert s.playback.playing and s.lesson.k == 0
    run_frames(s, 30)
    s.reset()  # a finished run starts again
    assert s.playback.playing and s.lesson.k == 0


def test_speed_scales_steps_per_frame(make_session, monkeypatch):
    # The wall-clock budget is tested below; here a loaded CI machine must not cut frames short.
    monkeypatch.setattr("app.ui.playback.STEP_BUDGET", 1e6)
    s = make_session("disk-2d")
    s.panels.compare.value = False  # no comparison thread competing for the GIL
    s.set_speed(4.0)
    run_frames(s, 6)
    fast = s.lesson.k
    s.reset()
    s.set_speed(0.25)
    run_frames(s, 6)
    assert fast == pytest.approx(16 * s.lesson.k, rel=0.15)


class SlowDisk(Disk2D):
    id = "slow-disk"
    title = "slow"

    def _step(self) -> None:
        time.sleep(0.002)
        super()._step()


def test_slow_lesson_degrades_instead_of_lagging(make_session):
    s = make_session("slow-disk", registry={"slow-disk": SlowDisk})
    s.tick(FRAME)  # wants a frame's worth of 2 ms steps at 1×: the budget stops it early
    wanted = round(FRAME / s.lesson.p["dt"])
    assert s.playback.lagging and 0 < s.lesson.k < wanted


# -- lesson switching --------------------------------------------------------------------------
def test_switching_lesson_rebuilds_gui_and_scene(make_session):
    s = make_session("phase-plane")
    old_controls = s.panels.controls
    s.shell.nav.value = lessons.REGISTRY["disk-2d"].title
    assert s.lesson.id == "disk-2d"
    assert set(s.panels.controls) == {p.name for p in Disk2D.PARAMS}
    assert old_controls["gamma"].handle._impl.removed
    assert f"{ROOT}/obstacle" in s.view.renderer.names
    assert f"{ROOT}/safe_set" not in s.view.renderer.names


# -- comparison trails -------------------------------------------------------------------------
def test_comparison_trails_arrive_and_are_drawn(make_session):
    s = make_session("phase-plane")
    # A cold worker pool on a loaded 2-core machine takes seconds: wait for what is checked.
    wait_until(lambda: s.jobs.comparison is not None, timeout=60, what="the comparison runs")
    assert len(s.jobs.comparison) == 3
    run_frames(s, 1)
    assert {f"{ROOT}/compare_{i}" for i in range(3)} <= s.view.renderer.names
    s.panels.compare.value = False
    run_frames(s, 1)
    assert f"{ROOT}/compare_0" not in s.view.renderer.names


def test_comparison_worker_delivers_only_the_newest_request():
    got: list[int] = []
    worker = ComparisonWorker(lambda gen, trails: got.append(gen), lambda exc: None)
    try:
        worker.request(Disk2D, {**Disk2D().p, "duration": 0.05})
        last = worker.request(Disk2D, {**Disk2D().p, "duration": 0.1})
        deadline = time.monotonic() + 3.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.02)
        assert got == [last]
    finally:
        worker.stop()


# -- isolation and cleanup ---------------------------------------------------------------------
class BrokenDisk(Disk2D):
    id = "broken"
    title = "broken"

    def _step(self) -> None:
        if self.k >= 5:
            raise RuntimeError("lesson bug")
        super()._step()


def test_a_failing_lesson_is_contained_in_its_session(make_session):
    bad = make_session("broken", registry={"broken": BrokenDisk}, start_loop=True)
    good = make_session("disk-2d", start_loop=True)
    wait_until(lambda: bad.notifier.errors and good.lesson.k > 5, what="both sessions' frames")
    time.sleep(0.3)  # more frames, for a second report of the same failure to show
    assert bad.notifier.errors and isinstance(bad.notifier.errors[0], RuntimeError)
    assert not bad.playback.playing and bad.alive
    assert bad.client.notes and "lesson bug" in bad.client.notes[0][1]
    stopped = [n for n in bad.client.notes if n[0] == "The simulation stopped"]
    assert len(stopped) == 1  # reported once, not every frame
    assert good.alive and good.lesson.k > 5 and not good.notifier.errors


def test_disconnect_stops_the_session_thread(server):
    reg = SessionRegistry()
    client = FakeClient(server)
    session = reg.connect(client)
    try:
        assert session is not None and session.alive
        reg.disconnect(client)
        assert not session.alive
        assert client.client_id not in reg.sessions
    finally:
        session.panels.remove()
        session.view.renderer.clear()


def test_disconnect_before_connect_finishes_closes_the_session(server):
    reg = SessionRegistry()
    client = FakeClient(server)
    reg.disconnect(client)  # viser's pool may run disconnect first
    assert reg.connect(client) is None
    assert not reg.sessions
    assert not any(t.name == f"cbf-session-{client.client_id}" and t.is_alive()
                   for t in threading.enumerate())


# -- rendering ---------------------------------------------------------------------------------
def _every_element(radius: float = 0.3, n_trail: int = 5000) -> list:
    trail = np.column_stack([np.linspace(0, 1, n_trail), np.sin(np.linspace(0, 6, n_trail)),
                             np.zeros(n_trail)])
    return [
        Point("p", position=np.zeros(3), drag="x0", label="start (drag)"),
        Sphere("disk", center=np.array([1.0, 1.0, 0.0]), radius=radius, drag="obstacle"),
        Polyline("trail", points=trail, width=3.0),
        Polyline("box", points=np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.0]]), dashed=True),
        Polyline("empty", points=np.zeros((0, 3))),
        Points("bad", points=np.array([[0.1, 0.2, 0.0]]),
               colors=np.array([[255, 0, 0]], np.uint8)),
        Points("none", points=np.zeros((0, 3))),
        Region("set", polygon=np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), opacity=0.3),
        Arrow("u", start=np.zeros(3), end=np.array([0.5, 0, 0])),
        Arrow("zero", start=np.zeros(3), end=np.zeros(3)),
        Label("l", position=np.ones(3), text="hello"),
    ]


def test_renderer_draws_every_element_type_and_updates_in_place(server):
    r = SceneRenderer(FakeClient(server), on_drag=lambda *a: None)
    try:
        for view in ("2d", "3d"):
            r.update(Scene(_every_element(), view=view, extent=2.0))
            names = {f"{ROOT}/{e.name}" for e in _every_element()}
            assert names <= r.names
            trail = r._trails[f"{ROOT}/trail"]
            assert trail.chunks and len(trail.tail.points) <= CHUNK + 1  # sent in chunks
            assert set(r.drags.controls) == {"p", "disk"}
        disk = r._nodes[f"{ROOT}/disk"].handle
        r.update(Scene(_every_element(radius=0.6), view="3d", extent=2.0))
        assert r._nodes[f"{ROOT}/disk"].handle is disk  # radius is a live scale
        assert disk.scale == 0.6
        r.update(Scene(_every_element()[:1], view="3d"))
        assert f"{ROOT}/disk" not in r.names and disk._impl.removed
        assert set(r.drags.controls) == {"p"}
    finally:
        r.clear()
    assert not r.names


@pytest.mark.skipif(not UR5.exists(), reason="example-robot-data UR5 not installed")
def test_renderer_draws_and_moves_a_urdf_robot(server):
    r = SceneRenderer(FakeClient(server))
    try:
        q = np.zeros(6)
        r.update(Scene([Robot("arm", urdf=UR5, q=q, package_root=ERD)], view="3d"))
        view = r._robots[f"{ROOT}/arm"]
        assert view.n_joints == 6
        before = [tuple(f.wxyz) for f in view.frames]
        r.update(Scene([Robot("arm", urdf=UR5, q=np.full(6, 0.5), package_root=ERD)]))
        after = [tuple(f.wxyz) for f in view.frames]
        assert before != after
    finally:
        r.clear()


# -- pure helpers ------------------------------------------------------------------------------
def test_markdown_with_math_converts_display_and_inline():
    out = markdown_with_math(r"Let $x_{obs}$ and $u^*$ be given: $$h = \frac{a}{b}$$ done.")
    assert out.count('display="inline"') == 2
    assert '<div class="cbf-math-display"><math' in out and 'display="block"' in out
    assert "$" not in out and "\\frac" not in out
    assert "&#42;" in out or "&#x0002A;" in out  # no bare * for Markdown to read as emphasis
    assert 'mathvariant="normal"' in out  # word subscripts upright


def test_wide_display_math_is_split_at_quads_with_the_text_leading():
    tex = (r"u^\ast = \arg\min_{u_m \le u \le u_M} (u - u_{des})^2 \quad \text{s.t.} \quad "
           r"\dot h_i = \frac{\partial h_i}{\partial x}\big(f(x) + g(x)u\big) \ge -\alpha(h_i)")
    lines = split_display(tex)
    assert len(lines) == 2 and lines[1].startswith(r"\text{s.t.}")
    assert split_display(r"h_3 = v_M - v, \qquad h_4 = v - v_m") == [
        r"h_3 = v_M - v, \qquad h_4 = v - v_m"]
    assert markdown_with_math(f"$${tex}$$").count('display="block"') == 2


def test_markdown_with_math_keeps_plain_text_and_survives_bad_latex():
    assert markdown_with_math("no math, costs \\$5") == "no math, costs \\$5"
    assert "<code" in latex_to_mathml(r"\frac{a}{")


@pytest.mark.parametrize("lesson_id", sorted(lessons.REGISTRY))
def test_every_lesson_text_converts_without_leftover_latex(lesson_id):
    out = markdown_with_math(lessons.REGISTRY[lesson_id].text)
    assert "<math" in out and "$" not in out and "<code" not in out
    assert "<mi>\\" not in out


def test_log_ladder_is_round_and_contains_the_ends_and_default():
    ladder = log_ladder(0.01, 200.0, 5.0)
    assert ladder[0] == 0.01 and ladder[-1] == 200.0 and 5.0 in ladder
    assert all(a < b for a, b in zip(ladder, ladder[1:], strict=False))


def _history(n: int, bad_at: set[int]) -> History:
    h = History(("t", "x"), capacity=n)
    for i in range(n):
        h.append((i * 0.001, float(i)), "infeasible" if i in bad_at else "shortcut")
    return h


def test_plot_arrays_downsample_and_mark_infeasible_steps():
    h = _history(10_000, {4321})
    tally = StatusTally()
    tally.update(h)
    (t, x, marker), layout = plot_arrays(h, Plot("x", ("x",)), tally.bad, 10.0)
    assert len(t) <= 1000 and t[-1] == pytest.approx(9.999)
    assert np.isfinite(marker).sum() == 1  # the single bad step survives downsampling
    assert layout.rug and not layout.ramp  # no series starts with NaN: no range series
    assert tally.bad_count == 1 and tally.first_bad_t == pytest.approx(4.321)


def test_tally_restarts_with_a_new_history():
    tally = StatusTally()
    tally.update(_history(10, {3}))
    tally.update(_history(4, set()))
    assert tally.bad_count == 0 and tally.n == 4
    assert "infeasible <b>0</b>" in status_html(tally)


def test_the_status_counts_every_step_even_when_the_charts_were_not_due(make_session):
    """The read-outs and the charts have their own clocks: at a run's end the text can be
    due while the charts are not, and the text is not sent again for the same run. The
    counts it shows must still be those of every step taken."""
    s = make_session("disk-2d")
    with s.lock:
        s.frames.draw(s.lesson, s.playback, s.panels, None, force=True)  # both sent now
        s.lesson.run()
        s.panels.show_text(s.lesson, s.view.legend)  # the text's turn, not the charts'
    counts = Counter(s.lesson.history.status)
    assert sum(counts.values()) == s.lesson.n_steps
    assert f"shortcut <b>{counts['shortcut']}</b>" in s.shell.status.content
    assert f"solved <b>{counts['solved']}</b>" in s.shell.status.content


def test_equation_html_shows_terms_and_active_rows():
    rows = [Row("h1", 0.5, 0.1, np.array([2.0]), 2.5), Row("h2", 1.0, 2.0, np.array([1.0]), 1.0)]
    # What the panel reads of a FilterResult: u, status, active, time_us.
    res = SimpleNamespace(u=np.array([-1.3]), status="solved", active=np.array([True, False]),
                          time_us=12.5)
    out = equation_html(rows, res, 11.0)
    assert "h1" in out and "h2" in out and "active" in out and "inactive" in out
    assert num(0.1 + 2.0 * -1.3) in out  # ḣ = lf_h + lg_h·u
    assert "12.5 µs" in out and "median 11.0" in out
    assert "cbf-viol" not in out


def test_many_rows_show_the_smallest_margins_first():
    rows = [Row(f"r{i}", 1.0, float(i), np.array([0.0]), 0.0) for i in range(10)]
    shown = critical_rows(rows, np.array([0.0]), 3)
    assert shown == [0, 1, 2]
    out = equation_html(rows[::-1], None, None, max_rows=3)
    assert "r0" in out and "r9" not in out and "of 10" in out


def test_dashes_and_fan_geometry():
    d = geo.dashes(np.array([[0, 0, 0], [1, 0, 0.0]]), 0.1, 0.1)
    assert len(d) == 5 and np.allclose(d[0], [[0, 0, 0], [0.1, 0, 0]])
    verts, faces = geo.fan(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), 0.0)
    assert len(verts) == 5 and len(faces) == 4


# -- comparison signal, XY plots, live terms -----------------------------------------------------
def test_comparison_signal_plot_has_one_series_per_value_in_trail_colors(make_session):
    s = make_session("disk-2d")
    run_frames(s, 10)
    wait_until(lambda: s.jobs.comparison is not None, timeout=20, what="the comparison runs")
    s.redraw()
    plot = s.panels.compare_plot.handle
    values = Disk2D.compare_values
    assert plot.visible and plot.title.startswith("h for several γ")
    labels = [ser["label"] for ser in plot.series]
    assert labels[1:1 + len(values)] == [f"γ = {v:g}" for v in values]
    assert labels[1 + len(values)].startswith("live (γ = 1")
    # t, the runs, live, zero line and the hidden range series
    assert len(plot.data) == len(plot.series) == len(values) + 4
    scene = s.lesson.scene(comparison=s.jobs.comparison)
    trails = {e.name: e.color for e in scene.elements if e.name.startswith("compare_")}
    for i in range(len(values)):
        assert plot.series[1 + i]["stroke"] == css(trails[f"compare_{i}"])
    t, *runs, live, zero, ramp = plot.data
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(Disk2D().p["duration"], rel=0.01)
    assert all(np.isfinite(r).all() for r in runs)
    assert 0 < np.isfinite(live).sum() < len(t)  # the live run is part-way through
    s.panels.compare.value = False
    s.redraw()
    assert not plot.visible


def test_trail_colors_follow_each_lessons_palette_offset():
    fake = [Comparison(v, np.zeros((2, 3)), np.array([0.0, 1.0]), np.zeros(2))
            for v in (1.0, 3.0, 10.0)]
    scene = lessons.REGISTRY["human-replay"]().scene(comparison=fake)
    assert trail_colors(scene) == [TRAIL_PALETTE[(i + 2) % len(TRAIL_PALETTE)]
                                   for i in range(3)]


def test_xy_plot_shows_the_safe_set_boundary_and_the_live_point(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    run_frames(s, 8)
    s.redraw()
    assert len(s.panels.xy.handles) == 1
    plot = s.panels.xy.handles[0]
    x, boundary, trail, now, ramp = plot.data
    assert np.all(np.diff(x) > 0)
    assert np.isfinite(boundary).all() and np.isfinite(now).sum() == 1
    style = {ser["label"]: ser for ser in plot.series[1:]}
    assert all(ser["auto"] is False for ser in plot.series[1:-1])  # ranged by the ramp only
    assert ramp.min() <= np.nanmin(now) and ramp.max() >= np.nanmax(boundary)
    assert not style["boundary h = 0"]["points"]["show"]  # a line
    assert style["now"]["points"]["show"] and style["now"]["width"] == 0  # a marker
    i = int(np.flatnonzero(np.isfinite(now))[0])
    assert now[i] == pytest.approx(s.lesson.history["d_min"][-1])
    assert plot.scales["x"]["time"] is False


def test_energy_terms_table_in_the_live_qp_panel(make_session):
    s = make_session("energy-cbf")
    s.panels.compare.value = False
    run_frames(s, 3)
    s.redraw()
    table = s.panels.extra.content
    for term in ("γ_e J_h q̇", "q̇ᵀK q̇", "Gᵀq̇", "−q̇ᵀK q̇_d", "−γ h_D", "h_D", "kinetic energy"):
        assert term in table
    assert "γ_e J_h q̇" not in s.panels.metrics.content  # terms and run metrics kept apart
    assert extra_html({}) == ""
    disk = make_session("disk-2d")
    disk.redraw()
    assert disk.panels.extra.content == ""


# -- find where it breaks ------------------------------------------------------------------------
def test_sweep_finds_where_the_kinematic_filter_breaks(make_session, monkeypatch):
    monkeypatch.setattr(EnergyCBF, "sweep_values", (2.0, 1000.0))
    s = make_session("energy-cbf", start_loop=True)
    s.panels.compare.value = False  # keep the pool for the sweep
    panel = s.panels.sweep
    assert s.start_sweep()
    assert panel.running and panel.button.disabled and panel.progress.visible
    assert not s.start_sweep()  # one at a time
    wait_until(lambda: not panel.running, timeout=60, what="the sweep")
    assert not s.notifier.errors
    curves = panel.result.curves
    assert set(curves) == set(EnergyCBF.sweep_variants)
    assert all(np.isfinite(c).all() for c in curves.values())
    assert curves["kinematic CBF"][-1] < 0 < curves["kinematic CBF"][0]  # breaks at large γ
    assert curves["energy CBF"][0] > 0
    x, *_curves, zero, ramp = panel.plot.data
    assert list(x) == [2.0, 1000.0] and panel.plot.visible
    assert panel.plot.scales["x"]["distr"] == 3  # log γ axis
    assert panel.progress.value == 100.0 and "violated from" in panel.status.content
    assert panel.result.verdicts["kinematic CBF"] == ["holds", "violated"]
    assert s.alive and s.lesson.k > 0  # the live run went on meanwhile
    # A lesson change drops a running sweep: nothing arrives in the new panels.
    assert s.start_sweep()
    s.open_lesson("disk-2d")
    time.sleep(1.5)
    assert s.panels.sweep.result is None and not s.panels.sweep.running and not s.notifier.errors


# -- timeline ------------------------------------------------------------------------------------
def _seek(s: Session, t: float) -> None:
    s.seek(t)
    for _ in range(2000):
        if not s.playback.seeker.active:
            return
        s.tick(FRAME)
    raise AssertionError("seek did not finish")


def _physics(row: dict[str, float]) -> dict[str, float]:
    """A History row without its wall-clock columns (QP timings differ between runs)."""
    return {k: v for k, v in row.items() if not k.startswith("filter_us")}


def test_seek_backward_then_forward_gives_the_same_state(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    _seek(s, 1.0)
    assert s.lesson.t == pytest.approx(1.0, abs=s.lesson.p["dt"])
    state = (_physics(s.lesson.history.last()), s.lesson.q_cmd.copy(), s.lesson.k)
    s.panels.timeline.slider.value = 0.4  # the user drags the slider back
    assert s.playback.seeker.active
    s.tick(FRAME)
    assert s.lesson.t <= 0.4 + 1e-9
    s.redraw()
    assert "seeking" in s.shell.time.content or not s.playback.seeker.active
    _seek(s, 0.4)
    assert s.lesson.t == pytest.approx(0.4, abs=s.lesson.p["dt"])
    _seek(s, 1.0)
    assert _physics(s.lesson.history.last()) == state[0]
    assert np.array_equal(s.lesson.q_cmd, state[1]) and s.lesson.k == state[2]
    s.panels.timeline._user_at = -1e9  # the user let go long ago
    s.redraw()
    assert s.panels.timeline.slider.value == pytest.approx(1.0, abs=0.05)


# -- files -----------------------------------------------------------------------------------------
RECORDING = recordings.shipped_path("box_carry.csv")


def test_malformed_upload_is_refused_and_the_run_keeps_its_recording(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    run_frames(s, 5)
    k = s.lesson.k
    button = s.panels.uploads["recording"]
    _browser_edit(button, UploadedFile("bad.csv", b"t,x,y\n0,0,0\n0.01,0,0\n"))
    assert s.lesson.p["recording"] == "box_carry.csv"
    title, message = s.notifier.notifications[-1]
    assert "bad.csv" in title and message.startswith("bad.csv, line 1: header lacks")
    assert "/" not in message  # the user's file name, nothing of the server's
    assert not s.notifier.failed and s.playback.playing
    run_frames(s, 3)
    assert s.lesson.k > k  # the old run goes on
    s.files.limit = 1000
    assert not s.upload("recording", "big.csv", b"x" * 2000)
    assert "limited" in s.notifier.notifications[-1][1]
    s.files.limit = 20 * 2**20
    assert s.upload("recording", "my walk.csv", RECORDING.read_bytes())
    ref = s.lesson.p["recording"]
    assert ref.startswith("upload-") and s.lesson.k == 0  # restarted with the new recording
    # shown by the user's file name; the storage reference stays on the server
    assert s.panels.controls["recording"].handle.value == "my walk.csv"
    assert s.panels.controls["recording"].handle.options[-1] == "my walk.csv"
    assert not any(o.startswith("upload-") for o in s.panels.controls["recording"].handle.options)
    s.close()


def test_downloads_are_the_cli_files_of_the_current_run(make_session):
    s = make_session("disk-2d")
    run_frames(s, 5)
    assert s.download("CSV")
    wait_until(lambda: s.client.downloads, 60, "the CSV written by a worker")
    name, data = s.client.downloads[-1]
    assert name == f"disk-2d-t{s.lesson.t:.3f}.csv"
    text = data.decode()
    assert "# lesson = disk-2d" in text and "# gamma = 1" in text
    header = [line for line in text.splitlines() if not line.startswith("#")][0]
    assert header.startswith("t,") and header.endswith(",status")
    group = next(h for h in _gui_handles(s) if getattr(h, "options", None) == ("CSV", "JSON"))
    _browser_edit(group, "JSON")
    wait_until(lambda: len(s.client.downloads) == 2, 60, "the JSON written by a worker")
    name, data = s.client.downloads[-1]
    assert name.endswith(".json")
    doc = json.loads(data)
    assert doc["meta"]["lesson"] == "disk-2d" and "h_min" in doc["meta"]["metrics"]
    assert len(doc["rows"]) == len(s.lesson.history)


def _gui_handles(s: Session) -> list:
    return [h for h in s.client.gui._gui_input_handle_from_uuid.values() if not h._impl.removed]


def test_api_link_shown_only_when_the_api_url_is_given(make_session):
    s = make_session("disk-2d", api_url="http://127.0.0.1:8123")
    assert "http://127.0.0.1:8123/docs" in s.shell.api_link.content
    assert make_session("disk-2d").shell.api_link is None
    srv = build_server(port=0, api_url="http://h:1")
    try:
        assert sessions_of(srv).api_url == "http://h:1"
    finally:
        stop_server(srv)


# -- robots ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["puma", "ur5"])
def test_joint_poser_matches_the_urdf_kinematics(server, which):
    if which == "puma":
        el = Robot("arm", urdf=PUMA_URDF, q=np.zeros(6))
    else:
        el = Robot("arm", urdf=ur5_urdf_path(), q=np.zeros(6), package_root=ur5_package_root())
    r = SceneRenderer(FakeClient(server))
    try:
        r.update(Scene([el]))
        view = r._robots[f"{ROOT}/arm"]
        assert view.poser is not None
        urdf = view.urdf
        for q in np.random.default_rng(1).uniform(-2, 2, (3, 6)):
            el.q = q
            r.update(Scene([el]))
            urdf.update_cfg(q)
            for joint, frame in zip(urdf.joint_map.values(), view.frames, strict=True):
                T = urdf.get_transform(joint.child, joint.parent)
                w = SO3.from_matrix(T[:3, :3]).wxyz
                assert min(abs(w - frame.wxyz).max(), abs(w + frame.wxyz).max()) < 1e-9
                assert np.allclose(T[:3, 3], frame.position)
    finally:
        r.clear()


def test_ghost_robots_are_tinted_and_move_at_a_lower_rate(make_session):
    s = make_session("energy-cbf")
    s.panels.compare.value = False
    robots = s.view.renderer._robots
    assert set(robots) == {f"{ROOT}/robot_{m}" for m in ("none", "kinematic", "energy")}
    solid, ghost = robots[f"{ROOT}/robot_energy"], robots[f"{ROOT}/robot_kinematic"]
    assert solid.tint is None
    assert ghost.tint == (*MODE_COLORS["kinematic"], 0.35)
    mesh = ghost.meshes[0]
    assert tuple(mesh.color) == MODE_COLORS["kinematic"] and mesh.opacity == 0.35
    el = Robot("x", MODE_COLORS["none"], 0.35, urdf=PUMA_URDF, q=np.zeros(6))
    view = robots[f"{ROOT}/robot_none"]
    view._posed_at = -1e9
    el.q = np.full(6, 0.1)
    assert view.update(el, throttle=True)
    el.q = np.full(6, 0.2)
    assert not view.update(el, throttle=True)  # too soon for a ghost
    assert view.update(el, throttle=False)  # a paused run always shows the true pose
    assert s.view.backdrop.handles[0].position[2] == pytest.approx(-0.672)  # floor under pedestal
