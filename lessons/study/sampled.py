"""The guide for lesson 6 (sampled data, delay, and the discrete-time condition)."""

from __future__ import annotations

from ..claims import by_id, sentence
from ..sampled_data import SampledData
from .model import Exercise, Guide, Notice, Outcome, choice, first_failure, table

TOLERANCE = SampledData.tolerance
PERIODS = SampledData.sweep_values


def _gap_mm(**values: object) -> float:
    """The smallest distance to the wall in mm (negative: the cart went through)."""
    lesson = SampledData(**values)
    lesson.run()
    return lesson.metrics()["gap_min_mm"]


def _h_min(**values: object) -> float:
    lesson = SampledData(**values)
    lesson.run()
    return lesson.metrics()[TOLERANCE.metric]


def _defaults(prediction: str) -> Outcome:
    rows = [(c, _h_min(condition=c), _gap_mm(condition=c))
            for c in ("continuous", "discrete")]
    truth = "it goes through the wall" if TOLERANCE.violated(rows[0][1]) else "it stays clear"
    why = ("At T = 50 ms the command chosen for the sampled state is held for 50 ms and lands "
           "20 ms late: the instantaneous condition cannot see either."
           if truth == "it goes through the wall" else
           "At these settings the held and late command still lands before the wall.")
    return choice(prediction, truth, table(rows, ("condition", "smallest h [m]",
                                                  "closest to the wall [mm]")) + "\n\n" + why,
                  TOLERANCE.margin(rows[0][1], "smallest h, continuous condition [m]"))


def _first_period(prediction: float) -> Outcome:
    hs = [_h_min(condition="continuous", control_period=T) for T in PERIODS]
    rows = [(1e3 * T, h, "violated" if TOLERANCE.violated(h) else "holds")
            for T, h in zip(PERIODS, hs, strict=True)]
    grid_ms = [1e3 * T for T in PERIODS]
    return first_failure(prediction, grid_ms, hs, TOLERANCE, "ms",
                         table(rows, ("T [ms]", "smallest h [m]", "continuous condition")))


CHOICES = ("both", "only the discrete one", "only the continuous one", "neither")


DELAY_EXPLAINED = {
    "only the discrete one": "The discrete condition predicts the state at the moment its "
    "command lands from the commands already on their way; the continuous one reasons about "
    "a state that is 50 ms old by then.",
    "both": "Both hold: 50 ms of delay is still short against how fast the cart approaches.",
    "only the continuous one": "The discrete condition's prediction over the delay erred.",
    "neither": "Both leak: even the prediction over the delay was not enough.",
}


def _delay(prediction: str) -> Outcome:
    rows = [(c, _h_min(condition=c, control_period=0.02, delay=0.05))
            for c in ("continuous", "discrete")]
    ok = [not TOLERANCE.violated(h) for _, h in rows]
    truth = CHOICES[{(True, True): 0, (False, True): 1, (True, False): 2,
                     (False, False): 3}[(ok[0], ok[1])]]
    return choice(prediction, truth, table(rows, ("condition", "smallest h [m]"))
                  + "\n\n" + DELAY_EXPLAINED[truth],
                  *(TOLERANCE.margin(h, f"smallest h, {c} condition [m]") for c, h in rows))


SAMPLED_DATA = Guide(
    notices=(
        Notice("The filter decides every T and the drive holds that command until the next "
               "one lands, τ later. The article's condition speaks about one instant, so it "
               "promises safety only as T and τ go to zero.", "eq. (2), refs. [10]-[11]",
               "control_period, delay"),
        Notice("The discrete condition bounds the whole held period from the state when the "
               "command lands: h never falls below (1 − min(γT, 1)) times where it started. "
               + sentence(by_id(SampledData.claims, "sd-discrete")), "refs. [10]-[11]",
               "condition"),
        Notice("It pays for that with a model of the plant and the delay, not with distance. "
               + sentence(by_id(SampledData.claims, "sd-closer")), "ref. [11]",
               "Find where it breaks"),
    ),
    exercises=(
        Exercise("defaults", "At the defaults (T = 50 ms, τ = 20 ms) with the continuous "
                 "condition, does the cart stay clear of the wall?", "ref. [11]", "choice",
                 _defaults, choices=("it stays clear", "it goes through the wall")),
        Exercise("period", "Sweep the control period with the continuous condition (1, 2, 5, "
                 "10, 20, 50, 100, 200 ms). From which period on does the cart go through the "
                 "wall?", "refs. [10]-[11]", "number", _first_period, unit="ms", low=0.0,
                 high=1000.0),
        Exercise("delay", "Keep T = 20 ms and raise the delay from 20 to 50 ms. Which condition "
                 "keeps the cart off the wall?", "ref. [11]", "choice", _delay,
                 choices=CHOICES),
    ),
)
