"""The real UI in headless Chromium: navigate, move the γ slider, see the plot change without
pressing Play; the 3-D lessons render their robots, the obstacle drags with the mouse and the
recomputed path avoids it, a collision turns the wrist sphere red, lesson 5 shows the person
and the box, the timeline, the sweep and uploads work from the page; a tab starts once its
page has rendered.

Uses the system Chromium (never ``playwright install``). Without it the tests are skipped,
except on CI (``CI=true``), where a missing browser is a failure.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

import lessons
from app.ui.scene.renderer import ROOT
from app.ui.server import build_server, sessions_of, stop_server
from lessons.energy_cbf import EnergyCBF
from tests.waiting import wait_until as _wait

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


def _chromium() -> str:
    path = "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else shutil.which("chromium")
    if path:
        return path
    reason = "Chromium not found at /usr/bin/chromium or on PATH (apt-get install chromium)"
    if os.environ.get("CI") == "true":
        pytest.fail(reason + "; required on CI")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    exe = _chromium()
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def open_app(browser):
    """``open_app(lesson_id, query=..., width=..., height=...)``: a fresh server on a free port
    opened at that lesson (None: the first) and one page connected to it at ``/?query``;
    returns (page, session)."""
    made: list[tuple[object, object]] = []

    def open_(lesson_id: str | None = None, *, query: str = "", width: int = 1600,
              height: int = 1000, **server_options):
        server = build_server(port=0, lesson_id=lesson_id, **server_options)
        page = browser.new_page(viewport={"width": width, "height": height})
        made.append((page, server))
        page.goto(f"http://127.0.0.1:{server.get_port()}/" + (f"?{query}" if query else ""))
        page.wait_for_selector("canvas", timeout=20_000)
        return page, sessions_of(server).wait_for_one(timeout=20)

    yield open_
    for page, server in made:
        page.close()
        stop_server(server)


@pytest.fixture
def app(open_app):
    return open_app()


def _uuid(handle) -> str:
    return handle._impl.uuid


def _save(page, name: str) -> None:
    """Close viser's "software WebGL" notice, then save a screenshot artifact."""
    page.evaluate("() => document.querySelector("
                  "'#webgl-software-rendering .mantine-Notification-closeButton')?.click()")
    time.sleep(0.6)  # let the closed notification fade out of the picture
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / name), full_page=True)


def _show(page, chart_title: str) -> None:
    """Scroll the chart with this title to the middle of its panel (for the artifacts)."""
    page.locator(".u-title", has_text=chart_title).first.evaluate(
        "e => e.scrollIntoView({block: 'center'})")


def _scene_box(page) -> dict[str, float]:
    """Page rectangle of the three.js canvas: the largest canvas (uPlot draws small ones,
    and they come and go, so measure them all in one go in the page)."""
    return page.evaluate("""() => {
        const r = [...document.querySelectorAll('canvas')].map(c => c.getBoundingClientRect())
            .reduce((a, b) => (a.width * a.height >= b.width * b.height ? a : b));
        return {x: r.x, y: r.y, width: r.width, height: r.height};
    }""")


def _project(camera, point, box) -> tuple[float, float]:
    """Page pixel of a world point, from the camera the browser reported (pinhole model)."""
    pos, look, up = (np.asarray(v, float) for v in
                     (camera.position, camera.look_at, camera.up_direction))
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, up) / np.linalg.norm(np.cross(fwd, up))
    true_up = np.cross(right, fwd)
    d = np.asarray(point, float) - pos
    depth, tan = d @ fwd, math.tan(camera.fov / 2)
    nx = (d @ right) / (depth * tan * box["width"] / box["height"])
    ny = (d @ true_up) / (depth * tan)
    return box["x"] + (nx + 1) / 2 * box["width"], box["y"] + (1 - ny) / 2 * box["height"]


def _changed_share(a: bytes, b: bytes) -> float:
    """Share of pixels that differ noticeably between two PNG screenshots."""
    from PIL import Image

    x = np.asarray(Image.open(io.BytesIO(a)).convert("RGB"), float)
    y = np.asarray(Image.open(io.BytesIO(b)).convert("RGB"), float)
    return float((np.abs(x - y).sum(axis=2) > 30).mean())


