"""The Study tab: what to notice in the open lesson, and its exercises with checks.

Built from the lesson's guide (``lessons.study``), like every other panel from lesson
attributes. A student picks or types a prediction and presses Check; the session runs the
check headless (in a worker) and hands the verdict back through ``show_outcome``. The panel
only draws: the progress it shows belongs to the tab (``StudyProgress``), so it survives a
change of lesson and a Reset clears it.
"""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass, field

import viser

from lessons.study import Exercise, Guide, Outcome

from .mathml import markdown_with_math

CHOOSE = "(choose)"  # the empty first entry of a choice exercise's dropdown


@dataclass
class StudyProgress:
    """A tab's verdicts: (lesson id, exercise id) -> (prediction as shown, outcome)."""

    done: dict[tuple[str, str], tuple[str, Outcome]] = field(default_factory=dict)

    def record(self, lesson_id: str, exercise_id: str, prediction: str, outcome: Outcome
               ) -> None:
        self.done[(lesson_id, exercise_id)] = (prediction, outcome)

    def get(self, lesson_id: str, exercise_id: str) -> tuple[str, Outcome] | None:
        return self.done.get((lesson_id, exercise_id))

    def right(self, lesson_id: str | None = None) -> int:
        return sum(o.correct for (lid, _), (_, o) in self.done.items()
                   if lesson_id in (None, lid))

    def reset(self) -> None:
        self.done.clear()


def notices_markdown(guide: Guide) -> str:
    items = [f"- {n.text} *({html.escape(n.cite)}; try: {html.escape(n.control)})*"
             for n in guide.notices]
    return markdown_with_math("#### What to notice\n\n" + "\n".join(items))


def outcome_markdown(prediction: str, outcome: Outcome) -> str:
    verdict = "**Right.**" if outcome.correct else "**Not quite.**"
    return markdown_with_math(f"{verdict} You said *{prediction}*; the lesson's answer: "
                              f"**{outcome.answer}**.\n\n{outcome.detail}")


def progress_markdown(progress: StudyProgress, lesson_id: str, total: int) -> str:
    here = progress.right(lesson_id)
    everywhere = progress.right()
    return (f'<p class="cbf-progress" data-right="{here}" data-total="{total}">'
            f"Checked right: <b>{here} of {total}</b> in this lesson, {everywhere} in all "
            "lessons (kept for this tab).</p>")


OnCheck = Callable[[str, str], None]  # (exercise id, prediction as entered)


class StudyPanel:
    """Notices, one block per exercise (prompt, input, Check, verdict) and the progress."""

    def __init__(self, gui: viser.GuiApi, lesson_id: str, guide: Guide,
                 progress: StudyProgress, on_check: OnCheck, on_reset: Callable[[], None]
                 ) -> None:
        self.lesson_id = lesson_id
        self.guide = guide
        self.progress = progress
        gui.add_markdown(notices_markdown(guide))
        gui.add_markdown("#### Exercises\n\nCommit to a prediction, then press **Check**: "
                         "the lesson runs the exercise's scenario and shows the numbers.")
        self.inputs: dict[str, viser.GuiDropdownHandle | viser.GuiTextHandle] = {}
        self.results: dict[str, viser.GuiMarkdownHandle] = {}
        for i, ex in enumerate(guide.exercises, 1):
            with gui.add_folder(f"Exercise {i}", expand_by_default=True):
                self._exercise(gui, ex, on_check)
        self.summary = gui.add_html("")
        reset = gui.add_button("Reset progress", icon=viser.Icon.REFRESH,
                               hint="Forget this tab's answers in every lesson")
        reset.on_click(lambda _: on_reset())
        self.refresh()

    def _exercise(self, gui: viser.GuiApi, ex: Exercise, on_check: OnCheck) -> None:
        gui.add_markdown(markdown_with_math(f"{ex.prompt} *({ex.cite})*"))
        if ex.kind == "choice":
            box: viser.GuiDropdownHandle | viser.GuiTextHandle = gui.add_dropdown(
                "Your answer", (CHOOSE, *ex.choices), initial_value=CHOOSE)
        else:
            unit = f" [{ex.unit}]" if ex.unit else ""
            box = gui.add_text(f"Your answer{unit}", "",
                               hint=f"a number from {ex.low:g} to {ex.high:g}")
        button = gui.add_button("Check", icon=viser.Icon.CHECK,
                                hint="Run the exercise and compare with your prediction")
        button.on_click(lambda _: on_check(ex.id, str(box.value)))
        self.inputs[ex.id] = box
        self.results[ex.id] = gui.add_markdown("")

    def checking(self, exercise_id: str) -> None:
        self.results[exercise_id].content = "*Checking: the lesson is running…*"

    def refused(self, exercise_id: str, message: str) -> None:
        self.results[exercise_id].content = f"**Cannot check:** {html.escape(message)}"

    def refresh(self, clear_inputs: bool = False) -> None:
        """Show the tab's recorded verdicts for this lesson and the progress line;
        ``clear_inputs`` (after a reset) empties the answers of unchecked exercises too."""
        for ex in self.guide.exercises:
            done = self.progress.get(self.lesson_id, ex.id)
            self.results[ex.id].content = "" if done is None else outcome_markdown(*done)
            if done is None and clear_inputs:
                self.inputs[ex.id].value = CHOOSE if ex.kind == "choice" else ""
        self.summary.content = progress_markdown(self.progress, self.lesson_id,
                                                 len(self.guide.exercises))
