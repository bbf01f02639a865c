"""What the API does: runs, sweeps and recordings, within limits, in worker processes.

The event loop only reads, validates and answers. Every run executes in the shared job
runner's worker processes (``app.jobs``), which write their answer to a spool file that is
streamed back and deleted, so neither a long run nor a 50 MB answer holds up other requests or
stays in this process's memory; a sweep's table is built on a thread. A few runs at a time
(``Slots``); more get a quick 503. A sweep's points go through the pool's fair queue
(``app.fair``): sweeps take turns and leave a worker to single runs and the UI. A client that
leaves stops its work that has not started (``intake.watch``).
"""

from __future__ import annotations

import asyncio
import logging
import os
import shutil
import tempfile
import uuid
import weakref
from collections.abc import Mapping
from concurrent.futures import Future
from contextlib import suppress
from dataclasses import dataclass, field
from typing import Any

from fastapi import Request, Response
from fastapi.responses import FileResponse, JSONResponse
from starlette.background import BackgroundTask

from lessons import REGISTRY, recordings
from lessons.core.lesson import MAX_STEPS, Lesson
from lessons.core.params import ParamError, ParamSet
from lessons.recording import RecordingError

from .. import fair, jobs, runs
from .errors import ApiError, param_error, parse_json, read_body, validate
from .intake import ClientLeft, Slots, require_json, wants_csv, watch
from .limits import Limits
from .schemas import given, run_model, sweep_adapter

log = logging.getLogger("cbf_lab.api")

def lesson_class(lesson_id: str) -> type[Lesson]:
    cls = REGISTRY.get(lesson_id)
    if cls is None:
        raise ApiError(404, f"unknown lesson {lesson_id[:40]!r}; known: {', '.join(REGISTRY)}")
    return cls


def _too_many_steps(steps: int, limit: int, what: str) -> ApiError:
    return ApiError(413, f"{what} would take {steps} steps; the API allows {limit}: shorten "
                    f"duration or enlarge dt (the CLI allows up to {MAX_STEPS})",
                    parameter="duration", allowed=f"ceil(duration / dt) <= {limit}")


