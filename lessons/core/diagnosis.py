"""Why a filter step was infeasible, as a code a History column can carry and a face can name.

The filter reports *that* no input met every row; a student needs to know *why*, because the
two usual causes mean opposite things. A row whose input coefficients are (nearly) zero has no
control authority: no input changes it, so if it is violated the QP is infeasible whatever the
other rows say (lesson 1's braking barrier at rest on the wall, lesson 5's rows while the gap is
opening). Otherwise rows that each could be met conflict with one another or with the input
bounds: the safe set, as the rows carve it, has no admissible input at this state.
"""

from __future__ import annotations

import numpy as np

from .filter_result import INFEASIBLE, INVALID, UNCERTIFIED, FilterResult

NONE, NO_AUTHORITY, CONFLICT, INVALID_INPUT, NOT_CERTIFIED = 0, 1, 2, 3, 4
REASONS = {
    NONE: "",
    NO_AUTHORITY: "a violated row has no control authority (no input changes it)",
    CONFLICT: "the rows conflict with each other or with the input bounds",
    INVALID_INPUT: "the filter was given a non-finite number",
    NOT_CERTIFIED: "the solver's answer could not be certified optimal",
}
_AUTHORITY = 1e-9


def infeasible_reason(A: np.ndarray, result: FilterResult) -> int:
    """The reason code of one step (``NONE`` for a feasible one)."""
    if result.status == INVALID:
        return INVALID_INPUT
    if result.status == UNCERTIFIED:
        return NOT_CERTIFIED
    if result.status != INFEASIBLE:
        return NONE
    violated = result.margin < -1e-7 * (1.0 + np.abs(result.b))
    weak = np.sqrt(np.einsum("ij,ij->i", A, A)) <= _AUTHORITY * (1.0 + np.abs(result.b))
    return NO_AUTHORITY if bool((violated & weak).any()) else CONFLICT
