"""An uploaded recording is shown by its file name (sanitized), never by its storage id, and
choosing that name in the dropdown means the upload again."""

from __future__ import annotations

from app.ui import files
from lessons import recordings
from tests.test_ui import _browser_edit, make_session, run_frames  # noqa: F401 - fixture

RECORDING = recordings.shipped_path("box_carry.csv")


def test_a_shown_name_is_the_last_component_without_control_characters_and_short():
    assert files.display_name("C:\\Users\\ana\\walk 1.csv") == "walk 1.csv"
    assert files.display_name("../../etc/passwd") == "passwd"
    assert files.display_name("a\nb\tc\x00d\x1b[31m.csv") == "a b cd[31m.csv"
    assert files.display_name("evil\u202etxt.csv") == "eviltxt.csv"  # no bidi override
    long = files.display_name("x" * 300 + ".csv")
    assert len(long) == files.MAX_SHOWN and long.endswith("…")
    assert files.display_name("/") == files.display_name("\x00\x01") == files.UPLOADED


def test_an_upload_is_listed_by_its_name_and_choosing_it_uses_it_again(make_session):  # noqa: F811
    s = make_session("human-replay")
    s.panels.compare.value = False
    run_frames(s, 2)
    assert s.upload("recording", "/home/ana/Desktop/a\nwalk.csv", RECORDING.read_bytes())
    ref = s.lesson.p["recording"]
    assert ref.startswith("upload-")
    dropdown = s.panels.controls["recording"].handle
    assert dropdown.value == "a walk.csv"
    assert dropdown.options[-1] == "a walk.csv" and "box_carry.csv" in dropdown.options
    assert all(ref not in text for text in (*dropdown.options, dropdown.value))
    assert "a walk.csv loaded" in s.notifier.notifications[-1][0]
    _browser_edit(dropdown, "box_carry.csv")  # back to the shipped one, as the page does
    assert s.lesson.p["recording"] == "box_carry.csv"
    _browser_edit(dropdown, "a walk.csv")  # and the upload again, by its name
    assert s.lesson.p["recording"] == ref
    s.close()


def test_an_upload_named_like_a_shipped_recording_is_told_apart(make_session):  # noqa: F811
    s = make_session("human-replay")
    s.panels.compare.value = False
    text = RECORDING.read_text() + "\n"  # other content: another upload
    assert s.upload("recording", "box_carry.csv", text.encode())
    dropdown = s.panels.controls["recording"].handle
    assert dropdown.value == "box_carry.csv (uploaded)"
    assert dropdown.options.count("box_carry.csv") == 1
    s.close()
