r"""Which terms of a Task 4 equation do not fit the dynamics, and which typical mistake it fits.

An equation :math:`0 = f_i` holds for the car–trailer dynamics when its coefficient row
:math:`[-M_i \mid D_i \mid C_i]` is :math:`M_i [-I \mid A \mid B]` at every fingerprint point
(:func:`row_fits`).  A row that does not is compared with models that have one slip (a changed
convention, changed parameters, or the stored mutants of ``fingerprints.json``), and otherwise
with the combination of the dynamics that matches most of its terms, to name the terms that do
not fit (:func:`explain`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any

from .. import symbols as S
from ..linear_model import LinearModel
from ._exact import CODE_NAME, AnswerError, fingerprints, point_values
from .findings import Finding

__all__ = ["ExactAB", "rows_at_points", "row_fits", "explain"]

_COLUMNS = tuple(CODE_NAME[s] for s in (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS))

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


class ExactAB:
    """Exact A and B at one fingerprint point."""

    def __init__(self, entry: Mapping[str, Any]):
        self.A = [[Fraction(v) for v in row] for row in entry["A"]]
        self.B = [[Fraction(v) for v in row] for row in entry["B"]]

    def flipped(self) -> ExactAB:
        out = object.__new__(ExactAB)
        t = [1, 1, -1, -1]
        out.A = [[t[r] * self.A[r][c] * t[c] for c in range(4)] for r in range(4)]
        out.B = [[t[r] * self.B[r][c] for c in range(3)] for r in range(4)]
        return out

    def basis(self) -> list[list[Fraction]]:
        """The 4 x 11 matrix [-I | A | B]: the coefficients of 0 = -ẋ + A x + B u."""
        return [[Fraction(-int(r == c)) for c in range(4)] + self.A[r] + self.B[r] for r in range(4)]


def rows_at_points(model: LinearModel, transform: Callable[[dict], dict] | None = None):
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


def row_fits(rows: list, i: int, models: Sequence[ExactAB]) -> bool:
    """True when row ``i`` of ``rows`` is M_i [-I | A | B] of ``models`` at every point."""
    for rows_k, ab in zip(rows, models, strict=True):
        w = rows_k[i]
        lam = [-x for x in w[:4]]  # λ = M_i
        basis = ab.basis()
        for c in range(4, 11):
            if sum(lam[r] * basis[r][c] for r in range(4)) != w[c]:
                return False
    return True


def explain(model, rows, bad, reference, mutants) -> dict[Any, Any]:
    """Per bad row: (recognised mistake or None, misfit); under "all": a mistake fitting all.

    A recognised mistake is given as its :class:`Finding` (where the slip is and what kind it
    is); a misfit is a function of the place's name that gives the finding for the terms that do
    not fit.
    """
    candidates: list[tuple[str, list, list[ExactAB]]] = [
        ("gamma_flip", rows, [ab.flipped() for ab in reference])]
    for name, transform in _PARAMETER_MISTAKES.items():
        try:
            candidates.append((name, rows_at_points(model, transform), reference))
        except AnswerError:
            continue
    for name, entries in mutants.items():
        candidates.append((name, rows, [ExactAB(e) for e in entries]))
    fits = {name: {i for i in range(4) if row_fits(r, i, models)} for name, r, models in candidates}
    out: dict[Any, Any] = {}
    # best: a mistaken model that all four equations fit (it is then exactly the student's
    # model); next best: one that explains every equation that does not hold
    whole = next((name for name, rows_fit in fits.items() if len(rows_fit) == 4), None)
    common = whole or next((name for name, rows_fit in fits.items() if set(bad) <= rows_fit), None)
    out["all"] = None if common is None else _MISTAKES[common]
    for i in bad:
        match = next((name for name, rows_fit in fits.items() if i in rows_fit), None)
        out[i] = (None if match is None else _MISTAKES[match], _misfit(rows, i, reference))
    return out


def _misfit(rows: list, i: int, reference: Sequence[ExactAB]) -> Callable[[str], Finding]:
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
