"""New figures for the plot functions: pyplot is imported only when one is asked for.

Importing pyplot settles matplotlib's backend (and in IPython installs its display hooks), so the
plot modules do not import it at module level: importing :mod:`labkit.plots` leaves the backend
as the caller set it, and code that draws on axes it made itself (a widget's own
:class:`~matplotlib.figure.Figure`, a test on Agg) never loads pyplot at all.  A plot function
called with ``ax=None`` (or ``axes=None``) makes its figure here, through pyplot, so that
notebooks show it as usual.

Figures drawn once (:func:`draw_inline_once`).  With the inline backend a notebook figure used to
be drawn three times after its cell: by pyplot's post-execute hook (a full draw that nothing
shows), by the PNG formatter to measure it (``bbox_inches="tight"``, with the layout engine run
again) and once more to save it.  In IPython with the inline backend and its default settings,
the first use of :mod:`labkit.plots` (and every figure made here) (1) lets the inline backend
show and close the figures before pyplot's hook would draw them, and (2) gives figures with a
layout engine (``layout="constrained"``) a PNG formatter that lays them out once, measures the
same tight box the inline backend would (the same pixel size) and saves them with that box and
the layout kept.  Any other set-up (another backend, the user's own ``print_figure_kwargs``,
``close_figures=False``) is left exactly as it is.
"""

from __future__ import annotations

import functools
import numbers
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
    _png_formatter_once(shell)
    return True


def _png_formatter_once(shell: Any) -> None:
    from IPython.core import pylabtools
    from matplotlib.figure import Figure

    formatter = shell.display_formatter.formatters["image/png"]
    try:
        current = formatter.lookup_by_type(Figure)
    except KeyError:
        return
    if getattr(current, "_labkit_once", False):
        return
    if not (isinstance(current, functools.partial) and current.func is pylabtools.print_figure
            and not current.args and current.keywords.get("fmt") == "png"
            and set(current.keywords) <= {"fmt", "base64", "bbox_inches"}
            and current.keywords.get("bbox_inches", "tight") == "tight"):
        return  # the user's own settings (or retina, jpeg, ...): left as they are

    def png_once(fig: Any) -> Any:
        return _print_png_once(fig, current)

    png_once._labkit_once = True  # type: ignore[attr-defined]
    formatter.for_type(Figure, png_once)


def _print_png_once(fig: Any, original: Any) -> Any:
    """``original(fig)`` (IPython's tight PNG), with the layout engine run once instead of twice."""
    import matplotlib as mpl

    engine = fig.get_layout_engine()
    pad = mpl.rcParams["savefig.pad_inches"]
    if (engine is None or not (fig.axes or fig.lines) or not isinstance(pad, numbers.Real)
            or mpl.rcParams["figure.autolayout"] or mpl.rcParams["figure.constrained_layout.use"]
            or mpl.rcParams["savefig.bbox"] not in (None, "standard")):
        return original(fig)
    fig.draw_without_rendering()  # the layout, once, and the text where it will be drawn
    box = fig.get_tightbbox().padded(pad)  # what bbox_inches="tight" measures [in]
    fig.set_layout_engine(None)  # kept as laid out: saving would lay it out (and draw it) again
    try:
        return original.func(fig, **{**original.keywords, "bbox_inches": box})
    finally:
        fig.set_layout_engine(engine)
