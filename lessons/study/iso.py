"""The guide for lesson 9 (ISO/TS 15066 beside the CBF)."""

from __future__ import annotations

import functools

from ..claims import by_id, sentence
from ..core.verdict import compared
from ..iso_15066 import Iso15066
from .model import Exercise, Guide, Notice, Outcome, choice, table

TOLERANCE = Iso15066.tolerance
HOLDS = ("it holds", "it is broken")


@functools.lru_cache(maxsize=16)
def _run(**values: object) -> dict[str, float]:
    """One whole run's metrics; the same question asked twice runs once per process."""
    lesson = Iso15066(**values)
    lesson.run()
    return lesson.metrics()


def _more(prediction: str) -> Outcome:
    ssm, cbf = _run(mode="ssm")["progress"], _run(mode="cbf")["progress"]
    truth = "the CBF" if cbf > ssm else "SSM"
    return choice(prediction, truth, table([("ssm", ssm), ("cbf", cbf)],
                                           ("mode", "line cycles completed"))
                  + "\n\nSSM stops whenever the person is within S_p, wherever the person "
                  "stands; the CBF only gives way where the person actually is.",
                  compared(cbf, ssm, "cycles, CBF vs SSM"))


def _still(prediction: str) -> Outcome:
    r = _run(mode="ssm", v_h=0.0)["rule_margin"]
    truth = HOLDS[1] if TOLERANCE.violated(r) else HOLDS[0]
    return choice(prediction, truth, table([("v_h = 0", r)], ("assumption",
                                                              "SSM's rule margin [m]"))
                  + "\n\nWith v_h = 0 the term S_h vanishes: the monitor stops the arm as if "
                  "the person stood still, and the person walks on into the room the stop "
                  "still needs.", TOLERANCE.margin(r, "SSM's rule margin, v_h = 0 [m]"))


def _chest(prediction: str) -> Outcome:
    m = _run(mode="pfl", body_region="chest")
    touches = TOLERANCE.violated(m["d_min"])  # the corner inside a link's sphere
    truth = "it touches the box" if touches else "it keeps clear"
    return choice(prediction, truth, table([("chest", m["v_permitted"], m["contacts"],
                                             m["d_min"])],
                                           ("region", "v_max [m/s]", "contacts",
                                            "closest [m]"))
                  + "\n\nThe chest's large effective mass makes μ large and v_max small: the "
                  "braking room v_max²/(2a_max) no longer reaches past the surface far "
                  "enough for the arm to meet the box at the speeds it closes in.",
                  TOLERANCE.margin(m["d_min"], "closest approach, chest [m]"),
                  TOLERANCE.margin(m["rule_margin"], "PFL's rule margin, chest [m]"))


ISO_15066 = Guide(
    notices=(
        Notice("S_p adds up everything that happens between seeing the person too close and "
               "the arm at rest. " + sentence(by_id(Iso15066.claims, "iso-progress")),
               "ISO/TS 15066; the article's title", "mode, v_h, T_r, T_s"),
        Notice(sentence(by_id(Iso15066.claims, "iso-stopped")), "ISO/TS 15066", "mode"),
        Notice(sentence(by_id(Iso15066.claims, "iso-fast")), "eq. (17)", "speed"),
        Notice(sentence(by_id(Iso15066.claims, "iso-pfl")), "ISO/TS 15066 Annex A",
               "body_region, robot_mass"),
    ),
    exercises=(
        Exercise("more", "On the shipped recording, which completes more line cycles: SSM or "
                 "the CBF at the same protective distance?", "the article's title", "choice",
                 _more, choices=("SSM", "the CBF")),
        Exercise("still", "Tell SSM the person never moves (v_h = 0). Does its rule (the "
                 "moving arm stays C + Z_d + Z_r away) still hold?", "ISO/TS 15066", "choice",
                 _still, choices=HOLDS),
        Exercise("chest", "Power and force limiting for the chest (v_max about 0.67 m/s): "
                 "does the arm touch the box corner at all?", "ISO/TS 15066 Annex A",
                 "choice", _chest, choices=("it touches the box", "it keeps clear")),
    ),
)
