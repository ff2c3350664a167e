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

The machinery lives in private modules: checking the equations in :mod:`labkit._model_equations`,
the model file in :mod:`labkit._model_json`, the characteristic polynomial in
:mod:`labkit._charpoly`.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from . import _model_json
from . import _validate as V
from . import symbols as S
from ._charpoly import compile_charpoly
from ._model_equations import (  # as_expression, linear_terms: labkit.checks uses them from here
    ARGS,
    ModelError,
    as_equations,
    as_expression,  # noqa: F401
    check_mass_matrix,
    code_string,  # noqa: F401
    linear_coefficients,
    linear_terms,  # noqa: F401
)
from ._model_equations import check_zero_l2t as _check_zero_l2t  # a name tests can replace
from ._model_json import ModelFileError
from ._validate import read_text_file
from .params import PARAMETER_INFO, Params, parameter_values

__all__ = ["LinearModel", "ModelError", "ModelFileError"]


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
        self._numeric = sp.lambdify(ARGS, entries, modules="numpy", cse=True)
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
        equations = as_equations(f)
        rows = [linear_coefficients(expr, i) for i, expr in enumerate(equations, start=1)]
        nx = len(S.STATES)
        M = sp.Matrix([[-row[v] for v in S.STATE_DERIVATIVES] for row in rows])
        D = sp.Matrix([[row[v] for v in S.STATES] for row in rows])
        C = sp.Matrix([[row[v] for v in S.INPUTS] for row in rows])
        assert M.shape == (nx, nx)
        check_mass_matrix(M)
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
        values = parameter_values(params)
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
        return _model_json.write(self.equations, path)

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
        text = read_text_file(path, what="labkit model file", max_bytes=_model_json.MAX_FILE_BYTES,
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
        equations = _model_json.parse(text, where)
        try:
            return cls.from_equations(equations)
        except ModelError as exc:
            raise ModelFileError(f"{where}: the stored equations are not a valid model: {exc}") from None

    def __repr__(self) -> str:
        return "LinearModel(4 states, inputs δf, δt, ΔM)"

    # -- characteristic polynomial (used by stability.critical_speed) ------------------------
    @functools.cached_property
    def _charpoly(self):
        """Coefficients of vx^k det(s M - D(vx)) as a compiled function of the parameters."""
        return compile_charpoly(self.M, self.D)

    def charpoly_coefficients(self, params: Params | Mapping[str, Any]) -> np.ndarray:
        """Array ``c[i, j]``: coefficient of ``s**i * vx**j`` in ``vx**K det(s M - D(vx))``.

        The factor ``vx**K`` (K ≥ 0) clears negative powers of the speed, so the array defines
        a polynomial in s and vx whose roots in s are the eigenvalues of A for every vx > 0.
        """
        fn, shape = self._charpoly
        values = parameter_values(params)
        out = np.zeros(shape)
        for (i, j), val in zip(fn.keys, fn(*values), strict=True):
            out[i, j] = val
        return out


# ---------------------------------------------------------------------------------------------
# numbers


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
    arr = V.real_array(vx, "vx (the forward speed, m/s)", finite=False,
                       what="a number or an array of numbers")
    bad = ~(np.isfinite(arr) & (arr > 0))
    if bad.any():
        raise ValueError(f"vx must be positive and finite (m/s), got {arr[bad].flat[0]!r}")
    return float(arr) if arr.ndim == 0 else arr
