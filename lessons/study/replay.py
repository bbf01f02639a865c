"""The guide for lesson 5 (a cobot and a replayed person)."""

from __future__ import annotations

from ..claims import by_id, sentence
from ..core.verdict import compared
from ..human_replay import NEAR_M, HumanReplay
from .model import Exercise, Guide, Notice, Outcome, choice, table

TOLERANCE = HumanReplay.tolerance
NEAR_CM = 100 * NEAR_M


def _metrics(**values: object) -> dict[str, float]:
    lesson = HumanReplay(**values)
    lesson.run()
    return lesson.metrics()


def _predictor(prediction: str) -> Outcome:
    rows = [(on, _metrics(delay=0.15, predictor=on)[TOLERANCE.metric]) for on in (True, False)]
    gap = rows[1][1]
    truth = "it collides" if TOLERANCE.violated(gap) else "it stays clear"
    why = ("Without the predictor the filter reasons about where robot and box were 0.15 s "
           "ago, and its commands land too late." if truth == "it collides" else
           "The delay is short enough here that the state 0.15 s old still speaks for the "
           "state the command lands in.")
    return choice(prediction, truth, table(rows, ("predictor", "smallest gap [mm]"))
                  + f"\n\nA collision is an overlap of the safety radius beyond "
                  f"{TOLERANCE.value:g} mm. {why}",
                  TOLERANCE.margin(gap, "smallest gap without the predictor [mm]"))


def _time_near(prediction: str) -> Outcome:
    rows = [(g, _metrics(gamma=g)["time_near_s"]) for g in (1.0, 10.0)]
    truth = "γ = 1" if rows[0][1] < rows[1][1] else "γ = 10"
    why = ("As in every lesson, a lower γ starts braking earlier and farther away, so the arm "
           "spends less time close to the box (Fig. 13)." if truth == "γ = 1" else
           "Here the larger γ spent less time close to the box, against Fig. 13's trend.")
    return choice(prediction, truth, table(rows, ("γ [1/s]", f"time within {NEAR_CM:g} cm [s]"))
                  + "\n\n" + why,
                  compared(rows[0][1], rows[1][1], "time near the box, γ = 1 against γ = 10"))


HUMAN_REPLAY = Guide(
    notices=(
        Notice("The barrier h(d, ḋ) asks for more room while the box approaches: the braking "
               "distance ḋ²/(2a_max) is added to the distance it needs.", "eq. (17), Fig. 12",
               "a_max"),
        Notice(sentence(by_id(HumanReplay.claims, "hr-fig13")), "Fig. 13", "gamma"),
        Notice("The robot executes commands τ late; the predictor evaluates the barrier where "
               "robot and box will be when the command lands. "
               + sentence(by_id(HumanReplay.claims, "hr-fig14")), "Fig. 14",
               "predictor, delay"),
    ),
    exercises=(
        Exercise("predictor", "Set the actuation delay to 0.15 s and turn the predictor off. "
                 "Does the arm stay clear of the box?", "Fig. 14", "choice", _predictor,
                 choices=("it stays clear", "it collides")),
        Exercise("clearance", f"Which γ keeps the arm within {NEAR_CM:g} cm of the box (beyond "
                 "its safety radius) for less time over the replay: 1 or 10?", "Fig. 13",
                 "choice", _time_near, choices=("γ = 1", "γ = 10")),
    ),
)
