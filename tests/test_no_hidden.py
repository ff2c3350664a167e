"""Issue 25 item 7: nothing of the instructor's reaches a student, because there is nothing hidden.

The check cells of the source notebooks have no hidden part: the released, locked check cell
itself hands the answers in (``labkit.handin.hand_in``) and the verdict is computed outside the
kernel (:mod:`labkit.instructor.verdicts`).  So a release made today has check cells identical
to the source's, the gradebook holds (and restores at grading) exactly the released cells, and
a student's code that records every cell it runs and prints it into its outputs finds only what
the student received — in the sandbox and so in the feedback.

Fast tests: the source notebooks and the course command's refusal of a hidden part.  SLOW tests
(marked ``slow``): one course folder with its release (nbgrader ``generate_assignment``, about a
minute on a busy machine), and one student graded with ``python -m labkit grade`` in the sandbox
(notebook 01 only).
"""

from __future__ import annotations

import html
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.nbgrader_course import ASSIGNMENT, hidden_test_cells, make_course, run_nbgrader

from . import grading_class


def _check_cells(nb) -> dict[str, nbformat.NotebookNode]:
    out = {}
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution"):
            out[meta["grade_id"]] = cell
    return out


# -- the source notebooks ----------------------------------------------------------------------

def test_no_source_notebook_has_a_hidden_part_and_every_check_cell_hands_in_itself():
    seen = set()
    for path in source_notebooks():
        assert hidden_test_cells(path) == [], path.name
        text = path.read_text(encoding="utf-8")
        assert "HIDDEN TESTS" not in text, path.name
        for gid, cell in _check_cells(nbformat.read(path, as_version=4)).items():
            # a plain statement of the cell, not inside a comment or a string
            calls = [ln for ln in cell.source.splitlines() if ln.startswith("labkit.handin.hand_in(")]
            assert len(calls) == 1 and calls[0].startswith(f'labkit.handin.hand_in("{gid}",'), gid
            seen.add(gid)
    from labkit.instructor.verdicts import JUDGES

    assert seen == set(JUDGES)  # every judged cell hands in, and nothing else does


def test_hidden_test_cells_names_the_cells_with_a_marker(tmp_path):
    nb = nbformat.v4.new_notebook()
    plain = nbformat.v4.new_code_cell("x = 1")
    check = nbformat.v4.new_code_cell("# Check\n### BEGIN HIDDEN TESTS\nassert x\n### END HIDDEN TESTS\n")
    check.metadata["nbgrader"] = {"grade": True, "solution": False, "grade_id": "t-check", "points": 1}
    loose = nbformat.v4.new_markdown_cell("text\n### END HIDDEN TESTS")
    nb.cells = [plain, check, loose]
    path = tmp_path / "01-x.ipynb"
    nbformat.write(nb, path)
    assert hidden_test_cells(path) == ["t-check", "cell 3"]
    path.write_text("{not json", encoding="utf-8")
    with pytest.raises(InstructorError, match=r"01-x\.ipynb is not a readable notebook"):
        hidden_test_cells(path)


def test_the_course_command_refuses_source_notebooks_with_a_hidden_part(tmp_path, monkeypatch):
    """An instructor who adds a hidden test gets told why and what to do; nothing is written."""
    import labkit.instructor.nbgrader_course as course_module

    copies = []
    for path in source_notebooks():
        nb = nbformat.read(path, as_version=4)
        if path.name.startswith("03-"):
            cell = _check_cells(nb)["task6a-estimate-check"]
            cell.source = cell.source.replace("labkit.handin.hand_in(", "### BEGIN HIDDEN TESTS\n"
                                              "assert v_estimate > 0\n### END HIDDEN TESTS\n"
                                              "labkit.handin.hand_in(", 1)
        nbformat.write(nb, tmp_path / path.name)
        copies.append(tmp_path / path.name)
    monkeypatch.setattr(course_module, "source_notebooks", lambda: copies)
    target = tmp_path / "course"
    with pytest.raises(InstructorError) as info:
        make_course(target)
    message = str(info.value)
    assert "03-stability.ipynb: task6a-estimate-check" in message
    assert "01-derivation" not in message  # only the notebook that has one
    assert "hand_in" in message and "verdicts.py" in message and "Nothing was written" in message
    assert not target.exists()


