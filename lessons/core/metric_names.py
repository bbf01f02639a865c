"""Metrics in words: what a face writes beside a number instead of its identifier.

Why: the summary panel showed ``u_variation_per_s 2000`` and ``within_tolerance 1``; a student
reads "input jumps per second (last 1 s)". The identifiers stay what CSV, JSON, the CLI and the
API carry (scripts depend on them); only the read-out is worded. A metric without an entry is
shown by its identifier.
"""

from __future__ import annotations

WORDS: dict[str, str] = {
    "h_min": "smallest h",
    "h_D_min": "smallest energy barrier h_D",
    "gap_min": "closest gap [m]",
    "gap_min_mm": "closest gap [mm]",
    "gap_end_mm": "gap at the end [mm]",
    "dist_min": "closest distance to the disk [m]",
    "dist_min_mm": "closest distance to the disk [mm]",
    "d_min": "closest distance [m]",
    "margin_to_p_min": "closest to p_m [m]",
    "margin_to_p_max": "closest to p_M [m]",
    "p_min_reached": "smallest position reached [m]",
    "p_D": "braking point p_D [m]",
    "p_d": "braking point p_d [m]",
    "overshoot_mm": "past the wall [mm]",
    "time_to_10mm": "time to within 10 mm of the wall [s]",
    "time_near_s": "time within 8 cm of the box [s]",
    "clearance_mean": "mean clearance, up to 0.5 m [m]",
    "tracking_rms": "end-effector tracking error, rms [m]",
    "cmd_vs_actual_rms_mm": "actual vs commanded end effector, same instant [mm rms]",
    "cmd_vs_actual_late_rms_mm": "actual vs command τ earlier [mm rms]",
    "u_variation_per_s": "input jumps per second, last 1 s [m/s² per s]",
    "cmd_variation_per_s": "command jumps per second, last 1 s [rad/s per s]",
    "q1_final": "base joint q₁ at the end [rad]",
    "final_error": "distance to the target at the end [m]",
    "row_active_steps": "steps the barrier row acts",
    "box_shaped_steps": "of those, steps the input box shapes u*",
    "infeasible_no_authority": "infeasible: a violated row without authority",
    "infeasible_conflict": "infeasible: rows conflict (or with the bounds)",
    "uncontrolled_steps": "steps with a row no input changes",
    "samples": "filter samples",
    "filter_us_p99": "filter time, 99th percentile [µs]",
    "progress": "task cycles completed",
    "efficiency": "share of the undisturbed task done",
    "time_stopped": "time without task progress [s]",
    "protective_stops": "protective stops",
    "rule_margin": "the mode's rule, smallest margin [m]",
    "v_permitted": "permitted contact speed v_max [m/s]",
    "robot_mass": "effective robot mass m_R [kg]",
    "S_p_at_rest": "S_p of a standing arm [m]",
    "d_s": "the CBF's safety distance d_s [m]",
    "contacts": "contacts begun",
    "contact_speed": "fastest closing speed at a contact [m/s]",
}


def words(name: str) -> str:
    """The metric as a face labels it."""
    return WORDS.get(name, name)
