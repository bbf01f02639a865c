"""Guides for lessons 1 (phase plane) and 2 (2-D disk)."""

from __future__ import annotations

from ..claims import by_id, sentence
from ..core.verdict import compared
from ..disk_2d import Disk2D
from ..phase_plane import PhasePlane
from .model import MM_BANDS, Exercise, Guide, Notice, Outcome, band, band_margin, choice, table


def _phase_margin(gamma: float) -> float:
    lesson = PhasePlane(gamma=gamma)
    lesson.run()
    return lesson.metrics()["margin_to_p_min"]


def _closer_gamma(prediction: str) -> Outcome:
    rows = [(g, 1e3 * _phase_margin(g)) for g in (1.0, 25.0)]
    truth = "γ = 25" if rows[1][1] < rows[0][1] else "γ = 1"
    return choice(prediction, truth, table(rows, ("γ [1/s]", "closest to p_m [mm]")),
                  compared(rows[1][1], rows[0][1], "closest approach, γ = 25 against γ = 1"))


def _p_d_moves(prediction: str) -> Outcome:
    before, after = (PhasePlane(u_max=u).braking_points()[1] for u in (5.0, 1.0))
    truth = "away from p_m" if after > before else "toward p_m"
    detail = (f"p_d = p_m + v_m²/(2u_M): {before:.3g} m with u_M = 5 m/s², {after:.3g} m with "
              "u_M = 1 m/s² — a weaker push needs a longer run-up to stop in time.")
    p_m = PhasePlane().p["p_min"]
    return choice(prediction, truth, detail,
                  compared(after - p_m, before - p_m, "p_d's distance from p_m, u_M = 1 vs 5"))


def _phase_margin_mm(prediction: str) -> Outcome:
    margin = 1e3 * _phase_margin(5.0)
    truth = band(margin)
    return choice(prediction, truth, f"At γ = 5 the cart comes within {margin:.3g} mm of "
                  "p_m = −1 m and never reaches it. It does not come to rest there: once the "
                  "filter holds it at the wall, the sampled command chatters from step to step "
                  "around zero velocity, and the cart hovers a fraction of a millimetre off the "
                  "wall. A larger γ lets it approach closer; no γ takes it through.",
                  band_margin(margin, "closest approach to p_m [mm]"))


PHASE_PLANE = Guide(
    notices=(
        Notice("The safe set is not the box of bounds: near p_M while still moving right, no "
               "input within u_m can stop the cart in time. Its corners are the braking "
               "parabolas through p_D and p_d.", "Fig. 2, eq. (5)", "u_min, u_max"),
        Notice(sentence(by_id(PhasePlane.claims, "pp-fig3")), "Fig. 3", "gamma"),
        Notice("Each of h₁…h₄ becomes one row a·u ≥ b of the QP, and the filter changes u_des "
               "only when a row would be violated. h₃ and h₄ hold the input in their derivative "
               "everywhere; h₁ and h₂ only on their braking branch: on the other one (h₁ for "
               "v ≤ 0, h₂ for v > 0) and at v = 0 the row's input coefficient is zero.",
               "eqs. (2)–(3), (5)", "Live QP panel"),
        Notice(sentence(by_id(PhasePlane.claims, "pp-chatter")), "sampling",
               "input plot, condition"),
    ),
    exercises=(
        Exercise("closer", "The nominal input pushes the cart left (u_des = −1 m/s²). Which run "
                 "gets closer to the lower wall p_m: γ = 1 or γ = 25?", "Fig. 3", "choice",
                 _closer_gamma, choices=("γ = 1", "γ = 25")),
        Exercise("p_d", "Lower u_M from 5 to 1 m/s². Does the point p_d, where the lower-left "
                 "braking parabola meets v_m, move toward p_m or away from it?", "Fig. 2",
                 "choice", _p_d_moves, choices=("toward p_m", "away from p_m")),
        Exercise("margin", "At γ = 5, how close to the wall p_m does the cart get?",
                 "Fig. 3", "choice", _phase_margin_mm, choices=MM_BANDS),
    ),
)


