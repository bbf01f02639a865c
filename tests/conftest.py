"""Test-wide settings: every CBF Lab process these tests start shares one throwaway cache folder
(uploaded recordings, shared run results) instead of the user's ``~/.cache/cbf-lab``."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("CBF_LAB_CACHE", tempfile.mkdtemp(prefix="cbf-lab-test-cache-"))
