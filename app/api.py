"""The REST API: every lesson's runs and sweeps over HTTP, beside the viser UI.

It is a third face on the same lesson objects: parameters are validated by the lessons' own
``ParamSet`` (so the messages match the CLI's), runs go through ``app.runs`` (so the CSV equals
``cbf-lab run``'s byte for byte) and the OpenAPI schema is generated from each lesson's
``Param`` definitions. Requests too large to be reasonable are refused before anything runs;
runs execute in worker threads, a few at a time, so the event loop (and a UI in the same
process) keeps answering.
"""

from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Annotated, Any, Literal

import numpy as np
import uvicorn
from fastapi import FastAPI, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field, create_model
from starlette.concurrency import run_in_threadpool

from lessons import REGISTRY
from lessons.core.lesson import MAX_STEPS, Lesson
from lessons.core.params import Param, ParamError, ParamSet

from .runs import build_lesson, planned_steps, run_csv, sweep_csv, sweep_table

log = logging.getLogger("cbf_lab.api")

RETRY_AFTER_S = 2  # a typical run takes well under a second; a sweep a few seconds
PARALLEL_SWEEP_STEPS = 100_000  # below this, starting worker processes costs more than it saves


@dataclass(frozen=True)
class Limits:
    """What one request may ask for. A request above any limit is refused before it runs.

    ``run_steps`` bounds a run's time (about 10 s for the heaviest lesson) and memory;
    ``run_cells`` (rows x columns) bounds the size of the answer (about 50 MB of JSON).
    """

    run_steps: int = 200_000
    run_cells: int = 4_000_000
    sweep_steps: int = 500_000
    sweep_values: int = 64
    body_bytes: int = 256 * 1024


class ApiError(Exception):
    """A refusal with its HTTP status; ``parameter``/``allowed`` point at what to change."""

    def __init__(self, status: int, message: str, parameter: str | None = None,
                 allowed: str | None = None, headers: Mapping[str, str] | None = None) -> None:
        super().__init__(message)
        self.status, self.message = status, message
        self.parameter, self.allowed = parameter, allowed
        self.headers = dict(headers or {})

    def response(self) -> JSONResponse:
        body = {"detail": self.message, "parameter": self.parameter, "allowed": self.allowed}
        return JSONResponse(body, status_code=self.status, headers=self.headers)


class ErrorBody(BaseModel):
    """Every refusal: what is wrong, and for a parameter what it may be."""

    detail: str
    parameter: str | None = None
    allowed: str | None = None


class LessonInfo(BaseModel):
    id: str
    title: str
    summary: str


class LessonDetail(LessonInfo):
    text: str = Field(description="Markdown with $$...$$ display math")
    parameters: list[dict[str, Any]] = Field(description="Param.schema() plus its range text")
    compare_param: str | None
    compare_values: list[float]


class RunResult(BaseModel):
    lesson: str
    params: dict[str, Any]
    columns: list[str]
    rows: list[list[float | str | None]]
    summary: dict[str, float | None] = Field(description="the lesson's metrics(); null if "
                                             "not finite")


class SweepResult(BaseModel):
    lesson: str
    vary: str
    params: dict[str, Any]
    metrics: list[str]
    rows: list[list[Any]] = Field(description="[value, metric...] per run")


class Health(BaseModel):
    status: str
    lessons: list[str]
    active_runs: int
    max_concurrent_runs: int
    limits: dict[str, int]


# -- the OpenAPI schema, from the lessons' Params ------------------------------------------------
def _annotation(p: Param) -> Any:
    """The pydantic type of one Param; only used to document it, ParamSet validates."""
    bounds = {"ge": p.min, "le": p.max}
    if p.kind == "float":
        return Annotated[float, Field(**bounds)]
    if p.kind == "int":
        return Annotated[int, Field(**bounds)]
    if p.kind == "vector":
        item = Annotated[float, Field(**bounds)]
        return Annotated[list[item], Field(min_length=p.size, max_length=p.size)]
    if p.kind == "bool":
        return bool
    if p.kind == "choice":
        return Literal[tuple(p.choices)]
    return Annotated[str, Field(description="a file name in the lesson's assets folder")]


