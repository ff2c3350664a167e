"""labkit.instructor: verdicts that ignore the kernel, notebook execution and the course folder."""

from __future__ import annotations

from pathlib import Path

import nbformat
import numpy as np
import pytest

from labkit import checks
from labkit import symbols as S
from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.execute import execute_notebook
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

from . import reference as R

NB02 = Path(__file__).resolve().parent.parent / "notebooks" / "02-linear-check.ipynb"


def test_a_check_replaced_in_the_kernel_does_not_fool_the_verdict(monkeypatch):
    import labkit.checks as visible
    from labkit.instructor.verdicts import judge

    assert judge("task1-check", {"car": R.car}).passed
    wrong = [R.car[0] - S.mc * S.vx * S.Ozc, R.car[1]]
    # a notebook that replaced the visible check fools only itself: the grader runs its own copy
    # in its own process (here the same process, so the patch is visible to both: the verdict
    # must still come from the real check, which the grader's worker never lets a student touch)
    monkeypatch.setattr(visible, "check_car_equations", lambda car: visible.CheckResult("x", True, "ok"))
    assert visible.check_car_equations(wrong).passed
    monkeypatch.undo()
    verdict = judge("task1-check", {"car": wrong})
    assert not verdict.passed and "equation 1" in verdict.message


def test_task5a_verdict_does_not_trust_the_kernels_matrices(tmp_path):
    """An answer cell that sets M1, D1, C1 to fit made-up A and B fools the visible check only."""
    from labkit.instructor.verdicts import judge_payload
    from tests import solutions

    right = solutions.answers()["task5a-check"]
    assert judge_payload(solutions.hand_in_of("task5a-check", right, tmp_path)).passed
    A, B = np.ones((4, 4)), np.ones((4, 3))  # made up (all-zero ones are refused as degenerate)
    assert checks.check_state_matrices(A, B, np.eye(4), A, B).passed  # the visible check, fooled
    forged = solutions.hand_in_of("task5a-check", {"A": A, "B": B}, tmp_path)  # M, D, C not handed in
    verdict = judge_payload(forged)
    assert not verdict.passed and "Task 5" in verdict.message


def test_execute_stops_at_the_failing_cell_and_leaves_the_file(tmp_path):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"),
                                         nbformat.v4.new_code_cell("1 / 0")])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = tmp_path / "bad.ipynb"
    nbformat.write(nb, path)
    before = path.read_text()
    with pytest.raises(InstructorError, match=r"bad.ipynb, cell 2: ZeroDivisionError"):
        execute_notebook(path, timeout=60)
    assert path.read_text() == before


def test_execute_writes_outputs_without_timing_metadata(tmp_path):
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(6 * 7)")])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = tmp_path / "ok.ipynb"
    nbformat.write(nb, path)
    execute_notebook(path, timeout=60)
    cell = nbformat.read(path, as_version=4).cells[0]
    assert cell.outputs[0]["text"] == "42\n" and "execution" not in cell.metadata


def test_execute_reports_the_kernel_start_and_each_code_cell(tmp_path):
    cells = [nbformat.v4.new_code_cell("import time"), nbformat.v4.new_markdown_cell("text"),
             nbformat.v4.new_code_cell("time.sleep(0.3)")]
    nb = nbformat.v4.new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = tmp_path / "timed.ipynb"
    nbformat.write(nb, path)
    steps = []
    execute_notebook(path, timeout=60, write=False, cell_times=steps)
    assert [label for label, _ in steps] == ["kernel start", "cell 1", "cell 3"]
    assert steps[2][1] >= 0.3 and all(seconds >= 0 for _, seconds in steps)


def test_execute_stamps_its_outputs_and_a_later_save_breaks_the_stamp(tmp_path):
    """What tests/test_notebooks.py relies on: the stamp matches the written file and nothing
    saved over it: another output, another execution count, saved widget state."""
    from labkit.instructor.execute import STAMP_KEY, output_stamp

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(6 * 7)"),
                                         nbformat.v4.new_markdown_cell("text")])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = tmp_path / "ok.ipynb"
    nbformat.write(nb, path)
    execute_notebook(path, timeout=60)
    done = nbformat.read(path, as_version=4)
    assert done.metadata[STAMP_KEY]["outputs"] == output_stamp(done)
    done.cells[1].source = "edited text"  # a text edit needs no new run
    assert output_stamp(done) == done.metadata[STAMP_KEY]["outputs"]
    for change in (lambda n: n.cells[0].outputs[0].__setitem__("text", "41\n"),
                   lambda n: n.cells[0].__setitem__("execution_count", 7),
                   lambda n: n.metadata.__setitem__("widgets", {"state": {}})):
        explored = nbformat.read(path, as_version=4)
        change(explored)
        assert output_stamp(explored) != explored.metadata[STAMP_KEY]["outputs"]


