"""``--submissions DIR``: which folder is which student, and nothing followed out of ``DIR``.

Unit tests of :func:`labkit.instructor.submissions.import_submissions` on folders built in
``tmp_path``: no sandbox and no nbgrader run.  The "course" is the least the import touches: a
folder with ``source/car_trailer/*.ipynb`` (the instructor's notebooks, hidden tests and all)
and a ``gradebook.db`` beside it, both holding marker text that must never reach
``COURSE/submitted``.
"""

from __future__ import annotations

import os
import signal
from contextlib import contextmanager
from pathlib import Path

import pytest

from labkit.instructor import InstructorError
from labkit.instructor.nbgrader_course import ASSIGNMENT
from labkit.instructor.submissions import Refused, import_submissions, refused

NAMES = ["01-a.ipynb", "02-b.ipynb"]
SOURCE_MARK = b"### BEGIN HIDDEN TESTS source-marker-7d1f"
GRADEBOOK_MARK = b"SQLite format 3\0gradebook-marker-93ac"
ENV_MARK = "environ-marker-5be2"


@contextmanager
def _time_limit(seconds: int):
    """Fail (instead of hanging the run) when the block takes longer than ``seconds``."""
    def stop(signum, frame):
        raise TimeoutError(f"the import took more than {seconds} s (a FIFO was opened?)")
    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _course(tmp_path: Path) -> Path:
    course = tmp_path / "course"
    (course / "source" / ASSIGNMENT).mkdir(parents=True)
    for name in NAMES:
        (course / "source" / ASSIGNMENT / name).write_bytes(b'{"cells": []} ' + SOURCE_MARK)
    (course / "gradebook.db").write_bytes(GRADEBOOK_MARK)
    return course


