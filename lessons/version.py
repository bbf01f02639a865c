"""CBF Lab's version, as installed: every file the product writes names it, so a CSV, a JSON
answer or a replay says which code computed it."""

from __future__ import annotations

import importlib.metadata


def _installed() -> str:
    try:
        return importlib.metadata.version("cbf-lab")
    except importlib.metadata.PackageNotFoundError:  # a bare checkout on sys.path
        return "unknown (not installed)"


VERSION = _installed()