def test_course_folder(tmp_path):
    root = make_course(tmp_path / "course", timeout=33)
    names = sorted(p.name for p in (root / "source" / ASSIGNMENT).glob("*.ipynb"))
    assert names == [p.name for p in source_notebooks()]
    assert names[:2] == ["01-derivation.ipynb", "02-linear-check.ipynb"]
    assert "c.Execute.timeout = 33" in (root / "nbgrader_config.py").read_text()
    with pytest.raises(InstructorError, match="--force"):
        make_course(root)
    make_course(root, force=True)


def test_course_force_keeps_what_labkit_did_not_write(tmp_path):
    root = make_course(tmp_path / "course")
    source = root / "source" / ASSIGNMENT
    (source / "my-notes.md").write_text("mine")
    (source / "06-extra.ipynb").write_text("{}")
    first = sorted(source.glob("*.ipynb"))[0]
    first.write_text(first.read_text() + " ")  # an edited copy
    with pytest.raises(InstructorError) as info:
        make_course(root, force=True)
    text = str(info.value)
    assert "my-notes.md" in text and "06-extra.ipynb" in text and first.name in text
    assert (source / "my-notes.md").read_text() == "mine" and (source / "06-extra.ipynb").exists()
    for extra in ("my-notes.md", "06-extra.ipynb"):
        (source / extra).unlink()
    first.write_text(first.read_text()[:-1])
    make_course(root, force=True)  # only labkit's own, unchanged notebooks: replaced


def test_a_course_that_cannot_be_made_leaves_nothing_behind(tmp_path, monkeypatch):
    import labkit.instructor.nbgrader_course as nc

    def refuse(*_):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(nc.shutil, "copy2", refuse)
    with pytest.raises(InstructorError, match="No space left"):
        make_course(tmp_path / "course")
    assert not (tmp_path / "course").exists()


# ---------------------------------------------------------------------------------------------
# time limits, the course folder and bad arguments: refused with the argument named

ROOT = Path(__file__).resolve().parent.parent


def _cli(capsys, *args: str) -> tuple[int, str]:
    from labkit.__main__ import main

    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse refuses an argument
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize("timeout", [0, -1, -5])
def test_a_time_limit_of_zero_or_less_is_refused(tmp_path, capsys, timeout):
    with pytest.raises(InstructorError, match="positive"):
        make_course(tmp_path / "course", timeout=timeout)
    assert not (tmp_path / "course").exists()
    nb = tmp_path / "ok.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), nb)
    with pytest.raises(InstructorError, match="positive"):
        execute_notebook(nb, timeout=timeout)
    code, err = _cli(capsys, "course", str(tmp_path / "course"), "--timeout", str(timeout))
    assert code == 2 and "--timeout: must be positive" in err
    code, err = _cli(capsys, "execute", "--timeout", str(timeout), str(nb))
    assert code == 2 and "--timeout: must be positive" in err


def test_course_never_replaces_a_different_configuration_silently(tmp_path, capsys):
    root = make_course(tmp_path / "course")
    config = root / "nbgrader_config.py"
    mine = config.read_text().replace("course_id = 'labkit'", "course_id = 'tsfs02'") + \
        "c.Exchange.root = '/srv/exchange'\n"
    config.write_text(mine)
    code, err = _cli(capsys, "course", str(root))
    assert code == 1 and "differs" in err and "tsfs02" in err and "/srv/exchange" in err
    assert config.read_text() == mine
    messages = []
    make_course(root, force=True, log=messages.append)
    assert (root / "nbgrader_config.py.bak").read_text() == mine  # kept, and said so
    assert any("nbgrader_config.py.bak" in m and "tsfs02" in m for m in messages)
    assert "course_id = 'labkit'" in config.read_text()


def test_course_never_writes_into_the_project(capsys):
    before = sorted(p.name for p in ROOT.iterdir())
    for target in (ROOT, ROOT / "grading", ROOT / "notebooks" / "course"):
        code, err = _cli(capsys, "course", str(target))
        assert code == 1 and "project" in err, err
    assert sorted(p.name for p in ROOT.iterdir()) == before
    assert not (ROOT / "notebooks" / "course").exists()


