"""labkit: the car–trailer stability lab (TSFS02 computer exercise 5) in Python.

Layers, importing one way only (each from the ones before it):

1. :mod:`labkit.params` (Table 1, and :mod:`labkit.variants`, each student's own variant of it)
   → :mod:`labkit.symbols` (the notation, tabled by :mod:`labkit.notation`);
2. the numeric core: :mod:`labkit.linear_model`, :mod:`labkit.stability`,
   :mod:`labkit.simulation` (steering inputs in :mod:`labkit.manoeuvres`), :mod:`labkit.studies`,
   :mod:`labkit.lqr` (its Riccati solver :mod:`labkit.riccati`) and :mod:`labkit.performance`;
3. :mod:`labkit.checks` (the notebooks' checks), :mod:`labkit.saved_work` (the student's work
   saved between notebooks), :mod:`labkit.handin` (answers handed to the grader) and
   :mod:`labkit.plots`;
4. :mod:`labkit.widgets`.

:mod:`labkit.errors` holds the set-up error every layer may raise.  The core never imports
matplotlib or ipywidgets.  Names are loaded on first use, so ``import labkit`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it (imported on first access)
_LAZY = {
    "Params": "params", "ParamsError": "params", "load_params": "params",
    "LinearModel": "linear_model", "ModelError": "linear_model", "ModelFileError": "linear_model",
    "StabilitySweep": "stability", "CriticalSpeed": "stability", "DampingMap": "stability",
    "stability_sweep": "stability", "critical_speed": "stability", "damping_map": "stability",
    "damping_ratio": "stability", "track_modes": "stability",
    "simulate": "simulation", "nonlinear_rhs": "simulation", "SimulationResult": "simulation",
    "course_sine_steer": "simulation", "step_steer": "simulation", "lane_change": "simulation",
    "simulate_linear": "simulation", "sine_steer": "simulation",
    "LabSetupError": "errors",
    "my_variant": "variants",
}
# every public module and subpackage, so ``labkit.widgets.LQRTuner(...)`` works after a plain
# ``import labkit`` (tests/test_package.py compares this set with the files of the package)
_SUBMODULES = {"symbols", "params", "linear_model", "stability", "simulation", "manoeuvres", "plots",
               "checks", "saved_work", "notation", "errors", "lqr", "performance", "studies", "widgets",
               "handin", "variants", "riccati"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(_import(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return _import(name)
    raise AttributeError(f"module 'labkit' has no attribute {name!r}")


def _import(module: str) -> Any:
    """Import ``labkit.<module>``; a missing dependency is a set-up problem, not an answer's."""
    try:
        return importlib.import_module(f"labkit.{module}")
    except ImportError as exc:
        missing = exc.name or ""
        if not missing:
            raise
        import sys

        from .errors import LabSetupError

        what = "a part of labkit that is missing from this installation" \
            if missing.startswith("labkit") else "a package labkit depends on"
        raise LabSetupError(
            f"labkit.{module} cannot be imported: {missing!r} ({what}) cannot be imported by this "
            f"Python ({sys.executable}); install labkit with its dependencies (see "
            "environment.md)") from exc


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES)
