"""A deep link in the real page: the tab opens straight on the linked lesson (lesson 1's GUI is
never shown), and its run has not started when its text first appears (the clock reads 0)."""

from __future__ import annotations

import re

import pytest

import lessons
from tests.test_browser import browser, open_app  # noqa: F401 - the fixtures
from tests.waiting import wait_until

pytestmark = pytest.mark.browser

# Installed before the page's own scripts: every lesson title the page ever shows, and each
# new reading of the clock, with whether a title was on screen then (a MutationObserver sees
# each DOM change as it happens).
WATCH = """
window.__cbf = {titles: [], clocks: []};
new MutationObserver(() => {
  const w = window.__cbf;
  for (const h of document.querySelectorAll('.cbf-title')) {
    if (!w.titles.includes(h.textContent)) w.titles.push(h.textContent);
  }
  const clock = document.querySelector('.cbf-t');
  const last = w.clocks[w.clocks.length - 1];
  const now = clock ? clock.textContent : null;
  if (now !== null && (!last || last[0] !== now)) w.clocks.push([now, w.titles.length > 0]);
}).observe(document, {childList: true, subtree: true, characterData: true});
"""


def _seconds(clock: str) -> float:
    return float(re.search(r"t = ([0-9.]+) s", clock).group(1))


def test_a_deep_link_opens_its_lesson_first_and_its_run_from_the_start(browser):  # noqa: F811
    from app.ui.server import build_server, sessions_of, stop_server

    server = build_server(port=0)  # the usual 4 s timeout for clients without the page
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    try:
        page.add_init_script(WATCH)
        page.goto(f"http://127.0.0.1:{server.get_port()}/?lesson=energy-cbf&duration=2.5")
        session = sessions_of(server).wait_for_one(timeout=60)
        wait_until(lambda: session.playback.playing, 60, "the run to start")
        assert session.opened == 1 and session.lesson.id == "energy-cbf"
        assert session.lesson.p["duration"] == 2.5
        watched = page.evaluate("window.__cbf")
        linked = lessons.REGISTRY["energy-cbf"].title
        first = next(iter(lessons.REGISTRY.values())).title
        assert watched["titles"] == [linked], watched  # lesson 1's text never appeared
        # the clock read 0 until the lesson's text was on screen, whatever the page took
        shown = [c for c, with_title in watched["clocks"] if with_title]
        assert shown and _seconds(shown[0]) == 0.0, watched
        assert all(_seconds(c) == 0.0 for c, with_title in watched["clocks"] if not with_title)
        assert first not in page.locator("body").inner_text()
        assert "lesson=energy-cbf" in page.url and "duration=2.5" in page.url
    finally:
        page.close()
        stop_server(server)
