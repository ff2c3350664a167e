"""The course's test point for Task 5b, and the slips a dx computed there can show."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np

from ._arrays import as_array, close
from ._exact import AnswerError, fingerprints
from .findings import Finding

__all__ = ["TestPoint", "test_point", "test_point_table", "session_variant", "dx_slip", "STATE_LABELS"]

#: the states as the test-point messages and table name them
STATE_LABELS = ("x1 = vyc", "x2 = Ozc", "x3 = dGamma", "x4 = Gamma")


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


def session_variant(variant: Any):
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
                     np.array(session_variant(variant).dx_correct, float))


test_point.__test__ = False  # a function, not a pytest test


def test_point_table(dx: Any, variant: Any = None) -> str:
    """A small text table of ``dx`` next to ``dx_correct`` (four decimals, columns aligned)."""
    tp = test_point(variant)
    try:
        mine = [f"{v:.4f}" for v in as_array(dx, "dx", (4,))]
    except AnswerError:
        mine = ["-"] * 4  # not computed yet
    ref = [f"{v:.4f}" for v in tp.dx_correct]
    w1 = max(len("dx"), *map(len, mine))
    w2 = max(len("dx_correct"), *map(len, ref))
    lines = [f"{'state':<13}{'dx':>{w1}}  {'dx_correct':>{w2}}"]
    for label, value, r in zip(STATE_LABELS, mine, ref, strict=True):
        lines.append(f"{label:<13}{value:>{w1}}  {r:>{w2}}")
    return "\n".join(lines)


test_point_table.__test__ = False


def dx_slip(dx: np.ndarray, A: np.ndarray, B: np.ndarray, tp: TestPoint) -> Finding:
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
    # an input or a state left out of the product: B u or A x with some of its columns missing
    # (all of them left out is "A x alone" / "B u alone" above)
    candidates += _left_out(A, B, x, u)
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
        if close(dx, value):
            return finding
    # typed in from dx_correct or from a printout, and not A x + B u of any slip above
    if _typed_from(dx, tp.dx_correct):
        return Finding("dx", "copied", why=(
            f"these numbers match dx_correct, but they are not A x + B u {own} at the test point "
            "(tp.x, tp.u); compute dx from them in the cell"))
    return Finding("dx", "wrong", why=(
        f"it is not A x + B u {own} at the test point (tp.x, tp.u), nor a slip in computing it "
        "that this check knows; compute dx from the A and B you pass"))


#: the inputs and states as the messages name them (the order of u and x)
_INPUTS, _STATES = "u = [δf, δt, ΔM]", "x = [v_yc, Ω_zc, Γ̇, Γ]"
_COUNT = {1: "one", 2: "two", 3: "three", 4: "four"}


def _left_out(A: np.ndarray, B: np.ndarray, x: np.ndarray,
              u: np.ndarray) -> list[tuple[np.ndarray, Finding]]:
    """``A x + B u`` with one or more (not all) inputs, or states, left out of its product.

    The finding says how many entries the product leaves out, never which: a term the student
    did not write is not named (:mod:`labkit.checks.findings`, rule 4).
    """
    out = []
    for matrix, vector, part, whole, other in ((B, u, "B u", _INPUTS, A @ x),
                                               (A, x, "A x", _STATES, B @ u)):
        n = len(vector)
        noun = "inputs" if part == "B u" else "states"
        for k in range(1, n):
            for gone in itertools.combinations(range(n), k):
                kept = [i for i in range(n) if i not in gone]
                value = other + matrix[:, kept] @ vector[kept]
                out.append((value, Finding("dx", "missing", why=(
                    f"your dx is A x + B u with {_COUNT[k]} of the {_COUNT[n]} {noun} left out of "
                    f"{part}; {part} takes every column of {part[0]} with its entry of {whole}"))))
    return out


def _typed_from(dx: np.ndarray, dx_correct: np.ndarray) -> bool:
    """True when ``dx`` is ``dx_correct`` as a person types it in: every entry within half a unit
    of the second decimal (two decimals rounded or cut off), or rounded to one decimal.

    A dx that differs by more (an input left out changes an entry by 0.05 at Table 1) is not
    called typed in, whatever its relative difference.
    """
    dx, dx_correct = np.asarray(dx, float), np.asarray(dx_correct, float)
    slack = 1e-9 * (1 + np.abs(dx_correct))  # floating-point rounding of what was typed
    two = np.abs(dx - dx_correct) <= 0.005 + slack
    one = np.abs(dx - np.round(dx_correct, 1)) <= slack
    return bool(np.all(two | one))
