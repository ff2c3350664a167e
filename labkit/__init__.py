"""labkit: the car–trailer stability lab (TSFS02 computer exercise 5) in Python.

Layers, importing one way only: :mod:`labkit.params` (Table 1) → :mod:`labkit.symbols`
(notation) → numeric core (:mod:`labkit.linear_model`, :mod:`labkit.stability`,
:mod:`labkit.simulation`, :mod:`labkit.lqr`) → :mod:`labkit.checks` and :mod:`labkit.plots`.  The
core never imports matplotlib or ipywidgets.  Names are loaded on first use, so ``import labkit`` stays fast.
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
}
_SUBMODULES = {"symbols", "params", "linear_model", "stability", "simulation", "manoeuvres", "plots",
               "checks", "course", "notation", "lqr", "performance"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"labkit.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"labkit.{name}")
    raise AttributeError(f"module 'labkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES)
