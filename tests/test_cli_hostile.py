"""The command line with careless input: each refusal says what is wrong, in one line, with
exit status 2 (no traceback), and names no piece of a file that is not a recording."""

from __future__ import annotations

import pytest

from app.cli import main
from lessons.recording import RecordingError, load_recording
from tests.test_api_hostile import subnormal_csv


@pytest.mark.parametrize("path", ["/dev/zero", "/dev/null", "/dev/stdin"])
def test_devices_and_pipes_are_named_as_such(path):
    """They were reported as "does not exist" (/dev/zero would otherwise be read forever)."""
    with pytest.raises(RecordingError, match="is not a regular file"):
        load_recording(path)


def test_a_file_that_is_not_a_recording_is_not_quoted(tmp_path, capsys):
    secret = tmp_path / "notes.txt"
    secret.write_text("hunter2-the-password,and more\n")
    rc = main(["run", "human-replay", "--set", f"recording={secret}", "--set", "duration=0.1"])
    err = capsys.readouterr().err
    assert rc == 2 and "not a recording" in err and "hunter2" not in err


def test_subnormal_time_steps_are_a_clear_error_not_a_traceback(tmp_path, capsys):
    rec = tmp_path / "tiny.csv"
    rec.write_text(subnormal_csv())
    rc = main(["run", "human-replay", "--set", f"recording={rec}", "--set", "duration=0.1"])
    err = capsys.readouterr().err
    assert rc == 2 and "at least 1e-06 s apart" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, says", [
    (["serve", "--port", "70000"], "ports are 0 to 65535"),
    (["serve", "--api-port", "-1"], "ports are 0 to 65535"),
    (["serve", "--port", "http"], "not a port number"),
    (["sweep", "phase-plane", "--vary", "gamma=1,2", "--workers", "100000"], "give 1 to 64"),
    (["sweep", "phase-plane", "--vary", "gamma=1,2", "--workers", "0"], "give 1 to 64"),
])
def test_numbers_out_of_range_are_usage_errors(argv, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and says in capsys.readouterr().err
