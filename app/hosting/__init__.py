"""Hosting a class: several CBF Lab worker processes behind one public port.

* ``nginx_conf``  the nginx configuration: one public port, websocket upgrade, ``least_conn``
                  over the UI workers, ``/api/`` and the docs to the REST API (also a command
                  that writes the configuration for workers on several machines, ``deploy/``)
* ``proxy``       running Debian's nginx unprivileged from a folder of ours
* ``worker``      the entry of each child process: one UI worker (a viser server), the API,
                  or a program started so that it dies with the supervisor
* ``supervisor``  starts them, restarts a worker that dies, stops everything on Ctrl-C
* ``procs``       ports, health probes and process trees, for the supervisor and the tests

``cbf-lab serve --workers N`` (``app/cli.py``) is the way in; ``--workers 1`` without
``--no-nginx`` stays the single process it always was.
"""
