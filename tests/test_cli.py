"""The command line: runs, listings, sweeps and bad input, in real subprocesses."""

from __future__ import annotations

import csv
import io
import json
import re
import subprocess
import sys

import pytest

from app.cli import main


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True,
                          timeout=120)


def _table(text: str) -> list[dict[str, str]]:
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(io.StringIO("\n".join(lines))))


def test_run_phase_plane_csv():
    r = cli("run", "phase-plane", "--set", "gamma=10", "--set", "duration=0.5")
    assert r.returncode == 0, r.stderr
    assert "# gamma = 10" in r.stdout
    rows = _table(r.stdout)
    assert len(rows) == 500
    for col in ("t", "p", "v", "u_des", "u", "h1", "h2", "h3", "h4", "status"):
        assert col in rows[0]
    assert rows[0]["status"] in ("shortcut", "solved", "infeasible")


def test_run_disk_columns_and_json(tmp_path):
    out = tmp_path / "run.json"
    assert main(["run", "disk-2d", "--set", "obstacle=1,1.2", "--set", "duration=1",
                 "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["meta"]["obstacle"] == [1.0, 1.2]
    for col in ("t", "x", "y", "u_des_x", "u_des_y", "u_x", "u_y", "h", "status"):
        assert col in doc["columns"]
    assert len(doc["rows"]) == 1000 and doc["meta"]["metrics"]["h_min"] > 0


@pytest.mark.parametrize("assign,needle", [
    ("gamma=nan", "gamma"), ("gamma=1e9", "[0.01, 200]"), ("nosuch=1", "unknown parameter"),
    ("obstacle=1", "needs 2 numbers"), ("alpha=square", "one of linear"), ("k=abc", "k:"),
])
def test_bad_parameters_exit_2_with_message(assign, needle, capsys):
    assert main(["run", "disk-2d", "--set", assign]) == 2
    assert needle in capsys.readouterr().err


def test_unknown_lesson_exit_2(capsys):
    assert main(["run", "no-such-lesson"]) == 2
    assert "known: phase-plane" in capsys.readouterr().err


def test_lessons_json_lists_every_parameter(capsys):
    assert main(["lessons", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ids = {d["id"]: d for d in doc}
    assert {"phase-plane", "disk-2d"} <= set(ids)
    gamma = next(p for p in ids["disk-2d"]["parameters"] if p["name"] == "gamma")
    assert gamma["min"] == 0.01 and gamma["max"] == 200.0 and gamma["unit"] == "1/s"


def test_sweep_matches_individual_runs(capsys, tmp_path):
    out = tmp_path / "sweep.json"
    assert main(["sweep", "disk-2d", "--vary", "gamma=0.5,5", "--set", "duration=3",
                 "--metric", "dist_min", "--out", str(out)]) == 0
    table = json.loads(out.read_text())["rows"]
    for value, dist in table:
        r = cli("run", "disk-2d", "--set", f"gamma={value}", "--set", "duration=3")
        single = min(float(row["dist"]) for row in _table(r.stdout))
        assert dist == pytest.approx(single, rel=1e-6)
    assert table[0][1] > table[1][1]


def test_python_m_app_help():
    r = cli("--help")
    assert r.returncode == 0 and "serve" in r.stdout


def test_a_users_own_recording_file_is_read_on_the_command_line(tmp_path, capsys):
    """The command line reads the user's file on the user's behalf; the lesson gets it by
    reference, as from every other face. A bad file names its own line."""
    good = tmp_path / "walk.csv"
    good.write_text("t,x,y,z\n" + "\n".join(f"{i / 100:.2f},2,0,0.4" for i in range(300)))
    assert main(["run", "human-replay", "--set", f"recording={good}", "--out",
                 str(tmp_path / "run.csv")]) == 0
    err = capsys.readouterr().err
    assert "(748 rows)" in err  # the whole 2.99 s recording at 4 ms steps
    header = (tmp_path / "run.csv").read_text().splitlines()[:30]
    assert any(line.startswith("# recording = upload-") for line in header)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z\n0,1,2,3\n0,1,2,3\n")
    assert main(["run", "human-replay", "--set", f"recording={bad}"]) == 2
    assert f"{bad}, line 3: t = 0 s is not after" in capsys.readouterr().err
    assert main(["run", "human-replay", "--set", f"recording={tmp_path / 'none.csv'}"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_serve_takes_allowed_origins_and_refuses_bad_ones(capsys):
    assert main(["serve", "--allowed-origin", "ftp://x", "--port", "0"]) == 2
    assert "an origin is http(s)://host[:port]" in capsys.readouterr().err


def test_serve_refuses_a_busy_port_instead_of_serving_another(capsys):
    """viser used to move on to the next free port while the command had printed the one
    asked for (and allowed only its origin): now it refuses, naming the port, and stops the
    API it had started."""
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port), "--api-port", "0"]) == 2
    out = capsys.readouterr()
    assert f"port {port} on 127.0.0.1 is in use" in out.err and "--port" in out.err
    assert "CBF Lab running at" not in out.out
    api = re.search(r"API: http://127.0.0.1:(\d+)/docs", out.out)
    with socket.socket() as again:  # the API's port was released
        again.bind(("127.0.0.1", int(api.group(1))))
