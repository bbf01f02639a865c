"""Figures of the lessons beyond the article: several obstacles and deadlock (lesson 7),
disturbances and robust margins (lesson 8), ISO/TS 15066 beside the CBF (lesson 9). Drawn
from the lessons' own runs, like the article's figures."""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.patches import Circle

from lessons.core.scene import BLACK, RED

from .common import Runs, finish, mm, palette, plane, rgb

REMEDY_DEG = 45.0
D_MAX = (0.5, 1.0, 2.0)
MARGINS = ("none", "worst-case", "issf")


def draw_deadlock(fig: Figure, runs: Runs) -> str:
    """Lesson 7: the default run stops in the notch; the rotated nominal law gets through."""
    ax = fig.add_subplot()
    stuck = runs.get("many-obstacles")
    p = stuck.p
    centres = [p[f"obstacle_{i}"] for i in range(1, p["count"] + 1)]
    for i, (c, r) in enumerate(zip(centres, p["radii"], strict=False)):
        ax.add_patch(Circle(c, r, color=rgb(RED), alpha=0.75,
                            label="obstacles" if i == 0 else None))
    notes = []
    for i, (swirl, name) in enumerate(((0.0, "CBF-QP"), (REMEDY_DEG, f"θ = {REMEDY_DEG:g}°"))):
        lesson = runs.get("many-obstacles", swirl=swirl) if swirl else stuck
        h, m = lesson.history, lesson.metrics()
        ending = "stuck" if m["stuck"] else ("reaches the target" if m["reached"] else "ends")
        ax.plot(h["x"], h["y"], color=palette(i), lw=1.8, label=f"{name}: {ending}")
        notes.append(f"{name}: {ending}, {m['final_error']:.3g} m from the target, closest "
                     f"surface gap {mm(m['gap_min_mm'] / 1e3)}")
    plane(ax, p["x0"], p["target"])
    finish(ax, "Lesson 7 · a boundary equilibrium between two disks, and a remedy",
           loc="lower left", fontsize=8)
    return "; ".join(notes) + "."


def draw_robust_price(fig: Figure, runs: Runs) -> str:
    """Lesson 8: h over time at d_max = 1 m/s² for each margin, and h_min over d_max."""
    over_time, price = fig.subplots(1, 2)
    for i, margin in enumerate(MARGINS):
        h = runs.get("robust-margins", margin=margin, d_max=1.0).history
        over_time.plot(h["t"], h["h"], color=palette(i), lw=1.6, label=margin)
        lows = [runs.get("robust-margins", margin=margin, d_max=d).metrics()["h_min"]
                for d in D_MAX]
        price.plot(D_MAX, lows, "o-", color=palette(i), lw=1.6, label=margin)
    for ax in (over_time, price):
        ax.axhline(0.0, color=rgb(BLACK), lw=1)
        ax.set_yscale("symlog", linthresh=1e-4)
    over_time.set_xlabel("time t [s]")
    over_time.set_ylabel("h = p_M − p − braking distance [m]")
    price.set_xlabel("disturbance bound d_max [m/s²] (pushing at the bound)")
    price.set_ylabel("smallest h [m]")
    finish(over_time, "h(t) at d_max = 1 m/s²", fontsize=8)
    finish(price, "the price: smallest h over the bound", fontsize=8)
    fig.suptitle("Lesson 8 · a bounded push, without and with robust margins")
    nominal = runs.get("robust-margins", margin="none", d_max=1.0).metrics()
    worst = runs.get("robust-margins", margin="worst-case", d_max=1.0).metrics()
    return (f"At d_max = 1 m/s² the nominal CBF overshoots the wall by "
            f"{nominal['overshoot_mm']:.3g} mm; with the worst-case margin the smallest h is "
            f"{worst['h_min']:.2g} m.")


ISO_PACES = (0.5, 1.0, 1.5)
ISO_MODES = (("ssm", "SSM"), ("cbf", "CBF, same S_p"), ("pfl", "PFL, hands"))


def draw_iso(fig: Figure, runs: Runs) -> str:
    """Lesson 9: task progress over time for each mode, and the share of the undisturbed task
    done over the person's pace for SSM and the CBF (runs at another pace last another time;
    a hollow marker where the mode's own rule is broken)."""
    over_time, pace = fig.subplots(1, 2)
    for i, (mode, name) in enumerate(ISO_MODES):
        h = runs.get("iso-15066", mode=mode).history
        over_time.plot(h["t"], h["progress"], color=palette(i), lw=1.6, label=name)
    for i, (mode, name) in enumerate(ISO_MODES[:2]):
        ms = [runs.get("iso-15066", mode=mode, speed=s).metrics() for s in ISO_PACES]
        pace.plot(ISO_PACES, [m["efficiency"] for m in ms], "-", color=palette(i), lw=1.6,
                  label=name)
        for s, m in zip(ISO_PACES, ms, strict=True):
            holds = m["within_tolerance"] == 1.0
            pace.plot([s], [m["efficiency"]], "o", color=palette(i),
                      markerfacecolor=palette(i) if holds else "white")
    over_time.set_xlabel("time t [s]")
    over_time.set_ylabel("line cycles completed")
    pace.set_xlabel("the person's replay speed [× recorded]")
    pace.set_ylabel("share of the undisturbed task (hollow: rule broken)")
    finish(over_time, "progress on the shipped recording", fontsize=8)
    finish(pace, "over the person's pace", fontsize=8)
    fig.suptitle("Lesson 9 · ISO/TS 15066 SSM, the CBF at the same S_p, and PFL")
    ssm, cbf = (runs.get("iso-15066", mode=m).metrics() for m in ("ssm", "cbf"))
    return (f"On the shipped recording SSM completes {ssm['progress']:.2f} cycles and stops "
            f"{ssm['time_stopped']:.1f} s; the CBF completes {cbf['progress']:.2f} and keeps "
            f"the person {cbf['d_min']:.2f} m away at the closest.")
