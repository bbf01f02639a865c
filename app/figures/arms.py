"""Figures 6-9, 13 and 14: the PUMA 560 (lessons 3 and 4) and the cobot replay (lesson 5)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from lessons.core.scene import BLACK, GREEN, RED

from .common import LIGHT_BLUE, Runs, compare_values, finish, mm, palette, rgb, zoom


def _sphere(ax: Any, center: np.ndarray, radius: float, color: Any, alpha: float) -> None:
    u, v = np.mgrid[0 : 2 * math.pi : 24j, 0 : math.pi : 12j]
    ax.plot_surface(center[0] + radius * np.cos(u) * np.sin(v),
                    center[1] + radius * np.sin(u) * np.sin(v),
                    center[2] + radius * np.cos(v), color=color, alpha=alpha, linewidth=0)


def _equal_3d(ax: Any, points: np.ndarray) -> None:
    """Equal scale on the three axes, so spheres look round."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2 + 0.05
    for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, strict=True):
        setter(m - half, m + half)
    ax.set_box_aspect((1, 1, 1))


def draw_fig6(fig: Figure, runs: Runs) -> str:
    lesson = runs.get("puma-wrist", gamma=5.0)
    free = runs.get("puma-wrist", gamma=5.0, filter_on=False)
    p = lesson.p
    ax = fig.add_subplot(projection="3d")
    arm = np.array(lesson.robot.link_positions(np.array(p["q0"])))
    ax.plot(*arm.T, "-o", color=(0.35, 0.35, 0.4), lw=4, ms=4, label="PUMA 560 at q₀")
    path = lesson.trail()
    ax.plot(*path.T, color=palette(0), lw=2, label="wrist path, filtered")
    ax.plot(*free.trail().T, "--", color=(0.5, 0.5, 0.5), lw=1.2, label="wrist path, no filter")
    _sphere(ax, np.array(p["obstacle"]), p["obstacle_radius"], rgb(RED), 0.6)
    closest = path[int(np.argmin(lesson.history["h"]))]
    for where in (path[0], closest):
        _sphere(ax, where, max(p["wrist_radius"], 0.005), rgb(GREEN), 0.3)
    _equal_3d(ax, np.vstack([arm, path, [np.array(p["obstacle"])]]))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=25, azim=-60)
    finish(ax, "Figure 6 · PUMA 560 wrist avoiding a spherical obstacle (γ = 5)",
            loc="upper left", fontsize=8)
    m, m_free = lesson.metrics(), free.metrics()
    return (f"Red: obstacle; green: the safety sphere R_w around the wrist at the start and at "
            f"the closest approach. Smallest "
            f"h = {m['h_min']:.3g} m², a gap of {m['gap_min_mm']:.1f} mm; without the filter "
            f"the gap reaches {m_free['gap_min_mm']:.0f} mm (the spheres overlap).")


def draw_fig7(fig: Figure, runs: Runs) -> str:
    lesson = runs.get("puma-wrist", gamma=5.0)
    h = lesson.history
    ax = fig.add_subplot()
    ax.plot(h["t"], h["qdot_des1"], "--", color=rgb(BLACK), lw=1.2, label=r"$\dot q_{1,des}$")
    for i in (1, 2, 3):
        ax.plot(h["t"], h[f"u{i}"], color=palette(i - 1), lw=1.8, label=f"$u_{i}$")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("joint velocity [rad/s]")
    finish(ax, "Figure 7 · desired and safe joint velocities (γ = 5)", fontsize=9)
    return "Joints 4-6 do not move the wrist centre, so their commands stay at zero."


# -- Figures 8 and 9: energy CBF ------------------------------------------------------------------
def draw_fig8(fig: Figure, runs: Runs) -> str:
    gammas = compare_values("energy-cbf", (2.0, 20.0, 200.0))
    ax = fig.add_subplot()
    notes = []
    for i, g in enumerate(gammas):
        lesson = runs.get("energy-cbf", mode="kinematic", gamma=g, ghosts=False)
        h = lesson.history
        ax.plot(h["t"], h["h"], color=palette(i), lw=1.8, label=f"γ = {g:g} s⁻¹")
        notes.append(f"γ = {g:g}: smallest h {h['h'].min():.3g} m²")
    ax.axhline(0.0, color=rgb(BLACK), lw=1.2, label="safe set boundary h = 0")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("h(q) [m²]")
    zoom(ax, [0.3, 0.5, 0.38, 0.42], (1.0, 2.0))
    finish(ax, "Figure 8 · kinematic CBF on the dynamic PUMA 560, several γ", fontsize=9,
            loc="lower left")
    return "; ".join(notes) + "; a negative h means the wrist sphere entered the obstacle."