def _form_distance(prediction: str) -> Outcome:
    rows = []
    for form in ("squared", "distance"):
        lesson = Disk2D(barrier=form, gamma=1.0)
        lesson.run()
        rows.append((form, lesson.metrics()["dist_min"]))
    truth = "squared (eq. 6)" if rows[0][1] > rows[1][1] else "plain distance"
    detail = (table(rows, ("barrier", "closest distance [m]")) + "\n\nAt the same γ the squared "
              "form allows ṙ ≥ −γ(r − R)(r + R)/(2r), a slower approach than the distance "
              "form's ṙ ≥ −γ(r − R) for every r > R: it is the more cautious one.")
    return choice(prediction, truth, detail,
                  compared(rows[0][1], rows[1][1], "closest distance, squared against plain"))


def _gamma_distance(prediction: str) -> Outcome:
    rows = []
    for g in (1.0, 2.0):
        lesson = Disk2D(gamma=g)
        lesson.run()
        rows.append((g, lesson.metrics()["dist_min"]))
    truth = "it shrinks" if rows[1][1] < rows[0][1] else "it grows"
    return choice(prediction, truth, table(rows, ("γ [1/s]", "closest distance [m]")),
                  compared(rows[1][1], rows[0][1], "closest distance, γ = 2 against γ = 1"))


def _field_or_barrier(prediction: str) -> Outcome:
    rows = []
    for f in ("cbf", "apf"):
        lesson = Disk2D(filter=f)
        lesson.run()
        m = lesson.metrics()
        rows.append((f, m["acts_from"], m["dist_min_mm"], m["deviation_max"]))
    truth = "the CBF" if rows[0][1] > rows[1][1] else "the potential field"
    detail = (table(rows, ("filter", "first acts at clearance [m]", "closest [mm]",
                           "largest deviation [m]"))
              + "\n\nThe field's push exists from ρ₀ = 0.5 m on, but while u_des is far outside "
              "the box the clip hides it; the CBF's row binds as soon as u_des would make h "
              "fall faster than γh allows, which at γ = 1 is more than a metre away.")
    return choice(prediction, truth, detail,
                  compared(rows[0][1], rows[1][1], "clearance where each first acts, CBF "
                           "against field"))


DISK_2D = Guide(
    notices=(
        Notice("The filter picks the admissible input nearest to u_des. "
               + sentence(by_id(Disk2D.claims, "d2-projection")) + " The inset draws it in "
               "control space.", "eqs. (7)–(8)", "drag the obstacle"),
        Notice(sentence(by_id(Disk2D.claims, "d2-fig4")) + " "
               + sentence(by_id(Disk2D.claims, "d2-fig5")), "Figs. 4–5", "gamma"),
        Notice("The barrier's form matters at equal γ. "
               + sentence(by_id(Disk2D.claims, "d2-squared")), "eq. (6)", "barrier"),
        Notice(sentence(by_id(Disk2D.claims, "d2-apf-minimum")), "ref. [13], Khatib 1986",
               "filter, eta, rho0"),
    ),
    exercises=(
        Exercise("form", "At γ = 1, which barrier keeps the point farther from the disk: the "
                 "squared clearance of eq. (6) or the plain distance ‖x − x_obs‖ − R?",
                 "eq. (6)", "choice", _form_distance,
                 choices=("squared (eq. 6)", "plain distance")),
        Exercise("gamma", "Double γ from 1 to 2. Does the closest distance to the disk grow or "
                 "shrink?", "Fig. 4", "choice", _gamma_distance,
                 choices=("it grows", "it shrinks")),
        Exercise("field", "Switch between filter = cbf (γ = 1) and filter = apf (η = 0.01, "
                 "ρ₀ = 0.5 m) on the default scene. Which one changes the applied input "
                 "farther from the disk?", "ref. [13]", "choice", _field_or_barrier,
                 choices=("the CBF", "the potential field")),
    ),
)
