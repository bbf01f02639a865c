"""The guide for lesson 7 (many obstacles: conflicting rows, boundary equilibria, a remedy)."""

from __future__ import annotations

from ..claims import by_id, sentence
from ..claims.obstacles import LINE, REACH
from ..core.verdict import against
from ..many_obstacles import ManyObstacles
from .model import Exercise, Guide, Notice, Outcome, choice, table

TOLERANCE = ManyObstacles.tolerance


def _metrics(**values: object) -> dict[str, float]:
    lesson = ManyObstacles(**values)
    lesson.run()
    return lesson.metrics()


def _collinear(prediction: str) -> Outcome:
    m = _metrics(**LINE)
    truth = ("on the disk's boundary, short of the target" if m["final_error"] > REACH
             else "at the target")
    detail = (table([(m["final_error"], m["equilibrium_offset_mm"], m["final_speed"])],
                    ("distance to target [m]", "from c + R(x₀−c)/‖x₀−c‖ [mm]",
                     "final speed [m/s]"))
              + "\n\nOn the line, u_des points straight against the row's normal 2(x − c); "
              "the QP keeps only eᵀu* = −γ(r² − R²)/(2r), which is zero where h = 0.")
    return choice(prediction, truth, detail,
                  against(m["final_error"], REACH, "distance to the target at the end [m]"))


def _small_rotation(prediction: str) -> Outcome:
    m = _metrics(map_grid=6, swirl=20.0)
    pct = 100 * m["stuck_fraction"]
    truth = "yes, some starts stay stuck" if pct > 1.0 else "no, every start gets through"
    detail = (f"{pct:.0f} % of the {m['map_starts']:.0f} starts end stuck at θ = 20°. In the "
              "notch both rows hold with equality and every u_des inside the cone of their "
              "inward normals (30° either side) is answered with u* = 0: turning u_des by "
              "less than that moves which starts arrive there, not what happens once there.")
    return choice(prediction, truth, detail,
                  against(pct, 1.0, "stuck starts at θ = 20° [%]"))


def _double(prediction: str) -> Outcome:
    m = _metrics(system="double", gamma=4.0)
    gap = m[TOLERANCE.metric]
    truth = "it enters a disk" if TOLERANCE.violated(gap) else "it stays clear"
    detail = (table([(m["infeasible_steps"], m["infeasible_conflict_steps"], gap)],
                    ("infeasible steps", "of them rows in conflict", "closest gap [mm]"))
              + "\n\nThe second-order barrier at γ = 4 allows an approach faster than "
              "1 m/s² can brake; once the rows cannot all hold, the fallback's least "
              "violation is not safety.")
    return choice(prediction, truth, detail,
                  TOLERANCE.margin(gap, "closest surface distance, γ = 4 [mm]"))


_CLAIMS = ManyObstacles.claims
MANY_OBSTACLES = Guide(
    notices=(
        Notice("Every disk adds one half-plane in input space; the filter answers with the "
               "input of their intersection with the box nearest to u_des. "
               + sentence(by_id(_CLAIMS, "mo-feasible")), "eq. (3)", "count, the inset"),
        Notice(sentence(by_id(_CLAIMS, "mo-collinear")), "Reis et al. 2021", "x0, target"),
        Notice(sentence(by_id(_CLAIMS, "mo-map")), "Reis et al. 2021", "swirl, map_grid"),
        Notice(sentence(by_id(_CLAIMS, "mo-double")), "Nguyen and Sreenath 2016",
               "system, gamma"),
    ),
    exercises=(
        Exercise("collinear", "Start, disk centre and target lie on one line, the target "
                 "beyond the disk. Where does the robot end?", "Reis et al. 2021", "choice",
                 _collinear, choices=("at the target",
                                      "on the disk's boundary, short of the target")),
        Exercise("rotation", "Turn u_des by θ = 20°, less than the notch's half-angle of 30°. "
                 "Do some starts of a 6 × 6 grid still end stuck?", "Reis et al. 2021",
                 "choice", _small_rotation,
                 choices=("yes, some starts stay stuck", "no, every start gets through")),
        Exercise("double", "With the double integrator at γ = 4 and |u_i| ≤ 1 m/s², does the "
                 "robot stay out of every disk?", "eq. (3)", "choice", _double,
                 choices=("it stays clear", "it enters a disk")),
    ),
)