def _until_changed(page, clip: dict, reference: bytes, share: float, what: str,
                   timeout: float = 15.0) -> bytes:
    """Screenshots of ``clip`` until more than ``share`` of its pixels differ from
    ``reference`` (a change sent to the page is painted a few frames later); the last one.
    Fails with ``what`` if the picture never changes that much."""
    deadline = time.monotonic() + timeout
    while True:
        shot = page.screenshot(clip=clip)
        if _changed_share(reference, shot) > share:
            return shot
        if time.monotonic() > deadline:
            raise AssertionError(what)
        time.sleep(0.2)


def test_an_edit_after_the_finished_run_changes_the_drawn_result(app):
    page, session = app
    title = lessons.REGISTRY["disk-2d"].title
    page.locator(f'[id="{_uuid(session.shell.nav)}"]').click()
    page.get_by_role("option", name=title).click()
    _wait(lambda: session.lesson.id == "disk-2d", what="the lesson switch")
    # The id changes first; the panels are built after it, so wait for the new title.
    page.locator("h3.cbf-title", has_text="2D disk").wait_for(state="visible", timeout=10_000)

    with session.lock:  # run fast to the end of the 8 s run
        session.set_speed(4.0)
    _wait(lambda: session.lesson.done, what="the first run to finish")
    time.sleep(0.4)  # the last plot update (10 Hz) reaches the browser
    chart = page.locator(".uplot canvas").first
    before = chart.screenshot()
    gamma_before = session.lesson.p["gamma"]

    control = session.panels.controls["gamma"]
    slider = page.locator(f'[id="{_uuid(control.slider)}"] [role=slider]')
    camera_before = session.client.camera.wxyz.copy()
    start = control._index(gamma_before)
    slider.focus()
    for step in range(1, 5):  # four steps up the ladder, each press one step
        slider.press("ArrowRight")
        expected = control.ladder[min(start + step, len(control.ladder) - 1)]
        _wait(lambda expected=expected: session.lesson.p["gamma"] == expected, timeout=30,
              what=f"γ to reach {expected} server-side")
    time.sleep(0.3)  # a camera echo from the browser would have arrived by now
    assert np.allclose(session.client.camera.wxyz, camera_before, atol=1e-6), \
        "arrow keys on the slider also rotated the camera"
    gamma_after = session.lesson.p["gamma"]
    number_box = page.locator(f'[id="{_uuid(session.panels.controls["gamma"].handle)}"]')
    _wait(lambda: float(number_box.input_value()) == gamma_after, what="the γ box to follow")

    # The finished run is recomputed with the new γ at once: no Play needed.
    _wait(lambda: session.lesson.done and session.playback.seeking is None,
          what="the recomputed run")
    assert session.lesson.p["gamma"] == gamma_after and gamma_after > gamma_before
    _wait(lambda: chart.screenshot() != before, what="the barrier plot to follow the edit")
    assert page.get_by_role("button", name="Play again").is_visible()  # still finished
    _save(page, "browser-disk-2d.png")
    assert not session.notifier.errors


def test_phase_plane_text_is_typeset_as_mathml(app):
    page, session = app
    assert session.lesson.id == "phase-plane"
    page.wait_for_selector("math", timeout=30_000)  # a loaded machine renders slowly
    assert page.locator('math[display="block"]').count() >= 3
    assert page.locator('math[display="inline"]').count() >= 10
    assert page.get_by_text("Phase plane", exact=False).first.is_visible()
    assert page.title() == "CBF Lab"


_BOX_VISIBLE = """id => {
    const box = document.getElementById(id)?.nextElementSibling?.querySelector('input');
    return box ? box.checkVisibility() : null;
}"""


