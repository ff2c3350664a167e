"""Checks for preparation Tasks 1–3: the equations of motion and the kinematics.

Each answer is read into coefficients of the task's variables and compared, exactly, at the
fingerprint points with salted hashes of the reference values (:mod:`labkit.checks._exact`).  A
pair of equations of motion may be scaled or combined: both sides are first solved for their
derivative terms, which gives a form that is the same for every correct formulation.  What each
task expects (its variables and the physics pointers of its terms) is in
:mod:`labkit.checks.derivation_tasks`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import sympy as sp

from ._exact import (
    CODE_NAME,
    SYMBOL,
    AnswerError,
    as_expression,
    canonical_rows,
    code_text,
    evaluate,
    fingerprints,
    point_values,
    same_spelling,
    split_linear,
    value_hash,
)
from .derivation_tasks import (
    CONVENTION,
    FRAME_SIGN,
    GAMMA_FLIP,
    PARAM_VARS,
    SLIP_DEFINITION,
    STATE_HINTS,
    STATE_VARS,
    TASK1,
    TASK2,
    TASK3A,
    TASK3B,
    TASK3C,
    BalanceSpec,
    ItemsSpec,
)
from .factors import vanishing_factor
from .findings import MECHANICAL, Finding, failed, passed, summary
from .result import CheckResult, never_raises

__all__ = [
    "check_car_equations", "check_trailer_equations", "check_trailer_yaw_rate",
    "check_trailer_acceleration", "check_slip_angles",
]


# ---------------------------------------------------------------------------------------------
# public checks


@never_raises(TASK1.task)
def check_car_equations(car: Any) -> CheckResult:
    """Task 1: the car's lateral force balance and yaw moment balance.

    Parameters
    ----------
    car : sequence of two sympy expressions (or ``Eq``)
        Each meaning ``0 = expression``, written with ``vyc_dot, Ozc_dot, Ozc, vx, Fyf, Fyr,
        Fyhc, DeltaM`` and the car parameters.  Any scaling or combination of the two is fine.

    Returns
    -------
    CheckResult
    """
    return _check_balance(TASK1, car)


@never_raises(TASK2.task)
def check_trailer_equations(trailer: Any) -> CheckResult:
    """Task 2: the trailer's lateral force balance and yaw moment balance.

    Parameters
    ----------
    trailer : sequence of two sympy expressions (or ``Eq``)
        Written with ``vyt_dot, Ozt_dot, Ozt, vx, Fyt, Fyht`` and the trailer parameters.
    """
    return _check_balance(TASK2, trailer)


@never_raises(TASK3A.task)
def check_trailer_yaw_rate(Ozt: Any) -> CheckResult:
    """Task 3a: the trailer yaw rate Ω_zt in the car's yaw rate and the hitch-angle rate."""
    return _check_items(TASK3A, [Ozt])


@never_raises(TASK3B.task)
def check_trailer_acceleration(vyt_dot: Any) -> CheckResult:
    """Task 3b: v̇_yt (in the trailer frame, Γ = 0) in v̇_yc, Ω̇_zc, Γ̈ (and Γ̇)."""
    return _check_items(TASK3B, [vyt_dot])


@never_raises(TASK3C.task)
def check_slip_angles(slip_angles: Any) -> CheckResult:
    """Task 3c: the three slip angles ``[alpha_f, alpha_r, alpha_t]`` in states and inputs."""
    return _check_items(TASK3C, slip_angles)


# ---------------------------------------------------------------------------------------------
# fingerprints of the reference (used by ``python -m tests.make_fingerprints``)


def fingerprint_balance(spec: BalanceSpec, exprs: Sequence[sp.Expr], points: Sequence[dict], salt: str):
    """Hashes of the canonical rows of a reference pair of equations at each point."""
    rows_by_point = _balance_rows(spec, [as_expression(e, "reference") for e in exprs], points)
    out: dict[str, dict[str, list[str]]] = {}
    for k, rows in enumerate(rows_by_point):
        canon = canonical_rows(rows, (0, 1))
        if canon is None:
            raise ValueError(f"{spec.key}: reference equations do not determine both derivatives")
        for r, pivot in enumerate(spec.pivots):
            for c, var in enumerate(spec.variables[2:], start=2):
                key = f"{spec.key}/{pivot}/{var}"
                out.setdefault(pivot, {}).setdefault(var, []).append(
                    value_hash(salt, key, k, canon[r][c]))
    return out


