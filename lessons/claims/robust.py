"""Claims of lesson 8 (robust margins: disturbances, mismatch, noise)."""

from __future__ import annotations

from ..core.claims import Claim, between, holds, larger, run, violated

RM = "robust-margins"
RM_DEFAULT = run(RM)
RM_NOMINAL = run(RM, margin="none")
# Every kind of disturbance within the bound (|d| <= d_max = 1 m/s²), worst-case margin.
RM_WITHIN = (run(RM, disturbance=1.0), run(RM, disturbance=0.0),
             *(run(RM, disturbance_kind="sinusoid", frequency=f) for f in (0.5, 2.0, 10.0)),
             *(run(RM, disturbance_kind="random", seed=s) for s in (0, 1, 2)))
RM_BEYOND = run(RM, disturbance=1.5)
RM_WEAK = run(RM, gain=0.8)
RM_NOISY = run(RM, noise=0.002)
RM_ISSF = tuple(run(RM, margin="issf", d_max=d) for d in (0.5, 2.0))
RM_WC05 = run(RM, d_max=0.5)
RM_DISK = tuple(run(RM, robot="disk", disturbance=0.0, d_max=d) for d in (1.0, 2.0))
RM_DISK_NOMINAL = run(RM, robot="disk", margin="none")
RM_BIG = tuple(run(RM, d_max=3.0, condition=c) for c in ("continuous", "discrete"))
LATE = {"delay": 0.02, "delay_assumed": 0.02}
RM_LATE = run(RM, **LATE)
RM_LATE_PUSH = tuple(run(RM, predict_push=True, **LATE, **kw) for kw in (
    {}, {"disturbance_kind": "sinusoid"}, {"disturbance_kind": "random"}, {"disturbance": 0.0}))

