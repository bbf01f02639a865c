"""The CBF Lab stylesheet and theme, injected once per browser tab.

viser's HTML element inserts its content with innerHTML, so a ``<style>`` element placed there
applies to the whole page; that is how the read-outs and the typeset math get their look
without touching viser's own bundle. Page-wide behaviour (the title, key handling, hiding the
index box of log sliders) is the page script's, ``app/web/static/app.js``.
"""

from __future__ import annotations

import viser

BRAND = (38, 110, 220)

CSS = """
<style>
.cbf-math-display { overflow-x: auto; overflow-y: hidden; margin: 0.2em 0 0.8em;
  padding: 0.45em 0.3em; text-align: center; font-size: 0.92em; background: #f7f9fc;
  border-radius: 6px; }
.cbf-math-display math + math { margin-top: 0.4em; }
math { font-family: "STIX Two Math", "Latin Modern Math", "Cambria Math", serif; }
math[display="inline"] { font-size: 1.04em; }
.cbf-text { padding: 0.2em 0.5em 0.6em 0.3em; }
.cbf-text p { margin: 0 0 0.65em; line-height: 1.5; }
.cbf-text strong { color: #1d4fa8; }
.cbf-title { font-size: 1.15em; font-weight: 650; margin: 0.3em 0 0.25em; line-height: 1.3; }
.cbf-summary { font-size: 0.86em; color: #5c636a; margin: 0 0 0.8em !important;
  font-style: italic; }
.cbf-time { display: flex; align-items: baseline; gap: 0.4em; padding: 0 0.6em;
  font-variant-numeric: tabular-nums; }
.cbf-t { font-size: 1.18em; font-weight: 600; }
.cbf-dim { color: #868e96; }
.cbf-phase { margin-left: auto; font-size: 0.72em; text-transform: uppercase;
  letter-spacing: 0.06em; padding: 0.1em 0.55em; border-radius: 1em; background: #eef1f5;
  color: #555; }
.cbf-running { background: #e3f4e8; color: #1f7a3a; }
.cbf-finished { background: #e7eefb; color: #1d4fa8; }
.cbf-warn { color: #c77700; font-size: 0.8em; }
.cbf-status { display: flex; flex-wrap: wrap; gap: 0.3em 0.9em; padding: 0.15em 0.6em 0.3em;
  font-size: 0.78em; color: #555; font-variant-numeric: tabular-nums; }
.cbf-status b { color: #222; }
.cbf-ok b { color: #1f7a3a; }
.cbf-bad, .cbf-bad b { color: #c92a2a; }
.cbf-eq { padding: 0 0.5em; font-size: 0.8em; }
.cbf-eq-cond { margin: 0 0 0.3em; color: #444; }
.cbf-eq table { width: 100%; border-collapse: collapse; font-variant-numeric: tabular-nums; }
.cbf-eq th { font-weight: 500; color: #666; text-align: right; padding: 0.2em 0.3em;
  border-bottom: 1px solid #dee2e6; white-space: nowrap; font-size: 0.92em; }
.cbf-eq td { text-align: right; padding: 0.18em 0.3em; border-bottom: 1px solid #f1f3f5;
  vertical-align: top; white-space: nowrap; line-height: 1.25; }
.cbf-eq th:first-child, .cbf-eq td:first-child { text-align: left; }
.cbf-name { font-weight: 600; }
.cbf-eq td.cbf-more { text-align: left; font-size: 0.9em; border-bottom: none; }
.cbf-sub { font-size: 0.8em; color: #868e96; line-height: 1.1; }
.cbf-neg { color: #c92a2a; font-weight: 600; }
.cbf-badge { font-size: 0.78em; padding: 0.05em 0.45em; border-radius: 0.7em;
  background: #f1f3f5; color: #868e96; }
.cbf-act { background: #fff8e6; }
.cbf-act .cbf-badge { background: #f59f00; color: white; }
.cbf-viol { background: #fff0f0; }
.cbf-viol .cbf-badge { background: #e03131; color: white; }
.cbf-eq-foot { display: flex; flex-wrap: wrap; gap: 0.3em 1em; margin-top: 0.35em;
  font-variant-numeric: tabular-nums; }
.cbf-metrics { display: grid; grid-template-columns: 1fr 1fr 1fr; gap: 0.1em 0.8em;
  padding: 0.3em 0.5em 0.3em; font-size: 0.76em; font-variant-numeric: tabular-nums; }
.cbf-legend { display: flex; flex-wrap: wrap; gap: 0.25em 0.9em; padding: 0 0.6em 0.45em;
  font-size: 0.8em; }
.cbf-legend i { display: inline-block; width: 1.3em; height: 0.28em; border-radius: 0.14em;
  margin-right: 0.35em; vertical-align: middle; }
.cbf-seeking, .cbf-recomputing { background: #fff4e0; color: #b35c00; }
.cbf-loading { background: #f1f3f5; color: #868e96; }
.cbf-stale { opacity: 0.45; }
.cbf-extra { border-top: 1px solid #e9ecef; margin-top: 0.3em; }
.cbf-extra .cbf-metrics { background: #f8f9fb; padding-top: 0.15em; }
.cbf-extra-head { font-size: 0.72em; color: #868e96; padding: 0.2em 0.7em 0; }
.cbf-term { color: #5c636a; }
.cbf-error { font-size: 0.9em; white-space: pre-wrap; word-break: break-word; color: #862e2e;
  background: #fff5f5; border-radius: 6px; padding: 0.6em 0.8em; margin-bottom: 0.6em; }
.cbf-api { font-size: 0.76em; color: #868e96; padding: 0.4em 0.6em 0.6em; }
.cbf-api a { color: #1d4fa8; }
.cbf-aux { display: none !important; }
.cbf-hint { font-size: 0.76em; color: #868e96; padding: 0 0.6em 0.4em; }
.cbf-tex { font-size: 0.85em; }
/* Vector parameters (2 or 3 numbers in a row): no stepper arrows and tight padding, so a
   narrow panel shows "0.55", not "0." (the arrows took 1.75em of a 36 px box at 800 px). */
.mantine-Flex-root > .mantine-NumberInput-root .mantine-NumberInput-section { display: none; }
.mantine-Flex-root > .mantine-NumberInput-root .mantine-NumberInput-input {
  padding-left: 0.25em !important; padding-right: 0.3em !important; }
</style>
"""


def apply_theme(gui: viser.GuiApi) -> None:
    """Title, brand colour and no share button (it would contact an outside server)."""
    gui.configure_theme(
        titlebar_content=None, control_width="large", dark_mode=False, show_logo=False,
        show_share_button=False, brand_color=BRAND,
    )
    gui.set_panel_label("CBF Lab")
