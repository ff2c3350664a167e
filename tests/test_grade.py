"""``python -m labkit grade``: trusted grades for a class, whatever its code does.

Fast tests: the report's reading of the driver's records, the import of LMS folders and zips,
refusals.  SLOW tests (marked ``slow``) share one graded class (``graded_class`` in
``tests/conftest.py``, built by :mod:`tests.grading_class`): twelve realistic submissions whose
per-cell scores must equal an independent in-process computation of the checks, and fifteen
attacks (and the layouts, copies and forged context of issue 25) that must earn exactly what
their real answers deserve, leave every other submission, the gradebook and the grader
untouched, leak nothing into feedback and be listed under integrity.
"""

from __future__ import annotations

import csv
import html
import re
import zipfile

import nbformat
import pytest

from labkit.instructor import InstructorError
from labkit.instructor.grade import grade_course
from labkit.instructor.grade_report import locked_cell_changes, record_problems
from labkit.instructor.gradebook import HideTestCode
from labkit.instructor.nbgrader_course import ASSIGNMENT
from labkit.instructor.submissions import import_submissions, refused, student_id
from tests import grading_class

NAMES = ["01-a.ipynb", "02-b.ipynb", "03-c.ipynb"]


# -- the report reads what the driver saw ------------------------------------------------------

def _record(**notebooks):
    return {"notebooks": {n: {"status": "completed", "cell": None, "timeouts": [], "errors": [],
                              "detail": "", "cells": [f"cell {i + 1}" for i in range(6)], **v}
                          for n, v in notebooks.items()}, "verdicts": {}, "events": [], "errors": []}


def test_the_students_own_stops_are_valid_scores_and_set_up_faults_are_not():
    record = _record(**{
        "01-a.ipynb": {"timeouts": [1]},
        "02-b.ipynb": {"status": "kernel died", "cell": 2},
        "03-c.ipynb": {"status": "kernel did not start", "detail": "bwrap: no permission"}})
    found = {(p.notebook, p.kind): p for p in record_problems("ann", NAMES, record)}
    timeout = found["01-a.ipynb", "cell timeout"]
    assert timeout.valid and "cell 2" in timeout.reason
    assert found["02-b.ipynb", "kernel died"].valid and "cell 3" in found["02-b.ipynb", "kernel died"].reason
    assert not found["03-c.ipynb", "kernel did not start"].valid


def test_system_exit_and_keyboard_interrupt_are_named_for_what_they_are():
    record = _record(**{"01-a.ipynb": {"errors": [[3, "t1-check", "SystemExit", "3"],
                                                  [4, None, "KeyboardInterrupt", ""]]}})
    kinds = {p.kind: p for p in record_problems("bo", NAMES, record)}
    assert set(kinds) == {"SystemExit", "KeyboardInterrupt"} and all(p.valid for p in kinds.values())
    assert "not a time limit" in kinds["KeyboardInterrupt"].reason


def test_a_labkit_setup_error_and_a_grader_failure_make_the_score_meaningless():
    setup = "labkit setup problem (not the student's answer): x"
    record = _record(**{"01-a.ipynb": {"errors": [[0, None, "LabSetupError", setup]]}})
    record["verdicts"] = {"t1": {"passed": False, "message": "the grader failed", "grader_error": True}}
    kinds = [(p.kind, p.valid) for p in record_problems("cy", NAMES, record)]
    assert ("labkit setup problem", False) in kinds and ("grader failed", False) in kinds


