"""Lesson 9's text (Markdown with display math; ``{{claim:ID}}`` marks are filled from its
claims' recorded numbers)."""

TEXT = r"""
The article is called *Safety and Efficiency*, and its closing section points to the
technical specification that collaborative robots are judged by, ISO/TS 15066 (2016), and to
barrier functions that get the most out of a robot while meeting it (its ref. [20]). This
lesson puts the two side by side on lesson 5's scene: the UR5 tracing its line, the replayed
person with the box, the same delay, predictor and QP (18). Only the rule that guards the
person changes (`mode`), and each rule is judged by its own standard.

**Speed and separation monitoring (`ssm`).** The specification asks that the robot be at rest
before the person can reach it. A monitor compares the separation $S$ between the person and
every part of the arm with the protective separation distance

$$S_p = \underbrace{v_h (T_r + T_s)}_{S_h} + \underbrace{v_r T_r}_{S_r} +
\underbrace{\tfrac12 v_r T_s}_{S_s} + C + Z_d + Z_r$$

$S_h$ is how far the person travels, at the assumed speed $v_h$ toward the robot, while the
robot reacts ($T_r$) and stops ($T_s$); $S_r$ is the robot's own travel during the reaction,
at its speed $v_r$ toward the person; $S_s$ its braking distance, decelerating evenly to rest
in $T_s$; $C$ the intrusion distance (how far a hand may reach past the point that is
sensed); $Z_d$ and $Z_r$ the position uncertainties of person and robot. Here $v_h$ defaults
to 1.6 m/s, the walking speed ISO 13855 tells integrators to assume, $T_r$ = 0.15 s covers the
0.1 s actuation delay and a sample, $T_s$ = 0.1 s. Whenever $S < S_p$ at any control point,
the lesson triggers a protective stop: every joint brakes to rest in $T_s$ and the task's clock
halts. It resumes once the arm is at rest and the separation exceeds $S_p$ at the task's
speed. With `ssm_response = scale` the monitor also slows the task to the speed whose $S_p$
still fits the separation, $v = (S - S_p(0))/(T_r + T_s/2)$, and stops only below $S_p$ (and
resumes above $S_p(0)$). If the person is no faster than $v_h$, the arm is at rest before the
separation falls below $C + Z_d + Z_r$: that is SSM's rule here, checked while the arm
moves. Contact with a standing robot is not what SSM forbids.

**The CBF at the same protective distance (`cbf`).** Eq. (17) keeps
$h = d - \dot d^2/(2a_{max}) \ge 0$ on the closing branch, with $d = S - d_s$. Its safety
distance $d_s$ is chosen so that the CBF asks for exactly $S_p$ at the design point: the arm
closing at the task's speed and the person at $v_h$, so $\dot d = -(v_r + v_h)$ and

$$d_s + \frac{(v_r + v_h)^2}{2 a_{max}} = S_p(v_r)$$

(never less than $C + Z_d + Z_r$). Slower approaches ask for less room, faster ones for more;
the CBF reads the person's velocity from the tracker where SSM assumes $v_h$. Here
$a_{max}$ = 4 m/s², about the braking of SSM's own stop (the tool's 0.31 m/s to rest in
$T_s$ = 0.1 s is 3.1 m/s²), where lesson 5 assumed 6 m/s². {{claim:iso-amax}} The filter adds
lesson 5's margin for estimation error on top. Its rule is its barrier: the true $h$ stays
$\ge 0$.

**Power and force limiting (`pfl`).** The other collaborative mode lets the arm touch the
person, but gently. The article's closing section suggests turning its force limits into a
bound on the relative speed at impact and that bound into a CBF, as its ref. [20]
(Ferraguti et al., 2020) did. Annex A of the specification treats a transient contact as the kinetic
energy of the relative motion going into the body region, a spring of stiffness $k$ that may
carry at most $F_{max}$:

$$\tfrac12 \mu\, v_{rel}^2 \le \frac{F_{max}^2}{2k} \quad\Longrightarrow\quad
v_{\mathrm{rel,max}} = \frac{F_{max}}{\sqrt{\mu k}}, \qquad \mu = \Big(\frac{1}{m_H} +
\frac{1}{m_R}\Big)^{-1}$$

with $m_H$ the body region's effective mass and $m_R$ the robot's (half its moving mass plus
payload; 8.5 kg for this UR5 model). For a transient contact $F_{max}$ is twice the annex's
quasi-static limit. The `body_region` choice takes the annex's values (rounded as the
specification prints them): hands and fingers 140 N, 75 N/mm, 0.6 kg; lower arms 160 N,
40 N/mm, 2 kg; upper arms 150 N, 30 N/mm, 3 kg; chest 140 N, 25 N/mm, 40 kg; abdomen 110 N,
10 N/mm, 40 kg; back and shoulders 210 N, 35 N/mm, 40 kg; pelvis 180 N, 25 N/mm, 40 kg. The head
is left out, since the specification allows no transient contact with it. As a barrier on the
relative speed: closing at $w = -\dot d$, the arm can still slow to $v_{max}$ before contact if
$d \ge (w^2 - v_{max}^2)/(2a_{max})$, which is eq. (17) with its distance moved
$v_{max}^2/(2a_{max})$ past the surface (less $Z_d + Z_r$). At contact, $h \ge 0$ means
$w \le v_{max}$; the rule checks the closing speed at the onset of every contact. After it the
replayed person does not yield, so only the transient contact is judged, not the pressing that
would follow.

**Sampled, like lesson 5.** Every rule acts once per control period, $\mathrm{d}t$ = 10 ms (the
tracker's rate): the monitor compares $S$ with $S_p$ at each sample, and the rows of `cbf` and
`pfl` use lesson 5's discrete condition by default (h at the next step, lesson 6), with the
article's continuous one a choice (`condition`).

**Progress.** The task is a clock: the line's phase advances at full rate while the arm tracks
it within 3 cm, slows beyond, and halts at 10 cm or in a protective stop. So `progress` counts
the line cycles the arm really traced, whatever held it back.

**What the comparison shows.** {{claim:iso-progress}} {{claim:iso-stopped}}
{{claim:iso-scale}} {{claim:iso-distance}} {{claim:iso-sweep}} Neither method passes through
the box while it sits on the line: the gain comes from the seconds the person is near but not
in the way.

**Where each promise ends.** {{claim:iso-fast}} A CBF guarantees what its input can deliver;
SSM's stop only needs the arm to halt. {{claim:iso-still}} {{claim:iso-pfl}}

**Try it.** "Find where it breaks" replays the person faster and slower for SSM and the CBF
and plots each one's rule; `cbf-lab sweep iso-15066 --vary speed=0.5,1,1.5 --metric progress`
counts the cycles instead. Raise $v_h$ or $T_s$ and watch $S_p$ and $d_s$ grow together, or
pick another body region for PFL.
"""
