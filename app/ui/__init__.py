"""The CBF Lab web UI (viser): ``build_server``/``serve`` in ``server.py``.

One ``Session`` per browser tab (``session.py``) coordinates what it owns:

- ``playback.py``  the clock: play, pause, speed, stepping in a frame budget, sliced seeking;
  the frame loop thread
- ``scene/``       the 3-D view: lesson scene data -> viser nodes, robots, drags, camera, grid
- ``widgets/``     the GUI: shell, lesson panels, controls, plots, read-outs, page styling
- ``jobs/``        the tab's background work (comparison runs, sweeps) on ``app/jobs.py``
- ``notifier.py``  errors, notifications and the "failed" pause
- ``files.py``     uploads in, run exports out
- ``tally.py``, ``numeric.py``  filter-status counts; round steps and downsampling
"""
