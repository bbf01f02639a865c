"""Claims of lesson 7 (many obstacles) and of lesson 2's potential-field filter."""

from __future__ import annotations

from ..core.claims import Claim, above, below, holds, larger, run, violated

REACH = 0.05  # m, the lesson's "reached" distance (lessons/stuck_map.py)
STILL = 1e-3  # m/s, its "at rest"

# -- lesson 7 -----------------------------------------------------------------------------------
MO = "many-obstacles"
LINE = {"count": 1, "obstacle_1": (2.0, 0.0)}  # start (0, 0), disk (2, 0), target (4, 0)
MO_LINE, MO_LINE_SWIRL = run(MO, **LINE), run(MO, **LINE, swirl=20.0)
MO_NOTCH = run(MO)
MO_MAP = tuple(run(MO, map_grid=6, swirl=s) for s in (0.0, 20.0, 45.0))
MO_D3, MO_D4 = run(MO, system="double", gamma=3.0), run(MO, system="double", gamma=4.0)

MANY_OBSTACLES = (
    Claim("mo-collinear", MO,
          "With one disk on the straight line from the start to the target, the robot comes "
          "to rest {err:.2f} m short of the target, {off:.1g} mm from the boundary point "
          "$c + R\\,(x_0 - c)/\\lVert x_0 - c \\rVert$ that the closed form predicts.",
          (MO_LINE,),
          lambda ms: {"err": ms[0]["final_error"], "off": ms[0]["equilibrium_offset_mm"],
                      "v": ms[0]["final_speed"]},
          lambda n, tol: (above(n["err"], REACH, "distance to the target at the end [m]"),
                          below(n["off"], 1.0, "distance from the predicted point [mm]"),
                          below(n["v"], STILL, "speed at the end [m/s]")),
          "Reis et al."),
    Claim("mo-swirl", MO,
          "Rotating $u_{{des}}$ by $\\theta = 20°$ breaks the symmetry: from the same start "
          "the robot slides round the disk and ends {err:.2g} mm from the target.",
          (MO_LINE_SWIRL,),
          lambda ms: {"err": 1e3 * ms[0]["final_error"], "gap": ms[0]["gap_min_mm"]},
          lambda n, tol: (below(n["err"], 1e3 * REACH, "distance to the target [mm]"),
                          holds(tol, n["gap"], "closest surface distance [mm]")),
          ""),
    Claim("mo-notch", MO,
          "Two overlapping disks make a notch: from the default start the robot ends in it "
          "with {active:.0f} rows active and at rest, {err:.2f} m short of the target.",
          (MO_NOTCH,),
          lambda ms: {"active": ms[0]["active_final"], "err": ms[0]["final_error"],
                      "v": ms[0]["final_speed"]},
          lambda n, tol: (larger(n["active"], 1.0, "rows active at the end vs one"),
                          above(n["err"], REACH, "distance to the target [m]"),
                          below(n["v"], STILL, "speed at the end [m/s]")),
          "Reis et al."),
    Claim("mo-map", MO,
          "On a 6 × 6 grid of starts ({n:.0f} outside the disks), {s0:.0f} % end stuck "
          "without a remedy. A rotation of $\\theta = 20°$ bends the default start's path "
          "past the notch (it ends {e20:.2g} mm from the target) but still leaves {s20:.0f} % "
          "of the starts stuck; $\\theta = 45°$ leaves {s45:.0f} %.",
          MO_MAP,
          lambda ms: {"s0": 100 * ms[0]["stuck_fraction"], "s20": 100 * ms[1]["stuck_fraction"],
                      "s45": 100 * ms[2]["stuck_fraction"], "n": ms[0]["map_starts"],
                      "e20": 1e3 * ms[1]["final_error"]},
          lambda n, tol: (larger(n["s0"], n["s45"], "stuck starts [%], θ = 0 vs 45°"),
                          above(n["s20"], 1.0, "stuck starts [%], θ = 20°"),
                          below(n["s45"], 1.0, "stuck starts [%], θ = 45°"),
                          below(n["e20"], 1e3 * REACH, "default start, θ = 20°: distance to "
                                "the target [mm]")),
          ""),
    Claim("mo-feasible", MO,
          "With the single integrator no step is infeasible ({n0:.0f} in the notch run, "
          "{n1:.0f} in the collinear one): while every $h \\ge 0$, $u = 0$ meets every row.",
          (MO_NOTCH, MO_LINE),
          lambda ms: {"n0": ms[0]["infeasible_steps"], "n1": ms[1]["infeasible_steps"],
                      "g0": ms[0]["gap_min_mm"], "g1": ms[1]["gap_min_mm"]},
          lambda n, tol: (below(n["n0"], 0.5, "infeasible steps, notch"),
                          below(n["n1"], 0.5, "infeasible steps, collinear"),
                          holds(tol, n["g0"], "closest surface distance, notch [mm]"),
                          holds(tol, n["g1"], "closest surface distance, collinear [mm]")),
          "eq. (3)"),
    Claim("mo-double", MO,
          "With the double integrator and $|u_i| \\le 1$ m/s², the second-order barrier keeps "
          "every disk clear at $\\gamma = 3$ ({n3:.0f} infeasible steps). At $\\gamma = 4$ it "
          "lets the robot come in faster than the box can brake: {n4:.0f} steps are "
          "infeasible, {nc:.0f} of them because two rows that each could hold exclude each "
          "other, and the robot enters a disk by {pen:.0f} mm.",
          (MO_D3, MO_D4),
          lambda ms: {"n3": ms[0]["infeasible_steps"], "g3": ms[0]["gap_min_mm"],
                      "n4": ms[1]["infeasible_steps"], "nc": ms[1]["infeasible_conflict_steps"],
                      "pen": -ms[1]["gap_min_mm"], "g4": ms[1]["gap_min_mm"]},
          lambda n, tol: (below(n["n3"], 0.5, "infeasible steps, γ = 3"),
                          holds(tol, n["g3"], "closest surface distance, γ = 3 [mm]"),
                          above(n["nc"], 3.0, "steps where two feasible rows conflict"),
                          violated(tol, n["g4"], "closest surface distance, γ = 4 [mm]")),
          ""),
)

