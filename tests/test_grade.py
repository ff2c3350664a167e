"""``python -m labkit grade``: a class of submissions to grades, a per-task table and feedback.

The fast tests feed hand-made autograded notebooks to the analysis (timeouts, a dead kernel, a
labkit setup problem, a check's failure message) and exercise the submission import.

The SLOW test (marked ``slow``; about 2 minutes on two cores, most of it nbgrader autograding five
submissions once) makes a course with ``python -m labkit course``, a class in an LMS-style folder
and runs the command three times:

* ``full``: the release with every code answer cell taken from the source notebooks (the written
  answers left as released, so no model answer is in the submission) -> full marks;
* ``partial``: like ``full`` but the last graded task of the last notebook left unanswered;
* ``untouched``: the release as generated -> zero, and graded (an honest zero);
* ``crashing``: like ``full`` but the second notebook ends the kernel's process -> the notebooks
  from the second on are reported as not graded, the first keeps its points;
* ``Missing Student``: like ``full`` without the last notebook -> reported as a missing notebook.

Expected points come from the notebooks' nbgrader metadata, so the test follows the course as
notebooks are added.
"""

from __future__ import annotations

import csv
import hashlib
import html
import re
import statistics
from pathlib import Path

import nbformat
import pytest

from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.grade import HideTestCode, grade_course, import_submissions, summary
from labkit.instructor.grade_report import (
    cell_failures,
    locked_cell_changes,
    notebook_problems,
    tasks_of,
)
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

# s; the slowest honest cell takes a few seconds alone, but over 30 s was seen with the machine's
# two cores at a load of 8; no submission of this class loops, so a generous limit costs nothing
CELL_TIMEOUT = 120
CRASH = "import os\nos._exit(1)  # the kernel's process ends: nbgrader cannot finish the notebook\n"


# -- fast tests of the analysis on hand-made notebooks -------------------------------------------