def test_log_slider_hides_only_its_index_box(app):
    """viser shows a number box beside every slider; beside a logarithmic slider it would show
    a ladder index, so the page script hides it there (``.cbf-state``'s ``data-log-sliders``)
    and keeps it for linear sliders. Fails when viser changes how it renders a slider."""
    page, session = app
    controls = session.panels.controls
    log_slider, linear_slider = controls["gamma"].slider, controls["p_min"].handle
    for slider in (log_slider, linear_slider):
        page.locator(f'[id="{_uuid(slider)}"] [role=slider]').wait_for(state="attached")
    _wait(lambda: page.evaluate(_BOX_VISIBLE, _uuid(log_slider)) is False,
          what="the log slider's index box to be hidden")
    assert page.evaluate(_BOX_VISIBLE, _uuid(linear_slider)) is True
    assert page.locator(f'[id="{_uuid(log_slider)}"] [role=slider]').get_attribute(
        "aria-label") == log_slider.label  # its label stays for screen readers


def test_a_drag_after_the_run_gives_a_path_that_avoids_the_moved_sphere(open_app):
    page, session = open_app("puma-wrist")
    robot = session.view.renderer._robots.get(f"{ROOT}/puma")
    assert robot is not None and len(robot.meshes) > 10  # links as viser meshes
    with session.lock:
        session.set_speed(4.0)
    _wait(lambda: session.lesson.done, what="the first run to finish")
    session.panels.compare.value = False  # no comparison runs competing for the CPU
    h_min = session.lesson.metrics()["h_min"]
    box = _scene_box(page)
    with_robot = page.screenshot(clip=box)
    robot.base.visible = False
    _until_changed(page, box, with_robot, 0.02, "the robot is not visible")
    robot.base.visible = True

    # Grab the lower half of the obstacle sphere (the gizmo's arrows point up and away) and
    # drag it: the node drag moves it in the camera plane, the lesson gets the new center.
    start = np.asarray(session.lesson.p["obstacle"])
    grab = start - np.array([0.0, 0.0, 0.6 * session.lesson.p["obstacle_radius"]])
    x, y = _project(session.client.camera, grab, box)
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 6):
        page.mouse.move(x - 12 * i, y + 6 * i)
    page.mouse.up()
    _wait(lambda: not np.allclose(session.lesson.p["obstacle"], start), what="the drag")
    assert np.linalg.norm(np.asarray(session.lesson.p["obstacle"]) - start) > 0.03
    # The run was over: it is recomputed with the moved obstacle, without pressing Play.
    _wait(lambda: session.lesson.done and session.playback.seeking is None
          and not session.view.renderer.drags.dragging("obstacle"), what="the recompute")
    time.sleep(0.6)
    with session.lock:
        session.redraw()
        moved = np.asarray(session.lesson.p["obstacle"], float)
        assert session.lesson.metrics()["h_min"] != pytest.approx(h_min, rel=1e-3)
        trail = session.view.renderer._trails[f"{ROOT}/wrist_path"]
        drawn = np.concatenate([c.handle.points.reshape(-1, 3) for c in trail.chunks]
                               + [trail.tail.points.reshape(-1, 3)])
    r = session.lesson.p["obstacle_radius"] + session.lesson.p["wrist_radius"]
    assert np.linalg.norm(drawn - moved, axis=1).min() > r - 0.01, \
        "the drawn wrist path crosses the moved obstacle"
    _save(page, "browser-puma-wrist.png")
    assert not session.notifier.errors


def test_energy_cbf_ghosts_and_the_sweep_from_the_page(open_app, monkeypatch):
    monkeypatch.setattr(EnergyCBF, "sweep_values", (2.0, 20.0, 1000.0))
    page, session = open_app("energy-cbf")
    robots = session.view.renderer._robots
    assert len(robots) == 3 and sum(r.tint is not None for r in robots.values()) == 2
    panel = session.panels.sweep
    page.locator(f'[id="{_uuid(panel.button)}"]').scroll_into_view_if_needed()
    page.get_by_role("button", name="Find where it breaks").click()
    _wait(lambda: panel.running, what="the sweep to start")
    page.wait_for_selector("[role=progressbar]", timeout=10_000)
    _wait(lambda: not panel.running, timeout=60, what="the sweep to finish")
    kinematic = panel.result.curves["kinematic CBF"]
    assert np.isfinite(kinematic).all() and kinematic[-1] < 0
    page.get_by_text("violated from", exact=False).first.wait_for(state="visible",
                                                                   timeout=10_000)
    with session.lock:  # a moment of the run where the ghosts have parted
        session.seek(1.6)
    _wait(lambda: not session.playback.seeker.active, what="the seek")
    with session.lock:
        session.playback.pause()
    _show(page, f"smallest {EnergyCBF.sweep_metric}")
    if session.jobs.comparison is not None:  # Figure 8: h for several γ, beside the live run
        _show(page, "h for several")
    time.sleep(0.8)
    _save(page, "ui-energy-cbf.png")
    assert not session.notifier.errors