ROBUST_MARGINS = (
    Claim("rm-leak", RM,
          "Pushed toward the wall by a constant disturbance at its bound (1 m/s²), the "
          "nominal filter lets the cart {over:.1f} mm past it; with the worst-case margin the "
          "cart stays {gap:.3f} mm clear.",
          (RM_NOMINAL, RM_DEFAULT),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "gap": ms[1]["gap_min_mm"],
                      "hn": ms[0]["h_min"], "hw": ms[1]["h_min"]},
          lambda n, tol: (violated(tol, n["hn"], "smallest h, no margin [m]"),
                          holds(tol, n["hw"], "smallest h, worst-case margin [m]")),
          "ref. [11]"),
    Claim("rm-within", RM,
          "Over eight disturbances within the bound (constant at 0 and at the bound, "
          "sinusoids at 0.5, 2 and 10 Hz, three seeded random ones) the smallest $h$ with the "
          "worst-case margin is {h:.1e} m.",
          RM_WITHIN,
          lambda ms: {"h": min(m["h_min"] for m in ms)},
          lambda n, tol: (holds(tol, n["h"], "smallest h over the disturbances [m]"),),
          ""),
    Claim("rm-beyond", RM,
          "Half again the bound (1.5 m/s²) and the same filter goes {over:.1f} mm through "
          "the wall.",
          (RM_BEYOND,),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "h": ms[0]["h_min"]},
          lambda n, tol: (violated(tol, n["h"], "smallest h, 1.5 × d_max [m]"),),
          ""),
    Claim("rm-mismatch", RM,
          "A drive 20 % weaker than the filter believes, with the same disturbance, goes "
          "{weak:.1f} mm past; position readings off by up to 2 mm, {noisy:.2f} mm.",
          (RM_WEAK, RM_NOISY),
          lambda ms: {"weak": -ms[0]["gap_min_mm"], "noisy": -ms[1]["gap_min_mm"],
                      "hw": ms[0]["h_min"], "hn": ms[1]["h_min"]},
          lambda n, tol: (violated(tol, n["hw"], "smallest h, gain 0.8 [m]"),
                          violated(tol, n["hn"], "smallest h, 2 mm noise [m]")),
          ""),
    Claim("rm-issf", RM,
          "The ISSf term ($\\varepsilon$ = 0.002) keeps the cart {i05:.2f} mm from the wall "
          "at $d_{{max}}$ = 0.5 m/s², where the worst-case margin keeps {w05:.3f} mm, and "
          "{i2:.0f} mm at 2 m/s².",
          (*RM_ISSF, RM_WC05),
          lambda ms: {"i05": ms[0]["gap_min_mm"], "i2": ms[1]["gap_min_mm"],
                      "w05": ms[2]["gap_min_mm"], "h05": ms[0]["h_min"], "h2": ms[1]["h_min"],
                      "hw05": ms[2]["h_min"]},
          lambda n, tol: (holds(tol, n["h05"], "smallest h, ISSf, d_max = 0.5 [m]"),
                          holds(tol, n["h2"], "smallest h, ISSf, d_max = 2 [m]"),
                          holds(tol, n["hw05"], "smallest h, worst case, d_max = 0.5 [m]"),
                          larger(n["i05"], n["w05"], "distance kept at 0.5 m/s², ISSf vs "
                                 "worst case [mm]")),
          "Kolathaya & Ames 2019"),
    Claim("rm-price", RM,
          "The disk robot shows the price plainly: with no disturbance at all the worst-case "
          "filter parks it {g1:.1f} mm short of the disk for $d_{{max}}$ = 1 m/s and "
          "{g2:.1f} mm for 2 m/s, $d_{{max}}/\\gamma$; pushed at the bound without a margin it "
          "sinks {sink:.1f} mm in, $d/\\gamma$.",
          (*RM_DISK, RM_DISK_NOMINAL),
          lambda ms: {"g1": ms[0]["gap_end_mm"], "g2": ms[1]["gap_end_mm"],
                      "sink": -ms[2]["gap_end_mm"], "hn": ms[2]["h_min"]},
          lambda n, tol: (between(n["g1"], 50.0, 200.0, "distance kept, d_max = 1 [mm]"),
                          between(n["g2"], 100.0, 400.0, "distance kept, d_max = 2 [mm]"),
                          violated(tol, n["hn"], "smallest h, disk, no margin [m]")),
          ""),
    Claim("rm-delay", RM,
          "With a 20 ms delay that the predictor knows exactly, the cart still goes "
          "{over:.0f} mm past the wall; predicting the worst push instead keeps it clear under "
          "the constant, sinusoidal and random disturbances (at least {g:.3f} mm), and costs "
          "{g0:.1f} mm of room when nothing pushes at all.",
          (RM_LATE, *RM_LATE_PUSH),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "h": ms[0]["h_min"],
                      "g": min(m["gap_min_mm"] for m in ms[1:4]),
                      "hp": min(m["h_min"] for m in ms[1:4]), "g0": ms[4]["gap_min_mm"],
                      "h0": ms[4]["h_min"]},
          lambda n, tol: (violated(tol, n["h"], "smallest h, nominal predictor [m]"),
                          holds(tol, n["hp"], "smallest h, worst-push predictor [m]"),
                          holds(tol, n["h0"], "smallest h, worst-push predictor, no push [m]"),
                          larger(n["g0"], n["g"], "room kept [mm], no push vs pushed")),
          "ref. [11]"),
    Claim("rm-discrete", RM,
          "At $d_{{max}}$ = 3 m/s², 60 % of the cart's braking, the sampled continuous row "
          "with the worst-case margin lets the cart {over:.1f} mm past the wall; the discrete "
          "row with the same margin keeps $h$ at {hd:.1e} m or above.",
          RM_BIG,
          lambda ms: {"over": -ms[0]["gap_min_mm"], "hc": ms[0]["h_min"],
                      "hd": ms[1]["h_min"]},
          lambda n, tol: (violated(tol, n["hc"], "smallest h, continuous, d_max = 3 [m]"),
                          holds(tol, n["hd"], "smallest h, discrete, d_max = 3 [m]")),
          "ref. [10]"),
)