def _notebook(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _submitted(course: Path) -> dict[str, set[str]]:
    """Student -> the notebooks imported for them."""
    sub = course / "submitted"
    return {d.name: {p.name for p in (d / ASSIGNMENT).glob("*.ipynb")}
            for d in sub.iterdir()} if sub.is_dir() else {}


def _nothing_leaked(course: Path) -> None:
    """No byte of a link's target is in the course folder beyond the originals themselves."""
    originals = {course / "gradebook.db", *(course / "source").rglob("*")}
    for path in course.rglob("*"):
        if path.is_file() and path not in originals:
            data = path.read_bytes()
            assert SOURCE_MARK not in data and GRADEBOOK_MARK not in data, path
            assert ENV_MARK.encode() not in data, path


def _by_path(state: dict) -> dict[str, Refused]:
    return {r.path: r for r in refused(state)}


def test_a_folder_of_links_to_the_course_source_is_refused_and_nothing_is_copied(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    for name in NAMES:  # eve's "notebooks" are the instructor's own
        (lms / "eve").mkdir(parents=True, exist_ok=True)
        os.symlink(course / "source" / ASSIGNMENT / name, lms / "eve" / name)
    (lms / "eve" / ASSIGNMENT).symlink_to(course / "source" / ASSIGNMENT)  # and the whole folder
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    found = _by_path(state)
    for name in NAMES:
        link = found[f"eve/{name}"]
        assert (link.kind, link.student, link.integrity) == ("symbolic link", "eve", True)
        assert link.target == str(course / "source" / ASSIGNMENT / name)
        assert link.target in link.reason and "not imported" in link.reason
    assert found[f"eve/{ASSIGNMENT}"].target == str(course / "source" / ASSIGNMENT)
    assert found["eve"].kind == "no notebook" and not found["eve"].integrity
    _nothing_leaked(course)


def test_links_to_the_environment_and_the_gradebook_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("LABKIT_TEST_MARK", ENV_MARK)
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    (lms / "mal").mkdir(parents=True)
    os.symlink("/proc/self/environ", lms / "mal" / "01-a.ipynb")
    os.symlink(course / "gradebook.db", lms / "mal" / "02-b.ipynb")
    _notebook(lms / "mal" / "notes" / "02-b-final.ipynb", "{mine}")  # a notebook of mal's own
    state: dict = {}
    notes = import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"mal": {"02-b.ipynb"}}
    assert (course / "submitted" / "mal" / ASSIGNMENT / "02-b.ipynb").read_text() == "{mine}"
    assert notes["mal"] == ["01-a.ipynb not in the submission", "02-b-final.ipynb taken as 02-b.ipynb"]
    found = _by_path(state)
    assert found["mal/01-a.ipynb"].target == "/proc/self/environ"
    assert found["mal/02-b.ipynb"].target == str(course / "gradebook.db")
    assert all(found[p].kind == "symbolic link" for p in ("mal/01-a.ipynb", "mal/02-b.ipynb"))
    _nothing_leaked(course)


def test_a_student_folder_that_links_to_a_classmate_is_not_a_second_student(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    os.symlink("ann", lms / "bo")  # relative, as `ln -s ann bo` makes it
    os.symlink(lms / "ann", lms / "cy")  # absolute
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    found = _by_path(state)
    assert (found["bo"].kind, found["bo"].student, found["bo"].target) == ("symbolic link", "bo", "ann")
    assert found["cy"].target == str(lms / "ann") and "student folder cy" in found["cy"].reason


def test_hard_links_to_a_classmates_files_or_the_course_are_refused_naming_the_other_file(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann's 1}")
    _notebook(lms / "ann" / "02-b.ipynb", "{ann's 2}")
    _notebook(lms / "dan" / "01-a.ipynb", "{dan's own 1}")
    (lms / "hal").mkdir()
    os.link(lms / "dan" / "01-a.ipynb", lms / "hal" / "01-a.ipynb")
    os.link(course / "source" / ASSIGNMENT / "02-b.ipynb", lms / "hal" / "02-b.ipynb")
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    # one file under two names: neither copy is graded automatically, both are shown
    assert _submitted(course) == {"ann": {"01-a.ipynb", "02-b.ipynb"}}
    found = _by_path(state)
    assert found["hal/01-a.ipynb"].kind == found["dan/01-a.ipynb"].kind == "hard link"
    assert "the same file as dan/01-a.ipynb" in found["hal/01-a.ipynb"].reason
    assert "the same file as hal/01-a.ipynb" in found["dan/01-a.ipynb"].reason
    assert "other names are outside the folder" in found["hal/02-b.ipynb"].reason
    assert found["hal/02-b.ipynb"].integrity
    _nothing_leaked(course)


def test_a_fifo_named_like_a_notebook_is_refused_without_hanging(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "fay" / "02-b.ipynb", "{fay}")
    os.mkfifo(lms / "fay" / "01-a.ipynb")
    os.mkfifo(lms / "01-a.ipynb")  # and one beside the student folders
    state: dict = {}
    with _time_limit(20):
        import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"fay": {"02-b.ipynb"}}
    found = _by_path(state)
    assert found["fay/01-a.ipynb"].kind == "not a regular file" and "FIFO" in found["fay/01-a.ipynb"].reason
    assert found["01-a.ipynb"].kind == "not a regular file"


def test_a_file_swapped_after_the_scan_is_never_read_through(tmp_path):
    """The check-then-open race: what is opened must be the regular file the scan saw."""
    from labkit.instructor import submissions as subs

    course = _course(tmp_path)
    lms = tmp_path / "lms"
    nb = _notebook(lms / "ann" / "deep" / "01-a.ipynb", "{ann}")
    st = nb.stat()
    seen = subs._File(("ann", "deep", "01-a.ipynb"), st.st_dev, st.st_ino, 1)
    base = os.open(lms, os.O_RDONLY | os.O_DIRECTORY)
    try:
        assert subs._read(base, seen) == b"{ann}"
        nb.unlink()
        os.mkfifo(nb)  # now a FIFO: opened without blocking, then refused
        with _time_limit(20), pytest.raises(subs._Unsafe, match="no longer a regular file"):
            subs._read(base, seen)
        nb.unlink()
        nb.symlink_to(course / "gradebook.db")  # now a link: O_NOFOLLOW refuses it
        with pytest.raises(subs._Unsafe, match="cannot be opened as a regular file"):
            subs._read(base, seen)
        nb.unlink()
        (lms / "ann" / "deep").rmdir()
        (lms / "ann" / "deep").symlink_to(course / "source" / ASSIGNMENT)  # a folder on the way
        through = subs._File(("ann", "deep", "02-b.ipynb"), st.st_dev, st.st_ino, 1)
        with pytest.raises(subs._Unsafe, match="cannot be opened"):
            subs._read(base, through)
    finally:
        os.close(base)


def test_the_student_is_the_folder_under_dir_however_deep_the_notebooks_sit(tmp_path):
    course = _course(tmp_path)
    lone = tmp_path / "lone"
    _notebook(lone / "jane" / "attempt1" / "01-a.ipynb", "{jane}")
    state: dict = {}
    import_submissions(lone, course, NAMES, state)
    assert _submitted(course) == {"jane": {"01-a.ipynb"}}  # not a student called attempt1
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    _notebook(lms / "bo" / "lab" / ASSIGNMENT / "02-b.ipynb", "{bo}")
    _notebook(lms / "bo" / "lab" / ASSIGNMENT / ".ipynb_checkpoints" / "02-b-checkpoint.ipynb", "{old}")
    _notebook(lms / "kim" / "attempt1" / "01-a.ipynb", "{kim 1}")
    _notebook(lms / "kim" / "attempt2" / "01-a.ipynb", "{kim 2}")
    state = {}
    import_submissions(lms, course, NAMES, state)
    assert (course / "submitted" / "bo" / ASSIGNMENT / "02-b.ipynb").read_text() == "{bo}"
    assert set(_submitted(course)) == {"jane", "ann", "bo"}  # jane from the earlier import
    kim = _by_path(state)["kim"]
    assert kim.kind == "notebooks in several folders" and not kim.integrity
    assert "kim/attempt1/" in kim.reason and "kim/attempt2/" in kim.reason and "keep one" in kim.reason


def test_every_folder_not_imported_is_listed_with_its_reason(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    _notebook(lms / ".jane" / "01-a.ipynb", "{hidden jane}")
    _notebook(lms / "__MACOSX" / "ann" / "._01-a.ipynb", "{resource fork}")
    (lms / "empty").mkdir()
    _notebook(lms / "pdf-only" / "report.pdf", "%PDF")
    _notebook(lms / "stray.ipynb", "{whose?}")
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    found = _by_path(state)
    assert {p: r.kind for p, r in found.items()} == {
        ".jane": "hidden folder", "__MACOSX": "macOS metadata", "empty": "no notebook",
        "pdf-only": "no notebook", "stray.ipynb": "notebook outside a student folder"}
    assert "report.pdf" in found["pdf-only"].reason and "rename it" in found[".jane"].reason
    assert not any(r.integrity for r in found.values())


def test_a_download_with_its_own_top_folder_is_read_and_said_so(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "lab1" / "ann" / "01-a.ipynb", "{ann}")
    _notebook(lms / "lab1" / "bo" / "attempt" / "01-a.ipynb", "{bo}")
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}, "bo": {"01-a.ipynb"}}
    assert _by_path(state)["lab1"].kind == "top folder of the download"


def test_a_folder_that_became_a_link_withdraws_our_earlier_copy(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    _notebook(lms / "bo" / "01-a.ipynb", "{bo}")
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}, "bo": {"01-a.ipynb"}}
    (lms / "bo" / "01-a.ipynb").unlink()
    (lms / "bo").rmdir()
    os.symlink("ann", lms / "bo")
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}, "bo": set()}  # graded 0, listed under integrity
    assert _by_path(state)["bo"].kind == "symbolic link"


