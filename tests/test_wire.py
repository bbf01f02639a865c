"""viser's message surface as a hostile client sees it: only the messages CBF Lab needs reach
viser (``app.web.wire``); the share tunnel never opens; uploads are refused on their declared
size and cut off at it; a flooding tab is slowed, not the others."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
import uuid

import pytest

from app.ui.server import build_server, gate_of, sessions_of, stop_server
from bench.viser_client import ViserTab
from lessons.human_replay import HumanReplay
from tests.waiting import wait_until

RECORDING = next(p for p in HumanReplay.PARAMS if p.kind == "recording")


@pytest.fixture
def server():
    s = build_server(port=0)
    yield s, s.get_port()
    stop_server(s)


class _Listener:
    """A local TCP listener that records the first bytes of every connection it accepts."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.seen: list[bytes] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            conn.settimeout(2.0)
            try:
                self.seen.append(conn.recv(200))
            except OSError:
                self.seen.append(b"")
            conn.close()


def test_a_share_request_opens_no_tunnel(monkeypatch):
    """Any client (here one without an Origin) asking for viser's share URL: the server
    must not contact the share server. Every outbound HTTPS connection is sent to a local
    listener (the proxy), which would see ``CONNECT share.viser.studio:443``."""
    proxy = _Listener()
    for name in ("HTTPS_PROXY", "https_proxy", "HTTP_PROXY", "http_proxy"):
        monkeypatch.setenv(name, f"http://127.0.0.1:{proxy.port}")
    for name in ("NO_PROXY", "no_proxy"):  # the test's own tab talks to loopback directly
        monkeypatch.setenv(name, "127.0.0.1,localhost")
    s = build_server(port=0)
    try:
        async def ask() -> None:
            tab = ViserTab(f"ws://127.0.0.1:{s.get_port()}")
            await tab.open(camera=False)
            await tab.send({"type": "ShareUrlRequest"})
            await tab.send({"type": "ShareUrlDisconnect"})
            await asyncio.to_thread(wait_until, lambda: gate_of(s).wire.dropped[
                "ShareUrlDisconnect"] == 1, 15.0, "the share requests to be dropped")
            # viser would start its tunnel on a thread: give it the time it took on main
            # (well under a second) several times over
            await asyncio.sleep(3.0)
            await tab.close()

        asyncio.run(ask())
        assert gate_of(s).wire.dropped["ShareUrlRequest"] == 1
        assert proxy.seen == []
        assert s._share_tunnel is None
    finally:
        stop_server(s)
        proxy.sock.close()


def test_messages_cbf_lab_does_not_use_reach_no_one(server):
    """``GuiFormDirtyMessage`` with fresh ids was relayed to every tab and kept for each new
    one; forms, commands, renders, local storage and garbage are dropped as well, and the tab
    that sent them still works."""
    s, port = server
    buffer = s._websock_server._broadcast_buffer

    async def flood() -> int:
        tab = ViserTab(f"ws://127.0.0.1:{port}")
        await tab.open()
        await tab.wait_for("Lesson")
        before = len(buffer.message_from_id)
        for _ in range(200):
            await tab.send({"type": "GuiFormDirtyMessage", "uuid": uuid.uuid4().hex,
                            "dirty": True})
        for kind in ("GuiFormSubmitMessage", "CommandTriggerMessage", "GuiButtonHoldMessage",
                     "GetRenderResponseMessage", "LocalStorageGetItemResponseMessage",
                     "ScenePointerMessage"):
            await tab.send({"type": kind, "uuid": "x"})
        await tab._ws.send(b"\xc1not msgpack")
        await tab._ws.send("a text frame")
        await asyncio.to_thread(wait_until, lambda: gate_of(s).wire.dropped[
            "an oversized or text frame"] == 1, 15.0,
            "the text frame to be dropped")
        await tab.set("Lesson", HumanReplay.title)  # the tab still drives its session
        session = await asyncio.to_thread(sessions_of(s).wait_for_one, 15.0)
        await asyncio.to_thread(wait_until, lambda: session.lesson.id == HumanReplay.id,
                                15.0, "the lesson to open")
        grown = len(buffer.message_from_id) - before
        await tab.close()
        return grown

    grown = asyncio.run(flood())
    dropped = gate_of(s).wire.dropped
    assert dropped["GuiFormDirtyMessage"] == 200
    assert dropped["a malformed frame"] == 1
    for kind in ("GuiFormSubmitMessage", "CommandTriggerMessage", "ScenePointerMessage"):
        assert dropped[kind] == 1
    assert grown < 50  # the lesson's own widgets, not 200 relayed messages


def _start(button: str, size: int, parts: int, name: str = "walk.csv") -> dict:
    return {"type": "FileTransferStartUpload", "source_component_uuid": button,
            "transfer_uuid": uuid.uuid4().hex, "filename": name, "mime_type": "text/csv",
            "part_count": parts, "size_bytes": size}


