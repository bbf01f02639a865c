"""Recordings: the shipped box-carry track, its generator, and one clear error per defect."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lessons import recording as rec
from lessons import recordings
from lessons.core.params import UPLOAD_REF
from lessons.perception import ObstacleEstimator
from lessons.recording import RecordingError, load_recording, parse_recording

SHIPPED = recordings.shipped_path("box_carry.csv")
GENERATOR = SHIPPED.parent / "make_box_carry.py"


def csv_text(n: int = 300, rate: float = 100.0, header: str = "t,x,y,z",
             skip: tuple[int, ...] = (), comments: bool = True) -> str:
    """A valid recording: a slow circle, ``n`` samples at ``rate``, rows ``skip`` left out."""
    lines = ["# test recording", header] if comments else [header]
    for i in range(n):
        if i in skip:
            continue
        t = i / rate
        lines.append(f"{t:.3f},{0.5 + 0.1 * np.cos(t):.4f},{0.1 * np.sin(t):.4f},0.4000")
    return "\n".join(lines) + "\n"


def replace_line(text: str, line_no: int, new: str) -> str:
    lines = text.splitlines()
    lines[line_no - 1] = new
    return "\n".join(lines) + "\n"


def distance_to_working_line(p: np.ndarray) -> np.ndarray:
    """Distance of each point to the robot's path x = 0.5, z = 0.4, y in [-0.3, 0.3]."""
    y = np.clip(p[:, 1], -0.3, 0.3)
    return np.sqrt((p[:, 0] - 0.5) ** 2 + (p[:, 1] - y) ** 2 + (p[:, 2] - 0.4) ** 2)


# ---- the shipped recording -------------------------------------------------------------------

@pytest.fixture(scope="module")
def shipped() -> rec.Recording:
    return recordings.resolve("")


def test_shipped_recording_is_30_s_at_100_hz(shipped: rec.Recording) -> None:
    assert shipped.duration == pytest.approx(30.0, abs=0.05)
    assert shipped.rate_hz == pytest.approx(100.0, rel=1e-6)
    assert shipped.p.shape == (len(shipped), 3)
    assert shipped.t[0] == 0.0
    assert shipped.source == "box_carry.csv"


def test_shipped_recording_has_a_few_short_dropouts(shipped: rec.Recording) -> None:
    steps = np.round(np.diff(shipped.t) * 100).astype(int)
    gaps = steps[steps > 1] - 1
    assert 3 <= gaps.size <= 20, gaps
    assert 0 < gaps.sum() <= 0.05 * 3001
    assert gaps.max() * 0.01 < rec.MAX_GAP_S


def test_shipped_recording_speeds_are_human(shipped: rec.Recording) -> None:
    est = ObstacleEstimator()
    speeds, accels = [], []
    for t, p in zip(shipped.t, shipped.p, strict=True):
        est.push(t, p)
        if est.ready:
            _, v, a = est.estimate()
            speeds.append(np.linalg.norm(v))
            accels.append(np.linalg.norm(a))
    print(f"\nbox carry: max speed {max(speeds):.2f} m/s, "
          f"99th-percentile acceleration {np.percentile(accels, 99):.2f} m/s²")
    assert 0.8 < max(speeds) <= 1.5  # someone actually walks, nobody runs
    assert np.percentile(accels, 99) < 5.0


def test_shipped_recording_tells_the_story(shipped: rec.Recording) -> None:
    d = distance_to_working_line(shipped.p)
    print(f"\nclosest approach to the working line: {d.min() * 1000:.1f} mm "
          f"at t = {shipped.t[np.argmin(d)]:.2f} s")
    assert d[0] > 1.8 and d[-1] > 1.8  # walks up from ~2 m and leaves again
    assert d.min() < 0.03  # the box really gets into the robot's path
    assert np.all(np.abs(shipped.p) < 3.0)
    assert np.all(shipped.p[:, 2] > 0.2)  # carried, never dragged along the floor


def test_marker_noise_is_about_one_millimetre(shipped: rec.Recording) -> None:
    # During the first pause the true motion is only slow sway; a straight-line fit over
    # 0.2 s windows leaves mostly the marker noise in the residuals.
    residuals = []
    for start in range(0, 140, 20):
        t, p = shipped.t[start:start + 20], shipped.p[start:start + 20]
        fit = np.polynomial.polynomial.polyfit(t, p, 1)
        residuals.append(p - np.polynomial.polynomial.polyval(t, fit).T)
    sigma = np.std(np.concatenate(residuals))
    assert 0.0007 < sigma < 0.0013


