"""The sympy.physics.mechanics derivation (tests/mechanics.py) against the reference equations.

Two derivations that share nothing but the parameter names: the instructor's linear equations of
Tasks 1–4 (tests/reference.py) and Kane's method on the full nonlinear planar model, linearised
exactly at straight driving.  If they agree, both are right (or wrong in the same way, which the
course's own test point in test_linear_model.py rules out).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import labkit
from tests import mechanics
from tests.conftest import parameter_sets


def _param_sets(base: labkit.Params) -> dict[str, labkit.Params]:
    return parameter_sets(base, seed=11)


@pytest.mark.parametrize("name", ["table1", "com_0.5", "heavy_trailer", "com_0.5_heavy",
                                  "com_behind_axle", "random"])
@pytest.mark.parametrize("vx", [5.0, 20.0, 35.0, 60.0])
def test_linearised_mechanics_equals_reference(params, model, name, vx):
    p = _param_sets(params)[name]
    A, B = mechanics.linear_state_space(p, vx)
    A_ref, B_ref = model.state_space(p, vx)
    # both are exact (symbolic Jacobians, then one 4x4 solve in floats); they differ only by
    # roundoff (observed ~1e-14), so 1e-10 relative to each column's largest entry is tight
    # and still a million times looser than the noise
    for got, ref in ((A, A_ref), (B, B_ref)):
        scale = np.abs(ref).max(axis=0)
        np.testing.assert_allclose(got / scale, ref / scale, rtol=0, atol=1e-10)


def test_mass_matrix_depends_on_the_hitch_angle_only():
    d = mechanics.derive()
    M = d["M"]
    X, Y, psi, Gam = d["q"]
    assert sp.simplify(M - M.T) == sp.zeros(4, 4)
    assert M.atoms(sp.core.function.AppliedUndef) <= {psi, Gam}
    # the car heading enters through rotations only and cancels (speeds are in the car frame)
    assert sp.simplify(M.diff(psi)) == sp.zeros(4, 4)
    assert M.diff(Gam) != sp.zeros(4, 4)        # the state-dependent mass matrix of the course


def test_mass_matrix_is_positive_definite(params):
    c = mechanics._compiled()
    p = [getattr(params, k) for k in mechanics.PARAM_NAMES]
    for Gam in np.linspace(-1.5, 1.5, 7):
        M = np.asarray(c["M"](0, 0, 0, Gam, 20, 0, 0, 0, *p, 0, 0, 0, 0, 0, 0, 0), dtype=float)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_slip_angles_reduce_to_the_course_formulas():
    # for straight rolling with small lateral motion the arctan slips are the linear ones of
    # Task 3c; compare the first-order Taylor terms symbolically
    d = mechanics.derive()
    Gam = d["q"][3]
    vx, vy, Ozc, dG = d["w"]
    P = d["params"]
    df, dt = d["inputs"][:2]
    eps = sp.Symbol("epsilon")
    small = {vy: eps * vy, Ozc: eps * Ozc, dG: eps * dG, Gam: eps * Gam, df: eps * df, dt: eps * dt}
    Ozt = Ozc + dG
    course = [
        df - (vy + P["l1c"] * Ozc) / vx,
        -(vy - P["l2c"] * Ozc) / vx,
        dt - (vy - P["l3c"] * Ozc - vx * Gam - P["l1t"] * Ozt - P["l2t"] * Ozt) / vx,
    ]
    for alpha, expected in zip(d["slips"], course, strict=True):
        first = sp.series(alpha.subs(small, simultaneous=True), eps, 0, 2).removeO().coeff(eps)
        assert sp.simplify(first - expected) == 0


def test_evaluated_sympy_baseline_equals_lambdified(params):
    # the benchmark's slow baseline must solve the same equations as the compiled model
    rng = np.random.default_rng(5)
    for _ in range(2):
        y = rng.normal(size=8) * [1, 1, 0.3, 0.3, 0.3, 10, 10, 1]
        y[0] = 25.0
        u = rng.normal(size=4) * [0.05, 0.05, 1000.0, 1000.0]
        expected = mechanics.rhs(params, y, u)
        np.testing.assert_allclose(mechanics.rhs_evaluate(params, y, u), expected, rtol=1e-9,
                                   atol=1e-12 * np.abs(expected).max())
