"""Claims of lesson 5 (human replay). Its runs cost seconds each, so the claims share seven."""

from __future__ import annotations

from ..core.claims import Claim, above, below, between, holds, larger, run, violated

HR = "human-replay"
HR_G3, HR_G1, HR_G10 = run(HR), run(HR, gamma=1.0), run(HR, gamma=10.0)
HR_CONT = run(HR, condition="continuous")
HR_BLIND = run(HR, predictor=False)
HR_NOW, HR_NOW_BLIND = run(HR, delay=0.0), run(HR, delay=0.0, predictor=False)

HUMAN_REPLAY = (
    Claim("hr-fig13", HR,
          "A larger $\\gamma$ lets the arm work closer to the box for longer: it spends "
          "{t1:.1f} s within 8 cm of it at $\\gamma = 1$, {t3:.1f} s at $\\gamma = 3$ and "
          "{t10:.1f} s at $\\gamma = 10$, and every run keeps the true clearance positive "
          "(closest {c1:.1f}, {c3:.1f} and {c10:.1f} mm). The closest approach is not "
          "ordered by $\\gamma$: it is decided in the moments the box is pushed at the arm, "
          "where the joint limits, not $\\gamma$, bound the retreat ({k10:.0f} conflict steps "
          "at $\\gamma = 10$).",
          (HR_G1, HR_G3, HR_G10),
          lambda ms: {"t1": ms[0]["time_near_s"], "t3": ms[1]["time_near_s"],
                      "t10": ms[2]["time_near_s"], "c1": ms[0]["gap_min_mm"],
                      "c3": ms[1]["gap_min_mm"], "c10": ms[2]["gap_min_mm"],
                      "k10": ms[2]["infeasible_conflict"]},
          lambda n, tol: (larger(n["t3"], n["t1"], "seconds near the box, γ = 3 vs 1"),
                          larger(n["t10"], n["t1"], "seconds near the box, γ = 10 vs 1"),
                          *(holds(tol, n[k], f"closest [mm], {k}") for k in ("c1", "c3", "c10")),
                          above(n["k10"], 1.0, "conflict steps at γ = 10")),
          "Fig. 13"),
    Claim("hr-discrete", HR,
          "In its discrete form (the default) the filter finds no admissible input on only "
          "{n:.0f} of {steps:.0f} steps, each of them a conflict: the person pushes the box "
          "at the arm faster than the joint limits let it retreat.",
          (HR_G3,),
          lambda ms: {"n": ms[0]["infeasible_steps"], "steps": ms[0]["steps"],
                      "nc": ms[0]["infeasible_conflict"],
                      "na": ms[0]["infeasible_no_authority"]},
          lambda n, tol: (below(n["n"], 30.0, "infeasible steps, discrete"),
                          larger(n["nc"], n["na"], "conflicts vs rows without authority")),
          ""),
    Claim("hr-gamma1", HR,
          "At $\\gamma = 1$ there are more, for another reason: of {n:.0f} infeasible steps, "
          "{na:.0f} have a violated row without authority (the gap opening, $\\dot d > 0$, "
          "where no input acts on $h$) and {nc:.0f} are conflicts.",
          (HR_G1,),
          lambda ms: {"n": ms[0]["infeasible_steps"], "na": ms[0]["infeasible_no_authority"],
                      "nc": ms[0]["infeasible_conflict"]},
          lambda n, tol: (larger(n["na"], n["nc"], "rows without authority vs conflicts"),),
          ""),
    # Counts of infeasible steps and the clearance of the continuous form move with
    # round-off (a γ nudged by 1e-15 gave 34-41 steps and 19.8-24.8 mm): stated as bands.
    Claim("hr-continuous", HR,
          "In that form the filter finds no admissible input on about half a percent of the "
          "replay's steps, all or nearly all of them conflicts with the joint limits: near "
          "$\\dot d = 0$ the row's input coefficient is small but not zero, so meeting it "
          "would take more joint acceleration than allowed. A further hundred or so steps "
          "carry an opening-branch row that no input changes (counted as uncontrolled), and "
          "the true clearance stays about two centimetres.",
          (HR_CONT,),
          lambda ms: {"n": ms[0]["infeasible_steps"], "steps": ms[0]["steps"],
                      "pct": 100 * ms[0]["infeasible_steps"] / ms[0]["steps"],
                      "nc": ms[0]["infeasible_conflict"], "unc": ms[0]["uncontrolled_steps"],
                      "gap": ms[0]["gap_min_mm"]},
          lambda n, tol: (larger(n["nc"], 9 * (n["n"] - n["nc"]), "conflicts vs 9x others"),
                          between(n["pct"], 0.2, 1.0, "infeasible steps [%]"),
                          between(n["unc"], 50.0, 200.0, "uncontrolled steps"),
                          holds(tol, n["gap"], "closest [mm], continuous"),
                          between(n["gap"], 10.0, 40.0, "about two centimetres [mm]")),
          ""),
    Claim("hr-fig14", HR,
          "With the actuation delay $\\tau$ = 0.1 s the predictor keeps the arm {gp:.1f} mm "
          "clear; without it the arm runs {over:.0f} mm into the box's safety radius.",
          (HR_G3, HR_BLIND),
          lambda ms: {"gp": ms[0]["gap_min_mm"], "over": -ms[1]["gap_min_mm"],
                      "gn": ms[1]["gap_min_mm"]},
          lambda n, tol: (holds(tol, n["gp"], "closest [mm], predictor on"),
                          violated(tol, n["gn"], "closest [mm], predictor off")),
          "Fig. 14"),
    Claim("hr-fig14-lag", HR,
          "The lesson plots the end effector against time, where the actual position trails "
          "the commanded one: at the same instant they differ by {now:.0f} mm rms at "
          "$\\tau$ = 0.1 s, but against the command $\\tau$ earlier they agree to round-off "
          "(below 10⁻⁶ mm). The robot executes exactly what it was commanded, late; drawn as "
          "paths in space, as "
          "the article's Figure 14 does, the two curves coincide.",
          (HR_G3,),
          lambda ms: {"now": ms[0]["cmd_vs_actual_rms_mm"],
                      "late": ms[0]["cmd_vs_actual_late_rms_mm"]},
          lambda n, tol: (above(n["now"], tol.value, "same-instant difference [mm rms]"),
                          below(n["late"], 1e-6, "difference after the delay [mm rms]")),
          "Fig. 14"),
    Claim("hr-predictor-now", HR,
          "Even at $\\tau = 0$ the predictor changes the run (closest {a:.1f} mm with it, "
          "{b:.1f} mm without, {d:.1f} mm apart, well beyond the 1 mm the lesson can "
          "resolve): besides the delay, it extrapolates the 100 Hz obstacle samples to the "
          "4 ms control instants.",
          (HR_NOW, HR_NOW_BLIND),
          lambda ms: {"a": ms[0]["gap_min_mm"], "b": ms[1]["gap_min_mm"],
                      "d": abs(ms[0]["gap_min_mm"] - ms[1]["gap_min_mm"])},
          lambda n, tol: (above(n["d"], tol.value, "difference of the closest approaches [mm]"),),
          ""),
)
