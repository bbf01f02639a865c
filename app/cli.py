"""The ``cbf-lab`` command: serve the UI and API, list lessons, run or sweep a lesson headless,
regenerate the article's figures."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from lessons import REGISTRY, recordings
from lessons.core.params import ParamError, ParamSet
from lessons.recording import RecordingError, load_recording
from lessons.version import VERSION

from . import claims_cli, jobs
from .cli_args import worker_count
from .runs import run_csv, run_json_file, run_lesson, show_value, sweep_csv, sweep_table
from .serve_cli import add_serve_parser, serve
from .web.class_password import PasswordError
from .web.origins import OriginError

EXIT_BAD_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="cbf-lab", description="CBF Lab: control barrier "
                                 "functions as safety filters, interactive and headless.")
    ap.add_argument("--version", action="version", version=f"cbf-lab {VERSION}")
    sub = ap.add_subparsers(dest="command")
    add_serve_parser(sub)
    s = sub.add_parser("lessons", help="list lessons and their parameters")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s = sub.add_parser("run", help="run a lesson headless; CSV to stdout by default")
    s.add_argument("lesson", help="lesson id, see `cbf-lab lessons`")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="parameter value; vectors as 1,2; booleans true/false")
    s.add_argument("--out", type=Path, help="write FILE.csv or FILE.json instead of stdout")
    s = sub.add_parser("sweep", help="one headless run per value; prints a metric table")
    s.add_argument("lesson")
    s.add_argument("--vary", required=True, metavar="NAME=V1,V2,...",
                   help="the parameter to vary and its values")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    s.add_argument("--metric", action="append", default=[],
                   help="metric column(s) to print (default: all)")
    s.add_argument("--out", type=Path, help="also write the table as CSV or JSON")
    s.add_argument("--workers", type=worker_count, default=None, help="parallel processes")
    s = sub.add_parser("export", help="write one run as a self-contained HTML replay that "
                       "opens offline in a browser")
    s.add_argument("lesson")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    s.add_argument("--out", type=Path, required=True, help="the HTML file to write")
    s.add_argument("--fps", type=float, default=20.0, help="replay frames per simulated second")
    claims_cli.add_parser(sub)
    s = sub.add_parser("figures", help="regenerate the article's simulated figures (PNG + SVG)")
    s.add_argument("--out", type=Path, default=Path("figures"),
                   help="output directory (default figures/)")
    s.add_argument("--only", type=_names, default=(), metavar="NAME[,NAME...]",
                   help="only these figures, by file name (fig03_phase_plane) or lesson id")
    return ap


def _names(text: str) -> tuple[str, ...]:
    return tuple(n.strip() for n in text.split(",") if n.strip())


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    command = args.command or "serve"
    try:
        if command == "serve":
            return serve(args if args.command else _parser().parse_args(["serve"]))
        if command == "lessons":
            return _lessons(args.json)
        if command == "run":
            return _run(args)
        if command == "sweep":
            return _sweep(args)
        if command == "figures":
            return _figures(args.out, args.only)
        if command == "export":
            return _export(args)
        if command == "claims":
            return claims_cli.main(args)
    except ParamError as err:
        print(f"cbf-lab: bad parameter {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyError as err:
        print(f"cbf-lab: {err.args[0]}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, OriginError, PasswordError) as err:
        print(f"cbf-lab: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 1


def _figures(out: Path, only: Sequence[str] = ()) -> int:
    from .figures import generate  # matplotlib is only imported when figures are wanted

    report = generate(out, progress=_progress_line(sys.stderr), only=only)
    for path in report.written:
        print(path)
    for fig, why in report.skipped:
        print(f"skipped {fig}: {why}", file=sys.stderr)
    print(f"wrote {len(report.written)} files to {out} in {report.seconds:.1f} s",
          file=sys.stderr)
    return 0


def _progress_line(stream: Any) -> Callable[[int, int, str], None]:
    """Progress for a long command: one line rewritten in place on a terminal, plain lines
    (one per item) in a log or a pipe."""
    tty = stream.isatty()

    def show(n: int, total: int, label: str) -> None:
        text = f"figure {n} of {total}: {label}"
        stream.write(f"\r\033[K{text}" + ("\n" if n == total else "") if tty else text + "\n")
        stream.flush()
    return show


def _export(args: argparse.Namespace) -> int:
    from .export import replay_html  # viser is only imported when a replay is wanted

    _out_format(args.out, ("html",))
    values = _values(args.lesson, args.set)
    if not 1.0 <= args.fps <= 60.0:
        raise ParamError("--fps", f"{args.fps:g} is out of range; allowed: 1 to 60")
    page = replay_html(REGISTRY[args.lesson], values, fps=args.fps)
    args.out.write_text(page, encoding="utf-8")
    print(f"wrote {args.out} ({len(page) / 2**20:.1f} MiB); open it in a browser, no server "
          "needed", file=sys.stderr)
    return 0


def _lessons(as_json: bool) -> int:
    if as_json:
        doc = [{"id": c.id, "title": c.title, "summary": c.summary,
                "parameters": [p.schema() for p in c.PARAMS]} for c in REGISTRY.values()]
        print(json.dumps(doc, indent=2))
        return 0
    for cls in REGISTRY.values():
        print(f"{cls.id}: {cls.title}\n  {cls.summary}")
        for p in cls.PARAMS:
            print(f"    {p.name:<22} default {show_value(p.default):<14} {p.range_text():<34} "
                  f"{p.meaning}")
        print()
    return 0


def _values(lesson_id: str, assignments: list[str]) -> dict[str, Any]:
    cls = REGISTRY.get(lesson_id)
    if cls is None:
        raise KeyError(f"unknown lesson {lesson_id!r}; known: {', '.join(REGISTRY)}")
    params = ParamSet(cls.PARAMS)
    return params.parse_assignments([_user_file(params, a) for a in assignments])


def _user_file(params: ParamSet, assignment: str) -> str:
    """``recording=my.csv``: on the command line the user may name their own file, which is
    read and validated here and handed to the lesson by reference, as every face does."""
    name, sep, text = assignment.partition("=")
    param = params.by_name.get(name.strip())
    if sep and param is not None and param.local is not None and text.strip() not in \
            param.choices:  # robot=path/to/arm.urdf: checked, then accepted in this process
        try:
            return f"{name}={param.local.register(text.strip())}"
        except ValueError as err:
            raise ParamError(param.name, str(err)) from None
    if not sep or param is None or param.kind != "recording":
        return assignment
    try:
        return f"{name}={param.validate(text.strip())}"
    except ParamError:
        pass
    try:
        recording = load_recording(text.strip())
        ref = recordings.register(Path(text.strip()).expanduser().read_text("utf-8"),
                                  source=recording.source)
    except RecordingError as err:
        raise ParamError(param.name, str(err)) from None
    return f"{name}={ref}"


def _out_format(out: Path | None, allowed: Sequence[str]) -> str | None:
    """The format ``--out`` asks for by its extension; a name without one of ``allowed``
    is refused before anything runs, so a long run is never written in the wrong form."""
    if out is None:
        return None
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in allowed:
        got = f"'{out.suffix}'" if out.suffix else "no extension"
        raise ParamError("--out", f"{out.name} has {got}; the format follows the extension: "
                         + " or ".join(f".{a}" for a in allowed))
    if out.is_dir():
        raise ParamError("--out", f"{out} is a folder; name a file")
    return fmt


def _run(args: argparse.Namespace) -> int:
    fmt = _out_format(args.out, ("csv", "json"))
    lesson = run_lesson(args.lesson, _values(args.lesson, args.set))
    text = run_json_file(lesson) if fmt == "json" else run_csv(lesson)
    if args.out:
        args.out.write_text(text)
        m = lesson.metrics()
        print(f"wrote {args.out} ({len(lesson.history)} rows); " +
              ", ".join(f"{k}={v:.6g}" for k, v in m.items()), file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    cls = REGISTRY.get(args.lesson)
    if cls is None:
        raise KeyError(f"unknown lesson {args.lesson!r}; known: {', '.join(REGISTRY)}")
    name, sep, text = args.vary.partition("=")
    name = name.strip()
    params = ParamSet(cls.PARAMS)
    if not sep or name not in params.by_name:
        raise ParamError(name or args.vary, "--vary needs NAME=V1,V2,... with a known NAME")
    param = params.by_name[name]
    raw = [t for t in text.split(",") if t.strip()] if param.kind != "vector" else \
        [t for t in text.split(";") if t.strip()]
    if not raw:
        raise ParamError(name, "--vary needs at least one value")
    values = [param.parse(t) for t in raw]
    fmt = _out_format(args.out, ("csv", "json"))
    base = _values(args.lesson, args.set)
    if args.workers is not None:
        jobs.configure(args.workers)
    # A file the command line named is known to this process only: no worker runs it.
    local = any(p.local is not None and base.get(p.name) in p.local for p in cls.PARAMS)
    metrics, rows, verdicts = sweep_table(args.lesson, base, name, values, args.metric,
                                          label="--metric",
                                          parallel=args.workers != 1 and not local)
    print("  ".join(f"{c:>16}" for c in [name, *metrics, "verdict"]))
    for r, verdict in zip(rows, verdicts, strict=True):
        print("  ".join([f"{show_value(r[0]):>16}", *(f"{x:>16.6g}" for x in r[1:]),
                         f"{verdict:>16}"]))
    if args.out:
        if fmt == "json":
            shown = [[show_value(r[0]), *r[1:]] for r in rows]
            args.out.write_text(json.dumps({"vary": name, "metrics": metrics, "rows": shown,
                                            "verdicts": verdicts}))
        else:
            args.out.write_text(sweep_csv(name, metrics, rows, verdicts))
    return 0
