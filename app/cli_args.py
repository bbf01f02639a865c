"""Argument types of the command line that say what is wrong in the user's terms (argparse
prints the message and exits with its usage error, status 2)."""

from __future__ import annotations

import argparse
import os

MAX_WORKERS = 64  # parallel processes for a sweep: far above any useful count on one machine


def port_number(text: str) -> int:
    """A TCP port: 0 (any free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a port number") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port; ports are 0 to 65535")
    return port


def worker_count(text: str) -> int:
    """A number of worker processes: 1 to ``MAX_WORKERS``."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number") from None
    if not 1 <= n <= MAX_WORKERS:
        cores = os.cpu_count() or 1
        raise argparse.ArgumentTypeError(f"{n}: give 1 to {MAX_WORKERS} (this machine has "
                                         f"{cores} cores)")
    return n
