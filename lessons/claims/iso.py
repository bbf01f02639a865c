"""Claims of lesson 9 (ISO/TS 15066 beside the CBF). Its runs cost a few seconds each; the
claims share thirteen."""

from __future__ import annotations

from ..core.claims import Claim, below, holds, larger, run, violated

ISO = "iso-15066"
SSM, CBF, PFL = run(ISO, mode="ssm"), run(ISO), run(ISO, mode="pfl")
PACES = (0.5, 0.75)  # the replay speeds of the sweep below the recorded one (1, above)
SWEEP = tuple((run(ISO, mode="ssm", speed=s), run(ISO, speed=s)) for s in PACES)
FAST_SSM, FAST_CBF = run(ISO, mode="ssm", speed=1.5), run(ISO, speed=1.5)
STILL = run(ISO, mode="ssm", v_h=0.0)
CHEST = run(ISO, mode="pfl", body_region="chest")
HARD = run(ISO, a_max=6.0)  # lesson 5's braking
SCALE = run(ISO, mode="ssm", ssm_response="scale")


def _gain(a: float, b: float) -> float:
    """How much more a is than b, in per cent of b."""
    return 100.0 * (a / b - 1.0)


ISO_15066 = (
    Claim("iso-progress", ISO,
          "On the shipped recording SSM completes {ssm:.2f} line cycles in 30 s and the CBF at "
          "the same protective distance {cbf:.2f}, {gain:.0f} % more, each within its own rule "
          "(SSM's separation from the moving arm stays {rs:.2f} m above $C + Z_d + Z_r$, the "
          "CBF's $h$ {rc:.3f} m or above).",
          (SSM, CBF),
          lambda ms: {"ssm": ms[0]["progress"], "cbf": ms[1]["progress"],
                      "gain": _gain(ms[1]["progress"], ms[0]["progress"]),
                      "rs": ms[0]["rule_margin"], "rc": ms[1]["rule_margin"]},
          lambda n, tol: (larger(n["cbf"], n["ssm"], "cycles, CBF vs SSM"),
                          holds(tol, n["rs"], "SSM's rule margin [m]"),
                          holds(tol, n["rc"], "the CBF's smallest h [m]")),
          "the article's title; ISO/TS 15066"),
    Claim("iso-stopped", ISO,
          "SSM holds the task for {ts:.1f} s in protective stops (number triggered: {n:.0f}), "
          "as long as the person works within $S_p$ of the arm; the CBF's task waits "
          "{tc:.1f} s, only while "
          "the box blocks the arm's way.",
          (SSM, CBF),
          lambda ms: {"ts": ms[0]["time_stopped"], "tc": ms[1]["time_stopped"],
                      "n": ms[0]["protective_stops"]},
          lambda n, tol: (larger(n["ts"], n["tc"], "seconds without progress, SSM vs CBF"),
                          below(n["n"], 4.0, "protective stops")),
          ""),
    Claim("iso-scale", ISO,
          "Scaling SSM's speed down instead of stopping changes little here: {p:.2f} cycles, "
          "{ts:.1f} s without progress. While the person is within $S_p$ of a standing arm "
          "({s0:.2f} m), no speed is slow enough.",
          (SCALE, CBF),
          lambda ms: {"p": ms[0]["progress"], "ts": ms[0]["time_stopped"],
                      "s0": ms[0]["S_p_at_rest"], "cbf": ms[1]["progress"],
                      "r": ms[0]["rule_margin"]},
          lambda n, tol: (larger(n["cbf"], n["p"], "cycles, CBF vs SSM scaling"),
                          holds(tol, n["r"], "SSM's rule margin, scaling [m]")),
          "ISO/TS 15066"),
    Claim("iso-distance", ISO,
          "As safe, and differently so: SSM lets the person bring the box right up to the "
          "stopped arm (closest {ds:.3f} m, the corner inside a link's sphere), which the "
          "standard permits, while the CBF never lets it nearer than {dc:.2f} m, beyond its "
          "$d_s$ = {d_s:.3f} m.",
          (SSM, CBF),
          lambda ms: {"ds": ms[0]["d_min"], "dc": ms[1]["d_min"], "d_s": ms[1]["d_s"]},
          lambda n, tol: (larger(n["dc"], n["ds"], "closest approach, CBF vs SSM [m]"),
                          larger(n["dc"], n["d_s"], "the CBF's closest approach vs d_s [m]")),
          ""),
    Claim("iso-sweep", ISO,
          "With the person at half and three quarters of the recorded pace, the CBF completes "
          "{g05:.0f} % and {g075:.0f} % more cycles than SSM, both within their rules.",
          tuple(r for pair in SWEEP for r in pair),
          lambda ms: {"g05": _gain(ms[1]["progress"], ms[0]["progress"]),
                      "g075": _gain(ms[3]["progress"], ms[2]["progress"]),
                      "p05": ms[1]["progress"], "s05": ms[0]["progress"],
                      "p075": ms[3]["progress"], "s075": ms[2]["progress"],
                      "r": min(m["rule_margin"] for m in ms)},
          lambda n, tol: (larger(n["p05"], n["s05"], "cycles at 0.5×, CBF vs SSM"),
                          larger(n["p075"], n["s075"], "cycles at 0.75×, CBF vs SSM"),
                          holds(tol, n["r"], "smallest rule margin over the sweep [m]")),
          ""),
    Claim("iso-fast", ISO,
          "At 1.5 × the pace the person closes in faster than the arm can retreat at "
          "$a_{{max}}$: the CBF's $h$ dips to {h:.3f} m and its rule is broken, though it "
          "still keeps {d:.2f} m; SSM's rule holds ({rs:.2f} m).",
          (FAST_SSM, FAST_CBF),
          lambda ms: {"h": ms[1]["rule_margin"], "d": ms[1]["d_min"],
                      "rs": ms[0]["rule_margin"]},
          lambda n, tol: (violated(tol, n["h"], "the CBF's smallest h at 1.5× [m]"),
                          holds(tol, n["rs"], "SSM's rule margin at 1.5× [m]")),
          ""),
    Claim("iso-still", ISO,
          "Assume the person stands still ($v_h = 0$) and SSM's stops come too late: the "
          "person gets {over:.2f} m closer to the moving arm than $C + Z_d + Z_r$ allows.",
          (STILL,),
          lambda ms: {"over": -ms[0]["rule_margin"], "r": ms[0]["rule_margin"]},
          lambda n, tol: (violated(tol, n["r"], "SSM's rule margin, v_h = 0 [m]"),),
          "ISO/TS 15066, S_h"),
    Claim("iso-amax", ISO,
          "The match depends on the braking the CBF assumes: with lesson 5's $a_{{max}}$ = "
          "6 m/s² the same $S_p$ gives $d_s$ = {ds6:.2f} m instead of {ds4:.3f} m, and the CBF "
          "completes {p6:.2f} cycles instead of {p4:.2f}, still within its rule.",
          (CBF, HARD),
          lambda ms: {"ds4": ms[0]["d_s"], "ds6": ms[1]["d_s"], "p4": ms[0]["progress"],
                      "p6": ms[1]["progress"], "r": ms[1]["rule_margin"]},
          lambda n, tol: (larger(n["p4"], n["p6"], "cycles, a_max = 4 vs 6"),
                          larger(n["ds6"], n["ds4"], "d_s, a_max = 6 vs 4 [m]"),
                          holds(tol, n["r"], "the CBF's smallest h, a_max = 6 [m]")),
          "eq. (17)"),
    Claim("iso-pfl", ISO,
          "Power and force limiting for the hands ($v_{{max}}$ = {v:.2f} m/s) lets the arm "
          "touch the box corner {n:.0f} times, at {w:.2f} m/s at most, and completes {p:.2f} "
          "cycles; for the chest ($v_{{max}}$ = {vc:.2f} m/s) it keeps clear ({dc:.3f} m) "
          "and completes {pc:.2f}.",
          (PFL, CHEST, SSM),
          lambda ms: {"v": ms[0]["v_permitted"], "n": ms[0]["contacts"],
                      "w": ms[0]["contact_speed"], "p": ms[0]["progress"],
                      "vc": ms[1]["v_permitted"], "dc": ms[1]["d_min"],
                      "pc": ms[1]["progress"], "pssm": ms[2]["progress"],
                      "r": min(ms[0]["rule_margin"], ms[1]["rule_margin"])},
          lambda n, tol: (holds(tol, n["r"], "PFL's braking room at contact [m]"),
                          larger(n["v"], n["w"], "v_max vs the fastest contact [m/s]"),
                          larger(n["p"], n["pssm"], "cycles, PFL vs SSM"),
                          larger(n["pc"], n["pssm"], "cycles, PFL (chest) vs SSM")),
          "ISO/TS 15066 Annex A"),
)
