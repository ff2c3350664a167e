"""The committed source notebooks: executed in order from a fresh kernel, nbgrader-ready.

nbval (run on ``notebooks/`` by the same ``python -m pytest``) re-executes them and compares the
outputs; these tests check what nbval does not: that outputs are there at all, came from one
fresh kernel in order, show passing checks, and that the nbgrader markup is complete.
"""

from __future__ import annotations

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
            assert "### BEGIN HIDDEN TESTS" in cell.source and ".require()" in cell.source
            shown = [o.get("data", {}).get("text/plain", "") for o in cell.outputs]
            assert any(s.startswith("✓") for s in shown), f"{g['grade_id']} does not show a pass"
    written = [c for c in nb.cells if c.cell_type == "markdown" and _grader(c).get("solution")]
    assert written and all(c.source.startswith("*Model answer.*") for c in written)
    assert all(_grader(c)["points"] == 0 for c in written)  # discussed, not scored
