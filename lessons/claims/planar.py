"""Claims of lessons 1 (phase plane) and 2 (2-D disk): each sentence, its runs, its check."""

from __future__ import annotations

from ..core.claims import Claim, above, below, between, holds, larger, run, violated

# -- lesson 1 -----------------------------------------------------------------------------------
PP = "phase-plane"
P_M = -1.0  # the lesson's default lower wall p_m (every run below keeps it)
PP_G1, PP_G5, PP_G25 = run(PP, gamma=1.0), run(PP), run(PP, gamma=25.0)
PP_PUSH, PP_PUSH_D = run(PP, u_des=5.0), run(PP, u_des=5.0, condition="discrete")
PP_D = run(PP, condition="discrete")
PP_WEAK = run(PP, u_max=1.0, duration=0.01)  # p_d depends on the bounds only

PHASE_PLANE = (
    Claim("pp-fig3", PP,
          "Pushed left by $u_{{des}} = -1$ m/s², the cart comes within {m1:.3g} mm of $p_m$ "
          "at $\\gamma = 1$, about {m5:.1f} mm at $\\gamma = 5$ and {m25:.2g} mm at "
          "$\\gamma = 25$, and never reaches it.",
          (PP_G1, PP_G5, PP_G25),
          lambda ms: {"m1": 1e3 * ms[0]["margin_to_p_min"], "m5": 1e3 * ms[1]["margin_to_p_min"],
                      "m25": 1e3 * ms[2]["margin_to_p_min"], "h1": ms[0]["h_min"],
                      "h5": ms[1]["h_min"], "h25": ms[2]["h_min"]},
          lambda n, tol: (larger(n["m1"], n["m5"], "closest to p_m [mm], γ = 1 vs 5"),
                          larger(n["m5"], n["m25"], "closest to p_m [mm], γ = 5 vs 25"),
                          *(holds(tol, n[k], f"smallest h, {k}") for k in ("h1", "h5", "h25"))),
          "Fig. 3"),
    Claim("pp-fig2", PP,
          "With $u_M = 5$ m/s² the lower braking parabola meets $v_m$ at "
          "$p_d$ = {pd5:.2f} m, {d5:.2f} m from $p_m$; with $u_M = 1$ m/s² it moves to "
          "{pd1:.2f} m, {d1:.2f} m from it: a weaker push needs a longer run-up.",
          (PP_G5, PP_WEAK),
          lambda ms: {"pd5": ms[0]["p_d"], "pd1": ms[1]["p_d"], "d5": ms[0]["p_d"] - P_M,
                      "d1": ms[1]["p_d"] - P_M},
          lambda n, tol: (larger(n["d1"], n["d5"], "p_d's distance from p_m [m], u_M = 1 vs 5"),),
          "Fig. 2"),
    Claim("pp-leak", PP,
          "Push into the wall at the input limit ($u_{{des}} = u_M = 5$ m/s²) at "
          "$\\gamma = 5$ and, under the continuous condition, about half of the steps are "
          "infeasible and the cart goes some {over:.0f} mm through $p_M$ within the 5 s run.",
          (PP_PUSH,),
          lambda ms: {"pct": 100 * ms[0]["infeasible_steps"] / ms[0]["steps"],
                      "over": -ms[0]["gap_min_mm"], "h": ms[0]["h_min"]},
          lambda n, tol: (violated(tol, n["h"], "smallest h, continuous, u_des = u_M [m]"),
                          between(n["pct"], 35.0, 70.0, "infeasible steps [%]")),
          "eq. (2)"),
    Claim("pp-discrete", PP,
          "Under the discrete condition the same push leaves the cart on the safe side: its "
          "smallest $h$ is {h:.1e} m, with {n:.0f} infeasible steps.",
          (PP_PUSH_D,),
          lambda ms: {"h": ms[0]["h_min"], "n": ms[0]["infeasible_steps"]},
          lambda n, tol: (holds(tol, n["h"], "smallest h, discrete, u_des = u_M [m]"),
                          below(n["n"], 0.5, "infeasible steps")),
          "ref. [10]"),
    Claim("pp-chatter", PP,
          "At the defaults the cart never comes to rest: the filter holds it {gap:.3f} mm off "
          "$p_m$ by switching its held input from step to step, {tv:.0f} m/s² of jumps per "
          "second over the last second. The discrete condition, which sees the whole held "
          "step, settles it {gapd:.2g} mm from the wall, its input varying by less "
          "than 10⁻³ m/s² per second.",
          (PP_G5, PP_D),
          lambda ms: {"gap": 1e3 * ms[0]["margin_to_p_min"], "tv": ms[0]["u_variation_per_s"],
                      "gapd": 1e3 * ms[1]["margin_to_p_min"],
                      "tvd": ms[1]["u_variation_per_s"], "hd": ms[1]["h_min"]},
          lambda n, tol: (above(n["tv"], 10.0, "input variation, continuous [m/s² per s]"),
                          below(n["tvd"], 1e-3, "input variation, discrete [m/s² per s]"),
                          holds(tol, n["hd"], "smallest h, discrete [m]")),
          ""),
)

