"""Guides for lessons 3 (PUMA wrist, kinematic CBF) and 4 (energy CBF on the dynamic arm)."""

from __future__ import annotations

import numpy as np

from ..energy_cbf import EnergyCBF
from ..puma_wrist import PumaWrist
from .model import (
    MM_BANDS,
    Exercise,
    Guide,
    Notice,
    Outcome,
    band,
    choice,
    first_failure,
    table,
)

# A sampled loop dips a hair below h = 0 even when the filter works (see the lesson text):
# the energy lesson counts a collision from a 0.1 mm overlap of the two spheres on.
COLLISION_M2 = 2 * 0.2 * 1e-4


def _wrist_gap(prediction: str) -> Outcome:
    lesson = PumaWrist(gamma=50.0)
    lesson.run()
    gap = lesson.metrics()["gap_min_mm"]
    return choice(prediction, band(gap),
                  f"At γ = 50 the smallest gap between the spheres is {gap:.3g} mm (at γ = 5 "
                  "it is 3.2 mm): the filter lets the wrist approach faster, and the gap decays "
                  "like e^(−γt) once the barrier row is active.")


def _joints_changed(prediction: str) -> Outcome:
    lesson = PumaWrist()
    lesson.run()
    h = lesson.history
    changed = [j for j in range(1, 7)
               if float(np.max(np.abs(h[f"u{j}"] - h[f"qdot_des{j}"]))) > 1e-6]
    truth = {(1,): "joint 1 only", (1, 2, 3): "joints 1–3"}.get(tuple(changed), "all six")
    rows = [(j, float(np.max(np.abs(h[f"u{j}"] - h[f"qdot_des{j}"])))) for j in range(1, 7)]
    return choice(prediction, truth, table(rows, ("joint", "largest |u − q̇_des| [rad/s]"))
                  + "\n\nThe wrist center does not move with joints 4–6, so their columns of "
                  "J_h are zero and the filter cannot use them (Fig. 7 plots joints 1–3).")


PUMA_WRIST = Guide(
    notices=(
        Notice("The barrier lives in Cartesian space, the input in joint space: J_h = "
               "2(p − p_obs)ᵀJ(q) carries one into the other, and the QP changes the joint "
               "velocities as little as possible.", "eqs. (9)–(12)", "drag the obstacle"),
        Notice("Only joints 1–3 are ever changed: the wrist center does not depend on the "
               "wrist joints.", "Fig. 7", "joint-velocity plot"),
        Notice("h = ‖p − p_obs‖² − (R + R_w)² is not a distance; the gap in millimetres is "
               "√(h + (R + R_w)²) − (R + R_w). The article's h_min = 1.3·10⁻³ m² is 3.2 mm.",
               "eq. (9)", "surface-gap plot"),
    ),
    exercises=(
        Exercise("gap", "Raise γ from 5 to 50 in the article's scene. How small does the gap "
                 "between the wrist sphere and the obstacle get?", "Fig. 6", "choice",
                 _wrist_gap, choices=MM_BANDS),
        Exercise("joints", "The nominal motion turns joint 1 only. Which joints does the filter "
                 "change to avoid the obstacle?", "Fig. 7", "choice", _joints_changed,
                 choices=("joint 1 only", "joints 1–3", "all six")),
    ),
)

SWEEP = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0)


def _h_min(mode: str, gamma: float, **values: object) -> float:
    lesson = EnergyCBF(mode=mode, ghosts=False, gamma=gamma, **values)
    lesson.run()
    return lesson.metrics()["h_min"]


def _kinematic_breaks(prediction: float) -> Outcome:
    hs = [_h_min("kinematic", g) for g in SWEEP]
    rows = [(g, h, "collides" if h < -COLLISION_M2 else "clear") for g, h in zip(SWEEP, hs,
                                                                                   strict=True)]
    return first_failure(prediction, SWEEP, [h < -COLLISION_M2 for h in hs], "1/s",
                         table(rows, ("γ [1/s]", "smallest h [m²]", "wrist sphere")))


def _energy_holds(prediction: str) -> Outcome:
    rows = [(g, _h_min("energy", g)) for g in (20.0, 200.0)]
    holds = all(h >= -COLLISION_M2 for _, h in rows)
    truth = "it stays clear" if holds else "it collides"
    return choice(prediction, truth, table(rows, ("γ [1/s]", "smallest h [m²]"))
                  + "\n\nThe energy barrier h_D = −½q̇ᵀDq̇ + γ_e h builds the arm's kinetic "
                  "energy into the safe set, and its condition is written for the torque law "
                  "the arm really runs.")


ENERGY_CBF = Guide(
    notices=(
        Notice("The arm no longer does what the filter commands: a velocity loop turns the "
               "command into torque, and the links answer with their inertia. With a large γ "
               "the kinematic filter brakes too late.", "Fig. 8, eq. (13)", "gamma"),
        Notice("h_D ≥ 0 implies h ≥ 0 because the kinetic energy is never negative, and its "
               "derivative contains the command, so the condition is one linear row in q̇_d.",
               "eq. (14)", "mode"),
        Notice("The ghosts run the other two filters on the same scene; the sweep finds where "
               "the kinematic one breaks.", "Figs. 8–9", "Find where it breaks"),
    ),
    exercises=(
        Exercise("breaks", "With the kinematic filter on the dynamic arm, what is the smallest "
                 "γ (from 1, 2, 3, 5, 10, 20) at which the wrist sphere enters the obstacle?",
                 "Fig. 8", "number", _kinematic_breaks, unit="1/s", low=0.0, high=2000.0),
        Exercise("energy", "Switch to the energy CBF and use γ = 200, ten times the value at "
                 "which the kinematic filter fails. Does the wrist stay clear?", "Fig. 9",
                 "choice", _energy_holds, choices=("it stays clear", "it collides")),
    ),
)
