r"""Checks for Tasks 4 and 5: the four linear equations, A and B, and the course's test point.

Only :math:`A = M^{-1} D` and :math:`B = M^{-1} C` are unique, so the equations are judged by
them.  An equation :math:`0 = f_i = -M_i \dot x + D_i x + C_i u` holds on every trajectory of
:math:`\dot x = A x + B u` exactly when :math:`D_i = M_i A` and :math:`C_i = M_i B`; this is
tested for each :math:`f_i` separately, in exact arithmetic, at the fingerprint points.  Any
scaling, reordering or combination of correct equations passes, and an equation that fails is
named together with the terms that do not fit.  Typical mistakes are recognised as well: a row
that is consistent with a mistaken model (stored as numbers, or obtained from the reference by a
change of convention or of parameters) is reported with that mistake.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from .. import symbols as S
from ..linear_model import LinearModel, ModelError
from ._exact import (
    CODE_NAME,
    SYMBOL,
    AnswerError,
    as_expression,
    fingerprints,
    point_values,
    split_linear,
)
from .result import CheckResult, never_raises

__all__ = ["check_linear_system", "check_state_matrices", "check_test_point", "test_point",
           "test_point_table", "TestPoint", "MISTAKES"]

TASK4 = "Task 4 (the four linear equations)"
TASK5_AB = "Task 5 (A and B from M, D and C)"
TASK5_DX = "Task 5 (the course's test point)"

_COLUMNS = tuple(CODE_NAME[s] for s in (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS))
_STATE_LABELS = ("x1 = vyc", "x2 = Ozc", "x3 = dGamma", "x4 = Gamma")

#: mistakes recognised by name: id -> what is wrong (never what is right)
MISTAKES: dict[str, str] = {
    "gamma_flip": "the hitch angle is measured the other way round (the course uses "
                  "Γ = ψ_t − ψ_c, trailer yaw minus car yaw)",
    "factor2_all": "the tire forces lack the factor 2 (each axle has two tires)",
    "factor2_front": "the front axle force lacks the factor 2 (two tires per axle)",
    "factor2_rear": "the rear axle force lacks the factor 2 (two tires per axle)",
    "factor2_trailer": "the trailer axle force lacks the factor 2 (two tires per axle)",
    "l2t_sign": "l2t enters with the wrong sign (it is measured from the trailer CoM back to the "
                "axle, positive when the CoM is ahead of the axle)",
    "l1c_l2c_swap": "l1c and l2c are swapped (l1c: CoM to front axle, l2c: CoM to rear axle)",
    "car_vx_omega": "the car's lateral force balance lacks the v_x Ω_zc term",
    "trailer_vx_omega": "the trailer's lateral force balance lacks the v_x Ω_zt term",
    "car_hitch_moment_missing": "the moment of the hitch force about the car CoM (lever arm l3c) "
                                "is missing",
    "car_hitch_moment_sign": "the moment of the hitch force about the car CoM has the wrong sign",
    "trailer_hitch_moment_sign": "the moment of the hitch force about the trailer CoM has the "
                                 "wrong sign",
    "hitch_force_sign": "the hitch forces are related with the wrong sign (car and trailer feel "
                        "opposite forces at the hitch)",
    "car_lever_swap_moment": "l1c and l2c are swapped in the car's yaw moment balance",
    "trailer_frame_term": "v̇_yt lacks the term from changing to the trailer frame (Task 3b)",
    "trailer_slip_gamma": "the trailer slip angle lacks the hitch-angle term (Task 3c)",
    "delta_t_sign": "the trailer steering angle δt enters with the wrong sign",
    "deltaM_sign": "the torque-vectoring moment ΔM enters with the wrong sign",
}

# mistakes found by evaluating the student's model at changed parameters (no stored data)
_PARAMETER_MISTAKES: dict[str, Callable[[dict], dict]] = {
    "factor2_all": lambda p: {**p, S.kf: 2 * p[S.kf], S.kr: 2 * p[S.kr], S.kt: 2 * p[S.kt]},
    "factor2_front": lambda p: {**p, S.kf: 2 * p[S.kf]},
    "factor2_rear": lambda p: {**p, S.kr: 2 * p[S.kr]},
    "factor2_trailer": lambda p: {**p, S.kt: 2 * p[S.kt]},
    "l2t_sign": lambda p: {**p, S.l2t: -p[S.l2t]},
    "l1c_l2c_swap": lambda p: {**p, S.l1c: p[S.l2c], S.l2c: p[S.l1c]},
}
_SYMBOL_HINTS = {
    **{SYMBOL[n]: "a hitch force: eliminate it with one of the equations of motion"
       for n in ("Fyhc", "Fyht")},
    **{SYMBOL[n]: "a tire force: substitute the tire model F = 2 k α" for n in ("Fyf", "Fyr", "Fyt")},
    **{SYMBOL[n]: "a slip angle: substitute your answer to Task 3c"
       for n in ("alpha_f", "alpha_r", "alpha_t")},
    **{SYMBOL[n]: "a trailer quantity: substitute your answers to Task 3"
       for n in ("vyt", "Ozt", "vyt_dot", "Ozt_dot")},
}


@dataclasses.dataclass(frozen=True)
class TestPoint:
    """The course's test point for Task 5 and the derivative it expects.

    Attributes
    ----------
    vx : float
        Speed [m/s].
    x : ndarray, shape (4,)
        State [v_yc, Ω_zc, Γ̇, Γ].
    u : ndarray, shape (3,)
        Inputs [δf, δt, ΔM].
    dx_correct : ndarray, shape (4,)
        The expected ẋ as the course gives it (four decimals).
    """

    __test__ = False  # not a pytest test class despite its name

    vx: float
    x: np.ndarray
    u: np.ndarray
    dx_correct: np.ndarray


# ---------------------------------------------------------------------------------------------
# public checks


@never_raises(TASK4)
def check_linear_system(f: Any) -> CheckResult:
    r"""Task 4/5: judge four equations :math:`0 = f_i(\dot x, x, u)` by the A and B they give.

    Parameters
    ----------
    f : sequence of four sympy expressions (or ``Eq``)
        Written with :mod:`labkit.symbols`; hitch forces, tire forces and slip angles eliminated.

    Returns
    -------
    CheckResult
        Passed when every :math:`f_i` holds on all trajectories of the reference dynamics and
        the four determine :math:`\dot x`; otherwise the message names the equations that do not
        fit and, where recognised, the mistake.
    """
    try:
        model = _model(f)
        rows = _rows_at_points(model)
    except (AnswerError, ModelError) as exc:
        return CheckResult(TASK4, False, str(exc))
    data = fingerprints()["linear_system"]
    reference = [_AB(entry) for entry in data["reference"]]
    bad = [i for i in range(4) if not _row_fits(rows, i, reference)]
    if not bad:
        return CheckResult(TASK4, True, "all four equations hold for the car–trailer dynamics, "
                                        "and together they give the right A = M⁻¹D and B = M⁻¹C")
    explained = _explain(model, rows, bad, reference, data["mutants"])
    names = [f"f_{i + 1}" for i in bad]
    good = [f"f_{i + 1}" for i in range(4) if i not in bad]
    message = (f"{_join(names)} {'does' if len(bad) == 1 else 'do'} not hold for the car–trailer "
               "dynamics")
    if good:
        message += f" ({_join(good)} {'is' if len(good) == 1 else 'are'} fine)"
    common = explained.pop("all", None)
    if common:
        verb = "it fits" if len(bad) == 1 else "they fit"
        return CheckResult(TASK4, False, f"{message}: {verb} a model in which {MISTAKES[common]}")
    details = tuple(f"f_{i + 1}: " + (f"fits a model in which {MISTAKES[m]}" if m else text)
                    for i in bad for m, text in [explained[i]])
    return CheckResult(TASK4, False, message, details)


@never_raises(TASK5_AB)
def check_state_matrices(A: Any, B: Any, M: Any, D: Any, C: Any) -> CheckResult:
    """Task 5: A and B computed from numeric M, D, C (``A = M⁻¹D``, ``B = M⁻¹C``).

    Parameters
    ----------
    A, B : array_like, shapes (4, 4) and (4, 3)
        The student's matrices.
    M, D, C : array_like
        The numeric matrices they were computed from (``model.matrices(params, vx)``).
    """
    try:
        A, B = _array(A, "A", (4, 4)), _array(B, "B", (4, 3))
        M, D, C = _array(M, "M", (4, 4)), _array(D, "D", (4, 4)), _array(C, "C", (4, 3))
    except AnswerError as exc:
        return CheckResult(TASK5_AB, False, str(exc))
    try:
        Minv = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        return CheckResult(TASK5_AB, False, "M is singular: the equations do not determine ẋ")
    findings = []
    for name, X, Y, label in (("A", A, D, "D"), ("B", B, C, "C")):
        if _solves(M, X, Y):
            continue
        if name == "A" and _close(X, D @ Minv):
            findings.append("A looks like D M⁻¹; A = M⁻¹D means solving M A = D "
                            "(np.linalg.solve(M, D))")
        elif _close(X, M @ Y):
            findings.append(f"{name} is M times {label}; it should be M⁻¹ times {label} "
                            "(np.linalg.solve)")
        elif _close(X, Y):
            findings.append(f"{name} equals {label}: the factor M⁻¹ is missing")
        else:
            findings.append(f"M {name} differs from {label}, so {name} is not M⁻¹{label}")
    if not findings:
        return CheckResult(TASK5_AB, True, "M A = D and M B = C hold (to rounding)")
    return CheckResult(TASK5_AB, False, "; ".join(findings))


@never_raises(TASK5_DX)
def check_test_point(dx: Any, equations: Any = None) -> CheckResult:
    """Task 5: compare ẋ at the course's test point with ``dx_correct``.

    Parameters
    ----------
    dx : array_like, shape (4,)
        ẋ = A x + B u at the test point (see :func:`test_point`).
    equations : sequence of four expressions, optional
        The equations behind ``dx``; if given, a mismatch is explained by
        :func:`check_linear_system`.
    """
    tp = test_point()
    try:
        dx = _array(dx, "dx", (4,))
    except AnswerError as exc:
        return CheckResult(TASK5_DX, False, str(exc))
    # dx_correct has four decimals: a right answer is within half a unit of the last one
    # (5e-5); 1e-9 relative covers floating-point rounding of numbers of order 400.
    off = np.abs(dx - tp.dx_correct) > 5e-5 + 1e-9 * np.abs(tp.dx_correct)
    if not off.any():
        return CheckResult(TASK5_DX, True, "dx agrees with dx_correct to the four decimals given")
    which = ", ".join(_STATE_LABELS[i] for i in np.flatnonzero(off))
    message = f"dx differs from dx_correct in the derivative of {which}"
    if equations is None:
        return CheckResult(TASK5_DX, False, message)
    verdict = check_linear_system(equations)
    if verdict.passed:
        return CheckResult(TASK5_DX, False, message, (
            "your equations are right, so the difference comes from the numbers: use the Table 1 "
            "parameters, vx = 1 m/s and the test point's x and u, with A = M⁻¹D and B = M⁻¹C",))
    return CheckResult(TASK5_DX, False, message, (verdict.message, *verdict.details))


def test_point() -> TestPoint:
    """The course's test point (speed, state, inputs) and its expected derivative."""
    tp = fingerprints()["test_point"]
    return TestPoint(float(tp["vx"]), np.array(tp["x"], float), np.array(tp["u"], float),
                     np.array(tp["dx_correct"], float))


