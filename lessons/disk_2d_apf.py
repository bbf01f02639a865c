"""Lesson 2's second filter: a Khatib potential field on the same scene (``filter = apf``), and
the path measures that compare it with the CBF.

The parameters, the text section and ``PathTrack`` live here so that lesson 2's module only
switches between the two filters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .core.params import Param

FILTERS = ("cbf", "apf")

APF_PARAMS = (
    Param("filter", "cbf", "what keeps the point off the disk: the CBF-QP of eq. (8), or a "
          "Khatib potential field whose push is added to u_des (no constraint; only the input "
          "box clips the sum)", kind="choice", choices=FILTERS),
    Param("eta", 0.01, "potential-field gain η of the push η(1/ρ − 1/ρ₀)/ρ² (filter = apf)",
          "m⁴/s", min=1e-5, max=10.0, label="η"),
    Param("rho0", 0.5, "influence distance ρ₀ of the potential field: no push farther than "
          "this from the surface (filter = apf)", "m", min=0.01, max=5.0, label="ρ₀"),
)

APF_TEXT = r"""

**A potential field instead.** The classic alternative (Khatib, 1986) adds to the nominal
command the negative gradient of a repulsive potential that grows without bound at the
obstacle. With $\rho = \lVert x - x_{obs} \rVert - R$ the distance to the surface and
$\rho_0$ the distance beyond which the obstacle is ignored,

$$U(x) = \tfrac{1}{2}\,\eta \left(\frac{1}{\rho} - \frac{1}{\rho_0}\right)^2, \qquad
u = \mathrm{clip}\!\left(u_{des} - \nabla U(x)\right), \qquad
-\nabla U = \frac{\eta}{\rho^2}\left(\frac{1}{\rho} - \frac{1}{\rho_0}\right)
\frac{x - x_{obs}}{\lVert x - x_{obs} \rVert}$$

for $\rho < \rho_0$, and $-\nabla U = 0$ beyond. Set `filter` to `apf` to run it on this scene,
with the same controller and the same box. There is no constraint and no QP: the push is
added whether or not $u_{des}$ was heading for the disk, and it starts exactly at $\rho_0$,
while the CBF changes $u_{des}$ only when the row of eq. (8) would be violated, at a distance
set by $\gamma$. {{claim:d2-apf-onset}} Singletary et al. (2021), the article's ref. [13],
show that a potential field of this kind can be read as a CBF with a particular choice of
$h$ and $\alpha$, so the two are relatives; what the QP adds is that it leaves $u_{des}$
alone whenever $u_{des}$ is already safe. {{claim:d2-apf-path}} Move the target behind
the disk, on the line through the start and the centre, and the potential field meets its
classic weakness: the attraction and the push cancel in front of the obstacle, a local
minimum of the summed potential. {{claim:d2-apf-minimum}} The CBF stops there too, on the
boundary: lesson 7 takes up these equilibria. The field's push is also stiff near the
surface, and a held input overshoots a stiff force: {{claim:d2-apf-chatter}}
"""


class PathTrack:
    """Per step: the path's length, its largest distance from the unobstructed run at the
    same time (the nominal law with the box only, stepped alongside), and the clearance at
    the first step where the answer departs from the box-only answer clip(u_des)."""

    def __init__(self, x0: np.ndarray) -> None:
        self.last = np.asarray(x0, float).tolist()
        self.nominal = list(self.last)
        self.length = 0.0
        self.deviation = 0.0
        self.acts_from = math.nan  # clearance [m] when the filter first changed clip(u_des)

    def step(self, x: Sequence[float], u: Sequence[float], free: Sequence[float],
             clearance: float, nominal_u: Sequence[float], dt: float, u_max: float) -> None:
        """``x`` the state now and ``u`` the input applied from it; ``free`` = clip(u_des);
        ``nominal_u`` the box-only input of the unobstructed run at its own state (all plain
        floats: this runs every step)."""
        if math.isnan(self.acts_from) and max([abs(a - b) for a, b in zip(u, free,
                                                                          strict=True)]
                                              ) > 1e-6 * u_max:
            self.acts_from = clearance
        self.length += math.dist(x, self.last)
        self.last = list(x)
        self.deviation = max(self.deviation, math.dist(x, self.nominal))
        self.nominal = [n + dt * a for n, a in zip(self.nominal, nominal_u, strict=True)]

    def metrics(self) -> dict[str, float]:
        """``acts_from`` only once the filter has acted."""
        out = {"path_length": self.length, "deviation_max": self.deviation}
        if not math.isnan(self.acts_from):
            out["acts_from"] = self.acts_from
        return out
