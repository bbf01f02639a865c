"""What a running ``cbf-lab serve`` writes to its log while it is used and attacked: one line
per refused origin (with the option that lifts it), nothing per page load or closed tab, and
nothing that grows with what a hostile client sends."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import websockets

from app.hosting import procs
from bench.viser_client import SUBPROTOCOL, ViserTab
from tests.waiting import wait_until

ROOT = Path(__file__).resolve().parents[1]


def test_the_log_says_what_matters_once_and_nothing_per_page_or_tab(tmp_path):
    ui, api = procs.free_port(), procs.free_port()
    log = tmp_path / "serve.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--port", str(ui),
                                 "--api-port", str(api)], stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        wait_until(lambda: procs.answers("127.0.0.1", ui), 60, "the server to answer")
        for _ in range(5):  # page loads and probes
            assert httpx.get(f"http://127.0.0.1:{ui}/").status_code == 200
            assert httpx.get(f"http://127.0.0.1:{ui}/cbf-lab/health").status_code == 200

        async def visit() -> None:
            for _ in range(3):  # a foreign page, three times: refused, told once
                try:
                    async with websockets.connect(
                            f"ws://127.0.0.1:{ui}", subprotocols=[SUBPROTOCOL],
                            additional_headers={"Origin": "http://evil.example"}):
                        pass
                except websockets.exceptions.InvalidStatus as err:
                    assert err.response.status_code == 403
            for _ in range(2):  # tabs that open, run a moment and close
                tab = ViserTab(f"ws://127.0.0.1:{ui}", origin=f"http://127.0.0.1:{ui}")
                await tab.open()
                await tab.wait_for("Lesson", 60)
                await asyncio.sleep(1.0)
                await tab.close()
            tab = ViserTab(f"ws://127.0.0.1:{ui}")
            await tab.open()
            await tab.wait_for("Lesson", 60)
            for _ in range(200):  # a hostile tab: messages CBF Lab does not take
                await tab.send({"type": "GuiFormDirtyMessage", "uuid": "x" * 1000})
                await tab.send({"type": "GuiUpdateMessage", "uuid": tab.find("Lesson").uuid,
                                "updates": {"value": "y" * 30_000}})
            await tab.close()

        asyncio.run(visit())
        for _ in range(3):
            r = httpx.post(f"http://127.0.0.1:{api}/api/lessons/phase-plane/runs",
                           json={}, headers={"Origin": "http://evil.example"})
            assert r.status_code == 403
        time.sleep(1.0)  # what the server logs about the closed tabs is written by now
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    text = log.read_text()
    assert "connection rejected" not in text
    assert "closed connection" not in text and "Traceback" not in text
    assert text.count("'http://evil.example'") == 1
    assert "--allowed-origin http://evil.example" in text
    assert len(text) < 4000, text[-2000:]
