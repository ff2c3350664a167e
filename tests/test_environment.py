"""The test command gives the same result whatever ``MPLBACKEND`` the caller has (``conftest.py``).

With ``MPLBACKEND=Agg`` in the environment a kernel draws no figure, and nbval used to fail every
figure cell ("Missing output fields from running code: {'text/plain'}").  The top-level
``conftest.py`` removes the variable before nbval starts its kernels, and the notebooks select
``%matplotlib inline`` themselves.  These tests run pytest in a subprocess: nbval on notebook 01
without the variable, with ``Agg`` through the README's test command, and with ``Agg`` but
without the conftest, which must give the same outcome cell by cell; and on a small notebook
without ``%matplotlib inline``, with and without the conftest (``--noconftest``), which shows
that the failure is real and that the conftest is what fixes it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def _pytest(*args: str, cwd: Path, backend: str | None = "Agg") -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _outcomes(proc: subprocess.CompletedProcess) -> dict[str, str]:
    """Per-cell outcome from ``-rA``'s summary lines, e.g. ``{"Cell 3": "PASSED"}``."""
    found = re.findall(r"^(PASSED|FAILED|ERROR|SKIPPED) \S+::(Cell \d+)", proc.stdout, re.M)
    return {cell: outcome for outcome, cell in found}


def test_notebook_01_gives_the_same_result_whatever_mplbackend():
    """nbval on notebook 01: without MPLBACKEND, with ``Agg`` through the test command (the
    conftest removes it) and with ``Agg`` without the conftest (the notebook's own
    ``%matplotlib inline``): the same outcome for every cell, and no cell misses its figure.
    (Whether the cells pass is nbval's own test of the notebook, in the same test command.)"""
    args = ("notebooks/01-derivation.ipynb", "-q", "-rA")
    unset = _pytest(*args, cwd=ROOT, backend=None)
    agg = _pytest(*args, cwd=ROOT)
    agg_alone = _pytest(*args, "--noconftest", cwd=ROOT)
    reference = _outcomes(unset)
    assert len(reference) > 10, unset.stdout[-2000:]  # the cells were collected and reported
    assert _outcomes(agg) == reference, agg.stdout[-3000:]
    assert _outcomes(agg_alone) == reference, agg_alone.stdout[-3000:]
    for proc in (unset, agg, agg_alone):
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
