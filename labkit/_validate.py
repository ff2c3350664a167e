"""Argument validation for the whole package: one helper per kind of argument, one kind of message.

Public functions check their arguments where they enter, with these helpers, so that a bad value
gives an error that names the argument, shows the value (cut short) and says what is accepted —
never a traceback from deep inside numpy, sympy or yaml, and never a silently wrong answer.

Every helper takes the exception class to raise as ``error=``, so each module keeps the error
types its callers rely on (``ParamsError``, ``LQRError``, ``ModelFileError``, plain
``ValueError`` ...).  Messages have one shape: ``"<name> must be <what is accepted>, got <value>"``.

The limits that hold everywhere are here too: :data:`SPEED_RANGE` is the one range of forward
speeds every speed argument accepts (the exact critical-speed methods scale their polynomials by
the highest speed, and overflow or lose their accuracy beyond it; at speeds far below it the
``1/vx`` terms of the model swamp the eigenvalue solver).

Costs: one rule for every grid, sweep and batch.  A public function that repeats work over
something the user sized (speeds, parameter values, designs, problems, integrator steps, output
points, frames) counts that work before it starts and calls :func:`at_most` with a limit that is
a documented module constant (``MAX_...``, with what one unit costs); the limits are set so
that the largest allowed call takes seconds, never minutes, on a busy core.  Every refusal has
one shape: what was asked and how much work it is, the number allowed and the constant that
sets it, and the remedy::

    damping_map: 2000 values × 2000 speeds is 4000000 eigenvalue problems (about 5 µs each):
    that is more than the 1000000 allowed (labkit.stability.MAX_MAP_POINTS); use fewer ...

The limits: :data:`MAX_SPEEDS` (any sweep over speeds), ``stability.MAX_MAP_POINTS``
(:func:`~labkit.damping_map`, and the eigenvalue problems of ``performance.robustness_map``),
``studies.MAX_VALUES`` (``stability_boundaries``), ``lqr.MAX_SCHEDULED_SPEEDS`` (a scheduled
``closed_loop_sweep``), ``riccati.MAX_BATCH`` (``lqr_batch``), ``performance.MAX_CLOSED_LOOPS``
(``robustness_map``), ``simulation.MAX_INTEGRATOR_STEPS`` and ``simulation.MAX_OUTPUT_POINTS``
(``simulate``), ``plots.animation.MAX_FRAMES`` and ``MAX_FRAME_PIXELS``
(``animate_top_view``), ``widgets.panel.MAX_PANEL_SPEEDS``, ``widgets.panel.MAX_RENDER_DPI``
and ``widgets.lqr_tuner.MAX_RUN_SECONDS`` / ``MAX_RUN_POINTS`` (the panels, which redo their
work on every slider move).  ``critical_speed_sensitivities`` needs no
limit of its own: its names are at most the twelve of Table 1 (25 critical-speed searches).

Helpers
-------
:func:`real`, :func:`positive`, :func:`in_range`, :func:`road_speed`
    one real number (a 0-d array or a numpy scalar counts as one);
:func:`real_array`, :func:`speeds`
    arrays of numbers, of speeds (sorted, unique, non-empty ... as asked);
:func:`interval`
    a pair ``(low, high)`` with ``low < high``;
:func:`choice`, :func:`names`, :func:`suggestion`
    one name, or a list of names, from a fixed set (with "did you mean");
:func:`instance`
    an object of a given type;
:func:`at_most`
    a count (of points, steps, designs ...) within a cost limit, with advice;
:func:`read_text_file`
    the text of a regular file of bounded size (a FIFO or a device is refused, never read);
:func:`read_json_file`
    the JSON document of a file labkit wrote or ships, with advice when it cannot be read;
:func:`absent`
    nothing at all at a path (an optional file whose absence means something).
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SPEED_RANGE", "MAX_SPEEDS", "describe", "real", "positive", "in_range", "road_speed",
           "real_array", "speeds", "interval", "choice", "names", "suggestion", "instance",
           "at_most", "read_text_file", "read_json_file", "absent"]

#: forward speeds accepted by every speed argument [m/s]: from the nonlinear simulation's
#: low-speed stop (1 mm/s) to far above any road speed (the polynomial methods hold to here)
SPEED_RANGE = (1e-3, 1e4)
#: most speeds one sweep may hold (1e6 4 × 4 matrices are 128 MB; the eigenvalues take seconds)
MAX_SPEEDS = 1_000_000


def describe(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a message never grows with the input)."""
    if isinstance(value, np.ndarray) and value.size > 8:
        return f"an array of shape {value.shape}"
    if isinstance(value, (list, tuple, dict, set)) and len(value) > 8:
        return f"a {type(value).__name__} of {len(value)} items"
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a repr that fails must not hide the real message
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def real(value: Any, name: str, *, unit: str = "", what: str = "a real number",
         error: type[Exception] = ValueError) -> float:
    """One finite real number as a float (an int, a float, a numpy scalar or a 0-d array).

    Refused, naming ``name``: None, True/False, text, complex numbers with an imaginary part,
    arrays of more than one value, numbers too large for a float, NaN and infinities.
    """
    shown = describe(value)
    if isinstance(value, np.ndarray):
        if value.ndim != 0:
            raise error(f"{name} must be {what}{_in(unit)} (one value), got an array of shape "
                        f"{value.shape}")
        value = value.item()   # a 0-d array is judged as the one value it holds
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{name} must be {what}{_in(unit)}, got {shown} (True/False is not a number "
                    "here)")
    if value is None or isinstance(value, (str, bytes)):
        raise error(f"{name} must be {what}{_in(unit)}, got {shown}")
    if isinstance(value, (complex, np.complexfloating)):
        # float() of a numpy complex scalar would drop the imaginary part with only a warning
        if value.imag != 0:
            raise error(f"{name} must be real, got the complex number {shown}")
        value = value.real
    try:
        number = float(value)
    except OverflowError:
        raise error(f"{name} must be finite, got a number too large for a float") from None
    except (TypeError, ValueError):
        raise error(f"{name} must be {what}{_in(unit)}, got {type(value).__name__} {shown}") \
            from None
    if not math.isfinite(number):
        raise error(f"{name} must be finite, got {number}")
    return number


