"""labkit/__init__.py: one ``import labkit`` reaches every public module, lazily."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import labkit

PACKAGE = Path(labkit.__file__).resolve().parent
# not part of what a student's ``import labkit`` offers: the instructor tools stay out of the
# release, and __main__ is the command line
NOT_ATTRIBUTES = {"instructor", "__main__"}


def _public_modules() -> set[str]:
    names = {p.stem for p in PACKAGE.glob("*.py")} | {p.name for p in PACKAGE.iterdir()
                                                      if (p / "__init__.py").is_file()}
    return {n for n in names if not n.startswith("_")} - NOT_ATTRIBUTES


def _fresh(code: str) -> str:
    """Run ``code`` in a new interpreter (here, imports by other tests set attributes already)."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          cwd=PACKAGE.parent)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_public_module_is_an_attribute_of_a_plain_import():
    modules = sorted(_public_modules())
    assert {"widgets", "studies"} <= set(modules)
    out = _fresh("import json, labkit; print(json.dumps({n: getattr(labkit, n).__name__ for n in "
                 f"{modules!r}}}))")
    assert json.loads(out) == {n: f"labkit.{n}" for n in modules}


def test_the_readme_spellings_of_the_panels_and_studies_resolve():
    """What the README writes: labkit.widgets.TrailerExplorer / LQRTuner, labkit.studies."""
    out = _fresh("import labkit; w = labkit.widgets; "
                 "print(callable(w.TrailerExplorer), callable(w.LQRTuner), labkit.studies.__name__)")
    assert out.split() == ["True", "True", "labkit.studies"]


def test_import_labkit_alone_loads_neither_widgets_nor_matplotlib():
    out = _fresh("import sys, labkit; print(sorted(m for m in ('labkit.widgets', 'ipywidgets', "
                 "'matplotlib', 'labkit.studies') if m in sys.modules))")
    assert out.strip() == "[]"


def test_the_plots_and_widgets_leave_pyplot_unloaded_until_a_new_figure_is_asked_for():
    """pyplot settles the backend when imported: every plot function and both panels load
    without it, and the first plot with ``ax=None`` loads it (so the notebook shows it)."""
    out = _fresh("import sys, labkit, labkit.plots as P, labkit.widgets as W\n"
                 "[getattr(P, n) for n in P.__all__]; W.TrailerExplorer, W.LQRTuner\n"
                 "print('matplotlib.pyplot' in sys.modules)\n"
                 "from tests import reference; m = reference.model()\n"
                 "P.plot_damping(labkit.stability_sweep(m, labkit.load_params(), [10.0, 20.0]))\n"
                 "print('matplotlib.pyplot' in sys.modules)")
    assert out.split() == ["False", "True"]


def test_dir_lists_the_modules_for_tab_completion():
    assert _public_modules() <= set(dir(labkit))
