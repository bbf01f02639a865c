"""LaTeX in lesson Markdown, turned into MathML that Chromium typesets natively.

viser's Markdown renderer has no LaTeX support but passes raw HTML through, and browsers render
MathML. Display math becomes an HTML block of its own (so Markdown never parses inside it);
inline math stays inside its paragraph, with the few characters Markdown would read as
emphasis or code written as HTML entities.
"""

from __future__ import annotations

import html
import re
from functools import lru_cache

from latex2mathml.converter import convert

# $$...$$ first (may span lines), then $...$ on one paragraph (no blank line inside).
_DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.DOTALL)
_INLINE = re.compile(r"(?<![\\$])\$(?!\$)((?:[^$\n]|\n(?!\s*\n))+?)(?<!\\)\$")
# latex2mathml leaves some operator names as raw commands, e.g. <mi>\arg</mi>.
_RAW_COMMAND = re.compile(r"<mi>\\([A-Za-z]+)</mi>")
_TEXT_NODE = re.compile(r">([^<]+)<")
# Word subscripts (u_{des}, x_{obs}) are names, typeset upright as in the article.
_WORD_SUBSCRIPT = re.compile(r"_\{([A-Za-z]{2,})\}")
_MARKDOWN_SPECIAL = {"*": "&#42;", "_": "&#95;", "`": "&#96;", "~": "&#126;",
                     "[": "&#91;", "]": "&#93;", "\\": "&#92;", "$": "&#36;"}


def markdown_with_math(md: str) -> str:
    """Markdown with ``$$...$$`` as display MathML and ``$...$`` as inline MathML."""
    out = _DISPLAY.sub(lambda m: _display_block(m.group(1)), md)
    return _INLINE.sub(lambda m: _escape_for_markdown(latex_to_mathml(m.group(1))), out)


@lru_cache(maxsize=512)
def latex_to_mathml(tex: str, display: bool = False) -> str:
    """One formula as a single-line ``<math>`` element; a formula latex2mathml cannot read
    is shown as its LaTeX source in ``<code>`` rather than breaking the page."""
    try:
        source = _WORD_SUBSCRIPT.sub(r"_{\\mathrm{\1}}", tex.strip())
        mathml = convert(source, display="block" if display else "inline")
    except Exception:  # latex2mathml raises many types on malformed input
        return f'<code class="cbf-tex">{html.escape(tex.strip())}</code>'
    mathml = _RAW_COMMAND.sub(r"<mo>\1</mo>", mathml)
    return mathml.replace("\n", " ")


def _display_block(tex: str) -> str:
    """A display formula as its own HTML block: blank lines around it end any paragraph.
    Browsers do not line-break MathML, so a formula too wide for the lesson panel is split
    at its top-level ``\\quad``/``\\qquad`` gaps into centred lines."""
    lines = "".join(latex_to_mathml(part, True) for part in split_display(tex))
    return f'\n\n<div class="cbf-math-display">{lines}</div>\n\n'


MAX_GLYPHS = 46  # about what the 440 px lesson panel holds on one display line
_GAP = re.compile(r"\\q?quad\b")
_COMMAND = re.compile(r"\\[A-Za-z]+|\\.")


def glyphs(tex: str) -> int:
    """Rough printed width of a formula in characters (a command counts as one)."""
    return len(re.sub(r"[{}_^\s]", "", _COMMAND.sub("x", _GAP.sub("", tex))))


def _top_level_gaps(tex: str) -> list[tuple[int, int]]:
    depth, gaps = 0, []
    for i, ch in enumerate(tex):
        depth += (ch == "{") - (ch == "}")
        if ch == "\\" and depth == 0 and (m := _GAP.match(tex, i)):
            gaps.append((m.start(), m.end()))
    return gaps


def split_display(tex: str, limit: int = MAX_GLYPHS) -> list[str]:
    """The lines of a display formula: whole when it fits, else broken at top-level quad gaps,
    greedily, with a lone ``\\text{...}`` (like "s.t.") starting the line after it."""
    tex = tex.strip()
    if glyphs(tex) <= limit:
        return [tex]
    parts, start = [], 0
    for a, b in _top_level_gaps(tex):
        parts.append(tex[start:a].strip())
        start = b
    parts.append(tex[start:].strip())
    merged: list[str] = []
    for part in parts:
        if merged and merged[-1].startswith("\\text") and glyphs(merged[-1]) <= 8:
            merged[-1] = f"{merged[-1]} \\quad {part}"
        else:
            merged.append(part)
    lines: list[str] = []
    for part in merged:
        if lines and glyphs(lines[-1]) + glyphs(part) <= limit:
            lines[-1] = f"{lines[-1]} \\qquad {part}"
        else:
            lines.append(part)
    return [line for line in lines if line]


def _escape_for_markdown(mathml: str) -> str:
    """Entity-escape characters in text nodes that Markdown would otherwise interpret."""
    def fix(m: re.Match[str]) -> str:
        text = "".join(_MARKDOWN_SPECIAL.get(c, c) for c in m.group(1))
        return f">{text}<"
    return _TEXT_NODE.sub(fix, mathml)