test_point.__test__ = False  # a function, not a pytest test


def test_point_table(dx: Any) -> str:
    """A small text table of ``dx`` next to ``dx_correct`` (four decimals)."""
    tp = test_point()
    try:
        mine = [f"{v:>12.4f}" for v in _array(dx, "dx", (4,))]
    except AnswerError:
        mine = [f"{'-':>12}"] * 4  # not computed yet
    lines = [f"{'state':<13}{'dx':>12}{'dx_correct':>13}"]
    for label, value, ref in zip(_STATE_LABELS, mine, tp.dx_correct, strict=True):
        lines.append(f"{label:<13}{value}{ref:>13.4f}")
    return "\n".join(lines)


test_point_table.__test__ = False


# ---------------------------------------------------------------------------------------------
# the analysis


class _AB:
    """Exact A and B at one fingerprint point."""

    def __init__(self, entry: Mapping[str, Any]):
        self.A = [[Fraction(v) for v in row] for row in entry["A"]]
        self.B = [[Fraction(v) for v in row] for row in entry["B"]]

    def flipped(self) -> _AB:
        out = object.__new__(_AB)
        t = [1, 1, -1, -1]
        out.A = [[t[r] * self.A[r][c] * t[c] for c in range(4)] for r in range(4)]
        out.B = [[t[r] * self.B[r][c] for c in range(3)] for r in range(4)]
        return out

    def basis(self) -> list[list[Fraction]]:
        """The 4 x 11 matrix [-I | A | B]: the coefficients of 0 = -ẋ + A x + B u."""
        return [[Fraction(-int(r == c)) for c in range(4)] + self.A[r] + self.B[r] for r in range(4)]