def _nb(*cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = list(cells)
    return nb


def _code(source, outputs=(), count=1, **nbgrader):
    cell = nbformat.v4.new_code_cell(source)
    cell.outputs = [nbformat.from_dict(o) for o in outputs]
    cell.execution_count = count
    if nbgrader:
        cell.metadata["nbgrader"] = nbgrader
    return cell


def _err(ename, evalue=""):
    return {"output_type": "error", "ename": ename, "evalue": evalue, "traceback": [f"{ename}: {evalue}"]}


GRADE = {"grade": True, "solution": False, "locked": True, "points": 2, "grade_id": "t1-check"}
ANSWER = {"grade": False, "solution": True, "locked": False, "grade_id": "t1-answer"}


def test_a_timeout_is_reported_with_its_cell():
    nb = _nb(_code("x = 1"), _code("while True: pass", [_err("KeyboardInterrupt"), _err("CellTimeoutError")],
                                   **ANSWER), _code("check(x)", [_err("NameError", "name 'y'")], **GRADE))
    found = notebook_problems(nb, "ann", "01-a.ipynb")
    assert [(p.kind, p.notebook) for p in found] == [("timeout", "01-a.ipynb")]
    assert "cell 2 (t1-answer)" in found[0].reason
    assert cell_failures(nb, 2) == ["the answer cell was stopped by the cell time limit"]


def test_a_kernel_that_stopped_and_a_setup_problem_are_reported():
    stopped = _nb(_code("a = 1"), _code("b = 2", count=None), _code("", count=None),
                  _code("c = 3", count=None))
    assert [(p.kind, p.reason) for p in notebook_problems(stopped, "bo", "02-b.ipynb")] == [
        ("stopped early", "cell 2 and the cells after it never ran")]
    setup = _nb(_code("import labkit", [_err("LabSetupError", "labkit setup problem: params.yaml: bad")]))
    found = notebook_problems(setup, "cy", "01-a.ipynb")
    assert [p.kind for p in found] == ["labkit setup problem"] and "params.yaml: bad" in found[0].reason
    clean = _nb(_code("a = 1"), _code("check()", [_err("CheckFailed", "✗ Task 1 (x): wrong sign")], **GRADE))
    assert notebook_problems(clean, "di", "01-a.ipynb") == []  # a failed check is a grade, not a fault


def test_a_kernel_death_marks_its_notebook_and_the_later_ones_not_graded():
    from labkit.instructor.grade_report import _failed_run

    lines = ["[AutogradeApp | INFO] Autograding /c/autograded/ann/car_trailer/02-b.ipynb",
             "nbclient.exceptions.DeadKernelError: Kernel died", "nbgrader's log: /c/logs/ann.log"]
    found = _failed_run("ann", ["01-a.ipynb", "02-b.ipynb", "03-c.ipynb"], lines)
    assert [(p.notebook, p.kind) for p in found] == [("02-b.ipynb", "stopped early"),
                                                     ("03-c.ipynb", "stopped early")]
    assert "kernel died" in found[0].reason and "/c/logs/ann.log" in found[0].reason
    slow = ["[AutogradeApp | INFO] Autograding /c/autograded/ann/car_trailer/03-c.ipynb",
            "[AutogradeApp | ERROR] Timeout waiting for execute reply (30s).",
            "nbclient.exceptions.CellTimeoutError: A cell timed out", "cell: run = simulate(params)"]
    found = _failed_run("ann", ["01-a.ipynb", "02-b.ipynb", "03-c.ipynb"], slow)
    assert [(p.notebook, p.kind) for p in found] == [("03-c.ipynb", "timeout")]
    assert "'run = simulate(params)'" in found[0].reason


def test_failure_messages_come_from_the_check_without_the_task_name():
    text = "✗ Task 1 (car equations): equation 1 is wrong\n  - equation 1: sign of Fyf\n  - equation 2: units"
    nb = _nb(_code("car = 1", **ANSWER), _code("check(car)", [_err("CheckFailed", text)], **GRADE))
    assert cell_failures(nb, 1) == ["equation 1 is wrong", "equation 1: sign of Fyf", "equation 2: units"]
    # an error that is not a check's is explained by the earlier failure of the notebook's own cells
    path = "/tmp/c/autograded/ann/car_trailer"
    nb = _nb(_code("load()", [_err("NotebookOrderError", f"there is no m.json in {path}: run 01")]),
             _code("x = None", **ANSWER), _code("check(M1)", [_err("NameError", "name 'M1'")], **GRADE))
    assert cell_failures(nb, 2) == ["not reached: an earlier cell of the notebook failed "
                                    "(NotebookOrderError: there is no m.json in <submission>: run 01)"]
    nb = _nb(_code("raise RuntimeError('bug')", [_err("RuntimeError", "bug")], **ANSWER),
             _code("check(car)", [_err("NameError", "name 'car'")], **GRADE))
    assert cell_failures(nb, 1) == ["the answer cell raised RuntimeError: bug"]


def test_only_real_changes_of_locked_cells_are_reported():
    released = _nb(_code("x = None", **ANSWER), _code("# Check of Task 1 (2 points)\ncheck(x)", **GRADE))
    same = nbformat.from_dict(released)
    same.cells[0].source = "x = 42"  # the answer cell is the student's to edit
    assert locked_cell_changes(released, same) == []
    edited = nbformat.from_dict(released)
    edited.cells[1].source += "\npass"
    assert locked_cell_changes(released, edited) == [("t1-check", "its code was edited")]
    edited.cells[1].source = released.cells[1].source
    edited.cells[1].metadata["nbgrader"] = {**GRADE, "points": 20}
    assert locked_cell_changes(released, edited) == [("t1-check", "its grading metadata was edited")]
    edited.cells.pop(1)
    assert locked_cell_changes(released, edited)[0][1].startswith("deleted")


def test_feedback_preprocessor_keeps_the_message_and_drops_the_quoted_code():
    out = dict(_err("AssertionError", "✗ Task 1 (x): wrong sign"),
               traceback=["Cell In[5], line 2", "### BEGIN HIDDEN TESTS", "regrade('check_x', x)"])
    nb = _nb(_code("check(x)", [out], **GRADE), _code("1/0", [dict(out)]))
    HideTestCode()(nb, {})  # as nbconvert calls it (a preprocessor that is not enabled does nothing)
    assert nb.cells[0].outputs[0].traceback == ["AssertionError: ✗ Task 1 (x): wrong sign"]
    assert len(nb.cells[1].outputs[0].traceback) == 3  # not a grade cell: the student's own traceback


def test_import_copies_lms_folders_and_never_overwrites_a_file_it_did_not_write(tmp_path):
    names = ["01-a.ipynb", "02-b.ipynb"]
    lms = tmp_path / "lms"
    (lms / "Ann Lee").mkdir(parents=True)
    (lms / "Ann Lee" / "ann_01-a.ipynb").write_text("{1}")
    (lms / "Ann Lee" / "02-b.ipynb").write_text("{2}")
    (lms / "bo" / ASSIGNMENT).mkdir(parents=True)
    (lms / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{3}")
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in lms.rglob("*") if p.is_file()}
    state = {"graded": {}, "imported": {}}
    notes = import_submissions(lms, tmp_path / "course", names, state)
    sub = tmp_path / "course" / "submitted"
    assert (sub / "Ann_Lee" / ASSIGNMENT / "01-a.ipynb").read_text() == "{1}"
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{3}"
    assert notes == {"Ann_Lee": ["ann_01-a.ipynb taken as 01-a.ipynb"],
                     "bo": ["02-b.ipynb not in the submission"]}
    # a resubmission replaces the copy the import made ...
    (lms / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{4}")
    import_submissions(lms, tmp_path / "course", names, state)
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{4}"
    # ... but never a file someone else put there
    (sub / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{by hand}")
    with pytest.raises(InstructorError, match="not copied there by labkit grade"):
        import_submissions(lms, tmp_path / "course", names, state)
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{by hand}"
    before.pop(lms / "bo" / ASSIGNMENT / "01-a.ipynb")
    assert all(p.read_bytes() == b and p.stat().st_mtime_ns == t for p, (b, t) in before.items())


def test_a_folder_that_is_not_a_course_is_refused_by_name(tmp_path):
    with pytest.raises(InstructorError, match=r"not a course folder made by `python -m labkit course`"):
        grade_course(tmp_path, progress=None)
    with pytest.raises(InstructorError, match="does not exist"):
        grade_course(tmp_path / "nope", progress=None)


def test_the_grade_command_reports_a_bad_course_folder_without_a_traceback(tmp_path, capsys):
    from labkit.__main__ import main

    assert main(["grade", str(tmp_path), "--submissions", str(tmp_path / "none")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("labkit grade: ") and "nbgrader_config.py" in err and "Traceback" not in err


# -- the slow end-to-end test with real nbgrader ------------------------------------------------

def _answered(source: Path, release: Path) -> nbformat.NotebookNode:
    """The released notebook with every code answer cell taken from the source notebook."""
    solved = {c.metadata["nbgrader"]["grade_id"]: c.source
              for c in nbformat.read(source, as_version=4).cells
              if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution")}
    nb = nbformat.read(release, as_version=4)
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("solution"):
            cell.source = solved[meta["grade_id"]]
    return nb


def make_class(course: Path, lms: Path) -> dict:
    """Write the five submissions of the module docstring into ``lms``; return what each expects.

    Returns student id -> {grade_id: expected points, or None where it cannot be graded}.
    """
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    names = [p.name for p in sorted(release.glob("*.ipynb"))]
    tasks = tasks_of(release)
    last = tasks[-1]
    assert last.notebook == names[-1], "the last notebook has no graded task; pick another for 'partial'"

    def write(folder: Path, nbs: dict) -> None:
        folder.mkdir(parents=True)
        for name, nb in nbs.items():
            nbformat.write(nb, folder / name)

    full = {n: _answered(source / n, release / n) for n in names}
    write(lms / "full", {f"full_{n}" if i == 0 else n: nb for i, (n, nb) in enumerate(full.items())})
    partial = {n: _answered(source / n, release / n) for n in names}
    answer = _answer_cell(partial[last.notebook], last.grade_id)
    answer.source = _answer_cell(nbformat.read(release / last.notebook, as_version=4), last.grade_id).source
    write(lms / "partial" / ASSIGNMENT, partial)
    write(lms / "untouched", {n: nbformat.read(release / n, as_version=4) for n in names})
    crashing = {n: _answered(source / n, release / n) for n in names}
    first_answer = next(c for c in crashing[names[1]].cells
                        if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution"))
    first_answer.source = CRASH + first_answer.source
    write(lms / "crashing", crashing)
    write(lms / "Missing Student", {n: nb for n, nb in full.items() if n != names[-1]})

    points = {t.grade_id: t.points for t in tasks}
    where = {t.grade_id: t.notebook for t in tasks}
    return {
        "full": dict(points),
        "partial": {g: 0.0 if g == last.grade_id else p for g, p in points.items()},
        "untouched": dict.fromkeys(points, 0.0),
        "crashing": {g: p if where[g] == names[0] else None for g, p in points.items()},
        "Missing_Student": {g: None if where[g] == names[-1] else p for g, p in points.items()},
    }


def _answer_cell(nb, grade_id: str):
    """The answer cell just before the grade cell ``grade_id``."""
    index = next(i for i, c in enumerate(nb.cells)
                 if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id)
    return next(c for c in reversed(nb.cells[:index])
                if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution"))


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _digest(folder: Path) -> dict:
    return {p: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    import subprocess
    import sys

    course = make_course(tmp_path_factory.mktemp("course"), timeout=CELL_TIMEOUT)
    lms = tmp_path_factory.mktemp("lms")
    # the command itself, as an instructor runs it: the release does not exist yet
    proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--submissions", str(lms)],
                          capture_output=True, text=True)
    assert proc.returncode == 1 and "holds no student folders" in proc.stderr, proc.stderr
    expected = make_class(course, lms)  # the release now exists (made by the run above)
    before = _digest(lms)
    first = grade_course(course, lms, progress=sys.stdout)
    outputs = {p.name: p.read_bytes() for p in course.glob("grading_*")}
    autograded = _digest(course / "autograded")
    second = grade_course(course, lms, progress=None)
    return {"course": course, "lms": lms, "expected": expected, "first": first, "second": second,
            "before": before, "outputs": outputs, "autograded": autograded}


@pytest.mark.slow
def test_grades_match_what_each_submission_should_get(graded):
    course, expected = graded["course"], graded["expected"]
    assert sorted(graded["first"].graded) == sorted(expected)
    grades = {r["student_id"]: float(r["score"]) for r in _rows(course / "grades.csv")}
    for student, cells in expected.items():
        if student == "crashing":  # the gradebook holds only what ran before the kernel died
            continue
        assert grades[student] == sum(p or 0 for p in cells.values()), student
    status = {r["student"]: r["status"] for r in _rows(course / "grading_students.csv")}
    assert status["full"] == status["partial"] == status["untouched"] == "graded"
    assert status["crashing"].startswith("NOT GRADED") and "stopped early" in status["crashing"]
    missing = status["Missing_Student"]
    assert missing.startswith("NOT GRADED") and "missing notebook" in missing
    problems = _rows(course / "grading_not_graded.csv")
    names = [p.name for p in source_notebooks()]
    assert {(p["student"], p["notebook"]) for p in problems} == (
        {("crashing", n) for n in names[1:]} | {("Missing_Student", names[-1])})
    assert not graded["first"].report.changed  # nbgrader's checksum warnings were all false alarms


@pytest.mark.slow
def test_per_task_table_counts_each_student_where_it_was_graded(graded):
    expected = graded["expected"]
    rows = {r["cell"]: r for r in _rows(graded["course"] / "grading_tasks.csv")}
    assert list(rows) == list(expected["full"])  # every graded cell, in notebook order
    for gid, row in rows.items():
        got = [cells[gid] for cells in expected.values() if cells[gid] is not None]
        top = expected["full"][gid]
        assert int(row["graded"]) == len(got) and int(row["not_graded"]) == len(expected) - len(got), gid
        assert int(row["full"]) == got.count(top) and int(row["zero"]) == got.count(0.0), gid
        # the mean is written with 2 decimals: half a unit of the last one
        assert float(row["mean"]) == pytest.approx(statistics.fmean(got), abs=0.005), gid
        assert float(row["median"]) == statistics.median(got), gid
    assert (graded["course"] / "grading_scores.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_failure_list_names_the_class_mistakes(graded):
    report = graded["first"].report
    last = report.tasks[-1]
    by_message = dict(report.failures[last.grade_id])
    partial = [m for m, who in by_message.items() if "partial" in who]
    assert partial and all("no answer" in m for m in partial), by_message
    first = report.tasks[0]
    untouched = [m for m, who in report.failures[first.grade_id] if "untouched" in who]
    assert untouched and "no answer" in untouched[0]
    for gid, messages in report.failures.items():  # the students with full marks are in no list
        assert all("full" not in who for _, who in messages), gid
    rows = _rows(graded["course"] / "grading_failures.csv")
    assert any(r["cell"] == first.grade_id and "untouched" in r["who"] for r in rows)


@pytest.mark.slow
def test_feedback_holds_the_messages_but_no_hidden_test_or_model_answer(graded):
    course = graded["course"]
    hidden, model = [], []
    released = "\n".join(c.source for p in sorted((course / "release" / ASSIGNMENT).glob("*.ipynb"))
                         for c in nbformat.read(p, as_version=4).cells)
    for path in source_notebooks():
        for cell in nbformat.read(path, as_version=4).cells:
            hidden += re.findall(r"### BEGIN HIDDEN TESTS\n(.*?)### END HIDDEN TESTS", cell.source, re.S)
            if cell.cell_type == "markdown" and cell.source.startswith("*Model answer.*"):
                model.append(cell.source[len("*Model answer.*"):].strip()[:60])
    hidden_lines = {ln.strip() for block in hidden for ln in block.splitlines()
                    if len(ln.strip()) > 12 and ln.strip() not in released}
    assert hidden_lines and model
    pages = {p: html.unescape(re.sub(r"<[^>]+>", "", p.read_text(encoding="utf-8")))
             for p in sorted((course / "feedback").rglob("*.html"))}
    students = {p.relative_to(course / "feedback").parts[0] for p in pages}
    assert students == {"full", "partial", "untouched", "Missing_Student"}  # crashing: nbgrader removed it
    for path, text in pages.items():
        assert "BEGIN HIDDEN TESTS" not in text and "regrade(" not in text, path
        leaked = [ln for ln in hidden_lines if ln in text]
        assert not leaked, (path, leaked)
        assert not [m for m in model if m in text], path
    first = graded["first"].report.tasks[0]
    message = next(m for m, who in graded["first"].report.failures[first.grade_id] if "untouched" in who)
    page = next(t for p, t in pages.items()
                if p.parts[-3] == "untouched" and p.stem == Path(first.notebook).stem)
    assert message in " ".join(page.split())


@pytest.mark.slow
def test_second_run_grades_nobody_again_and_changes_nothing(graded, tmp_path):
    course = graded["course"]
    assert graded["second"].graded == () and sorted(graded["second"].unchanged) == sorted(graded["expected"])
    assert _digest(course / "autograded") == graded["autograded"]
    assert {p.name: p.read_bytes() for p in course.glob("grading_*")} == graded["outputs"]
    assert _digest(graded["lms"]) == graded["before"]  # the students' files untouched
    text = summary(graded["second"])
    assert "0 submission(s) autograded, 5 unchanged" in text and "Missing_Student" in text


@pytest.mark.slow
def test_a_changed_submission_is_the_only_one_graded_again(graded):
    course, lms = graded["course"], graded["lms"]
    last = graded["first"].report.tasks[-1].notebook
    full = course / "submitted" / "full" / ASSIGNMENT / last
    (lms / "Missing Student" / last).write_bytes(full.read_bytes())  # the late notebook arrives
    third = grade_course(course, lms, progress=None)
    assert third.graded == ("Missing_Student",)
    assert not [p for p in third.report.problems if p.student == "Missing_Student"]
    grades = {r["student_id"]: float(r["score"]) for r in _rows(course / "grades.csv")}
    assert grades["Missing_Student"] == grades["full"] == sum(graded["expected"]["full"].values())
