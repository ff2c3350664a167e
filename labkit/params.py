"""Model parameters: loading and validating ``params.yaml`` (Table 1 of the exercise).

``params.yaml`` is the single source of numbers.  Each entry holds a ``value``, a ``unit`` and a
``description``; :func:`load_params` turns the file into an immutable :class:`Params`, and every
problem in the file is reported as a :class:`ParamsError` naming the file, the key and what is wrong.

The YAML is read with YAML 1.2 rules for scalars, not PyYAML's YAML 1.1 defaults: ``4e4`` is the
number 40000 (PyYAML would give the string ``'4e4'``), ``010`` is ten (not octal eight), ``1:30``
and ``no`` are strings (so they are rejected as non-numbers rather than silently read as 90 and
False), and a key written twice is an error (PyYAML would keep the last one without a word).
That loader, bounded so that no file can make loading slow, is :mod:`labkit._yaml_loader`.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import _validate as V
from ._validate import read_text_file
from ._yaml_loader import MAX_NESTING, MAX_NUMBER_CHARS, LongNumber, read_yaml  # noqa: F401
from .errors import LabSetupError

__all__ = ["Params", "ParamsError", "ParamsSetupError", "load_params", "PARAMETER_INFO",
           "default_params_path", "packaged_params_path"]

#: bounds on a parameter file, so that no file can make loading slow (the real one is ~1.5 kB)
MAX_FILE_BYTES = 64 * 1024


class ParamsError(ValueError):
    """A parameter file or a parameter value is invalid; the message says where and why."""


class ParamsSetupError(ParamsError, LabSetupError):
    """The course's own parameter file cannot be found or read (labkit's set-up, not an answer).

    Both a :class:`ParamsError` and a :class:`labkit.errors.LabSetupError`: its message starts
    with ``labkit.errors.MARKER``.
    """

    def __init__(self, message: str) -> None:
        LabSetupError.__init__(self, message)


# name -> (unit, short description)
PARAMETER_INFO: dict[str, tuple[str, str]] = {
    "mc": ("kg", "car mass"),
    "Ic": ("kg m^2", "car yaw moment of inertia"),
    "l1c": ("m", "car CoM to front axle"),
    "l2c": ("m", "car CoM to rear axle"),
    "l3c": ("m", "car CoM to hitch"),
    "mt": ("kg", "trailer mass"),
    "It": ("kg m^2", "trailer yaw moment of inertia"),
    "l1t": ("m", "trailer CoM to hitch"),
    "l2t": ("m", "trailer CoM to trailer axle (positive: CoM ahead of the axle)"),
    "kf": ("N/rad", "front tire cornering stiffness (per tire)"),
    "kr": ("N/rad", "rear tire cornering stiffness (per tire)"),
    "kt": ("N/rad", "trailer tire cornering stiffness (per tire)"),
}
_SIGNED = {"l2t"}  # the only parameter that may be zero or negative
_ENTRY_KEYS = {"value", "unit", "description"}


def packaged_params_path() -> Path:
    """The copy of Table 1 that ships inside the package: ``labkit/data/params.yaml``.

    In the source checkout it is a symbolic link to the project's ``params.yaml`` (so there is
    one file to edit); a built wheel, an sdist and a student release carry it as a plain copy.
    """
    return Path(__file__).resolve().parent / "data" / "params.yaml"


def default_params_path() -> Path:
    """Return the ``params.yaml`` that :func:`load_params` reads by default.

    Looked for, in this order:

    1. next to the ``labkit`` package folder: the project's own file in a source checkout or a
       student release (also when installed editable), the one people read and edit;
    2. in the current folder and its parents (a notebook started inside ``notebooks/`` of a
       release whose labkit was installed non-editable);
    3. the copy inside the package, ``labkit/data/params.yaml`` (labkit installed from a wheel
       or an sdist, for example where notebooks are autograded).

    Raises
    ------
    ParamsSetupError
        If none exists (a broken installation; the message says where it looked).
    """
    here = Path(__file__).resolve().parent.parent / "params.yaml"
    if here.is_file():
        return here
    try:
        cwd = Path.cwd()
    except OSError:  # the current folder was deleted
        cwd = None
    for folder in [cwd, *cwd.parents] if cwd is not None else []:
        candidate = folder / "params.yaml"
        if candidate.is_file():
            return candidate
    packaged = packaged_params_path()
    if packaged.is_file():
        return packaged
    raise ParamsSetupError(
        f"no params.yaml found: not next to the labkit package ({here}), not in {cwd} or its "
        f"parents, and the package's own copy {packaged} is missing (labkit is installed "
        "without its data; reinstall it from the course's files, or pass the path explicitly: "
        "load_params('path/to/params.yaml'))"
    )


@dataclasses.dataclass(frozen=True)
class Params:
    """The twelve parameters of Table 1, in SI units (immutable).

    Attributes
    ----------
    mc, Ic : float
        Car mass [kg] and yaw inertia [kg m^2].
    l1c, l2c, l3c : float
        Car CoM to front axle, to rear axle and to the hitch [m].
    mt, It : float
        Trailer mass [kg] and yaw inertia [kg m^2].
    l1t, l2t : float
        Trailer CoM to hitch and to trailer axle [m]; ``l2t > 0`` puts the CoM ahead of the axle.
    kf, kr, kt : float
        Cornering stiffness of one front, rear and trailer tire [N/rad]; an axle gives 2 k alpha.
    source : str
        Where the values came from (a file path, or a note on how they were changed).
    """

    mc: float
    Ic: float
    l1c: float
    l2c: float
    l3c: float
    mt: float
    It: float
    l1t: float
    l2t: float
    kf: float
    kr: float
    kt: float
    source: str = dataclasses.field(default="", compare=False)

    def __post_init__(self) -> None:
        for name in PARAMETER_INFO:
            object.__setattr__(self, name, _check_value(getattr(self, name), name, self.source))
        if not self.l1t + self.l2t > 0:
            where = f"{self.source}: " if self.source else ""
            raise ParamsError(
                f"{where}'l2t' = {self.l2t:g} m puts the trailer axle at or ahead of the hitch "
                f"(L_t = l1t + l2t = {self.l1t + self.l2t:g} m must be positive)"
            )

    # -- derived quantities -------------------------------------------------------------------
    @property
    def Lt(self) -> float:
        """Trailer hitch-to-axle length L_t = l1t + l2t [m]."""
        return self.l1t + self.l2t

    def to_dict(self) -> dict[str, float]:
        """Return ``{name: value}`` for the twelve parameters."""
        return {name: getattr(self, name) for name in PARAMETER_INFO}

    # -- variations -----------------------------------------------------------------------------
    def replace(self, **changes: float) -> Params:
        """Return a copy with some values changed, validated like the file.

        Raises
        ------
        ParamsError
            For an unknown name (with the nearest valid one) or an invalid value.
        """
        for name in changes:
            if name not in PARAMETER_INFO:
                raise ParamsError(f"Params.replace: unknown parameter {name!r}{_suggest(name)}")
        note = ", ".join(f"{k}={v!r}" for k, v in changes.items())
        values = {**self.to_dict(), **changes}
        return Params(**values, source=f"{self.source} with {note}" if self.source else note)

    def with_trailer_com(self, l2t: float) -> Params:
        """Move the trailer centre of mass, keeping the trailer length L_t = l1t + l2t.

        Parameters
        ----------
        l2t : float
            New distance from the trailer CoM to its axle [m] (positive: CoM ahead of the axle).
        """
        l2t = _check_value(l2t, "l2t", "with_trailer_com")
        l1t = self.Lt - l2t
        if not l1t > 0:
            raise ParamsError(
                f"with_trailer_com: l2t = {l2t} m would put the CoM at or ahead of the hitch "
                f"(l1t = L_t - l2t = {l1t:g} m must be positive; L_t = {self.Lt:g} m)"
            )
        return self.replace(l1t=l1t, l2t=l2t)

    def scale_trailer(self, factor: float) -> Params:
        """Scale the trailer mass ``mt`` and yaw inertia ``It`` by the same positive factor."""
        factor = _check_value(factor, "factor", "scale_trailer")
        if factor <= 0:
            raise ParamsError(f"scale_trailer: factor must be positive, got {factor}")
        return self.replace(mt=self.mt * factor, It=self.It * factor)

    def __repr__(self) -> str:  # a compact repr (the dataclass one repeats the long source)
        inner = ", ".join(f"{k}={v:g}" for k, v in self.to_dict().items())
        return f"Params({inner})"


def _frozen_setattr(self: Params, name: str, value: Any) -> None:
    if name in PARAMETER_INFO:
        raise dataclasses.FrozenInstanceError(
            f"Params is immutable: cannot set {name!r}; make a changed copy instead, e.g. "
            f"params.replace({name}=...)")
    raise dataclasses.FrozenInstanceError(
        f"Params is immutable: cannot set {name!r} (make changed copies with params.replace(...))")


def _frozen_delattr(self: Params, name: str) -> None:
    raise dataclasses.FrozenInstanceError(f"Params is immutable: cannot delete {name!r}")


# the dataclass's own frozen __setattr__ says only "cannot assign to field"; say what to do
Params.__setattr__ = _frozen_setattr  # type: ignore[method-assign]
Params.__delattr__ = _frozen_delattr  # type: ignore[method-assign]


def load_params(path: str | Path | None = None) -> Params:
    """Read and validate a parameter file.

    Parameters
    ----------
    path : str or Path, optional
        A YAML file in the format of the project's ``params.yaml``; by default that file.

    Returns
    -------
    Params

    Raises
    ------
    ParamsError
        Naming the file, the key (and line, where known) and the problem.
    """
    if path is None:
        path = default_params_path()
        try:
            return _load_file(path)
        except ParamsError as exc:  # the course's own file: not the answer's fault
            raise ParamsSetupError(f"the default parameter file is not usable: {exc}") from None
    if isinstance(path, bytes) or not isinstance(path, (str, Path)) and not hasattr(path, "__fspath__"):
        raise ParamsError(f"load_params: path must be a file name (str or Path), got "
                          f"{type(path).__name__} {_short(path)}")
    return _load_file(Path(path))


def _load_file(path: Path) -> Params:
    text = read_text_file(path, what="parameter file", max_bytes=MAX_FILE_BYTES, error=ParamsError)
    return parse_params(text, str(path))


def parse_params(text: str, where: str = "<string>") -> Params:
    """Validate the YAML text of a parameter file; ``where`` names it in messages."""
    if not isinstance(text, str):
        raise ParamsError(f"{where}: expected the text of a parameter file, got {type(text).__name__}")
    if len(text) > MAX_FILE_BYTES:
        raise ParamsError(f"{where}: {len(text)} characters is far too large for a parameter file "
                          f"(at most {MAX_FILE_BYTES})")
    data, lines = read_yaml(text, where, ParamsError)
    if data is None:
        raise ParamsError(f"{where}: the file is empty; expected the twelve parameters {_names()}")
    if not isinstance(data, dict):
        raise ParamsError(
            f"{where}: expected a mapping of parameter names to entries, got {type(data).__name__}"
        )
    values: dict[str, float] = {}
    for key, entry in data.items():
        line = lines.get(str(key))
        loc = f"{where}, line {line}" if line else where
        if key not in PARAMETER_INFO:
            raise ParamsError(f"{loc}: unknown parameter {key!r}{_suggest(str(key))}")
        values[key] = _entry_value(entry, key, loc)
    missing = [k for k in PARAMETER_INFO if k not in values]
    if missing:
        raise ParamsError(f"{where}: missing parameter(s) {', '.join(missing)}")
    return Params(**values, source=where)


def parameter_values(params: Params | Mapping[str, Any]) -> list[Any]:
    """The twelve values in PARAMETER_INFO order; a mapping is validated as :class:`Params` is.

    For the numeric core (:meth:`labkit.LinearModel.state_space` takes either).  A mapping may
    hold arrays (they broadcast with ``vx``); each entry must be a real, finite number (or array
    of them), positive except ``l2t``, with ``l1t + l2t > 0``.

    Raises
    ------
    ParamsError
        Naming the missing, unknown or invalid parameter (``ValueError`` for an entry that is
        not numbers at all, ``TypeError`` for ``params`` that is not a mapping).
    """
    if isinstance(params, Params):
        return [getattr(params, name) for name in PARAMETER_INFO]
    if not isinstance(params, Mapping):
        raise TypeError(f"params must be a labkit.Params or a mapping, got {type(params).__name__}")
    missing = [k for k in PARAMETER_INFO if k not in params]
    if missing:
        raise ParamsError(f"params: parameter values missing: {', '.join(missing)}")
    unknown = [str(k) for k in params if k not in PARAMETER_INFO]
    if unknown:
        close = difflib.get_close_matches(unknown[0], PARAMETER_INFO, n=1, cutoff=0.5)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParamsError(f"params: unknown parameter(s) {', '.join(unknown)}{hint}; valid names: "
                          f"{', '.join(PARAMETER_INFO)}")
    values = []
    for name in PARAMETER_INFO:
        value = params[name]
        if np.ndim(value) == 0 and not isinstance(value, np.ndarray):
            values.append(_check_value(value, name, "params"))
            continue
        arr = V.real_array(value, f"params[{name!r}]", finite=False,
                           what="a number or an array of numbers")
        if not np.all(np.isfinite(arr)):
            raise ParamsError(f"params: {name!r} must be finite, got {arr[~np.isfinite(arr)].flat[0]}")
        if name != "l2t" and np.any(arr <= 0):
            raise ParamsError(f"params: {name!r} ({PARAMETER_INFO[name][1]}) must be positive, got "
                              f"{arr[arr <= 0].flat[0]:g}")
        values.append(arr)
    named = dict(zip(PARAMETER_INFO, values, strict=True))
    try:
        Lt = np.asarray(named["l1t"]) + np.asarray(named["l2t"])
    except ValueError:
        Lt = None  # shapes that do not broadcast: reported by the caller
    if Lt is not None and np.any(Lt <= 0):
        raise ParamsError(f"params: l1t + l2t = {Lt[Lt <= 0].flat[0]:g} m puts the trailer axle at "
                          "or ahead of the hitch (L_t = l1t + l2t must be positive)")
    return values


# ---------------------------------------------------------------------------------------------
# private helpers


def _names() -> str:
    return ", ".join(PARAMETER_INFO)


def _suggest(name: str) -> str:
    lower = {k.lower(): k for k in PARAMETER_INFO}
    if name.lower() in lower:
        return f"; did you mean {lower[name.lower()]!r}? (names are case-sensitive)"
    close = difflib.get_close_matches(name, PARAMETER_INFO, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"{hint} Valid names: {_names()}"


def _unit_key(unit: str) -> str:
    """``'kg m^2'``, ``'kg*m**2'``, ``'kg·m²'`` and ``'KG M^2'`` all give ``'kgm^2'``."""
    return re.sub(r"[\s*·.]", "", unit.replace("**", "^")).replace("²", "^2").lower()


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a message never grows with the input)."""
    try:
        text = repr(value) if not isinstance(value, (dict, list)) or len(value) < 20 else \
            f"<{type(value).__name__} of {len(value)} items>"
    except (RecursionError, ValueError):
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _entry_value(entry: Any, key: str, loc: str) -> float:
    unit, _ = PARAMETER_INFO[key]
    if not isinstance(entry, dict):
        raise ParamsError(
            f"{loc}: parameter {key!r} must be a mapping with 'value', 'unit' and "
            f"'description' (for example  {key}: {{value: ..., unit: {unit}, description: ...}}), "
            f"got {_short(entry)}"
        )
    extra = set(entry) - _ENTRY_KEYS
    if extra:
        listed = ", ".join(sorted(_short(e, 30) for e in extra))
        raise ParamsError(
            f"{loc}: parameter {key!r} has unknown field(s) {listed}; "
            "allowed: value, unit, description"
        )
    if "value" not in entry:
        raise ParamsError(f"{loc}: parameter {key!r} has no 'value'")
    given_unit = entry.get("unit")
    if given_unit is None:
        raise ParamsError(f"{loc}: parameter {key!r} has no 'unit' (expected {unit})")
    if _unit_key(str(given_unit)) != _unit_key(unit):
        raise ParamsError(
            f"{loc}: parameter {key!r} has unit {_short(given_unit)}; labkit works in SI and expects {unit!r}"
        )
    return _check_value(entry["value"], key, loc)


def _check_value(value: Any, key: str, loc: str) -> float:
    where = f"{loc}: " if loc else ""
    if isinstance(value, LongNumber):
        raise ParamsError(f"{where}{key!r} is too large for a number ({value.chars} characters; "
                          f"write values with an exponent, e.g. 4e4, at most {MAX_NUMBER_CHARS} "
                          "characters)")
    if isinstance(value, str):
        # a quoted number ("4e4") is still a number to a person; anything else is text
        if len(value) > MAX_NUMBER_CHARS or not _PLAIN_NUMBER.match(value.strip()):
            raise ParamsError(f"{where}{key!r} must be a number, got the text {_short(value)}")
        value = float(value)
    if isinstance(value, int) and value.bit_length() > 1100:  # beyond any float
        raise ParamsError(f"{where}{key!r} is too large for a number (an integer of "
                          f"{value.bit_length()} bits)")
    number = V.real(value, f"{where}{key!r}", what="a number", error=ParamsError)
    if key in PARAMETER_INFO and key not in _SIGNED and number <= 0:
        raise ParamsError(
            f"{where}{key!r} ({PARAMETER_INFO[key][1]}) must be positive, got {number:g}"
        )
    return number


_PLAIN_NUMBER = re.compile(r"^[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?$")
