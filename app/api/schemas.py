"""The API's request and answer models. Request models are generated from each lesson's
``Param`` definitions and do the validation: every field runs ``Param.validate`` first, so a
bad value gets the same message over HTTP as on the command line, and the OpenAPI schema
(ranges, units, choices) is the same object that validates.
"""

from __future__ import annotations

import functools
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, create_model

from lessons.core.lesson import Lesson
from lessons.core.params import UPLOAD_REF, Param

from .limits import Limits

STRICT = ConfigDict(extra="forbid", populate_by_name=False)


def _checked(p: Param) -> BeforeValidator:
    """Runs the Param's own validation (ParamError is a ValueError: pydantic reports it)."""
    return BeforeValidator(p.validate)


def field_type(p: Param) -> Any:
    """The pydantic type of one Param: its own validation, then the documented type."""
    bounds = {"ge": p.min, "le": p.max}
    if p.kind == "float":
        return Annotated[float, Field(**bounds), _checked(p)]
    if p.kind == "int":
        return Annotated[int, Field(**bounds), _checked(p)]
    if p.kind == "vector":
        item = Annotated[float, Field(**bounds)]
        lo, hi = p.sizes or (p.size, p.size)
        return Annotated[list[item], Field(min_length=lo, max_length=hi), _checked(p)]
    if p.kind == "bool":
        return Annotated[bool, _checked(p)]
    if p.kind == "choice":
        return Annotated[Literal[tuple(p.choices)], _checked(p)]
    # a recording reference: a shipped name or an upload id, never a file name
    names = "|".join(re.escape(c) for c in p.choices)
    return Annotated[str, Field(pattern=f"^(|{names}|{UPLOAD_REF.pattern})$"), _checked(p)]


def model_name(lesson_id: str) -> str:
    return "".join(part.capitalize() for part in lesson_id.replace("_", "-").split("-"))


@functools.cache
def params_model(cls: type[Lesson]) -> type[BaseModel]:
    """A lesson's parameters. Fields get neutral names with the parameter name as alias, so a
    parameter called like a BaseModel attribute cannot break the model."""
    fields: dict[str, Any] = {}
    for i, p in enumerate(cls.PARAMS):
        default = list(p.default) if p.kind == "vector" else p.default
        unit = f" [{p.unit}]" if p.unit else ""
        fields[f"p{i}"] = (field_type(p), Field(
            default=default, alias=p.name, title=p.display,
            description=f"{p.meaning}{unit}; {p.range_text()}",
            json_schema_extra={"x-unit": p.unit, "x-resets": p.resets}))
    model = create_model(f"{model_name(cls.id)}Params", __config__=STRICT, **fields)
    model.__doc__ = (f"Parameters of {cls.id}; all optional (defaults shown). A run may take at "
                     "most the API's step limit: ceil(duration / dt).")
    return model


def given(model: BaseModel) -> dict[str, Any]:
    """The canonical values of the fields a request set, by parameter name."""
    return model.model_dump(by_alias=True, exclude_unset=True)


RECORDING_CSV = Field(default=None, description="CSV text of a recording (columns t,x,y,z) "
                      "to use for this request instead of params.recording")


@functools.cache
def run_model(cls: type[Lesson]) -> type[BaseModel]:
    extra: dict[str, Any] = {}
    if any(p.kind == "recording" for p in cls.PARAMS):
        extra["recording_csv"] = (str | None, RECORDING_CSV)
    return create_model(f"{model_name(cls.id)}RunRequest", __config__=STRICT,
                        params=(params_model(cls) | None, None), **extra)


@functools.cache
def sweep_adapter(cls: type[Lesson], limits: Limits) -> TypeAdapter:
    """One alternative per parameter (a union told apart by ``vary``), so the schema says
    which values suit which parameter, and each value is validated as that parameter."""
    extra: dict[str, Any] = {}
    if any(p.kind == "recording" for p in cls.PARAMS):
        extra["recording_csv"] = (str | None, RECORDING_CSV)
    branches = []
    for p in cls.PARAMS:
        branches.append(create_model(
            f"{model_name(cls.id)}Sweep_{p.name}", __config__=STRICT,
            vary=(Literal[p.name], ...),
            values=(list[field_type(p)], Field(min_length=1, max_length=limits.sweep_values)),
            params=(params_model(cls) | None, None),
            metrics=(list[Annotated[str, Field(max_length=64)]],
                     Field(default_factory=list, max_length=limits.sweep_metrics,
                           description="metrics to report (default: all)")), **extra))
    union = Annotated[tuple(branches)[0] if len(branches) == 1 else _union(branches),
                      Field(discriminator="vary")]
    return TypeAdapter(union)


def _union(branches: list[type[BaseModel]]) -> Any:
    from typing import Union

    return Union[tuple(branches)]  # noqa: UP007 - built at run time from a list


# -- answers (documentation of what the routes return) ---------------------------------------------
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
    verdicts: list[str] = Field(description="per run, the lesson's verdict from its stated "
                                "tolerance: holds, violated (or no value)")


class RecordingOut(BaseModel):
    id: str = Field(description="the value to pass as params.recording")
    description: str
    duration_s: float
    samples: int
    rate_hz: float
    expires_in_s: float | None = Field(default=None, description="uploads only: seconds "
                                       "unused before the id expires")


class Health(BaseModel):
    status: str
    lessons: list[str]
    active_runs: int
    max_concurrent_runs: int
    limits: dict[str, int]