def fingerprint_items(spec: ItemsSpec, exprs: Sequence[sp.Expr], points: Sequence[dict], salt: str):
    """Hashes of every coefficient of each reference expression at each point."""
    out: dict[str, dict[str, list[str]]] = {}
    for name, expr in zip(spec.items, exprs, strict=True):
        coeffs = _item_coefficients(as_expression(expr, "reference"), name)
        for var, values in _values(coeffs, points).items():
            key = f"{spec.key}/{name}/{var}"
            out.setdefault(name, {})[var] = [value_hash(salt, key, k, v) for k, v in enumerate(values)]
    return out


# ---------------------------------------------------------------------------------------------
# Tasks 1 and 2


def _check_balance(spec: BalanceSpec, answer: Any) -> CheckResult:
    try:
        exprs = _two_expressions(spec, answer)
        data = fingerprints()
        rows_by_point = _balance_rows(spec, exprs, data["points"])
    except AnswerError as exc:
        return CheckResult(spec.task, False, str(exc))
    problem = _vanishing(spec, exprs)
    if problem:
        return failed(spec.task, [problem])
    stored = data["derivation"][spec.key]
    mismatch: dict[str, set[str]] = {p: set() for p in spec.pivots}
    canons = []
    for k, rows in enumerate(rows_by_point):
        problem = _pivot_problem(spec, rows)
        if problem:
            return CheckResult(spec.task, False, problem)
        canon = canonical_rows(rows, (0, 1))
        canons.append(canon)
        for r, pivot in enumerate(spec.pivots):
            for c, var in enumerate(spec.variables[2:], start=2):
                key = f"{spec.key}/{pivot}/{var}"
                if value_hash(data["salt"], key, k, canon[r][c]) != stored[pivot][var][k]:
                    mismatch[pivot].add(var)
    if not any(mismatch.values()):
        return passed(spec.task,
                      f"both equations are right (the {spec.roles[0]} and the {spec.roles[1]})")
    return _balance_report(spec, rows_by_point[0], canons, mismatch, data)


def _vanishing(spec: BalanceSpec, exprs: Sequence[sp.Expr]) -> Finding | None:
    """An equation that carries (or divides by) a factor that can be zero, as a finding."""
    variables = [SYMBOL[v] for v in spec.variables]
    for i, e in enumerate(exprs, start=1):
        found = vanishing_factor(e, variables)
        if found:
            how, factor = found
            return Finding(f"equation {i}", "vanishing factor", why=_factor_text(how, factor))
    return None


def _two_expressions(spec: BalanceSpec, answer: Any) -> list[sp.Expr]:
    if answer is None:
        raise AnswerError("no answer yet: write the two equations in the cell above")
    if isinstance(answer, (str, bytes, sp.Basic)) and not isinstance(answer, sp.MatrixBase):
        raise AnswerError(f"expected a list of two equations [{spec.roles[0]}, {spec.roles[1]}], "
                          f"got a single {type(answer).__name__}")
    try:
        items = list(answer)
    except TypeError:
        raise AnswerError(f"expected a list of two equations, got {type(answer).__name__}") from None
    if len(items) != 2:
        raise AnswerError(f"expected two equations ({spec.roles[0]} and {spec.roles[1]}), "
                          f"got {len(items)}")
    return [same_spelling(as_expression(item, f"equation {i}")) for i, item in enumerate(items, start=1)]


