"""Issue 11 in the UI, driven from Python: results follow every edit, a tab starts once its
page has rendered, the page bridge refuses what is not a well-formed message, violations are
marked, lesson 5 shows the person and the box, uploads name what they refuse."""

from __future__ import annotations

import asyncio
import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from app.ui.bridge import MAX_MESSAGE, parse, query_lesson
from app.ui.edits import Before, recompute_to, scene_params
from app.ui.scene.renderer import ROOT
from app.ui.scene.robot import GHOST_INFLATE
from lessons.core.scene import ALARM, Box, Group, Rod, carried_box
from lessons.disk_2d import Disk2D
from tests.test_ui import FRAME, make_session, run_frames  # noqa: F401 - the fixture
from tests.waiting import wait_until

assert make_session


def finish(session, limit: int = 20_000) -> None:
    """Tick until the run (and any recompute) is over."""
    for _ in range(limit):
        if session.lesson.done and session.playback.seeking is None:
            return
        session.tick(FRAME)
    raise AssertionError("the run did not finish")


def settle(session, limit: int = 20_000) -> None:
    """Tick until a pending recompute has reached its target."""
    for _ in range(limit):
        if session.playback.seeking is None:
            return
        session.tick(FRAME)
    raise AssertionError("the recompute did not finish")


# -- results follow every edit -------------------------------------------------------------------
def test_recompute_policy():
    done = Before(finished=True, playing=False, target=5.0)
    paused = Before(finished=False, playing=False, target=1.5)
    playing = Before(finished=False, playing=True, target=1.5)
    assert recompute_to(done, False, False, 5.0) == 5.0
    assert recompute_to(done, True, False, 8.0) == 8.0  # a longer run: to its new end
    assert recompute_to(paused, False, False, 5.0) == 1.5
    assert recompute_to(paused, True, False, 1.0) == 1.0
    assert recompute_to(playing, False, False, 5.0) is None  # a live edit acts from now on
    assert recompute_to(playing, False, True, 5.0) == 1.5  # ... unless it moved the scene
    assert recompute_to(playing, True, True, 5.0) is None  # a restarted run plays
    assert scene_params(Disk2D().scene().elements) == {"obstacle", "target", "x0"}


def test_an_edit_after_the_run_recomputes_it_without_play(make_session):
    s = make_session("disk-2d")
    s.set_speed(4.0)
    finish(s)
    before = s.lesson.metrics()["dist_min"]
    s.panels.controls["gamma"].handle.value = 20.0
    assert s.playback.recomputing and not s.playback.playing
    s.tick(FRAME)
    s.redraw()
    assert "recomputing" in s.shell.time.content and "cbf-stale" in s.panels.metrics.content
    settle(s)
    assert s.lesson.done and not s.playback.playing  # the new run, finished, at once
    assert s.lesson.metrics()["dist_min"] < before - 0.05  # larger γ: closer to the disk
    s.redraw()
    assert "finished" in s.shell.time.content and "cbf-stale" not in s.panels.metrics.content


def test_a_drag_after_the_run_recomputes_a_path_that_avoids_the_moved_sphere(make_session):
    s = make_session("puma-wrist")
    s.set_speed(4.0)
    finish(s)
    s.panels.compare.value = False
    new = np.array([0.15, 0.5, 0.5])
    s.view.renderer.drags.on_drag("obstacle", "obstacle", new)  # as a gizmo or node drag
    settle(s)
    assert s.lesson.done and np.allclose(s.lesson.p["obstacle"], new)
    path = s.lesson.trail()
    r = s.lesson.p["obstacle_radius"] + s.lesson.p["wrist_radius"]
    assert np.linalg.norm(path - new, axis=1).min() > r - 5e-3  # clear of the moved sphere


