"""Regenerate the article's simulated figures from the lessons (``cbf-lab figures``).

Each figure is drawn from headless lesson runs, never from stored data, so a change to a
lesson shows up in its figure. Figures whose lesson is not in ``REGISTRY`` are skipped and the
index says so. Matplotlib runs on the Agg canvas through its object API (no pyplot state), and
the SVGs carry no date, so two runs write the same SVG text.

    common.py   sizes, colours, the cache of runs, the figure spec
    planar.py   Figures 3-5 (phase plane, 2-D disk)
    arms.py     Figures 6-9, 13, 14 (PUMA 560, cobot replay)
"""

from __future__ import annotations

import html
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lessons import REGISTRY
from lessons.core.lesson import Lesson

from ..runs import show_value
from .arms import draw_fig6, draw_fig7, draw_fig8, draw_fig9, draw_fig13, draw_fig14
from .beyond import draw_deadlock, draw_iso, draw_robust_price
from .common import DPI, FigureSpec, Runs
from .planar import draw_fig3, draw_fig4, draw_fig5

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(3, "phase-plane", "fig03_phase_plane", "Double integrator with position, "
               "velocity and input bounds: p-v trajectories for several γ over the safe set.",
               draw_fig3),
    FigureSpec(4, "disk-2d", "fig04_disk_paths", "2D single integrator avoiding the red disk "
               "centred in x_obs, for several γ; the target is the green star.", draw_fig4),
    FigureSpec(5, "disk-2d", "fig05_disk_h", "Values of the CBF of eq. (6) in a simulation "
               "with γ = 10.", draw_fig5),
    FigureSpec(6, "puma-wrist", "fig06_puma_path", "The 6-DoF PUMA 560 avoiding an obstacle: "
               "the wrist path (blue) keeps the safety sphere clear of the red obstacle.",
               draw_fig6, size=(6.4, 6.4)),
    FigureSpec(7, "puma-wrist", "fig07_puma_velocities", "Desired velocity of joint 1 and safe "
               "velocities of joints 1-3 (u2,des = u3,des = 0).", draw_fig7),
    FigureSpec(8, "energy-cbf", "fig08_kinematic_cbf", "The purely kinematic CBF on the dynamic "
               "manipulator: safety depends on γ; the black line is the safe set boundary.",
               draw_fig8),
    FigureSpec(9, "energy-cbf", "fig09_energy_cbf", "The energy-based CBF: h(q) and h_D during "
               "a simulation with γ_e = 1500; h(q) stays positive.", draw_fig9),
    FigureSpec(13, "human-replay", "fig13_replay_h", "The CBF over time in the replayed "
               "experiment for several γ: a lower γ keeps more distance.", draw_fig13),
    FigureSpec(14, "human-replay", "fig14_replay_paths", "End-effector trajectories for several "
               "γ: commanded solid, actual dashed, nominal black, obstacle light-blue dotted.",
               draw_fig14, size=(7.2, 6.4)),
    FigureSpec(0, "many-obstacles", "lesson07_deadlock", "Several disks: the CBF-QP stops the "
               "robot in the notch between two disks (a boundary equilibrium); rotating u_des "
               "by θ = 45° lets it reach the target.", draw_deadlock,
               beyond="Lesson 7 · deadlock and its remedy"),
    FigureSpec(0, "robust-margins", "lesson08_robust_price", "A constant push at the bound "
               "d_max toward the wall: the nominal CBF goes through it, the worst-case and "
               "ISSf margins keep it clear; the price is the distance kept.", draw_robust_price,
               beyond="Lesson 8 · disturbance and robust margins"),
    FigureSpec(0, "iso-15066", "lesson09_iso_progress", "Speed and separation monitoring "
               "after ISO/TS 15066 against the CBF of eq. (17) at the same protective "
               "distance, and power and force limiting: task cycles completed over time, and "
               "over the person's pace.", draw_iso, beyond="Lesson 9 · ISO/TS 15066 and the CBF"),
)


# -- writing ---------------------------------------------------------------------------------------
@dataclass
class Entry:
    """A written figure, for the index."""

    spec: FigureSpec
    note: str
    commands: list[str]
    seconds: float


@dataclass
class Report:
    written: list[Path] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    entries: list[Entry] = field(default_factory=list)
    seconds: float = 0.0


def expected(registry: Mapping[str, type[Lesson]] | None = None) -> list[FigureSpec]:
    """The figures whose lesson is registered: what ``generate`` writes."""
    reg = REGISTRY if registry is None else registry
    return [s for s in FIGURES if s.lesson in reg]