def _balance_rows(spec: BalanceSpec, exprs: Sequence[sp.Expr], points: Sequence[dict]):
    variables = [SYMBOL[v] for v in spec.variables]
    allowed = [SYMBOL[v] for v in spec.coefficients]
    hints = {SYMBOL[k]: v for k, v in spec.symbol_hints.items()}
    coeffs = [split_linear(e, variables, allowed, f"equation {i}", hints)
              for i, e in enumerate(exprs, start=1)]
    rows_by_point = []
    for point in points:
        values = point_values(point)
        rows = []
        for i, row in enumerate(coeffs, start=1):
            numbers = [evaluate(row[v], values) for v in variables]
            if any(n is None for n in numbers):
                raise AnswerError(f"equation {i} has a coefficient that is not a rational "
                                  "expression of the parameters (sqrt, pi, ...?)")
            rows.append(numbers)
        rows_by_point.append(rows)
    return rows_by_point


def _pivot_problem(spec: BalanceSpec, rows: list[list[Fraction]]) -> str | None:
    p0, p1 = spec.pivots
    has = [[row[0] != 0, row[1] != 0] for row in rows]
    for j, (pivot, role) in enumerate(zip(spec.pivots, spec.roles, strict=True)):
        if not any(h[j] for h in has):
            return (f"neither equation contains {pivot}: the {role} needs it "
                    f"(one equation per derivative, {p0} and {p1})")
    if rows[0][0] * rows[1][1] - rows[0][1] * rows[1][0] == 0:
        return (f"the derivative terms of the two equations are proportional, so together they do "
                f"not determine both {p0} and {p1}")
    return None


def _balance_report(spec: BalanceSpec, rows: list[list[Fraction]], canons: list, mismatch: dict,
                    data: dict) -> CheckResult:
    """Which equation is off, and in which terms and how (a finding per kind of slip)."""
    order = list(spec.variables)
    # which student equation holds which derivative (if each holds exactly one)
    owner = {}
    for i, row in enumerate(rows, start=1):
        present = [p for j, p in enumerate(spec.pivots) if row[j] != 0]
        if len(present) == 1:
            owner[present[0]] = i
    separate = len(owner) == 2
    findings = []
    speeds = _speeds(data)
    for r, (pivot, role) in enumerate(zip(spec.pivots, spec.roles, strict=True)):
        bad = sorted(mismatch[pivot], key=order.index)
        if not bad:
            continue
        where = f"equation {owner[pivot]} ({role})" if separate else f"the {role} ({pivot} part)"
        findings += _term_findings(
            spec, data, pivot, where, bad, lambda var, r=r: [c[r][order.index(var)] for c in canons],
            spec.variables[2:], speeds, "none of its terms besides the derivative is there yet",
            f"every term of the {role} has the same units as its derivative term")
    wrong = [f"equation {owner[p]}" if separate else f"the {r}"
             for p, r in zip(spec.pivots, spec.roles, strict=True) if mismatch[p]]
    ok = [f"equation {owner[p]}" for p in spec.pivots if separate and not mismatch[p]]
    message = (f"{' and '.join(wrong)} {'is' if len(wrong) == 1 else 'are'} not right yet "
               f"({summary(findings)})")
    if ok:
        message += f"; {ok[0]} is right"
    if not separate:
        message += " (your equations mix both derivatives, so the findings refer to the combination)"
    return failed(spec.task, findings, message)


def _term_finding(where: str, kind: str, names: Sequence[str], hints: str,
                  units: str = "") -> Finding:
    """A finding for the wrong terms of one kind: the physics pointer only where it is no fix.

    A missing term is not named (the student did not write it, and its variable would say what
    to add): only the physics pointer says where it comes from.  A units slip gets the units of
    the quantity, not the pointers of the terms (those are about lever arms and signs).
    """
    if kind == "missing":
        return Finding(where, kind, why=hints)
    term = f"the term{'s' if len(names) > 1 else ''} in {', '.join(names)}"
    if kind == "units":
        return Finding(where, kind, term=term, why=f"{units}: check the units of these terms")
    if kind in MECHANICAL:
        return Finding(where, kind, term=term, hint=hints)
    return Finding(where, kind, term=term, why=hints)