def test_generator_rewrites_the_csv_byte_identically(tmp_path: Path) -> None:
    out = tmp_path / "again.csv"
    subprocess.run([sys.executable, str(GENERATOR), "--out", str(out)], check=True)
    assert out.read_bytes() == SHIPPED.read_bytes()


def test_shipped_recording_by_name_equals_the_file(shipped: rec.Recording) -> None:
    again = load_recording(SHIPPED)
    np.testing.assert_array_equal(again.p, shipped.p)
    assert recordings.resolve("box_carry.csv") is shipped  # parsed once per process
    assert not shipped.p.flags.writeable


# ---- references: what a lesson parameter may name --------------------------------------------

def test_registered_text_gets_a_content_id_that_resolves() -> None:
    text = csv_text()
    ref = recordings.register(text, source="mine.csv")
    assert UPLOAD_REF.fullmatch(ref)
    assert recordings.register(text, source="again.csv") == ref  # same content, same id
    np.testing.assert_array_equal(recordings.resolve(ref).p, parse_recording(text).p)


def test_register_refuses_bad_content_quoting_only_the_users_file() -> None:
    with pytest.raises(RecordingError, match=r"^mine\.csv, line 2: header lacks"):
        recordings.register("# c\nt,x,y\n0,1,2\n", source="mine.csv")


@pytest.mark.parametrize("ref", ["/etc/passwd", "../box_carry.csv", "~", "~root", ".env",
                                 "upload-" + "0" * 31, "x" * 5000, "box_carry"])
def test_anything_but_a_reference_is_refused_without_reading_it(ref: str) -> None:
    with pytest.raises(RecordingError) as err:
        recordings.resolve(ref)
    assert len(str(err.value)) < 120


def test_an_unknown_or_expired_upload_is_named_as_such(monkeypatch) -> None:
    ref = recordings.register(csv_text(n=400))
    (recordings.cache_root() / "recordings" / f"{ref}.csv").unlink()
    recordings._load_upload.cache_clear()
    with pytest.raises(RecordingError, match="unknown or expired upload"):
        recordings.resolve(ref)


def test_old_uploads_expire() -> None:
    ref = recordings.register(csv_text(n=500))
    path = recordings.cache_root() / "recordings" / f"{ref}.csv"
    old = path.stat().st_mtime - recordings.UPLOAD_TTL_S - 10
    import os
    os.utime(path, (old, old))
    recordings.register(csv_text(n=600))
    assert not path.exists()


# ---- what a valid file may look like --------------------------------------------------------

def test_extra_columns_comments_blank_lines_crlf_and_bom_are_fine() -> None:
    text = csv_text(header="frame,Z, t ,x,y,label").replace("\n", "\r\n")
    rows = text.splitlines()
    body = [rows[0], rows[1], ""] + [
        f"{i},{r.split(',')[3]},{r.split(',')[0]},{r.split(',')[1]},{r.split(',')[2]},box"
        for i, r in enumerate(rows[2:])
    ]
    recd = parse_recording("\ufeff" + "\r\n".join(body) + "\r\n")
    plain = parse_recording(csv_text())
    np.testing.assert_array_equal(recd.t, plain.t)
    np.testing.assert_array_equal(recd.p, plain.p)


def test_dropouts_as_missing_rows_are_accepted() -> None:
    recd = parse_recording(csv_text(skip=(50, 51, 52, 200)))
    assert len(recd) == 296
    assert recd.rate_hz == pytest.approx(100.0)


# ---- one clear error per defect -------------------------------------------------------------

