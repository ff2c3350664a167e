r"""The linear single-track car–trailer model, built from four equations :math:`0 = f_i(\dot x, x, u)`.

:meth:`LinearModel.from_equations` checks the equations (four of them, linear in the states,
their derivatives and the inputs, no unknown symbols, a non-singular mass matrix) and extracts

.. math:: M = -\partial f/\partial \dot x, \quad D = \partial f/\partial x, \quad
          C = \partial f/\partial u ,

so that :math:`M \dot x = D(v_x) x + C u` with :math:`u = [\delta_f, \delta_t, \Delta M]`.  The
symbolic entries are compiled to numpy code once; :meth:`LinearModel.state_space` then gives
:math:`A = M^{-1} D` and :math:`B = M^{-1} C` for one speed or thousands at once, with no sympy
work per call.  Models are saved to and loaded from JSON that holds expression trees only, so a
model file can never run code.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import math
import random
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from . import symbols as S
from ._validate import read_text_file
from .params import PARAMETER_INFO, Params, ParamsError
from .params import _check_value as check_value

__all__ = ["LinearModel", "ModelError", "ModelFileError"]

_PARAM_SYMBOLS = tuple(S.PARAMETERS.values())
_ARGS = (*_PARAM_SYMBOLS, S.vx)
_ALLOWED = set(S.STATES) | set(S.STATE_DERIVATIVES) | set(S.INPUTS) | set(_ARGS)
_VARIABLES = (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS)
_CODE_NAME = {sym: name for name, (sym, _, _) in S.NOTATION.items()}
_FORMAT = "labkit-linear-model"
_MAX_NODES = 200_000
_MAX_DEPTH = 200
_MAX_POWER = 12
_MAX_FILE_BYTES = 4 * 1024 * 1024   # a saved model is ~10 kB
_MAX_NUMBER_CHARS = 60              # a stored number: a Rational p/q or a float's repr
_MAX_TERMS = 20_000                 # bound on the terms an equation can expand to
_MAX_DEGREE = 40                    # bound on the total degree of a product (numbers count 1)


class ModelError(ValueError):
    """The equations do not make a valid linear model; the message names the equation and term."""


class ModelFileError(ValueError):
    """A model file is missing, corrupted or not a labkit model file."""


class LinearModel:
    r"""A linear model :math:`M \dot x = D(v_x) x + C u` of the car–trailer system.

    Build it with :meth:`from_equations` (or :meth:`load`); do not call the constructor directly.

    Attributes
    ----------
    equations : tuple of sympy.Expr
        The four expressions :math:`f_i` with :math:`0 = f_i`.
    M, D, C : sympy.Matrix
        Symbolic 4x4, 4x4 and 4x3 matrices (columns of ``C``: δf, δt, ΔM).
    """

    def __init__(self, equations: tuple[sp.Expr, ...], M: sp.Matrix, D: sp.Matrix, C: sp.Matrix):
        self.equations = equations
        self.M, self.D, self.C = M, D, C
        entries = [*M, *D, *C]
        self._numeric = sp.lambdify(_ARGS, entries, modules="numpy", cse=True)
        self._M_has_vx = any(S.vx in e.free_symbols for e in M)

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_equations(cls, f: Iterable[Any]) -> LinearModel:
        r"""Build the model from four equations :math:`0 = f_i(\dot x, x, u)`.

        Parameters
        ----------
        f : sequence of four sympy expressions or ``sympy.Eq``
            Written with the symbols of :mod:`labkit.symbols`; an ``Eq(lhs, rhs)`` means
            ``lhs - rhs = 0``.

        Raises
        ------
        ModelError
            Not four equations; an equation that is not a sympy expression; unknown symbols (all
            listed, with the nearest labkit name); a term that is not linear in the states, their
            derivatives and the inputs, or has none of them; a singular mass matrix M.
        """
        equations = _as_equations(f)
        rows = [_linear_coefficients(expr, i) for i, expr in enumerate(equations, start=1)]
        nx = len(S.STATES)
        M = sp.Matrix([[-row[v] for v in S.STATE_DERIVATIVES] for row in rows])
        D = sp.Matrix([[row[v] for v in S.STATES] for row in rows])
        C = sp.Matrix([[row[v] for v in S.INPUTS] for row in rows])
        assert M.shape == (nx, nx)
        _check_mass_matrix(M)
        _check_zero_l2t(M, D, C)
        return cls(tuple(equations), M, D, C)

    # -- numbers ------------------------------------------------------------------------------
    def matrices(self, params: Params | Mapping[str, Any], vx: Any) -> tuple[np.ndarray, ...]:
        """Evaluate M, D and C numerically.

        Parameters
        ----------
        params : Params or mapping
            Parameter values; a mapping may hold arrays, which broadcast with ``vx``.
        vx : float or array_like
            Forward speed [m/s], positive and finite.

        Returns
        -------
        M, D, C : ndarray
            Shapes ``(..., 4, 4)``, ``(..., 4, 4)``, ``(..., 4, 3)`` where ``...`` is the broadcast
            shape of ``vx`` and the parameter arrays (empty for scalars).
        """
        flat, shape, pshape = self._evaluate(params, vx)
        return (_fill(flat, 0, 4, 4, shape), _fill(flat, 16, 4, 4, shape),
                _fill(flat, 32, 4, 3, shape))

    def state_space(self, params: Params | Mapping[str, Any], vx: Any) -> tuple[np.ndarray, np.ndarray]:
        r"""Return :math:`A = M^{-1} D` and :math:`B = M^{-1} C` at the given speed(s).

        Parameters
        ----------
        params : Params or mapping
            Parameter values (a mapping may hold arrays that broadcast with ``vx``).
        vx : float or array_like
            Forward speed [m/s]; a 1-D array of n speeds gives stacked matrices.

        Returns
        -------
        A : ndarray, shape (4, 4) or (n, 4, 4)
            State matrix for x = [v_yc, Ω_zc, Γ̇, Γ] (units: SI, angles in rad).
        B : ndarray, shape (4, 3) or (n, 4, 3)
            Input matrix, columns δf [rad], δt [rad], ΔM [N m].

        Raises
        ------
        ValueError
            If any speed is not positive and finite (the value is in the message).
        """
        flat, shape, pshape = self._evaluate(params, vx)
        DC = np.empty((*shape, 4, 7))
        DC[..., :4] = _fill(flat, 16, 4, 4, shape)
        DC[..., 4:] = _fill(flat, 32, 4, 3, shape)
        Mnum = _fill(flat, 0, 4, 4, shape if self._M_has_vx else pshape)
        try:
            AB = np.linalg.inv(Mnum) @ DC
        except np.linalg.LinAlgError:
            AB = None
        if AB is None or not np.all(np.isfinite(AB)):
            raise ModelError(
                f"M is singular at these parameter values ({_describe_values(params)}): the "
                "equations do not determine ẋ there"
            )
        return AB[..., :4], AB[..., 4:]

    def _evaluate(self, params, vx):
        values = _param_values(params)
        vx = _check_speed(vx)
        shapes = {name: np.shape(v) for name, v in zip(PARAMETER_INFO, values, strict=True)}
        try:
            pshape = np.broadcast_shapes(*shapes.values())
        except ValueError:
            listed = ", ".join(f"{k} {v}" for k, v in shapes.items() if v)
            raise ValueError(f"params: the parameter arrays do not broadcast together (shapes "
                             f"{listed}); give arrays of one shape, or scalars") from None
        try:
            shape = np.broadcast_shapes(np.shape(vx), pshape)
        except ValueError:
            raise ValueError(f"vx (shape {np.shape(vx)}) and the parameter arrays (shape {pshape}) "
                             "do not broadcast together") from None
        try:
            with np.errstate(divide="raise", invalid="raise"):
                flat = self._numeric(*values, vx)
        except (ZeroDivisionError, FloatingPointError):
            raise ModelError(
                "the model's matrices divide by zero at these parameter values "
                f"({_describe_values(params)}); check the equations for divisions by a parameter"
            ) from None
        return flat, shape, pshape

    def numeric_functions(self):
        """Return the compiled function ``(mc, ..., kt, vx) -> [M entries, D entries, C entries]``."""
        return self._numeric

    # -- files --------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the model to a JSON file (expression trees, no code) and return its path.

        The file is written next to ``path`` and then renamed onto it, so an interrupted save
        never leaves a half-written model.

        Raises
        ------
        ModelFileError
            If ``path`` is a folder or its folder does not exist or cannot be written, or if the
            model holds something :meth:`load` would refuse (then nothing is written).
        """
        body = [_to_tree(expr) for expr in self.equations]
        try:
            budget = _Budget()
            for tree in body:
                _from_tree(tree, budget)
        except _TreeError as exc:
            raise ModelFileError(f"cannot save this model: {exc} (load() would refuse the file)") \
                from None
        doc = {
            "format": _FORMAT,
            "version": 1,
            "equations": body,
            "sha256": _digest(body),
        }
        if isinstance(path, bytes) or not isinstance(path, (str, Path)) and \
                not hasattr(path, "__fspath__"):
            raise TypeError(f"save: path must be a file name (str or Path), got {type(path).__name__}")
        path = Path(path)
        if path.is_dir():
            raise ModelFileError(f"{path}: is a folder; give a file name such as {path / 'model.json'}")
        if not path.parent.is_dir():
            raise ModelFileError(f"{path}: cannot save, the folder {path.parent} does not exist")
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
            tmp.replace(path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise ModelFileError(f"{path}: cannot save the model ({exc.strerror or exc})") from None
        return path

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """Read a model saved by :meth:`save`.

        Raises
        ------
        ModelFileError
            If the file does not exist, is not JSON, is not a labkit model, has been changed or
            damaged since it was written (checksum), or holds anything but plain arithmetic on the
            lab's symbols.  Nothing in the file is ever executed.
        """
        text = read_text_file(path, what="labkit model file", max_bytes=_MAX_FILE_BYTES,
                              error=ModelFileError, missing="no model file here")
        return cls.loads(text, Path(path))

    @classmethod
    def loads(cls, text: str, where: str | Path = "<text>") -> LinearModel:
        """Read a model from the text of a file :meth:`save` wrote (``where`` names it in errors).

        Raises
        ------
        ModelFileError
            As :meth:`load` (``where`` in place of the file name).
        """
        path = where
        if not isinstance(text, str) or len(text) > _MAX_FILE_BYTES:
            raise ModelFileError(f"{path}: not a labkit model file (not text of at most "
                                 f"{_MAX_FILE_BYTES} characters)")
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ModelFileError(f"{path}: not a labkit model file (not valid JSON: {exc})") from None
        except RecursionError:
            raise ModelFileError(f"{path}: not a labkit model file (nested too deeply)") from None
        if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
            raise ModelFileError(f"{path}: not a labkit model file (no '{_FORMAT}' format tag)")
        if doc.get("version") != 1:
            raise ModelFileError(f"{path}: unsupported model file version {doc.get('version')!r}")
        body = doc.get("equations")
        if not isinstance(body, list) or doc.get("sha256") != _digest(body):
            raise ModelFileError(
                f"{path}: the model file is damaged or was edited by hand (checksum mismatch); "
                "re-create it by running the notebook that saves it"
            )
        try:
            equations = [_from_tree(tree, _Budget()) for tree in body]
        except _TreeError as exc:
            raise ModelFileError(f"{path}: {exc}") from None
        try:
            return cls.from_equations(equations)
        except ModelError as exc:
            raise ModelFileError(f"{path}: the stored equations are not a valid model: {exc}") from None

    def __repr__(self) -> str:
        return "LinearModel(4 states, inputs δf, δt, ΔM)"

    # -- characteristic polynomial (used by stability.critical_speed) ------------------------
    @functools.cached_property
    def _charpoly(self):
        """Coefficients of vx^k det(s M - D(vx)) as a compiled function of the parameters."""
        return _compile_charpoly(self.M, self.D)

    def charpoly_coefficients(self, params: Params | Mapping[str, Any]) -> np.ndarray:
        """Array ``c[i, j]``: coefficient of ``s**i * vx**j`` in ``vx**K det(s M - D(vx))``.

        The factor ``vx**K`` (K ≥ 0) clears negative powers of the speed, so the array defines
        a polynomial in s and vx whose roots in s are the eigenvalues of A for every vx > 0.
        """
        fn, shape = self._charpoly
        values = _param_values(params)
        out = np.zeros(shape)
        for (i, j), val in zip(fn.keys, fn(*values), strict=True):
            out[i, j] = val
        return out


# ---------------------------------------------------------------------------------------------
# checking the equations


def _as_equations(f: Any) -> list[sp.Expr]:
    if isinstance(f, sp.MatrixBase) and 1 in f.shape:
        f = list(f)  # a column or row of four equations
    if isinstance(f, (str, bytes)) or not isinstance(f, Iterable):
        raise ModelError(
            f"expected a list of four equations 0 = f_i, got {type(f).__name__}; "
            "write f = [f1, f2, f3, f4]"
        )
    items = list(f)
    if len(items) != 4:
        raise ModelError(
            f"expected exactly four equations (one per state v_yc, Ω_zc, Γ̇, Γ), got {len(items)}"
        )
    out = [as_expression(item, f"f_{i}", ModelError) for i, item in enumerate(items, start=1)]
    for i, expr in enumerate(out, start=1):
        if expr.has(sp.I):
            raise ModelError(f"f_{i} contains the imaginary unit I; the equations must be real")
    _check_symbols(out)
    return out


def as_expression(item: Any, what: str, error: type[Exception] = ModelError) -> sp.Expr:
    """Turn one equation (expression or ``sympy.Eq``) into an expression meaning ``0 = expr``.

    ``what`` names it in messages (e.g. ``"f_2"``); anything that is not an algebraic sympy
    expression raises ``error`` with a sentence saying what it is instead.
    """
    if isinstance(item, sp.Equality):
        item = item.lhs - item.rhs
    elif isinstance(item, (sp.logic.boolalg.BooleanAtom, bool)):
        raise error(
            f"{what} is {item}: sympy evaluated an equation to a truth value; write the "
            "expression itself (meaning 0 = expression, or sp.Eq(left, right)) instead of a "
            "comparison with =="
        )
    if isinstance(item, (str, bytes)):
        raise error(f"{what} is the text {item!r}; write a sympy expression with labkit.symbols")
    if isinstance(item, sp.MatrixBase):
        raise error(f"{what} is a matrix; give a single expression")
    try:
        expr = sp.sympify(item, strict=True)
    except (sp.SympifyError, TypeError):
        raise error(f"{what} is not a sympy expression (got {type(item).__name__})") from None
    if not isinstance(expr, sp.Expr):
        raise error(f"{what} is not an algebraic expression (got {type(expr).__name__})")
    return expr


def _describe_unknown(sym: sp.Basic) -> str:
    name = str(sym)
    if sym in (S.Fyhc, S.Fyht):
        return f"{name} (a hitch force: eliminate it using one of the equations of motion)"
    if sym in (S.Fyf, S.Fyr, S.Fyt):
        return f"{name} (a tire force: substitute the tire model F = 2 k α)"
    if sym in (S.alpha_f, S.alpha_r, S.alpha_t):
        return f"{name} (a slip angle: substitute its expression in the states and inputs)"
    if sym in (S.vyt, S.Ozt, S.vyt_dot, S.Ozt_dot):
        return f"{name} (a trailer quantity: express it with the car states and the hitch angle)"
    by_name = {str(s): s for s in _ALLOWED}
    code = {n: s for n, (s, _, _) in S.NOTATION.items() if s in _ALLOWED}
    if name in by_name or name in code:
        target = by_name.get(name, code.get(name))
        return (f"{name} (a symbol you made yourself, e.g. with sp.Symbol; it is not the lab's "
                f"{_CODE_NAME[target]}: use labkit.symbols.{_CODE_NAME[target]})")
    candidates = list(code) + list(by_name)
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
    if close:
        target = code.get(close[0], by_name.get(close[0]))
        return f"{name} (did you mean {_CODE_NAME.get(target, close[0])}?)"
    return name


def _check_symbols(equations: list[sp.Expr]) -> None:
    problems = []
    for i, expr in enumerate(equations, start=1):
        funcs = sorted({str(a) for a in expr.atoms(sp.core.function.AppliedUndef)})
        if funcs:
            problems.append(f"f_{i} uses undefined function(s) {', '.join(funcs)}")
        unknown = sorted(expr.free_symbols - _ALLOWED, key=str)
        if unknown:
            listed = "; ".join(_describe_unknown(s) for s in unknown)
            problems.append(f"f_{i} contains symbol(s) that are not states, derivatives, inputs, "
                            f"vx or parameters: {listed}")
    if problems:
        raise ModelError("\n".join(problems))


def _linear_coefficients(expr: sp.Expr, i: int) -> dict[sp.Symbol, sp.Expr]:
    """Split f_i into coefficient * variable terms, refusing anything else."""
    coeffs = linear_terms(expr, _VARIABLES, f"f_{i}", ModelError,
                          names="the states, their derivatives and the inputs")
    return {v: sp.factor_terms(c) for v, c in coeffs.items()}


def linear_terms(expr: sp.Expr, variables, what: str, error: type[Exception] = ModelError,
                 names: str | None = None) -> dict[sp.Symbol, sp.Expr]:
    """Split ``expr`` into ``sum(coefficient * variable)`` over ``variables``.

    Parameters
    ----------
    expr : sympy.Expr
    variables : sequence of Symbol
        What the expression must be linear in (and have no term without).
    what : str
        How messages name the expression ("f_2", "equation 1").
    error : exception type
        Raised, with a message naming ``what`` and the offending term in code names.
    names : str, optional
        How messages describe the variables (default: their code names).

    Returns
    -------
    dict
        ``{variable: coefficient}``, zero for variables that do not appear.
    """
    if names is None:
        listed = [_CODE_NAME.get(v, str(v)) for v in variables]
        names = ", ".join(listed) if len(listed) <= 4 else ", ".join(listed[:3]) + ", ..."
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise error(f"{what} contains an infinite or undefined value (a division by zero?)")
    coeffs = {v: sp.S.Zero for v in variables}
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:
            continue
        coefficient, rest = term.as_independent(*variables, as_Add=False)
        if rest == 1:
            raise error(f"{what} has a term without any of {names}: {_code(term)}")
        if rest in coeffs and not coefficient.has(*variables):
            coeffs[rest] += coefficient
            continue
        raise error(
            f"{what} is not linear in {names}: the term {_code(term)} (no products, powers or "
            "functions of them; linearise first, e.g. arctan(x) ≈ x, sin Γ ≈ Γ, cos δ ≈ 1)"
        )
    return coeffs


def code_string(expr: sp.Expr) -> str:
    """Print an expression with the code names of labkit.symbols (vyc, Ozc, mc, ...)."""
    return _code(expr)


def _code(expr: sp.Expr) -> str:
    """Print an expression with the code names of labkit.symbols (vyc, Ozc, mc, ...)."""
    names = {s: sp.Symbol(_CODE_NAME[s]) for s in expr.free_symbols if s in _CODE_NAME}
    return sp.sstr(expr.xreplace(names))


def _check_mass_matrix(M: sp.Matrix) -> None:
    names = ["v_yc", "Ω_zc", "Γ̇", "Γ"]
    for r in range(4):
        if all(e == 0 for e in M.row(r)):
            raise ModelError(
                f"M is singular: f_{r + 1} contains no time derivative (no symbol of xdot), so it "
                "cannot determine ẋ; every equation needs at least one derivative"
            )
    for c in range(4):
        if all(e == 0 for e in M.col(c)):
            raise ModelError(
                f"M is singular: no equation contains the derivative of {names[c]} (xdot[{c}])"
            )
    rng = random.Random(1234)
    for _ in range(2):
        point = {s: sp.Rational(rng.randint(50, 400), rng.randint(7, 60)) for s in _ARGS}
        if M.subs(point).det() != 0:
            return
    raise ModelError(
        "M is singular: the equations do not determine ẋ uniquely (two of them carry the same "
        "combination of derivatives, for instance one equation is a multiple of another)"
    )


def _check_zero_l2t(M: sp.Matrix, D: sp.Matrix, C: sp.Matrix) -> None:
    """l2t = 0 is the course's own value (CoM over the axle): the model must hold there too."""
    l2t = S.l2t
    for r in range(4):
        row = [*M.row(r), *D.row(r), *C.row(r)]
        for e in row:
            _, den = sp.fraction(sp.together(e))
            if den.has(l2t) and sp.simplify(den.subs(l2t, 0)) == 0:
                raise ModelError(
                    f"f_{r + 1} divides by l2t, which is 0 in Table 1 (CoM right above the trailer "
                    "axle); write the equation without dividing by l2t"
                )
        if all(sp.simplify(e.subs(l2t, 0)) == 0 for e in row):
            raise ModelError(
                f"f_{r + 1} vanishes when l2t = 0 (Table 1: CoM right above the trailer axle), so M "
                "is singular there; is the whole equation multiplied by l2t?"
            )
    rng = random.Random(4321)
    point = {s: sp.Rational(rng.randint(50, 400), rng.randint(7, 60)) for s in _ARGS}
    point[l2t] = sp.S.Zero
    if M.subs(point).det() == 0:
        raise ModelError(
            "M is singular when l2t = 0 (Table 1: CoM right above the trailer axle): at that value "
            "the equations no longer determine ẋ; check how l2t enters the derivative terms"
        )


def _param_values(params: Params | Mapping[str, Any]) -> list[Any]:
    """The twelve values in PARAMETER_INFO order; a mapping is validated as :class:`Params` is.

    A mapping may hold arrays (they broadcast with ``vx``); each entry must be a real, finite
    number (or array of them), positive except ``l2t``, with ``l1t + l2t > 0``.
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
            values.append(check_value(value, name, "params"))
            continue
        arr = _real_array(value, f"params[{name!r}]")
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


def _real_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array, with a message naming ``name`` for text, complex or objects."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got "
                         f"{type(value).__name__}") from None
    if arr.dtype == bool or arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "c":
            raise ValueError(f"{name} must be real, got complex values")
        what = "True/False" if arr.dtype == bool else f"{type(value).__name__} {str(value)[:40]!r}"
        raise ValueError(f"{name} must be a number or an array of numbers, got {what}")
    return arr.astype(float)


def _describe_values(params: Params | Mapping[str, Any]) -> str:
    items = params.to_dict() if isinstance(params, Params) else params
    return ", ".join(f"{k}={v:g}" if np.ndim(v) == 0 else f"{k}=array" for k, v in items.items())


def _fill(flat: list[Any], start: int, rows: int, cols: int, shape: tuple[int, ...]) -> np.ndarray:
    """Stack ``rows*cols`` lambdified entries (scalars or arrays) into an array of matrices."""
    out = np.empty((*shape, rows, cols))
    for k in range(rows * cols):
        out[..., k // cols, k % cols] = flat[start + k]
    return out


def _check_speed(vx: Any) -> Any:
    """``vx`` as a float or float array, positive and finite; a clear ValueError otherwise."""
    if vx is None:
        raise ValueError("vx must be a forward speed in m/s (a positive number or an array of "
                         "them), got None")
    if isinstance(vx, (bool, np.bool_)):
        raise ValueError(f"vx must be a forward speed in m/s, got {vx!r} (True/False is not a speed)")
    arr = _real_array(vx, "vx (the forward speed, m/s)")
    bad = ~(np.isfinite(arr) & (arr > 0))
    if bad.any():
        raise ValueError(f"vx must be positive and finite (m/s), got {arr[bad].flat[0]!r}")
    return float(arr) if arr.ndim == 0 else arr


# ---------------------------------------------------------------------------------------------
# characteristic polynomial


class _CoefficientFunction:
    """A lambdified ``params -> list`` together with the (i, j) index of each value."""

    def __init__(self, keys: list[tuple[int, int]], exprs: list[sp.Expr]):
        self.keys = keys
        self._fn = sp.lambdify(_PARAM_SYMBOLS, exprs, modules="numpy", cse=True)

    def __call__(self, *values: Any) -> list[Any]:
        return self._fn(*values)


def _compile_charpoly(M: sp.Matrix, D: sp.Matrix):
    from sympy.polys.matrices import DomainMatrix

    s = sp.Dummy("s")
    E = s * M - D
    rows = []
    for r in range(E.rows):
        power = 0
        for e in E.row(r):
            _, den = sp.fraction(sp.together(e))
            if den.has(S.vx):
                power = max(power, sp.Poly(den, S.vx).degree())
        rows.append([sp.cancel(e * S.vx**power) for e in E.row(r)])
    gens = (s, S.vx)
    try:
        for row in rows:
            for e in row:
                sp.Poly(e, *gens)
    except sp.PolynomialError:
        raise ModelError(
            "critical_speed needs M and D to depend on vx only through powers of vx"
        ) from None
    dm = DomainMatrix.from_Matrix(sp.Matrix(rows))
    det = sp.Poly(dm.domain.to_sympy(dm.det()), *gens)
    terms = det.terms()
    keys = [(int(i), int(j)) for (i, j), _ in terms]
    exprs = [c for _, c in terms]
    shape = (max(i for i, _ in keys) + 1, max(j for _, j in keys) + 1)
    return _CoefficientFunction(keys, exprs), shape


# ---------------------------------------------------------------------------------------------
# safe serialisation: expression trees of Add, Mul, Pow, numbers and the lab's own symbols

_BY_NAME = {str(s): s for s in _ALLOWED | set(S.INTERMEDIATES)}
_NUMBER = re.compile(r"^-?\d+(/\d+)?$|^-?\d+(\.\d*)?([eE][-+]?\d+)?$")


class _TreeError(Exception):
    pass


class _Budget:
    def __init__(self) -> None:
        self.nodes = 0


def _to_tree(expr: sp.Basic) -> Any:
    if isinstance(expr, sp.Symbol):
        if str(expr) not in _BY_NAME:
            raise ModelError(f"cannot save the unknown symbol {expr}")
        return {"sym": str(expr)}
    if isinstance(expr, sp.Rational):
        return {"num": str(expr)}
    if isinstance(expr, sp.Float):
        return {"num": repr(float(expr))}
    op = {sp.Add: "add", sp.Mul: "mul", sp.Pow: "pow"}.get(type(expr))
    if op is None:
        raise ModelError(f"cannot save the expression {expr}: only +, *, ** and numbers are stored")
    return {op: [_to_tree(a) for a in expr.args]}


def _from_tree(tree: Any, budget: _Budget, depth: int = 0) -> sp.Expr:
    """Rebuild one stored expression; refuses anything that would take long to build or use.

    Besides the node count and depth, each subtree's size after expansion is bounded (number of
    terms: sums add, products multiply, a power raises) and so is its degree (products add,
    powers multiply; symbols and numbers count 1), so a tower of powers or a power of a long sum
    is refused before sympy builds it.  Numbers are at most a few dozen characters and finite as
    floats (no ``1e999999``).
    """
    _cost(tree, budget)
    return _build(tree, budget, depth)


def _cost(tree: Any, budget: _Budget, depth: int = 0) -> tuple[int, int]:
    """(terms after expansion, degree) of a stored expression, capped; raises _TreeError."""
    if depth > _MAX_DEPTH:
        raise _TreeError("the stored expressions are too large or too deeply nested")
    if not isinstance(tree, dict) or len(tree) != 1:
        raise _TreeError(f"unexpected entry {str(tree)[:60]!r} in the stored equations")
    (key, value), = tree.items()
    if key in ("sym", "num"):
        return 1, 1
    if not isinstance(value, list) or not value or len(value) > _MAX_NODES:
        raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    if key == "pow":
        if len(value) != 2:
            raise _TreeError("unexpected operation 'pow' in the stored equations")
        terms, degree = _cost(value[0], budget, depth + 1)
        n = _small_integer(value[1])
        terms, degree = terms ** n if terms > 1 else 1, degree * n
    else:
        parts = [_cost(v, budget, depth + 1) for v in value]
        if key == "add":
            terms, degree = sum(t for t, _ in parts), max(d for _, d in parts)
        elif key == "mul":
            terms, degree = 1, 0
            for t, d in parts:
                terms, degree = min(terms * t, _MAX_TERMS + 1), degree + d
        else:
            raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    if terms > _MAX_TERMS or degree > _MAX_DEGREE:
        raise _TreeError("the stored expressions are too large (a power or product that would "
                         f"expand to more than {_MAX_TERMS} terms or a degree above {_MAX_DEGREE})")
    return terms, degree


def _small_integer(tree: Any) -> int:
    """|exponent| of a stored power: a small integer, anything else is refused."""
    text = tree.get("num") if isinstance(tree, dict) and len(tree) == 1 else None
    if not isinstance(text, str) or not re.fullmatch(r"-?\d{1,3}", text) or \
            abs(int(text)) > _MAX_POWER:
        raise _TreeError(f"unexpected power {str(tree)[:30]} in the stored equations")
    return abs(int(text))


def _build(tree: Any, budget: _Budget, depth: int = 0) -> sp.Expr:
    budget.nodes += 1
    if budget.nodes > _MAX_NODES or depth > _MAX_DEPTH:
        raise _TreeError("the stored expressions are too large or too deeply nested")
    if not isinstance(tree, dict) or len(tree) != 1:
        raise _TreeError(f"unexpected entry {str(tree)[:60]!r} in the stored equations")
    (key, value), = tree.items()
    if key == "sym":
        if not isinstance(value, str) or value not in _BY_NAME:
            raise _TreeError(f"unknown symbol {str(value)[:60]!r} in the stored equations")
        return _BY_NAME[value]
    if key == "num":
        if isinstance(value, str) and len(value) > _MAX_NUMBER_CHARS:
            raise _TreeError(f"a number of {len(value)} characters in the stored equations is too "
                             f"long (at most {_MAX_NUMBER_CHARS})")
        if not isinstance(value, str) or not _NUMBER.match(value):
            raise _TreeError(f"bad number {str(value)[:60]!r} in the stored equations")
        if "." in value or "e" in value.lower():  # a float: finite, and not flushed to zero
            mantissa, number = value.lower().split("e")[0], float(value)
            if not math.isfinite(number) or (number == 0 and mantissa.strip("-+0.")):
                raise _TreeError(f"number {value[:60]!r} out of range in the stored equations")
        try:
            if "." not in value and "e" not in value.lower():
                return sp.Rational(value)
            return sp.Float(value)
        except (ZeroDivisionError, ValueError, TypeError):
            raise _TreeError(f"bad number {value[:60]!r} in the stored equations") from None
    ops = {"add": sp.Add, "mul": sp.Mul, "pow": sp.Pow}
    if key not in ops or not isinstance(value, list) or (key == "pow" and len(value) != 2):
        raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    args = [_build(v, budget, depth + 1) for v in value]
    if key == "pow" and not (args[1].is_Integer and abs(int(args[1])) <= _MAX_POWER):
        # equations linear in the states only ever raise parameters to small integer powers
        raise _TreeError(f"unexpected power {str(args[1])[:30]} in the stored equations")
    return ops[key](*args)


def _digest(body: Any) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
