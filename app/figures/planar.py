"""Figures 3-5: the phase plane and the 2-D disk (lessons 1 and 2)."""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.patches import Circle

from lessons.core.scene import BLACK, GREEN, RED

from .common import Runs, compare_values, finish, mm, palette, plane, rgb


# -- Figure 3: phase plane ------------------------------------------------------------------------
def draw_fig3(fig: Figure, runs: Runs) -> str:
    gammas = compare_values("phase-plane", (1.0, 5.0, 25.0))
    ax = fig.add_subplot()
    first = runs.get("phase-plane", gamma=gammas[0])
    p = first.p
    poly = first.safe_set_polygon()
    ax.fill(poly[:, 0], poly[:, 1], color=rgb(GREEN), alpha=0.25, label="safe set (Fig. 2)")
    box_p = [p["p_min"], p["p_max"], p["p_max"], p["p_min"], p["p_min"]]
    box_v = [p["v_min"], p["v_min"], p["v_max"], p["v_max"], p["v_min"]]
    ax.plot(box_p, box_v, "--", color=rgb(BLACK), lw=1, label="position/velocity bounds")
    p_D, p_d = first.braking_points()
    ax.plot([p_D, p_d], [p["v_max"], p["v_min"]], "o", color=rgb(BLACK), ms=4)
    ax.annotate("$p_D$", (p_D, p["v_max"]), xytext=(-4, 6), textcoords="offset points")
    ax.annotate("$p_d$", (p_d, p["v_min"]), xytext=(-4, -14), textcoords="offset points")
    notes = []
    for i, g in enumerate(gammas):
        h = runs.get("phase-plane", gamma=g).history
        ax.plot(h["p"], h["v"], color=palette(i), lw=1.8, label=f"γ = {g:g} s⁻¹")
        notes.append(f"γ = {g:g}: closest to p_m {mm(h['p'].min() - p['p_min'])}")
    ax.plot(p["p0"], p["v0"], "s", color=rgb(BLACK), ms=5, label="start")
    ax.set_xlabel("position p [m]")
    ax.set_ylabel("velocity v [m/s]")
    ax.set_xlim(p["p_min"] - 0.2, p["p_max"] + 0.2)
    ax.set_ylim(p["v_min"] - 0.25, p["v_max"] + 0.25)
    finish(ax, f"Figure 3 · double integrator, $u_{{des}}$ = {p['u_des']:g} m/s², several γ",
            loc="upper left", fontsize=8)
    return "; ".join(notes) + "."


# -- Figures 4 and 5: 2D disk ---------------------------------------------------------------------
def draw_fig4(fig: Figure, runs: Runs) -> str:
    gammas = compare_values("disk-2d", (0.5, 1.0, 5.0, 20.0))
    ax = fig.add_subplot()
    first = runs.get("disk-2d", gamma=gammas[0])
    p = first.p
    ax.add_patch(Circle(p["obstacle"], p["radius"], color=rgb(RED), alpha=0.8,
                        label="obstacle (R = {:g} m)".format(p["radius"])))
    notes = []
    for i, g in enumerate(gammas):
        lesson = runs.get("disk-2d", gamma=g)
        h = lesson.history
        ax.plot(h["x"], h["y"], color=palette(i), lw=1.8, label=f"γ = {g:g} s⁻¹")
        notes.append(f"γ = {g:g}: closest surface distance {mm(lesson.metrics()['dist_min'])}")
    plane(ax, p["x0"], p["target"])
    finish(ax, "Figure 4 · 2D single integrator avoiding a disk, several γ",
            loc="lower right", fontsize=8)
    return "; ".join(notes) + "."


def draw_fig5(fig: Figure, runs: Runs) -> str:
    lesson = runs.get("disk-2d", gamma=10.0)
    h = lesson.history
    ax = fig.add_subplot()
    ax.plot(h["t"], h["h"], color=palette(0), lw=1.8, label="h(x) = ‖x − x_obs‖² − R²")
    ax.axhline(0.0, color=rgb(BLACK), lw=1, label="h = 0 (boundary)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("h(x) [m²]")
    ax.set_ylim(bottom=min(-0.1, float(h["h"].min()) - 0.1))
    finish(ax, "Figure 5 · the CBF of eq. (6) during a run with γ = 10")
    return f"Smallest h: {h['h'].min():.4g} m² (strictly positive)."


# -- Figures 6 and 7: PUMA wrist ------------------------------------------------------------------
