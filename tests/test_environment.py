"""The test command gives the same result whatever ``MPLBACKEND`` the caller has (``conftest.py``).

With ``MPLBACKEND=Agg`` in the environment a kernel draws no figure, and nbval used to fail every
figure cell ("Missing output fields from running code: {'text/plain'}").  The top-level
``conftest.py`` removes the variable before nbval starts its kernels.  These tests run pytest in a
subprocess with the variable set: on the project's notebook 01 through the README's test
command, and on a small notebook without ``%matplotlib inline`` with and without the conftest
(``--noconftest``), which shows that the failure is real and that the conftest is what fixes it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def _pytest(*args: str, cwd: Path, backend: str = "Agg") -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": backend}
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_nbval_on_notebook_01_passes_with_mplbackend_agg():
    proc = _pytest("notebooks/01-derivation.ipynb", "-q", cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert " passed" in proc.stdout and "failed" not in proc.stdout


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