def _in(unit: str) -> str:
    return f" in {unit}" if unit else ""


def positive(value: Any, name: str, *, unit: str = "", error: type[Exception] = ValueError) -> float:
    """One finite number > 0 (as :func:`real`)."""
    number = real(value, name, unit=unit, what="a positive number", error=error)
    if not number > 0:
        raise error(f"{name} must be positive{_paren(unit)}, got {number:g}")
    return number


def _paren(unit: str) -> str:
    return f" ({unit})" if unit else ""


def in_range(value: Any, name: str, low: float, high: float, *, unit: str = "",
             low_open: bool = False, high_open: bool = False,
             error: type[Exception] = ValueError) -> float:
    """One finite number in ``[low, high]`` (``(`` / ``)`` where ``low_open`` / ``high_open``)."""
    number = real(value, name, unit=unit, error=error)
    too_low = number <= low if low_open else number < low
    too_high = number >= high if high_open else number > high
    if too_low or too_high:
        raise error(f"{name} must be {_range_text(low, high, unit, low_open, high_open)}, got "
                    f"{number:g}")
    return number


def _range_text(low: float, high: float, unit: str, low_open: bool, high_open: bool) -> str:
    lo = "above" if low_open else "at least"
    hi = "below" if high_open else "at most"
    return f"{lo} {low:g} and {hi} {high:g}{_unit(unit)}"


def road_speed(value: Any, name: str, *, error: type[Exception] = ValueError) -> float:
    """One forward speed in :data:`SPEED_RANGE` [m/s]."""
    lo, hi = SPEED_RANGE
    number = real(value, name, unit="m/s", what="a speed", error=error)
    if not lo <= number <= hi:
        raise error(f"{name} must be a positive, finite speed in m/s, from {lo:g} to {hi:g} m/s "
                    f"(a road speed: the methods of labkit are exact in that range), got {number:g}")
    return number


