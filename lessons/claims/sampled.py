"""Claims of lesson 6 (sampled data, delay, and the discrete-time condition)."""

from __future__ import annotations

from ..core.claims import Claim, below, holds, larger, run, violated

SD = "sampled-data"
PERIODS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)  # the lesson's sweep values
SD_DEFAULT = run(SD)
SD_50_NOW, SD_60_NOW = (run(SD, control_period=T, delay=0.0) for T in (0.05, 0.06))
SD_DISCRETE = tuple(run(SD, condition="discrete", control_period=T) for T in PERIODS)
SD_10 = run(SD, control_period=0.01)
SD_10_D = run(SD, control_period=0.01, condition="discrete")
SD_LATE = run(SD, control_period=0.02, delay=0.05)
SD_LATE_D = run(SD, control_period=0.02, delay=0.05, condition="discrete")

SAMPLED_DATA = (
    Claim("sd-defaults", SD,
          "At the defaults ($T$ = 50 ms, $\\tau$ = 20 ms) the continuous condition lets the "
          "cart {over:.2f} mm past the wall.",
          (SD_DEFAULT,),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "h": ms[0]["h_min"]},
          lambda n, tol: (violated(tol, n["h"], "smallest h, defaults [m]"),),
          "eq. (2)"),
    Claim("sd-no-delay", SD,
          "Without the delay the same 50 ms period still stops the cart {g50:.2f} mm short "
          "of the wall; at 60 ms it goes {o60:.2f} mm past.",
          (SD_50_NOW, SD_60_NOW),
          lambda ms: {"g50": ms[0]["gap_min_mm"], "o60": -ms[1]["gap_min_mm"],
                      "h50": ms[0]["h_min"], "h60": ms[1]["h_min"]},
          lambda n, tol: (holds(tol, n["h50"], "smallest h, T = 50 ms, τ = 0 [m]"),
                          violated(tol, n["h60"], "smallest h, T = 60 ms, τ = 0 [m]")),
          ""),
    Claim("sd-discrete", SD,
          "The discrete condition keeps $h \\ge 0$ to round-off at every period of the sweep, "
          "1 to 200 ms with $\\tau$ = 20 ms: its smallest $h$ over all of them lies within "
          "10⁻¹² m of zero.",
          SD_DISCRETE,
          lambda ms: {"h": min(m["h_min"] for m in ms)},
          lambda n, tol: (holds(tol, n["h"], "smallest h over the sweep, discrete [m]"),
                          below(min(n["h"], 0.0), 1e-12, "dip below zero [m]")),
          "ref. [10]"),
    Claim("sd-closer", SD,
          "At $T$ = 10 ms the discrete condition lets the cart settle within 10⁻⁶ mm of the "
          "wall, where the continuous one stops {gc:.2f} mm short.",
          (SD_10, SD_10_D),
          lambda ms: {"gc": ms[0]["gap_min_mm"], "gd": ms[1]["gap_min_mm"],
                      "hd": ms[1]["h_min"], "hc": ms[0]["h_min"]},
          lambda n, tol: (larger(n["gc"], n["gd"], "closest [mm], continuous vs discrete"),
                          below(n["gd"], 1e-6, "closest, discrete [mm]"),
                          holds(tol, n["hd"], "smallest h, discrete [m]"),
                          holds(tol, n["hc"], "smallest h, continuous [m]")),
          ""),
    Claim("sd-delay", SD,
          "With $T$ = 20 ms and $\\tau$ = 50 ms the continuous condition goes {over:.1f} mm "
          "through the wall; the discrete one, which predicts the state at the moment its "
          "command lands, stays {gd:.4f} mm clear.",
          (SD_LATE, SD_LATE_D),
          lambda ms: {"over": -ms[0]["gap_min_mm"], "gd": ms[1]["gap_min_mm"],
                      "hc": ms[0]["h_min"], "hd": ms[1]["h_min"]},
          lambda n, tol: (violated(tol, n["hc"], "smallest h, continuous [m]"),
                          holds(tol, n["hd"], "smallest h, discrete [m]")),
          "ref. [11]"),
)
