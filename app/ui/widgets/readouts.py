"""HTML for the live read-outs: time, status bar, the CBF condition row by row, legend.

Pure functions of lesson state, so they can be tested without a browser; the session decides
how often to send them (HTML updates are not free for the client).
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence

import numpy as np

from lessons.core.barriers import Row
from lessons.core.metric_names import words
from lessons.core.safety_filter import (
    BAD,
    INFEASIBLE,
    INVALID,
    SHORTCUT,
    SOLVED,
    UNCERTIFIED,
    FilterResult,
)

from ..tally import StatusTally
from .charts import css
from .mathml import latex_to_mathml

_ACTIVE_TOL = 1e-6
_STATUS_LABEL = {SHORTCUT: "shortcut", SOLVED: "QP solved", INFEASIBLE: "infeasible",
                 INVALID: "invalid", UNCERTIFIED: "uncertified"}
CONDITION = latex_to_mathml(r"\dot h + \alpha(h) \ge 0")
HDOT = latex_to_mathml(r"\dot h = L_f h + L_g h\,u")
ALPHA = latex_to_mathml(r"-\alpha(h)")
# A discrete row (ref. [10]) bounds the held step's difference quotient, not ḣ.
CONDITION_DISCRETE = latex_to_mathml(r"\frac{h(x_{k+1}) - h(x_k)}{T} + \alpha(h) \ge 0")
HDOT_DISCRETE = latex_to_mathml(r"\frac{\Delta h}{T} = c + a\,u")
DEFINE = ("L<sub>f</sub>h = ∂h/∂x·f(x) is the part of ḣ no input changes, L<sub>g</sub>h = "
          "∂h/∂x·g(x) how the input moves it (eq. 2)")
DEFINE_DISCRETE = ("Δh/T = (h(x<sub>k+1</sub>) − h(x<sub>k</sub>))/T over the held step: c is "
                   "the part no input changes, a the input's coefficient (ref. [10])")


def num(x: float, digits: int = 4) -> str:
    """A number for a read-out: significant digits, a true minus sign, no '-0'."""
    if not math.isfinite(x):
        return "—" if math.isnan(x) else ("∞" if x > 0 else "−∞")
    if abs(x) < 1e-12:
        x = 0.0
    text = f"{x:.{digits}g}"
    if "e" in text:  # 1.2e-05 -> 1.2·10⁻⁵ reads better in a table
        mant, exp = text.split("e")
        text = f"{mant}·10{_superscript(int(exp))}"
    return text.replace("-", "−")


def _superscript(n: int) -> str:
    return str(n).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))


def vec(u: np.ndarray) -> str:
    u = np.asarray(u, float).ravel()
    return num(float(u[0])) if len(u) == 1 else "(" + ", ".join(num(float(v), 3) for v in u) + ")"


def time_html(t: float, duration: float, playing: bool, lagging: bool = False,
              seeking: float | None = None, phase: str | None = None) -> str:
    """The clock; ``seeking`` is the target of a seek under way; ``phase`` says why the run
    does not play ("loading": the page is still rendering; "recomputing": an edit is being
    replayed)."""
    state = "running" if playing else ("finished" if t >= duration - 1e-12 else "paused")
    lag = ' <span class="cbf-warn" title="the simulation cannot keep up">· slowed</span>' \
        if lagging and playing else ""
    if seeking is not None:
        state = "seeking"
        lag = (f' <span class="cbf-warn" title="recomputing the run up to the chosen time">'
               f"seeking… → {seeking:.2f} s</span>")
    if phase == "recomputing" and seeking is not None:
        state = "recomputing"
        lag = (f' <span class="cbf-warn" title="the run is replayed with the new parameters">'
               f"→ {seeking:.2f} s</span>")
    elif phase == "loading":
        state, lag = "loading", ""
    return (f'<div class="cbf-time"><span class="cbf-t">t = {t:.3f} s</span>'
            f'<span class="cbf-dim"> / {duration:g} s</span>'
            f'<span class="cbf-phase cbf-{state}">{state}</span>{lag}</div>')


def status_html(tally: StatusTally) -> str:
    c = tally.counts
    bad = tally.bad_count
    first = "" if tally.first_bad_t is None else f", first at t = {tally.first_bad_t:.3f} s"
    bad_cls = "cbf-bad" if bad else "cbf-ok"
    return (f'<div class="cbf-status">'
            f'<span title="u_des already satisfied every row, or one projection did">'
            f'shortcut <b>{c[SHORTCUT]}</b></span>'
            f'<span title="clarabel solved the QP">solved <b>{c[SOLVED]}</b></span>'
            f'<span class="{bad_cls}" title="no input met every row: relaxed fallback applied">'
            f'infeasible <b>{bad}</b>{html.escape(first)}</span></div>')


def _row_html(row: Row, u: np.ndarray | None, active: bool) -> str:
    if u is None:
        hdot = row.lf_h
        hdot_cell = num(hdot)
    else:
        hdot = row.hdot(u)
        lg_u = float(np.asarray(row.lg_h) @ np.asarray(u))
        sign = "−" if lg_u < 0 else "+"
        hdot_cell = (f'{num(hdot)}<div class="cbf-sub" title="L_f h + L_g h·u">'
                     f'{num(row.lf_h, 3)} {sign} {num(abs(lg_u), 3)}</div>')
    margin = hdot + row.alpha_h
    if abs(margin) < 1e-9 * (1.0 + abs(hdot) + abs(row.alpha_h)):
        margin = 0.0  # an active row holds with equality; the rest is rounding
    if margin < -_ACTIVE_TOL * (1 + abs(row.alpha_h)):
        cls, badge = "cbf-viol", "violated"
    elif active:
        cls, badge = "cbf-act", "active"
    else:
        cls, badge = "", "inactive"
    h_cls = ' class="cbf-neg"' if row.h < 0 else ""
    return (f'<tr class="{cls}"><td class="cbf-name">{html.escape(row.name)}</td>'
            f'<td{h_cls}>{num(row.h)}</td><td>{hdot_cell}</td><td>{num(-row.alpha_h)}</td>'
            f'<td>{num(margin)}</td><td><span class="cbf-badge">{badge}</span></td></tr>')


def critical_rows(rows: Sequence[Row], u: np.ndarray | None, limit: int) -> list[int]:
    """Indices of the rows to show: all of them in lesson order when few, else the ``limit``
    smallest margins ḣ + α(h) (the rows that shape u or are about to)."""
    if len(rows) <= limit:
        return list(range(len(rows)))
    margins = [(r.hdot(u) if u is not None else r.lf_h) + r.alpha_h for r in rows]
    return sorted(range(len(rows)), key=lambda i: margins[i])[:limit]


def equation_html(rows: Sequence[Row], result: FilterResult | None,
                  median_us: float | None, max_rows: int = 6, reason: str = "",
                  discrete: bool = False, note: str = "") -> str:
    """The live CBF condition ḣ + α(h) ≥ 0 for every barrier row, with the filter outcome
    and, for an infeasible step, the lesson's reason in words (``Lesson.live_reason``);
    ``note`` is the lesson's word on what its rows add to that form (``Lesson.live_note``)."""
    if not rows:
        return ('<div class="cbf-eq"><p class="cbf-dim">Press play or step: the live QP rows '
                'appear after the first filter step.</p></div>')
    u = None if result is None else np.asarray(result.u, float)
    active = (np.zeros(len(rows), bool) if result is None
              else np.asarray(result.active, bool).ravel())
    shown = critical_rows(rows, u, max_rows)
    body = "".join(_row_html(rows[i], u, bool(active[i]) if i < len(active) else False)
                   for i in shown)
    if len(shown) < len(rows):
        body += (f'<tr><td colspan="6" class="cbf-dim cbf-more">the {len(shown)} rows closest '
                 f'to their bound, of {len(rows)}</td></tr>')
    lhs, cond, define = ((HDOT_DISCRETE, CONDITION_DISCRETE, DEFINE_DISCRETE) if discrete
                         else (HDOT, CONDITION, DEFINE))
    head = (f'<tr><th>CBF</th><th>h</th><th>{lhs}</th><th>{ALPHA}</th>'
            f'<th title="left side + α(h): the row holds when this is ≥ 0">margin</th>'
            f'<th></th></tr>')
    return (f'<div class="cbf-eq"><div class="cbf-eq-cond">each row enforces {cond}'
            f'<div class="cbf-dim cbf-define">{define}</div>'
            + (f'<div class="cbf-dim cbf-note">{html.escape(note)}</div>' if note else "")
            + '</div>'
            f'<table>{head}{body}</table>{_result_html(result, median_us)}'
            f'{_reason_html(reason)}</div>')


