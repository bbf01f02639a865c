"""The REST API under work: health latency while runs execute, and memory after many runs.

    python bench/api_load.py [--runs 200] [--seconds 20]

Starts ``cbf-lab``'s API in a process of its own (as ``serve`` does) and measures:
1. ``/api/health`` latency (median, p99, max) polled every 20 ms while two long runs of the
   heaviest lesson execute (target p99 <= 50 ms: runs execute in worker processes);
2. the server's resident memory before and after ``--runs`` large JSON runs (phase plane,
   ``--seconds`` of simulated time each, answers streamed and discarded; target: within
   50 MiB of the start).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def start_server() -> tuple[subprocess.Popen, str]:
    code = ("import time; from app.api import start_api; a = start_api(port=0); "
            "print(a.port, flush=True); time.sleep(86400)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            text=True)
    return proc, f"http://127.0.0.1:{int(proc.stdout.readline())}"


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS"):
            return int(line.split()[1]) / 1024
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def health_during_runs(url: str) -> list[float]:
    body = {"params": {"duration": 20.0}}
    runs = [threading.Thread(target=lambda: httpx.post(
        f"{url}/api/lessons/human-replay/runs", json=body, timeout=600)) for _ in range(2)]
    for t in runs:
        t.start()
    time.sleep(0.3)
    latencies = []
    with httpx.Client(timeout=10) as client:
        while any(t.is_alive() for t in runs):
            t0 = time.perf_counter()
            client.get(f"{url}/api/health")
            latencies.append(1000 * (time.perf_counter() - t0))
            time.sleep(0.02)
    return latencies


def large_runs(url: str, n: int, seconds: float) -> int:
    total = 0
    for _ in range(n):
        with httpx.stream("POST", f"{url}/api/lessons/phase-plane/runs", timeout=600,
                          json={"params": {"duration": seconds}}) as r:
            for chunk in r.iter_bytes():
                total += len(chunk)
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    proc, url = start_server()
    try:
        httpx.post(f"{url}/api/lessons/phase-plane/runs", json={"params": {"duration": 0.1}},
                   timeout=120)  # workers started
        cpu0, t0 = cpu_s(proc.pid), time.perf_counter()
        lat = sorted(health_during_runs(url))
        busy = (cpu_s(proc.pid) - cpu0) / (time.perf_counter() - t0)
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
        print(f"/api/health during two runs: {len(lat)} polls, median "
              f"{statistics.median(lat):.1f} ms, p99 {p99:.1f} ms, max {lat[-1]:.1f} ms "
              f"(target p99 <= 50 ms); the server process itself used {100 * busy:.0f}% of "
              f"a core meanwhile, os.getloadavg() = {os.getloadavg()[0]:.1f}")
        before = rss_mib(proc.pid)
        t0 = time.perf_counter()
        size = large_runs(url, args.runs, args.seconds)
        after = rss_mib(proc.pid)
        print(f"{args.runs} runs of {args.seconds:g} s, {size / 2**20:.0f} MiB streamed in "
              f"{time.perf_counter() - t0:.0f} s: server RSS {before:.0f} -> {after:.0f} MiB "
              f"({after - before:+.1f} MiB; target within 50 MiB)")
    finally:
        proc.kill()


if __name__ == "__main__":
    main()
