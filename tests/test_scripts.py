"""The install scripts: every install comes from the lock, and a start that changed nothing
installs nothing (serve.sh used to reinstall on every start, ~10 s and pages of warnings).

The scripts run in a copy of the project's top level whose virtual environment is a stub: its
``python`` records each call (arguments and the lock it was constrained by) instead of
installing, so the logic is tested in milliseconds without touching the real environment."""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUB = """#!/usr/bin/env bash
echo "$* | PIP_CONSTRAINT=${PIP_CONSTRAINT:-}" >> "$(dirname "$0")/../calls.log"
"""


@pytest.fixture
def project(tmp_path: Path) -> Path:
    for name in ("pyproject.toml", "requirements.lock"):
        shutil.copy(ROOT / name, tmp_path / name)
    shutil.copytree(ROOT / "scripts", tmp_path / "scripts")
    for venv in (".venv", ".venv-latest"):
        python = tmp_path / venv / "bin" / "python"
        python.parent.mkdir(parents=True)
        python.write_text(STUB)
        python.chmod(python.stat().st_mode | stat.S_IEXEC)
    return tmp_path


def _setup(project: Path, *args: str) -> list[str]:
    """Run setup.sh; the pip calls it made."""
    for log in project.glob(".venv*/calls.log"):
        log.unlink()
    r = subprocess.run(["bash", str(project / "scripts" / "setup.sh"), *args], cwd=project,
                       capture_output=True, text=True, timeout=30,
                       env={k: v for k, v in os.environ.items() if k != "PIP_CONSTRAINT"})
    assert r.returncode == 0, r.stderr
    return [line for log in project.glob(".venv*/calls.log") for line in
            log.read_text().splitlines()]


def test_every_install_is_constrained_by_the_lock(project):
    calls = _setup(project, "--test")
    installs = [c for c in calls if " install " in f" {c} "]
    assert any("-e .[test]" in c for c in installs), calls
    lock = str(project / "requirements.lock")
    assert all(c.endswith(f"PIP_CONSTRAINT={lock}") for c in installs), installs


def test_a_second_start_installs_nothing_until_the_lock_changes(project):
    assert _setup(project, "--test")
    assert _setup(project, "--test") == []
    assert _setup(project) == [], "the test install already holds what serving needs"
    with (project / "requirements.lock").open("a") as f:
        f.write("# refreshed\n")
    again = _setup(project)
    assert any(c.startswith("-m pip --quiet --disable-pip-version-check install -e . ")
               for c in again), again  # serving alone: no test tools


def test_latest_installs_newest_versions_beside_the_locked_environment(project):
    calls = _setup(project, "--latest")
    assert calls and all(c.endswith("PIP_CONSTRAINT=") for c in calls), calls
    assert any("--upgrade" in c and "-e .[test]" in c for c in calls), calls
    assert not (project / ".venv" / "calls.log").exists()


def test_an_unknown_option_is_refused(project):
    r = subprocess.run(["bash", str(project / "scripts" / "setup.sh"), "--tset"], cwd=project,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "--tset" in r.stderr


def test_the_lock_pins_every_dependency_exactly():
    """Every line of the lock is name==version, and every dependency pyproject names is in it
    (a dependency added without refreshing the lock would install unpinned)."""
    lines = [x for x in (ROOT / "requirements.lock").read_text().splitlines()
             if x and not x.startswith("#")]
    pinned = {x.split("==")[0].lower().replace("_", "-") for x in lines}
    assert all("==" in x for x in lines), [x for x in lines if "==" not in x]
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    named = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        named += extra
    names = {re.split(r"[<>=!~\[ ;]", n, maxsplit=1)[0].lower().replace("_", "-")
             for n in named}
    assert names <= pinned, names - pinned
    assert {"pip", "setuptools"} <= pinned
