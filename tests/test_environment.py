"""The test command gives the same result whatever ``MPLBACKEND`` the caller has (``conftest.py``).

With ``MPLBACKEND=Agg`` in the environment a kernel draws no figure, and nbval used to fail every
figure cell ("Missing output fields from running code: {'text/plain'}").  The top-level
``conftest.py`` removes the variable before nbval starts its kernels, and the notebooks select
``%matplotlib inline`` themselves.  These tests run pytest in a subprocess: nbval on notebook 01
with ``Agg`` through the README's test command, and with ``Agg`` but without the conftest: every
cell passes in both, as in the test command's own nbval run of the notebook without the
variable; and on a small notebook without ``%matplotlib inline``, with and without the conftest
(``--noconftest``), which shows that the failure is real and that the conftest is what fixes it.
The runs are in one process each (``-n 0``), and this file shares the notebooks' xdist work unit
(``conftest.py``): notebook 01 writes the file nbval's run of 02 reads.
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
pytestmark = pytest.mark.slow   # three notebook runs in subprocesses, about a minute


def _pytest(*args: str, cwd: Path, backend: str | None = "Agg") -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-n", "0", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _outcomes(proc: subprocess.CompletedProcess) -> dict[str, str]:
    """Per-cell outcome from ``-rA``'s summary lines, e.g. ``{"Cell 3": "PASSED"}``."""
    found = re.findall(r"^(PASSED|FAILED|ERROR|SKIPPED) \S+::(Cell \d+)", proc.stdout, re.M)
    return {cell: outcome for outcome, cell in found}


def test_notebook_01_gives_the_same_result_whatever_mplbackend():
    """nbval on notebook 01 with ``Agg`` through the test command (the conftest removes it) and
    with ``Agg`` without the conftest (the notebook's own ``%matplotlib inline``): every cell
    passes in both, and no cell misses its figure.  Without the variable every cell passes too:
    that is the test command's own nbval run of the notebook (a third run here would repeat it)."""
    args = ("notebooks/01-derivation.ipynb", "-q", "-rA")
    cells = sum(c.cell_type == "code" for c in nbformat.read(ROOT / args[0], as_version=4).cells)
    agg = _pytest(*args, cwd=ROOT)
    agg_alone = _pytest(*args, "--noconftest", cwd=ROOT)
    for proc in (agg, agg_alone):
        outcomes = _outcomes(proc)
        assert len(outcomes) == cells > 10, proc.stdout[-2000:]   # every code cell was reported
        assert set(outcomes.values()) == {"PASSED"}, proc.stdout[-3000:]
        assert "Missing output fields" not in proc.stdout, proc.stdout[-3000:]


def test_conftest_is_what_makes_a_figure_cell_pass_under_agg(tmp_path):
    # a figure drawn through pyplot, with its output stored from a run without MPLBACKEND
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import matplotlib.pyplot as plt\n_ = plt.plot([0, 1, 4])")]
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    NotebookClient(nb, timeout=120, startup_timeout=120, kernel_name="python3").execute(env=env)
    assert any("image/png" in o.get("data", {}) for o in nb.cells[0].outputs)
    nbformat.write(nb, tmp_path / "figure.ipynb")
    shutil.copy2(ROOT / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "pytest.ini").write_text("[pytest]\n")  # this folder is the rootdir, not the project
    args = ("--nbval", "--nbval-current-env", "figure.ipynb")

    without = _pytest(*args, "--noconftest", cwd=tmp_path)
    assert without.returncode == 1 and "Missing output fields" in without.stdout, without.stdout[-2000:]
    with_conftest = _pytest(*args, cwd=tmp_path)
    assert with_conftest.returncode == 0, with_conftest.stdout[-2000:]