def _model_name(lesson_id: str) -> str:
    return "".join(part.capitalize() for part in lesson_id.replace("_", "-").split("-"))


def params_model(cls: type[Lesson]) -> type[BaseModel]:
    """A pydantic model of a lesson's parameters: the OpenAPI schema of its ``params``.

    Fields get neutral names with the parameter name as alias, so a parameter called like a
    BaseModel attribute cannot break the model.
    """
    fields: dict[str, Any] = {}
    for i, p in enumerate(cls.PARAMS):
        default = list(p.default) if p.kind == "vector" else p.default
        unit = f" [{p.unit}]" if p.unit else ""
        fields[f"p{i}"] = (_annotation(p), Field(
            default=default, alias=p.name, title=p.display,
            description=f"{p.meaning}{unit}; {p.range_text()}",
            json_schema_extra={"x-unit": p.unit, "x-resets": p.resets}))
    return create_model(f"{_model_name(cls.id)}Params",
                        __config__=ConfigDict(extra="forbid", populate_by_name=False), **fields)


def params_schema_name(cls: type[Lesson]) -> str:
    return f"{_model_name(cls.id)}Params"


def _params_schema(cls: type[Lesson]) -> dict[str, Any]:
    """JSON schema of a lesson's ``params`` object (a component, referenced by its routes)."""
    schema = params_model(cls).model_json_schema(by_alias=True)
    schema["description"] = (f"Parameters of {cls.id}; all optional (defaults shown). A run "
                             "may take at most the API's step limit: ceil(duration / dt).")
    return schema


def _ref(cls: type[Lesson]) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{params_schema_name(cls)}"}


def _run_body_schema(cls: type[Lesson]) -> dict[str, Any]:
    return {"type": "object", "title": f"{_model_name(cls.id)}RunRequest",
            "additionalProperties": False, "properties": {"params": _ref(cls)}}


def _sweep_body_schema(cls: type[Lesson], limits: Limits) -> dict[str, Any]:
    """One alternative per parameter, so the schema says which values suit ``vary``."""
    field_schemas = _params_schema(cls)["properties"]
    metrics = {"type": "array", "items": {"type": "string"},
               "description": "metrics to report (default: all)"}

    def branch(p: Param) -> dict[str, Any]:
        item = {k: v for k, v in field_schemas[p.name].items() if k not in ("default", "title")}
        return {"type": "object", "title": f"vary {p.name}", "required": ["vary", "values"],
                "additionalProperties": False,
                "properties": {"vary": {"const": p.name},
                               "values": {"type": "array", "items": item, "minItems": 1,
                                          "maxItems": limits.sweep_values},
                               "params": _ref(cls), "metrics": metrics}}

    return {"title": f"{_model_name(cls.id)}SweepRequest",
            "oneOf": [branch(p) for p in cls.PARAMS]}


def _request_body(schema: dict[str, Any]) -> dict[str, Any]:
    return {"requestBody": {"required": True,
                            "content": {"application/json": {"schema": schema}}}}


ERRORS: dict[int | str, dict[str, Any]] = {
    404: {"model": ErrorBody, "description": "unknown lesson"},
    413: {"model": ErrorBody, "description": "request too large (steps, values or body)"},
    422: {"model": ErrorBody, "description": "bad parameter, names it and its range"},
    500: {"model": ErrorBody, "description": "the run failed unexpectedly"},
    503: {"model": ErrorBody, "description": "all run slots busy; see Retry-After"},
}
CSV_OK = {"text/csv": {"schema": {"type": "string"}}}


# -- request reading and validation ---------------------------------------------------------------
def _parse_int(text: str) -> int | float:
    """JSON integers beyond float range become inf, which validation then refuses by name
    (converting them later would raise OverflowError instead)."""
    value = int(text)
    return value if abs(value) < 1e308 else float(text)