# -- lesson 2 -----------------------------------------------------------------------------------
D2 = "disk-2d"
D2_G05, D2_G1, D2_G5 = run(D2, gamma=0.5), run(D2), run(D2, gamma=5.0)
D2_G20, D2_G200 = run(D2, gamma=20.0), run(D2, gamma=200.0)
D2_PLAIN = run(D2, barrier="distance")

DISK_2D = (
    Claim("d2-fig4", D2,
          "The closest distance to the disk shrinks as $\\gamma$ grows: {d05:.0f} mm at "
          "$\\gamma = 0.5$, {d1:.0f} mm at $\\gamma = 1$, {d5:.1f} mm at $\\gamma = 5$ and "
          "{d20:.2f} mm at $\\gamma = 20$.",
          (D2_G05, D2_G1, D2_G5, D2_G20),
          lambda ms: {k: m["dist_min_mm"] for k, m in zip(("d05", "d1", "d5", "d20"), ms,
                                                           strict=True)},
          lambda n, tol: (larger(n["d05"], n["d1"], "closest [mm], γ = 0.5 vs 1"),
                          larger(n["d1"], n["d5"], "closest [mm], γ = 1 vs 5"),
                          larger(n["d5"], n["d20"], "closest [mm], γ = 5 vs 20")),
          "Fig. 4"),
    Claim("d2-fig5", D2,
          "$h$ stays positive in every run: its smallest value is {h20:.2g} m² at "
          "$\\gamma = 20$ and {h200:.1g} m² at $\\gamma = 200$, the gain's upper bound.",
          (D2_G20, D2_G200),
          lambda ms: {"h20": ms[0]["h_min"], "h200": ms[1]["h_min"],
                      "d20": ms[0]["dist_min_mm"], "d200": ms[1]["dist_min_mm"]},
          lambda n, tol: (holds(tol, n["d20"], "closest [mm], γ = 20"),
                          holds(tol, n["d200"], "closest [mm], γ = 200"),
                          above(n["h200"], 1e-9, "smallest h at γ = 200 [m²]")),
          "Fig. 5"),
    Claim("d2-squared", D2,
          "At $\\gamma = 1$ the squared form keeps the point {sq:.0f} mm from the disk, the "
          "plain distance {plain:.0f} mm.",
          (D2_G1, D2_PLAIN),
          lambda ms: {"sq": ms[0]["dist_min_mm"], "plain": ms[1]["dist_min_mm"]},
          lambda n, tol: (larger(n["sq"], n["plain"], "closest [mm], squared vs plain"),),
          "eq. (6)"),
    Claim("d2-projection", D2,
          "In the default run the barrier row acts on {active:.0f} of {steps:.0f} steps, and "
          "on {shaped:.0f} of those the input box acts as well: $u^\\ast$ is then the point "
          "of the box ∩ half-plane nearest to $u_{{des}}$, not the projection onto the "
          "half-plane alone.",
          (D2_G1,),
          lambda ms: {"active": ms[0]["row_active_steps"], "steps": ms[0]["steps"],
                      "shaped": ms[0]["box_shaped_steps"]},
          lambda n, tol: (larger(n["shaped"], n["active"] - n["shaped"],
                                 "steps the box shapes vs steps it does not"),
                          above(n["active"], 10.0, "steps the row acts")),
          "eq. (8)"),
)
