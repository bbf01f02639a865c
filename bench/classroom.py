"""A class in headless tabs: N tabs of one lesson against ``cbf-lab serve [--workers N]``.

    python bench/classroom.py [--workers 2] [--lesson phase-plane] [--tabs 20]
                              [--set ghosts=true] [--duration 40] [--seconds 15]
                              [--kill-at 5] [--url ws://HOST:PORT --server-pid PID]

Each tab is a ``bench.viser_client.ViserTab`` driven as a browser drives the page: it sends the
camera message, boots through the page script's ``cbf-bridge`` input when the page has one,
else picks the lesson in the "Lesson" dropdown and types the duration and every ``--set``
value into their controls; a tab whose connection drops reconnects as viser's client does.
Tabs arrive ``--ramp`` seconds apart. Over a window of ``--seconds`` (after ``--settle``) it
prints, per tab and in summary:

* simulation speed: simulated seconds per wall second, from the clock text the session sends
  (target with ``--workers 2``: >= 0.95x on average, >= 0.90x each);
* kB/s received per tab (target <= 150);
* server CPU per tab: the CPU of every server process (workers, their job pools, API, nginx)
  over the window, from /proc, divided by the tabs (target <= 5 % of a core for lessons 1-3,
  <= 12 % for 4-5), and the bench's own CPU, which shares the machine;
* tabs not running within 5 s of connecting;
* with ``--kill-at S``: the busiest worker is killed with SIGKILL S seconds into the window;
  how long until it answers again, how long its tabs took to run again on a live worker,
  and the other tabs' speed meanwhile.

It starts its own server on a free port with a fresh result cache (a class arriving cold),
unless ``--url`` names a running one. Only loopback.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.hosting import procs  # noqa: E402
from bench.viser_client import ViserTab  # noqa: E402

CLOCK = re.compile(r"t = (-?[0-9.]+) s.*?/\s*([0-9.]+) s.*?\b(running|paused|finished|seeking)\b",
                   re.S)
STARTED_WITHIN_S = 5.0
RECONNECT_S = 0.5  # viser's client retries about this often
DRIVE_TIMEOUT_S = 60.0


@dataclass
class Sample:
    wall: float
    t: float
    duration: float
    state: str
    connection: int


@dataclass
class Pupil:
    """One tab of the class: opens a lesson as a browser does, reconnects when dropped.

    ``values``: parameter values to type into the lesson's controls (name -> value);
    ``duration``: the run length those values give, which tells this run's clock from the
    default lesson's one that every new tab shows first."""

    url: str
    origin: str | None
    lesson_id: str
    title: str
    values: dict[str, Any]
    duration: float
    labels: dict[str, str]  # parameter name -> control label
    samples: list[Sample] = field(default_factory=list)
    connected: list[float] = field(default_factory=list)
    started: dict[int, float] = field(default_factory=dict)  # connection -> first running
    bytes_before: int = 0  # received by earlier connections
    tab: ViserTab | None = None
    errors: list[str] = field(default_factory=list)
    driven: set[int] = field(default_factory=set)  # connections whose lesson is set up

    @property
    def received(self) -> int:
        return self.bytes_before + (self.tab.received_bytes if self.tab else 0)

    def _seen(self, g: Any) -> None:
        if not g.content or "t = " not in g.content:
            return
        m = CLOCK.search(g.content)
        if m is None:
            return
        now = time.monotonic()
        conn = len(self.connected) - 1
        s = Sample(now, float(m.group(1)), float(m.group(2)), m.group(3), conn)
        self.samples.append(s)
        if (conn in self.driven and conn not in self.started and s.state == "running"
                and s.t > 0 and abs(s.duration - self.duration) < 0.01):
            self.started[conn] = now

    async def run(self, stop: asyncio.Event, reconnect: bool = True) -> None:
        while not stop.is_set():
            tab = ViserTab(self.url, origin=self.origin)
            tab.on_change = self._seen
            try:
                await tab.open()
            except (OSError, Exception) as err:  # refused while a worker restarts: retry
                self.errors.append(f"connect: {type(err).__name__}")
                await _sleep_or(stop, RECONNECT_S)
                continue
            self.tab = tab
            self.connected.append(time.monotonic())
            try:
                await asyncio.wait_for(self.drive(tab), DRIVE_TIMEOUT_S)
                self.driven.add(len(self.connected) - 1)
            except (TimeoutError, KeyError) as err:
                self.errors.append(f"drive: {type(err).__name__}: {err}")
            except Exception as err:  # the connection dropped while driving
                self.errors.append(f"drive: {type(err).__name__}")
            await _first(stop.wait(), tab.closed.wait())
            self.bytes_before += tab.received_bytes
            self.tab = None
            await tab.close()
            if not reconnect or stop.is_set():
                return
            await _sleep_or(stop, RECONNECT_S)

    async def drive(self, tab: ViserTab) -> None:
        """What a browser and its user do: boot through the page script's bridge when the
        page has one, else choose the lesson and type the values into their controls."""
        conn = len(self.connected) - 1
        # the first clock is drawn once the first lesson is built, controls and all
        await _until(lambda: any(s.connection == conn for s in self.samples) or
                     tab.find("cbf-bridge"), tab, "the first lesson")
        if tab.find("cbf-bridge") is not None:
            await self._boot(tab)
            return
        before = set(tab.gui)
        switched = tab.find("Lesson").value != self.title
        if switched:
            await tab.set("Lesson", self.title)
        for name, value in self.values.items():
            label = self.labels[name]
            # after a switch the lesson's controls are new elements: not the old ones
            await _until(lambda lb=label: _fresh(tab, lb, before) if switched else
                         tab.find(lb) is not None, tab, f"control {label!r}")
            await tab.set(label, value)

    async def _boot(self, tab: ViserTab) -> None:
        query = urlencode({"lesson": self.lesson_id, **{k: _query_value(v)
                                                         for k, v in self.values.items()}})
        await tab.bridge("boot", query=query, width=tab.size[0], height=tab.size[1])
        # as the page script does: say ready for the opening shown, again until it started
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not tab.closed.is_set():
            opened, started = tab.state("data-open"), tab.state("data-started")
            if opened and opened != "0":
                if started == opened:
                    return
                await tab.bridge("ready", open=opened)
            await asyncio.sleep(0.5)