BAD_CASES = {
    "empty": ("", r"file is empty"),
    "blank": ("\n  \n", r"file is empty"),
    "comments only": ("# nothing\n# here\n", r"only comments, no header"),
    "missing column": (csv_text(header="t,x,y,w"), r"line 2: header lacks required .*\bz\b"),
    "no header": (csv_text(comments=False).split("\n", 1)[1], r"line 1: header lacks"),
    "doubled column": (csv_text(header="t,x,y,z,x"), r"line 2: header names column\(s\) x twice"),
    "no rows": ("t,x,y,z\n# only a comment\n", r"no data rows after the header"),
    "short row": (replace_line(csv_text(), 10, "0.07,0.5,0.1"), r"line 10: 3 field\(s\)"),
    "not a number": (replace_line(csv_text(), 7, "0.04,0.5,abc,0.4"),
                     r"line 7, column y: 'abc' is not a number"),
    "empty cell": (replace_line(csv_text(), 8, "0.05,,0.1,0.4"),
                   r"line 8, column x: empty value; write a dropout as a missing row"),
    "nan": (replace_line(csv_text(), 9, "0.06,0.5,0.1,nan"),
            r"line 9, column z: non-finite value 'nan'"),
    "inf time": (replace_line(csv_text(), 9, "inf,0.5,0.1,0.4"),
                 r"line 9, column t: non-finite value 'inf'"),
    "millimetres": (replace_line(csv_text(), 12, "0.09,500.0,0.1,0.4"),
                    r"line 12, column x: \|x\| = 500 m exceeds 20 m .*millimetres"),
    "time backwards": (replace_line(csv_text(), 20, "0.10,0.5,0.1,0.4"),
                       r"line 20: t = 0.1 s is not after t = 0.16 s on line 19"),
    "time repeated": (replace_line(csv_text(), 20, "0.16,0.5,0.1,0.4"),
                      r"line 20: t = 0.16 s is not after t = 0.16 s on line 19.*strictly"),
    "too few samples": (csv_text(n=15, rate=5.0), r"too short \(15 samples over 2.8 s\)"),
    "too brief": (csv_text(n=150), r"too short \(150 samples over 1.49 s\)"),
    "long gap": (csv_text(skip=tuple(range(100, 160))),
                 r"lines 102-103: gap of 0.61 s .* longest allowed dropout is 0.5 s"),
    "many dropouts": (csv_text(skip=tuple(i for i in range(300) if i % 7 in (1, 3))),
                      r"too many dropouts, 2\d% of the \d+ samples expected"),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_each_defect_has_its_own_message(case: str) -> None:
    text, pattern = BAD_CASES[case]
    with pytest.raises(RecordingError, match=pattern) as err:
        parse_recording(text, source="bad.csv")
    assert str(err.value).startswith("bad.csv")
    others = [p for c, (_, p) in BAD_CASES.items() if c != case and p != pattern]
    assert not any(re.search(p, str(err.value)) for p in others)  # messages are distinct


def test_too_many_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rec, "MAX_ROWS", 250)
    with pytest.raises(RecordingError, match=r"too many rows \(300; the limit is 250\).*line 253"):
        parse_recording(csv_text())


def test_too_large_text(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rec, "MAX_BYTES", 1000)
    with pytest.raises(RecordingError, match=r"too large"):
        parse_recording(csv_text())


def test_too_large_file_is_refused_before_reading(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    big = tmp_path / "huge.csv"
    with big.open("wb") as fh:
        fh.truncate(rec.MAX_BYTES + 1)  # sparse: costs no disk and no time
    monkeypatch.setattr(Path, "read_text", lambda *a, **k: pytest.fail("file was read"))
    pattern = r"huge.csv: too large \(50.0 MiB\); the limit is 50 MiB"
    with pytest.raises(RecordingError, match=pattern):
        load_recording(big)


def test_missing_file_directory_and_binary(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match=r"nope.csv: does not exist"):
        load_recording(tmp_path / "nope.csv")
    with pytest.raises(RecordingError, match=r"is a directory"):
        load_recording(tmp_path)
    binary = tmp_path / "photo.csv"
    binary.write_bytes(b"t,x,y,z\n\xff\xd8\xff\xe0")
    with pytest.raises(RecordingError, match=r"photo.csv: not a UTF-8 text file.*offset 8"):
        load_recording(binary)


def test_messages_quote_a_huge_header_or_cell_briefly():
    """A file is the user's own, but a 3 MB header line must not come back as a 3 MB message."""
    with pytest.raises(RecordingError) as err:
        parse_recording("a" * 3_000_000 + "\n", source="big.csv")
    assert len(str(err.value)) < 400 and "big.csv, line 1" in str(err.value)
    with pytest.raises(RecordingError) as err:
        parse_recording("t,x,y,z\n0," + "9" * 10 + "x" * 100_000 + ",0,0\n", source="cell.csv")
    assert len(str(err.value)) < 300 and "not a number" in str(err.value)