@dataclass
class Service:
    """The API's state: its limits, run slots, job runner and spool folder."""

    limits: Limits
    slots: Slots
    runner: jobs.JobRunner = field(default_factory=jobs.runner)
    # uploads parsed at once: their own few, so a stream of uploads neither holds the run
    # slots nor more than the fair queue's share of the workers
    uploads: Slots = field(default_factory=lambda: Slots(2, "upload slots"))
    _spool: str | None = field(default=None, init=False, repr=False)
    _cleanup: weakref.finalize | None = field(default=None, init=False, repr=False)

    @property
    def spool(self) -> str:
        """The folder run answers are written to, made when the first run needs it: an app
        that is built but never serves (its OpenAPI schema, a test) leaves nothing behind."""
        if self._spool is None:
            self._spool = tempfile.mkdtemp(prefix="cbf-lab-api-")
            # removed at shutdown (``close``) or, if the server never shut down cleanly, at
            # interpreter exit
            self._cleanup = weakref.finalize(self, shutil.rmtree, self._spool, True)
        return self._spool

    def close(self) -> None:
        if self._cleanup is not None:
            self._cleanup()
        self._spool = self._cleanup = None

    # -- helpers -------------------------------------------------------------------------------
    def _steps(self, cls: type[Lesson], values: Mapping[str, Any]) -> int:
        try:
            return cls.planned_steps(ParamSet(cls.PARAMS, dict(values)).values)
        except ParamError as err:
            raise param_error(cls, err) from None

    def _submit(self, fn: Any, cls: type[Lesson], *args: Any, owner: object = None
                ) -> Future:
        """A lesson job for the pool now, or, with an ``owner`` (a sweep), in its turn."""
        where = {"in_process": not jobs.importable(cls)}
        if owner is None:
            return self.runner.submit(fn, jobs.LessonRef.of(cls), *args, **where)
        return fair.queue_of(self.runner).submit(owner, fn, jobs.LessonRef.of(cls), *args,
                                                 **where)

    async def _job(self, fn: Any, cls: type[Lesson], *args: Any) -> Any:
        return await self._result(self._submit(fn, cls, *args), cls)

    async def _result(self, future: Future, cls: type[Lesson]) -> Any:
        """A lesson job's answer; a lesson's refusal is the client's fault (422/413), any
        other failure a bug, logged and answered with a 500."""
        try:
            return await asyncio.wrap_future(future)
        except ParamError as err:
            raise param_error(cls, err) from None
        except runs.AnswerTooLarge as err:
            raise ApiError(413, str(err), parameter="duration") from None
        except (RecordingError, ValueError) as err:  # input the lesson could not use
            raise ApiError(422, str(err)) from None
        except Exception as err:  # a bug, not bad input: log it and answer, don't crash
            log.exception("run failed")
            raise ApiError(500, f"run failed: {type(err).__name__}: {err}") from None

    async def _with_recording(self, cls: type[Lesson], values: dict[str, Any],
                              text: str | None) -> dict[str, Any]:
        """``recording_csv`` in a request: validated, stored, and used by reference."""
        if text is None:
            return values
        name = next(p.name for p in cls.PARAMS if p.kind == "recording")
        ref = await self.register(text, "recording_csv")
        return {**values, name: ref}

    async def register(self, text: str, source: str, store: Any = recordings.register) -> Any:
        """Store a recording (``store``: ``recordings.register`` or ``register_info``);
        parsing a few MB of CSV runs in a worker, not on the loop, in the fair queue's share
        (``app.fair``), so uploads leave a worker to the runs."""
        job = fair.queue_of(self.runner).submit(object(), store, text, source)
        try:
            return await asyncio.wrap_future(job)
        except RecordingError as err:
            raise ApiError(422, str(err), parameter="recording") from None

    # -- runs -------------------------------------------------------------------------------------
    async def run(self, lesson_id: str, request: Request) -> Response:
        cls = lesson_class(lesson_id)
        require_json(request)
        doc = parse_json(await read_body(request, self.limits.body_bytes),
                         self.limits.json_depth)
        req = validate(cls, run_model(cls), doc)
        values = given(req.params) if req.params is not None else {}
        values = await self._with_recording(cls, values, getattr(req, "recording_csv", None))
        steps = self._steps(cls, values)
        if steps > self.limits.run_steps:
            raise _too_many_steps(steps, self.limits.run_steps, "this run")
        fmt = "csv" if wants_csv(request.headers.get("accept", "")) else "json"
        path = os.path.join(self.spool, f"{uuid.uuid4().hex}.{fmt}")
        with self.slots.take():
            future = self._submit(runs.run_to_file, cls, values, fmt, path,
                                  self.limits.run_cells)
            try:
                done = await watch(request, self._result(future, cls), [future])
            except BaseException as err:
                _unlink(path)
                if isinstance(err, ClientLeft):
                    raise ApiError(400, "the client left before its answer") from None
                raise
        return FileResponse(done.path, media_type=done.media_type,
                            background=BackgroundTask(_unlink, done.path))

    # -- sweeps -----------------------------------------------------------------------------------
    async def sweep(self, lesson_id: str, request: Request) -> Response:
        cls = lesson_class(lesson_id)
        require_json(request)
        doc = parse_json(await read_body(request, self.limits.body_bytes),
                         self.limits.json_depth)
        req = validate(cls, sweep_adapter(cls, self.limits), doc)
        base = given(req.params) if req.params is not None else {}
        base = await self._with_recording(cls, base, getattr(req, "recording_csv", None))
        name, values = req.vary, list(req.values)
        self._sweep_steps(cls, base, name, values)
        as_csv = wants_csv(request.headers.get("accept", ""))
        metrics = list(dict.fromkeys(req.metrics))  # a name asked twice is one column
        with self.slots.take():
            names, rows, verdicts = await self._sweep_now(cls, base, name, values, metrics,
                                                          request)
        # the table is built on a thread: nothing a client asks for is serialized on the
        # event loop that every request (and, in one process, every tab) shares
        return await asyncio.to_thread(_sweep_answer, cls.id, name, base, names, rows,
                                       verdicts, as_csv)

    def _sweep_steps(self, cls: type[Lesson], base: dict[str, Any], name: str,
                     values: list[Any]) -> int:
        """Total steps of the sweep, refused if it or any one run is above the limits."""
        steps = [self._steps(cls, {**base, name: v}) for v in values]
        if max(steps) > self.limits.run_steps:
            raise _too_many_steps(max(steps), self.limits.run_steps, "one run of this sweep")
        if sum(steps) > self.limits.sweep_steps:
            raise _too_many_steps(sum(steps), self.limits.sweep_steps, "this sweep")
        return sum(steps)

    async def _sweep_now(self, cls: type[Lesson], base: dict[str, Any], name: str,
                         values: list[Any], metrics: list[str], request: Request
                         ) -> tuple[list[str], list[list[Any]], list[str]]:
        if metrics:
            known = await self._job(runs.probe_metrics, cls, {**base, name: values[0]})
            try:
                runs.check_metrics(metrics, known)
            except ParamError as err:
                raise ApiError(422, str(err), parameter=err.name) from None
        owner = object()  # this sweep's turn in the fair queue
        futures = [self._submit(jobs.lesson_metrics, cls, {**base, name: v}, owner=owner)
                   for v in values]
        try:
            results = await watch(request, asyncio.gather(
                *(self._result(f, cls) for f in futures)), futures)
        except ClientLeft:
            raise ApiError(400, "the client left before its answer") from None
        except BaseException:
            for f in futures:  # one point failed: the others need not run
                f.cancel()
            raise
        table = list(zip(values, results, strict=True))
        names = list(metrics) or list(table[0][1])
        return names, runs.sweep_rows(table, names), runs.sweep_verdicts(cls, table)

    # -- recordings --------------------------------------------------------------------------
    async def upload(self, request: Request) -> dict[str, Any]:
        with self.uploads.take():
            return await self._upload(request)

    async def _upload(self, request: Request) -> dict[str, Any]:
        raw = await read_body(request, self.limits.recording_bytes)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ApiError(422, "the recording is not UTF-8 text", parameter="recording") \
                from None
        name = _safe_label(request.query_params.get("name", "upload.csv"))
        info = await self.register(text, name, recordings.register_info)
        return {**_described(info), "expires_in_s": recordings.UPLOAD_TTL_S}


