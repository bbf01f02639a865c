"""What one request may ask for. A request above any limit is refused before it runs.

``SERVED_RUN_STEPS`` is the one step budget of every served face: an API run and a browser
tab's run (``app.ui.edits.check_budget``) alike. Only ``cbf-lab run`` on one's own machine
goes up to the lessons' own limit (``lessons.core.lesson.MAX_STEPS``).
"""

from __future__ import annotations

from dataclasses import dataclass

SERVED_RUN_STEPS = 200_000


@dataclass(frozen=True)
class Limits:
    """``run_steps`` bounds a run's time (about 10 s for the heaviest lesson) and memory;
    ``run_cells`` (rows x columns) bounds the size of the answer (about 50 MB of JSON);
    ``body_bytes`` bounds a run or sweep request (a recording inside it included),
    ``recording_bytes`` an uploaded recording; ``json_depth`` how deeply a body may nest."""

    run_steps: int = SERVED_RUN_STEPS
    run_cells: int = 4_000_000
    sweep_steps: int = 500_000
    sweep_values: int = 64
    sweep_metrics: int = 32  # metric names one sweep may ask for (a lesson has at most ~15)
    body_bytes: int = 1024 * 1024
    recording_bytes: int = 8 * 1024 * 1024
    json_depth: int = 16