def test_human_replay_renders_the_cobot_and_the_timeline_seeks(open_app):
    page, session = open_app("human-replay")
    session.panels.compare.value = False  # its comparison is 90 s of simulation
    cobot = session.view.renderer._robots.get(f"{ROOT}/cobot")
    assert cobot is not None and len(cobot.meshes) >= 6  # the UR5's own meshes
    _wait(lambda: session.lesson.t > 1.0, timeout=30, what="the replay to get going")
    with session.lock:  # a still scene: software WebGL redraws the cobot at ~4 frames/s
        session.playback.pause()
        session.seek(10.0)  # the moment the person reaches into the robot's path
    _wait(lambda: not session.playback.seeker.active, what="the seek to 10 s")
    assert session.lesson.t == pytest.approx(10.0, abs=0.01) and not session.playback.playing
    assert page.locator(".uplot").count() >= 4  # three live plots and the (ḋ, d) plane
    _show(page, "safe set")
    _save(page, "ui-human-replay.png")
    slider = page.locator(f'[id="{_uuid(session.panels.timeline.slider)}"] [role=slider]')
    before, t_before = session.lesson.history, session.lesson.t
    slider.focus()
    slider.press("Home")  # scrub back to the start: the run restarts and replays to 0
    _wait(lambda: session.lesson.history is not before, timeout=30, what="the seek back to 0")
    assert session.lesson.t < t_before
    assert not session.notifier.errors