def test_course_on_a_file_and_execute_of_a_non_notebook(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    code, err = _cli(capsys, "course", str(tmp_path / "notes.txt"))
    assert code == 1 and "not a folder" in err
    assert (tmp_path / "notes.txt").read_text() == "mine"
    code, err = _cli(capsys, "execute", str(tmp_path / "notes.txt"))
    assert code == 1 and "not a notebook" in err
    (tmp_path / "fake.ipynb").write_text("print('not json')")
    code, err = _cli(capsys, "execute", str(tmp_path / "fake.ipynb"))
    assert code == 1 and "not a valid Jupyter notebook" in err
    code, err = _cli(capsys, "execute", str(tmp_path))
    assert code == 1 and "is a folder" in err


# ---------------------------------------------------------------------------------------------
# grade's up-front checks refuse nothing of a good course (their refusals: tests/reliability_cases.py)


@pytest.mark.slow   # grades a course end to end (about 400 s in the quick run at a load of 10-16)
def test_grade_accepts_a_course_with_edited_text_and_points_and_regrades_into_a_new_gradebook(tmp_path):
    """A course whose source notebooks an instructor edited (a sentence, a cell's points) passes
    every check, also the one made before a release is regenerated into a gradebook that has
    submissions; a gradebook moved away (the remedy for a damaged one) gets every student again."""
    import json
    import warnings

    from labkit.instructor import course_checks
    from labkit.instructor.grade import grade_course

    root = make_course(tmp_path / "course")
    path = sorted((root / "source" / ASSIGNMENT).glob("*.ipynb"))[0]
    doc = json.loads(path.read_text(encoding="utf-8"))
    text = next(c for c in doc["cells"] if c["cell_type"] == "markdown")
    text["source"] = "An instructor's own sentence.\n\n" + "".join(text["source"])
    check = next(c for c in doc["cells"] if c.get("metadata", {}).get("nbgrader", {}).get("grade")
                 and not c["metadata"]["nbgrader"].get("solution"))
    check["metadata"]["nbgrader"]["points"] = 5
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    (root / "submitted" / "ann" / ASSIGNMENT).mkdir(parents=True)  # handed in nothing: no kernel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # nbgrader's SAWarnings
        first = grade_course(root, progress=None, sandbox=False)
        assert first.generated and first.graded == ("ann",)
        assert course_checks.gradebook(root)
        course_checks.same_notebooks(root)
        course_checks.gradebook_cells(root)  # ann's submission has the same cells: accepted
        assert not list(root.rglob(".labkit-write-test-*"))
        (root / "gradebook.db").rename(tmp_path / "gradebook.db.damaged")
        fresh = grade_course(root, progress=None, sandbox=False)
    assert fresh.generated and fresh.graded == ("ann",)
    assert (root / "grades.csv").read_text(encoding="utf-8").count("ann") == 1


def test_without_the_notebooks_the_check_cells_are_compared_with_the_judges(tmp_path, monkeypatch):
    """labkit installed from a wheel has no notebooks: a course is then held against the check
    cells its verdicts know, so an older course is still refused and this labkit's accepted."""
    import json

    from labkit.instructor import course_checks

    root = make_course(tmp_path / "course")

    def no_checkout(*_):
        raise InstructorError("not a labkit source checkout")
    monkeypatch.setattr(course_checks, "source_notebooks", no_checkout)
    course_checks.same_notebooks(root)
    path = sorted((root / "source" / ASSIGNMENT).glob("*.ipynb"))[0]
    doc = json.loads(path.read_text(encoding="utf-8"))
    for cell in doc["cells"]:
        meta = cell.get("metadata", {}).get("nbgrader", {})
        if meta.get("grade_id") == "task1-check":
            meta["grade_id"] = "task1-old-check"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(InstructorError) as info:
        course_checks.same_notebooks(root)
    text = str(info.value)
    assert "no verdict for: task1-old-check (01-derivation.ipynb)" in text
    assert "missing from the course: task1-check" in text and "--force" in text


def test_the_course_command_names_the_sandboxed_grader_never_nbgrader_autograde(tmp_path, capsys):
    from labkit.__main__ import main

    assert main(["course", str(tmp_path / "course")]) == 0
    out = capsys.readouterr().out
    commands = [line.strip() for line in out.splitlines() if line.startswith("  ")]
    assert commands == [f"python -m labkit grade {tmp_path / 'course'} --submissions DIR_OR_ZIP"]
    assert "never run nbgrader autograde" in out
