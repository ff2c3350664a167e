"""Argument checks shared by the plot functions: a wrong axes or data object is refused up front.

Without them a string as ``ax`` or ``None`` as the sweep fails deep inside matplotlib or numpy
(``AttributeError: 'str' object has no attribute 'plot'``) with no word of which argument of
which function was wrong.  :func:`checked` wraps a plot function and, before it runs, checks the
named arguments: a ``TypeError`` names the function, the argument, what it must be and what it
got.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

from .._validate import describe

__all__ = ["checked", "AXES", "AXES_OR_GRID"]

#: an argument that must be None or one matplotlib Axes
AXES = "axes"
#: None, one Axes, or a sequence / array of Axes (a grid of panels)
AXES_OR_GRID = "axes or grid"


def _is_axes(value: Any) -> bool:
    from matplotlib.axes import Axes

    return isinstance(value, Axes)


def _grid_ok(value: Any) -> bool:
    import numpy as np

    if _is_axes(value):
        return True
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        return False
    try:
        items = np.asarray(value, dtype=object).ravel().tolist()
    except Exception:  # noqa: BLE001 - anything that is not an array of axes is refused
        return False
    return bool(items) and all(_is_axes(a) for a in items)


def _check(func: str, name: str, value: Any, rule: Any) -> None:
    if rule == AXES:
        if value is None or _is_axes(value):
            return
        raise TypeError(f"{func}: {name} must be a matplotlib Axes (or None for a new figure), "
                        f"got {type(value).__name__} {describe(value, 40)}")
    if rule == AXES_OR_GRID:
        if value is None or _grid_ok(value):
            return
        raise TypeError(f"{func}: {name} must be a matplotlib Axes or an array of Axes (or None "
                        f"for a new figure), got {type(value).__name__} {describe(value, 40)}")
    types, what, optional, each = rule
    if value is None and optional:
        return
    if each:
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
            raise TypeError(f"{func}: {name} must be {what}, got {type(value).__name__} "
                            f"{describe(value, 40)}")
        for k, item in enumerate(value):
            if not isinstance(item, types):
                raise TypeError(f"{func}: {name}[{k}] must be {what.removeprefix('a list of ')}, "
                                f"got {type(item).__name__} {describe(item, 40)}")
        return
    if not isinstance(value, types):
        raise TypeError(f"{func}: {name} must be {what}, got {type(value).__name__} "
                        f"{describe(value, 40)}")


def kind(types: type | tuple[type, ...], what: str, *, optional: bool = False) -> tuple:
    """A rule for :func:`checked`: an instance of ``types`` (described as ``what``)."""
    return (types, what, optional, False)


def each(types: type | tuple[type, ...], what: str, *, optional: bool = False) -> tuple:
    """A rule for :func:`checked`: a list (or tuple) of instances of ``types``."""
    return (types, what, optional, True)


def checked(**rules: Any) -> Callable[[Callable], Callable]:
    """Check the named arguments of the decorated plot function before it runs."""
    def wrap(fn: Callable) -> Callable:
        signature = inspect.signature(fn)

        @functools.wraps(fn)
        def call(*args: Any, **kwargs: Any) -> Any:
            try:
                bound = signature.bind(*args, **kwargs)
            except TypeError as exc:
                raise TypeError(f"{fn.__name__}: {exc}") from None
            for name, rule in rules.items():
                if name in bound.arguments:
                    _check(fn.__name__, name, bound.arguments[name], rule)
            return fn(*args, **kwargs)
        return call
    return wrap
