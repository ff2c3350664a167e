"""labkit.instructor: the hidden-test helper, notebook execution and the course folder."""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

from labkit import checks, course, load_params
from labkit import symbols as S
from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.execute import execute_notebook
from labkit.instructor.grading import regrade
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

from . import reference as R

NB02 = Path(__file__).resolve().parent.parent / "notebooks" / "02-linear-check.ipynb"


@pytest.fixture
def restore_checks():
    """regrade re-imports labkit.checks; put the original modules back for the other tests."""
    import labkit.checks  # make sure there is an original to restore

    saved = {k: v for k, v in sys.modules.items() if k.startswith("labkit.checks")}
    yield
    for k in [k for k in sys.modules if k.startswith("labkit.checks")]:
        del sys.modules[k]
    sys.modules.update(saved)
    labkit.checks = saved["labkit.checks"]


def test_regrade_uses_a_fresh_copy_of_the_checks(restore_checks, monkeypatch):
    import labkit.checks as visible

    regrade("check_car_equations", R.car)  # passes quietly
    wrong = [R.car[0] - S.mc * S.vx * S.Ozc, R.car[1]]
    # a notebook that replaced the visible check cannot fool the hidden test
    monkeypatch.setattr(visible, "check_car_equations", lambda car: visible.CheckResult("x", True, "ok"))
    assert visible.check_car_equations(wrong).passed
    with pytest.raises(AssertionError, match="equation 1"):
        regrade("check_car_equations", wrong)


def _hidden_test(notebook: Path, grade_id: str) -> str:
    cell = next(c for c in nbformat.read(notebook, as_version=4).cells
                if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id)
    return cell.source.split("### BEGIN HIDDEN TESTS")[1].split("### END HIDDEN TESTS")[0]


def test_task5a_hidden_test_does_not_trust_the_kernels_matrices(restore_checks, tmp_path,
                                                                monkeypatch):
    """An answer cell that sets M1, D1, C1 to fit made-up A and B fools the visible check only."""
    hidden = _hidden_test(NB02, "task5a-check")
    monkeypatch.chdir(tmp_path)
    course.save_equations(R.equations())  # what notebook 01 saved
    M1, D1, C1 = R.model().matrices(load_params(), checks.test_point().vx)
    exec(hidden, {"A": np.linalg.solve(M1, D1), "B": np.linalg.solve(M1, C1),
                  "M1": M1, "D1": D1, "C1": C1})  # the honest answer passes
    A, B = np.ones((4, 4)), np.ones((4, 3))  # made up (all-zero ones are refused as degenerate)
    forged = {"A": A, "B": B, "M1": np.eye(4), "D1": A, "C1": B}
    assert checks.check_state_matrices(A, B, forged["M1"], forged["D1"], forged["C1"]).passed
    with pytest.raises(AssertionError, match="Task 5"):
        exec(hidden, forged)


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


def test_course_folder(tmp_path):
    root = make_course(tmp_path / "course", timeout=33)
    names = sorted(p.name for p in (root / "source" / ASSIGNMENT).iterdir())
    assert names == [p.name for p in source_notebooks()]
    assert names[:2] == ["01-derivation.ipynb", "02-linear-check.ipynb"]
    assert "c.Execute.timeout = 33" in (root / "nbgrader_config.py").read_text()
    with pytest.raises(InstructorError, match="--force"):
        make_course(root)
    make_course(root, force=True)
