"""The UI's websocket as an attacker would use it, with headless tabs that speak viser's
protocol: a page of another site gets no session, and a tab of our own page that sends a
server path as lesson 5's recording gets nothing of that file back."""

from __future__ import annotations

import asyncio
import time

import pytest
import websockets

from app.ui.server import build_server, gate_of, sessions_of, stop_server
from bench.viser_client import SUBPROTOCOL, ViserTab
from lessons.human_replay import HumanReplay
from tests.waiting import wait_until


@pytest.fixture
def server():
    s = build_server(port=0)
    yield s, s.get_port()
    stop_server(s)


def test_a_page_of_another_site_gets_no_session(server):
    s, port = server

    async def attempt() -> int:
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                          additional_headers={"Origin": "http://evil.example"}):
                return 101
        except websockets.exceptions.InvalidStatus as err:
            return err.response.status_code

    assert asyncio.run(attempt()) == 403
    time.sleep(0.3)
    assert gate_of(s).refused == 1 and not sessions_of(s).sessions


def test_a_server_path_as_recording_reads_nothing(server):
    s, port = server

    async def visit() -> ViserTab:
        tab = ViserTab(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}")
        await tab.open()
        await tab.wait_for("Lesson")
        await tab.set("Lesson", HumanReplay.title)
        label = "recording"
        await tab.wait_for(label, timeout=30)
        for path in ("/etc/passwd", "/proc/self/environ", "../../../etc/passwd", "~root"):
            await tab.set(label, path)
        # read the session while the tab is connected: a closed tab's session is gone
        session = await asyncio.to_thread(sessions_of(s).wait_for_one, 30.0)
        # the recording control is a dropdown: a value that is none of its options never
        # reaches the session (``app.web.wire`` and ``app.ui.client_edits``)
        await asyncio.to_thread(wait_until, lambda: gate_of(s).wire.dropped[
            "a GuiUpdateMessage its element does not accept"] >= 4, 15.0,
            "the four paths to be dropped")
        with session.lock:
            seen = (session.lesson.id, session.lesson.p["recording"],
                    list(session.notifier.notifications))
        await tab.close()
        return tab, seen

    tab, (lesson_id, recording, notes) = asyncio.run(visit())
    assert lesson_id == HumanReplay.id
    assert recording == "box_carry.csv"  # the run kept its recording
    said = " ".join(str(n) for n in tab.notifications) + " ".join(
        f"{t} {b}" for t, b in notes)
    assert "root:" not in said and "PATH=" not in said and "HOME=" not in said
    # the session itself refuses a path the same way, should one get past the wire
    with pytest.raises(Exception, match="not a known recording"):
        HumanReplay(recording="/etc/passwd")
