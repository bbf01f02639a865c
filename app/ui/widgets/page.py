"""What CBF Lab adds to viser's page beyond its widgets: a page script and CSS aimed at one
element. Everything that depends on how viser 1.1.1 builds its page (``viser==1.1.1`` is
pinned for it) is here and nowhere else.

The next step of the project injects its own script and stylesheet into the page; that small
JS bridge replaces this module and is where keyboard shortcuts and lesson links (reading the
page's query string, which never reaches the server) will be wired.
"""

from __future__ import annotations

from collections.abc import Iterable

import viser

# viser names the page "Viser" and offers no setting, and its keyboard camera controls treat
# arrow keys pressed on a focused slider as camera moves (a slider thumb is not a form
# element to them), so nudging γ with the keyboard would also spin the view. An image that
# fails to load is the one way innerHTML content may run a statement: it names the tab and
# stops arrow keys from bubbling past a slider (after React has handled them, before the
# camera listener on document).
_SCRIPT = ("document.title='CBF Lab';"
           "if(!window.cbfKeys){window.cbfKeys=1;"
           "document.body.addEventListener('keydown',function(e){"
           "var t=e.target;if(t&&t.closest&&t.closest('[role=slider]'))e.stopPropagation();"
           "});}")
TITLE_HTML = f'<img alt="" src="data:," style="display:none" onerror="{_SCRIPT}">'


def dom_id(slider: viser.GuiSliderHandle) -> str:
    """The DOM id viser 1.1.1 gives a slider's track: its handle's uuid.

    The one private viser attribute in ``app/ui``: viser has no public way to name or
    style one GUI element, and a slider always shows a number box beside it. Covered by
    ``test_log_slider_dom_id_is_the_id_viser_renders`` (and a browser test that the box is
    hidden), which fail when viser changes; the page bridge of the next step replaces it.
    """
    return slider._impl.uuid


def hide_index_boxes(sliders: Iterable[viser.GuiSliderHandle]) -> str:
    """CSS hiding the number box beside each logarithmic slider: the number box above it
    shows the real value, while the slider's own box would show a meaningless ladder index.
    (viser 1.1.1 renders the box as the next sibling of the element carrying the id.)"""
    sel = ", ".join(f'[id="{dom_id(s)}"] + *' for s in sliders)
    return f"<style>{sel} {{ display: none !important; }}</style>" if sel else ""