def _model(f: Any) -> LinearModel:
    if f is None:
        raise AnswerError("no answer yet: write the four equations f = [f1, f2, f3, f4] above")
    if isinstance(f, (str, bytes, sp.Expr)):
        raise AnswerError(f"expected a list of four equations, got {type(f).__name__}")
    try:
        items = list(f)  # a list, a tuple, or a sympy Matrix of four entries
    except TypeError:
        raise AnswerError(f"expected a list of four equations, got {type(f).__name__}") from None
    if len(items) != 4:
        raise AnswerError(f"expected exactly four equations (one per state), got {len(items)}")
    exprs = [as_expression(e, f"f_{i}") for i, e in enumerate(items, 1)]
    # read the terms here first: the messages then use the code names students type
    variables = [*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS]
    allowed = [*S.PARAMETERS.values(), S.vx]
    terms = [split_linear(e, variables, allowed, f"f_{i}", _SYMBOL_HINTS)
             for i, e in enumerate(exprs, 1)]
    problem = _table1_problem(exprs, terms)
    if problem:
        raise AnswerError(problem)
    return LinearModel.from_equations(exprs)


def _table1_problem(exprs: Sequence[sp.Expr], terms: Sequence[Mapping]) -> str | None:
    """Why the equations cannot determine ẋ at the Table 1 values (where l2t = 0), or None.

    The fingerprint points all have l2t ≠ 0, so a model that only fails at l2t = 0 (an equation
    multiplied by l2t, say) would fit them; the course's own parameters are l2t = 0.
    """
    where = "when l2t = 0 (Table 1: the trailer CoM right above its axle)"
    for i, e in enumerate(exprs, 1):
        at_zero = e.xreplace({S.l2t: sp.S.Zero})
        if at_zero.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            return (f"f_{i} divides by l2t, which is 0 in Table 1 (the trailer CoM right above its "
                    "axle), so at the course's values it is undefined; write it without dividing "
                    "by l2t")
        if e != 0 and sp.cancel(sp.together(at_zero)) == 0:
            return (f"f_{i} vanishes {where}: it is multiplied by l2t, so at the course's values "
                    "it says nothing and M is singular there; take the factor l2t out")
    M = sp.Matrix([[-row.get(v, 0) for v in S.STATE_DERIVATIVES] for row in terms])
    generic = point_values(fingerprints()["points"][0])
    if M.xreplace(generic).det() == 0:
        return None  # singular everywhere: LinearModel.from_equations says so
    M1 = M.xreplace(_table1_values())
    if sp.cancel(sp.together(M1.det())) != 0:
        return None
    rows = [f"f_{r + 1}" for r in range(4) if all(sp.cancel(e) == 0 for e in M1.row(r))]
    if rows:
        which = _join(rows)
        return (f"the derivative terms of {which} all vanish {where}, so M is singular at the "
                f"Table 1 values and the equations do not determine ẋ there; check how l2t "
                f"enters the derivative terms of {which}")
    return ("M is singular at the Table 1 values (where l2t = 0): there the four equations do not "
            "determine ẋ; check how l2t enters the derivative terms")


