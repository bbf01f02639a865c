"""Debian's nginx, run unprivileged from a folder of ours.

``nginx -p DIR -c DIR/nginx.conf -e DIR/error.log -g 'daemon off;'`` with every file it
writes inside DIR (``nginx_conf.standalone_conf``), so it needs no root, touches nothing in
/etc or /var, and leaves nothing behind when DIR is deleted. It stays in the foreground as
the supervisor's child and is started through ``app.hosting.worker exec`` so that it dies
with the supervisor. Run as root, nginx's own workers drop to ``nobody``; DIR is then made
readable to them.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

from . import procs
from .nginx_conf import Site, standalone_conf

INSTALL_HINT = ("nginx is needed for --workers > 1: install it as root with "
                "`apt-get install -y nginx` (Debian/Ubuntu), or use --workers 1")


class NginxError(RuntimeError):
    """nginx is missing, refuses its configuration, or did not start."""


ENV_NGINX = "CBF_LAB_NGINX"  # an nginx binary elsewhere (default: nginx on PATH, /usr/sbin)


def find_nginx() -> str | None:
    if ENV_NGINX in os.environ:
        named = os.environ[ENV_NGINX]
        return named if os.access(named, os.X_OK) else None
    found = shutil.which("nginx")
    if found:
        return found
    for path in ("/usr/sbin/nginx", "/usr/local/sbin/nginx"):
        if os.access(path, os.X_OK):
            return path
    return None


PREFIX = "cbf-lab-nginx-"


def remove_stale(root: Path | None = None) -> list[Path]:
    """Delete the folders of supervisors that are gone (killed before they could clean up:
    a folder is named after its supervisor's pid). Returns what was deleted."""
    root = root or Path(tempfile.gettempdir())
    gone = []
    for d in root.glob(f"{PREFIX}*-*"):
        pid = d.name[len(PREFIX):].split("-", 1)[0]
        with contextlib.suppress(OSError):
            if pid.isdigit() and d.stat().st_uid == os.getuid() and \
                    not Path(f"/proc/{pid}").exists():
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d)
    return gone


class Nginx:
    """One nginx serving ``site`` from its own temporary folder."""

    def __init__(self, site: Site, binary: str | None = None, env: dict | None = None) -> None:
        self.binary = binary or find_nginx()
        if self.binary is None:
            raise NginxError(INSTALL_HINT)
        self.site = site
        self.env = env
        remove_stale()
        self.dir = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-"))
        if os.geteuid() == 0:
            self.dir.chmod(0o755)  # nginx's workers run as nobody and must reach DIR
        self.conf = self.dir / "nginx.conf"
        self.proc: subprocess.Popen | None = None
        self._write()

    def _write(self) -> None:
        tmp = self.conf.with_suffix(".tmp")
        tmp.write_text(standalone_conf(self.site, self.dir))
        os.replace(tmp, self.conf)

    def _args(self, *extra: str) -> list[str]:
        assert self.binary is not None
        return [self.binary, "-p", str(self.dir), "-c", str(self.conf),
                "-e", str(self.dir / "error.log"), *extra]

    def check(self) -> None:
        """``nginx -t``: raise NginxError with nginx's own words on a bad configuration."""
        r = subprocess.run(self._args("-t", "-q"), capture_output=True, text=True, timeout=30)
        if r.returncode != 0:
            raise NginxError(f"nginx refused its configuration: {r.stderr.strip()}")

    def start(self) -> None:
        self.check()
        argv = [*procs.WORKER, "exec", "--",
                *self._args("-g", "daemon off;")]
        self.proc = subprocess.Popen(argv, env=self.env, start_new_session=True,
                                     stdin=subprocess.DEVNULL)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def log_tail(self, lines: int = 5) -> str:
        with contextlib.suppress(OSError):
            text = (self.dir / "error.log").read_text(errors="replace")
            return "\n".join(text.strip().splitlines()[-lines:])
        return ""

    def reconfigure(self, site: Site) -> None:
        """New upstreams (a worker moved port): rewrite and reload without dropping tabs."""
        self.site = site
        self._write()
        if self.alive():
            assert self.proc is not None
            self.check()
            self.proc.send_signal(signal.SIGHUP)

    def stop(self, timeout: float = 5.0) -> None:
        """Fast shutdown (SIGTERM: open websockets are closed, the port freed at once)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)