def _sweep_answer(lesson_id: str, name: str, base: dict[str, Any], names: list[str],
                  rows: list[list[Any]], verdicts: list[str], as_csv: bool) -> Response:
    if as_csv:
        return Response(runs.sweep_csv(name, names, rows, verdicts),
                        media_type="text/csv; charset=utf-8")
    out = [[list(r[0]) if isinstance(r[0], tuple | list) else r[0],
            *map(runs.finite, r[1:])] for r in rows]
    return JSONResponse({"lesson": lesson_id, "vary": name, "params": runs.jsonable(base),
                         "metrics": names, "rows": out, "verdicts": verdicts})


def recording_out(ref: str) -> dict[str, Any]:
    return _described(recordings.info(ref))


def _described(info: recordings.RecordingInfo) -> dict[str, Any]:
    return {"id": info.ref, "description": info.description, "duration_s": info.duration_s,
            "samples": info.samples, "rate_hz": info.rate_hz}


def _safe_label(name: str) -> str:
    """A client's file name, only to label its own error messages: short and plain."""
    keep = "".join(c if c.isalnum() or c in "._- " else "_" for c in name[-60:])
    return keep.strip() or "upload.csv"


def _unlink(path: str) -> None:
    with suppress(FileNotFoundError):
        os.unlink(path)
