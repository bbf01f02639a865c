"""The CBF Lab web UI (viser): ``build_server``/``serve`` in ``server.py``.

One ``Session`` per browser tab (``session.py``) coordinates what it owns:

- ``playback.py``  the clock: play, pause, speed, stepping in a frame budget, sliced seeking
  and recomputing, waiting for the page; the frame loop thread
- ``edits.py``     what an accepted edit does to the run on screen (recompute it or not)
- ``frames.py``    what one frame sends, and when each kind of widget refresh is due
- ``bridge.py``    the page script's messages (untrusted JSON) and the state it reads
- ``decimate.py``  min/max decimation of time series for the charts
- ``scene/``       the 3-D view: lesson scene data -> viser nodes, robots, trails in chunks,
                   drags, camera, grid
- ``widgets/``     the GUI: shell, lesson panels, controls, plots, read-outs, page styling
- ``jobs/``        the tab's background work (comparison runs, sweeps) on ``app/jobs.py``
- ``notifier.py``  errors, notifications and the "failed" pause
- ``files.py``     uploads in, run exports out
- ``tally.py``, ``numeric.py``  filter-status counts; round steps and ticks
"""