def _query_value(v: Any) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def _fresh(tab: ViserTab, label: str, before: set[str]) -> bool:
    return any(g.label == label and g.uuid not in before for g in tab.gui.values())


async def _until(cond: Any, tab: ViserTab, what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if tab.closed.is_set():
            raise ConnectionError(f"closed while waiting for {what}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} after {timeout:g} s")
        await asyncio.sleep(0.05)


async def _first(*aws: Any) -> None:
    tasks = [asyncio.ensure_future(a) for a in aws]
    _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for t in pending:
        t.cancel()


async def _sleep_or(stop: asyncio.Event, seconds: float) -> None:
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(stop.wait(), seconds)


# -- what a window of samples says ----------------------------------------------------------------
def speed(samples: list[Sample], t0: float, t1: float) -> float:
    """Simulated seconds per wall second while running, over pairs of clock samples inside
    [t0, t1] of one connection (a reconnected tab restarts its clock)."""
    sim = wall = 0.0
    inside = [s for s in samples if t0 <= s.wall <= t1]
    for a, b in zip(inside, inside[1:], strict=False):
        if a.connection == b.connection and a.state == b.state == "running" and b.t >= a.t:
            sim += b.t - a.t
            wall += b.wall - a.wall
    return sim / wall if wall > 0 else 0.0


def start_latency(p: Pupil) -> float | None:
    """Seconds from the first connection to the lesson's run showing on the clock."""
    if not p.connected or 0 not in p.started:
        return None
    return p.started[0] - p.connected[0]


# -- the server -----------------------------------------------------------------------------------
def start_server(workers: int, port: int, env: dict[str, str]) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "app", "serve", "--port", str(port)]
    cmd += ["--workers", str(workers)] if workers > 1 else ["--api-port", "0"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while not procs.answers("127.0.0.1", port, timeout=1.0):
        if proc.poll() is not None or time.monotonic() > deadline:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            raise RuntimeError(f"the server did not start: {err[-2000:]}")
        time.sleep(0.2)
    return proc


def stop_server(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def role(pid: int) -> str:
    """What a server process is, for the CPU breakdown."""
    cmd = _cmdline(pid)
    text = " ".join(cmd)
    if "app.hosting.worker" in text and "ui" in cmd:
        ports = procs.listening_ports([pid])  # a spare learns its port after it started
        return f"ui:{min(ports)}" if ports else "spare"
    if "app.hosting.worker" in text and "api" in cmd:
        return "api"
    if "nginx" in text:
        return "nginx"
    if "spawn_main" in text or "resource_tracker" in text:
        return "job pool"
    return "server"


def ui_workers(server_pid: int) -> dict[int, int]:
    """pid -> private port of each UI worker below the server (empty: one process)."""
    out = {}
    for pid in procs.descendants(server_pid):
        r = role(pid)
        if r.startswith("ui:") and r[3:].isdigit():
            out[pid] = int(r[3:])
    return out


def tree_cpu(root: int) -> dict[int, tuple[str, float]]:
    return {pid: (role(pid), procs.cpu_seconds(pid))
            for pid in [root, *procs.descendants(root)]}


def cpu_by_role(a: dict[int, tuple[str, float]], b: dict[int, tuple[str, float]],
                seconds: float) -> dict[str, float]:
    """Percent of a core per role between two snapshots (processes present in both)."""
    out: dict[str, float] = {}
    for pid, (r, c1) in b.items():
        r, c0 = a.get(pid, (r, 0.0))  # a process started meanwhile: all of it
        name = "ui" if r.startswith("ui:") else r
        out[name] = out.get(name, 0.0) + 100 * (c1 - c0) / seconds
    return out


# -- one class ------------------------------------------------------------------------------------
@dataclass
class Plan:
    lesson_id: str
    tabs: int
    values: dict[str, Any]
    duration: float
    ramp: float
    settle: float
    seconds: float
    kill_at: float | None


def make_plan(args: argparse.Namespace) -> tuple[Plan, Any]:
    import lessons
    from lessons.core.params import ParamSet

    cls = lessons.get_lesson(args.lesson)
    params = ParamSet(cls.PARAMS)
    values = params.parse_assignments(args.set)
    if "duration" in params.by_name and args.lesson != "human-replay" and \
            "duration" not in values:
        values["duration"] = min(args.duration, params.by_name["duration"].max or args.duration)
    values = {"duration": values.pop("duration"), **values} if "duration" in values else values
    planned = cls.planned_duration(ParamSet(cls.PARAMS, values).values)
    start = args.tabs * args.ramp + args.settle
    seconds = max(3.0, min(args.seconds, planned - start - 2.0))
    return Plan(args.lesson, args.tabs, values, planned, args.ramp, args.settle, seconds,
                args.kill_at), cls


def labels_for(cls: Any, names: list[str]) -> dict[str, str]:
    from app.ui.widgets.controls import label_for

    by_name = {p.name: p for p in cls.PARAMS}
    return {n: label_for(by_name[n]) for n in names}


async def run_class(url: str, origin: str, plan: Plan, cls: Any, server_pid: int | None
                    ) -> dict[str, Any]:
    labels = labels_for(cls, list(plan.values))
    pupils = [Pupil(url, origin, plan.lesson_id, cls.title, plan.values, plan.duration, labels)
              for _ in range(plan.tabs)]
    stop = asyncio.Event()
    tasks = []
    t_begin = time.monotonic()
    for p in pupils:
        tasks.append(asyncio.create_task(p.run(stop)))
        await asyncio.sleep(plan.ramp)
    await asyncio.sleep(plan.settle)
    me = os.getpid()
    t0 = time.monotonic()
    cpu0 = tree_cpu(server_pid) if server_pid else {}
    me0 = procs.cpu_seconds(me)
    bytes0 = [p.received for p in pupils]
    placement = _placement(server_pid)
    kill: dict[str, Any] = {}
    if plan.kill_at is not None and server_pid:
        await asyncio.sleep(plan.kill_at)
        kill = await _kill_busiest(server_pid, pupils)
    await asyncio.sleep(max(0.0, t0 + plan.seconds - time.monotonic()))
    t1 = time.monotonic()
    window = t1 - t0
    cpu1 = tree_cpu(server_pid) if server_pid else {}
    me1 = procs.cpu_seconds(me)
    bytes1 = [p.received for p in pupils]
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    rows = []
    for i, p in enumerate(pupils):
        rows.append({"tab": i + 1, "started_s": start_latency(p),
                     "speed": speed(p.samples, t0, t1),
                     "kB_s": (bytes1[i] - bytes0[i]) / window / 1e3,
                     "reconnects": max(0, len(p.connected) - 1), "errors": p.errors[:3]})
    by_role = cpu_by_role(cpu0, cpu1, window) if server_pid else {}
    if kill:
        kill |= _after_kill(pupils, kill, t1)
    return {"lesson": plan.lesson_id, "tabs": plan.tabs, "values": plan.values,
            "window_s": window, "window_from_s": t0 - t_begin, "rows": rows,
            "server_cpu_pct": sum(by_role.values()), "cpu_by_role": by_role,
            "bench_cpu_pct": 100 * (me1 - me0) / window, "placement": placement,
            "kill": kill, "load": os.getloadavg()[0]}


def _placement(server_pid: int | None) -> dict[str, int]:
    """Open websockets per UI worker (its established connections on its port)."""
    if not server_pid:
        return {}
    return {str(port): procs.established(pid, port)
            for pid, port in ui_workers(server_pid).items()}


async def _kill_busiest(server_pid: int, pupils: list[Pupil]) -> dict[str, Any]:
    workers = ui_workers(server_pid)
    if not workers:
        return {"error": "one process: nothing to kill (use --workers 2)"}
    pid, port = max(workers.items(), key=lambda kv: procs.established(kv[0], kv[1]))
    tabs = procs.established(pid, port)
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    back = None
    while time.monotonic() - t_kill < 30:
        if await asyncio.to_thread(procs.answers, "127.0.0.1", port, "/cbf-lab/health", 0.5):
            back = time.monotonic() - t_kill
            break
        await asyncio.sleep(0.05)
    return {"port": port, "tabs": tabs, "at": t_kill, "worker_back_s": back}


def _after_kill(pupils: list[Pupil], kill: dict[str, Any], t1: float) -> dict[str, Any]:
    at = kill["at"]
    again = []
    others = []
    for p in pupils:
        late = [c for c, when in enumerate(p.connected) if when > at]
        if late:
            when = p.started.get(late[0])
            again.append(None if when is None else when - at)
        else:
            others.append(speed(p.samples, at, t1))
    done = [x for x in again if x is not None]
    return {"reconnected": len(again), "running_again_s": done,
            "not_running_again": len(again) - len(done),
            "others_speed_after": statistics.mean(others) if others else None}


# -- report ---------------------------------------------------------------------------------------
def report(doc: dict[str, Any], workers: int) -> str:
    rows = doc["rows"]
    speeds = [r["speed"] for r in rows]
    rates = [r["kB_s"] for r in rows]
    late = [r for r in rows if r["started_s"] is None or r["started_s"] > STARTED_WITHIN_S]
    tabs = doc["tabs"]
    out = [f"lesson {doc['lesson']} x {tabs} tabs, --workers {workers}, values "
           f"{doc['values']}; window {doc['window_s']:.1f} s from "
           f"{doc['window_from_s']:.1f} s after the first tab; load {doc['load']:.1f}",
           f"{'tab':>4} {'started':>8} {'speed':>7} {'kB/s':>8} {'reconn':>6}"]
    for r in rows:
        st = "never" if r["started_s"] is None else f"{r['started_s']:.1f} s"
        out.append(f"{r['tab']:>4} {st:>8} {r['speed']:>6.2f}x {r['kB_s']:>8.1f} "
                   f"{r['reconnects']:>6}" + (f"  {r['errors'][0]}" if r["errors"] else ""))
    out.append(f"speed: mean {statistics.mean(speeds):.2f}x, min {min(speeds):.2f}x "
               f"(target mean >= 0.95x, each >= 0.90x)")
    out.append(f"kB/s per tab: mean {statistics.mean(rates):.0f}, max {max(rates):.0f} "
               f"(target <= 150)")
    if doc["cpu_by_role"]:
        parts = ", ".join(f"{k} {v:.0f}%" for k, v in sorted(doc["cpu_by_role"].items()))
        out.append(f"server CPU: {doc['server_cpu_pct']:.0f}% of a core = "
                   f"{doc['server_cpu_pct'] / tabs:.1f}% per tab ({parts}); target <= 5% "
                   f"(lessons 1-3), <= 12% (4-5)")
        # The job pool computes the class's comparison runs once (the cache shares them), so
        # its share per tab shrinks with the class: what each further tab costs is the rest.
        pool = doc["cpu_by_role"].get("job pool", 0.0)
        out.append(f"  per playing tab without the job pool: "
                   f"{(doc['server_cpu_pct'] - pool) / tabs:.1f}% of a core")
    out.append(f"bench client CPU: {doc['bench_cpu_pct']:.0f}% of a core (same machine)")
    if doc["placement"]:
        out.append("tabs per worker: " + ", ".join(f":{k} {v}"
                                                   for k, v in doc["placement"].items()))
    out.append(f"not running within {STARTED_WITHIN_S:g} s of connecting: {len(late)} of {tabs}")
    k = doc["kill"]
    if k.get("error"):
        out.append(f"kill: {k['error']}")
    elif k:
        back = "never" if k["worker_back_s"] is None else f"{k['worker_back_s']:.2f} s"
        again = k["running_again_s"]
        again_text = (f"median {statistics.median(again):.1f} s, max {max(again):.1f} s"
                      if again else "none")
        other = k["others_speed_after"]
        out.append(f"kill: worker :{k['port']} ({k['tabs']} tabs) SIGKILLed; answering again "
                   f"after {back}; {k['reconnected']} tabs reconnected, running again after "
                   f"{again_text} ({k['not_running_again']} not); other tabs "
                   + ("-" if other is None else f"{other:.2f}x") + " meanwhile")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lesson", default="phase-plane")
    ap.add_argument("--tabs", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter typed into the lesson's control, e.g. ghosts=true")
    ap.add_argument("--duration", type=float, default=40.0,
                    help="run length typed into the duration control (capped at its max)")
    ap.add_argument("--ramp", type=float, default=0.25, help="seconds between arriving tabs")
    ap.add_argument("--settle", type=float, default=5.0)
    ap.add_argument("--seconds", type=float, default=15.0, help="measuring window")
    ap.add_argument("--kill-at", type=float, default=None, metavar="S",
                    help="SIGKILL the busiest worker S seconds into the window")
    ap.add_argument("--url", default=None, help="a running server's ws://HOST:PORT")
    ap.add_argument("--server-pid", type=int, default=None,
                    help="with --url: the server's pid, for its CPU")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args()
    plan, cls = make_plan(args)
    proc = None
    cache = None
    if args.url:
        url, pid = args.url, args.server_pid
    else:
        port = procs.free_port()
        cache = tempfile.TemporaryDirectory(prefix="cbf-lab-bench-cache-")
        env = {**os.environ, "PYTHONPATH": str(ROOT), "CBF_LAB_CACHE": cache.name}
        proc = start_server(args.workers, port, env)
        url, pid = f"ws://127.0.0.1:{port}", proc.pid
    origin = url.replace("ws://", "http://", 1).replace("wss://", "https://", 1).rstrip("/")
    try:
        doc = asyncio.run(run_class(url, origin, plan, cls, pid))
    finally:
        if proc is not None:
            stop_server(proc)
        if cache is not None:
            cache.cleanup()
    print(report(doc, args.workers))
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
