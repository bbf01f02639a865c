"""Lean tabs: bounded, decimated chart data that keeps spikes and infeasible marks; trails that
send only what they gained; a paused tab that sends nothing."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from app.ui.decimate import BUCKETS, Buckets
from app.ui.scene import geometry as geo
from app.ui.scene.renderer import ROOT, SceneRenderer
from app.ui.scene.trails import CHUNK, FANOUT
from app.ui.server import build_server, sessions_of, stop_server
from app.ui.widgets.live_plots import plot_arrays
from bench.viser_client import ViserTab
from lessons.core.lesson import Plot
from lessons.core.records import History
from lessons.core.scene import Polyline, Scene
from tests.test_ui import FakeClient


@pytest.fixture(scope="module")
def server():
    srv = build_server(port=0)
    yield srv
    stop_server(srv)


def _run(n: int, seed: int = 0) -> tuple[History, np.ndarray]:
    """A noisy run of n steps of 1 ms with one-step spikes and scattered bad steps."""
    rng = np.random.default_rng(seed)
    h = History(("t", "a", "b"), capacity=n)
    t = np.arange(n) * 1e-3
    a = np.sin(3 * t) + 0.01 * rng.standard_normal(n)
    b = np.cos(t) * 0.2
    a[rng.integers(0, n, 5)] += rng.choice([-4.0, 4.0], 5)  # one-step spikes
    bad_at = set(rng.integers(0, n, 40).tolist())
    for i in range(n):
        h.append((t[i], a[i], b[i]), "infeasible" if i in bad_at else "shortcut")
    bad = np.array([s == "infeasible" for s in h.status])
    return h, bad


@pytest.mark.parametrize("n", [900, 30_000, 123_457])
def test_decimation_keeps_every_infeasible_mark_and_each_series_min_and_max(n):
    history, bad = _run(n)
    span = n * 1e-3
    (t, a, b, rug), layout = plot_arrays(history, Plot("x", ("a", "b")), bad, span)
    assert len(t) <= 2 * BUCKETS and layout.rug and not layout.ramp
    for col, y in (("a", a), ("b", b)):  # the extremes of the whole run survive
        assert y.max() == history[col].max() and y.min() == history[col].min()
    # every bad step lies in a bucket that draws a mark, at most one bucket width away
    marks = t[np.isfinite(rug)]
    width = span / BUCKETS
    for k in np.flatnonzero(bad):
        assert np.min(np.abs(marks - history["t"][k])) <= width + 1e-9
    assert len(marks) <= bad.sum()  # no mark without a bad step


def test_buckets_keep_each_bucket_extremes_in_time_order():
    t = np.arange(10_000) * 1e-3
    y = np.zeros_like(t)
    y[2500], y[2501] = 5.0, -5.0  # max before min inside one bucket
    y[7000:7003] = np.nan
    b = Buckets(t, 10.0, buckets=100)
    x, v = b.x(t), b.series(y)
    i = int(np.argmax(v))
    assert v[i] == 5.0 and v[i + 1] == -5.0 and x[i] <= 2.5 <= x[i + 1]
    assert np.all(np.diff(x) >= 0) and not np.isnan(v).any()  # NaN samples are skipped
    assert Buckets(t[:150], 10.0, buckets=100).raw  # short runs are sent as they are


def test_charts_send_nothing_when_the_run_did_not_move(server):
    from app.ui.widgets.live_plots import LivePlots

    history, bad = _run(3000)
    plots = LivePlots(server.gui, (Plot("x", ("a", "b")),), 3.0)
    try:
        assert plots.update(history, bad) > 0
        assert plots.update(history, bad) == 0
    finally:
        plots.remove()


# -- trails --------------------------------------------------------------------------------------
def _spiral(n: int) -> np.ndarray:
    s = np.linspace(0, 20, n)
    return np.column_stack([np.cos(s) * (1 + 0.05 * s), np.sin(s) * (1 + 0.05 * s), 0 * s])


def test_a_growing_trail_sends_only_its_tail_and_keeps_finished_chunks(server):
    client = FakeClient(server)
    r = SceneRenderer(client)
    created: list[int] = []  # segments of every chunk node made
    add = r.api.add_line_segments

    def counting(name, points, *a, **kw):
        if "__c" in name:
            created.append(len(points))
        return add(name, points, *a, **kw)

    r.api.add_line_segments = counting
    full = _spiral(20_000)
    try:
        for n in range(500, 20_001, 500):
            r.update(Scene([Polyline("trail", points=full[:n], trail=True)], extent=2.0))
            trail = r._trails[f"{ROOT}/trail"]
            assert len(trail.tail.points) <= CHUNK  # per frame, only the live tail changes
        levels = [len(level) for level in trail.levels]
        assert all(k < FANOUT for k in levels) and len(levels) >= 2  # a few nodes
        thinned = sum(len(c.kept) - 1 for c in trail.chunks)
        assert sum(created) <= len(levels) * thinned  # each point resent once per level
        # chunks and tail together draw the line from its start to its newest point
        pieces = [c.handle.points for c in trail.chunks] + [trail.tail.points]
        drawn = np.concatenate([p.reshape(-1, 3) for p in pieces])
        assert np.allclose(drawn.min(axis=0), full.min(axis=0), atol=0.02)
        assert np.allclose(drawn.max(axis=0), full.max(axis=0), atol=0.02)
        assert np.allclose(trail.tail.points[-1, 1], full[-1], atol=1e-6)
        # a different line (a restart) is drawn afresh: the old chunks are gone
        old = [c.handle for c in trail.chunks]
        r.update(Scene([Polyline("trail", points=full[:400] + 0.5, trail=True)], extent=2.0))
        assert all(h._impl.removed for h in old)
        first = trail.chunks[0].handle.points if trail.chunks else trail.tail.points
        assert len(trail.chunks) <= 1 and np.allclose(first[0, 0], full[0] + 0.5)
    finally:
        r.clear()


def test_the_trails_toggle_leaves_out_trails_only(server):
    r = SceneRenderer(FakeClient(server))
    lines = [Polyline("path", points=_spiral(100), trail=True),
             Polyline("bounds", points=_spiral(10))]
    try:
        r.update(Scene(lines))
        assert {f"{ROOT}/path", f"{ROOT}/bounds"} <= r.names
        r.show_trails = False
        r.update(Scene(lines))
        assert f"{ROOT}/path" not in r.names and f"{ROOT}/bounds" in r.names
    finally:
        r.clear()


def test_dashes_keep_their_phase_across_pieces():
    line = np.array([[0, 0, 0], [1, 0, 0.0]])
    whole = geo.dashes(line, 0.1, 0.1)
    halves = np.concatenate([geo.dashes(line[:, :] * [0.55, 1, 1], 0.1, 0.1),
                             geo.dashes(np.array([[0.55, 0, 0], [1, 0, 0.0]]), 0.1, 0.1,
                                        offset=0.55)])
    starts = np.unique(np.round(halves[:, 0, 0], 9))
    assert set(np.round(whole[:, 0, 0], 9)) <= set(starts) | {0.55}


# -- what a tab receives ---------------------------------------------------------------------------
def test_a_paused_tab_receives_about_nothing():
    srv = build_server(port=0, lesson_id="disk-2d", start_after=60.0)
    port = srv.get_port()

    async def visit() -> tuple[int, int]:
        tab = ViserTab(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}")
        await tab.open()
        await tab.wait_for("Lesson")
        session = sessions_of(srv).wait_for_one()
        await tab.ready()  # through the bridge input, as the page script does
        for _ in range(100):  # the state element's update may still be on its way to the tab
            if session.playback.playing and tab.state("data-started") == str(session.opened):
                break
            await asyncio.sleep(0.05)
        assert session.playback.playing and tab.state("data-started") == str(session.opened)
        with session.lock:
            session.panels.compare.value = False  # no comparison arriving mid-measurement
        await asyncio.sleep(1.0)
        with session.lock:
            session.playback.pause()
        await asyncio.sleep(1.0)  # the last frame, chart and read-out leave
        before = tab.received_bytes
        await asyncio.sleep(2.0)
        paused = tab.received_bytes - before
        with session.lock:
            session.play_pause()
        before = tab.received_bytes
        await asyncio.sleep(2.0)
        playing = tab.received_bytes - before
        await tab.close()
        return paused, playing

    try:
        paused, playing = asyncio.run(visit())
    finally:
        stop_server(srv)
    assert paused < 500, f"a paused tab received {paused} B in 2 s"
    assert playing > 10 * max(paused, 100)  # ... while a playing one keeps receiving


def test_a_pose_written_directly_is_the_one_viser_s_setter_would_send(server):
    """``set_pose`` skips viser's allclose but must store and queue what the setter does."""
    from app.ui.scene.poses import set_pose

    api = server.scene
    mine, theirs = api.add_frame("/pose_a"), api.add_frame("/pose_b")
    sent: list = []
    queue = api._queue_scene_message
    api._queue_scene_message = lambda msg: (sent.append(msg), queue(msg))
    try:
        set_pose(mine, "position", np.array([1.0, 2.0, 3.0]))
        theirs.position = np.array([1.0, 2.0, 3.0])
        set_pose(mine, "wxyz", (0.0, 1.0, 0.0, 0.0))
        theirs.wxyz = (0.0, 1.0, 0.0, 0.0)
    finally:
        api._queue_scene_message = queue
    assert np.array_equal(mine.position, theirs.position)
    assert np.array_equal(mine.wxyz, theirs.wxyz)
    a, b, c, d = sent
    assert (type(a), a.name, a.position) == (type(b), "/pose_a", b.position)
    assert (type(c), c.name, c.wxyz) == (type(d), "/pose_a", d.wxyz)
    with pytest.raises(ValueError):  # a wrong length goes to viser's setter, which refuses it
        set_pose(mine, "position", (1.0, 2.0))
    mine.remove()
    theirs.remove()