def _table1_values() -> dict[sp.Symbol, sp.Rational]:
    """The parameters of Table 1 (params.yaml) as exact numbers; vx stays a symbol."""
    from ..params import ParamsError, load_params

    try:
        values = load_params().to_dict()
    except ParamsError:  # no params.yaml: any point with l2t = 0 tells the same
        point = point_values(fingerprints()["points"][0])
        point.pop(S.vx)
        return {**point, S.l2t: sp.S.Zero}
    return {S.PARAMETERS[name]: sp.Rational(repr(float(v))) for name, v in values.items()}


def _rows_at_points(model: LinearModel, transform: Callable[[dict], dict] | None = None):
    """Coefficient rows [-M_i | D_i | C_i] of each f_i at each fingerprint point (exact)."""
    entries = [-e for e in model.M] + list(model.D) + list(model.C)
    out = []
    for point in fingerprints()["points"]:
        values = point_values(point)
        if transform is not None:
            values = transform(values)
        numbers = []
        for e in entries:
            v = e.xreplace(values)
            if not v.is_Rational:
                raise AnswerError("a coefficient is not a rational expression of the parameters "
                                  "(sqrt, pi, ...?)")
            numbers.append(Fraction(int(v.p), int(v.q)))
        m, d, c = numbers[:16], numbers[16:32], numbers[32:]
        out.append([m[4 * i:4 * i + 4] + d[4 * i:4 * i + 4] + c[3 * i:3 * i + 3] for i in range(4)])
    return out


def _row_fits(rows: list, i: int, models: Sequence[_AB]) -> bool:
    for rows_k, ab in zip(rows, models, strict=True):
        w = rows_k[i]
        lam = [-x for x in w[:4]]  # λ = M_i
        basis = ab.basis()
        for c in range(4, 11):
            if sum(lam[r] * basis[r][c] for r in range(4)) != w[c]:
                return False
    return True