def test_a_drag_mid_run_recomputes_up_to_now_and_keeps_playing(make_session):
    s = make_session("puma-wrist")
    run_frames(s, 20)
    t = s.lesson.t
    assert 0 < t < s.lesson.duration and s.playback.playing
    s.view.renderer.drags.on_drag("obstacle", "obstacle", np.array([0.1, 0.5, 0.5]))
    assert s.playback.recomputing
    settle(s)
    assert s.lesson.t == pytest.approx(t, abs=2e-3) and s.playback.playing
    s.panels.controls["gamma"].handle.value = 10.0  # not a scene parameter: acts from now on
    assert not s.playback.recomputing and s.lesson.t == pytest.approx(t, abs=2e-3)


def test_a_start_edit_while_paused_recomputes_to_the_same_time(make_session):
    s = make_session("phase-plane")
    run_frames(s, 30)
    s.playback.pause()
    t = s.lesson.t
    s.panels.controls["p0"].handle.value = 0.5
    settle(s)
    assert s.lesson.t == pytest.approx(t, abs=2e-3) and not s.playback.playing
    assert s.lesson.history["p"][0] == 0.5


# -- start after render ----------------------------------------------------------------------------
def _msg(kind: str, **fields) -> str:
    return json.dumps({"n": 1, "kind": kind, **fields})


def test_a_tab_waits_for_its_page_and_starts_on_ready(make_session):
    s = make_session("disk-2d", start_after=60.0)
    assert s.playback.waiting and not s.playback.playing
    run_frames(s, 5)
    assert s.lesson.k == 0 and "loading" in s.shell.time.content
    state = s.bridge.state.content
    assert f'data-open="{s.opened}"' in state and 'data-started=""' in state
    assert 'data-query="lesson=disk-2d"' in state
    assert f'data-open="{s.opened}"' in s.panels.text.content  # the text says which opening
    assert s.bridge.receive(_msg("ready", open=str(s.opened - 1))) and s.playback.waiting
    assert s.bridge.receive(_msg("ready", open=str(s.opened)))
    assert s.playback.playing and f'data-started="{s.opened}"' in s.bridge.state.content
    run_frames(s, 3)
    assert s.lesson.k > 0


def test_a_tab_without_the_page_script_starts_after_the_timeout(make_session):
    s = make_session("disk-2d", start_after=0.05)
    run_frames(s, 1)
    time.sleep(0.06)
    run_frames(s, 2)
    assert s.playback.playing and s.lesson.k > 0


def test_boot_opens_the_lesson_the_page_address_names(make_session):
    s = make_session("phase-plane", start_after=60.0)
    opened = s.opened
    assert s.bridge.receive(_msg("boot", query="lesson=human-replay&gamma=20", width=800,
                                 height=600))
    assert s.lesson.id == "human-replay" and s.opened == opened + 1
    assert 'data-query="lesson=human-replay&amp;gamma=20"' in s.bridge.state.content
    assert s.bridge.receive(_msg("boot", query="lesson=../../etc/passwd"))
    assert s.lesson.id == "human-replay"
    labels = json.loads(s.bridge.state.content.split('data-log-sliders="')[1].split('"')[0]
                        .replace("&quot;", '"'))
    assert labels and all(label.endswith("log scale") for label in labels)


def test_keys_from_the_page_drive_the_transport(make_session):
    s = make_session("disk-2d")
    run_frames(s, 3)
    assert s.bridge.receive(_msg("key", key="space")) and not s.playback.playing
    k = s.lesson.k
    s.bridge.receive(_msg("key", key="step"))
    assert s.lesson.k > k


@pytest.mark.parametrize("text", [
    "", "not json", "[]", "{}", '{"kind": 3}', '{"kind": "explode"}',
    '{"kind": "ready"}', '{"kind": "ready", "open": 2}', '{"kind": "ready", "open": "x"}',
    '{"kind": "ready", "open": "99999999999"}', '{"kind": "key", "key": "rm -rf"}',
    '{"kind": "boot", "query": 5}', '{"kind": "boot", "query": "", "width": true}',
    '{"kind": "boot", "query": "", "width": NaN}', "[" * 100_000,
    json.dumps({"kind": "boot", "query": "x" * 3000}),
    json.dumps({"kind": "boot", "query": "", "pad": "x" * MAX_MESSAGE}),
])
def test_malformed_bridge_messages_are_ignored(text):
    assert parse(text) is None


