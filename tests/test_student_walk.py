"""A student walks through the release: every answer its checks accept runs every notebook to the end.

The release is made with ``python -m labkit release`` in a temporary folder, the student's answer
cells are filled with the instructor's solutions (for notebook 05 with each accepted pair of LQR
weights below substituted), and notebooks 01–05 run in order with the release's own labkit, as
a student's kernel would.  No cell may end in an error, and both Task 7 checks must pass with
every pair of weights (so each really is an answer the checks accept).  Notebooks 01–04 run
once; notebook 05 once per pair.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))

#: accepted trailer-steering (Task 7a) and torque-vectoring (Task 7b) weights: the notebook's
#: own, two sets whose unlimited 15° release stops early, and weights the 7b
#: check accepts from the weakest to the stiffest (closed-loop poles near -1e3 1/s)
VARIANTS = {
    "solution": ([1, 10, 10, 100], [1e6, 1e7, 1e7, 1e8]),
    "early-stop-a": ([1, 100, 100, 1e4], [1e4, 1e5, 1e7, 1e6]),
    "early-stop-b": ([10, 1e3, 1e3, 1e3], [0, 0, 0, 1e8]),
    "extremes": ([0, 0, 0, 1], [1e12, 1e12, 1e12, 1e12]),
}


def _answers(source: Path) -> dict[str, str]:
    return {c.metadata["nbgrader"]["grade_id"]: c.source
            for c in nbformat.read(source, as_version=4).cells
            if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution")}


def fill(student: Path, source: Path, replace: dict[str, str] | None = None) -> nbformat.NotebookNode:
    """The student notebook with every code answer cell typed in from the instructor source;
    ``replace`` maps a variable name (``Q_delta``) to the text of the value that is typed instead."""
    nb = nbformat.read(student, as_version=4)
    answers = _answers(source)
    for cell in nb.cells:
        grade = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and grade.get("solution"):
            text = answers[grade["grade_id"]]
            for name, value in (replace or {}).items():
                text, n = re.subn(rf"^{name} = \[[^\]]*\]", f"{name} = {value}", text, flags=re.M)
                if n:  # the answer cell of that variable
                    assert n == 1, (name, text)
            cell.source = text
    return nb


def run(nb, folder: Path, release: Path, timeout: int = 300) -> list[tuple[int, str, str]]:
    """Execute ``nb`` in ``folder`` with the release's labkit; the errors: (cell, name, value)."""
    client = NotebookClient(nb, timeout=timeout, startup_timeout=120, kernel_name="python3",
                            allow_errors=True, resources={"metadata": {"path": str(folder)}})
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    client.execute(env={**env, "PYTHONPATH": str(release), "OPENBLAS_NUM_THREADS": "1"})
    return [(i, o["ename"], o["evalue"]) for i, c in enumerate(nb.cells) if c.cell_type == "code"
            for o in c.outputs if o["output_type"] == "error"]


def _texts(nb) -> list[str]:
    return [o.get("data", {}).get("text/plain", "") + o.get("text", "")
            for c in nb.cells if c.cell_type == "code" for o in c.outputs]


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("walk") / "student"
    proc = subprocess.run([sys.executable, "-m", "labkit", "release", str(folder)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return folder


@pytest.fixture(scope="module")
def walked(release) -> dict[str, tuple]:
    """Notebooks 01–04 answered and run once, in order (02 saves the model the others use)."""
    out = {}
    notebooks = release / "notebooks"
    for source in SOURCES[:4]:
        nb = fill(notebooks / source.name, source)
        out[source.name[:2]] = (nb, run(nb, notebooks, release))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["01", "02", "03", "04"])
def test_notebooks_01_to_04_run_to_the_end_with_the_solutions(walked, name):
    nb, errors = walked[name]
    assert errors == [], errors
    assert any(t.startswith("✓ Task") for t in _texts(nb))
    assert not any(t.startswith("✗") for t in _texts(nb)), [t for t in _texts(nb) if t.startswith("✗")]


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_notebook_05_runs_to_the_end_with_every_accepted_pair_of_weights(walked, release, variant):
    assert walked["02"][1] == []  # the model notebook 05 starts from was saved
    Q_delta, Q_M = VARIANTS[variant]
    source = SOURCES[4]
    nb = fill(release / "notebooks" / source.name, source, {"Q_delta": repr(Q_delta), "Q_M": repr(Q_M)})
    errors = run(nb, release / "notebooks", release)
    assert errors == [], errors
    texts = _texts(nb)
    assert sum(t.startswith("✓ Task 7") for t in texts) == 2, [t for t in texts if "Task 7" in t]
    # every cell ran (none skipped after an error), and nothing was written to stderr
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code)
    stderr = [o.text for c in code for o in c.outputs if o.get("name") == "stderr"]
    assert stderr == [], stderr


def test_a_value_typed_into_an_answer_cell_replaces_the_solutions(tmp_path):
    """The substitution the walk relies on: exactly the assignment of the named variable."""
    source = SOURCES[4]
    student = tmp_path / source.name
    shutil.copy(source, student)
    nb = fill(student, source, {"Q_delta": "[1, 100, 100, 10000.0]"})
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "Q_delta = [1, 100, 100, 10000.0]" in text and "Q_delta = [1, 10, 10, 100]" not in text
    assert "Q_M = [1e6, 1e7, 1e7, 1e8]" in text  # untouched
