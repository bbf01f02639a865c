"""Claims of lessons 3 (PUMA wrist, kinematic CBF) and 4 (energy CBF)."""

from __future__ import annotations

from ..core.claims import Claim, above, below, between, holds, larger, run, violated

# -- lesson 3 -----------------------------------------------------------------------------------
PW = "puma-wrist"
PW_G5, PW_G1, PW_G20, PW_G200 = run(PW), run(PW, gamma=1.0), run(PW, gamma=20.0), \
    run(PW, gamma=200.0)
PW_OFF = run(PW, filter_on=False)

PUMA_WRIST = (
    Claim("pw-fig7", PW,
          "At the article's $\\gamma = 5$ the smallest $h$ is {h:.2g} m²: a gap of "
          "**{gap:.1f} mm** between the spheres, not the 3.2 cm printed in the article.",
          (PW_G5,),
          lambda ms: {"h": ms[0]["h_min"], "gap": ms[0]["gap_min_mm"]},
          lambda n, tol: (holds(tol, n["gap"], "closest gap [mm], γ = 5"),
                          below(n["gap"], 32.0, "closest gap against the article's 3.2 cm")),
          "Fig. 7"),
    Claim("pw-fig6", PW,
          "With the filter off the wrist sphere runs {over:.0f} mm into the obstacle.",
          (PW_OFF,),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "gap": ms[0]["gap_min_mm"]},
          lambda n, tol: (violated(tol, n["gap"], "closest gap without the filter [mm]"),),
          "Fig. 6"),
    Claim("pw-gamma", PW,
          "A larger $\\gamma$ lets the wrist closer: {g1:.0f} mm at $\\gamma = 1$, "
          "{g5:.1f} mm at $\\gamma = 5$, {g20:.3f} mm at $\\gamma = 20$.",
          (PW_G1, PW_G5, PW_G20),
          lambda ms: {"g1": ms[0]["gap_min_mm"], "g5": ms[1]["gap_min_mm"],
                      "g20": ms[2]["gap_min_mm"]},
          lambda n, tol: (larger(n["g1"], n["g5"], "closest gap [mm], γ = 1 vs 5"),
                          larger(n["g5"], n["g20"], "closest gap [mm], γ = 5 vs 20")),
          "eq. (12)"),  # the article runs this scene at γ = 5 only: no figure compares γ
    Claim("pw-sampling", PW,
          "Up to $\\gamma = 200$, the gain's bound, the gap stays positive ({g200:.4f} mm at "
          "$\\gamma = 200$): the held step's curved arc costs nothing measurable.",
          (PW_G200,),
          lambda ms: {"g200": ms[0]["gap_min_mm"]},
          lambda n, tol: (holds(tol, n["g200"], "closest gap [mm], γ = 200"),),
          ""),
)

# -- lesson 4 -----------------------------------------------------------------------------------
EC = "energy-cbf"


def _ec(**values: object):
    return run(EC, ghosts=False, **values)


EK = {g: _ec(mode="kinematic", gamma=g) for g in (2.0, 3.0, 5.0, 20.0)}
EE = {g: _ec(mode="energy", gamma=g) for g in (5.0, 20.0, 50.0, 200.0)}
ED = {g: _ec(mode="energy", condition="discrete", gamma=g) for g in (20.0, 200.0, 2000.0)}
EE_300 = _ec(mode="energy", gamma=5.0, gamma_e=300.0)
EE_DT5 = _ec(mode="energy", gamma=200.0, dt=0.005)
EN = _ec(mode="none")