def test_a_malformed_message_from_the_page_changes_nothing(make_session):
    s = make_session("disk-2d", start_after=60.0)
    _browser_edit(s, '{"kind": "ready", "open": 1, "oops": [')
    wait_until(lambda: s.bridge.ignored == 1, timeout=30, what="the message to be ignored")
    assert s.playback.waiting and not s.notifier.errors
    assert query_lesson("lesson=disk-2d", ["disk-2d"]) == "disk-2d"
    assert query_lesson("lesson=nope&lesson=disk-2d", ["disk-2d"]) is None


def _browser_edit(session, text: str) -> None:
    """What viser does with an edit of the bridge input: store the value, then call the
    callbacks on its event loop (ours is a coroutine, which reads the value at once)."""
    handle = session.bridge.input
    handle._impl.value = text
    for cb in handle._impl.update_cb:
        asyncio.run(cb(SimpleNamespace(client=object(), client_id=1, target=handle)))


def test_two_page_messages_in_quick_succession_are_both_acted_on_in_order(make_session):
    s = make_session("phase-plane", start_after=60.0)
    booted = s.opened + 1  # the opening the boot makes (read now: the boot runs on a thread)
    _browser_edit(s, json.dumps({"n": 1, "kind": "boot", "query": "lesson=disk-2d&gamma=7"}))
    _browser_edit(s, json.dumps({"n": 2, "kind": "ready", "open": str(booted)}))
    wait_until(lambda: s.lesson.id == "disk-2d" and not s.playback.waiting, timeout=30,
               what="the linked lesson to start")
    assert s.lesson.p["gamma"] == 7.0 and s.bridge.ignored == 0


# -- violations, ghosts, lesson 5 ------------------------------------------------------------------
def test_the_wrist_sphere_turns_red_while_h_is_negative(make_session):
    s = make_session("puma-wrist")
    s.panels.compare.value = False
    s.panels.controls["filter_on"].handle.value = False
    s.set_speed(4.0)
    finish(s)
    s.seek(float(s.lesson.history["t"][int(np.argmin(s.lesson.history["h"]))]))
    settle(s)
    s.redraw()
    node = s.view.renderer._nodes[f"{ROOT}/wrist_sphere"].handle
    assert s.lesson.row().h < 0 and tuple(node.color) == ALARM
    assert f"{ROOT}/wrist_sphere__alarm" in s.view.renderer.names
    s.seek(0.0)
    settle(s)
    s.redraw()
    node = s.view.renderer._nodes[f"{ROOT}/wrist_sphere"].handle
    assert tuple(node.color) != ALARM and f"{ROOT}/wrist_sphere__alarm" not in s.view.renderer.names


def test_ghosts_are_inflated_apart_from_the_solid_robot(make_session):
    s = make_session("energy-cbf")
    s.panels.compare.value = False
    robots = s.view.renderer._robots
    scales = sorted(float(np.max(r.meshes[0].scale)) for r in robots.values() if r.tint)
    assert scales == pytest.approx([1 + GHOST_INFLATE, 1 + 2 * GHOST_INFLATE])
    plot = s.lesson.plots[0]
    assert plot.colors == ((150, 150, 150), (220, 50, 47), (60, 170, 90)) and plot.symlog > 0


