"""``cbf-lab serve --workers N``: N UI worker processes and the REST API behind one port.

The supervisor is the process the teacher started. It holds no port itself:

1. it starts the API and N UI workers (``app.hosting.worker``), each on a private loopback
   port, and waits until each answers its health probe;
2. it starts nginx on the public ``--port`` (``app.hosting.proxy``), which spreads tabs over
   the workers and sends ``/api/`` to the API;
3. it watches: a child that exits is started again (a UI worker from a spare that has already
   imported everything, so it serves again within a second; meanwhile nginx sends new tabs to
   the live workers and the dead worker's tabs reconnect to them); a UI worker that stops
   answering its probe for ``HUNG_AFTER_S`` is killed and replaced; a child that keeps dying
   young is restarted with growing pauses instead of in a tight loop;
4. on Ctrl-C, SIGTERM or SIGHUP it stops nginx first (the public port is free at once), then
   every child, and kills whatever is left of the process tree, so no process or port stays.

With ``nginx=False`` (``--no-nginx``: a worker host behind an nginx on another machine, see
``deploy/``) the UI workers listen on ``--host`` at ``--port``, ``--port``+1, ... and the API on
``--api-port``, and nothing else changes.

The supervisor starts no threads: children are started from its main thread, which is what
``PR_SET_PDEATHSIG`` in the children watches.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from . import procs
from .children import LOOPBACK, Child, ClassConfig, Launcher
from .nginx_conf import Site, address
from .proxy import Nginx, NginxError
from .worker import EXIT_PORT_TAKEN

log = logging.getLogger(__name__)

START_TIMEOUT_S = 90.0  # a fresh worker imports numpy, pinocchio and viser: seconds on 2 vCPU
POLL_S = 0.1
PROBE_EVERY_S = 5.0
HUNG_AFTER_S = 60.0
YOUNG_S = 10.0  # a child that dies younger than this counts towards a back-off
MAX_BACKOFF_S = 30.0
STOP_GRACE_S = 6.0
# A new spare starts once every worker has served this long: not during the burst of work
# right after a restart (the dropped tabs' sessions being rebuilt), which it would slow.
SPARE_AFTER_S = 20.0
PR_SET_CHILD_SUBREAPER = 36


class Stop(Exception):
    """Raised in the main thread by a stop signal."""


@dataclass
class Supervisor:
    config: ClassConfig
    env: dict[str, str] = field(default_factory=lambda: dict(os.environ))
    children: list[Child] = field(default_factory=list)
    launch: Launcher = field(init=False)
    nginx: Nginx | None = None
    spare: subprocess.Popen | None = None
    _stopping: bool = False
    _nginx_not_before: float = 0.0
    _subreaper: bool = False

    def __post_init__(self) -> None:
        self.launch = Launcher(self.config, self.env)

    # -- starting -----------------------------------------------------------------------------
    def plan(self) -> None:
        self.children = self.launch.plan()

    def site(self) -> Site:
        return self.launch.site(self.children)

    def _start(self, child: Child, now: float) -> None:
        child.proc = self.launch.popen(self.launch.argv(child))
        child.started = child.last_ok = now

    def _start_spare(self) -> None:
        if self.spare is None or self.spare.poll() is not None:
            host = LOOPBACK if self.config.nginx else self.config.host
            self.spare = self.launch.popen(self.launch.ui_argv(host, "-"),
                                           stdin=subprocess.PIPE)

    def _use_spare(self, child: Child, now: float) -> bool:
        """Hand the spare ``child``'s port; False when no spare is ready."""
        spare, self.spare = self.spare, None
        if spare is None or spare.poll() is not None or spare.stdin is None:
            return False
        try:
            spare.stdin.write(f"{child.port}\n".encode())
            spare.stdin.close()
        except OSError:
            spare.kill()
            return False
        child.proc = spare
        child.started = child.last_ok = now
        return True

    def start(self) -> None:
        """Everything up and answering, nginx last; raises on failure (``stop`` cleans up)."""
        self.plan()
        if self.config.nginx:
            self.nginx = Nginx(self.site(), self.config.nginx_binary, env=self.env)
        with contextlib.suppress(OSError, AttributeError):  # orphans of children come here
            self._subreaper = ctypes.CDLL(None).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
        now = time.monotonic()
        for child in self.children:
            self._start(child, now)
        self._wait_ready(self.children)
        self._start_spare()
        if self.nginx is not None:
            self.nginx.start()
            self._wait_nginx()

    def _wait_ready(self, children: Sequence[Child]) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        waiting = list(children)
        while waiting:
            for child in list(waiting):
                if not child.running():
                    code = child.proc.returncode if child.proc else None
                    raise RuntimeError(f"{child.name} exited with status {code} while starting")
                if procs.answers(child.host, child.port, child.health_path(), timeout=1.0):
                    waiting.remove(child)
            if waiting and time.monotonic() > deadline:
                names = ", ".join(ch.name for ch in waiting)
                raise RuntimeError(f"{names} did not answer within {START_TIMEOUT_S:.0f} s")
            if waiting:
                time.sleep(0.2)

    def _wait_nginx(self) -> None:
        assert self.nginx is not None
        c = self.config
        deadline = time.monotonic() + 10.0
        while not procs.answers(c.link_host, c.port, timeout=1.0):
            if not self.nginx.alive() or time.monotonic() > deadline:
                raise NginxError(f"nginx did not start on {c.host}:{c.port}: "
                                 f"{self.nginx.log_tail()}")
            time.sleep(0.1)

    # -- watching -----------------------------------------------------------------------------
    def watch_once(self, now: float, probe: bool) -> None:
        """One round: restart what died, replace what hangs, keep a spare and nginx."""
        for child in self.children:
            if child.running():
                if probe and child.role == "ui":
                    self._probe(child, now)
                continue
            if child.proc is not None:
                self._died(child, now)
            if now >= child.not_before:
                self._restart(child, now)
        if self.nginx is not None and not self.nginx.alive() and now >= self._nginx_not_before:
            log.warning("nginx exited (%s); starting it again", self.nginx.log_tail(2))
            try:
                self.nginx.start()
            except NginxError as err:
                log.error("%s; next try in %.0f s", err, MAX_BACKOFF_S)
                self._nginx_not_before = now + MAX_BACKOFF_S
        if all(ch.running() and now - ch.started > SPARE_AFTER_S for ch in self.children):
            self._start_spare()  # not while a replacement is still warming up
        if probe and self._subreaper:
            self._reap_orphans()

    def _reap_orphans(self) -> None:
        """A killed worker's job processes are orphans that this subreaper adopts; once they
        exit (they watch their parent) they stay zombies until collected. Collect every
        exited child that is not one this supervisor started (those ``poll`` collects, with
        their exit status)."""
        me = os.getpid()
        ours = {p.pid for p in (*(ch.proc for ch in self.children), self.spare,
                                self.nginx.proc if self.nginx else None) if p is not None}
        for pid in procs.descendants(me):
            if pid not in ours and procs.parent_of(pid) == me and not procs.alive(pid):
                with contextlib.suppress(ChildProcessError):
                    os.waitpid(pid, os.WNOHANG)

    def _probe(self, child: Child, now: float) -> None:
        if procs.answers(child.host, child.port, child.health_path(), timeout=0.5):
            child.last_ok = now
        elif now - child.last_ok > HUNG_AFTER_S:
            log.warning("%s has not answered for %.0f s; replacing it", child.name,
                        now - child.last_ok)
            assert child.proc is not None
            child.proc.kill()
            child.proc.wait()

    def _died(self, child: Child, now: float) -> None:
        assert child.proc is not None
        code = child.proc.returncode
        log.warning("%s (pid %d) exited with status %s; restarting", child.name,
                    child.proc.pid, code)
        if code == EXIT_PORT_TAKEN and self.config.nginx:
            child.port = procs.free_port(LOOPBACK)
            if self.nginx is not None:
                self.nginx.reconfigure(self.site())
        young = now - child.started < YOUNG_S
        child.young_deaths = child.young_deaths + 1 if young else 0
        if child.young_deaths >= 3:
            pause = min(MAX_BACKOFF_S, 2.0 ** (child.young_deaths - 2))
            log.warning("%s keeps exiting; next try in %.0f s", child.name, pause)
            child.not_before = now + pause
        child.proc = None

    def _restart(self, child: Child, now: float) -> None:
        child.restarts += 1
        if not (child.role == "ui" and self._use_spare(child, now)):
            self._start(child, now)

    def run(self) -> None:
        """Watch until a stop signal."""
        last_probe = time.monotonic()
        while not self._stopping:
            now = time.monotonic()
            probe = now - last_probe >= PROBE_EVERY_S
            if probe:
                last_probe = now
            try:
                self.watch_once(now, probe)
                time.sleep(POLL_S)
            except Stop:
                break

    # -- stopping -----------------------------------------------------------------------------
    def install_signals(self) -> None:
        def stop(signum: int, frame: Any) -> None:
            if not self._stopping:
                self._stopping = True
                raise Stop

        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, stop)

    def stop(self) -> None:
        """nginx first, then every child; whatever is left of the tree is killed."""
        self._stopping = True
        with contextlib.suppress(Stop):
            tree = self._tree()
            if self.nginx is not None:
                self.nginx.stop()
            running = [ch.proc for ch in self.children if ch.running()]
            if self.spare is not None and self.spare.poll() is None:
                running.append(self.spare)
            for p in running:
                with contextlib.suppress(ProcessLookupError):
                    p.terminate()
            deadline = time.monotonic() + STOP_GRACE_S
            for p in running:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(max(0.0, deadline - time.monotonic()))
            tree = sorted(set(tree) | set(self._tree()))
            procs.kill_all(p for p in tree if procs.alive(p))
            procs.wait_gone(tree, 3.0)
            for p in running:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(1.0)
            if self._subreaper:
                self._reap()
            if self.nginx is not None:
                self.nginx.remove()

    def _tree(self) -> list[int]:
        """Every process this supervisor is responsible for: as the subreaper of its
        children, everything below it; otherwise (not Linux) its children's subtrees."""
        if self._subreaper:
            return procs.descendants(os.getpid())
        tops = [ch.proc for ch in self.children if ch.proc is not None]
        tops += [p for p in (self.spare, self.nginx.proc if self.nginx else None) if p]
        return [pid for p in tops for pid in (p.pid, *procs.descendants(p.pid))]

    @staticmethod
    def _reap() -> None:
        """Collect adopted orphans (this process is their subreaper)."""
        with contextlib.suppress(ChildProcessError):
            while os.waitpid(-1, os.WNOHANG)[0] > 0:
                pass


def serve_class(config: ClassConfig) -> int:
    """Run a class until Ctrl-C; the CLI's ``serve --workers N``. Returns an exit status."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    sup = Supervisor(config)
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM,
                                                      signal.SIGHUP)}
    sup.install_signals()
    try:
        try:
            sup.start()
        except Stop:
            return 0
        except (RuntimeError, OSError, ValueError) as err:  # NginxError is a RuntimeError
            print(f"cbf-lab: {err}", file=sys.stderr)
            return 2
        c = config
        where = (f"http://{address(c.host, c.port)}" if c.nginx else
                 ", ".join(f"http://{address(ch.host, ch.port)}" for ch in sup.children
                           if ch.role == "ui"))
        api = f"{c.public_url}/api/ (docs {c.public_url}/docs)" if c.nginx else \
            f"{sup.launch.api_url()}/docs"
        print(f"CBF Lab: {c.workers} workers at {where}  API: {api}  (Ctrl-C to stop)",
              flush=True)
        sup.run()
        print("\nstopping CBF Lab", flush=True)
        return 0
    finally:
        sup.stop()
        for sig, handler in before.items():
            signal.signal(sig, handler)