# -- lesson 2's potential field -------------------------------------------------------------------
D2 = "disk-2d"
D2_CBF, D2_APF = run(D2), run(D2, filter="apf")
BEHIND = {"obstacle": (1.25, 1.25), "target": (2.5, 2.5)}  # start, centre, target on a diagonal
D2_B_CBF, D2_B_APF = run(D2, **BEHIND), run(D2, **BEHIND, filter="apf")
D2_B_CBF20, D2_B_APF20 = run(D2, **BEHIND, dt=0.02), run(D2, **BEHIND, filter="apf", dt=0.02)

DISK_2D_APF = (
    Claim("d2-apf-onset", D2,
          "In the default scene the CBF ($\\gamma = 1$) first changes the box-clipped "
          "$u_{{des}}$ {cbf:.2f} m from the surface; the potential field ($\\eta = 0.01$ "
          "m⁴/s, $\\rho_0 = 0.5$ m) only {apf:.2f} m from it, once its push outgrows the "
          "box, and it passes {dapf:.0f} mm from the disk against the CBF's {dcbf:.0f} mm.",
          (D2_CBF, D2_APF),
          lambda ms: {"cbf": ms[0]["acts_from"], "apf": ms[1]["acts_from"],
                      "dcbf": ms[0]["dist_min_mm"], "dapf": ms[1]["dist_min_mm"]},
          lambda n, tol: (larger(n["cbf"], n["apf"], "clearance where each first acts [m]"),
                          holds(tol, n["dapf"], "closest distance, potential field [mm]")),
          "ref. [13]"),
    Claim("d2-apf-path", D2,
          "Its path is {la:.2f} m long (the CBF's {lc:.2f} m) and strays at most {da:.2f} m "
          "from the unobstructed run at the same instant, the CBF's {dc:.2f} m.",
          (D2_CBF, D2_APF),
          lambda ms: {"lc": ms[0]["path_length"], "la": ms[1]["path_length"],
                      "dc": ms[0]["deviation_max"], "da": ms[1]["deviation_max"]},
          lambda n, tol: (larger(n["dc"], n["da"], "largest deviation [m], CBF vs field"),),
          ""),
    Claim("d2-apf-minimum", D2,
          "With start, centre and target on one diagonal, both stop short: the CBF "
          "{cbf:.1f} mm from the surface, still creeping towards it, the potential field at "
          "rest {apf:.0f} mm from it, {err:.2f} m from the target.",
          (D2_B_CBF, D2_B_APF),
          lambda ms: {"cbf": ms[0]["dist_min_mm"], "apf": ms[1]["dist_min_mm"],
                      "err": ms[1]["final_error"], "errc": ms[0]["final_error"],
                      "tv": ms[1]["u_variation_per_s"]},
          lambda n, tol: (above(n["err"], REACH, "field: distance to the target [m]"),
                          above(n["errc"], REACH, "CBF: distance to the target [m]"),
                          larger(n["apf"], n["cbf"], "where each stops [mm], field vs CBF")),
          "Khatib 1986"),
    Claim("d2-apf-chatter", D2,
          "Held for 20 ms instead of 1 ms, the potential field no longer settles there: its "
          "input jumps by {tv:.0f} m/s per second over the last second and the path grows to "
          "{length:.1f} m, while the CBF at the same period changes by {tvc:.1g} m/s per "
          "second.",
          (D2_B_CBF20, D2_B_APF20),
          lambda ms: {"tv": ms[1]["u_variation_per_s"], "length": ms[1]["path_length"],
                      "tvc": ms[0]["u_variation_per_s"]},
          lambda n, tol: (above(n["tv"], 10.0, "field's input variation [m/s per s]"),
                          below(n["tvc"], 1.0, "CBF's input variation [m/s per s]")),
          ""),
)
