"""Test-wide settings: every CBF Lab process these tests start shares one throwaway cache folder
(uploaded recordings, shared run results) instead of the user's ``~/.cache/cbf-lab``; it is
removed when the test session ends, or at exit if the session never began (a usage error)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import pytest

_OWN_CACHE = None if "CBF_LAB_CACHE" in os.environ else tempfile.mkdtemp(
    prefix="cbf-lab-test-cache-")
if _OWN_CACHE is not None:
    os.environ["CBF_LAB_CACHE"] = _OWN_CACHE
    atexit.register(shutil.rmtree, _OWN_CACHE, ignore_errors=True)


def pytest_unconfigure(config: pytest.Config) -> None:
    if _OWN_CACHE is not None:
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)