def test_a_class_where_nothing_can_be_imported_is_refused_with_the_reasons(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    lms.mkdir()
    os.symlink(course / "source", lms / "eve")
    with pytest.raises(InstructorError, match=r"no student folder could be imported .*eve is a symbolic "
                                              r"link to"):
        import_submissions(lms, course, NAMES, {})
    assert not (course / "submitted").exists()


# -- issue 25, a size limit per notebook -----------------------------------------------------------

def test_a_notebook_over_the_size_limit_is_not_read_in_the_folder_route(tmp_path, monkeypatch):
    """Over the limit: not copied, listed as too large (the student's own doing); the size is
    taken from the open descriptor before any byte is read."""
    from labkit.instructor import submissions as subs

    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{ann}")
    big = _notebook(lms / "ann" / "02-b.ipynb", "{}")
    os.truncate(big, subs.MAX_NOTEBOOK_BYTES + 1)   # sparse: one byte over the default limit
    reads = []
    real_read = os.read
    monkeypatch.setattr(subs.os, "read", lambda fd, n: reads.append(os.fstat(fd).st_size) or real_read(fd, n))
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    found = _by_path(state)["ann/02-b.ipynb"]
    assert (found.kind, found.student, found.notebook, found.integrity) == \
        (subs.TOO_LARGE, "ann", "02-b.ipynb", False)
    assert "20 MB" in found.reason and "--max-notebook-mb" in found.reason
    assert subs.MAX_NOTEBOOK_BYTES + 1 not in reads     # never read, not even its first block


def test_a_smaller_limit_withdraws_an_earlier_copy_and_a_larger_one_imports_it(tmp_path):
    course = _course(tmp_path)
    lms = tmp_path / "lms"
    _notebook(lms / "ann" / "01-a.ipynb", "{" + "x" * 3000 + "}")
    state: dict = {}
    import_submissions(lms, course, NAMES, state)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    import_submissions(lms, course, NAMES, state, max_bytes=1000)
    assert _submitted(course) == {"ann": set()}
    assert _by_path(state)["ann/01-a.ipynb"].kind == "notebook too large"
    import_submissions(lms, course, NAMES, state, max_bytes=4000)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}


