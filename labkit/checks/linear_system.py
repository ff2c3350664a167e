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
    code_text,
    fingerprints,
    point_values,
    split_linear,
)
from .factors import can_vanish, vanishing_factor
from .findings import Finding, failed, passed, summary
from .result import CheckResult, never_raises
from .wrong_model import wrong_model_note

__all__ = ["check_linear_system", "check_state_matrices", "check_test_point", "test_point",
           "test_point_table", "TestPoint"]

TASK4 = "Task 4 (the four linear equations)"
TASK5_AB = "Task 5a (A and B from M, D and C)"
TASK5_DX = "Task 5b (the course's test point)"

_COLUMNS = tuple(CODE_NAME[s] for s in (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS))
_STATE_LABELS = ("x1 = vyc", "x2 = Ozc", "x3 = dGamma", "x4 = Gamma")

_ACCELERATION = "check the acceleration of a CoM measured along axes that turn with the body"
_TIRES = "check the tire model of an axle"
_TIRE_MODEL = ("compare each of your axle forces, symbol for symbol, with the tire model the task "
               "text gives")
_MOMENT = "the moment of the hitch force"
_ABSENT = ("a term is not there at all: check which terms of your Tasks 1–3 did not make it into "
           "this equation")
# mistakes recognised by name: id -> where the slip is and what kind it is (never what is right).
# Private: the catalogue of expected mistakes is not for tab completion.
_MISTAKES: dict[str, Finding] = {
    "gamma_flip": Finding("the hitch angle", "convention",
                          why="the course measures Γ = ψ_t − ψ_c, trailer yaw minus car yaw"),
    "factor2_all": Finding("the tire forces", "factor", why=_TIRES, hint=_TIRE_MODEL),
    "factor2_front": Finding("the front axle force", "factor", why=_TIRES, hint=_TIRE_MODEL),
    "factor2_rear": Finding("the rear axle force", "factor", why=_TIRES, hint=_TIRE_MODEL),
    "factor2_trailer": Finding("the trailer axle force", "factor", why=_TIRES, hint=_TIRE_MODEL),
    "l2t_sign": Finding("the trailer's equations and slip angle", "sign", term="the terms with l2t",
                        hint="l2t is measured from the trailer CoM back to its axle, positive "
                             "when the CoM is ahead of the axle"),
    "l1c_l2c_swap": Finding("the car's lever arms", "lever arm",
                            hint="which axle each of l1c and l2c belongs to"),
    "car_vx_omega": Finding("the car's lateral force balance", "missing", why=_ACCELERATION),
    "trailer_vx_omega": Finding("the trailer's lateral force balance", "missing", why=_ACCELERATION),
    "car_hitch_moment_missing": Finding("the car's yaw moment balance", "missing",
                                        why="every force on the car with a lever arm about its "
                                            "CoM has a moment there"),
    "car_hitch_moment_sign": Finding("the car's yaw moment balance", "sign", term=_MOMENT),
    "trailer_hitch_moment_sign": Finding("the trailer's yaw moment balance", "sign", term=_MOMENT),
    "hitch_force_sign": Finding("the hitch forces", "sign",
                                hint="the car and the trailer pull on each other at the hitch"),
    "car_lever_swap_moment": Finding("the car's yaw moment balance", "lever arm",
                                     hint="which axle each of l1c and l2c belongs to"),
    "trailer_frame_term": Finding("the trailer's lateral acceleration (Task 3b)", "missing",
                                  why="the change from the car's to the trailer's frame"),
    "trailer_slip_gamma": Finding("the trailer slip angle (Task 3c)", "missing",
                                  why="the hitch angle turns the trailer's frame against the car's"),
    "delta_t_sign": Finding("the inputs", "sign", term="δt"),
    "deltaM_sign": Finding("the inputs", "sign", term="ΔM"),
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
        problem = _determinant_problem(model)
        if problem:
            return CheckResult(TASK4, False, problem)
        return passed(TASK4, "all four equations hold for the car–trailer dynamics, and together "
                             "they give the right A = M⁻¹D and B = M⁻¹C")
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
        one = _MISTAKES[common]
        return failed(TASK4, [one], f"{message}: {verb} a model with one slip, {summary([one])}")
    findings = []
    for i in bad:
        mistake, misfit = explained[i]
        if mistake:
            m = _MISTAKES[mistake]
            findings.append(dataclasses.replace(m, place=f"f_{i + 1} fits a model with one slip, "
                                                          f"in {m.place}"))
        else:
            findings.append(misfit(f"f_{i + 1}"))
    return failed(TASK4, findings, f"{message}: {summary(findings)}")


@never_raises(TASK5_AB)
def check_state_matrices(A: Any, B: Any, M: Any, D: Any, C: Any) -> CheckResult:
    """Task 5a: A and B computed from numeric M, D, C (``A = M⁻¹D``, ``B = M⁻¹C``).

    Parameters
    ----------
    A, B : array_like, shapes (4, 4) and (4, 3)
        The student's matrices.
    M, D, C : array_like
        The numeric matrices they were computed from (``model.matrices(params, vx)``); all-zero
        ``D`` or ``C`` are refused (no car–trailer model has them, and they would make any zero
        ``A`` or ``B`` pass).
    """
    try:
        A, B = _array(A, "A", (4, 4)), _array(B, "B", (4, 3))
        M, D, C = _array(M, "M", (4, 4)), _array(D, "D", (4, 4)), _array(C, "C", (4, 3))
    except AnswerError as exc:
        return CheckResult(TASK5_AB, False, str(exc))
    for name, X in (("D", D), ("C", C)):
        if not X.any():
            return CheckResult(TASK5_AB, False, f"{name} is all zeros, which no car–trailer model "
                               "gives: pass the M, D and C of your model (model.matrices(params, vx))")
    try:
        Minv = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        return CheckResult(TASK5_AB, False, "M is singular: the equations do not determine ẋ")
    findings = []
    for name, X, Y, label in (("A", A, D, "D"), ("B", B, C, "C")):
        if _solves(M, X, Y):
            continue
        definition = f"compare what you computed with the definition of {name} in the task text"
        if name == "A" and _close(X, D @ Minv):
            findings.append(Finding(name, "order", why="matrix products do not commute",
                                    hint=definition))
        elif _close(X, M @ Y):
            findings.append(Finding(name, "inverse", why=definition))
        elif _close(X, Y):
            findings.append(Finding(name, "missing factor", why=definition))
        else:
            findings.append(Finding(name, "wrong", why=f"M {name} differs from {label}"))
    if not findings:
        return passed(TASK5_AB, "M A = D and M B = C hold (to rounding)")
    return failed(TASK5_AB, findings,
                  f"A and B are not right yet: {summary(findings)}" if len(findings) > 1 else None)


@never_raises(TASK5_DX)
def check_test_point(dx: Any, A: Any = None, B: Any = None, equations: Any = None, *,
                     variant: Any = None) -> CheckResult:
    """Task 5b: ẋ at the course's test point, computed from the student's own A and B.

    Parameters
    ----------
    dx : array_like, shape (4,)
        ẋ = A x + B u at the test point (see :func:`test_point`).
    A, B : array_like, shapes (4, 4) and (4, 3)
        The student's matrices at the test speed (Task 5a).  ``dx`` must be ``A x + B u`` of
        these, so that numbers copied from ``dx_correct`` do not pass.
    equations : sequence of four expressions, optional
        The equations behind ``A`` and ``B``; if given, ``A`` and ``B`` must be what they give
        at the parameter values (Table 1, or the student's variant) and the test speed, and a
        mismatch is explained by :func:`check_linear_system`.
    variant : labkit.variants.Variant, optional
        Whose parameters and ``dx_correct`` (default: the session's, :func:`labkit.variants.current`).

    Returns
    -------
    CheckResult
        Passed when ``dx`` is ``A x + B u`` and agrees with ``dx_correct`` to its four decimals.
    """
    variant = _variant(variant)
    tp = test_point(variant)
    values = "the Table 1 values" if variant.number == 0 else "the values of your variant"
    if A is None or B is None:
        return CheckResult(TASK5_DX, False, "pass your A and B too: check_test_point(dx, A, B, f)")
    try:
        dx = _array(dx, "dx", (4,))
        A, B = _array(A, "A", (4, 4)), _array(B, "B", (4, 3))
    except AnswerError as exc:
        return CheckResult(TASK5_DX, False, str(exc))
    own = A @ tp.x + B @ tp.u
    if not _close(dx, own):
        return failed(TASK5_DX, [_dx_slip(dx, A, B, tp)])
    note: tuple[str, ...] = ()
    if equations is not None:
        mine = _state_space_at_test_point(equations, tp.vx, variant.params)
        if mine is not None and not (_close(A, mine[0]) and _close(B, mine[1])):
            return failed(TASK5_DX, [Finding("A and B", "not own", why=(
                f"they are not what your equations give at {values} and vx = 1 m/s; "
                "compute them as in Task 5a"))])
        if mine is not None:
            note = wrong_model_note(list(equations), "this dx is")
    # dx_correct has four decimals: a right answer is within half a unit of the last one
    # (5e-5); 1e-9 relative covers floating-point rounding of numbers of order 400.
    off = np.abs(dx - tp.dx_correct) > 5e-5 + 1e-9 * np.abs(tp.dx_correct)
    if not off.any():
        return passed(TASK5_DX, "dx = A x + B u of your A and B, and it agrees with dx_correct to "
                                "the four decimals given", note)
    which = ", ".join(_STATE_LABELS[i] for i in np.flatnonzero(off))
    message = (f"dx is A x + B u of your A and B, but it differs from dx_correct in the "
               f"derivative of {which}: A and B are not those of the car–trailer model yet")
    if equations is None:
        return CheckResult(TASK5_DX, False, message, (
            "pass your equations f as well (check_test_point(dx, A, B, f)) to find out where",))
    verdict = check_linear_system(equations)
    if verdict.passed:
        return CheckResult(TASK5_DX, False, message, (
            "your equations are right, so the difference comes from the numbers: use "
            f"{'the Table 1 parameters' if variant.number == 0 else 'your variant (params)'}, "
            "vx = 1 m/s and the test point's x and u, with A = M⁻¹D and B = M⁻¹C",))
    return CheckResult(TASK5_DX, False, message, (verdict.message, *verdict.details))


def _dx_slip(dx: np.ndarray, A: np.ndarray, B: np.ndarray, tp: TestPoint) -> Finding:
    """Why ``dx`` is not ``A x + B u``: a recognised slip in computing it, numbers typed in, or
    neither.  Only numbers that match ``dx_correct`` and no slip of the student's own A and B
    are called typed in or copied."""
    x, u = tp.x, tp.u
    own = "of the A and B you passed"
    candidates = [
        (A @ x, Finding("dx", "missing", why="your dx is A x alone: the part of the inputs is not "
                                             "there")),
        (B @ u, Finding("dx", "missing", why="your dx is B u alone: the part of the states is not "
                                             "there")),
        (A @ x - B @ u, Finding("dx", "sign", term="the part of the inputs")),
        (B @ u - A @ x, Finding("dx", "sign", term="the part of the states")),
        (-(A @ x + B @ u), Finding("dx", "sign", term="dx as a whole")),
        (x @ A + B @ u, Finding("dx", "order", term="x and A",
                                why="matrix products do not commute: A x is not x A")),
    ]
    # angles converted between degrees and radians: δf, δt (u) and Ω_zc, Γ̇, Γ (x)
    angle_u, angle_x = np.array([1.0, 1.0, 0.0]), np.array([0.0, 1.0, 1.0, 1.0])
    units = Finding("dx", "units", term="the angles", why=(
        "your dx is A x + B u with angles converted between degrees and radians; A, B and the "
        "test point all use rad and rad/s"))
    for c in (np.pi / 180, 180 / np.pi):
        xs, us = np.where(angle_x > 0, c * x, x), np.where(angle_u > 0, c * u, u)
        candidates += [(A @ xs + B @ u, units), (A @ x + B @ us, units), (A @ xs + B @ us, units)]
    for perm in itertools.permutations(range(3)):
        if perm != (0, 1, 2):
            candidates.append((A @ x + B @ u[list(perm)], Finding("dx", "entry order",
                               term="the inputs", why="your dx is A x + B u with the inputs "
                               "in another order than u = [δf, δt, ΔM]")))
    for perm in itertools.permutations(range(4)):
        if perm != (0, 1, 2, 3):
            candidates.append((A @ x[list(perm)] + B @ u, Finding("dx", "entry order",
                               term="the states", why="your dx is A x + B u with the states "
                               "in another order than x = [v_yc, Ω_zc, Γ̇, Γ]")))
    for value, finding in candidates:
        if _close(dx, value):
            return finding
    # typed in from dx_correct or from a printout: the two or more decimals a person copies
    # (0.01 relative, 0.01 absolute for the entry 1.0) but not A x + B u of any slip above
    if np.all(np.abs(dx - tp.dx_correct) <= 0.01 * np.abs(tp.dx_correct) + 0.01):
        return Finding("dx", "copied", why=(
            f"these numbers match dx_correct, but they are not A x + B u {own} at the test point "
            "(tp.x, tp.u); compute dx from them in the cell"))
    return Finding("dx", "wrong", why=(
        f"it is not A x + B u {own} at the test point (tp.x, tp.u), nor a slip in computing it "
        "that this check knows; compute dx from the A and B you pass"))


def _state_space_at_test_point(equations: Any, vx: float, params):
    """A and B of the equations at ``params`` and ``vx``, or None if that cannot be had."""
    try:
        return _model(equations).state_space(params, vx)
    except (AnswerError, ModelError):
        return None  # the equations' own problems are reported where dx differs


def _variant(variant: Any):
    """``variant``, or the session's (a variant, or Table 1 in a course without variants)."""
    from .. import variants

    if variant is None:
        return variants.current()
    if not isinstance(variant, variants.Variant):
        raise TypeError(f"variant must be a labkit.variants.Variant, got {type(variant).__name__}")
    return variant


def test_point(variant: Any = None) -> TestPoint:
    """The course's test point (speed, state, inputs) and its expected derivative.

    ``dx_correct`` is that of ``variant`` (default: the session's, see :mod:`labkit.variants`):
    the course's four-decimal one for Table 1, the reference model's for a student's variant.
    """
    tp = fingerprints()["test_point"]
    return TestPoint(float(tp["vx"]), np.array(tp["x"], float), np.array(tp["u"], float),
                     np.array(_variant(variant).dx_correct, float))


test_point.__test__ = False  # a function, not a pytest test


def test_point_table(dx: Any, variant: Any = None) -> str:
    """A small text table of ``dx`` next to ``dx_correct`` (four decimals, columns aligned)."""
    tp = test_point(variant)
    try:
        mine = [f"{v:.4f}" for v in _array(dx, "dx", (4,))]
    except AnswerError:
        mine = ["-"] * 4  # not computed yet
    ref = [f"{v:.4f}" for v in tp.dx_correct]
    w1 = max(len("dx"), *map(len, mine))
    w2 = max(len("dx_correct"), *map(len, ref))
    lines = [f"{'state':<13}{'dx':>{w1}}  {'dx_correct':>{w2}}"]
    for label, value, r in zip(_STATE_LABELS, mine, ref, strict=True):
        lines.append(f"{label:<13}{value:>{w1}}  {r:>{w2}}")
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
    problem = _table1_problem(exprs, terms) or _vanishing_problem(exprs, variables, terms)
    if problem:
        raise AnswerError(problem)
    return LinearModel.from_equations(exprs)


def _vanishing_problem(exprs: Sequence[sp.Expr], variables: Sequence[sp.Symbol],
                       terms: Sequence[Mapping]) -> str | None:
    """An equation, or the four together, that say nothing at some speed or parameter value.

    The fingerprint points cannot see a factor such as ``vx - 10``: the equation is right
    wherever the factor is not zero.  A model must be right at every speed and parameter value.
    """
    for i, (e, coefficients) in enumerate(zip(exprs, terms, strict=True), 1):
        found = vanishing_factor(e, variables, coefficients)
        if found:
            how, factor = found
            verb = "divides by" if how == "divides" else "is multiplied by"
            return Finding(f"f_{i}", "vanishing factor", why=(
                f"it {verb} {code_text(factor)}, which is zero for some speed or parameter "
                "values; the equations must determine ẋ at every speed and for every car and "
                "trailer")).text()
    return None


def _determinant_problem(model: LinearModel) -> str | None:
    """Right equations combined with a factor that can vanish: M singular somewhere, or None.

    Only asked of equations that fit the dynamics (a wrong model may well be singular somewhere,
    and its mistake is the better message).
    """
    num, den = sp.fraction(sp.cancel(sp.together(model.M.det())))
    if num == 0:
        return None
    for factor, _ in sp.factor_list(num)[1] + sp.factor_list(den)[1]:
        if can_vanish(factor):
            return Finding("the four equations together", "vanishing factor", why=(
                f"the determinant of their derivative terms has the factor {code_text(factor)}, "
                "which is zero for some speed or parameter values: there they do not determine "
                "ẋ; an equation was combined with another using a factor that can vanish"
            )).text()
    return None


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


def _misfit(rows: list, i: int, reference: Sequence[_AB]) -> Callable[[str], Finding]:
    """Which terms of f_i do not fit: the combination of the dynamics matching most terms."""
    off: set[int] = set()
    for rows_k, ab in zip(rows, reference, strict=True):
        off |= _sparsest_residual(rows_k[i], ab.basis())
    if len(off) > 5:
        return lambda place: Finding(place, "misfit", why="most of its terms do not fit together; "
                                                          "check the equation as a whole")
    # only terms the student wrote are named (rule 4 of labkit.checks.findings)
    written = [c for c in sorted(off) if any(rows_k[i][c] != 0 for rows_k in rows)]
    absent = len(written) < len(off)
    if not written:
        return lambda place: Finding(place, "missing", why=_ABSENT)
    names = [_COLUMNS[c] for c in written]
    term = f"its term{'s' if len(names) > 1 else ''} in {', '.join(names)}"
    why = f"and {_ABSENT}" if absent else ""
    return lambda place: Finding(place, "misfit", term=term, why=why)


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
