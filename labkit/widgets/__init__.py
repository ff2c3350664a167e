"""Live panels for the notebooks: sliders over the numeric core, a figure updated in place.

A panel is a thin adapter between sliders and the numeric core: it holds no physics.  It owns
ipywidgets sliders, one :class:`matplotlib.figure.Figure` built once (not through pyplot, so the
panel draws the same whatever ``MPLBACKEND`` or ``%matplotlib`` mode is active), and a few HTML
boxes.  When a slider moves, the panel asks the core for new numbers, moves its artists
(``set_data``, ``set_offsets``, text) and renders the figure with Agg into an
:class:`ipywidgets.Image` as a PNG.  Every update can be driven and
checked without a browser: set a slider's ``.value``, read the panel's state.

* :mod:`labkit.widgets.panel`: the engine (:class:`Panel`: coalescing, errors shown, blitting,
  the static picture, CSS classes) and the sliders (:class:`FloatSlider`,
  :class:`FloatLogSlider`) that clamp or refuse values set from code with a note.
* :mod:`labkit.widgets.trailer_explorer`: :class:`TrailerExplorer` (notebook 04) moves the
  trailer's centre of mass and scales its mass.
* :mod:`labkit.widgets.lqr_tuner`: :class:`LQRTuner` (notebook 05) tunes the LQR weights.
"""

from __future__ import annotations

from .lqr_tuner import LQRTuner
from .panel import DPI as DPI  # the panels' resolution, labkit.widgets.DPI as before
from .panel import FloatLogSlider, FloatSlider, Panel
from .trailer_explorer import TrailerExplorer

__all__ = ["Panel", "FloatSlider", "FloatLogSlider", "TrailerExplorer", "LQRTuner"]
