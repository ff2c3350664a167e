"""New figures for the plot functions: pyplot is imported only when one is asked for.

Importing pyplot settles matplotlib's backend (and in IPython installs its display hooks), so the
plot modules do not import it at module level: importing :mod:`labkit.plots` leaves the backend
as the caller set it, and code that draws on axes it made itself (a widget's own
:class:`~matplotlib.figure.Figure`, a test on Agg) never loads pyplot at all.  A plot function
called with ``ax=None`` (or ``axes=None``) makes its figure here, through pyplot, so that
notebooks show it as usual.

Figures drawn for their PNG only (:func:`draw_inline_once`).  With the inline backend a notebook
figure used to be drawn three times after its cell: first by pyplot's post-execute hook (a full
draw, layout and pixels, that nothing ever shows: the inline backend's own hook then shows the
figure and closes it), then by the PNG formatter, once without rendering to lay it out and
measure its tight box (``bbox_inches="tight"``) and once to save it.  In IPython with the inline
backend closing figures after each cell (its default), the first use of :mod:`labkit.plots` (and
every figure made here) moves the inline backend's hook before pyplot's, so figures are shown and
closed first and pyplot's hook finds none left to draw.  The PNG is made exactly as before (the
same settings, box and pixels).  Any other set-up (another backend, ``close_figures=False``) is
left as it is.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["subplots", "draw_inline_once"]


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """:func:`matplotlib.pyplot.subplots`, with pyplot imported at the first call."""
    import matplotlib.pyplot as plt

    draw_inline_once()
    return plt.subplots(*args, **kwargs)


def draw_inline_once() -> bool:
    """Make the inline backend of the running IPython draw each figure once (see the module
    docstring); return whether it is set up so.  Does nothing outside IPython, before
    ``%matplotlib inline``, or when the set-up is not the inline backend's default."""
    if "IPython" not in sys.modules or "matplotlib_inline.backend_inline" not in sys.modules:
        return False  # no inline backend in use: nothing to import, nothing to change
    from IPython import get_ipython

    shell = get_ipython()
    if shell is None:
        return False
    from matplotlib_inline.backend_inline import InlineBackend, flush_figures

    callbacks = shell.events.callbacks.get("post_execute", [])
    if flush_figures not in callbacks or not InlineBackend.instance().close_figures:
        return False
    pyplot = sys.modules.get("matplotlib.pyplot")
    draw_all = getattr(pyplot, "_draw_all_if_interactive", None)
    if draw_all in callbacks and callbacks.index(draw_all) < callbacks.index(flush_figures):
        # shown and closed first, so pyplot's hook finds no figure left to draw in vain
        callbacks.remove(flush_figures)
        callbacks.insert(callbacks.index(draw_all), flush_figures)
    return True
