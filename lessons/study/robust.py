"""The guide for lesson 8 (robust margins)."""

from __future__ import annotations

from ..claims import by_id, sentence
from ..robust_margins import RobustMargins
from .model import Exercise, Guide, Notice, Outcome, choice, table

TOLERANCE = RobustMargins.tolerance
MARGIN_CHOICES = ("none", "worst-case", "issf")
SHOWN = {"none": "the nominal row (margin none)", "worst-case": "the worst-case margin",
         "issf": "the ISSf term"}


def _metrics(**values: object) -> dict[str, float]:
    lesson = RobustMargins(**values)
    lesson.run()
    return lesson.metrics()


def _which_holds(prediction: str) -> Outcome:
    """At the bound, constant push: which margins keep the cart off the wall? Asked as
    "which is the only one that leaks"."""
    rows = [(m, _metrics(margin=m)["h_min"]) for m in MARGIN_CHOICES]
    leaking = [m for m, h in rows if TOLERANCE.violated(h)]
    truth = SHOWN[leaking[0]] if len(leaking) == 1 else "more than one"
    return choice(prediction, truth, table(rows, ("margin", "smallest h [m]"))
                  + "\n\nThe nominal row does not see L_g h·d; both margins cover it.",
                  *(TOLERANCE.margin(h, f"smallest h, {m} [m]") for m, h in rows))


def _beyond(prediction: str) -> Outcome:
    h = _metrics(disturbance=1.5)["h_min"]
    truth = "it goes through the wall" if TOLERANCE.violated(h) else "it stays clear"
    why = ("The margin covers the bound it was given, 1 m/s²; half again as much is outside "
           "its promise." if truth == "it goes through the wall" else
           "The margin had slack to spare at these settings.")
    return choice(prediction, truth, table([("1.5 × d_max", h)], ("disturbance",
                                                                   "smallest h [m]"))
                  + "\n\n" + why, TOLERANCE.margin(h, "smallest h, 1.5 × d_max [m]"))


def _weak_drive(prediction: str) -> Outcome:
    h = _metrics(gain=0.8)["h_min"]
    truth = "it goes through the wall" if TOLERANCE.violated(h) else "it stays clear"
    return choice(prediction, truth, table([("gain 0.8", h)], ("drive", "smallest h [m]"))
                  + "\n\nA 20 % weaker drive is a disturbance (k − 1)u of up to 1 m/s² on top "
                  "of the 1 m/s² the bound covers, and it brakes less.",
                  TOLERANCE.margin(h, "smallest h, gain 0.8 [m]"))


CLEAR = ("it stays clear", "it goes through the wall")

ROBUST_MARGINS = Guide(
    notices=(
        Notice("A disturbance adds L_g h·d to the true ḣ; the nominal row never sees it. "
               + sentence(by_id(RobustMargins.claims, "rm-leak")), "ref. [11]",
               "margin, disturbance"),
        Notice("The worst-case margin holds for every disturbance inside its bound, whatever "
               "its shape. " + sentence(by_id(RobustMargins.claims, "rm-within")),
               "ref. [11]", "disturbance_kind, seed"),
        Notice("The ISSf term needs no bound but gives up a little set, and charges more the "
               "faster the cart moves. " + sentence(by_id(RobustMargins.claims, "rm-issf")),
               "Kolathaya & Ames 2019", "margin, epsilon"),
        Notice(sentence(by_id(RobustMargins.claims, "rm-price")), "ref. [11]",
               "robot, d_max"),
    ),
    exercises=(
        Exercise("which-leaks", "A constant disturbance at its bound pushes the cart toward "
                 "the wall. Which filter lets it through?", "ref. [11]", "choice",
                 _which_holds, choices=(*SHOWN.values(), "more than one")),
        Exercise("beyond", "With the worst-case margin for 1 m/s², the real push is 1.5 m/s². "
                 "Does the cart stay clear?", "ref. [11]", "choice", _beyond, choices=CLEAR),
        Exercise("weak-drive", "With the worst-case margin, the drive delivers only 80 % of "
                 "each command (gain 0.8). Does the cart stay clear?", "ref. [11]", "choice",
                 _weak_drive, choices=CLEAR),
    ),
)
