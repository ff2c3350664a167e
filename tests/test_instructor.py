"""labkit.instructor: the hidden-test helper, notebook execution and the course folder."""

from __future__ import annotations

import sys

import nbformat
import pytest

from labkit import symbols as S
from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.execute import execute_notebook
from labkit.instructor.grading import regrade
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

from . import reference as R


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
