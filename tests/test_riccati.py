"""Tests of labkit.riccati: many LQRs at once, equal to control.lqr, and where it hands over."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest

from labkit import lqr, riccati
from labkit.stability import critical_speed
from labkit.widgets import LQRTuner

SPEEDS = np.linspace(1, 50, 100)  # the course's sweep [m/s]
COLUMN = {"delta_t": [1], "DeltaM": [2], "both": [1, 2]}


def _designs():
    """The corners of LQRTuner's slider box (each weight and R at an end of its slider) and the
    designs the notebooks and README use."""
    out = []
    for actuator, (lo, hi) in LQRTuner.Q_RANGE.items():
        for ends in itertools.product((lo, hi), repeat=4):
            for r in (1e-3, 1e3):
                out.append((actuator, 10.0 ** np.array(ends), r))
    out += [("delta_t", [1, 10, 10, 100], 1.0), ("DeltaM", [1e6, 1e7, 1e7, 1e8], 1.0),
            ("DeltaM", [0, 0, 0, 1e8], 1.0), ("both", [1e3, 1e3, 1e3, 1e3], np.diag([1.0, 1e-6]))]
    return out


def _rel(X, Y):
    """Relative difference per speed, in the Frobenius norm of the gain (its entries carry
    different units, so an entry-wise ratio would judge entries that are zero to roundoff)."""
    return np.linalg.norm(X - Y, axis=(1, 2)) / np.linalg.norm(Y, axis=(1, 2))


def _problem(model, params, actuator, Q, R, speeds=SPEEDS):
    A, B_all = model.state_space(params, speeds)
    return A, B_all[..., COLUMN[actuator]], np.diag(np.asarray(Q, float)), np.atleast_2d(R).astype(float)


def test_accepted_gains_equal_control_lqr_at_every_speed(model, params):
    """Over the tuner's whole slider box: every accepted gain equals control.lqr's to 1e-8 —
    or, at the few speeds where control.lqr solves its own equation less well than the batch
    (weights so small that the gain is ~1e-5), one Newton step from control.lqr's answer lands
    on the batch's, so the batch is the more accurate of the two there.  The corners are
    checked at every fourth speed of the course's sweep (one control.lqr each is the cost of
    this test), the notebooks' designs at all 100."""
    accepted = total = more_accurate = 0
    designs = _designs()
    for n, (actuator, q, r) in enumerate(designs):
        speeds = SPEEDS if n >= len(designs) - 4 else SPEEDS[::4]
        A, B, Q, R = _problem(model, params, actuator, q, r, speeds)
        batch = riccati.lqr_batch(A, B, Q, R)
        G = B @ np.linalg.solve(R, np.swapaxes(B, 1, 2))
        ok = batch.accepted
        # what every accepted solution is: symmetric, stabilising, solving the equation
        np.testing.assert_array_equal(batch.P, np.swapaxes(batch.P, 1, 2))
        assert np.all(batch.eigenvalues[ok].real < 0)
        assert np.all(riccati._residual(A[ok], G[ok], Q, batch.P[ok]) < 1e-8)
        np.testing.assert_allclose(batch.L, np.linalg.solve(R, np.swapaxes(B, 1, 2)) @ batch.P,
                                   rtol=1e-12, atol=0)
        K, S = zip(*(control.lqr(A[k], B[k], Q, R, method="scipy")[:2] for k in np.flatnonzero(ok)),
                   strict=True) if ok.any() else ((), ())
        K, S = np.array(K), np.array(S)
        rel = _rel(batch.L[ok], K)
        far = rel > 1e-8
        if far.any():
            k = np.flatnonzero(ok)[far]
            ours = riccati._residual(A[k], G[k], Q, batch.P[k])
            theirs = riccati._residual(A[k], G[k], Q, S[far])
            assert np.all(theirs > 10 * ours), (actuator, q, r, speeds[k])
            stepped = riccati._lyapunov(A[k] - G[k] @ S[far], Q + S[far] @ G[k] @ S[far])
            stepped_L = np.linalg.solve(R, np.swapaxes(B[k], 1, 2)) @ stepped
            assert np.all(_rel(batch.L[k], stepped_L) < 1e-9), (actuator, q, r, speeds[k])
            more_accurate += int(far.sum())
        accepted += int(ok.sum())
        total += ok.size
    # the batch does the work: most speeds of even these extreme designs are accepted
    assert accepted > 0.8 * total and more_accurate < 0.02 * total, (accepted, more_accurate, total)