def real_array(value: Any, name: str, *, ndim: int | None = None,
               shape: tuple[int | None, ...] | None = None, finite: bool = True,
               min_size: int = 0, max_size: int | None = None, what: str = "an array of numbers",
               error: type[Exception] = ValueError) -> np.ndarray:
    """An array of real numbers as floats.

    Parameters
    ----------
    what
        What messages say is expected (e.g. ``"a number or an array of numbers"``).
    ndim, shape
        Required number of dimensions, or shape (``None`` entries match any length); a scalar
        is taken as a 1-D array of one value when ``ndim == 1``.
    finite
        Refuse NaN and infinities (naming the first such entry).
    min_size, max_size
        Bounds on the number of values.
    """
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise error(f"{name} must be {what}, got {describe(value)}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be {what} (a list or numpy array of equal-length "
                    f"rows), got {type(value).__name__} {describe(value)}") from None
    if arr.dtype.kind == "O" and all(isinstance(x, numbers.Number) and not isinstance(x, bool)
                                     for x in arr.flat):
        arr = _numbers_of(arr, name, error)   # e.g. a Python int beyond any float among floats
    if arr.dtype == bool or arr.dtype.kind not in "iufc":
        raise error(f"{name} must be {what}, got {type(value).__name__} {describe(value)}")
    if arr.dtype.kind == "c":
        imag = np.abs(arr.imag)
        if np.any(imag != 0):
            raise error(f"{name} must be real, got complex entries (largest |imaginary part| "
                        f"{imag.max():.3g}); take .real if the imaginary parts are roundoff")
        arr = arr.real
    arr = arr.astype(float)
    if ndim == 1 and arr.ndim == 0:
        arr = arr.reshape(1)
    if ndim is not None and arr.ndim != ndim:
        raise error(f"{name} must be a {ndim}-D array, got shape {arr.shape}")
    if shape is not None and (arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape, strict=True))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + \
            ("," if len(shape) == 1 else "") + ")"
        raise error(f"{name} must have shape {want}, got shape {arr.shape}")
    if arr.size < min_size:
        raise error(f"{name} must hold at least {min_size} value{'s' if min_size > 1 else ''}, "
                    f"got {arr.size}")
    if max_size is not None and arr.size > max_size:
        raise error(f"{name} holds {arr.size} values; at most {max_size} are allowed")
    if finite:
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        if bad.size:
            k = int(bad[0])
            where = f"{name}[{k}]" if arr.ndim == 1 else f"an entry of {name}"
            raise error(f"{name} must be finite: {where} is {arr.ravel()[k]}")
    return arr


def _numbers_of(arr: np.ndarray, name: str, error: type[Exception]) -> np.ndarray:
    """An object array of numbers as a float or complex array (complex only where one is)."""
    kind = complex if any(not isinstance(x, numbers.Real) for x in arr.flat) else float
    try:
        return arr.astype(kind)
    except OverflowError:
        raise error(f"{name} must be finite, got a number too large for a float") from None
    except (TypeError, ValueError):   # a number type numpy cannot convert
        return arr


def speeds(value: Any, name: str, *, order: str = "any", unique: bool = False, min_size: int = 1,
           max_size: int = MAX_SPEEDS, limit_name: str = "", advice: str = "",
           error: type[Exception] = ValueError) -> np.ndarray:
    """A 1-D array of forward speeds, each in :data:`SPEED_RANGE` [m/s].

    Parameters
    ----------
    order : {"any", "increasing", "sort"}
        ``"any"``: as given; ``"increasing"``: refused unless strictly increasing; ``"sort"``:
        sorted (a plot's speeds given from high to low describe the same plot).
    unique : bool
        Drop repeated speeds (with ``order="sort"``).
    min_size, max_size : int
        Bounds on the number of speeds (``max_size`` before dropping repeats, as a cost limit:
        :func:`at_most`, naming ``limit_name``, the constant that sets a ``max_size`` of the
        caller's, with ``advice``; :data:`MAX_SPEEDS` by default).
    """
    if order not in ("any", "increasing", "sort"):
        raise ValueError(f"order must be 'any', 'increasing' or 'sort', got {order!r}")
    arr = real_array(value, name, ndim=1, finite=False, error=error)
    if max_size == MAX_SPEEDS and not limit_name:
        limit_name = "labkit._validate.MAX_SPEEDS"
    at_most(arr.size, max_size, f"{name} holds {arr.size} speeds (one eigenvalue problem or more "
            "each)", advice or f"use fewer {name} (100 to 1000 draw a smooth curve)",
            limit_name=limit_name, error=error)
    lo, hi = SPEED_RANGE
    bad = np.flatnonzero(~((arr >= lo) & (arr <= hi)))
    if bad.size:
        k = int(bad[0])
        raise error(f"{name} must be a positive, finite speed in m/s each, from {lo:g} to {hi:g} "
                    f"m/s (road speeds: the methods of labkit are exact in that range); "
                    f"{name}[{k}] is {arr[k]:g}")
    if order == "increasing" and np.any(np.diff(arr) <= 0):
        k = int(np.flatnonzero(np.diff(arr) <= 0)[0])
        raise error(f"{name} must increase from one speed to the next; {name}[{k}] = {arr[k]:g} "
                    f"is followed by {arr[k + 1]:g}")
    if order == "sort":
        arr = np.unique(arr) if unique else np.sort(arr)
    elif unique:
        arr = arr[np.sort(np.unique(arr, return_index=True)[1])]
    if arr.size < min_size:
        some = f"at least {min_size} different speeds" if unique and min_size > 1 else \
            f"at least {min_size} speed{'s' if min_size > 1 else ''}"
        raise error(f"{name} must hold {some} [m/s], got {arr.size}")
    return arr