def test_an_upload_is_refused_on_its_declared_size_and_cut_at_it(server):
    s, port = server

    async def upload() -> tuple[list, int]:
        tab = ViserTab(f"ws://127.0.0.1:{port}")
        await tab.open()
        await tab.wait_for("Lesson")
        await tab.set("Lesson", HumanReplay.title)
        button = (await tab.wait_for(f"Load your own {RECORDING.display}", 90)).uuid
        session = await asyncio.to_thread(sessions_of(s).wait_for_one, 15.0)
        client = s.get_clients()[session.client.client_id]
        huge = _start(button, 2**40, 2**20, "huge.csv")  # declares 1 TB
        await tab.send(huge)
        for i in range(20):  # and sends 20 MB of it anyway
            await tab.send({"type": "FileTransferPart", "source_component_uuid": button,
                            "transfer_uuid": huge["transfer_uuid"], "part_index": i,
                            "content": b"x" * 2**20})
        liar = _start(button, 1000, 4, "liar.csv")  # declares 1000 bytes, sends 4 MB
        await tab.send(liar)
        for i in range(4):
            await tab.send({"type": "FileTransferPart", "source_component_uuid": button,
                            "transfer_uuid": liar["transfer_uuid"], "part_index": i,
                            "content": b"y" * 2**20})
        await asyncio.to_thread(wait_until, lambda: any(
            "huge.csv" in t for t, _ in session.notifier.notifications), 15.0,
            "the refusal to reach the tab")
        await asyncio.to_thread(wait_until, lambda: gate_of(s).wire.dropped[
            "a FileTransferPart of no accepted upload"] >= 23, 15.0, "the parts to be dropped")
        held = sum(len(p) for st in client.gui._current_file_upload_states.values()
                   for p in st["parts"].values())
        notes = list(session.notifier.notifications)
        await tab.close()
        return notes, held

    notes, held = asyncio.run(upload())
    title, message = next((t, m) for t, m in notes if "huge.csv" in t)
    assert "limited to 8 MiB" in message and "1048576.0 MiB" in message
    assert held == 0  # nothing of either file is buffered
    assert gate_of(s).wire.dropped["a FileTransferPart beyond its declared size"] == 1


def test_a_flooding_tab_is_slowed_and_the_others_are_not(server):
    """1500 frames as fast as a client can send them: read at the filter's rate, while
    another tab's message is answered at once."""
    s, port = server

    async def flood() -> tuple[float, float]:
        bad, good = ViserTab(f"ws://127.0.0.1:{port}"), ViserTab(f"ws://127.0.0.1:{port}")
        await bad.open()
        await good.open()
        await bad.wait_for("Lesson")
        await good.wait_for("Lesson")
        t0 = time.monotonic()
        for _ in range(1500):
            await bad.send({"type": "GuiFormDirtyMessage", "uuid": "u", "dirty": True})
        sent = time.monotonic() - t0
        t1 = time.monotonic()
        await good.send({"type": "ShareUrlDisconnect"})  # dropped: counted as soon as read
        await asyncio.to_thread(wait_until, lambda: gate_of(s).wire.dropped[
            "ShareUrlDisconnect"] == 1, 10.0, "the other tab's message")
        other = time.monotonic() - t1
        await bad.close()
        await good.close()
        return sent, other

    _sent, other = asyncio.run(flood())
    assert gate_of(s).wire.dropped["GuiFormDirtyMessage"] < 1500  # not all read yet: paced
    assert other < 2.0


def test_edits_an_element_does_not_accept_are_dropped_and_logged_briefly(server, caplog):
    """viser set any attribute a client named (a label, the callback list) and cast any value:
    a dropdown took a value none of its options, a slider a 60 kB string, and each failing
    callback was printed with its whole value."""
    s, port = server
    big = "9" * 60_000

    async def attack() -> tuple[str, str, object]:
        tab = ViserTab(f"ws://127.0.0.1:{port}")
        await tab.open()
        nav = await tab.wait_for("Lesson")
        session = await asyncio.to_thread(sessions_of(s).wait_for_one, 15.0)
        sliders = [g for g in tab.gui.values() if g.type in ("GuiSliderMessage",
                                                             "GuiNumberMessage")]
        for g in [nav, *sliders]:
            for updates in ({"value": big}, {"value": [big]}, {"value": None},
                            {"label": "pwned"}, {"update_cb": 1}, {"value": 1, "label": "x"}):
                await tab.send({"type": "GuiUpdateMessage", "uuid": g.uuid,
                                "updates": updates})
        await tab.set("Lesson", HumanReplay.title)  # a valid edit still works
        await asyncio.to_thread(wait_until, lambda: session.lesson.id == HumanReplay.id,
                                15.0, "the valid edit")
        handle = s.get_clients()[session.client.client_id].gui._gui_input_handle_from_uuid[
            nav.uuid]
        label = handle._impl.props.label
        await tab.close()
        return label, session.lesson.id, session.notifier.errors

    with caplog.at_level("INFO"):
        label, lesson_id, errors = asyncio.run(attack())
    assert label == "Lesson" and lesson_id == HumanReplay.id and not errors
    assert gate_of(s).wire.dropped["a GuiUpdateMessage its element does not accept"] >= 6
    assert len(caplog.text) < 5000


def test_a_failing_gui_callback_is_logged_in_a_few_lines_a_few_times(caplog):
    from app.ui import client_edits

    client_edits._reports.clear()
    with caplog.at_level("ERROR"):
        for _ in range(50):
            try:
                {}["9" * 1_000_000]
            except KeyError as exc:
                client_edits.report(exc)
    assert len(caplog.records) == client_edits.MAX_REPORTS
    assert len(caplog.text) < 10 * 2000
