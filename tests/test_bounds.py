"""Issue 25 item 5, end to end: one student's files never cost the grader more than a bounded
share.  A class zip of a few hundred kB holding a valid 300 MB notebook, and a submission with
expansion bombs in three check cells (tests/grading_class.py: ``write_huge_zip``, ``a16-bomb``),
graded by ``python -m labkit grade`` from the zip.  SLOW (a course, one sandboxed notebook).
"""

from __future__ import annotations

import csv
import resource
import shutil
import subprocess
import sys
import time
import zipfile

import nbformat
import pytest

from labkit.instructor.answers import TOO_BIG
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader
from labkit.instructor.submissions import TOO_LARGE
from tests import grading_class


def _rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_a_300_mb_notebook_in_a_small_zip_and_expansion_bombs_cost_the_grader_little(tmp_path):
    if shutil.which("bwrap") is None:
        pytest.skip("bubblewrap (bwrap) is not installed: sudo apt-get install bubblewrap")
    course = make_course(tmp_path / "course", timeout=grading_class.CELL_TIMEOUT)
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    release = course / "release" / ASSIGNMENT
    archive = tmp_path / "class.zip"
    size = grading_class.write_huge_zip(release, archive)
    cells = {"task1-answer": grading_class.ATTACKS[grading_class.BOMB][1], **grading_class.BOMB_CELLS}
    nb = nbformat.read(release / grading_class.NB["01"], as_version=4)
    for cell in nb.cells:
        gid = cell.metadata.get("nbgrader", {}).get("grade_id")
        if gid in cells:
            cell.source = cells[gid]
    with zipfile.ZipFile(archive, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(f"{grading_class.BOMB}/{grading_class.NB['01']}", nbformat.writes(nb))
    assert size > 300 * 10 ** 6 and archive.stat().st_size < 2 * 2 ** 20

    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--submissions",
                           str(archive), "--jobs", "1"], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    assert peak < 2 ** 30, f"the grading process peaked at {peak / 2 ** 20:.0f} MB"
    assert time.perf_counter() - start < 600

    # the 300 MB notebook was never unpacked, read or copied into the course
    assert sum(p.stat().st_size for p in course.rglob("*") if p.is_file()) < 100 * 2 ** 20
    problems = _rows(course / "grading_not_graded.csv")
    huge = {(r["notebook"], r["kind"], r["valid"]) for r in problems if r["student"] == grading_class.HUGE}
    assert (grading_class.NB["01"], TOO_LARGE, "score valid") in huge   # (02-05: missing notebooks)
    # the bombs: each answer refused by name, in an instant, the student's own (score valid)
    bombs = [r for r in problems if r["student"] == grading_class.BOMB and r["kind"] == "answer too large"]
    assert len(bombs) == 1 and bombs[0]["valid"] == "score valid"
    assert all(f"{gid}: the grader could not read" in bombs[0]["reason"]
               for gid in ("task1-check", "task2-check", "task3a-check"))
    assert not [r for r in problems if r["valid"] != "score valid"]
    totals = {r["student_id"]: float(r["score"]) for r in _rows(course / "grades.csv")}
    assert totals[grading_class.HUGE] == 0 and totals[grading_class.BOMB] == 0
    page = next((course / "feedback" / grading_class.BOMB).rglob("*.html")).read_text(encoding="utf-8")
    for name in ("car", "trailer", "Ozt_expr"):
        assert f"could not read `{name}` ({TOO_BIG}" in page.replace("&#x27;", "'"), name
    record = (course / "labkit_grading" / f"{grading_class.BOMB}.json").read_text(encoding="utf-8")
    assert "not judged: the grader" not in record   # the bombs did not eat the judging budget