def _reason_html(reason: str) -> str:
    if not reason:
        return ""
    return (f'<div class="cbf-eq-foot cbf-bad cbf-reason">why infeasible: '
            f"{html.escape(reason)}</div>")


def _result_html(result: FilterResult | None, median_us: float | None) -> str:
    if result is None:
        return ""
    status = _STATUS_LABEL.get(result.status, result.status)
    s_cls = "cbf-bad" if result.status in BAD else "cbf-ok"
    med = "" if median_us is None else f' <span class="cbf-dim">(median {median_us:.1f} µs)</span>'
    return (f'<div class="cbf-eq-foot"><span>u* = <b>{vec(result.u)}</b></span>'
            f'<span class="{s_cls}">{status}</span>'
            f'<span>{result.time_us:.1f} µs{med}</span></div>')


def extra_html(extra: Mapping[str, float]) -> str:
    """The lesson's live terms of the last step (``Live.extra``, e.g. each term of the energy
    condition) as a compact grid, in the lesson's order; empty when there are none."""
    items = "".join(f'<div><span class="cbf-term">{html.escape(str(k))}</span> '
                    f'<b>{num(float(v))}</b></div>' for k, v in extra.items()
                    if isinstance(v, int | float | np.number))
    if not items:
        return ""
    return (f'<div class="cbf-extra"><div class="cbf-extra-head">live terms of the last '
            f'step</div><div class="cbf-metrics">{items}</div></div>')


