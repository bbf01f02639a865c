"""The text of lesson 8 (robust margins), kept beside the lesson so its module stays short."""

TEXT = r"""
Every guarantee so far rested on a model that is exactly right. The condition of eq. (2) bounds
$\dot h = L_f h + L_g h\,u$, but a real plant adds what the model leaves out. Here it is an
input disturbance, $\dot x = f(x) + g(x)(u + d)$ with $\|d\| \le d_{max}$, the case the article's
sidebar points to ref. [11] for; the true rate then carries an extra $L_g h\, d$ that the
filter's row never sees. {{claim:rm-leak}}

**The worst-case margin.** Whatever $d$ does within its bound, $L_g h\, d \ge -\|L_g h\|\,d_{max}$
(Cauchy–Schwarz). Asking the row for that much more,

$$L_f h + L_g h\,u \ge -\gamma h + \|L_g h\|\, d_{max},$$

leaves the true $\dot h \ge -\gamma h$ for every admissible $d$: the nominal promise, back. The
row is the same half-plane of the QP of eq. (3), shifted; the filter solves it unchanged. For
the cart ($\ddot p = k u + d$, wall at $p_M$) the barrier is eq. (5)'s braking room with the
braking the disturbance can steal already subtracted, $b = 0.9\,u_M - d_{max}$ (a tenth of
$u_M$ kept in reserve), so that some admissible input meets the shifted row even at $h = 0$.
{{claim:rm-within}} A bound is a promise about the world, though, and the margin covers only
what it promises. {{claim:rm-beyond}} The same goes for what the model gets wrong in other
ways. An actuator gain $k \ne 1$ acts like a disturbance $(k - 1)u$ that the bound may not
include, and a noisy position reading moves $h$ itself, which no input margin sees.
{{claim:rm-mismatch}}

**A delay, and what the predictor assumes.** As in lesson 6, a command acts $\tau$ after its
sample, and the filter reasons about the state when it lands, predicted from the commands
already sent (`delay_assumed`; it may be wrong). Predicting with the nominal model is not enough
here: a cart resting against the wall is held there by braking against the push, and a
prediction without the push sees it drift away, so the filter relaxes. Adding the worst push
$d_{max}$ toward the wall to the prediction (`predict_push`) closes the gap, at its own price.
{{claim:rm-delay}}

**The input-to-state-safe form.** Kolathaya and Ames (2019) replace the bound by a weight:

$$L_f h + L_g h\,u \ge -\gamma h + \frac{\|L_g h\|^2}{\varepsilon}.$$

Completing the square, $a^2/\varepsilon - a D \ge -\varepsilon D^2/4$ for every $a \ge 0$, so
the true $\dot h \ge -\gamma h - \varepsilon \|d\|_\infty^2/4$ and $h$ never drops below
$-\varepsilon\|d\|_\infty^2/(4\gamma)$: safety of a slightly larger set, for any disturbance,
with no bound to guess. The margin grows with $\|L_g h\|^2$, which for the cart is
$(v/b)^2$ while it moves toward the wall ($L_g h = -v/b$) and zero once it stops: it brakes
early when moving fast and lets a slow cart creep.
{{claim:rm-issf}}

**The price.** A margin is distance (or time) given away when the disturbance is smaller than
feared. On lesson 2's disk robot ($\dot x = u + d$, $h = \|x - x_{obs}\| - R$, so $\|L_g h\| = 1$
and the ISSf term is the constant $1/\varepsilon$) it is a closed form: at rest, pushed into
the disk by $d$ along the line, $\gamma h = d_{max} - d$. {{claim:rm-price}}

Both margins are continuous-time statements, like eq. (2); the filter here still samples every
millisecond and holds its input for the step. On the cart at rest against the wall the row has
no authority ($L_g h = 0$ for $v \le 0$), and each held step there may slip a little; at small
bounds that costs micrometres, inside the lesson's tolerance, but not at large ones. The
discrete condition of lesson 6 (ref. [10]) asks the held step itself: its admissible inputs are
an interval $u \le U(x_k)$, and a disturbance held over the step acts like $u + d$, so the
worst case is that interval shifted by $d_{max}$, which is what the same margin on the discrete
row does. {{claim:rm-discrete}}

**Try it.** Switch `margin` between none, worst-case and issf, and `disturbance_kind` between
constant, sinusoid and random; raise `disturbance` above 1 (beyond the bound) or lower `gain`.
The sweep ("Find where it breaks") plots the smallest $h$ over $d_{max}$ for each form.
"""
