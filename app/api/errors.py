"""Refusals and reading what a client sent.

Every byte of a request is untrusted: a body is read up to its limit and no further, parsed as
JSON with big integers kept finite-or-infinite (so validation refuses them by name) and nesting
bounded, and validated by the pydantic models of ``schemas``. Whatever goes wrong answers a 4xx
whose message is short and quotes nothing but (a bounded piece of) what the client sent.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from fastapi import Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, TypeAdapter, ValidationError
from starlette.requests import ClientDisconnect

from lessons.core.lesson import Lesson
from lessons.core.params import ParamError, ParamSet

from .schemas import ErrorBody

_ECHO = 40


class ApiError(Exception):
    """A refusal with its HTTP status; ``parameter``/``allowed`` point at what to change."""

    def __init__(self, status: int, message: str, parameter: str | None = None,
                 allowed: str | None = None, headers: Mapping[str, str] | None = None) -> None:
        super().__init__(message)
        self.status, self.message = status, message
        self.parameter = None if parameter is None else _short(str(parameter))
        self.allowed = allowed
        self.headers = dict(headers or {})

    def response(self) -> JSONResponse:
        body = {"detail": self.message, "parameter": self.parameter, "allowed": self.allowed}
        return JSONResponse(body, status_code=self.status, headers=self.headers)


ERRORS: dict[int | str, dict[str, Any]] = {
    403: {"model": ErrorBody, "description": "a browser page of another site (Origin)"},
    404: {"model": ErrorBody, "description": "unknown lesson"},
    413: {"model": ErrorBody, "description": "request too large (steps, values or body)"},
    422: {"model": ErrorBody, "description": "bad parameter, names it and its range"},
    500: {"model": ErrorBody, "description": "the run failed unexpectedly"},
    503: {"model": ErrorBody, "description": "all run slots are busy; see Retry-After"},
}


def _short(text: str) -> str:
    return text if len(text) <= _ECHO else text[: _ECHO - 1] + "…"


def param_error(cls: type[Lesson], err: ParamError) -> ApiError:
    """422 naming the parameter and, when it exists, its allowed range."""
    p = ParamSet(cls.PARAMS).by_name.get(err.name)
    allowed = p.range_text() if p else "known: " + ", ".join(q.name for q in cls.PARAMS)
    return ApiError(422, str(err), parameter=err.name, allowed=allowed)


# -- bodies ----------------------------------------------------------------------------------------
def _parse_int(text: str) -> int | float:
    """JSON integers beyond float range become inf, which validation then refuses by name
    (converting them later would raise OverflowError instead)."""
    if len(text) > 400:
        return float("inf") if text[0] != "-" else float("-inf")
    value = int(text)
    return value if abs(value) < 1e308 else float(text)


async def read_body(request: Request, limit: int) -> bytes:
    length = request.headers.get("content-length", "")
    if length.isdigit() and int(length) > limit:
        raise ApiError(413, f"request body of {length} bytes exceeds {limit} bytes")
    chunks, size = [], 0
    try:
        async for chunk in request.stream():  # without Content-Length: stop at the limit
            size += len(chunk)
            if size > limit:
                raise ApiError(413, f"request body of over {limit} bytes; the limit is {limit}")
            chunks.append(chunk)
    except ClientDisconnect:  # nobody to answer; not a server error worth a traceback
        raise ApiError(400, "the client left while sending its request") from None
    return b"".join(chunks)


def _depth(doc: Any, limit: int) -> bool:
    """Whether ``doc`` nests at most ``limit`` levels (iterative: no recursion to exhaust)."""
    stack = [(doc, 1)]
    while stack:
        node, level = stack.pop()
        if level > limit:
            return False
        if isinstance(node, dict):
            stack.extend((v, level + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, level + 1) for v in node)
    return True


def parse_json(raw: bytes, depth: int) -> dict[str, Any]:
    """A JSON object; an empty body means {} so ``curl -X POST`` runs the defaults."""
    if not raw.strip():
        return {}
    try:
        doc = json.loads(raw, parse_int=_parse_int)
    except RecursionError:
        raise ApiError(422, f"malformed JSON: nested deeper than {depth} levels") from None
    except (ValueError, UnicodeDecodeError) as err:
        raise ApiError(422, f"malformed JSON: {_short(str(err))}") from None
    if not isinstance(doc, dict):
        raise ApiError(422, "the body must be a JSON object")
    if not _depth(doc, depth):
        raise ApiError(422, f"malformed JSON: nested deeper than {depth} levels")
    return doc


# -- validation ----------------------------------------------------------------------------------
def validate(cls: type[Lesson], model: type[BaseModel] | TypeAdapter, doc: Any) -> Any:
    """The request as its model, or the first problem as a 422 (a lesson's parameter error
    carries its name and range, like the command line's)."""
    try:
        if isinstance(model, TypeAdapter):
            return model.validate_python(doc)
        return model.model_validate(doc)
    except ValidationError as err:
        raise _refusal(cls, err.errors(include_url=False)[0]) from None
    except RecursionError:
        raise ApiError(422, "the request nests too deeply") from None


def _refusal(cls: type[Lesson], e: Mapping[str, Any]) -> ApiError:
    inner = (e.get("ctx") or {}).get("error")
    if isinstance(inner, ParamError):
        return param_error(cls, inner)
    loc = [str(x) for x in e.get("loc", ()) if not isinstance(x, int)]
    where = _lesson_field(loc)
    kind = e.get("type", "")
    if kind == "extra_forbidden":
        if loc[:1] == ["params"] and len(loc) == 2:
            return param_error(cls, ParamError(loc[1], "unknown parameter; known: "
                                               + ", ".join(p.name for p in cls.PARAMS)))
        return ApiError(422, f"unknown field {_short(repr(loc[-1]))}", parameter=loc[-1])
    if kind == "union_tag_invalid" or (kind == "missing" and loc[-1:] == ["vary"]):
        names = ", ".join(p.name for p in cls.PARAMS)
        return ApiError(422, f"vary must name a parameter of {cls.id}", parameter="vary",
                        allowed=names)
    if loc[-1:] == ["values"] and kind in ("too_short", "missing"):
        return ApiError(422, "values must be a non-empty list", parameter="values")
    if loc[-1:] == ["values"] and kind == "too_long":
        return ApiError(413, f"values: {e.get('msg', '')}; the API sweeps at most "
                        f"{e.get('ctx', {}).get('max_length')}", parameter="values")
    if loc[-1:] in (["params"],) and kind in ("model_type", "model_attributes_type"):
        return ApiError(422, "params must be a JSON object of name: value",
                        parameter="params")
    if loc[-1:] == ["metrics"] and kind == "too_long":
        return ApiError(413, f"metrics: at most {e.get('ctx', {}).get('max_length')} names",
                        parameter="metrics")
    if where == "metrics":
        return ApiError(422, "metrics must be a list of metric names (each at most 64 "
                        "characters)", parameter="metrics")
    return ApiError(422, f"{where or 'body'}: {_short(e.get('msg', 'invalid'))}",
                    parameter=where or None)


def _lesson_field(loc: list[str]) -> str:
    """The part of a location a user names: a parameter, or a top-level field."""
    if "params" in loc and loc.index("params") + 1 < len(loc):
        return loc[loc.index("params") + 1]
    tops = [x for x in loc if x in ("values", "metrics", "vary", "params", "recording_csv")]
    return tops[-1] if tops else (loc[-1] if loc else "")