def test_a_zipped_notebook_over_the_limit_is_not_unpacked(tmp_path, monkeypatch):
    import zipfile

    from labkit.instructor import submissions as subs

    course = _course(tmp_path)
    archive = tmp_path / "lms.zip"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("ann/01-a.ipynb", "{ann}")
        zf.writestr("ann/02-b.ipynb", "{" + " " * 50_000 + "}")   # compresses to almost nothing
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(zipfile.ZipFile, "open",
                        lambda self, m, *a, **k: opened.append(getattr(m, "filename", m))
                        or real_open(self, m, *a, **k))
    state: dict = {}
    import_submissions(archive, course, NAMES, state, max_bytes=10_000)
    assert _submitted(course) == {"ann": {"01-a.ipynb"}}
    assert "ann/02-b.ipynb" not in opened and "ann/01-a.ipynb" in opened
    found = _by_path(state)["ann/02-b.ipynb"]
    assert found.kind == subs.TOO_LARGE and found.notebook == "02-b.ipynb"


def test_a_notebook_already_in_submitted_over_the_limit_is_not_parsed(tmp_path, monkeypatch):
    import nbformat

    from labkit.instructor import grade
    from labkit.instructor.grade_report import record_problems

    course = tmp_path / "course"
    folder = course / "submitted" / "ann" / ASSIGNMENT
    _notebook(folder / "01-a.ipynb", "{" + " " * 5000 + "}")
    parsed = []
    monkeypatch.setattr(nbformat, "read", lambda *a, **k: parsed.append(a) or 1 / 0)
    unprepared: dict = {}
    assert grade._inputs(course, "ann", NAMES, unprepared, max_bytes=1000) == []
    assert parsed == []
    (name, why, kind), = unprepared["ann"]
    assert (name, kind) == ("01-a.ipynb", "notebook too large")
    problem, = record_problems("ann", NAMES, {"unprepared": unprepared["ann"]})
    assert problem.valid and problem.kind == "notebook too large" and "0.0 MB" in problem.reason


def test_an_autograde_failure_the_students_own_notebook_causes_is_the_students(tmp_path):
    """Oversized or malformed: the student's ('score valid'); a full disk or an unexplained
    failure stays the grader's."""
    from types import SimpleNamespace

    from labkit.instructor.grade_report import record_problems
    from labkit.instructor.gradebook import Course

    course = tmp_path / "course"
    folder = course / "submitted" / "ann" / ASSIGNMENT
    good = _notebook(folder / "01-a.ipynb", '{"cells": [], "metadata": {}, "nbformat": 4, '
                                            '"nbformat_minor": 5}')
    me = SimpleNamespace(root=course, max_bytes=1000)
    failed = {"success": False, "error": "Traceback ...\nKeyError: 'x'", "log": ""}
    assert Course._students_own(me, "ann", failed) == []          # not explained by the notebook
    big = _notebook(folder / "02-b.ipynb", "{" + " " * 2000 + "}")
    own = Course._students_own(me, "ann", failed)
    assert [(n, k) for n, _, k in own] == [("02-b.ipynb", "notebook too large")]
    big.write_text('{"cells": [')                                   # small now, but not JSON
    own = Course._students_own(me, "ann", failed)
    assert [(n, k) for n, _, k in own] == [("02-b.ipynb", "notebook nbgrader cannot grade")]
    problems = record_problems("ann", NAMES, {"unprepared": own})
    assert [p.valid for p in problems] == [True]
    full = {**failed, "error": "OSError: [Errno 28] No space left on device"}
    assert Course._students_own(me, "ann", full) == []            # the disk's, not the student's
    big.unlink()
    memory = {**failed, "error": "MemoryError in 01-a"}
    assert [n for n, _, _ in Course._students_own(me, "ann", memory)] == [good.name]
