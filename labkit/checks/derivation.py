"""Checks for preparation Tasks 1–3: the equations of motion and the kinematics.

Each answer is read into coefficients of the task's variables and compared, exactly, at the
fingerprint points with salted hashes of the reference values (:mod:`labkit.checks._exact`).  A
pair of equations of motion may be scaled or combined: both sides are first solved for their
derivative terms, which gives a form that is the same for every correct formulation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import sympy as sp

from .. import symbols as S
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
from .factors import vanishing_factor
from .findings import MECHANICAL, Finding, failed, passed, summary
from .result import CheckResult, never_raises

__all__ = [
    "check_car_equations", "check_trailer_equations", "check_trailer_yaw_rate",
    "check_trailer_acceleration", "check_slip_angles",
]


@dataclasses.dataclass(frozen=True)
class _Balance:
    """A pair of equations of motion (force balance, moment balance)."""

    key: str
    task: str
    variables: tuple[str, ...]          # code names; the two pivots (derivatives) first
    roles: tuple[str, str]              # what the equation with each pivot is
    coefficients: tuple[str, ...]       # symbols allowed in coefficients
    hints: Mapping[tuple[str, str], str]
    symbol_hints: Mapping[str, str]
    start: str                          # where to begin when an equation holds none of its terms

    @property
    def pivots(self) -> tuple[str, str]:
        return self.variables[0], self.variables[1]


@dataclasses.dataclass(frozen=True)
class _Items:
    """One or more expressions, each unique (no scaling allowed)."""

    key: str
    task: str
    items: tuple[str, ...]              # names of the expected expressions
    labels: tuple[str, ...]             # how to call them in messages
    hints: Mapping[tuple[str, str], str]
    units: tuple[str, ...]              # what each expression is, with its unit (units slips)
    start: str                          # where to begin when an answer holds none of its terms
    flips: tuple[str, ...] = ("gamma",)  # mistaken conventions to recognise


_CAR_OUTSIDE = "Task 1 is about the car alone; the trailer acts on it only through Fyhc"
_TIRE_LATER = "keep the axle forces as Fyf, Fyr, Fyt here: the tire model comes in Task 4"
_STEER = "the steering angle acts through the slip angle, that is through the axle force"

TASK1 = _Balance(
    key="task1",
    task="Task 1 (car equations of motion)",
    variables=("vyc_dot", "Ozc_dot", "vyc", "Ozc", "Fyf", "Fyr", "Fyhc", "DeltaM"),
    roles=("lateral force balance", "yaw moment balance"),
    coefficients=("mc", "Ic", "l1c", "l2c", "l3c", "vx"),
    hints={
        ("vyc_dot", "Ozc"): "the car's axes turn with it: think about what happens to the "
                            "forward velocity v_x when the frame turns",
        ("vyc_dot", "Fyf"): "every lateral force on the car enters, positive to the left",
        ("vyc_dot", "Fyr"): "every lateral force on the car enters, positive to the left",
        ("vyc_dot", "Fyhc"): "the hitch force is a lateral force on the car like the axle forces",
        ("vyc_dot", "DeltaM"): "a moment has no place in a force balance",
        ("Ozc_dot", "Fyf"): "the front axle is l1c ahead of the CoM: check lever arm and sign",
        ("Ozc_dot", "Fyr"): "the rear axle is l2c behind the CoM: check lever arm and sign",
        ("Ozc_dot", "Fyhc"): "the hitch is l3c behind the CoM: check lever arm and sign",
        ("Ozc_dot", "DeltaM"): "ΔM turns the car directly, counter-clockwise positive",
        ("Ozc_dot", "Ozc"): "a yaw balance about the CoM holds the moments of the forces and the "
                            "yaw acceleration",
        ("vyc_dot", "vyc"): "v_yc enters only later, through the slip angles",
        ("Ozc_dot", "vyc"): "v_yc enters only later, through the slip angles",
    },
    symbol_hints={
        **dict.fromkeys(("kf", "kr", "kt", "alpha_f", "alpha_r", "alpha_t"), _TIRE_LATER),
        **dict.fromkeys(("delta_f", "delta_t"), _STEER),
        **dict.fromkeys(("mt", "It", "l1t", "l2t", "Fyt", "Fyht", "vyt", "Ozt", "vyt_dot",
                         "Ozt_dot", "dGamma", "Gamma", "dGamma_dot", "Gamma_dot"), _CAR_OUTSIDE),
    },
    start="draw the car alone with every force on it and the moment of each about its CoM",
)

_TRAILER_OWN = "write Task 2 in the trailer's own quantities (vyt, Ozt, ...); Task 3 links them to the car"

TASK2 = _Balance(
    key="task2",
    task="Task 2 (trailer equations of motion)",
    variables=("vyt_dot", "Ozt_dot", "vyt", "Ozt", "Fyt", "Fyht"),
    roles=("lateral force balance", "yaw moment balance"),
    coefficients=("mt", "It", "l1t", "l2t", "vx"),
    hints={
        ("vyt_dot", "Ozt"): "the trailer's axes turn with it: think about what happens to the "
                            "forward velocity v_x when the frame turns",
        ("vyt_dot", "Fyt"): "every lateral force on the trailer enters, positive to the left",
        ("vyt_dot", "Fyht"): "the hitch force is a lateral force on the trailer like the axle force",
        ("Ozt_dot", "Fyt"): "the trailer axle is l2t behind the trailer CoM: check lever arm and sign",
        ("Ozt_dot", "Fyht"): "the hitch is l1t ahead of the trailer CoM: check lever arm and sign",
        ("Ozt_dot", "Ozt"): "a yaw balance about the CoM holds the moments of the forces and the "
                            "yaw acceleration",
        ("vyt_dot", "vyt"): "v_yt enters only later, through the slip angle",
        ("Ozt_dot", "vyt"): "v_yt enters only later, through the slip angle",
    },
    symbol_hints={
        "Fyhc": "use the hitch force acting on the trailer, Fyht",
        **dict.fromkeys(("kf", "kr", "kt", "alpha_f", "alpha_r", "alpha_t"), _TIRE_LATER),
        **dict.fromkeys(("delta_f", "delta_t"), _STEER),
        **dict.fromkeys(("vyc", "Ozc", "vyc_dot", "Ozc_dot", "dGamma", "Gamma", "dGamma_dot",
                         "Gamma_dot", "mc", "Ic", "l1c", "l2c", "l3c", "Fyf", "Fyr"), _TRAILER_OWN),
    },
    start="draw the trailer alone with every force on it and the moment of each about its CoM",
)

# Task 3b, the frame-change term: v_yt is measured along the trailer's axes, which turn relative to
# the car's at the rate Γ̇.  Where the term comes from, without saying what it is:
_FRAME = ("v_yt is measured along the trailer's axes, which turn relative to the car's at the "
          "rate Γ̇: the car's forward speed v_x, seen in the trailer frame, has a sideways part "
          "that depends on Γ; differentiate it before you set Γ = 0")
_FRAME_SIGN = ("work out which way the sideways part of the car's forward speed v_x points in the "
               "trailer frame when Γ > 0, that is with the trailer turned to the left of the car, "
               "and keep that sign when you differentiate")

TASK3A = _Items(
    key="task3a", task="Task 3a (trailer yaw rate Ω_zt)", items=("Ozt",), labels=("Ω_zt",),
    hints={
        ("Ozt", "Ozc"): "the trailer's heading is the car's heading plus the hitch angle",
        ("Ozt", "dGamma"): "differentiate the definition Γ = ψ_t − ψ_c",
    },
    units=("a yaw rate, in rad/s",),
    start="start from the definition of the hitch angle in the sign conventions at the top",
)
TASK3B = _Items(
    key="task3b", task="Task 3b (trailer lateral acceleration v̇_yt)", items=("vyt_dot",),
    labels=("v̇_yt",),
    hints={
        ("vyt_dot", "vyc_dot"): "start from the lateral velocity of the hitch point",
        ("vyt_dot", "Ozc_dot"): "check the lever arms from the car CoM to the hitch and from the "
                                "hitch to the trailer CoM, and which yaw rate each turns with",
        ("vyt_dot", "dGamma_dot"): "the trailer CoM is l1t behind the hitch",
        ("vyt_dot", "dGamma"): _FRAME,
        ("vyt_dot", "Gamma"): "Γ = 0 is assumed in 3b",
        ("vyt_dot", "Ozc"): "the answer is wanted in the accelerations v̇_yc, Ω̇_zc, Γ̈ (and the "
                            "frame term)",
    },
    units=("an acceleration, in m/s²",),
    start="start from the lateral velocity of the hitch point and follow it to the trailer's CoM",
)
TASK3C = _Items(
    key="task3c", task="Task 3c (slip angles)", items=("alpha_f", "alpha_r", "alpha_t"),
    labels=("α_f", "α_r", "α_t"),
    flips=("gamma", "sign"),
    hints={
        ("alpha_f", "delta_f"): "the front wheels are steered by δf",
        ("alpha_f", "vyc"): "the slip angle is set by how the front axle moves, not the CoM",
        ("alpha_f", "Ozc"): "the front axle is l1c ahead of the CoM",
        ("alpha_r", "vyc"): "the slip angle is set by how the rear axle moves, not the CoM",
        ("alpha_r", "Ozc"): "the rear axle is l2c behind the CoM: mind the sign",
        ("alpha_r", "delta_f"): "the rear wheels are not steered",
        ("alpha_t", "delta_t"): "the trailer wheels are steered by δt",
        ("alpha_t", "Gamma"): "the car's velocity at the hitch, seen in the trailer frame, is "
                              "turned by the hitch angle",
        ("alpha_t", "Ozc"): "the car's yaw rate moves the trailer axle through several lever "
                            "arms along car and trailer: check each of them",
        ("alpha_t", "dGamma"): "Γ̇ turns the trailer about the hitch: check the lever arm from "
                               "the hitch to the trailer axle",
        ("alpha_t", "vyc"): "the trailer axle moves sideways with the hitch point, which moves "
                            "with the car",
        ("alpha_t", "delta_f"): "the front steering does not reach the trailer wheel",
    },
    units=("an angle, in rad",) * 3,
    start="start from how a slip angle is defined in the sign conventions at the top",
)

# states, their derivatives and inputs: what kinematic answers are written in
_STATE_VARS = tuple(CODE_NAME[s] for s in (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS))
_PARAM_VARS = (*S.PARAMETERS, "vx")
_STATE_HINTS = {
    **dict.fromkeys(("vyt", "Ozt", "vyt_dot", "Ozt_dot"),
                    "express it with the car's states and the hitch angle, which is what "
                    "Task 3 asks for"),
    **dict.fromkeys(("Fyf", "Fyr", "Fyt", "Fyhc", "Fyht"), "no forces in the kinematics"),
    **dict.fromkeys(("alpha_f", "alpha_r", "alpha_t"), "write the slip angle itself"),
}
_GAMMA_FLIP = {"Gamma": -1, "dGamma": -1, "dGamma_dot": -1, "Gamma_dot": -1}
_CONVENTION = ("the course measures the hitch angle as Γ = ψ_t − ψ_c, trailer yaw minus car yaw, "
               "so Γ grows when the trailer turns left relative to the car")
_SLIP_DEFINITION = ("see how the slip angle is measured in the sign conventions at the top: a "
                    "positive α gives a force to the left")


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


def fingerprint_balance(spec: _Balance, exprs: Sequence[sp.Expr], points: Sequence[dict], salt: str):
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


def fingerprint_items(spec: _Items, exprs: Sequence[sp.Expr], points: Sequence[dict], salt: str):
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


def _check_balance(spec: _Balance, answer: Any) -> CheckResult:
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


def _vanishing(spec: _Balance, exprs: Sequence[sp.Expr]) -> Finding | None:
    """An equation that carries (or divides by) a factor that can be zero, as a finding."""
    variables = [SYMBOL[v] for v in spec.variables]
    for i, e in enumerate(exprs, start=1):
        found = vanishing_factor(e, variables)
        if found:
            how, factor = found
            return Finding(f"equation {i}", "vanishing factor", why=_factor_text(how, factor))
    return None


def _two_expressions(spec: _Balance, answer: Any) -> list[sp.Expr]:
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


def _balance_rows(spec: _Balance, exprs: Sequence[sp.Expr], points: Sequence[dict]):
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


def _pivot_problem(spec: _Balance, rows: list[list[Fraction]]) -> str | None:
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


def _balance_report(spec: _Balance, rows: list[list[Fraction]], canons: list, mismatch: dict,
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
        stored = data["derivation"][spec.key][pivot]
        by_kind: dict[str, list[str]] = {}
        for var in bad:
            values = [canon[r][order.index(var)] for canon in canons]
            kind = _kind(values, stored[var], f"{spec.key}/{pivot}/{var}", data["salt"], speeds)
            by_kind.setdefault(kind, []).append(var)
        needed = _needed(stored, spec.variables[2:], f"{spec.key}/{pivot}", data["salt"])
        for kind, names in by_kind.items():
            if kind == "missing" and set(names) >= needed:
                findings.append(Finding(where, kind, why=f"none of its terms besides the "
                                                         f"derivative is there yet: {spec.start}"))
                continue
            hints = "; ".join(dict.fromkeys(spec.hints[(pivot, v)] for v in names
                                            if (pivot, v) in spec.hints))
            units = f"every term of the {role} has the same units as its derivative term"
            findings.append(_term_finding(where, kind, names, hints, units))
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


def _check_items(spec: _Items, answer: Any) -> CheckResult:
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
        by_kind: dict[str, list[str]] = {}
        stored = data["derivation"][spec.key][name]
        for var in bad:
            key = f"{spec.key}/{name}/{var}"
            kind = _kind(vals[var], stored[var], key, data["salt"], _speeds(data))
            by_kind.setdefault(kind, []).append(var)
        needed = _needed(stored, _STATE_VARS, f"{spec.key}/{name}", data["salt"])
        for kind, names in by_kind.items():
            if kind == "missing" and set(names) >= needed:
                findings.append(Finding(label, kind, why=f"none of the terms it is made of is "
                                                         f"there yet: {spec.start}"))
                continue
            hints = "; ".join(dict.fromkeys(spec.hints[(name, v)] for v in names
                                            if (name, v) in spec.hints))
            if spec.key == "task3b" and names == ["dGamma"] and kind == "sign":
                hints = f"{hints}; {_FRAME_SIGN}"
            units = f"{label} is {spec.units[spec.items.index(name)]}"
            findings.append(_term_finding(label, kind, names, hints, units))
    if not wrong:
        what = "the expression is right" if n == 1 else f"all {n} expressions are right"
        return passed(spec.task, what)
    right = [label for label in spec.labels if label not in wrong]
    message = (f"{', '.join(wrong)} {'is' if len(wrong) == 1 else 'are'} not right yet "
               f"({summary(findings)})")
    if right and n > 1:
        message += f"; {', '.join(right)} {'is' if len(right) == 1 else 'are'} right"
    return failed(spec.task, findings, message)


def _item_list(spec: _Items, answer: Any) -> list[Any]:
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
    variables = [SYMBOL[v] for v in _STATE_VARS]
    allowed = [SYMBOL[v] for v in _PARAM_VARS]
    hints = {SYMBOL[k]: v for k, v in _STATE_HINTS.items()}
    coeffs = split_linear(expr, variables, allowed, label, hints)
    return {CODE_NAME[v]: c for v, c in coeffs.items()}


def _values(coeffs: Mapping[str, sp.Expr], points: Sequence[dict]) -> dict[str, list]:
    out = {}
    for var, c in coeffs.items():
        out[var] = [evaluate(c, point_values(p)) for p in points]
    return out


def _mismatch(spec: _Items, name: str, vals: Mapping[str, list], data: dict,
              factor: Mapping[str, int] | None = None) -> list[str]:
    stored = data["derivation"][spec.key][name]
    bad = []
    for var in _STATE_VARS:
        f = (factor or {}).get(var, 1)
        for k, v in enumerate(vals[var]):
            v = None if v is None else f * v
            if value_hash(data["salt"], f"{spec.key}/{name}/{var}", k, v) != stored[var][k]:
                bad.append(var)
                break
    return bad


def _recognise_flip(spec: _Items, name: str, label: str, vals: Mapping[str, list],
                    data: dict) -> Finding | None:
    """A whole answer written in the other hitch-angle convention, or with the opposite sign."""
    if "gamma" in spec.flips and any(v != 0 for var in _GAMMA_FLIP for v in vals[var] if v):
        if not _mismatch(spec, name, vals, data, _GAMMA_FLIP):
            return Finding(label, "convention", term="the terms in the hitch angle and its rates",
                           why=_CONVENTION)
    if "sign" in spec.flips and not _mismatch(spec, name, vals, data, dict.fromkeys(_STATE_VARS, -1)):
        return Finding(label, "sign", term="the expression as a whole", why=_SLIP_DEFINITION)
    return None
