"""What the command line writes says which code wrote it, in the format its name asks for:
``--version``, the version in every file, and ``--out`` refused before a run when its
extension names no format the command writes."""

from __future__ import annotations

import importlib.metadata
import io
import json
import subprocess
import sys

import pytest

from app.cli import main
from app.runs import run_lesson, write_run_json
from lessons.version import VERSION


def test_version_is_the_installed_one():
    r = subprocess.run([sys.executable, "-m", "app", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"cbf-lab {importlib.metadata.version('cbf-lab')}"


def test_every_file_names_the_version(tmp_path, capsys):
    assert main(["run", "disk-2d", "--set", "duration=0.05", "--out",
                 str(tmp_path / "a.csv")]) == 0
    assert (tmp_path / "a.csv").read_text().startswith(f"# cbf_lab_version = {VERSION}\n")
    assert main(["run", "disk-2d", "--set", "duration=0.05", "--out",
                 str(tmp_path / "a.json")]) == 0
    assert json.loads((tmp_path / "a.json").read_text())["meta"]["cbf_lab_version"] == VERSION
    api = io.StringIO()
    write_run_json(run_lesson("disk-2d", {"duration": 0.05}), api)  # the API's run answer
    assert json.loads(api.getvalue())["cbf_lab_version"] == VERSION


def test_an_exported_replay_names_the_version_and_how_to_remake_it():
    from app.export import replay_html
    from lessons.disk_2d import Disk2D

    page = replay_html(Disk2D, {"duration": 0.2, "gamma": 2.0}, fps=5)
    assert f'content="made by CBF Lab {VERSION}: cbf-lab export disk-2d' in page
    assert "--set gamma=2" in page


@pytest.mark.parametrize("command,name,allowed", [
    (["run", "disk-2d"], "out.txt", ".csv or .json"),
    (["run", "disk-2d"], "out", ".csv or .json"),
    (["sweep", "disk-2d", "--vary", "gamma=1,2"], "table.html", ".csv or .json"),
    (["export", "disk-2d"], "replay.csv", ".html"),
])
def test_an_out_file_of_no_known_format_is_refused_before_running(tmp_path, capsys, command,
                                                                     name, allowed):
    out = tmp_path / name
    assert main([*command, "--set", "duration=0.05", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out: {name} has" in err and allowed in err
    assert not out.exists()


def test_the_format_follows_the_extension_whatever_its_case(tmp_path):
    out = tmp_path / "RUN.JSON"
    assert main(["run", "disk-2d", "--set", "duration=0.05", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["meta"]["lesson"] == "disk-2d"
