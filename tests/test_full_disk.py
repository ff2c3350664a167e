"""``python -m labkit grade`` onto a disk that fills up: no silent loss (issue 25, item 8).

A real tmpfs of a few MB holds the course; a filler file takes all but a little of its space,
so nbgrader's autograde or ``generate_feedback`` fails for the student being graded.  The
command must exit non-zero, say that the disk is full, leave that student "to be graded", and
after the filler is removed a plain run (no ``--regrade``) must finish that student.  Mounting
needs root; elsewhere the test is skipped with that reason.  Runs without the sandbox (the
notebook is the untouched release, trusted) to stay quick: about 40 s.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

LEFT_FREE = 96 * 1024   # fits the checks and the state, not a student's feedback (about 150 kB)


def _grade(course: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--no-sandbox",
                           "--jobs", "1"], capture_output=True, text=True, timeout=600)


def _fill(disk: Path, leave: int) -> Path:
    filler = disk / "filler.bin"
    st = os.statvfs(disk)
    size = st.f_bavail * st.f_frsize - leave
    with open(filler, "wb") as fh:
        block = b"\0" * 2 ** 20
        while size > 0:
            size -= fh.write(block[:min(size, len(block))])
    return filler


@pytest.mark.slow   # three grading runs end to end: 40-80 s
@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs (a small disk to fill) needs root")
def test_a_full_disk_fails_loudly_and_the_next_plain_run_finishes_the_student(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        course = make_course(disk / "course")
        (course / "submitted" / "s0" / ASSIGNMENT).mkdir(parents=True)   # hands in nothing
        first = _grade(course)   # generates the release with room to spare
        assert first.returncode == 0, first.stderr[-3000:]
        release = course / "release" / ASSIGNMENT / "02-linear-check.ipynb"
        (course / "submitted" / "s1" / ASSIGNMENT).mkdir(parents=True)
        shutil.copy(release, course / "submitted" / "s1" / ASSIGNMENT / release.name)
        feedback = course / "feedback" / "s1" / ASSIGNMENT / "02-linear-check.html"

        filler = _fill(disk, LEFT_FREE)
        full = _grade(course)
        assert full.returncode != 0, full.stdout[-2000:] + full.stderr[-2000:]
        said = full.stdout + full.stderr
        assert f"the disk holding {course} is full" in said, said[-3000:]
        assert "s1" in full.stderr, full.stderr[-3000:]
        state = json.loads((course / "labkit_grading.json").read_text(encoding="utf-8"))
        assert "s1" not in state["graded"] and "s0" in state["graded"], state["graded"]
        assert not feedback.is_file()

        filler.unlink()
        again = _grade(course)
        assert again.returncode == 0, again.stderr[-3000:]
        assert again.stdout.startswith("1 submission(s) graded, 1 unchanged"), again.stdout[:300]
        assert feedback.is_file() and "Grader's verdict" in feedback.read_text(encoding="utf-8")
        state = json.loads((course / "labkit_grading.json").read_text(encoding="utf-8"))
        assert state["graded"]["s1"]["failed"] == []
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# -- the same rules without a disk to fill (any user) --------------------------------------------

def test_the_state_file_is_replaced_whole_or_not_at_all(tmp_path, monkeypatch):
    import errno

    from labkit.instructor import grade

    grade._write_state(tmp_path, {"graded": {"ann": {"hash": "a", "failed": []}}})
    before = (tmp_path / grade.STATE_FILE).read_bytes()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(grade.os, "fsync", full)
    with pytest.raises(OSError):
        grade._write_state(tmp_path, {"graded": {}, "imported": {"x" * 100: {}}})
    assert (tmp_path / grade.STATE_FILE).read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [grade.STATE_FILE]   # no temporary file left


def test_a_student_whose_recording_fails_is_not_marked_graded(tmp_path, monkeypatch):
    import errno

    from labkit.instructor import grade
    from labkit.instructor.gradebook import _last_line

    state = {"graded": {}, "imported": {}, "folders": {}}
    assert grade._finish(tmp_path, state, "ann", "h1", None, [], [])
    assert state["graded"]["ann"]["hash"] == "h1"
    log = ("[AutogradeApp | ERROR] There was an error processing assignment\n"
           "OSError: [Errno 28] No space left on device: 'feedback/bo/x.html'\n"
           "nbgrader.converters.base.NbGraderException: Please see the above traceback")
    reason = _last_line({"success": False, "error": log})
    assert "No space left on device" in reason
    errors = grade._recorded(tmp_path, "bo", lambda: ["nbgrader's generate_feedback failed: " + reason])
    assert errors[0].startswith(f"the disk holding {tmp_path} is full")
    assert "bo stays to be graded" in errors[0]
    assert not grade._finish(tmp_path, state, "bo", "h2", None, errors, [])
    assert "bo" not in state["graded"]
    on_disk = json.loads((tmp_path / grade.STATE_FILE).read_text(encoding="utf-8"))
    assert "bo" not in on_disk["graded"] and "ann" in on_disk["graded"]

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(grade, "_write_atomic", full)
    errors = []
    assert not grade._finish(tmp_path, state, "cy", "h3", None, errors, [])
    assert "cy" not in state["graded"] and "is full" in errors[0] and "cy stays to be graded" in errors[0]


def test_the_command_names_a_full_disk_it_meets_outside_grading(tmp_path, monkeypatch, capsys):
    import errno

    from labkit import __main__ as cli
    from labkit.instructor import grade

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "x"))
    monkeypatch.setattr(grade, "grade_course", full)
    assert cli.main(["grade", str(tmp_path)]) == 1
    assert f"the disk holding {tmp_path / 'x'} is full" in capsys.readouterr().err


def test_the_notebook_limit_is_kept_for_later_runs_and_a_damaged_one_is_named(tmp_path):
    from labkit.instructor import InstructorError, grade
    from labkit.instructor.submissions import MAX_NOTEBOOK_BYTES

    state: dict = {"graded": {}}
    assert grade._notebook_limit(tmp_path, state, None) == MAX_NOTEBOOK_BYTES
    assert grade._notebook_limit(tmp_path, state, 1.5) == int(1.5 * 2 ** 20)
    kept = json.loads((tmp_path / grade.STATE_FILE).read_text(encoding="utf-8"))
    assert grade._notebook_limit(tmp_path, kept, None) == int(1.5 * 2 ** 20)
    with pytest.raises(InstructorError, match="--max-notebook-mb"):
        grade._notebook_limit(tmp_path, state, 0)
    with pytest.raises(InstructorError, match="'max_notebook_mb' is 'big'"):
        grade._notebook_limit(tmp_path, {"max_notebook_mb": "big"}, None)
