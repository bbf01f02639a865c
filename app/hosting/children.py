"""The processes of a class and the commands that start them: what the teacher asked for
(``ClassConfig``), one ``Child`` per supervised process, and ``Launcher``, which turns them into
command lines and addresses (private loopback ports behind nginx)."""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from typing import Any

from ..web.class_password import ENV as PASSWORD_ENV
from ..web.class_password import TOKEN_ENV
from . import procs
from .nginx_conf import Site, address
from .worker import ENV_SUPERVISOR

LOOPBACK = "127.0.0.1"


@dataclass(frozen=True)
class ClassConfig:
    """What the teacher asked for (``cbf-lab serve`` options)."""

    host: str = "127.0.0.1"
    port: int = 8080
    workers: int = 2
    api_port: int = 8000  # used with nginx=False; behind nginx the API is private
    allowed_origins: tuple[str, ...] = ()
    nginx: bool = True
    nginx_binary: str | None = None
    password_token: str = ""  # the class password's token (never the password itself)

    @property
    def link_host(self) -> str:
        return LOOPBACK if self.host in ("", "0.0.0.0", "::") else self.host

    @property
    def public_url(self) -> str:
        return f"http://{address(self.link_host, self.port)}"


@dataclass
class Child:
    """One supervised process and what it serves."""

    name: str
    role: str  # "ui" or "api"
    host: str
    port: int
    proc: subprocess.Popen | None = None
    started: float = 0.0
    young_deaths: int = 0
    not_before: float = 0.0  # back-off: not restarted before this time
    last_ok: float = 0.0
    restarts: int = 0

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def health_path(self) -> str:
        return "/cbf-lab/health" if self.role == "ui" else "/api/health"


@dataclass
class Launcher:
    """Command lines, addresses and process starts for one class."""

    config: ClassConfig
    env: dict[str, str]

    def _common(self) -> list[str]:
        c = self.config
        out = []
        if c.nginx:
            out += ["--public-host", c.host, "--public-port", str(c.port)]
        for o in c.allowed_origins:
            out += ["--allowed-origin", o]
        return out

    def api_url(self) -> str:
        c = self.config
        if c.nginx:
            return c.public_url
        return f"http://{address(c.link_host, c.api_port)}"

    def ui_argv(self, host: str, port: str) -> list[str]:
        jobs_each = max(1, (os.cpu_count() or 1) // self.config.workers)
        return [*procs.WORKER, "ui", "--host", host,
                "--port", port, "--api-url", self.api_url(), "--jobs", str(jobs_each),
                *self._common()]

    def argv(self, child: Child) -> list[str]:
        if child.role == "ui":
            return self.ui_argv(child.host, str(child.port))
        return [*procs.WORKER, "api", "--host", child.host,
                "--port", str(child.port), *self._common()]

    def popen(self, argv: list[str], stdin: Any = subprocess.DEVNULL) -> subprocess.Popen:
        """A child in its own session: a Ctrl-C in the terminal reaches the supervisor alone,
        which then stops the children in order instead of racing them. Their stdout (viser's
        banner naming a private port) is dropped; their logs go to stderr."""
        env = {**self.env, ENV_SUPERVISOR: str(os.getpid())}
        env.pop(PASSWORD_ENV, None)  # the workers get the token alone
        if self.config.password_token:
            env[TOKEN_ENV] = self.config.password_token
        return subprocess.Popen(argv, env=env,
                                stdin=stdin, stdout=subprocess.DEVNULL,
                                start_new_session=True)

    def plan(self) -> list[Child]:
        """Every child with its address (private loopback ports behind nginx)."""
        c = self.config
        if c.workers < 1:
            raise ValueError("--workers must be at least 1")
        if c.nginx:
            procs.check_bindable(c.host, c.port)
            children = [Child(f"ui-{i + 1}", "ui", LOOPBACK, procs.free_port(LOOPBACK))
                        for i in range(c.workers)]
            children.append(Child("api", "api", LOOPBACK, procs.free_port(LOOPBACK)))
        else:
            children = [Child(f"ui-{i + 1}", "ui", c.host, c.port + i)
                        for i in range(c.workers)]
            children.append(Child("api", "api", c.host, c.api_port))
            for child in children:
                procs.check_bindable(child.host, child.port)
        return children

    def site(self, children: list[Child]) -> Site:
        c = self.config
        return Site(listen=address(c.host, c.port),
                    ui=tuple(address(ch.host, ch.port) for ch in children if ch.role == "ui"),
                    api=tuple(address(ch.host, ch.port) for ch in children
                              if ch.role == "api"))
