r"""The characteristic polynomial in :math:`(s, v_x)`, shared by the exact critical-speed methods.

For fixed parameters :math:`\det(s M - D(v_x))` (open loop) or :math:`\det(s M - D + C L)`
(a fixed gain) is, once every row is multiplied by the power of :math:`v_x` that clears its
:math:`1/v_x` terms, a polynomial in s and :math:`v_x`.  This module holds what the open-loop
(:mod:`labkit.stability`, :mod:`labkit.studies`) and the closed-loop (:mod:`labkit.lqr`)
methods do alike: clearing the powers of :math:`1/v_x` (:func:`vx_power`), compiling the open-loop
coefficients from M and D (:func:`compile_charpoly`), scaling them to :math:`t = v_x / v_{max}`
(:func:`scaled`) and the Hurwitz determinant :math:`\Delta_3` (:func:`delta3`,
:func:`delta3_polynomial`).  Private to labkit.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable
from typing import Any

import numpy as np
import sympy as sp
from numpy.polynomial import polynomial as P

from . import symbols as S
from ._model_equations import ModelError

__all__ = ["vx_power", "compile_charpoly", "vx_structure", "charpoly_from_eigenvalues", "scaled",
           "at", "delta3", "delta3_polynomial"]

_PARAM_SYMBOLS = tuple(S.PARAMETERS.values())


def vx_power(entries: Iterable[sp.Expr]) -> int:
    """The power of vx that clears the ``1/vx`` terms of ``entries`` (one row of a matrix)."""
    power = 0
    for e in entries:
        _, den = sp.fraction(sp.together(e))
        if den.has(S.vx):
            power = max(power, sp.Poly(den, S.vx).degree())
    return power


class _CoefficientFunction:
    """A lambdified ``params -> list`` together with the (i, j) index of each value."""

    def __init__(self, keys: list[tuple[int, int]], exprs: list[sp.Expr]):
        self.keys = keys
        self._fn = sp.lambdify(_PARAM_SYMBOLS, exprs, modules="numpy", cse=True)

    def __call__(self, *values: Any) -> list[Any]:
        return self._fn(*values)


def compile_charpoly(M: sp.Matrix, D: sp.Matrix):
    """``(fn, shape)``: the coefficients ``c[i, j]`` of ``s**i vx**j`` as a function of the
    parameters (``fn.keys`` says where each value goes in an array of ``shape``)."""
    from sympy.polys.matrices import DomainMatrix

    s = sp.Dummy("s")
    E = s * M - D
    rows = []
    for r in range(E.rows):
        power = vx_power(E.row(r))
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


_STRUCTURE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def vx_structure(model: Any) -> tuple[int, int]:
    """``(P, J)``: ``vx**P det(s M - D + C L)`` is a polynomial in vx of degree <= J for any L.

    Row r of ``s M - D + C L`` times ``vx**p_r`` (p_r clears the row's powers of 1/vx) is a
    polynomial in vx of degree d_r whatever the numbers in L; the determinant takes one entry
    from every row, so P = Σ p_r and J = Σ d_r.
    """
    if model in _STRUCTURE:
        return _STRUCTURE[model]
    P_ = J = 0
    for r in range(4):
        row = [*model.M.row(r), *model.D.row(r), *model.C.row(r)]
        power = vx_power(row)
        degree = 0
        for e in row:
            try:
                poly = sp.Poly(sp.cancel(e * S.vx**power), S.vx)
            except sp.PolynomialError:
                raise ModelError("the closed-loop critical speed needs M, D and C to depend on vx "
                                 "only through powers of vx") from None
            degree = max(degree, poly.degree())
        P_, J = P_ + power, J + degree
    _STRUCTURE[model] = (P_, J)
    return P_, J


def charpoly_from_eigenvalues(eig: np.ndarray) -> np.ndarray:
    """Monic characteristic polynomials, coefficients low to high, shape (n, 5), from (n, 4) roots."""
    coef = np.zeros((eig.shape[0], 5), dtype=complex)
    coef[:, 0] = 1.0                              # built high to low, then reversed
    for k in range(eig.shape[1]):
        coef[:, 1:k + 2] = coef[:, 1:k + 2] - eig[:, k:k + 1] * coef[:, 0:k + 1]
    return coef.real[:, ::-1]


def scaled(coeffs: np.ndarray, v_max: float) -> list[np.ndarray]:
    """``a[i]``: the coefficients of ``s**i`` as polynomials in ``t = vx / v_max`` (low to high),
    all five scaled together so that the largest is one in size (NaN or inf where they overflow)."""
    with np.errstate(over="ignore", invalid="ignore"):
        c = coeffs * v_max ** np.arange(coeffs.shape[1])
        c = c / np.abs(c).max()
    return [c[i] if i < c.shape[0] else np.zeros(1) for i in range(5)]


def at(a: list[np.ndarray], t: Any) -> list[Any]:
    """The five coefficients ``a_0 .. a_4`` of the polynomial in s at ``t`` (a number or array)."""
    return [P.polyval(t, a[i]) for i in range(5)]


def delta3(a: list[np.ndarray], t: Any) -> Any:
    r"""The Hurwitz determinant :math:`\Delta_3 = a_1 a_2 a_3 - a_0 a_3^2 - a_4 a_1^2` at ``t``:
    zero where a complex pair of roots crosses the imaginary axis."""
    a0, a1, a2, a3, a4 = at(a, t)
    return a1 * a2 * a3 - a0 * a3 * a3 - a4 * a1 * a1


def delta3_polynomial(a: list[np.ndarray]) -> np.ndarray:
    r""":math:`\Delta_3` as a polynomial in t (coefficients low to high; :func:`delta3` evaluates
    the same function more accurately, from the five coefficients at t)."""
    return P.polysub(P.polymul(P.polymul(a[1], a[2]), a[3]),
                     P.polyadd(P.polymul(a[0], P.polymul(a[3], a[3])),
                               P.polymul(a[4], P.polymul(a[1], a[1]))))