async def _read_json(request: Request, limit: int) -> dict[str, Any]:
    """The request body as a JSON object; empty means {} so ``curl -X POST`` runs defaults."""
    length = request.headers.get("content-length", "")
    if length.isdigit() and int(length) > limit:
        raise ApiError(413, f"request body of {length} bytes exceeds {limit} bytes")
    chunks, size = [], 0
    async for chunk in request.stream():  # without Content-Length: stop reading at the limit
        size += len(chunk)
        if size > limit:
            raise ApiError(413, f"request body of over {limit} bytes; the limit is {limit}")
        chunks.append(chunk)
    raw = b"".join(chunks)
    if not raw.strip():
        return {}
    try:
        doc = json.loads(raw, parse_int=_parse_int)
    except (ValueError, UnicodeDecodeError) as err:
        raise ApiError(422, f"malformed JSON: {err}") from None
    if not isinstance(doc, dict):
        raise ApiError(422, "the body must be a JSON object")
    return doc


def _check_keys(doc: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    for key in doc:
        if key not in allowed:
            raise ApiError(422, f"unknown field {key!r}; allowed: {', '.join(allowed)}",
                           parameter=key, allowed=", ".join(allowed))


def _lesson_class(lesson_id: str) -> type[Lesson]:
    cls = REGISTRY.get(lesson_id)
    if cls is None:
        raise ApiError(404, f"unknown lesson {lesson_id!r}; known: {', '.join(REGISTRY)}")
    return cls


def _param_error(cls: type[Lesson], err: ParamError) -> ApiError:
    """422 naming the parameter and, when it exists, its allowed range."""
    p = ParamSet(cls.PARAMS).by_name.get(err.name)
    allowed = p.range_text() if p else "known: " + ", ".join(q.name for q in cls.PARAMS)
    return ApiError(422, str(err), parameter=err.name, allowed=allowed)


def _check_path(p: Param, value: Any) -> None:
    """Path parameters name a file in the lesson's assets folder; over HTTP only a bare name is
    accepted, so a client cannot make the server read any file it likes."""
    if isinstance(value, str) and ("/" in value or "\\" in value or ".." in value):
        raise ParamError(p.name, f"{value!r}: only a bare file name is accepted over the API")


def _validated(cls: type[Lesson], params: Any) -> dict[str, Any]:
    """Canonical values of a request's ``params`` (only those given), or a 422."""
    if params is None:
        return {}
    if not isinstance(params, dict):
        raise ApiError(422, "params must be a JSON object of name: value", parameter="params")
    try:
        ps = ParamSet(cls.PARAMS, params)
        for name in params:
            if ps.by_name[name].kind == "path":
                _check_path(ps.by_name[name], params[name])
    except ParamError as err:
        raise _param_error(cls, err) from None
    return {name: ps.values[name] for name in params}


def _steps(cls: type[Lesson], values: Mapping[str, Any]) -> int:
    try:
        return planned_steps(cls.id, values)
    except ParamError as err:
        raise _param_error(cls, err) from None


def _too_many_steps(steps: int, limit: int, what: str) -> ApiError:
    return ApiError(413, f"{what} would take {steps} steps; the API allows {limit}: shorten "
                    f"duration or enlarge dt (the CLI allows up to {MAX_STEPS})",
                    parameter="duration", allowed=f"ceil(duration / dt) <= {limit}")


def _wants_csv(accept: str) -> bool:
    """True when the Accept header prefers text/csv to JSON (JSON is the default)."""
    best = {"csv": 0.0, "json": 0.0}
    for item in accept.split(","):
        media, *opts = (s.strip() for s in item.split(";"))
        q = 1.0
        for opt in opts:
            if opt.startswith("q="):
                try:
                    q = float(opt[2:])
                except ValueError:
                    q = 0.0
        if media in ("text/csv", "text/*"):
            best["csv"] = max(best["csv"], q)
        elif media in ("application/json", "application/*", "*/*"):
            best["json"] = max(best["json"], q)
    return best["csv"] > best["json"]


def _finite(x: Any) -> Any:
    """JSON has no NaN or infinity: an undefined number is null."""
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    return x


def _jsonable(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else _finite(v) for k, v in values.items()}


# -- running -------------------------------------------------------------------------------------
class Slots:
    """A non-blocking counting semaphore that can say how many slots are taken."""

    def __init__(self, n: int) -> None:
        self.n, self.active = n, 0
        self._lock = threading.Lock()

    @contextmanager
    def take(self) -> Iterator[None]:
        with self._lock:
            if self.active >= self.n:
                raise ApiError(503, f"all {self.n} run slots are busy; retry in "
                               f"{RETRY_AFTER_S} s", headers={"Retry-After": str(RETRY_AFTER_S)})
            self.active += 1
        try:
            yield
        finally:
            with self._lock:
                self.active -= 1


def run_document(lesson: Lesson) -> bytes:
    """The JSON answer of a run; built in the worker thread, since large runs take seconds."""
    h = lesson.history
    data = h.matrix()
    cells = data.astype(object) if not np.all(np.isfinite(data)) else data
    if cells is not data:
        cells[~np.isfinite(data)] = None
    rows = cells.tolist()
    for row, status in zip(rows, h.status, strict=True):
        row.append(status)
    doc = {"lesson": lesson.id, "params": _jsonable(lesson.p),
           "columns": [*h.columns, "status"], "rows": rows,
           "summary": {k: _finite(v) for k, v in lesson.metrics().items()}}
    return json.dumps(doc, allow_nan=False, separators=(",", ":")).encode()


@dataclass
class Service:
    """The API's state: its limits and run slots, and the two things that take time."""

    limits: Limits
    slots: Slots

    async def in_slot(self, work: Callable[[], Response]) -> Response:
        """Run ``work`` in a worker thread if a slot is free; 503 otherwise; 500 if it fails."""
        with self.slots.take():
            try:
                return await run_in_threadpool(work)
            except ApiError:
                raise
            except Exception as err:  # a bug, not bad input: log it and answer, don't crash
                log.exception("run failed")
                raise ApiError(500, f"run failed: {type(err).__name__}: {err}") from None

    async def run(self, lesson_id: str, request: Request) -> Response:
        cls = _lesson_class(lesson_id)
        doc = await _read_json(request, self.limits.body_bytes)
        _check_keys(doc, ("params",))
        values = _validated(cls, doc.get("params"))
        steps = _steps(cls, values)
        if steps > self.limits.run_steps:
            raise _too_many_steps(steps, self.limits.run_steps, "this run")
        as_csv = _wants_csv(request.headers.get("accept", ""))
        return await self.in_slot(lambda: self._run_now(cls, values, as_csv))

    def _run_now(self, cls: type[Lesson], values: dict[str, Any], as_csv: bool) -> Response:
        try:
            lesson = build_lesson(cls.id, values)
        except ParamError as err:
            raise _param_error(cls, err) from None
        except ValueError as err:  # e.g. a recording that cannot be read: the input's fault
            raise ApiError(422, str(err)) from None
        cells = lesson.n_steps * (len(lesson.history.columns) + 1)
        if cells > self.limits.run_cells:
            raise ApiError(413, f"the answer would have {cells} cells ({lesson.n_steps} rows); "
                           f"the API allows {self.limits.run_cells}", parameter="duration")
        lesson.run()
        if as_csv:
            return Response(run_csv(lesson), media_type="text/csv; charset=utf-8")
        return Response(run_document(lesson), media_type="application/json")

    async def sweep(self, lesson_id: str, request: Request) -> Response:
        cls = _lesson_class(lesson_id)
        doc = await _read_json(request, self.limits.body_bytes)
        _check_keys(doc, ("vary", "values", "params", "metrics"))
        name, values = self._sweep_values(cls, doc)
        base = _validated(cls, doc.get("params"))
        checked = [_validated(cls, {**base, name: v})[name] for v in values]
        total = self._sweep_steps(cls, base, name, checked)
        metrics = doc.get("metrics") or []
        if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
            raise ApiError(422, "metrics must be a list of metric names", parameter="metrics")
        as_csv = _wants_csv(request.headers.get("accept", ""))
        return await self.in_slot(
            lambda: self._sweep_now(cls, base, name, checked, metrics, total, as_csv))

    def _sweep_values(self, cls: type[Lesson], doc: Mapping[str, Any]) -> tuple[str, list]:
        names = [p.name for p in cls.PARAMS]
        name, values = doc.get("vary"), doc.get("values")
        if name not in names:
            raise ApiError(422, f"vary must name a parameter of {cls.id}; got {name!r}",
                           parameter="vary", allowed=", ".join(names))
        if not isinstance(values, list) or not values:
            raise ApiError(422, "values must be a non-empty list", parameter="values")
        if len(values) > self.limits.sweep_values:
            raise ApiError(413, f"{len(values)} values; the API sweeps at most "
                           f"{self.limits.sweep_values}", parameter="values",
                           allowed=f"1 to {self.limits.sweep_values} values")
        return name, values

    def _sweep_steps(self, cls: type[Lesson], base: dict[str, Any], name: str,
                     values: list[Any]) -> int:
        """Total steps of the sweep, refused if it or any one run is above the limits."""
        steps = [_steps(cls, {**base, name: v}) for v in values]
        if max(steps) > self.limits.run_steps:
            raise _too_many_steps(max(steps), self.limits.run_steps, "one run of this sweep")
        if sum(steps) > self.limits.sweep_steps:
            raise _too_many_steps(sum(steps), self.limits.sweep_steps, "this sweep")
        return sum(steps)

    def _sweep_now(self, cls: type[Lesson], base: dict[str, Any], name: str, values: list,
                   metrics: list[str], total: int, as_csv: bool) -> Response:
        try:
            names, rows = sweep_table(cls.id, base, name, values, metrics,
                                      parallel=total >= PARALLEL_SWEEP_STEPS)
        except ParamError as err:
            raise ApiError(422, str(err), parameter=err.name) from None
        if as_csv:
            return Response(sweep_csv(name, names, rows), media_type="text/csv; charset=utf-8")
        out = [[list(r[0]) if isinstance(r[0], tuple) else r[0], *map(_finite, r[1:])]
               for r in rows]
        doc = {"lesson": cls.id, "vary": name, "params": _jsonable(base), "metrics": names,
               "rows": out}
        return Response(json.dumps(doc, allow_nan=False), media_type="application/json")


# -- the app ---------------------------------------------------------------------------------------
def _lesson_detail(cls: type[Lesson]) -> dict[str, Any]:
    params = [{**p.schema(), "range": p.range_text(), "label": p.display} for p in cls.PARAMS]
    return {"id": cls.id, "title": cls.title, "summary": cls.summary, "text": cls.text,
            "parameters": params, "compare_param": cls.compare_param,
            "compare_values": list(cls.compare_values)}


def _add_info_routes(app: FastAPI, service: Service) -> None:
    @app.get("/api/health", response_model=Health, tags=["info"])
    def health() -> dict[str, Any]:
        """Liveness, the lessons served, and how busy the run slots are."""
        return {"status": "ok", "lessons": list(REGISTRY), "active_runs": service.slots.active,
                "max_concurrent_runs": service.slots.n, "limits": asdict(service.limits)}

    @app.get("/api/lessons", response_model=list[LessonInfo], tags=["info"])
    def lessons() -> list[dict[str, str]]:
        """Every lesson: id, title, one-line summary."""
        return [{"id": c.id, "title": c.title, "summary": c.summary} for c in REGISTRY.values()]

    @app.get("/api/lessons/{lesson_id}", response_model=LessonDetail, tags=["info"],
             responses={404: ERRORS[404]})
    def lesson(lesson_id: str) -> dict[str, Any]:
        """A lesson's text and its parameters with unit, range, default and meaning."""
        return _lesson_detail(_lesson_class(lesson_id))


def _add_lesson_routes(app: FastAPI, service: Service, cls: type[Lesson]) -> None:
    """Documented routes for one lesson, so /docs shows its parameters and their ranges."""
    lid, op = cls.id, cls.id.replace("-", "_")

    async def run(request: Request) -> Response:
        return await service.run(lid, request)

    async def sweep(request: Request) -> Response:
        return await service.sweep(lid, request)

    app.add_api_route(
        f"/api/lessons/{lid}/runs", run, methods=["POST"], tags=[lid], operation_id=f"run_{op}",
        summary=f"Run {lid} headless", openapi_extra=_request_body(_run_body_schema(cls)),
        description="One headless run. JSON by default; `Accept: text/csv` gives the same CSV "
                    "as `cbf-lab run`.",
        responses={200: {"model": RunResult, "content": CSV_OK}, **ERRORS})
    app.add_api_route(
        f"/api/lessons/{lid}/sweeps", sweep, methods=["POST"], tags=[lid],
        operation_id=f"sweep_{op}", summary=f"Sweep one parameter of {lid}",
        openapi_extra=_request_body(_sweep_body_schema(cls, service.limits)),
        description="One run per value, metrics table as `cbf-lab sweep` prints it.",
        responses={200: {"model": SweepResult, "content": CSV_OK}, **ERRORS})


def _add_fallback_routes(app: FastAPI, service: Service) -> None:
    """Any other id: a lesson registered after start-up, or a 404 that names the known ones."""

    @app.post("/api/lessons/{lesson_id}/runs", include_in_schema=False)
    async def run_any(lesson_id: str, request: Request) -> Response:
        return await service.run(lesson_id, request)

    @app.post("/api/lessons/{lesson_id}/sweeps", include_in_schema=False)
    async def sweep_any(lesson_id: str, request: Request) -> Response:
        return await service.sweep(lesson_id, request)


async def _api_error(_request: Request, err: Exception) -> Response:
    assert isinstance(err, ApiError)
    return err.response()


def create_app(max_concurrent_runs: int = 2, limits: Limits | None = None) -> FastAPI:
    """The API for whatever lessons ``REGISTRY`` holds now; OpenAPI docs at /docs."""
    app = FastAPI(title="CBF Lab API", version="0.1.0", docs_url=None, redoc_url=None,
                  description="Headless runs and sweeps of the CBF Lab lessons (control barrier "
                              "functions as safety filters, after Ferraguti et al., IEEE RAM "
                              "2022). Parameters, units and ranges come from the lessons.")
    service = Service(limits or Limits(), Slots(max_concurrent_runs))
    app.state.service = service
    app.add_exception_handler(ApiError, _api_error)
    _add_info_routes(app, service)
    _add_local_docs(app)
    for cls in REGISTRY.values():
        _add_lesson_routes(app, service, cls)
    _add_fallback_routes(app, service)
    _add_param_components(app, list(REGISTRY.values()))
    return app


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


def _add_param_components(app: FastAPI, classes: list[type[Lesson]]) -> None:
    """Each lesson's params schema once, under components, for its run and sweep bodies."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        schema = generate()
        found = schema.setdefault("components", {}).setdefault("schemas", {})
        for cls in classes:
            found.setdefault(params_schema_name(cls), _params_schema(cls))
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


# -- serving beside the UI -----------------------------------------------------------------------
@dataclass
class ApiHandle:
    """A running API server in a background thread."""

    server: uvicorn.Server
    thread: threading.Thread
    sock: socket.socket
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def stop(self, timeout: float = 5.0) -> None:
        self.server.should_exit = True
        self.thread.join(timeout)
        self.sock.close()


def _bind(host: str, port: int) -> socket.socket:
    """Bind here, in the caller's thread, so a taken port is an OSError the CLI can report
    (uvicorn would log it and exit its own thread)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise OSError(err.errno, f"cannot serve the API on {host}:{port}: {err.strerror}") from None
    return sock


def start_api(host: str = "127.0.0.1", port: int = 8000, app: FastAPI | None = None,
              timeout: float = 10.0) -> ApiHandle:
    """Serve the API from a daemon thread and return once it accepts connections.

    uvicorn 0.56 installs signal handlers only in the main thread, so Ctrl+C still reaches
    the UI's loop; ``stop()`` ends the server.
    """
    sock = _bind(host, port)
    config = uvicorn.Config(app or create_app(), host=host, port=sock.getsockname()[1],
                            log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]},
                              name="cbf-lab-api", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            server.should_exit = True
            sock.close()
            raise RuntimeError(f"the API server did not start on {host}:{port}")
        time.sleep(0.01)
    return ApiHandle(server, thread, sock, host, sock.getsockname()[1])