def _command(lesson_id: str, values: Mapping[str, Any]) -> str:
    sets = " ".join(f"--set {k}={show_value(v)}" for k, v in values.items())
    return f"cbf-lab run {lesson_id} {sets}".strip()


def render(spec: FigureSpec, runs: Runs, out: Path) -> Entry:
    """Draw one figure and save it as PNG and SVG at a fixed pixel size."""
    t0 = time.perf_counter()
    runs.used = []
    fig = Figure(figsize=spec.size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    note = spec.draw(fig, runs)
    png, svg = (out / name for name in spec.files)
    fig.savefig(png, dpi=DPI, format="png", metadata={"Software": None})
    title = f"{spec.name}: {spec.caption}"
    fig.savefig(svg, format="svg", metadata={"Date": None, "Title": title})
    commands = list(dict.fromkeys(_command(lid, v) for lid, v in runs.used))
    return Entry(spec, note, commands, time.perf_counter() - t0)


def chosen(only: Sequence[str] = ()) -> tuple[FigureSpec, ...]:
    """The figures named in ``only`` by file name (``fig03_phase_plane``) or by lesson id
    (``disk-2d``), in the index's order; all of them when ``only`` is empty. An unknown name
    is a KeyError that lists the known ones."""
    known = {s.stem for s in FIGURES} | {s.lesson for s in FIGURES}
    unknown = [name for name in only if name not in known]
    if unknown:
        raise KeyError(f"unknown figure {unknown[0]!r}; known: "
                       f"{', '.join(s.stem for s in FIGURES)} or a lesson id")
    return tuple(s for s in FIGURES if not only or s.stem in only or s.lesson in only)


def generate(out: Path | str = "figures",
             progress: Callable[[int, int, str], None] | None = None,
             only: Sequence[str] = ()) -> Report:
    """Write every figure whose lesson is registered (or those ``only`` names, see
    ``chosen``), and index.html listing them. ``progress(n, total, label)`` is told before
    each figure is made (some take seconds)."""
    t0 = time.perf_counter()
    specs = chosen(only)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report, runs = Report(), Runs()
    for n, spec in enumerate(specs, 1):
        label = spec.name
        if progress is not None:
            progress(n, len(specs), f"{label} ({spec.lesson})")
        if spec.lesson not in REGISTRY:
            report.skipped.append((label, f"lesson {spec.lesson!r} is not in the registry"))
            continue
        try:
            entry = render(spec, runs, out)
        except Exception as err:  # one broken lesson must not cost the other figures
            report.skipped.append((label, f"{type(err).__name__}: {err}"))
            continue
        report.entries.append(entry)
        report.written += [out / name for name in spec.files]
    index = out / "index.html"
    index.write_text(index_html(report))
    report.written.append(index)
    report.seconds = time.perf_counter() - t0
    return report


def index_html(report: Report) -> str:
    """A page listing each figure with its caption, measured numbers and how to rerun it."""
    def esc(text: str) -> str:
        return html.escape(text, quote=False)

    parts = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">',
             "<title>CBF Lab · figures</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;"
             "padding:0 1em}figure{margin:2em 0}img{max-width:100%;border:1px solid #ddd}"
             "code{font-size:90%}</style></head><body>",
             "<h1>CBF Lab · the article's simulated figures</h1>",
             "<p>Regenerated from the lessons by <code>cbf-lab figures</code>; figure numbers "
             "follow Ferraguti et al., <i>Safety and Efficiency in Robotics: The Control "
             "Barrier Functions Approach</i>, IEEE RAM 2022.</p>"]
    for e in report.entries:
        png, svg = (html.escape(n) for n in e.spec.files)
        w, h = e.spec.pixels
        cmds = "<br>".join(f"<code>{esc(c)}</code>" for c in e.commands)
        parts.append(
            f'<figure id="{e.spec.anchor}"><a href="{svg}"><img src="{png}" width="{w}" '
            f'height="{h}" alt="{esc(e.spec.name)}"></a><figcaption><b>'
            f"{esc(e.spec.name)}.</b> {esc(e.spec.caption)} {esc(e.note)}<br>"
            f'<a href="{png}">PNG</a> · <a href="{svg}">SVG</a> · lesson '
            f"<code>{esc(e.spec.lesson)}</code><br>{cmds}</figcaption></figure>")
    if report.skipped:
        items = "".join(f"<li>{esc(k)}: {esc(v)}</li>" for k, v in report.skipped)
        parts.append(f"<h2>Skipped</h2><ul>{items}</ul>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