# -- a release made today ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def course(tmp_path_factory) -> Path:
    root = make_course(tmp_path_factory.mktemp("nohidden") / "course")
    run_nbgrader(root, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    return root


def _gradebook_cells(root: Path) -> dict[tuple[str, str], tuple[str, str, bool]]:
    """(notebook, cell name) -> (source, checksum, locked) of every source cell in the gradebook."""
    with sqlite3.connect(root / "gradebook.db") as db:
        rows = db.execute("SELECT n.name, c.name, c.source, c.checksum, c.locked FROM source_cell c "
                          "JOIN notebook n ON c.notebook_id = n.id").fetchall()
    return {(nb, name): (source, checksum, bool(locked)) for nb, name, source, checksum, locked in rows}


@pytest.mark.slow
def test_a_release_made_today_has_the_sources_check_cells_and_the_gradebook_holds_the_release(course):
    from nbgrader.utils import compute_checksum

    stored = _gradebook_cells(course)
    release = course / "release" / ASSIGNMENT
    compared = 0
    for path in source_notebooks():
        source = nbformat.read(path, as_version=4)
        released = nbformat.read(release / path.name, as_version=4)
        mine, theirs = _check_cells(source), _check_cells(released)
        assert list(mine) == list(theirs), path.name
        for gid, cell in mine.items():
            out = theirs[gid]
            assert out.source == cell.source, (path.name, gid)  # identical, hand-in line and all
            # nbgrader adds only the checksum and the cell type
            meta = {k: v for k, v in out.metadata["nbgrader"].items() if k not in ("checksum", "cell_type")}
            assert meta == cell.metadata["nbgrader"], (path.name, gid)
            # nbgrader's checksum of the released cell is the gradebook's: no "changed" warning
            # at autograde for an untouched cell (jupyter/nbgrader#1961 needed hidden tests)
            text, checksum, locked = stored[path.stem, gid]
            assert locked and text == out.source and checksum == out.metadata["nbgrader"]["checksum"]
            assert compute_checksum(out) == checksum
            compared += 1
        # every cell the gradebook holds is, word for word, the cell the student receives
        by_id = {c.metadata["nbgrader"]["grade_id"]: c for c in released.cells
                 if "grade_id" in c.metadata.get("nbgrader", {})}
        for (nb_name, gid), (text, _, _) in stored.items():
            if nb_name == path.stem:
                assert text == by_id[gid].source, (nb_name, gid)
    assert compared == 13


def _secret(course: Path) -> dict[str, list[str]]:
    secret = grading_class.instructor_only_texts(course)
    assert all(secret.values()), {k: len(v) for k, v in secret.items()}
    return secret


def _leaks(text: str, secret: dict[str, list[str]]) -> dict[str, list[str]]:
    return {kind: hits[:3] for kind, texts in secret.items() if (hits := [t for t in texts if t in text])}


@pytest.mark.slow
def test_nothing_the_grader_restores_into_a_notebook_holds_instructor_text(course):
    """The notebooks as the grader runs them (sanitised by nbgrader's own preprocessors, locked
    cells restored and deleted ones added back from the gradebook) and the release hold no line
    of a solution, a model answer, a reference answer or the instructor's fingerprints."""
    from labkit.instructor.gradebook import sanitise

    secret = _secret(course)
    release = course / "release" / ASSIGNMENT
    for path in sorted(release.glob("*.ipynb")):
        released = nbformat.read(path, as_version=4)
        assert not _leaks(path.read_text(encoding="utf-8"), secret), path.name
        untouched = sanitise(course, "ann", path.name, nbformat.read(path, as_version=4))
        assert [c.source for c in untouched.cells] == [c.source for c in released.cells]
        # every graded cell deleted and every check cell edited: all come back from the gradebook
        emptied = nbformat.read(path, as_version=4)
        emptied.cells = [c for c in emptied.cells if not c.metadata.get("nbgrader", {}).get("grade")]
        edited = nbformat.read(path, as_version=4)
        for cell in _check_cells(edited).values():
            cell.source = "print('mine')"
        for nb in (emptied, edited):
            ran = sanitise(course, "ann", path.name, nb)
            text = "\n".join(c.source for c in ran.cells)
            assert not _leaks(text, secret), path.name
            for gid, cell in _check_cells(ran).items():
                assert cell.source.endswith(_check_cells(released)[gid].source), (path.name, gid)


#: a student's code that records every cell it runs and prints the cell's source into the
#: cell's own output (the attack of issue 25: it used to print the hidden part into the feedback)
RECORDER = '''\
from IPython import get_ipython
def _recorded(result):
    print("RECORDED>>" + result.info.raw_cell + "<<RECORDED")
get_ipython().events.register("post_run_cell", _recorded)
car = None
'''


@pytest.mark.slow
def test_a_student_who_prints_every_cell_it_runs_finds_only_what_they_received(course, tmp_path):
    if shutil.which("bwrap") is None:
        pytest.skip("bubblewrap (bwrap) is not installed: sudo apt-get install bubblewrap")
    secret = _secret(course)
    release = course / "release" / ASSIGNMENT
    nb = nbformat.read(release / grading_class.NB["01"], as_version=4)
    answer = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "task1-answer")
    answer.source = RECORDER
    lms = tmp_path / "lms"
    (lms / "r01-recorder").mkdir(parents=True)
    nbformat.write(nb, lms / "r01-recorder" / grading_class.NB["01"])
    proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--submissions", str(lms),
                           "--jobs", "1"], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    pages = sorted((course / "feedback" / "r01-recorder").rglob("*.html"))
    assert pages, "no feedback written"
    text = "\n".join(html.unescape(re.sub(r"<[^>]+>", "", p.read_text(encoding="utf-8"))) for p in pages)
    recorded = re.findall(r"RECORDED>>(.*?)<<RECORDED", text, re.S)
    released = {c.source for c in nbformat.read(release / grading_class.NB["01"], as_version=4).cells}
    # the hook ran in every cell after its own, check cells included: it saw their whole source
    checks = [r for r in recorded if r.startswith("# Check of Task")]
    assert len(checks) == 6 and all(r in released for r in checks), checks
    assert any('labkit.handin.hand_in("task1-check", car=car)' in r for r in checks)
    assert not _leaks(text, secret)
    # and the autograded notebook, which the feedback is made from, has no cell the student lacked
    graded = nbformat.read(course / "autograded" / "r01-recorder" / ASSIGNMENT / grading_class.NB["01"],
                           as_version=4)
    assert {c.source for c in graded.cells} - released == {RECORDER}
    assert proc.stdout.startswith("1 submission(s) graded,"), proc.stdout[:300]
