"""What to do when a tool a test needs is missing (nginx, chromium, root for namespaces):
skip with the reason on a developer's machine, fail on CI (``CI=true``), which must run it."""

from __future__ import annotations

import os
from typing import NoReturn

import pytest


def missing(reason: str) -> NoReturn:
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}; required on CI")
    pytest.skip(reason)
