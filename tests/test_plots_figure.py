"""Notebook figures drawn only for their PNG (labkit/plots/_figure.py): with the inline backend, a
figure is no longer drawn by pyplot's post-execute hook before the inline backend shows it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from labkit.plots import _figure

ROOT = Path(__file__).resolve().parent.parent


def test_nothing_changes_outside_ipython():
    assert _figure.draw_inline_once() is False


_SHELL = textwrap.dedent("""
    import sys
    from IPython.core.interactiveshell import InteractiveShell
    from matplotlib.figure import Figure

    class Shell(InteractiveShell):
        def enable_gui(self, gui=None):
            pass

    shell = Shell.instance()
    shell.run_cell("%matplotlib inline")
    {before}
    draws = []
    plain = Figure.draw
    def counted(self, renderer):
        draws.append(1)
        return plain(self, renderer)
    Figure.draw = counted
    shown = []
    shell.display_pub.publish = lambda data, **kw: shown.append(sorted(data))
    result = shell.run_cell("from labkit import plots\\n"
                            "import labkit.plots._figure as F\\n"
                            "fig, ax = F.subplots(figsize=(4, 3), layout='constrained')\\n"
                            "_ = ax.plot([0, 1], [1, 0])")
    assert result.success, result
    print(len(draws), shown)
""")


def _run_shell(before: str = "") -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("MPLBACKEND", None)
    out = subprocess.run([sys.executable, "-c", _SHELL.format(before=before)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_inline_figure_drawn_only_for_its_png():
    # the tight PNG: one draw without rendering (layout, box) and one to save; before, pyplot's
    # post-execute hook drew the figure a first time, for nothing (3 draws)
    assert _run_shell() == "2 [['image/png', 'text/plain']]"


def test_inline_backend_keeping_figures_is_left_alone():
    # close_figures=False: figures stay open after the cell, pyplot's hook is left where it was
    kept = "from matplotlib_inline.backend_inline import InlineBackend\n" \
           "InlineBackend.instance().close_figures = False"
    assert _run_shell(kept) == "3 [['image/png', 'text/plain']]"