def _pixel(png: bytes, x: float, y: float, r: int = 2) -> np.ndarray:
    """The median colour of a small square of a PNG screenshot around (x, y)."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float)
    xi, yi = int(round(x)), int(round(y))
    return np.median(img[yi - r:yi + r + 1, xi - r:xi + r + 1].reshape(-1, 3), axis=0)


def _wrist_pixel(page, session, painted, what: str, timeout: float = 15.0) -> np.ndarray:
    """The colour of the wrist sphere on screen, at a point of it away from the obstacle,
    once ``painted(colour)`` holds (the frame reaches the browser and is painted a few
    frames later); fails with ``what`` and the last colour if it never does."""
    with session.lock:
        session.redraw()
        p_w = np.asarray(session.lesson.p_wrist, float)
        p_o = np.asarray(session.lesson.p["obstacle"], float)
        r_w = session.lesson.p["wrist_radius"]
    away = (p_w - p_o) / np.linalg.norm(p_w - p_o)
    box = _scene_box(page)
    x, y = _project(session.client.camera, p_w + 0.75 * r_w * away, box)
    deadline = time.monotonic() + timeout
    while True:
        colour = _pixel(page.screenshot(clip=box), x - box["x"], y - box["y"])
        if painted(colour):
            return colour
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: {colour}")
        time.sleep(0.2)


def test_the_wrist_sphere_turns_red_in_3d_while_it_collides(open_app):
    page, session = open_app("puma-wrist")
    session.panels.compare.value = False
    session.panels.controls["filter_on"].handle.value = False  # the collision it prevents
    with session.lock:
        session.playback.start()
        session.set_speed(4.0)
    _wait(lambda: session.lesson.done and session.playback.seeking is None, what="the run")
    with session.lock:
        h = session.lesson.history["h"]
        assert h.min() < 0
        session.seek(float(session.lesson.history["t"][int(np.argmin(h))]))
    _wait(lambda: session.playback.seeking is None, what="the seek to the deepest point")
    _wrist_pixel(page, session, lambda c: c[0] > c[1] + 40,
                 "the colliding wrist sphere is not red on screen")
    _save(page, "browser-puma-collision.png")
    with session.lock:
        session.seek(0.0)
    _wait(lambda: session.playback.seeking is None, what="the seek to the start")
    _wrist_pixel(page, session, lambda c: c[1] > c[0] + 10, "the clear wrist sphere is not green")
    assert page.get_by_text("collision (beyond tolerance)").count() == 0  # the mark went with it


def test_lesson_5_shows_the_person_carrying_the_box(open_app):
    page, session = open_app("human-replay")
    session.panels.compare.value = False  # its comparison is 90 s of simulation
    with session.lock:
        session.playback.pause()
        session.seek(12.0)  # the box is close to the robot
    _wait(lambda: session.playback.seeking is None, timeout=60, what="the seek to 12 s")
    with session.lock:
        assert not session.playback.playing and session.lesson.t == pytest.approx(12.0, abs=0.01)
        session.redraw()
        nodes = session.view.renderer._nodes
        person, box = nodes[f"{ROOT}/person"].handle, nodes[f"{ROOT}/person/box"].handle
    time.sleep(1.0)
    scene = _scene_box(page)
    shown = page.screenshot(clip=scene)
    box.visible = False
    no_box = _until_changed(page, scene, shown, 0.002, "the box is not visible")
    person.visible = False
    _until_changed(page, scene, no_box, 0.01, "the person is not visible")
    person.visible = box.visible = True
    time.sleep(0.8)
    _save(page, "browser-human-replay-person.png")
    assert not session.notifier.errors


def test_choosing_the_same_file_again_uploads_it_again(open_app, tmp_path):
    page, session = open_app("human-replay")
    session.panels.compare.value = False
    bad = tmp_path / "mine.csv"
    bad.write_text("t,x,y,z\n0,1,2\n")
    file_input = page.locator("input[type=file]").first
    refusals = lambda: sum("mine.csv refused" in t for t, _ in session.notifier.notifications)  # noqa: E731
    file_input.set_input_files(str(bad))
    _wait(lambda: refusals() == 1, what="the first refusal")
    page.get_by_role("dialog").get_by_role("button", name="Close").click()
    # the page script clears the input, so the browser fires "change" for the same file
    _wait(lambda: file_input.input_value() == "", what="the file input to be cleared")
    file_input.set_input_files(str(bad))
    _wait(lambda: refusals() == 2, what="the second refusal")
    assert session.lesson.p["recording"] == "box_carry.csv"


def test_a_tab_starts_playing_once_its_page_has_rendered(open_app):
    page, session = open_app("disk-2d", start_after=120.0)  # only the page can start it
    page.locator('.cbf-text[data-open]').first.wait_for(state="visible", timeout=20_000)
    _wait(lambda: session.playback.playing, timeout=20, what="the page's ready")
    with session.lock:
        opened = session.opened
    assert page.locator(".cbf-text").first.get_attribute("data-open") == str(opened)
    started = lambda: page.locator(".cbf-state").first.get_attribute("data-started")  # noqa: E731
    _wait(lambda: started() == str(opened), what="data-started to reach the page")
    assert "lesson=disk-2d" in page.url


def test_vector_boxes_show_their_whole_value_at_800_px(open_app):
    """At 800 px the three boxes of a vector parameter are ~36 px wide: "0.55" used to show as
    "0." behind the stepper arrows."""
    page, _session = open_app("puma-wrist", width=800, height=900)
    page.wait_for_selector(".cbf-text", state="attached", timeout=60_000)
    cut = page.evaluate("""() => [...document.querySelectorAll(
        '.mantine-Flex-root > .mantine-NumberInput-root input')]
        .filter(i => i.getBoundingClientRect().width > 0)
        .map(i => [i.value, i.scrollWidth > i.clientWidth])""")
    assert any(value == "0.55" for value, _ in cut), cut  # the obstacle's y and z
    assert not [value for value, clipped in cut if clipped], cut
