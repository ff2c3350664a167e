"""Checking the four equations of a linear model, and printing expressions with code names.

Private to :mod:`labkit.linear_model` (whose :meth:`LinearModel.from_equations` calls these
checks) and :mod:`labkit.checks` (which splits answers with :func:`linear_terms` and
:func:`as_expression`).  Every refusal is a :class:`ModelError` naming the equation (``f_2``) and
the offending term or symbol in the code names of :mod:`labkit.symbols`.
"""

from __future__ import annotations

import difflib
import random
from collections.abc import Iterable
from typing import Any

import sympy as sp

from . import symbols as S

__all__ = ["ModelError", "as_expression", "linear_terms", "code_string", "as_equations",
           "linear_coefficients", "check_mass_matrix", "check_zero_l2t", "ARGS", "ALLOWED",
           "VARIABLES", "CODE_NAME"]

#: the arguments of the model's numeric functions: the twelve parameters, then the speed
ARGS = (*S.PARAMETERS.values(), S.vx)
#: every symbol an equation may hold
ALLOWED = set(S.STATES) | set(S.STATE_DERIVATIVES) | set(S.INPUTS) | set(ARGS)
#: what each equation must be linear in: state derivatives, states, inputs
VARIABLES = (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS)
#: sympy symbol -> its code name in labkit.symbols (vyc, Ozc, mc, ...)
CODE_NAME = {sym: name for name, (sym, _, _) in S.NOTATION.items()}


class ModelError(ValueError):
    """The equations do not make a valid linear model; the message names the equation and term."""


ModelError.__module__ = "labkit.linear_model"   # its public home (where users import it from)


def as_equations(f: Any) -> list[sp.Expr]:
    """The four equations as sympy expressions ``0 = f_i``: real, with the lab's symbols only."""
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
    by_name = {str(s): s for s in ALLOWED}
    code = {n: s for n, (s, _, _) in S.NOTATION.items() if s in ALLOWED}
    if name in by_name or name in code:
        target = by_name.get(name, code.get(name))
        return (f"{name} (a symbol you made yourself, e.g. with sp.Symbol; it is not the lab's "
                f"{CODE_NAME[target]}: use labkit.symbols.{CODE_NAME[target]})")
    candidates = list(code) + list(by_name)
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
    if close:
        target = code.get(close[0], by_name.get(close[0]))
        return f"{name} (did you mean {CODE_NAME.get(target, close[0])}?)"
    return name


def _check_symbols(equations: list[sp.Expr]) -> None:
    problems = []
    for i, expr in enumerate(equations, start=1):
        funcs = sorted({str(a) for a in expr.atoms(sp.core.function.AppliedUndef)})
        if funcs:
            problems.append(f"f_{i} uses undefined function(s) {', '.join(funcs)}")
        unknown = sorted(expr.free_symbols - ALLOWED, key=str)
        if unknown:
            listed = "; ".join(_describe_unknown(s) for s in unknown)
            problems.append(f"f_{i} contains symbol(s) that are not states, derivatives, inputs, "
                            f"vx or parameters: {listed}")
    if problems:
        raise ModelError("\n".join(problems))


def linear_coefficients(expr: sp.Expr, i: int) -> dict[sp.Symbol, sp.Expr]:
    """Split f_i into coefficient * variable terms, refusing anything else."""
    coeffs = linear_terms(expr, VARIABLES, f"f_{i}", ModelError,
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
        listed = [CODE_NAME.get(v, str(v)) for v in variables]
        names = ", ".join(listed) if len(listed) <= 4 else ", ".join(listed[:3]) + ", ..."
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise error(f"{what} contains an infinite or undefined value (a division by zero?)")
    coeffs = {v: sp.S.Zero for v in variables}
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:
            continue
        coefficient, rest = term.as_independent(*variables, as_Add=False)
        if rest == 1:
            raise error(f"{what} has a term without any of {names}: {code_string(term)}")
        if rest in coeffs and not coefficient.has(*variables):
            coeffs[rest] += coefficient
            continue
        raise error(
            f"{what} is not linear in {names}: the term {code_string(term)} (no products, powers or "
            "functions of them; linearise first, e.g. arctan(x) ≈ x, sin Γ ≈ Γ, cos δ ≈ 1)"
        )
    return coeffs


def code_string(expr: sp.Expr) -> str:
    """Print an expression with the code names of labkit.symbols (vyc, Ozc, mc, ...)."""
    names = {s: sp.Symbol(CODE_NAME[s]) for s in expr.free_symbols if s in CODE_NAME}
    return sp.sstr(expr.xreplace(names))


def check_mass_matrix(M: sp.Matrix) -> None:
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
        point = {s: sp.Rational(rng.randint(50, 400), rng.randint(7, 60)) for s in ARGS}
        if M.subs(point).det() != 0:
            return
    raise ModelError(
        "M is singular: the equations do not determine ẋ uniquely (two of them carry the same "
        "combination of derivatives, for instance one equation is a multiple of another)"
    )


def check_zero_l2t(M: sp.Matrix, D: sp.Matrix, C: sp.Matrix) -> None:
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
    point = {s: sp.Rational(rng.randint(50, 400), rng.randint(7, 60)) for s in ARGS}
    point[l2t] = sp.S.Zero
    if M.subs(point).det() == 0:
        raise ModelError(
            "M is singular when l2t = 0 (Table 1: CoM right above the trailer axle): at that value "
            "the equations no longer determine ẋ; check how l2t enters the derivative terms"
        )
