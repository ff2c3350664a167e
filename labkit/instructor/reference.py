"""Instructor reference: the linear car–trailer equations of Tasks 1–4 (never shipped to students).

These are the model answers.  They live in ``labkit/instructor``, which the student release and
the grading sandbox leave out (as they leave out ``tests/``), so that an instructor's script or
a documentation page can build the reference model from any folder
(``from labkit.instructor import reference``).  ``tests/test_linear_model.py`` confirms them
against the course's test point and closed-form limits, and ``tests/test_mechanics.py`` against
an independent derivation with sympy.physics.mechanics (``tests/mechanics.py``).
``python -m tests.make_fingerprints`` turns them into the numeric fingerprints that
``labkit.checks`` judges student answers by.
"""

from __future__ import annotations

import sympy as sp

from labkit import symbols as S
from labkit.linear_model import LinearModel

# Task 3: kinematics (Γ = ψ_t − ψ_c, linearised about Γ = 0)
Ozt = S.Ozc + S.dGamma
# lateral velocity of the trailer CoM in the trailer frame: hitch velocity rotated by −Γ, minus l1t Ω_zt
vyt = S.vyc - S.l3c * S.Ozc - S.vx * S.Gamma - S.l1t * Ozt
# its time derivative in the trailer frame
vyt_dot = S.vyc_dot - S.l3c * S.Ozc_dot - S.vx * S.dGamma - S.l1t * (S.Ozc_dot + S.dGamma_dot)
Ozt_dot = S.Ozc_dot + S.dGamma_dot

# Task 3c: slip angles (small angles)
alpha_f = S.delta_f - (S.vyc + S.l1c * S.Ozc) / S.vx
alpha_r = -(S.vyc - S.l2c * S.Ozc) / S.vx
alpha_t = S.delta_t - (vyt - S.l2t * Ozt) / S.vx

# Tire model: one axle = two tires
TIRES = {S.Fyf: 2 * S.kf * S.alpha_f, S.Fyr: 2 * S.kr * S.alpha_r, S.Fyt: 2 * S.kt * S.alpha_t}
SLIPS = {S.alpha_f: alpha_f, S.alpha_r: alpha_r, S.alpha_t: alpha_t}

# Task 1: car (lateral force balance and yaw moment about the car CoM), each "0 = ..."
car = [
    S.mc * (S.vyc_dot + S.vx * S.Ozc) - (S.Fyf + S.Fyr + S.Fyhc),
    S.Ic * S.Ozc_dot - (S.l1c * S.Fyf - S.l2c * S.Fyr - S.l3c * S.Fyhc + S.DeltaM),
]
# Task 2: trailer, in its own frame
trailer = [
    S.mt * (S.vyt_dot + S.vx * S.Ozt) - (S.Fyt + S.Fyht),
    S.It * S.Ozt_dot - (S.l1t * S.Fyht - S.l2t * S.Fyt),
]


def equations() -> list[sp.Expr]:
    """Task 4: four equations 0 = f_i(ẋ, x, u), hitch forces eliminated (F_yhc = −F_yht)."""
    trailer_sub = {S.vyt_dot: vyt_dot, S.Ozt: Ozt, S.Ozt_dot: Ozt_dot}
    lateral_t, yaw_t = (e.subs(trailer_sub) for e in trailer)
    Fyht = sp.solve(lateral_t, S.Fyht)[0]          # hitch force from the trailer's lateral balance
    subs = {S.Fyhc: -Fyht, **TIRES}
    f = [car[0].subs(S.Fyhc, -Fyht), car[1].subs(S.Fyhc, -Fyht), yaw_t.subs(S.Fyht, Fyht)]
    f = [e.subs(subs).subs(TIRES).subs(SLIPS) for e in f]
    return [sp.expand(e) for e in f] + [-S.Gamma_dot + S.dGamma]


def model() -> LinearModel:
    """The reference LinearModel."""
    return LinearModel.from_equations(equations())
