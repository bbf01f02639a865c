"""``cbf-lab figures``: every figure of a registered lesson, PNG of the promised size, SVG that
parses, an index that links them all and names what it skipped."""

from __future__ import annotations

import html
import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import pytest

from app import figures
from lessons import REGISTRY

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class Links(HTMLParser):
    """Every href and src of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.targets: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.targets |= {v for k, v in attrs if k in ("href", "src") and v}


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    """One real ``cbf-lab figures`` run for the whole module: it is the slow part."""
    path = tmp_path_factory.mktemp("figures")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "app", "figures", "--out", str(path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    # its cost is the benchmark's to report (a loaded machine takes several times longer)
    print(f"cbf-lab figures: {time.perf_counter() - t0:.1f} s")
    COMMAND_LOG["stderr"] = r.stderr
    return path


COMMAND_LOG: dict[str, str] = {}


def test_the_command_shows_progress_as_plain_lines_in_a_log(out):
    """It used to print nothing for 20 s; into a pipe it says each figure on its own line."""
    n = len(figures.FIGURES)
    lines = [x for x in COMMAND_LOG["stderr"].splitlines() if x.startswith("figure ")]
    assert lines == [f"figure {k} of {n}: {s.name} ({s.lesson})"
                     for k, s in enumerate(figures.FIGURES, 1)]
    assert "\r" not in COMMAND_LOG["stderr"]


def test_on_a_terminal_progress_is_one_line_rewritten():
    import io

    from app.cli import _progress_line

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    term = Terminal()
    show = _progress_line(term)
    show(1, 2, "Figure 3 (phase-plane)")
    show(2, 2, "Figure 4 (disk-2d)")
    assert term.getvalue() == ("\r\033[Kfigure 1 of 2: Figure 3 (phase-plane)"
                               "\r\033[Kfigure 2 of 2: Figure 4 (disk-2d)\n")


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE and head[12:16] == b"IHDR", path
    return struct.unpack(">II", head[16:24])


def test_every_expected_file_is_written(out):
    specs = figures.expected()
    assert {s.lesson for s in specs} == {s.lesson for s in figures.FIGURES} & set(REGISTRY)
    for spec in specs:
        for name in spec.files:
            assert (out / name).stat().st_size > 10_000, name
    missing = [s for s in figures.FIGURES if s not in specs]
    for spec in missing:
        assert not any((out / name).exists() for name in spec.files)


def test_png_has_the_promised_pixel_size(out):
    for spec in figures.expected():
        assert png_size(out / spec.files[0]) == spec.pixels, spec.stem


def test_svg_parses_as_xml(out):
    for spec in figures.expected():
        root = ET.parse(out / spec.files[1]).getroot()
        assert root.tag.endswith("svg"), spec.stem
        text = (out / spec.files[1]).read_text()
        assert f"{spec.name}:" in text  # text is drawn as paths; the title is metadata


def test_index_links_every_figure_with_its_caption(out):
    page = (out / "index.html").read_text()
    links = Links()
    links.feed(page)
    for spec in figures.expected():
        assert set(spec.files) <= links.targets, spec.stem
        assert f"{html.escape(spec.name)}.</b>" in page
    for spec in figures.FIGURES:
        if spec.lesson not in REGISTRY:
            assert f"Figure {spec.number}: lesson {spec.lesson!r} is not in the registry" in page


def test_missing_lessons_are_skipped_and_listed(tmp_path, monkeypatch):
    """With only the phase plane registered, only Figure 3 is drawn; the rest are listed."""
    monkeypatch.setattr(figures, "REGISTRY", {"phase-plane": REGISTRY["phase-plane"]})
    report = figures.generate(tmp_path)
    assert sorted(p.name for p in report.written) == sorted(
        [*figures.FIGURES[0].files, "index.html"])
    assert [k for k, _ in report.skipped] == [s.name for s in figures.FIGURES[1:]]
    page = (tmp_path / "index.html").read_text()
    assert "Skipped" in page and "'disk-2d' is not in the registry" in page
    assert png_size(tmp_path / "fig03_phase_plane.png") == figures.FIGURES[0].pixels


def test_only_draws_the_named_figures_and_refuses_an_unknown_name(tmp_path):
    """``--only`` takes file names and lesson ids; an unknown name is refused before anything
    is drawn, with the known names."""
    assert [s.stem for s in figures.chosen(("disk-2d", "fig03_phase_plane"))] == [
        "fig03_phase_plane", "fig04_disk_paths", "fig05_disk_h"]
    r = subprocess.run([sys.executable, "-m", "app", "figures", "--only", "fig03_phase_plane",
                        "--out", str(tmp_path / "a")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(
        [*figures.FIGURES[0].files, "index.html"])
    r = subprocess.run([sys.executable, "-m", "app", "figures", "--only", "fig99",
                        "--out", str(tmp_path / "b")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "unknown figure 'fig99'" in r.stderr
    assert "fig03_phase_plane" in r.stderr and not (tmp_path / "b").exists()