ENERGY_CBF = (
    Claim("ec-fig8", EC,
          "The kinematic filter keeps the wrist clear at $\\gamma = 2$ and 3 ({k2:.0f} and "
          "{k3:.0f} mm) but lets it into the obstacle from $\\gamma = 5$: by {o5:.1f} mm at "
          "$\\gamma = 5$ and {o20:.1f} mm at $\\gamma = 20$ (unfiltered: {onone:.0f} mm).",
          (EK[2.0], EK[3.0], EK[5.0], EK[20.0], EN),
          lambda ms: {"k2": ms[0]["gap_min_mm"], "k3": ms[1]["gap_min_mm"],
                      "k5": ms[2]["gap_min_mm"], "k20": ms[3]["gap_min_mm"],
                      "none": ms[4]["gap_min_mm"], "o5": -ms[2]["gap_min_mm"],
                      "o20": -ms[3]["gap_min_mm"], "onone": -ms[4]["gap_min_mm"]},
          lambda n, tol: (holds(tol, n["k2"], "kinematic, γ = 2 [mm]"),
                          holds(tol, n["k3"], "kinematic, γ = 3 [mm]"),
                          violated(tol, n["k5"], "kinematic, γ = 5 [mm]"),
                          violated(tol, n["k20"], "kinematic, γ = 20 [mm]"),
                          violated(tol, n["none"], "no filter [mm]")),
          "Fig. 8"),
    # The continuous energy runs chatter at the obstacle, and a chattering run is sensitive:
    # a start posture moved by 1e-15 rad moves the gap at γ = 5 between 0.32 and 0.36 mm and
    # at γ = 50 between -0.005 and +0.005 mm (tests/test_claims_robust.py). So these
    # sentences state bands and bounds that every such run meets, not digits one run gave.
    Claim("ec-fig9", EC,
          "The energy filter keeps the wrist clear where the kinematic one fails: by about a "
          "third of a millimetre at $\\gamma = 5$ and by a few hundredths of a millimetre at "
          "$\\gamma = 20$, where the arm settles against the safety radius.",
          (EE[5.0], EE[20.0]),
          lambda ms: {"e5": ms[0]["gap_min_mm"], "e20": ms[1]["gap_min_mm"]},
          lambda n, tol: (holds(tol, n["e5"], "energy, γ = 5 [mm]"),
                          between(n["e5"], 0.2, 0.5, "about a third of a mm, γ = 5"),
                          holds(tol, n["e20"], "energy, γ = 20 [mm]"),
                          between(n["e20"], 0.02, 0.1, "a few hundredths of a mm, γ = 20")),
          "Fig. 9"),
    Claim("ec-dips", EC,
          "At $\\mathrm{{d}}t$ = 1 ms the energy filter dips about a hundredth of a "
          "millimetre into the safety radius at $\\gamma = 200$; with $\\gamma_e = 300$ it "
          "enters by more than a tenth of a millimetre already at $\\gamma = 5$; with "
          "$\\mathrm{{d}}t$ = 5 ms and $\\gamma = 200$ ($\\gamma\\,\\mathrm{{d}}t = 1$) it "
          "enters by {ddt:.2f} mm.",
          (EE[200.0], EE_300, EE_DT5),
          lambda ms: {"d200": -ms[0]["gap_min_mm"], "d300": -ms[1]["gap_min_mm"],
                      "ddt": -ms[2]["gap_min_mm"]},
          lambda n, tol: (between(n["d200"], 0.005, 0.03, "dip at γ = 200 [mm]"),
                          violated(tol, -n["d300"], "γ_e = 300, γ = 5 [mm]"),
                          above(n["d300"], 0.1, "more than a tenth of a mm, γ_e = 300"),
                          violated(tol, -n["ddt"], "dt = 5 ms, γ = 200 [mm]")),
          ""),
    Claim("ec-discrete", EC,
          "Under the discrete condition (the cone) the wrist stays clear at every $\\gamma$: "
          "{c20:.3f} mm at $\\gamma = 20$, {c200:.3f} mm at 200 and {c2000:.3f} mm at 2000.",
          (ED[20.0], ED[200.0], ED[2000.0]),
          lambda ms: {"c20": ms[0]["gap_min_mm"], "c200": ms[1]["gap_min_mm"],
                      "c2000": ms[2]["gap_min_mm"]},
          lambda n, tol: tuple(holds(tol, n[k], f"discrete, {k} [mm]")
                               for k in ("c20", "c200", "c2000")),
          "eq. (14)"),
    Claim("ec-stall", EC,
          "At the defaults the arm stalls at the obstacle: $q_1$ ends at {q1:.1f} rad, where "
          "the unfiltered arm turns on to {qn:.2f} rad, and the continuous condition holds it "
          "there by chattering, more than 500 rad/s of jumps in its command per second over "
          "the last second. The discrete condition holds it with a steady command: "
          "{tvd:.1f} rad/s per second.",
          (EE[20.0], EN, ED[20.0]),
          lambda ms: {"q1": ms[0]["q1_final"], "qn": ms[1]["q1_final"],
                      "tv": ms[0]["cmd_variation_per_s"], "tvd": ms[2]["cmd_variation_per_s"]},
          lambda n, tol: (larger(n["qn"], n["q1"], "final q1 [rad], unfiltered vs energy"),
                          above(n["tv"], 500.0, "command variation, continuous [rad/s per s]"),
                          below(n["tvd"], 100.0, "command variation, discrete [rad/s per s]")),
          ""),
)
