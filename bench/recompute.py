"""How long an edit after a finished run takes to show: the recompute of issue 11.

    python bench/recompute.py [LESSON ...]

For each lesson, one headless protocol tab (``bench/viser_client.py``) on an in-process UI
server plays the default run to its end (at 4×), then γ is changed as the slider would; the
time from the edit until the recomputed run is complete on the server (its last frame then
leaves within one frame, 33 ms) is printed, with the length of the run. Target: within 1 s
for lessons 1-3. The machine's load shows in these numbers; compare within one run.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lessons  # noqa: E402
from app.ui.server import build_server, sessions_of, stop_server  # noqa: E402
from bench.viser_client import ViserTab  # noqa: E402


async def measure(port: int, lesson_id: str) -> tuple[float, float]:
    """(seconds from the edit until the recomputed run is complete, simulated seconds)."""
    tab = ViserTab(f"ws://127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}")
    await tab.open()
    await tab.wait_for("Lesson")
    await asyncio.sleep(0.5)
    session = sessions_of(SERVER).wait_for(1)[-1]
    session.open_lesson(lesson_id)
    with session.lock:
        session.playback.start()
        session.set_speed(4.0)
        if session.panels.compare is not None:
            session.panels.compare.value = False  # no comparison runs competing for the CPU
    while not (session.lesson.done and session.playback.seeking is None):
        await asyncio.sleep(0.05)
    L = session.lesson
    gamma = L.params.by_name["gamma"]
    new = min(float(gamma.max), 2.0 * float(L.p["gamma"]))
    t0 = time.perf_counter()
    session.apply({"gamma": new})
    while session.playback.seeking is not None:
        await asyncio.sleep(0.005)
    took = time.perf_counter() - t0
    await tab.close()
    return took, float(L.duration)


def main() -> None:
    global SERVER
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lessons", nargs="*", default=list(lessons.REGISTRY))
    args = ap.parse_args()
    SERVER = build_server(port=0, start_after=0.0)
    try:
        print(f"{'lesson':<14} {'edit -> recomputed':>19} {'run':>7}")
        for lid in args.lessons:
            took, run = asyncio.run(measure(SERVER.get_port(), lid))
            print(f"{lid:<14} {took:>17.2f} s {run:>5.1f} s", flush=True)
    finally:
        stop_server(SERVER)


SERVER = None
if __name__ == "__main__":
    main()
