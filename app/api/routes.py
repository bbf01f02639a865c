"""The routes: documented per lesson, so /docs shows each lesson's parameters and ranges."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from fastapi import FastAPI, Request, Response

from lessons import REGISTRY, recordings
from lessons.core.lesson import Lesson

from .errors import ERRORS
from .schemas import (
    Health,
    LessonDetail,
    LessonInfo,
    RecordingOut,
    RunResult,
    SweepResult,
    model_name,
    params_model,
    run_model,
    sweep_adapter,
)
from .service import Service, lesson_class, recording_out

CSV_OK = {"text/csv": {"schema": {"type": "string"}}}


def lesson_detail(cls: type[Lesson]) -> dict[str, Any]:
    params = [{**p.schema(), "range": p.range_text(), "label": p.display} for p in cls.PARAMS]
    return {"id": cls.id, "title": cls.title, "summary": cls.summary, "text": cls.text,
            "parameters": params, "compare_param": cls.compare_param,
            "compare_values": list(cls.compare_values)}


def add_info_routes(app: FastAPI, service: Service) -> None:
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
        return lesson_detail(lesson_class(lesson_id))


def add_recording_routes(app: FastAPI, service: Service) -> None:
    @app.get("/api/recordings", response_model=list[RecordingOut], tags=["recordings"])
    def shipped() -> list[dict[str, Any]]:
        """The recordings CBF Lab ships; pass an ``id`` as ``params.recording``."""
        return [recording_out(name) for name in recordings.SHIPPED]

    async def upload(request: Request) -> dict[str, Any]:
        return await service.upload(request)

    app.add_api_route(
        "/api/recordings", upload, methods=["POST"], tags=["recordings"],
        response_model=RecordingOut, status_code=201, summary="Upload a recording",
        description="The body is the CSV text (columns t,x,y,z in seconds and metres, robot "
                    "base frame; `?name=` labels error messages). It is validated line by line "
                    "and stored by content; the answer's `id` works as `params.recording` until "
                    "it is unused for a day.",
        openapi_extra={"requestBody": {"required": True, "content": {
            "text/csv": {"schema": {"type": "string"}}}}},
        responses={k: ERRORS[k] for k in (403, 413, 422)})


def _body(schema: dict[str, Any]) -> dict[str, Any]:
    return {"requestBody": {"required": True,
                            "content": {"application/json": {"schema": schema}}}}


def add_lesson_routes(app: FastAPI, service: Service, cls: type[Lesson]) -> None:
    lid, op = cls.id, cls.id.replace("-", "_")

    async def run(request: Request) -> Response:
        return await service.run(lid, request)

    async def sweep(request: Request) -> Response:
        return await service.sweep(lid, request)

    app.add_api_route(
        f"/api/lessons/{lid}/runs", run, methods=["POST"], tags=[lid], operation_id=f"run_{op}",
        summary=f"Run {lid} headless", openapi_extra=_body(_ref(run_model(cls))),
        description="One headless run. JSON by default; `Accept: text/csv` gives the same CSV "
                    "as `cbf-lab run`.",
        responses={200: {"model": RunResult, "content": CSV_OK}, **ERRORS})
    app.add_api_route(
        f"/api/lessons/{lid}/sweeps", sweep, methods=["POST"], tags=[lid],
        operation_id=f"sweep_{op}", summary=f"Sweep one parameter of {lid}",
        openapi_extra=_body({"$ref": f"#/components/schemas/{model_name(lid)}SweepRequest"}),
        description="One run per value, metrics table as `cbf-lab sweep` prints it.",
        responses={200: {"model": SweepResult, "content": CSV_OK}, **ERRORS})


def _ref(model: Any) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{model.__name__}"}


def add_fallback_routes(app: FastAPI, service: Service) -> None:
    """Any other id: a lesson registered after start-up, or a 404 that names the known ones."""

    @app.post("/api/lessons/{lesson_id}/runs", include_in_schema=False)
    async def run_any(lesson_id: str, request: Request) -> Response:
        return await service.run(lesson_id, request)

    @app.post("/api/lessons/{lesson_id}/sweeps", include_in_schema=False)
    async def sweep_any(lesson_id: str, request: Request) -> Response:
        return await service.sweep(lesson_id, request)


def add_schema_components(app: FastAPI, service: Service, classes: list[type[Lesson]]) -> None:
    """Each lesson's request models under components, where its routes refer to them."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = generate()
        found = schema.setdefault("components", {}).setdefault("schemas", {})
        for cls in classes:
            for model in (run_model(cls), params_model(cls)):
                _merge(found, model.model_json_schema(
                    by_alias=True, ref_template="#/components/schemas/{model}"), model.__name__)
            adapter = sweep_adapter(cls, service.limits)
            sweep = adapter.json_schema(by_alias=True,
                                        ref_template="#/components/schemas/{model}")
            _merge(found, sweep, f"{model_name(cls.id)}SweepRequest")
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _merge(found: dict[str, Any], schema: dict[str, Any], name: str) -> None:
    """A model's JSON schema into the components: its nested definitions beside it."""
    for sub, body in schema.pop("$defs", {}).items():
        found.setdefault(sub, body)
    found.setdefault(name, schema)
