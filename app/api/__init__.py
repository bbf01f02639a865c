"""The REST API: every lesson's runs and sweeps over HTTP, beside the viser UI.

A third face on the same lesson objects: request models are generated from each lesson's
``Param`` definitions and validate with the lessons' own rules (so messages match the CLI's),
runs go through ``app.runs`` in the shared job runner's worker processes (so the CSV equals
``cbf-lab run``'s and the event loop keeps answering), and the OpenAPI schema comes from the
same models. Requests too large to be reasonable are refused before anything runs.

    schemas.py   request models from Params, answer models
    errors.py    refusals; reading bodies (size, JSON depth) and validating them
    service.py   runs, sweeps and recordings, within limits, in worker processes
    routes.py    the routes and their documentation
    app.py       create_app: routes, origin guard, local docs
    serve.py     start_api: uvicorn in a background thread beside the UI
"""

from .app import create_app
from .limits import Limits
from .serve import ApiHandle, start_api

__all__ = ["ApiHandle", "Limits", "create_app", "start_api"]