def interval(value: Any, name: str, *, unit: str = "", error: type[Exception] = ValueError
             ) -> tuple[float, float]:
    """A pair ``(low, high)`` of finite numbers with ``low < high``."""
    try:
        low, high = value
    except (TypeError, ValueError):
        raise error(f"{name} must be a pair (low, high){_paren(unit)}, got {describe(value)}") \
            from None
    low = real(low, f"{name}[0]", unit=unit, error=error)
    high = real(high, f"{name}[1]", unit=unit, error=error)
    if not low < high:
        raise error(f"{name} must be a pair (low, high) with low < high{_paren(unit)}, got "
                    f"({low:g}, {high:g})")
    return low, high


def suggestion(value: Any, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the nearest of ``choices`` (case first), or ``""``."""
    choices = list(choices)
    if not isinstance(value, str):
        return ""
    lowered = {c.lower(): c for c in choices}
    if value.lower() in lowered:
        return f"; did you mean {lowered[value.lower()]!r}? (names are case-sensitive)"
    near = difflib.get_close_matches(value, choices, n=1, cutoff=0.5)
    return f"; did you mean {near[0]!r}?" if near else ""


def choice(value: Any, name: str, choices: Iterable[str], *,
           error: type[Exception] = ValueError) -> str:
    """One of a fixed set of names (the nearest one is suggested)."""
    choices = list(choices)
    if isinstance(value, str) and value in choices:
        return value
    listed = ", ".join(repr(c) for c in choices)
    raise error(f"{name} must be one of {listed}, got {describe(value)}{suggestion(value, choices)}")


def names(value: Any, name: str, choices: Iterable[str], *,
          error: type[Exception] = ValueError) -> tuple[str, ...]:
    """A non-empty list of names from ``choices``; one name given as text is a list of one."""
    choices = list(choices)
    if isinstance(value, str):
        value = [value]
    try:
        items = list(value)
    except TypeError:
        raise error(f"{name} must be a list of names from {', '.join(choices)}, got "
                    f"{describe(value)}") from None
    if not items:
        raise error(f"{name} must hold at least one name (from {', '.join(choices)}), got none")
    for k, item in enumerate(items):
        if not isinstance(item, str) or item not in choices:
            raise error(f"{name}[{k}] must be one of {', '.join(choices)}, got "
                        f"{describe(item)}{suggestion(item, choices)}")
    if len(set(items)) != len(items):
        twice = next(n for n in items if items.count(n) > 1)
        raise error(f"{name} holds {twice!r} more than once")
    return tuple(items)


def instance(value: Any, name: str, cls: type | tuple[type, ...], what: str, *,
             error: type[Exception] = TypeError) -> Any:
    """``value`` if it is an instance of ``cls``; else ``error`` saying ``what`` is expected."""
    if not isinstance(value, cls):
        raise error(f"{name} must be {what}, got {type(value).__name__} {describe(value, 40)}")
    return value


def at_most(count: float, limit: float, what: str, advice: str, *, limit_name: str = "",
            error: type[Exception] = ValueError) -> None:
    """Refuse work whose size ``count`` is above ``limit`` before it starts (the costs rule above).

    ``what`` says what was asked, how much work that is and what one unit costs (e.g.
    ``"simulate: t_end = 1e+05 s ... needs at least 5e+05 integrator steps (about 10-20 µs
    each)"``); ``limit_name`` names the module constant that sets ``limit`` (e.g.
    ``"labkit.stability.MAX_MAP_POINTS"``); ``advice`` says how to stay within it.  The message
    is ``"<what>: that is more than the <limit> allowed (<limit_name>); <advice>"``.
    """
    if count > limit:
        shown = f"{int(limit)}" if float(limit).is_integer() else f"{limit:g}"
        where = f" ({limit_name})" if limit_name else ""
        raise error(f"{what}: that is more than the {shown} allowed{where}; {advice}")


def read_text_file(path: Any, *, what: str, max_bytes: int, error: type[Exception],
                   missing: str = "no such file") -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` bytes.

    A FIFO, a device (``/dev/zero``), a socket or a folder is refused before it is opened for
    reading (reading it could block for ever or never end); the size is checked on the open file
    and at most ``max_bytes + 1`` bytes are read, so a file that grows cannot make reading long.
    Every problem raises ``error`` with the path.
    """
    if isinstance(path, bytes) or not isinstance(path, (str, Path)) and not hasattr(path, "__fspath__"):
        raise error(f"the path of the {what} must be a file name (str or Path), got "
                    f"{type(path).__name__} {describe(path)}")
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise error(f"{path}: {missing}") from None
    except (OSError, ValueError) as exc:   # ValueError: a NUL character in the name
        raise error(f"{path}: cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    _regular(path, info.st_mode, what, error)
    try:
        # O_NONBLOCK: should the path become a FIFO between stat and open, opening does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as handle:
        info = os.fstat(handle.fileno())
        _regular(path, info.st_mode, what, error)
        if info.st_size > max_bytes:
            raise error(f"{path}: {info.st_size} bytes is far too large for a {what} (at most "
                        f"{max_bytes} bytes); is it the right file?")
        try:
            data = handle.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise error(f"{path}: more than {max_bytes} bytes is far too large for a {what}; is it "
                    "the right file?")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot be read as UTF-8 text ({exc.reason} at byte {exc.start}); "
                    f"a {what} is a text file") from None