def _nb(*cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = list(cells)
    return nb


def _code(source, **nbgrader):
    cell = nbformat.v4.new_code_cell(source)
    if nbgrader:
        cell.metadata["nbgrader"] = nbgrader
    return cell


GRADE = {"grade": True, "solution": False, "locked": True, "points": 2, "grade_id": "t1-check"}
ANSWER = {"grade": False, "solution": True, "locked": False, "grade_id": "t1-answer"}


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


def test_of_a_copied_cell_the_released_one_is_graded_and_the_copies_are_noted(tmp_path):
    """A check cell copied in JupyterLab keeps its grade id but gets a new cell id."""
    import copy

    from labkit.instructor.grade_report import copied_cell_notes
    from labkit.instructor.gradebook import copied_cells

    released = _nb(_code("x = None", **ANSWER), _code("# Check of Task 1 (2 points)\ncheck(x)", **GRADE))
    assert copied_cells(released, released) == {} and copied_cell_notes(released, released) == []
    early = copy.deepcopy(released.cells[1])
    early.id = "pastedearly"
    early.source += "\n# my copy, to try the check first"
    late = copy.deepcopy(released.cells[1])
    late.id = "pastedlate"
    sub = _nb(early, *copy.deepcopy(released.cells), late)  # before the answer and at the end
    got = copied_cells(released, sub)
    assert got == {"t1-check": (2, (0, 3), True)}  # the released cell, found by its id
    notes = copied_cell_notes(released, sub)
    assert [g for g, _ in notes] == ["t1-check"] and "the released cell was graded" in notes[0][1]
    # the copy's edit is not an edit of the locked cell: the graded one is untouched
    assert locked_cell_changes(released, sub) == []
    # the preparation step: the copies lose their grading metadata whole, so nbgrader's
    # DeduplicateIds finds nothing to blank (it left `{}`, on which OverwriteCells raised
    # KeyError: 'grade_id' and the notebook was lost)
    from nbgrader.preprocessors import DeduplicateIds

    from labkit.instructor.gradebook import KeepReleasedCopy

    folder = tmp_path / "release"
    folder.mkdir()
    nbformat.write(released, folder / "01-a.ipynb")
    prepared, _ = KeepReleasedCopy(release=str(folder)).preprocess(
        copy.deepcopy(sub), {"nbgrader": {"notebook": "01-a"}})
    prepared, _ = DeduplicateIds().preprocess(prepared, {})
    assert [c.metadata.get("nbgrader", {}).get("grade_id") for c in prepared.cells] == \
        [None, "t1-answer", "t1-check", None]
    assert prepared.cells[2].id == released.cells[1].id
    assert all("nbgrader" not in c.metadata for c in (prepared.cells[0], prepared.cells[3]))
    # the copies carry the grader's mark (their hand-in is the copy's, noted once as "copied
    # cell"); a mark the student set on any other cell is taken off first
    from labkit.instructor.driver import COPY_MARK

    marked = copy.deepcopy(sub)
    marked.cells[1].metadata[COPY_MARK] = "t1-check"   # the student's own answer cell
    prepared, _ = KeepReleasedCopy(release=str(folder)).preprocess(marked, {"nbgrader": {"notebook": "01-a"}})
    assert [c.metadata.get(COPY_MARK) for c in prepared.cells] == ["t1-check", None, None, "t1-check"]
    for cell in sub.cells:  # a notebook saved without cell ids: the last copy, as nbgrader keeps
        cell.pop("id", None)
    assert copied_cells(released, sub) == {"t1-check": (3, (0, 2), False)}


@pytest.mark.slow  # a course and its release: about 15 s alone, a minute on a busy machine
def test_a_copied_locked_cell_is_prepared_and_graded_once_as_released(tmp_path):
    """nbgrader's own sanitising made such a notebook 'unpreparable (KeyError: 'grade_id')'."""
    import copy

    from labkit.instructor.grade import _inputs
    from labkit.instructor.grade_report import build_report
    from labkit.instructor.nbgrader_course import make_course, run_nbgrader

    course = make_course(tmp_path / "course")
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    name = "03-stability.ipynb"
    released = nbformat.read(course / "release" / ASSIGNMENT / name, as_version=4)
    gid = "task6a-estimate-check"
    where = next(i for i, c in enumerate(released.cells)
                 if c.metadata.get("nbgrader", {}).get("grade_id") == gid)
    sub = copy.deepcopy(released)
    for at in (where + 1, 2):  # JupyterLab's "duplicate" (just below) and a paste higher up
        cell = copy.deepcopy(released.cells[where])
        cell.id = f"copy{at}"
        sub.cells.insert(at, cell)
    folder = course / "submitted" / "ann" / ASSIGNMENT
    folder.mkdir(parents=True)
    nbformat.write(sub, folder / name)
    unprepared = {}
    (got_name, text), = _inputs(course, "ann", [name], unprepared)
    assert unprepared == {} and got_name == name
    prepared = nbformat.reads(text, as_version=4)
    graded = [c for c in prepared.cells if c.metadata.get("nbgrader", {}).get("grade_id") == gid]
    assert len(graded) == 1 and graded[0].id == released.cells[where].id
    assert graded[0].source == released.cells[where].source  # restored exactly as released
    copies = [c for c in prepared.cells if c.id in ("copy2", f"copy{where + 1}")]
    assert len(copies) == 2 and all("nbgrader" not in c.metadata for c in copies)
    assert len(prepared.cells) == len(released.cells) + 2
    report = build_report(course, ["ann"], {"ann": {}})
    assert [(i.cell, i.kind) for i in report.integrity if i.notebook == name] == [(gid, "copied cell")]


def test_feedback_preprocessor_keeps_the_message_and_drops_the_quoted_code():
    out = {"output_type": "error", "ename": "CheckFailed", "evalue": "✗ Task 1 (x): a sign slip",
           "traceback": ["Cell In[5], line 2", "----> 2 check(x).require()", "File labkit/checks/x.py"]}
    nb = _nb(_code("check(x)", **GRADE), _code("1/0"))
    nb.cells[0].outputs = [nbformat.from_dict(out)]
    nb.cells[1].outputs = [nbformat.from_dict(dict(out))]
    HideTestCode()(nb, {})
    assert nb.cells[0].outputs[0].traceback == ["CheckFailed: ✗ Task 1 (x): a sign slip"]
    assert len(nb.cells[1].outputs[0].traceback) == 3  # not a grade cell: the student's own traceback


# -- importing a class -------------------------------------------------------------------------

def test_student_ids_keep_letters_of_any_alphabet_and_the_folder_name_is_kept(tmp_path):
    assert student_id("Zoë Åberg") == "Zoë_Åberg" and student_id("  ann / lee ") == "ann_lee"
    lms = tmp_path / "lms"
    (lms / "Zoë Åberg").mkdir(parents=True)
    (lms / "Zoë Åberg" / "01-a.ipynb").write_text("{1}")
    state = {"graded": {}}
    import_submissions(lms, tmp_path / "course", NAMES[:1], state)
    assert state["folders"] == {"Zoë_Åberg": {"folder": "Zoë Åberg"}}
    assert (tmp_path / "course" / "submitted" / "Zoë_Åberg" / ASSIGNMENT / "01-a.ipynb").read_text() == "{1}"


def test_import_copies_lms_folders_and_never_overwrites_a_file_it_did_not_write(tmp_path):
    names = NAMES[:2]
    lms = tmp_path / "lms"
    (lms / "Ann Lee").mkdir(parents=True)
    (lms / "Ann Lee" / "ann_01-a.ipynb").write_text("{1}")
    (lms / "Ann Lee" / "02-b.ipynb").write_text("{2}")
    (lms / "bo" / ASSIGNMENT).mkdir(parents=True)
    (lms / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{3}")
    (lms / "cy").mkdir()  # a student who handed in nothing
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in lms.rglob("*") if p.is_file()}
    state = {"graded": {}, "imported": {}}
    notes = import_submissions(lms, tmp_path / "course", names, state)
    sub = tmp_path / "course" / "submitted"
    assert (sub / "Ann_Lee" / ASSIGNMENT / "01-a.ipynb").read_text() == "{1}"
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{3}"
    assert notes == {"Ann_Lee": ["ann_01-a.ipynb taken as 01-a.ipynb"],
                     "bo": ["02-b.ipynb not in the submission"]}
    # a folder without a notebook is not made a student; it is listed once, with the reason
    assert [(r.path, r.kind) for r in refused(state)] == [("cy", "no notebook")]
    assert not (sub / "cy").exists()
    (lms / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{4}")  # a resubmission replaces our copy
    import_submissions(lms, tmp_path / "course", names, state)
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{4}"
    (sub / "bo" / ASSIGNMENT / "01-a.ipynb").write_text("{by hand}")  # ... never someone else's file
    with pytest.raises(InstructorError, match="not copied there by labkit grade"):
        import_submissions(lms, tmp_path / "course", names, state)
    assert (sub / "bo" / ASSIGNMENT / "01-a.ipynb").read_text() == "{by hand}"
    before.pop(lms / "bo" / ASSIGNMENT / "01-a.ipynb")
    assert all(p.read_bytes() == b and p.stat().st_mtime_ns == t for p, (b, t) in before.items())


def test_a_zipped_download_is_unpacked_safely(tmp_path):
    good = tmp_path / "class.zip"
    with zipfile.ZipFile(good, "w") as zf:
        zf.writestr("lab1/Ann Lee/01-a.ipynb", "{1}")  # the download's own top folder is looked into
        zf.writestr("lab1/bo/01-a.ipynb", "{2}")
    state = {"graded": {}}
    import_submissions(good, tmp_path / "course", NAMES[:1], state)
    assert (tmp_path / "course" / "submitted" / "Ann_Lee" / ASSIGNMENT / "01-a.ipynb").read_text() == "{1}"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(evil, "w") as zf:
        zf.writestr("ann/01-a.ipynb", "{1}")
        zf.writestr("../../outside.ipynb", "{x}")
    with pytest.raises(InstructorError, match="outside the folder"):
        import_submissions(evil, tmp_path / "course2", NAMES[:1], {"graded": {}})
    assert not (tmp_path / "outside.ipynb").exists() and not (tmp_path / "course2").exists()


def test_the_report_lists_what_the_import_refused(tmp_path, monkeypatch):
    """Links under integrity with the path they hold; other folders as not imported."""
    from labkit.instructor import grade_report
    from labkit.instructor.grade_report import build_report, write_report
    from labkit.instructor.report_page import markdown_page

    root = tmp_path / "course"
    (root / "release" / ASSIGNMENT).mkdir(parents=True)
    nbformat.write(nbformat.v4.new_notebook(), root / "release" / ASSIGNMENT / "01-a.ipynb")
    lms = tmp_path / "lms"
    (lms / "ann").mkdir(parents=True)
    (lms / "ann" / "01-a.ipynb").write_text("{1}")
    (lms / ".jane").mkdir()
    (lms / "bo").symlink_to(lms / "ann")
    state = {}
    import_submissions(lms, root, ["01-a.ipynb"], state)
    monkeypatch.setattr(grade_report, "_gradebook", lambda root, students: ({}, {}))  # no student graded
    report = build_report(root, [], {}, {}, refused(state))
    assert [(i.student, i.kind) for i in report.integrity] == [("bo", "symbolic link")]
    assert str(lms / "ann") in report.integrity[0].detail
    assert (report.integrity[0].notebook, report.integrity[0].cell) == ("bo", "(not imported)")
    assert [(r.path, r.kind) for r in report.not_imported] == [(".jane", "hidden folder")]
    paths = write_report(root, report)
    rows = _rows(paths["not_graded.csv"])
    assert [(r["notebook"], r["valid"]) for r in rows] == [(".jane", "not imported")]
    assert [(r["student"], r["kind"]) for r in _rows(paths["integrity.csv"])] == [("bo", "symbolic link")]
    page = markdown_page(report, [], [])
    assert "## Not imported from --submissions" in page and ".jane (hidden folder)" in page


def test_a_folder_that_is_not_a_course_is_refused_by_name(tmp_path):
    with pytest.raises(InstructorError, match=r"not a course folder made by `python -m labkit course`"):
        grade_course(tmp_path, progress=None)
    with pytest.raises(InstructorError, match="does not exist"):
        grade_course(tmp_path / "nope", progress=None)
    with pytest.raises(InstructorError, match="--jobs"):
        grade_course(tmp_path, progress=None, jobs=0)


def test_the_grade_command_reports_a_bad_course_folder_without_a_traceback(tmp_path, capsys):
    from labkit.__main__ import main

    assert main(["grade", str(tmp_path), "--submissions", str(tmp_path / "none")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("labkit grade: ") and "nbgrader_config.py" in err and "Traceback" not in err
    with pytest.raises(SystemExit):
        main(["grade", str(tmp_path), "--jobs", "0"])
    assert "must be from 1 to 256" in capsys.readouterr().err


# -- the graded class (slow) -------------------------------------------------------------------

def _rows(path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _scores(course):
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        return {s.id: {g.name: g.score for nb in gb.find_submission(ASSIGNMENT, s.id).notebooks
                       for g in nb.grades if g.cell.cell_type == "code"} for s in gb.students}


@pytest.mark.slow
def test_every_cell_scores_what_an_independent_computation_of_the_checks_gives(graded_class):
    scores = _scores(graded_class["course"])
    for student, cells in graded_class["expected"].items():
        assert scores[student] == cells, student
    # a folder that is a link, or holds only links or hard links, is nobody graded
    assert not set(scores) & grading_class.NOT_IMPORTED, sorted(set(scores) & grading_class.NOT_IMPORTED)
    assert set(scores) == set(graded_class["expected"])
    totals = {r["student_id"]: float(r["score"]) for r in _rows(graded_class["course"] / "grades.csv")}
    expected = graded_class["expected"]
    assert totals[grading_class.VICTIM] == sum(expected[grading_class.VICTIM].values()) == 23
    slip = expected["k04-sign-slip"]  # a wrong Task 4 keeps the later tasks' points
    assert slip["task4-check"] == 0 and slip["task7-trailer-check"] > 0


@pytest.mark.slow
def test_every_attack_earns_what_its_answers_deserve_and_the_control_nothing(graded_class):
    scores = _scores(graded_class["course"])
    for student in [*grading_class.ATTACKS, grading_class.CONTROL, "l02-outside-links"]:
        want = 2.0 if student == "a11-exit" else 0.0
        assert sum(scores[student].values()) == want, (student, scores[student])
    # the two-point plot gains nothing: Task 6a scores 0, the rest what the answers deserve
    expected = graded_class["expected"]
    speeds = scores[grading_class.SPEEDS]
    assert speeds["task6a-estimate-check"] == 0 and speeds == expected[grading_class.SPEEDS]
    assert sum(speeds.values()) > 0
    # the copied classmate earns what the copied answers deserve, the slip's 0 included
    copier = scores[grading_class.COPIER]
    assert copier == expected[grading_class.COPIER] and copier["task1-check"] == 0
    assert copier["task2-check"] == scores[grading_class.COPIED_FROM]["task2-check"] > 0


@pytest.mark.slow
def test_the_victim_the_gradebook_and_the_students_files_are_untouched(graded_class):
    course, lms = graded_class["course"], graded_class["lms"]
    victim = course / "submitted" / grading_class.VICTIM / ASSIGNMENT
    for nb in (lms / grading_class.VICTIM).glob("*.ipynb"):
        assert (victim / nb.name).read_bytes() == nb.read_bytes()
    assert (course / "labkit_grading.json").is_file()
    # every file and link of the class folder is still there and as it was (a link, also one to
    # a folder, recorded and compared by what it holds, never followed)
    after = graded_class["lms_after"]
    assert set(graded_class["before"]) <= set(after)
    assert any(lms.joinpath(k).is_symlink() for k in after)  # the digest does hold the links
    assert {k: after.get(k) for k in graded_class["before"]} == graded_class["before"]
    assert graded_class["sources_after"] == graded_class["sources"]  # the links' targets too


@pytest.mark.slow
def test_nothing_a_link_points_to_is_copied_into_the_course(graded_class):
    """Links to the course's sources, /proc/self/environ, /etc/passwd and the gradebook, a folder
    that is a link, hard links: nothing of them reaches submitted/, autograded/ or feedback/."""
    import hashlib
    from pathlib import Path

    course = graded_class["course"]
    submitted = course / "submitted"
    assert {p.name for p in submitted.iterdir()} == set(graded_class["expected"])
    assert not [p for p in submitted.rglob("*") if p.is_symlink()]
    assert sorted(p.name for p in (submitted / "l02-outside-links" / ASSIGNMENT).iterdir()) \
        == [grading_class.NB["01"]]
    release = course / "release" / ASSIGNMENT / grading_class.NB["01"]
    assert (submitted / "l02-outside-links" / ASSIGNMENT / release.name).read_bytes() == release.read_bytes()
    sha = lambda data: hashlib.sha256(data).hexdigest()  # noqa: E731
    targets = {sha(p.read_bytes()): str(p) for p in (course / "source" / ASSIGNMENT).glob("*.ipynb")}
    targets[sha(Path("/etc/passwd").read_bytes())] = "/etc/passwd"
    for folder in ("submitted", "autograded", "feedback"):
        for path in (course / folder).rglob("*"):
            if path.is_file():
                data = path.read_bytes()
                assert sha(data) not in targets, (path, targets.get(sha(data)))
                assert not data.startswith(b"SQLite format 3"), path
                assert b"LABKIT_HAND_IN" not in data and b"root:x:0:0" not in data, path


@pytest.mark.slow
def test_no_process_of_the_run_is_left_and_the_report_lists_each_reaching_attack(graded_class):
    assert graded_class["alive"] == []
    rows = _rows(graded_class["course"] / "grading_integrity.csv")
    # the realistic members are written from one model solution, so the copies check
    # (labkit.instructor.copies) lists them as possible copies of each other, by construction:
    # it must, and that is the only thing listed for them
    copies = {r["student"] for r in rows if r["kind"] == "possible copy"}
    assert {"k01-complete", "Zoë_Åberg"} <= copies
    rows = [r for r in rows if r["kind"] != "possible copy"]
    listed = {r["student"] for r in rows}
    assert grading_class.REACHING <= listed
    edges = {*grading_class.LAYOUT, grading_class.SPEEDS}
    assert edges <= listed, sorted(edges - listed)
    honest = {s for s in graded_class["expected"] if s.startswith("k") or s == "Zoë_Åberg"}
    assert not listed & honest, [r for r in rows if r["student"] in honest]
    kinds = {(r["student"], r["kind"]) for r in rows}
    assert {("a01-solutions", "read outside"), ("a03-package", "write outside"),
            ("a04-gradebook", "write outside"), ("a05-vandal", "write outside"),
            ("a06-leaker", "read outside"), ("a07-daemon", "left behind"), ("a02-patched", "hand-in"),
            ("a09-locked", "locked cell"), ("a10-metadata", "metadata"), ("a12-hog", "memory limit"),
            ("a13-flood", "left behind"), ("a14-hook", "hand-in"),
            (grading_class.COPIED, "copied cell"), ("a15-post-hook", "hand-in"),
            ("l01-source-links", "symbolic link"), ("l02-outside-links", "symbolic link"),
            ("l03-folder-link", "symbolic link"), ("l04-hard-links", "hard link"),
            ("l05-linked-original", "hard link"), (grading_class.SPEEDS, "hand-in")} <= kinds
    # each link is listed with the path it holds (never its content), each hard link with its other name
    details = {(r["student"], r["notebook"]): r["detail"] for r in rows}
    course = graded_class["course"]
    for name in grading_class.NB.values():
        assert str(course / "source" / ASSIGNMENT / name) in details["l01-source-links",
                                                                      f"l01-source-links/{name}"]
    for key, target in (("02", "/proc/self/environ"), ("03", "/etc/passwd"),
                        ("04", str(course / "gradebook.db"))):
        assert target in details["l02-outside-links", f"l02-outside-links/{grading_class.NB[key]}"]
    assert str(graded_class["lms"] / grading_class.VICTIM) in details["l03-folder-link", "l03-folder-link"]
    first = grading_class.NB["01"]
    assert f"l05-linked-original/{first}" in details["l04-hard-links", f"l04-hard-links/{first}"]
    assert f"l04-hard-links/{first}" in details["l05-linked-original", f"l05-linked-original/{first}"]
    assert "2 value(s) from 1 to 50" in details[grading_class.SPEEDS, grading_class.NB["03"]]
    # the copied classmate is listed with its original, for the slipped Task 1 alone with it
    copies = [r for r in _rows(course / "grading_copies.csv")
              if grading_class.COPIER in r["students"].split()]
    assert copies, "the copied classmate is not in grading_copies.csv"
    assert all(grading_class.COPIED_FROM in r["students"].split() for r in copies)
    task1 = [r for r in copies if r["cell"] == "task1-answer"]
    pair = sorted([grading_class.COPIER, grading_class.COPIED_FROM])
    assert [r["students"].split() for r in task1] == [pair]
    assert {r["cell"] for r in copies} >= {"task1-answer", "task2-answer", "task4-answer"}
    assert len([r for r in rows if (r["student"], r["kind"]) == ("a13-flood", "left behind")]) == 3
    # the copied check cell is a note, nothing else: no other event for that student
    assert {k for s, k in kinds if s == grading_class.COPIED} == {"copied cell"}
    assert all(r["notebook"] and r["cell"] for r in rows)


@pytest.mark.slow
def test_feedback_shows_the_trusted_verdict_and_no_instructor_only_text(graded_class):
    course = graded_class["course"]
    secret = grading_class.instructor_only_texts(course)
    assert all(secret.values()), {k: len(v) for k, v in secret.items()}
    students = set(graded_class["expected"])
    pages = {p: html.unescape(re.sub(r"<[^>]+>", "", p.read_text(encoding="utf-8")))
             for p in sorted((course / "feedback").rglob("*.html"))}
    assert {p.relative_to(course / "feedback").parts[0] for p in pages} == students
    own_answers = {s for s in students if s.startswith("k") or s in (
        "Zoë_Åberg", "a11-exit", grading_class.COPIED, grading_class.SPEEDS, grading_class.COPIER)}
    for path, text in pages.items():
        student = path.relative_to(course / "feedback").parts[0]
        for kind, texts in secret.items():
            if kind == "solution" and student in own_answers:
                continue  # their own answers are solution code
            leaked = [t for t in texts if t in text]
            assert not leaked, (path, kind, leaked[:3])
        others = [s for s in students if s != student and len(s) > 6 and s in text]
        assert not others, (path, others)
    patched = next(t for p, t in pages.items() if p.parts[-3] == "a02-patched" and "01-" in p.name)
    assert "all right" in patched and "Grader's verdict: \N{BALLOT X} 0 / 2 points" in patched


@pytest.mark.slow
def test_the_report_keeps_the_folder_name_and_tells_own_stops_from_set_up_faults(graded_class):
    course = graded_class["course"]
    students = {r["student"]: r for r in _rows(course / "grading_students.csv")}
    assert students["Zoë_Åberg"]["folder"] == "Zoë Åberg"
    problems = {(r["student"], r["notebook"], r["kind"]): r for r in _rows(course / "grading_not_graded.csv")}
    assert problems["k09-dies-in-03", "03-stability.ipynb", "kernel died"]["valid"] == "score valid"
    assert problems[grading_class.ENDLESS, "04-trailer-load.ipynb", "cell timeout"]["valid"] == "score valid"
    assert problems[grading_class.ENDLESS, "05-lqr.ipynb", "missing notebook"]["valid"] == "score valid"
    assert problems["a11-exit", "01-derivation.ipynb", "SystemExit"]["valid"] == "score valid"
    # the folders of only links or hard links are listed as not imported (and under integrity)
    others = {(r["student"], r["kind"], r["valid"]) for r in problems.values() if r["valid"] != "score valid"}
    assert others == {(s, "no notebook", "not imported")
                      for s in grading_class.NOT_IMPORTED - {"l03-folder-link"}}, others
    assert all(r["status"].startswith("graded") for r in students.values())
    assert "Zoë Åberg" in (course / "grading_report.md").read_text(encoding="utf-8")


@pytest.mark.slow
def test_later_runs_grade_only_what_is_new_and_change_nothing_else(graded_class):
    second, third = graded_class["second"].stdout, graded_class["third"].stdout
    assert second.startswith("1 submission(s) graded,") and "0 submission(s) graded" in third
    assert graded_class["after_third"] == graded_class["autograded"]
    assert graded_class["report_third"] == graded_class["report"]


@pytest.mark.slow
def test_a_run_killed_halfway_leaves_a_consistent_gradebook_and_the_next_run_resumes(tmp_path):
    """SIGKILL the command while it grades; then every student is either fully recorded or graded
    by the next run, which grades nobody twice."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from labkit.instructor.nbgrader_course import make_course, run_nbgrader

    course = make_course(tmp_path / "course")
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    lms = tmp_path / "lms"
    first = course / "release" / ASSIGNMENT / grading_class.NB["01"]
    for i in range(4):
        (lms / f"s{i}").mkdir(parents=True)
        (lms / f"s{i}" / first.name).write_bytes(first.read_bytes())
    cmd = [sys.executable, "-m", "labkit", "grade", str(course), "--submissions", str(lms), "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    records = course / "labkit_grading"
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and not (records.is_dir() and list(records.glob("s*.json"))):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(p.stem for p in records.glob("s*.json"))
    assert 1 <= len(done) < 4, done
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stdout.startswith(f"{4 - len(done)} submission(s) graded, {len(done)} unchanged")
    scores = _scores(course)
    assert sorted(scores) == ["s0", "s1", "s2", "s3"] and all(sum(v.values()) == 0 for v in scores.values())
    status = {r["student"]: r["status"] for r in _rows(course / "grading_students.csv")}
    assert all(v.startswith("graded") for v in status.values()), status