def metrics_html(metrics: Mapping[str, float], stale: bool = False) -> str:
    """Summary metrics of the run (the counts and the median filter time are shown
    elsewhere); ``stale`` greys them out while the run is recomputed."""
    skip = {"steps", "infeasible_steps", "filter_us_median"}
    items = "".join(f'<div><span class="cbf-dim">{html.escape(label)}</span> '
                    f"<b>{shown}</b></div>" for label, shown in
                    (_metric_item(k, v) for k, v in metrics.items()
                     if k not in skip and isinstance(v, int | float | np.number)))
    if not items:
        return ""
    if stale:
        return (f'<div class="cbf-metrics cbf-stale" title="recomputing the run after an '
                f'edit: numbers of the part recomputed so far">{items}</div>')
    return f'<div class="cbf-metrics">{items}</div>'


def _metric_item(name: str, value: float) -> tuple[str, str]:
    """A metric as shown: the lesson's verdict (``within_tolerance``, from its Tolerance) in
    words, every other metric by its words (``metric_names``) and number."""
    if name == "within_tolerance":
        return "verdict (the lesson's tolerance)", "holds" if value else "violated"
    return words(name), num(float(value))


def legend_html(entries: Sequence[tuple[str, tuple[int, int, int]]]) -> str:
    if not entries:
        return ""
    items = "".join(f'<span><i style="background:{css(color)}"></i>{html.escape(label)}</span>'
                    for label, color in entries)
    return f'<div class="cbf-legend">{items}</div>'
