"""Plots for labkit results: each function takes ``ax=None`` and returns the artists it drew.

Compute first (``labkit.stability_sweep``, ``labkit.simulate``, ...), then draw with these.  They
never call ``plt.show()``.  This is the only layer besides widgets that imports matplotlib, and
it imports pyplot only to make a new figure for a call with ``ax=None`` (:mod:`._figure`).
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> submodule of labkit.plots that defines it
_LAZY = {
    "plot_damping": "stability", "plot_locus": "stability", "plot_damping_map": "stability",
    "plot_time_series": "simulation", "plot_linear_vs_nonlinear": "simulation",
    "plot_top_view": "simulation", "animate_top_view": "animation",
    "plot_min_damping": "control", "plot_control_runs": "control", "plot_robustness": "control",
    "plot_stability_boundaries": "maps", "plot_sensitivities": "maps",
    "car_schematic": "schematics", "trailer_schematic": "schematics", "hitch_schematic": "schematics",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from ._figure import draw_inline_once

        draw_inline_once()  # notebook figures drawn once (figures made with plt.subplots too)
        value = getattr(importlib.import_module(f"labkit.plots.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'labkit.plots' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