def draw_fig9(fig: Figure, runs: Runs) -> str:
    lesson = runs.get("energy-cbf", mode="energy", gamma_e=1500.0)
    h, p = lesson.history, lesson.p
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(h["t"], h["h"], color=rgb(GREEN), lw=1.8, label="h(q), energy CBF")
    top.plot(h["t"], h["h_kinematic"], ":", color=rgb(RED), lw=1.4,
             label="h(q), kinematic CBF (same γ)")
    top.axhline(0.0, color=rgb(BLACK), lw=1)
    top.set_ylabel("h(q) [m²]")
    top.legend(fontsize=8)
    zoom(top, [0.40, 0.3, 0.3, 0.6], (1.1, 1.8))
    bottom.plot(h["t"], h["h_D"], color=palette(0), lw=1.8,
                label=r"$h_D = -\frac{1}{2}\dot q^\top D(q)\,\dot q + \gamma_e\, h(q)$")
    bottom.axhline(0.0, color=rgb(BLACK), lw=1)
    bottom.set_ylabel("$h_D$ [J]")
    bottom.set_xlabel("time t [s]")
    bottom.legend(fontsize=8)
    top.set_title(f"Figure 9 · energy-based CBF, $\\gamma_e$ = {p['gamma_e']:g} J/m², "
                  f"γ = {p['gamma']:g} s⁻¹")
    m = lesson.metrics()
    return (f"Smallest h {m['h_min']:.3g} m² and h_D {m['h_D_min']:.3g} J with the energy CBF; "
            f"the kinematic filter at the same γ reaches h = {m['h_min_kinematic']:.3g} m².")


# -- Figures 13 and 14: human replay ------------------------------------------------------------
def draw_fig13(fig: Figure, runs: Runs) -> str:
    gammas = compare_values("human-replay", (1.0, 3.0, 10.0))
    ax = fig.add_subplot()
    notes = []
    for i, g in enumerate(gammas):
        h = runs.get("human-replay", gamma=g).history
        ax.plot(h["t"], h["h_min"], color=palette(i), lw=1.4, label=f"γ = {g:g} s⁻¹")
        notes.append(f"γ = {g:g}: smallest h {mm(h['h_min'].min())}")
    ax.axhline(0.0, color=rgb(BLACK), lw=1)
    finish(ax, "Figure 13 · second-order CBF during the replayed experiment, several γ",
            fontsize=9, loc="center right")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("h(d, ḋ) [m]  (smallest over control points)")
    near = h["t"][h["h_min"] < 0.5]
    if near.size:
        zoom(ax, [0.2, 0.32, 0.5, 0.58], (float(near[0]), float(near[-1])), (-0.02, 0.45))
    return "; ".join(notes) + "."


def draw_fig14(fig: Figure, runs: Runs) -> str:
    gammas = compare_values("human-replay", (1.0, 3.0, 10.0))
    ax = fig.add_subplot()
    first = runs.get("human-replay", gamma=gammas[0]).history
    ax.plot(first["obstacle_x"], first["obstacle_y"], ":", color=rgb(LIGHT_BLUE), lw=1.8,
            label="obstacle (tracked box corner)")
    xs, ys = [first["ee_ref_x"]], [first["ee_ref_y"]]
    for i, g in enumerate(gammas):
        h = runs.get("human-replay", gamma=g).history
        ax.plot(h["ee_cmd_x"], h["ee_cmd_y"], color=palette(i), lw=1.3,
                label=f"γ = {g:g} s⁻¹: commanded")
        dark = tuple(0.55 * c for c in palette(i))  # the paths coincide: keep both visible
        ax.plot(h["ee_x"], h["ee_y"], "--", color=dark, lw=0.9, dashes=(3, 3),
                label=f"γ = {g:g} s⁻¹: actual")
        xs += [h["ee_cmd_x"], h["ee_x"]]
        ys += [h["ee_cmd_y"], h["ee_y"]]
    ax.plot(first["ee_ref_x"], first["ee_ref_y"], color=rgb(BLACK), lw=1.6, label="nominal",
            zorder=5)
    _limits(ax, np.concatenate(xs), np.concatenate(ys), margin=0.12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    finish(ax, "Figure 14 · end-effector paths, several γ", fontsize=8,
            loc="upper left", bbox_to_anchor=(1.02, 1.0))
    delay = runs.get("human-replay", gamma=gammas[0]).p["delay"]
    return ("Top view (robot base frame), whole replay. Commanded solid, actual dashed, nominal "
            "black, obstacle light-blue dotted (clipped to the robot's side of the room). The "
            f"simulated robot executes its command {delay:g} s late but exactly, so actual and "
            "commanded paths coincide in space, unlike the real robot's in the article.")


def _limits(ax: Any, x: np.ndarray, y: np.ndarray, margin: float) -> None:
    """Equal-scale limits around the robot's paths; the person's walk from afar is clipped."""
    ax.set_xlim(float(x.min()) - margin, float(x.max()) + margin)
    ax.set_ylim(float(y.min()) - margin, float(y.max()) + margin)
    ax.set_aspect("equal", adjustable="box")
