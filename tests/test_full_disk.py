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