def _kind(values: Sequence[Fraction | None], stored: Sequence[str], key: str, salt: str,
          speeds: Sequence[Fraction] = ()) -> str:
    """How a wrong coefficient differs from the reference's: missing, extra, sign, units or misfit.

    A units slip is a coefficient off by a power of the speed vx (a slip angle not divided by
    vx, a frame term without it), whatever its sign: the units are the first thing to put right.
    """
    if all(v == 0 for v in values):
        return "missing"
    if all(value_hash(salt, key, k, Fraction(0)) == h for k, h in enumerate(stored)):
        return "extra"
    if _matches(values, stored, key, salt, [Fraction(-1)] * len(values)):
        return "sign"
    for power in (-1, 1, -2, 2):
        for sign in (1, -1):
            if speeds and _matches(values, stored, key, salt,
                                   [sign * Fraction(vx) ** power for vx in speeds]):
                return "units"
    return "misfit"


def _matches(values: Sequence[Fraction | None], stored: Sequence[str], key: str, salt: str,
             factors: Sequence[Fraction]) -> bool:
    """True when ``factor * value`` hashes to the reference at every point."""
    return all(v is not None and value_hash(salt, key, k, f * v) == h
               for k, (v, h, f) in enumerate(zip(values, stored, factors, strict=True)))


def _speeds(data: Mapping) -> list[Fraction]:
    """The speed vx of each fingerprint point (exact)."""
    return [Fraction(point["vx"]) for point in data["points"]]


def _needed(stored: Mapping[str, Sequence[str]], variables: Sequence[str], prefix: str,
            salt: str) -> set[str]:
    """The variables whose reference coefficient is not zero (what a whole answer holds)."""
    return {var for var in variables
            if not all(value_hash(salt, f"{prefix}/{var}", k, Fraction(0)) == h
                       for k, h in enumerate(stored[var]))}


def _factor_text(how: str, factor: sp.Expr) -> str:
    text = code_text(factor)
    verb = "it divides by" if how == "divides" else "it is multiplied by"
    return (f"{verb} {text}, which is zero for some speed or parameter values; an equation must "
            f"hold, and say something, at every speed and for every car and trailer")


# ---------------------------------------------------------------------------------------------
# Task 3


def _check_items(spec: ItemsSpec, answer: Any) -> CheckResult:
    n = len(spec.items)
    try:
        items = _item_list(spec, answer)
        exprs = [same_spelling(as_expression(e, label))
                 for e, label in zip(items, spec.labels, strict=True)]
        coeffs = [_item_coefficients(e, label) for e, label in zip(exprs, spec.labels, strict=True)]
        data = fingerprints()
        values = [_values(c, data["points"]) for c in coeffs]
    except AnswerError as exc:
        return CheckResult(spec.task, False, str(exc))
    findings = []
    wrong = []
    for name, label, vals in zip(spec.items, spec.labels, values, strict=True):
        bad = _mismatch(spec, name, vals, data)
        if not bad:
            continue
        wrong.append(label)
        flip = _recognise_flip(spec, name, label, vals, data)
        if flip:
            findings.append(flip)
            continue
        findings += _term_findings(
            spec, data, name, label, bad, vals.__getitem__, STATE_VARS, _speeds(data),
            "none of the terms it is made of is there yet",
            f"{label} is {spec.units[spec.items.index(name)]}",
            frame=spec.key == "task3b")
    if not wrong:
        what = "the expression is right" if n == 1 else f"all {n} expressions are right"
        return passed(spec.task, what)
    right = [label for label in spec.labels if label not in wrong]
    message = (f"{', '.join(wrong)} {'is' if len(wrong) == 1 else 'are'} not right yet "
               f"({summary(findings)})")
    if right and n > 1:
        message += f"; {', '.join(right)} {'is' if len(right) == 1 else 'are'} right"
    return failed(spec.task, findings, message)


