"""Exported replays: one HTML file that opens offline in headless Chromium, fetches nothing,
and shows the lesson's scene moving; the command line writes the same file."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from app.cli import main
from app.export import replay_html
from lessons.disk_2d import Disk2D

pytestmark = pytest.mark.browser
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"


def _chromium() -> str:
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is required on CI")
        pytest.skip("Chromium not installed")
    return path


def test_the_cli_writes_a_replay(tmp_path, capsys):
    out = tmp_path / "run.html"
    assert main(["export", "disk-2d", "--set", "duration=1", "--out", str(out)]) == 0
    page = out.read_text()
    assert "__VISER_EMBED_DATA__" in page and "<title>CBF Lab · 2 · 2D disk" in page
    # the lesson's plots ride along as inline SVG (the scene serializer records no GUI)
    assert page.count('<div class="cbf-replay-plot"><svg') == len(Disk2D.plots)
    assert "Plots of the run, 0 to 1 s" in page
    assert "no server needed" in capsys.readouterr().err
    assert main(["export", "disk-2d", "--set", "gamma=-1", "--out", str(out)]) == 2


def test_a_replay_opens_offline_and_moves(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    path = tmp_path / "replay.html"
    path.write_text(replay_html(Disk2D, {"duration": 2.0}, fps=10))
    outside: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1000, "height": 700})

        def route(r):
            url = r.request.url
            if url.startswith(("file:", "data:", "blob:")):
                r.continue_()
            else:
                outside.append(url)
                r.abort()

        page.route("**/*", route)
        page.goto(path.as_uri())
        page.wait_for_selector("canvas", timeout=30_000)
        panel = page.locator("details.cbf-replay-plots")
        panel.wait_for(state="visible", timeout=10_000)  # the plots, over the replay
        assert page.locator("details.cbf-replay-plots svg").count() == len(Disk2D.plots)
        time.sleep(1.0)
        first = page.screenshot()
        time.sleep(1.5)
        later = page.screenshot()
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "export-disk-2d.png").write_bytes(later)
        browser.close()
    assert outside == []
    assert first != later  # the point moved along its path