def read_json_file(path: Path, *, what: str, advice: str, error: type[Exception],
                   max_bytes: int = 64 * 2 ** 20) -> Any:
    """The JSON document of a file labkit wrote or ships (a package data file, a course's state).

    Read with :func:`read_text_file` (a regular file of at most ``max_bytes`` bytes: a FIFO, a
    device or a folder is refused without reading).  A file that is missing, unreadable, not a
    regular file, too large, not UTF-8 or not JSON raises ``error`` naming ``what``, the path and
    the cause, followed by ``advice`` (how to make the file again).
    """
    try:
        text = read_text_file(path, what=what.removeprefix("the "), max_bytes=max_bytes,
                              error=_ReadError)
        return json.loads(text)
    except _ReadError as exc:
        cause = str(exc).removeprefix(f"{Path(path)}: ")
        raise error(f"{what} {path} cannot be read ({cause}); {advice}") from None
    except ValueError as exc:   # JSONDecodeError
        raise error(f"{what} {path} cannot be read ({exc}); {advice}") from None


def absent(path: Path) -> bool:
    """True only when nothing at all is at ``path`` (not even a link to nowhere).

    For optional files whose absence means something (no variants, no course seed): a FIFO, a
    folder, a device or a dangling link there is not "absent" and must go to the reader, which
    refuses it with a message naming the path.
    """
    try:
        os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return True
    except (OSError, ValueError):
        return False
    return False


class _ReadError(Exception):
    pass


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _regular(path: Path, mode: int, what: str, error: type[Exception]) -> None:
    if stat.S_ISDIR(mode):
        raise error(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(mode):
        kind = next((text for test, text in _KINDS if test(mode)), "not a regular file")
        raise error(f"{path}: is {kind}, not a regular file; a {what} must be an ordinary file "
                    "(reading this could wait for ever or never end)")
