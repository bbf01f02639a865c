"""Uploads from the real page pass the websocket whitelist (``app.web.wire``): a recording of
a few MB, sent by Chromium in viser's own parts, arrives whole and is used. (A file over the
limit is refused on its declared size: ``tests/test_wire.py`` sends one as the page would.)"""

from __future__ import annotations

import pytest

from tests.test_browser import browser, open_app  # noqa: F401 - the fixtures
from tests.waiting import wait_until

pytestmark = pytest.mark.browser


def _gate_of(session):
    """The gate of the server that holds ``session``."""
    from app.ui import server as ui_server

    return next(ui_server.gate_of(srv) for srv, reg in list(ui_server._REGISTRIES.items())
                if session in reg.sessions.values())


def _recording(rows: int) -> str:
    lines = (f"{i / 1000:.3f},{1.5 + (i % 97) * 1e-4:.4f},0.1000,0.5000" for i in range(rows))
    return "t,x,y,z\n" + "\n".join(lines) + "\n"


def test_an_upload_of_a_few_mb_from_the_page_arrives_whole(open_app, tmp_path):  # noqa: F811
    page, session = open_app("human-replay")
    session.panels.compare.value = False
    big = tmp_path / "walk.csv"
    big.write_text(_recording(100_000))  # 100 s at 1 kHz, ~2.9 MB
    assert 2 * 2**20 < big.stat().st_size < 8 * 2**20
    file_input = page.locator("input[type=file]").first
    file_input.set_input_files(str(big), timeout=120_000)
    wait_until(lambda: session.lesson.p["recording"].startswith("upload-"), 90,
               "the upload to be used")
    assert not _gate_of(session).wire.dropped  # nothing the page sent was dropped
    assert not session.notifier.errors
