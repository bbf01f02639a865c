"""Claims of lesson 1's high-order option (`barrier = hocbf`): the position-only barrier as a
high-order CBF under both conditions, and a state it lets in but cannot save."""

from __future__ import annotations

from ..core.claims import Claim, above, holds, run, violated

PP = "phase-plane"
HO_PUSH = tuple(run(PP, barrier="hocbf", u_des=5.0, condition=c)
                for c in ("continuous", "discrete"))
# p = 0 at v = -3.5 m/s toward p_m = -1: ψ₁ = α₁(p - p_m) + v = 1.5 with α₁ = 5, yet stopping
# at u_M = 5 m/s² takes 3.5²/10 = 1.225 m.
LOST = {"alpha1": 5.0, "alpha2": 5.0, "v_min": -4.0, "v_max": 4.0, "p0": 0.0, "v0": -3.5,
        "u_des": 0.0, "duration": 1.5}
HO_LOST, BR_LOST = run(PP, barrier="hocbf", **LOST), run(PP, barrier="braking", **LOST)

HOCBF = (
    Claim("pp-hocbf", PP,
          "With $\\alpha_1 = 2$, $\\alpha_2 = 5$ and $u_{{des}} = 5$ m/s² the high-order "
          "barrier brings the cart to {gc:.2g} mm of $p_M$ under the continuous condition and "
          "{gd:.2g} mm under the discrete one, with no infeasible step.",
          HO_PUSH,
          lambda ms: {"gc": 1e3 * ms[0]["margin_to_p_max"], "gd": 1e3 * ms[1]["margin_to_p_max"],
                      "hc": ms[0]["h_min"], "hd": ms[1]["h_min"],
                      "n": ms[0]["infeasible_steps"] + ms[1]["infeasible_steps"]},
          lambda n, tol: (holds(tol, n["hc"], "smallest h, HOCBF, continuous"),
                          holds(tol, n["hd"], "smallest h, HOCBF, discrete"),
                          holds(tol, -n["n"], "infeasible steps, negated (0: none)")),
          "Xiao & Belta 2019"),
    Claim("pp-hocbf-lost", PP,
          "With the velocity bounds widened to $\\pm 4$ m/s and $u_{{des}} = 0$, started at "
          "$p = 0$ with $v = -3.5$ m/s ($\\alpha_1 = \\alpha_2 = 5$), where "
          "$\\psi_1 = 1.5$ m/s calls the state safe, the filter finds no admissible input on "
          "{n:.0f} steps and the cart runs {over:.0f} mm past $p_m$; the braking barrier "
          "marks that start as already lost ($h_2$ = {h2:.3f} m).",
          (HO_LOST, BR_LOST),
          lambda ms: {"n": ms[0]["infeasible_steps"], "over": -1e3 * ms[0]["margin_to_p_min"],
                      "past": ms[0]["margin_to_p_min"], "h2": ms[1]["h_min"]},
          lambda n, tol: (above(n["n"], 1.0, "infeasible steps, HOCBF"),
                          violated(tol, n["past"], "room left to p_m, HOCBF [m]"),
                          violated(tol, n["h2"], "smallest h, braking barrier [m]")),
          "eq. (5)"),
)
