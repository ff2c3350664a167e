r"""Checks for Tasks 4 and 5: the four linear equations, A and B, and the course's test point.

Only :math:`A = M^{-1} D` and :math:`B = M^{-1} C` are unique, so the equations are judged by
them.  An equation :math:`0 = f_i = -M_i \dot x + D_i x + C_i u` holds on every trajectory of
:math:`\dot x = A x + B u` exactly when :math:`D_i = M_i A` and :math:`C_i = M_i B`; this is
tested for each :math:`f_i` separately, in exact arithmetic, at the fingerprint points.  Any
scaling, reordering or combination of correct equations passes, and an equation that fails is
named together with the terms that do not fit.  Typical mistakes are recognised as well: a row
that is consistent with a mistaken model (stored as numbers, or obtained from the reference by a
change of convention or of parameters) is reported with that mistake
(:mod:`labkit.checks.equation_terms`).  The test point and what a wrong ``dx`` there shows are in
:mod:`labkit.checks.testpoint`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp

from .. import symbols as S
from ..linear_model import LinearModel, ModelError
from ._arrays import as_array, close, solves
from ._exact import (
    SYMBOL,
    AnswerError,
    as_expression,
    code_text,
    fingerprints,
    point_values,
    split_linear,
)
from .equation_terms import ExactAB, explain, row_fits, rows_at_points
from .factors import can_vanish, vanishing_factor
from .findings import Finding, failed, passed, summary, unseen
from .result import CheckResult, never_raises
from .testpoint import STATE_LABELS, TestPoint, dx_slip, session_variant, test_point, test_point_table

__all__ = ["check_linear_system", "check_state_matrices", "check_test_point", "test_point",
           "test_point_table", "TestPoint"]

TASK4 = "Task 4 (the four linear equations)"
TASK5_AB = "Task 5a (A and B from M, D and C)"
TASK5_DX = "Task 5b (the course's test point)"

_SYMBOL_HINTS = {
    **{SYMBOL[n]: "a hitch force: eliminate it with one of the equations of motion"
       for n in ("Fyhc", "Fyht")},
    **{SYMBOL[n]: "a tire force: substitute the tire model F = 2 k α" for n in ("Fyf", "Fyr", "Fyt")},
    **{SYMBOL[n]: "a slip angle: substitute your answer to Task 3c"
       for n in ("alpha_f", "alpha_r", "alpha_t")},
    **{SYMBOL[n]: "a trailer quantity: substitute your answers to Task 3"
       for n in ("vyt", "Ozt", "vyt_dot", "Ozt_dot")},
}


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
        model = equations_model(f)
        rows = rows_at_points(model)
    except (AnswerError, ModelError) as exc:
        return CheckResult(TASK4, False, str(exc))
    data = fingerprints()["linear_system"]
    reference = [ExactAB(entry) for entry in data["reference"]]
    bad = [i for i in range(4) if not row_fits(rows, i, reference)]
    if not bad:
        problem = _determinant_problem(model)
        if problem:
            return CheckResult(TASK4, False, problem)
        return passed(TASK4, "all four equations hold for the car–trailer dynamics, and together "
                             "they give the right A = M⁻¹D and B = M⁻¹C")
    explained = explain(model, rows, bad, reference, data["mutants"])
    names = [f"f_{i + 1}" for i in bad]
    good = [f"f_{i + 1}" for i in range(4) if i not in bad]
    message = (f"{_join(names)} {'does' if len(bad) == 1 else 'do'} not hold for the car–trailer "
               "dynamics")
    if good:
        message += f" ({_join(good)} {'is' if len(good) == 1 else 'are'} fine)"
    one = explained.pop("all", None)
    if one is not None:
        verb = "it fits" if len(bad) == 1 else "they fit"
        return failed(TASK4, [one], f"{message}: {verb} a model with one slip, {summary([one])}")
    findings = []
    for i in bad:
        m, misfit = explained[i]
        if m is not None:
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
        A, B = as_array(A, "A", (4, 4)), as_array(B, "B", (4, 3))
        M, D, C = as_array(M, "M", (4, 4)), as_array(D, "D", (4, 4)), as_array(C, "C", (4, 3))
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
        if solves(M, X, Y):
            continue
        definition = f"compare what you computed with the definition of {name} in the task text"
        if name == "A" and close(X, D @ Minv):
            findings.append(Finding(name, "order", why="matrix products do not commute",
                                    hint=definition))
        elif close(X, -Minv @ Y):
            # one sign flips all of it: located to the matrix as a whole only on a repeat
            findings.append(Finding(name, "sign", term=f"{name} as a whole", hint=(
                f"solve 0 = −M ẋ + D x + C u for ẋ once more and compare with your {name}")))
        elif close(X, M @ Y):
            findings.append(Finding(name, "inverse", why=definition))
        elif close(X, Y):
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
    variant = session_variant(variant)
    tp = test_point(variant)
    values = "the Table 1 values" if variant.number == 0 else "the values of your variant"
    if A is None or B is None:
        return CheckResult(TASK5_DX, False, "pass your A and B too: check_test_point(dx, A, B, f)")
    try:
        dx = as_array(dx, "dx", (4,))
        A, B = as_array(A, "A", (4, 4)), as_array(B, "B", (4, 3))
    except AnswerError as exc:
        return CheckResult(TASK5_DX, False, str(exc))
    own = A @ tp.x + B @ tp.u
    if not close(dx, own):
        return failed(TASK5_DX, [dx_slip(dx, A, B, tp)])
    note: tuple[str, ...] = ()
    if equations is not None:
        mine = _state_space_at_test_point(equations, tp.vx, variant.params)
        if mine is not None and not (close(A, mine[0]) and close(B, mine[1])):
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
    which = ", ".join(STATE_LABELS[i] for i in np.flatnonzero(off))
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


def _state_space_at_test_point(equations: Any, vx: float, params):
    """A and B of the equations at ``params`` and ``vx``, or None if that cannot be had."""
    try:
        return equations_model(equations).state_space(params, vx)
    except (AnswerError, ModelError):
        return None  # the equations' own problems are reported where dx differs


# ---------------------------------------------------------------------------------------------
# reading the four equations


def equations_model(f: Any) -> LinearModel:
    """The linear model of four Task 4 equations, read with the code names students type.

    Raises
    ------
    AnswerError
        If ``f`` is not four linear equations in the states, their derivatives and the inputs,
        or they cannot determine ẋ at every speed and parameter value (Table 1 included).
    ModelError
        If :meth:`LinearModel.from_equations` refuses them.
    """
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


# ---------------------------------------------------------------------------------------------
# small helpers


def _join(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


# -- the Task 4 verdict on a model, for the checks that judge with it (see .wrong_model) --

def wrong_model_note(model: Any, what: str = "these results are") -> tuple[str, ...]:
    """``()`` when ``model`` passes the Task 4 check, else a one-line note for a result's details.

    Parameters
    ----------
    model : LinearModel or sequence of four expressions
        The student's model (or the equations it was built from).
    what : str
        What the note is about, with its verb: ``"this critical speed is"``.
    """
    equations = getattr(model, "equations", model)
    if passes_task4(tuple(equations)):
        return ()
    return (f"note: this model does not pass the Task 4 check of notebook 01, so {what} of a "
            "wrong model; correct the equations there and run notebooks 01 and 02 again",)


@functools.lru_cache(maxsize=8)
def passes_task4(equations: tuple) -> bool:
    """The Task 4 verdict on a model's equations, computed once per model."""
    with unseen():
        return check_linear_system(list(equations)).passed