def _explain(model, rows, bad, reference, mutants) -> dict[Any, Any]:
    """Per bad row: (recognised mistake or None, misfit); under "all": a mistake fitting all."""
    candidates: list[tuple[str, list, list[_AB]]] = [
        ("gamma_flip", rows, [ab.flipped() for ab in reference])]
    for name, transform in _PARAMETER_MISTAKES.items():
        try:
            candidates.append((name, _rows_at_points(model, transform), reference))
        except AnswerError:
            continue
    for name, entries in mutants.items():
        candidates.append((name, rows, [_AB(e) for e in entries]))
    fits = {name: {i for i in range(4) if _row_fits(r, i, models)} for name, r, models in candidates}
    out: dict[Any, Any] = {}
    # best: a mistaken model that all four equations fit (it is then exactly the student's
    # model); next best: one that explains every equation that does not hold
    whole = next((name for name, rows_fit in fits.items() if len(rows_fit) == 4), None)
    out["all"] = whole or next((name for name, rows_fit in fits.items() if set(bad) <= rows_fit),
                               None)
    for i in bad:
        match = next((name for name, rows_fit in fits.items() if i in rows_fit), None)
        out[i] = (match, _misfit(rows, i, reference))
    return out


def _misfit(rows: list, i: int, reference: Sequence[_AB]) -> str:
    """Which terms of f_i do not fit: the combination of the dynamics matching most terms."""
    off: set[int] = set()
    for rows_k, ab in zip(rows, reference, strict=True):
        off |= _sparsest_residual(rows_k[i], ab.basis())
    names = [_COLUMNS[c] for c in sorted(off)]
    if len(names) > 5:
        return "most of its terms do not fit together; check the equation as a whole"
    return f"its term(s) in {', '.join(names)} do not fit with its other terms"


def _sparsest_residual(w: list[Fraction], basis: list[list[Fraction]]) -> set[int]:
    """Columns where w differs from the row λ·basis that agrees with w in the most columns."""
    def misfit(lam):
        return {c for c in range(11) if sum(lam[r] * basis[r][c] for r in range(4)) != w[c]}

    best = misfit([-x for x in w[:4]])  # λ from the derivative terms
    if len(best) <= 1:
        return best
    for j, c in itertools.product(range(4), range(4, 11)):
        cols = [c if k == j else k for k in range(4)]
        lam = _solve_row([[basis[r][col] for col in cols] for r in range(4)], [w[col] for col in cols])
        if lam is not None:
            trial = misfit(lam)
            if len(trial) < len(best):
                best = trial
    return best


def _solve_row(P: list[list[Fraction]], w: list[Fraction]) -> list[Fraction] | None:
    """λ with λ P = w (P square), or None if P is singular."""
    n = len(w)
    a = [[P[r][c] for r in range(n)] + [w[c]] for c in range(n)]  # P^T λ = w
    for col in range(n):
        piv = next((r for r in range(col, n) if a[r][col] != 0), None)
        if piv is None:
            return None
        a[col], a[piv] = a[piv], a[col]
        for r in range(n):
            if r != col and a[r][col] != 0:
                factor = a[r][col] / a[col][col]
                a[r] = [x - factor * y for x, y in zip(a[r], a[col], strict=True)]
    return [a[r][n] / a[r][r] for r in range(n)]


# ---------------------------------------------------------------------------------------------
# small helpers


def _array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    if value is None:
        raise AnswerError(f"{name} is None: no answer yet")
    try:
        arr = np.asarray(sp.Matrix(value).evalf() if isinstance(value, sp.MatrixBase) else value,
                         dtype=float)
    except (TypeError, ValueError):
        raise AnswerError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if len(shape) == 1 and arr.size == shape[0]:
        arr = arr.reshape(shape)  # a column or row vector is fine for dx
    if arr.shape != shape:
        raise AnswerError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise AnswerError(f"{name} contains inf or nan")
    return arr


def _close(X: np.ndarray, Y: np.ndarray) -> bool:
    # float64 results of the same 4x4 solve agree to ~1e-12 relative (cond(M) is below ~1e4 for
    # the lab's parameters); a formula mistake changes entries at order one.
    return bool(np.linalg.norm(X - Y) <= 1e-9 * (np.linalg.norm(X) + np.linalg.norm(Y)))


def _solves(M: np.ndarray, X: np.ndarray, Y: np.ndarray) -> bool:
    """M X = Y to rounding (same reasoning as :func:`_close`)."""
    scale = np.linalg.norm(M) * np.linalg.norm(X) + np.linalg.norm(Y)
    return bool(np.linalg.norm(M @ X - Y) <= 1e-9 * scale)


def _join(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
