"""Ports, health probes and process trees: what the supervisor (and the hosting tests) need to
know about the processes and sockets of a running class, from the standard library and /proc.
"""

from __future__ import annotations

import contextlib
import http.client
import os
import signal
import socket
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

# How the supervisor starts its children: ``-P`` keeps the current folder off sys.path, so a
# class started from a folder that has an ``app/`` of its own still runs the installed one.
WORKER = (sys.executable, "-P", "-m", "app.hosting.worker")


def free_port(host: str = "127.0.0.1") -> int:
    """A port nobody listens on now (the kernel's pick), for a private worker."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def check_bindable(host: str, port: int) -> None:
    """Raise OSError naming the address when ``host:port`` cannot be listened on, before
    starting anything that would fail on it later and less clearly."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host.strip("[]"), port))
        except OSError as err:
            raise OSError(err.errno, f"cannot serve on {host}:{port}: {err.strerror}") from None


def answers(host: str, port: int, path: str = "/cbf-lab/health", timeout: float = 1.0) -> bool:
    """Whether ``GET path`` answers 200 within ``timeout``: a UI worker's health probe by
    default, ``/api/health`` for the API."""
    conn = http.client.HTTPConnection(host.strip("[]"), port, timeout=timeout)
    try:
        conn.request("GET", path)
        return conn.getresponse().status == 200
    except (OSError, http.client.HTTPException):
        return False
    finally:
        conn.close()


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()  # after the command name, which may hold spaces


def parent_of(pid: int) -> int | None:
    fields = _stat(pid)
    return int(fields[1]) if fields else None


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children, ...), from /proc."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (ppid := parent_of(int(entry.name))) is not None:
            children.setdefault(ppid, []).append(int(entry.name))
    out: list[int] = []
    todo = [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU of one process so far (0 when it is gone)."""
    fields = _stat(pid)
    if not fields:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def alive(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    fields = _stat(pid)
    return fields is not None and fields[0] != "Z"


def kill_all(pids: Iterable[int], sig: int = signal.SIGKILL) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, sig)


def wait_gone(pids: Iterable[int], timeout: float) -> list[int]:
    """Wait until none of ``pids`` is alive; returns those still alive at the deadline."""
    left = list(pids)
    deadline = time.monotonic() + timeout
    while left and time.monotonic() < deadline:
        left = [p for p in left if alive(p)]
        if left:
            time.sleep(0.05)
    return [p for p in left if alive(p)]


def _socket_inodes(pid: int) -> set[str]:
    inodes: set[str] = set()
    with contextlib.suppress(OSError):
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
    return inodes


def _tcp_rows(pid: int) -> Iterator[tuple[int, str, str]]:
    """(local port, state, inode) of every TCP socket in ``pid``'s network namespace."""
    for table in (f"/proc/{pid}/net/tcp", f"/proc/{pid}/net/tcp6"):
        with contextlib.suppress(OSError):
            for line in Path(table).read_text().splitlines()[1:]:
                cols = line.split()
                if len(cols) > 9:
                    yield int(cols[1].rsplit(":", 1)[1], 16), cols[3], cols[9]


LISTEN, ESTABLISHED = "0A", "01"


def listening_ports(pids: Iterable[int]) -> set[int]:
    """TCP ports on which any of ``pids`` holds a listening socket."""
    ports: set[int] = set()
    for pid in pids:
        inodes = _socket_inodes(pid)
        ports |= {port for port, state, inode in _tcp_rows(pid)
                  if state == LISTEN and inode in inodes}
    return ports


def established(pid: int, port: int) -> int:
    """Open connections ``pid`` has accepted on its ``port``: a UI worker's tabs (through
    nginx each tab is one connection from nginx to the worker)."""
    inodes = _socket_inodes(pid)
    return sum(1 for p, state, inode in _tcp_rows(pid)
               if p == port and state == ESTABLISHED and inode in inodes)
