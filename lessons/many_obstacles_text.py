"""Lesson 7's text (Markdown with display math; ``{{claim:ID}}`` marks are filled from its
claims' recorded numbers)."""

TEXT = r"""
Lesson 2 had one disk and therefore one constraint. Real workspaces hold several obstacles, and
the QP of eq. (3) simply takes one row per barrier. With the squared clearance of eq. (6) for
disk $i$, $h_i(x) = \lVert x - c_i \rVert^2 - R_i^2$, and a point commanded by velocity,
$\dot x = u$, the filter solves

$$u^\ast = \underset{|u_j| \le u_{max}}{\mathrm{arg\,min}}\; \lVert u - u_{des} \rVert^2
\quad \text{s.t.} \quad 2 (x - c_i)^\top u \ge -\gamma\, h_i(x), \qquad i = 1, \dots, N$$

with the nominal law $u_{des} = K\,R(\theta)(x_{tgt} - x)$, where $R(\theta)$ turns the
proportional command by an angle $\theta$ (zero unless you ask for the remedy below). Each row
is a half-plane in input space; the inset draws their intersection in green, the input box as
the black square (the admissible inputs are the green inside it), $u_{des}$ in orange and the
answer $u^\ast$ in blue.

**When the rows can be met at all.** The article warns that several constraints must leave a
non-empty feasible region. For this robot they always do: while every $h_i \ge 0$, the right
sides are $\le 0$, so $u = 0$ satisfies every row and lies in the box. {{claim:mo-feasible}}
Each $h_i$ is convex and the point moves in a straight line while the input is held for one
period, so the tangent bound that a row imposes at the sample holds over the whole step: the
continuous promise of eq. (2) survives sampling here, as in lesson 2.

Momentum changes that. Switch `system` to `double` and the input is an acceleration,
$\ddot x = u$. A disk's $h_i$ no longer sees $u$ in its first derivative, so the lesson uses the
second-order barrier $\psi_i = \dot h_i + \gamma h_i$ with $\dot\psi_i \ge -\gamma \psi_i$ (the
exponential form of Nguyen and Sreenath, 2016), one row per disk:

$$2 (x - c_i)^\top u \;\ge\; -2 \lVert v \rVert^2 - 2\gamma\, \dot h_i - \gamma^2 h_i$$

Approaching a disk fast makes the right side large: the row asks for a braking acceleration,
and the box may not have it. Two disks can also ask for braking in directions that no single
input of the box serves. {{claim:mo-double}} On such a step no green lies inside the black
square, the title says so, and the Live QP's *why infeasible* line names the reason; the
filter applies its documented fallback (the input that violates the rows least), and the
purple marks show where.

**Stuck on the boundary.** Put the start, one disk's centre $c$ and the target on one line, the
target beyond the disk. Along that line write $x = c + r\,e$ with $e$ the unit vector from $c$
to the start, so $u_{des}$ points along $-e$, exactly against the row's normal. The QP then
keeps only the part of $u_{des}$ that the row allows, $e^\top u^\ast = -\gamma (r^2 - R^2)/(2r)$,
which vanishes only at $r = R$. The robot slows down as it nears the disk and stops where $h = 0$,
at

$$x^\ast = c + R\, \frac{x_0 - c}{\lVert x_0 - c \rVert},$$

an equilibrium that the nominal controller never had: Reis et al. (2021) show that CBF-QPs
introduce such boundary equilibria. {{claim:mo-collinear}} With one disk this equilibrium is
unstable along the boundary: a start slightly off the line slides round the disk, more slowly
the closer it starts to the line. A small rotation of the nominal command is enough to leave it:
without obstacles $u_{des} = K R(\theta)(x_{tgt} - x)$ still brings the robot to the target for
any $|\theta| < 90°$ (its eigenvalues have real part $K\cos\theta > 0$), and next to the disk
it no longer points straight at the row's normal. {{claim:mo-swirl}}

**A notch is a trap.** Two disks of radius $R$ whose centres lie $2a < 2R$ apart overlap and
leave a notch. At its bottom both rows read $n_i^\top u \ge 0$, with normals at an angle
$\varphi = \arcsin(a/R)$ either side of the line of symmetry (30° for the default disks,
$a = 0.25$ m and $R = 0.5$ m). Every $u_{des}$ inside the cone of the two inward normals is
answered with $u^\ast = 0$, and a robot near the bottom is pushed back into it: a stable
equilibrium, reached from a whole region of starts. {{claim:mo-notch}} Set `map_grid` to colour
a grid of starts by how each run ends (magenta stuck, green reached), one headless run of the
current settings per start. {{claim:mo-map}} A rotation smaller than $\varphi$ leaves the
straight-on command inside the cone, so it can move the trap's catchment but not remove it;
the remedy is measured, not promised.

**Try it.** Drag the disks apart until the notch opens into a passage, or together until it
closes; add disks with `count`; turn $\theta$ and watch the map change. With the double
integrator, raise $\gamma$ until steps become infeasible and compare where the inset's
green leaves the black square with where the robot crosses a disk.
"""
