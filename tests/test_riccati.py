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


# -- issue 24: lqr_batch is public, so it checks its arguments as lqr.design does ----------------


def _five(model, params):
    A, B_all = model.state_space(params, np.linspace(5.0, 45.0, 5))
    return A, B_all[..., [1]]


@pytest.mark.parametrize("change, words", [
    (dict(R=-1.0), "R must be positive"),
    (dict(R=0.0), "R must be positive"),
    (dict(R=np.eye(2)), r"R must be a number for 1 input\(s\), got shape \(2, 2\)"),
    (dict(R="1"), "R must be numbers, got '1'"),
    (dict(Q=-np.eye(4)), r"Q\[0, 0\] \(weight on vyc\) is negative"),
    (dict(Q=np.eye(4) + np.triu(np.ones((4, 4)), 1)), r"Q must be symmetric: Q\[0, 1\]"),
    (dict(Q=np.array([[1.0, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])),
     "Q must be positive semi-definite"),
    (dict(Q=np.eye(3)), r"Q must be the 4 diagonal weights .* got shape \(3, 3\)"),
    (dict(Q=[1.0, np.nan, 1.0, 1.0]), r"Q\[1\] \(weight on Ozc\) must be finite"),
    (dict(A=lambda A, B: A[0]), r"A must be a stack of 4 × 4 .* got shape \(4, 4\)"),
    (dict(A=lambda A, B: A[:, :3]), r"got shape \(5, 3, 4\)"),
    (dict(A=lambda A, B: "A"), "A must be a stack of 4 × 4 state matrices"),
    (dict(A=lambda A, B: np.where(np.arange(16).reshape(4, 4) == 7, np.inf, A)),
     r"A must be finite: A\[0, 1, 3\] is inf"),
    (dict(B=lambda A, B: B[:4]), r"B must be .* n = 5 of A .* got shape \(4, 4, 1\)"),
    (dict(B=lambda A, B: np.where(True, np.nan, B)), r"B must be finite: B\[0, 0, 0\] is nan"),
    (dict(B=lambda A, B: B[..., :0]), r"m ≥ 1 inputs, got shape \(5, 4, 0\)"),
])
def test_lqr_batch_refuses_bad_arguments_naming_them(model, params, change, words):
    A, B = _five(model, params)
    args = dict(A=A, B=B, Q=np.eye(4), R=1.0)
    for key, value in change.items():
        args[key] = value(A, B) if callable(value) else value
    with pytest.raises(lqr.LQRError, match=words):
        riccati.lqr_batch(args["A"], args["B"], args["Q"], args["R"])


def test_lqr_batch_refuses_too_many_problems_before_any_work():
    n = riccati.MAX_BATCH + 1
    with pytest.raises(lqr.LQRError, match=rf"{n} problems .* more than the {riccati.MAX_BATCH} "
                                           r"allowed \(labkit.riccati.MAX_BATCH\)"):
        riccati.lqr_batch(np.zeros((n, 4, 4)), np.zeros((n, 4, 1)), np.eye(4), 1.0)


def test_checked_lqr_batch_is_the_unchecked_solve_and_takes_design_forms(model, params):
    """The public function only adds checks: on checked arguments its result is the private
    solve's, bit for bit; Q as four diagonal weights and R as a number mean diag(Q) and R·I."""
    A, B = _five(model, params)
    Q, R = np.diag([1.0, 10.0, 10.0, 100.0]), np.eye(1)
    ref = riccati._lqr_batch(A, B, Q, R)
    for q, r in ((Q, R), ([1.0, 10.0, 10.0, 100.0], 1.0), (Q.tolist(), [[1.0]])):
        got = riccati.lqr_batch(A, B, q, r)
        for field in ("L", "P", "accepted", "polished", "eigenvalues"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field))
    assert ref.accepted.all()


def test_scheduled_sweeps_take_the_unchecked_path(model, params, monkeypatch):
    """closed_loop_sweep's arguments are checked already (design() checked Q and R); the
    public lqr_batch's checks are not paid again on every slider move of the tuner."""
    d = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100])
    monkeypatch.setattr(riccati, "lqr_batch", lambda *a: pytest.fail("the checked path was used"))
    sweep = lqr.closed_loop_sweep(model, params, SPEEDS[::4], d, scheduled=True)
    assert np.all(sweep.eigenvalues.real < 0)