#: the eigenvector step's relative residual for the typical designs: 1e-14 … 2e-13 measured
#: under five OpenBLAS kernels (Haswell, SkylakeX, Prescott, Sandybridge, Zen); POLISH_ABOVE
#: (1e-13) lies inside that spread, so *whether* Newton polishes a speed depends on the CPU and
#: is not what is tested: that the first step alone solves the equation to 1e-12 (five times the
#: worst seen, four decades below the 1e-8 the gains must match control.lqr to) is
EIGENVECTOR_STEP_RESIDUAL = 1e-12


def test_typical_designs_are_solved_to_roundoff_by_the_eigenvector_step_alone(model, params, monkeypatch):
    for actuator, q, r in [("delta_t", [1, 10, 10, 100], 1.0), ("DeltaM", [1e6, 1e7, 1e7, 1e8], 1.0),
                           ("delta_t", LQRTuner.DEFAULT_Q["delta_t"], 1.0),
                           ("DeltaM", LQRTuner.DEFAULT_Q["DeltaM"], 1.0)]:
        problem = _problem(model, params, actuator, q, r)
        batch = riccati.lqr_batch(*problem)
        assert batch.accepted.all()
        with monkeypatch.context() as m:           # no Newton step: accepted iff residual small
            m.setattr(riccati, "NEWTON_STEPS", 0)
            m.setattr(riccati, "POLISH_ABOVE", EIGENVECTOR_STEP_RESIDUAL)
            first = riccati.lqr_batch(*problem)
        assert first.accepted.all(), (actuator, q, SPEEDS[~first.accepted])
        # with or without polishing, the same gains (Newton only moves the last digits)
        assert np.all(_rel(first.L, batch.L) < 1e-10)


def test_unweighted_modes_on_the_imaginary_axis_are_refused(model, params):
    """Q = 0 at the open-loop critical speed: a pair of eigenvalues on the imaginary axis that Q
    does not see, so there is no stabilising solution; 5 m/s either side there is one (zero
    gain below, the mirrored pair above)."""
    crit = critical_speed(model, params).vx
    speeds = np.array([crit - 5.0, crit, crit + 5.0])
    batch = riccati.lqr_batch(*_problem(model, params, "delta_t", np.zeros(4), 1.0, speeds))
    np.testing.assert_array_equal(batch.accepted, [True, False, True])
    assert np.abs(batch.L[0]).max() < 1e-12


def test_a_mode_the_input_cannot_reach_is_refused():
    A = np.diag([0.5, -1.0, -2.0, -3.0])[None]   # unstable first mode, B has no part on it
    B = np.array([[0.0], [1.0], [1.0], [1.0]])[None]
    batch = riccati.lqr_batch(A, B, np.eye(4), np.eye(1))
    assert not batch.accepted[0] and np.all(batch.L == 0) and np.all(np.isnan(batch.eigenvalues))


def test_where_newton_stalls_the_sweep_uses_control_lqr(model, params, monkeypatch):
    """A slider corner (weights 10⁸ apart, R = 10⁻³): some speeds are polished and accepted,
    others refused because Newton's corrections stall above 1e-10 (the problem itself is
    ill-conditioned there); at exactly those the scheduled sweep's gain is control.lqr's."""
    q, r = [1e5, 1e-3, 1e5, 1e5], 1e-3
    A, B, Q, R = _problem(model, params, "delta_t", q, r)
    batch = riccati.lqr_batch(A, B, Q, R)
    refused = np.flatnonzero(~batch.accepted)
    assert 0 < refused.size < SPEEDS.size and (batch.polished & batch.accepted).any()
    calls = []
    solve = lqr._solve
    monkeypatch.setattr(lqr, "_solve", lambda *a: calls.append(a[4]) or solve(*a))
    d = lqr.design(model, params, 30.0, "delta_t", q, r)
    calls.clear()
    sweep = lqr.closed_loop_sweep(model, params, SPEEDS, d, scheduled=True)
    np.testing.assert_array_equal(calls, SPEEDS[refused])
    for k in refused:
        np.testing.assert_array_equal(sweep.gains[k], control.lqr(A[k], B[k], Q, R, method="scipy")[0])
    np.testing.assert_array_equal(sweep.gains[batch.accepted], batch.L[batch.accepted])


def test_scheduled_sweep_of_a_typical_design_never_calls_control_lqr(model, params, monkeypatch):
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    monkeypatch.setattr(lqr, "_solve", lambda *a: pytest.fail("control.lqr was called"))
    sweep = lqr.closed_loop_sweep(model, params, SPEEDS, d, scheduled=True)
    assert np.all(sweep.eigenvalues.real < 0)
