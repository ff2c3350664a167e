"""The committed source notebooks: executed in order from a fresh kernel, nbgrader-ready.

nbval (run on ``notebooks/`` by the same ``python -m pytest``) re-executes them and compares the
outputs; these tests check what nbval does not: that outputs are there at all, came from one
fresh kernel in order (and from ``labkit execute``, not a JupyterLab session saved over them),
show passing checks, and that the nbgrader markup is complete.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("[0-9][0-9]-*.ipynb"))


def _grader(cell) -> dict:
    return cell.metadata.get("nbgrader", {})


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_executed_in_order_from_a_fresh_kernel_without_errors(path):
    nb = nbformat.read(path, as_version=4)
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), "run python -m labkit execute"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error" or o.get("name") == "stderr"]
    assert errors == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_outputs_are_the_ones_labkit_execute_stored(path):
    """A source notebook saved after ``labkit execute`` with other outputs (JupyterLab autosaves a
    session's outputs and widget state) is named here, before nbval compares its outputs."""
    from labkit.instructor.execute import STAMP_KEY, output_stamp

    nb = nbformat.read(path, as_version=4)
    stamp = nb.metadata.get(STAMP_KEY, {}).get("outputs")
    rel = f"notebooks/{path.name}"
    now = output_stamp(nb)
    assert stamp == now, (
        f"{rel}: its outputs are not the ones `python -m labkit execute` stored"
        + (" (it has no stamp)" if stamp is None else " (saved afterwards, e.g. by JupyterLab "
                                                      "while exploring)")
        + f"; restore it with `git checkout -- {rel}` or store fresh outputs with "
        "`.venv/bin/python -m labkit execute`, and explore in a copy: "
        "`.venv/bin/python -m labkit explore`")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_nbgrader_markup(path):
    from nbgrader.nbgraderformat import MetadataValidator

    nb = nbformat.read(path, as_version=4)
    MetadataValidator().validate_nb(nb)  # raises on bad or duplicate nbgrader metadata
    assert nb.cells[0].cell_type == "markdown" and "**Goals.**" in nb.cells[0].source
    code = [c for c in nb.cells if c.cell_type == "code"]
    for i, cell in enumerate(code):
        g = _grader(cell)
        if g.get("solution"):
            assert "### BEGIN SOLUTION" in cell.source and "### END SOLUTION" in cell.source
            follower = code[i + 1]
            assert _grader(follower).get("grade") and _grader(follower).get("points", 0) > 0, \
                f"{g['grade_id']} is not followed by a graded check"
        if g.get("grade"):
            # no hidden part: the released cell itself hands in, once, before the visible check
            assert "HIDDEN TESTS" not in cell.source and ".require()" in cell.source
            hand_in = f'labkit.handin.hand_in("{g["grade_id"]}",'
            assert cell.source.count("hand_in(") == 1 and hand_in in cell.source, g["grade_id"]
            assert cell.source.index(hand_in) < cell.source.index(".require()"), g["grade_id"]
            shown = [o.get("data", {}).get("text/plain", "") for o in cell.outputs]
            assert any(s.startswith("✓") for s in shown), f"{g['grade_id']} does not show a pass"
    written = [c for c in nb.cells if c.cell_type == "markdown" and _grader(c).get("solution")]
    assert written and all(c.source.startswith("*Model answer.*") for c in written)
    assert all(_grader(c)["points"] == 0 for c in written)  # discussed, not scored


MATLAB_FILES = ("getLinearSystem.m", "testLinearSystem.m", "dampingRatio.m", "simulation.m", "params.mat")


def _markdown(path: Path) -> list[str]:
    return [c.source for c in nbformat.read(path, as_version=4).cells if c.cell_type == "markdown"]


def test_notebook_01_and_the_release_readme_map_every_matlab_file_of_the_handout():
    """The handout names MATLAB files the release does not have: both say what replaces each."""
    from labkit.instructor.release import _README

    intro = _markdown(NOTEBOOKS[0])[:3]  # the header and the cells right after it
    mapping = next(text for text in intro if "getLinearSystem.m" in text)
    for name in MATLAB_FILES:
        for text in (mapping, _README):  # a table row or a list item per file
            row = next((chunk for chunk in re.split(r"\n(?=\| |- )", text) if f"`{name}" in chunk), "")
            assert "labkit" in row and ("notebook" in row or "params.yaml" in row), f"{name}: {row!r}"


def test_notebook_01_restates_hint_2_in_the_course_convention():
    """The handout's Hint 2 holds for Γ = ψ_c − ψ_t; notebook 01 gives it for Γ = ψ_t − ψ_c."""
    task3b = next(t for t in _markdown(NOTEBOOKS[0]) if t.startswith("**b)**"))
    assert "Hint 2" in task3b and r"\Gamma = \psi_c - \psi_t" in task3b
    relation = (r"\left(\dot v_{y,t}\right)_\text{car} = \left(\dot v_{y,t}\right)_\text{trailer}"
                r" + v_x\dot\Gamma")
    assert relation in task3b
    # and it is the relation the reference answer satisfies: the trailer-frame derivative
    # carries -v_x Γ̇ relative to the car-frame part
    from labkit import symbols as S

    from . import reference as R

    assert R.vyt_dot.coeff(S.dGamma) == -S.vx


def test_figure_cells_of_notebook_03_name_the_run_they_draw():
    """A figure cell draws what it names, not a variable left by a cell further up."""
    cells = [c.source for c in nbformat.read(NOTEBOOKS[2], as_version=4).cells if c.cell_type == "code"]
    for source in cells:
        if "plot_top_view(" in source or "animate_top_view(" in source:
            assert "runs[1]" in source and "above the critical speed" in source, source


@pytest.mark.slow
def test_the_notebooks_run_clean_on_a_random_variant(tmp_path):
    """Notebooks 01-05 executed on a variant drawn at random from the pool (``LABKIT_TEST_VARIANT=N``
    picks one): no error and nothing on stderr, every check and hidden test passes at that
    variant, and what they show is that variant's."""
    import itertools
    import os
    import random
    import shutil

    from nbclient import NotebookClient

    from labkit import variants as V
    from labkit.instructor.course_variants import expected

    number = int(os.environ.get("LABKIT_TEST_VARIANT") or random.SystemRandom().randint(1, V.pool_size()))
    seed = "random-variant-test"
    student = next(f"s{i}" for i in itertools.count() if V.number_for(f"s{i}", seed) == number)
    env = {**os.environ, V.SEED_VARIABLE: seed, V.STUDENT_VARIABLE: student}
    where = f"variant {number} (LABKIT_TEST_VARIANT={number} repeats this run)"
    shown = {}
    for path in NOTEBOOKS:
        shutil.copy2(path, tmp_path / path.name)
        nb = nbformat.read(tmp_path / path.name, as_version=4)
        NotebookClient(nb, timeout=300, startup_timeout=120, kernel_name="python3", allow_errors=True,
                       resources={"metadata": {"path": str(tmp_path)}}).execute(env=env)
        for cell in (c for c in nb.cells if c.cell_type == "code"):
            bad = [o for o in cell.outputs if o.output_type == "error" or o.get("name") == "stderr"]
            assert not bad, (where, path.name, cell.source[:80], bad[0].get("evalue") or bad[0].get("text"))
            texts = [o.get("text") or o.get("data", {}).get("text/plain", "") for o in cell.outputs]
            shown[cell.get("id")] = "".join(texts)
            if _grader(cell).get("grade"):
                assert any(t.startswith("✓") for t in texts), (where, _grader(cell)["grade_id"], texts)
    assert shown["variant"].startswith(f"Parameters of student {student}: variant {number} of"), where
    crit = expected(number)["crit_0"][0]
    assert f"{crit:.2f} m/s" in shown["6568522d"], (where, shown["6568522d"])  # 03: print(crit)
