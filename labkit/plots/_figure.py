"""New figures for the plot functions: pyplot is imported only when one is asked for.

Importing pyplot settles matplotlib's backend (and in IPython installs its display hooks), so the
plot modules do not import it at module level: importing :mod:`labkit.plots` leaves the backend
as the caller set it, and code that draws on axes it made itself (a widget's own
:class:`~matplotlib.figure.Figure`, a test on Agg) never loads pyplot at all.  A plot function
called with ``ax=None`` (or ``axes=None``) makes its figure here, through pyplot, so that
notebooks show it as usual.
"""

from __future__ import annotations

from typing import Any

__all__ = ["subplots"]


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """:func:`matplotlib.pyplot.subplots`, with pyplot imported at the first call."""
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)