def _item_list(spec: ItemsSpec, answer: Any) -> list[Any]:
    n = len(spec.items)
    if answer is None or (n == 1 and isinstance(answer, list) and answer == [None]):
        raise AnswerError("no answer yet: write the expression(s) in the cell above")
    if n == 1:
        return list(answer)
    if isinstance(answer, (str, bytes, sp.Expr)):
        raise AnswerError(f"expected a list of {n} expressions [{', '.join(spec.items)}]")
    try:
        items = list(answer)
    except TypeError:
        raise AnswerError(f"expected a list of {n} expressions, got {type(answer).__name__}") from None
    if len(items) != n:
        raise AnswerError(f"expected {n} expressions [{', '.join(spec.items)}], got {len(items)}")
    return items


def _item_coefficients(expr: sp.Expr, label: str) -> dict[str, sp.Expr]:
    variables = [SYMBOL[v] for v in STATE_VARS]
    allowed = [SYMBOL[v] for v in PARAM_VARS]
    hints = {SYMBOL[k]: v for k, v in STATE_HINTS.items()}
    coeffs = split_linear(expr, variables, allowed, label, hints)
    return {CODE_NAME[v]: c for v, c in coeffs.items()}


def _values(coeffs: Mapping[str, sp.Expr], points: Sequence[dict]) -> dict[str, list]:
    out = {}
    for var, c in coeffs.items():
        out[var] = [evaluate(c, point_values(p)) for p in points]
    return out


def _mismatch(spec: ItemsSpec, name: str, vals: Mapping[str, list], data: dict,
              factor: Mapping[str, int] | None = None) -> list[str]:
    stored = data["derivation"][spec.key][name]
    bad = []
    for var in STATE_VARS:
        f = (factor or {}).get(var, 1)
        for k, v in enumerate(vals[var]):
            v = None if v is None else f * v
            if value_hash(data["salt"], f"{spec.key}/{name}/{var}", k, v) != stored[var][k]:
                bad.append(var)
                break
    return bad


def _recognise_flip(spec: ItemsSpec, name: str, label: str, vals: Mapping[str, list],
                    data: dict) -> Finding | None:
    """A whole answer written in the other hitch-angle convention, or with the opposite sign."""
    if "gamma" in spec.flips and any(v != 0 for var in GAMMA_FLIP for v in vals[var] if v):
        if not _mismatch(spec, name, vals, data, GAMMA_FLIP):
            return Finding(label, "convention", term="the terms in the hitch angle and its rates",
                           why=CONVENTION)
    if "sign" in spec.flips and not _mismatch(spec, name, vals, data, dict.fromkeys(STATE_VARS, -1)):
        return Finding(label, "sign", term="the expression as a whole", why=SLIP_DEFINITION)
    return None


def _term_findings(spec, data, part: str, where: str, bad: list[str], values, variables,
                   speeds, none_yet: str, units: str, *, frame: bool = False) -> list[Finding]:
    """The findings for the wrong terms ``bad`` of one part of an answer (an equation's pivot,
    or one expression), grouped by the kind of mistake: "missing" for the whole part when none of
    its needed terms is there, else one finding per kind naming its terms, with the hints the
    task keeps for them (and the frame-sign hint of Task 3b for a sign slip in dGamma alone).
    ``values(var)`` gives the answer's coefficient of ``var`` at the fingerprint points."""
    stored = data["derivation"][spec.key][part]
    by_kind: dict[str, list[str]] = {}
    for var in bad:
        kind = _kind(values(var), stored[var], f"{spec.key}/{part}/{var}", data["salt"], speeds)
        by_kind.setdefault(kind, []).append(var)
    needed = _needed(stored, variables, f"{spec.key}/{part}", data["salt"])
    findings = []
    for kind, names in by_kind.items():
        if kind == "missing" and set(names) >= needed:
            findings.append(Finding(where, kind, why=f"{none_yet}: {spec.start}"))
            continue
        hints = "; ".join(dict.fromkeys(spec.hints[(part, v)] for v in names
                                        if (part, v) in spec.hints))
        if frame and names == ["dGamma"] and kind == "sign":
            hints = f"{hints}; {FRAME_SIGN}"
        findings.append(_term_finding(where, kind, names, hints, units))
    return findings
