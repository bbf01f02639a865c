"""The FastAPI application: routes, local docs, the origin guard, error answers."""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request, Response

from lessons import REGISTRY

from .. import jobs
from ..web.class_password import ClassPassword
from ..web.origins import OriginPolicy, tell_refused
from .errors import ApiError
from .intake import Slots
from .limits import Limits
from .login import add_class_password
from .routes import (
    add_fallback_routes,
    add_info_routes,
    add_lesson_routes,
    add_recording_routes,
    add_schema_components,
)
from .service import Service

SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


def create_app(max_concurrent_runs: int = 2, limits: Limits | None = None,
               origins: OriginPolicy | None = None,
               runner: jobs.JobRunner | None = None,
               password: ClassPassword | None = None) -> FastAPI:
    """The API for whatever lessons ``REGISTRY`` holds now; OpenAPI docs at /docs.

    ``origins``: which web pages may POST (default: none but pages of this machine's loopback
    addresses, which a caller that knows its ports should widen with ``with_ports``);
    ``runner``: the job runner the runs go to (default: the process-wide one); ``password``:
    the class password every route but the health probe asks for (``app.api.login``)."""
    service = Service(limits or Limits(), Slots(max_concurrent_runs),
                      runner=runner or jobs.runner())

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        yield
        service.close()

    app = FastAPI(title="CBF Lab API", version="0.1.0", docs_url=None, redoc_url=None,
                  lifespan=lifespan,
                  description="Headless runs and sweeps of the CBF Lab lessons (control barrier "
                              "functions as safety filters, after Ferraguti et al., IEEE RAM "
                              "2022). Parameters, units and ranges come from the lessons.")
    app.state.service = service
    app.state.origins = origins or OriginPolicy(frozenset())
    app.state.check_host = False  # ``start_api`` sets it: a test client's host is made up
    app.add_exception_handler(ApiError, _api_error)
    add_class_password(app, password)  # inside the origin guard: a foreign page is refused first
    app.middleware("http")(_origin_guard)
    add_info_routes(app, service)
    add_recording_routes(app, service)
    _add_local_docs(app)
    for cls in REGISTRY.values():
        add_lesson_routes(app, service, cls)
    add_fallback_routes(app, service)
    add_schema_components(app, service, list(REGISTRY.values()))
    return app


async def _api_error(_request: Request, err: Exception) -> Response:
    assert isinstance(err, ApiError)
    return err.response()


async def _origin_guard(request: Request,
                        call_next: Callable[[Request], Awaitable[Response]]) -> Response:
    """A browser page of another site may not make this server work (CSRF): state-changing
    requests carrying a foreign ``Origin`` are refused before anything is read, and no
    request may name another host (DNS rebinding, ``app.web.origins``)."""
    policy: OriginPolicy = request.app.state.origins
    host = request.headers.get("host")
    if request.app.state.check_host and not policy.allows_host(host):
        tell_refused("Host", host or "")
        return ApiError(403, "this server is not reached under that host name; see the "
                        "server's --allowed-origin option").response()
    origin = request.headers.get("origin")
    if request.method not in SAFE_METHODS and not policy.allows(origin, host):
        tell_refused("Origin", origin or "")
        return ApiError(403, "requests from this page's origin are not allowed; see the "
                        "server's --allowed-origin option").response()
    return await call_next(request)


def _add_local_docs(app: FastAPI) -> None:
    """Swagger UI from the swagger-ui-bundle package, served here: FastAPI's default /docs
    page loads its scripts from a CDN, which would reach outside the machine (and is blank
    offline)."""
    import swagger_ui_bundle
    from fastapi.openapi.docs import get_swagger_ui_html
    from fastapi.staticfiles import StaticFiles

    app.mount("/docs-static", StaticFiles(directory=swagger_ui_bundle.swagger_ui_path),
              name="docs-static")

    @app.get("/docs", include_in_schema=False)
    async def docs() -> Response:
        return get_swagger_ui_html(openapi_url="/openapi.json", title="CBF Lab API",
                                   swagger_js_url="/docs-static/swagger-ui-bundle.js",
                                   swagger_css_url="/docs-static/swagger-ui.css",
                                   swagger_favicon_url="/docs-static/favicon-32x32.png")