def test_lesson_5_draws_a_person_carrying_the_box_and_a_trails_toggle(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    run_frames(s, 5)
    names = s.view.renderer.names
    for part in ("box", "head", "torso", "forearm_left", "shin_right"):
        assert f"{ROOT}/person/{part}" in names
    assert f"{ROOT}/box_corner" in names and f"{ROOT}/ee_commanded" in names
    s.panels.trails.value = False
    s.redraw()
    assert f"{ROOT}/ee_commanded" not in s.view.renderer.names
    assert f"{ROOT}/person/box" in s.view.renderer.names


def test_the_person_holds_the_box_and_stands_on_the_floor():
    corner = np.array([0.6, 0.2, 0.45])
    g = carried_box("p", corner, size=(0.3, 0.2, 0.2))
    assert isinstance(g, Group) and np.allclose(g.position, corner)
    parts = {p.name: p for p in g.parts}
    box = parts["box"]
    assert isinstance(box, Box) and np.allclose(box.center + [0.1, -0.15, 0.1], 0, atol=1e-9)
    feet = [parts[f"shin_{s}"].end for s in ("left", "right")]
    assert all(abs(f[2] + corner[2]) < 0.011 for f in feet)  # on the floor (1 cm rounding)
    for side in ("left", "right"):
        upper, fore = parts[f"upper_arm_{side}"], parts[f"forearm_{side}"]
        assert isinstance(upper, Rod) and np.allclose(upper.end, fore.start)
        hand = fore.end  # beside the box, at its mid-height
        assert abs(hand[2] + 0.1) < 0.011 and abs(abs(hand[1] - 0.15) - 0.18) < 0.011


def test_an_upload_refused_for_its_length_names_the_parameter(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    s.apply({"duration": 20.0})
    short = "t,x,y,z\n" + "\n".join(f"{i / 100:.2f},1.0,0.5,0.5" for i in range(1000))
    assert not s.upload("recording", "short.csv", short.encode())
    title, message = s.notifier.notifications[-1]
    assert "short.csv" in title and message.startswith("duration:")
    assert s.lesson.p["recording"] == "box_carry.csv"


def _xy_drawn(session) -> bool:
    """Figure 12 shows its boundary and the live point."""
    session.redraw()
    x, boundary, _, now, _ = session.panels.xy.handles[0].data
    return len(x) > 10 and np.isfinite(boundary).all() and np.isfinite(now).sum() == 1


def test_figure_12_is_drawn_at_the_end_of_a_run_and_with_an_uploaded_recording(make_session):
    s = make_session("human-replay")
    s.panels.compare.value = False
    s.apply({"duration": 2.0})
    finish(s)
    assert _xy_drawn(s)
    rows = "\n".join(f"{i / 100:.2f},{1.5 - i / 400:.4f},0.1,0.5" for i in range(400))
    assert s.upload("recording", "mine.csv", f"t,x,y,z\n{rows}\n".encode())
    finish(s)  # the finished run is recomputed with the new recording, to its end
    assert s.lesson.p["recording"].startswith("upload-") and s.lesson.done
    assert _xy_drawn(s)


@pytest.mark.parametrize("lo,hi,default", [(1.0, 1e5, 1500.0), (0.01, 2000.0, 20.0),
                                           (1e-4, 0.05, 1e-3), (0.01, 200.0, 1.0)])
def test_log_slider_tick_labels_are_few_and_short(lo, hi, default):
    from app.ui.widgets.controls import MAX_MARKS, _decade_marks, log_ladder

    ladder = log_ladder(lo, hi, default)
    marks = _decade_marks(ladder)
    assert 3 <= len(marks) <= MAX_MARKS and all(len(text) <= 5 for _, text in marks)
    logs = np.log10([ladder[i] for i, _ in marks])
    assert np.all(np.diff(logs) >= 0.45)  # labelled marks apart


def test_parameters_show_symbols_and_units_not_raw_names():
    """No long raw name (gravity_compensation) for the label column to break mid-word."""
    import lessons
    from app.ui.widgets.controls import label_for

    for cls in lessons.REGISTRY.values():
        for p in cls.PARAMS:
            assert all(len(word) <= 14 for word in label_for(p).split()), label_for(p)
    by_name = lessons.REGISTRY["energy-cbf"]().params.by_name
    assert [by_name[n].display for n in ("obstacle_radius", "wrist_radius", "gamma_e")] == [
        "R", "R_w", "γ_e"]
