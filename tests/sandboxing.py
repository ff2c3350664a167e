"""What the sandbox and driver tests share: the bubblewrap skip and tiny notebooks.

Their ``package`` fixture (the package folder a sandbox imports labkit from) is in conftest.py.

Each of those tests runs small notebooks in real bubblewrap sandboxes (a kernel starts in about
1.5 s).  The host files the code reaches for exist (the tests write them), so "not found" inside
the sandbox proves they are out of its reach, not merely missing.
"""

from __future__ import annotations

import os
import shutil

import nbformat
import pytest

#: skip without bubblewrap, except on CI, where its absence must fail the run
needs_bwrap = pytest.mark.skipif(shutil.which("bwrap") is None and not os.environ.get("CI"),
                                 reason="bubblewrap (bwrap) is not installed: apt-get install "
                                        "bubblewrap")


def notebook(*sources: str, check: int | None = None) -> nbformat.NotebookNode:
    """A notebook of code cells; cell ``check`` (an index) is made an autograded check cell."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(s) for s in sources]
    if check is not None:
        nb.cells[check].metadata["nbgrader"] = {"grade": True, "solution": False, "points": 1,
                                               "grade_id": "t-check"}
    return nb


def output_text(cell) -> str:
    """Everything a cell printed, and the name and value of an error it raised."""
    return "".join(o.get("text", "") + str(o.get("ename", "")) + str(o.get("evalue", ""))
                   for o in cell.outputs)
