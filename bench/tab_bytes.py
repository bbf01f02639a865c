"""What one tab costs: kB/s received by a headless protocol tab, per lesson, while it plays
and while it is paused, and the server process's CPU share meanwhile (comparison runs execute
in worker processes and are not counted).

    python bench/tab_bytes.py [LESSON ...] [--seconds 8] [--duration 30]

Starts ``cbf-lab``'s UI server in a process of its own, opens one ``ViserTab``
(``bench/viser_client.py``) per lesson in turn, picks the lesson in the Lesson dropdown, sets
its duration long enough to keep playing (lesson 5 plays its whole recording), lets it settle
(first scene, the comparison runs arrive), then counts the bytes received over ``--seconds``
of playing, and again after pressing Pause (with the comparison switched off, so no late
comparison is counted as idle cost). Target (issue 12): <= 150 kB/s per playing tab, every
lesson; a paused tab about nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.viser_client import ViserTab  # noqa: E402

SETTLE_S = 3.0


def start_server() -> tuple[subprocess.Popen, int]:
    code = ("import time; from app.ui.server import build_server; s = build_server(port=0); "
            "print('PORT', s.get_port(), flush=True); time.sleep(86400)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    for line in proc.stdout:  # viser prints a banner first
        if line.startswith("PORT "):
            return proc, int(line.split()[1])
    raise RuntimeError("the UI server did not start")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def clock(tab: ViserTab) -> float:
    text = tab.html('class="cbf-t"') or ""
    m = re.search(r"t = ([0-9.]+) s", text)
    return float(m.group(1)) if m else float("nan")


async def pause(tab: ViserTab) -> None:
    """Press the transport button if it says Pause (a finished run is left finished: it
    should cost as little as a paused one)."""
    for g in tab.gui.values():
        if g.type == "GuiButtonMessage" and g.props.get("label") == "Pause":
            await tab.send({"type": "GuiUpdateMessage", "uuid": g.uuid,
                            "updates": {"value": True}})


async def comparison_shown(tab: ViserTab, timeout: float = 20.0) -> None:
    """Wait (a while) until the comparison runs (whole runs in a worker process) have
    arrived, so their one-off redraw is not counted as the cost of playing."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for g in tab.gui.values():
            if (g.type == "GuiUplotMessage" and "for several" in str(g.props.get("title"))
                    and g.props.get("visible")):
                return
        await asyncio.sleep(0.1)


async def quiet(tab: ViserTab, gap: float = 1.0, timeout: float = 10.0) -> None:
    """Wait until nothing has arrived for ``gap`` seconds (at most ``timeout``)."""
    deadline = time.monotonic() + timeout
    last, since = tab.received_bytes, time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - since < gap:
        await asyncio.sleep(0.1)
        if tab.received_bytes != last:
            last, since = tab.received_bytes, time.monotonic()


async def measure(port: int, pid: int, lesson_id: str, seconds: float, duration: float
                  ) -> tuple[float, float, float, float, float]:
    """(playing kB/s, paused kB/s, simulated seconds per wall second while playing, server
    CPU share of one core while playing, while paused)."""
    import lessons

    cls = lessons.REGISTRY[lesson_id]
    url = f"ws://127.0.0.1:{port}"
    tab = ViserTab(url, origin=f"http://127.0.0.1:{port}")
    await tab.open()
    await tab.wait_for("Lesson")
    if tab.find("Lesson").value != cls.title:
        await tab.set("Lesson", cls.title)
        await asyncio.sleep(1.0)
    if lesson_id != "human-replay":
        label = "duration [s]"
        await tab.wait_for(label, timeout=30)
        await tab.set(label, float(duration))
    await tab.ready()  # as the page script does once the lesson text has rendered
    if cls.compare_signal:
        await comparison_shown(tab)
    await asyncio.sleep(SETTLE_S)
    b0, c0, w0, u0 = tab.received_bytes, clock(tab), time.monotonic(), cpu_s(pid)
    await asyncio.sleep(seconds)
    b1, c1, w1, u1 = tab.received_bytes, clock(tab), time.monotonic(), cpu_s(pid)
    playing = (b1 - b0) / (w1 - w0) / 1e3
    speed = (c1 - c0) / (w1 - w0)
    cpu_playing = (u1 - u0) / (w1 - w0)
    await pause(tab)
    compare = next((g for g in tab.gui.values() if g.type == "GuiCheckboxMessage"
                    and str(g.props.get("label", "")).startswith("Compare")), None)
    if compare is not None:  # no comparison may arrive while the idle cost is measured
        await tab.send({"type": "GuiUpdateMessage", "uuid": compare.uuid,
                        "updates": {"value": False}})
    await quiet(tab)  # what pausing sends (the last frame, chart and read-outs) has left
    b2, w2, u2 = tab.received_bytes, time.monotonic(), cpu_s(pid)
    await asyncio.sleep(seconds / 2)
    w3 = time.monotonic()
    paused = (tab.received_bytes - b2) / (w3 - w2) / 1e3
    cpu_paused = (cpu_s(pid) - u2) / (w3 - w2)
    await tab.close()
    return playing, paused, speed, cpu_playing, cpu_paused


def main() -> None:
    import lessons

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lessons", nargs="*", default=list(lessons.REGISTRY))
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--duration", type=float, default=30.0)
    args = ap.parse_args()
    proc, port = start_server()
    try:
        print(f"{'lesson':<14} {'playing kB/s':>13} {'paused kB/s':>12} {'sim speed':>10} "
              f"{'CPU playing':>12} {'CPU paused':>11}")
        for lid in args.lessons:
            playing, paused, speed, cpu, idle = asyncio.run(
                measure(port, proc.pid, lid, args.seconds, args.duration))
            print(f"{lid:<14} {playing:>13.1f} {paused:>12.2f} {speed:>9.2f}× "
                  f"{100 * cpu:>11.0f}% {100 * idle:>10.1f}%", flush=True)
    finally:
        proc.terminate()
        proc.wait(10)


if __name__ == "__main__":
    main()
