"""Tests of labkit.lqr: LQR designs, closed-loop sweeps and their critical speed, Bryson's rule."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.optimize import brentq

import labkit
from labkit import lqr
from labkit.stability import critical_speed, damping_ratio, stability_sweep

SPEEDS = np.linspace(1, 50, 100)  # the course's sweep [m/s]
# designs the physics is checked on: both actuators, small and large weights
CASES = [
    ("delta_t", [1, 1, 1, 1], 1.0),
    ("delta_t", [1, 10, 10, 100], 1.0),
    ("DeltaM", [1e6, 1e7, 1e7, 1e8], 1.0),
    ("DeltaM", [0, 0, 0, 1e8], 1.0),
    ("both", [1e3, 1e3, 1e3, 1e3], np.diag([1.0, 1e-6])),
]


def max_real(A) -> float:
    return float(np.linalg.eigvals(A).real.max())


@pytest.mark.parametrize("actuator, Q, R", CASES)
@pytest.mark.parametrize("vx", [10.0, 30.0, 45.0])   # below and above the open-loop critical speed
def test_design_solves_the_riccati_equation_and_stabilises(model, params, actuator, Q, R, vx):
    d = lqr.design(model, params, vx, actuator, Q, R)
    A, B_all = model.state_space(params, vx)
    B = B_all[:, [{"delta_t": 1, "DeltaM": 2}[n] for n in d.inputs]]
    np.testing.assert_array_equal(d.A, A)
    np.testing.assert_array_equal(d.B, B)
    Rm, S = np.atleast_2d(d.R), d.S
    # the gain is R^-1 B^T S, and S solves A^T S + S A - S B R^-1 B^T S + Q = 0
    np.testing.assert_allclose(d.L, np.linalg.solve(Rm, B.T @ S), rtol=1e-8, atol=1e-12 * np.abs(d.L).max())
    term = S @ B @ np.linalg.solve(Rm, B.T @ S)
    residual = A.T @ S + S @ A - term + d.Q
    scale = np.abs(A.T @ S).max() + np.abs(term).max() + np.abs(d.Q).max()
    assert np.abs(residual).max() < 1e-8 * scale  # SciPy's ARE solver is backward stable to ~1e-12
    assert np.allclose(S, S.T, rtol=1e-10, atol=1e-12 * np.abs(S).max())
    assert np.linalg.eigvalsh(0.5 * (S + S.T)).min() > -1e-9 * np.abs(S).max()  # S >= 0
    # closed loop A - B L is Hurwitz, and its eigenvalues are the ones reported
    Acl = A - B @ d.L
    assert max_real(Acl) < 0
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)), d.eigenvalues, rtol=1e-9)
    np.testing.assert_allclose(d.damping, damping_ratio(d.eigenvalues))
    assert d.L.shape == (len(d.inputs), 4)


def test_optimal_cost_equals_the_simulated_integral(model, params):
    """x0ᵀ S x0 = ∫ xᵀQx + uᵀRu dt along the closed-loop run (simulated with the design)."""
    d = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100])
    x0 = np.array([0.2, 0.05, -0.1, 0.05])     # m/s, rad/s, rad/s, rad
    run = labkit.simulate_linear(model, params, 30.0, 30.0, feedback=d, x0=x0, dt=0.001,
                                 rtol=1e-11, atol=1e-14)
    x, u = run.x, run.delta_t[:, None]
    integrand = np.einsum("ni,ij,nj->n", x, d.Q, x) + np.einsum("ni,ij,nj->n", u, d.R, u)
    # slowest closed-loop mode decays like exp(-0.7 t): after 30 s the tail is < 1e-9 of the
    # cost; trapezoid on 1 ms steps errs by ~1e-7 relative for modes up to 10 rad/s
    simulated = np.trapezoid(integrand, run.t)
    assert simulated == pytest.approx(d.cost(x0), rel=1e-5)
    np.testing.assert_allclose(run.delta_t, -(x @ d.L.T)[:, 0], rtol=1e-12, atol=1e-15)


def test_scheduled_equals_fixed_at_the_design_speed(model, params):
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    speeds = np.array([10.0, 20.0, 30.0, 40.0])
    fixed = lqr.closed_loop_sweep(model, params, speeds, d)
    sched = lqr.closed_loop_sweep(model, params, speeds, d, scheduled=True)
    np.testing.assert_allclose(sched.gains[2], d.L, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(sched.eigenvalues[2]), np.sort_complex(fixed.eigenvalues[2]),
                               rtol=1e-10)
    # elsewhere the scheduled gain is the design at that speed
    other = lqr.design(model, params, 40.0, "DeltaM", d.Q)
    np.testing.assert_allclose(sched.gains[3], other.L, rtol=1e-10)
    assert not np.allclose(sched.gains[3], d.L, rtol=1e-3)
    np.testing.assert_array_equal(fixed.gains, np.broadcast_to(d.L, (4, 1, 4)))


def test_sweep_holds_the_closed_loop_eigenvalues(model, params):
    d = lqr.design(model, params, 30.0, "delta_t", [1, 1, 1, 1])
    sweep = lqr.closed_loop_sweep(model, params, SPEEDS, d)
    assert isinstance(sweep, labkit.StabilitySweep)   # plots draw it as they draw open loop
    for k in (0, 40, 99):
        A, B = model.state_space(params, SPEEDS[k])
        direct = np.linalg.eigvals(A - B[:, [1]] @ d.L)
        np.testing.assert_allclose(np.sort_complex(sweep.eigenvalues[k]), np.sort_complex(direct), rtol=1e-10)
    np.testing.assert_allclose(sweep.damping, damping_ratio(sweep.eigenvalues))
    assert sweep.critical is None and sweep.min_damping.min() > 0


def test_zero_weight_on_a_stable_plant_gives_zero_gain_and_the_lyapunov_limit(model, params):
    """Q = εQ0 → 0 at a stable speed: S ≈ ε S0 with Aᵀ S0 + S0 A + Q0 = 0, so L ≈ ε R⁻¹ Bᵀ S0."""
    vx = 20.0
    A, B = model.state_space(params, vx)
    assert max_real(A) < 0
    zero = lqr.design(model, params, vx, "delta_t", [0, 0, 0, 0])
    assert np.abs(zero.L).max() < 1e-12  # S = 0 is the stabilising solution when A is stable
    Q0 = np.diag([1.0, 2.0, 3.0, 4.0])
    S0 = solve_continuous_lyapunov(A.T, -Q0)
    L0 = (B[:, [1]].T @ S0)
    errors = []
    for eps in (1e-4, 1e-5, 1e-6):
        d = lqr.design(model, params, vx, "delta_t", eps * Q0)
        errors.append(np.abs(d.L / eps - L0).max() / np.abs(L0).max())
    # the neglected term S B R^-1 B^T S is of order eps^2: the relative error falls tenfold per
    # decade of eps (first order), from ~3e-3 at eps = 1e-4
    assert errors[-1] < 1e-4
    assert 8 < errors[0] / errors[1] < 12 and 8 < errors[1] / errors[2] < 12, errors


def test_zero_weight_on_an_unstable_plant_mirrors_the_unstable_pair(model, params):
    """Q = 0 above the critical speed: the cheapest stabilisation reflects the unstable
    eigenvalues about the imaginary axis and leaves the stable ones where they are."""
    vx = 40.0
    A, _ = model.state_space(params, vx)
    eig = np.linalg.eigvals(A)
    assert (eig.real > 0).sum() == 2
    d = lqr.design(model, params, vx, "delta_t", np.zeros(4))
    expected = np.sort_complex(np.where(eig.real > 0, -eig.conj(), eig))
    np.testing.assert_allclose(d.eigenvalues, expected, rtol=1e-7)


def test_bryson_rule_and_the_scale_invariance_of_the_gain(model, params):
    x_max = [0.5, np.radians(5), np.radians(10), np.radians(3)]
    Q, R = lqr.bryson(x_max, np.radians(5))
    np.testing.assert_allclose(np.diag(Q), 1 / np.array(x_max) ** 2)
    assert R == pytest.approx(1 / np.radians(5) ** 2)
    a = lqr.design(model, params, 30.0, "delta_t", Q, R)
    b = lqr.design(model, params, 30.0, "delta_t", Q / R, 1.0)  # only Q/R matters
    np.testing.assert_allclose(a.L, b.L, rtol=1e-8)
    np.testing.assert_allclose(a.S, b.S * R, rtol=1e-8)
    # an acceptable size of infinity puts no weight on that state
    Q2, R2 = lqr.bryson([np.inf, np.inf, np.inf, 0.05], [np.radians(5), 2000.0])
    np.testing.assert_array_equal(np.diag(Q2)[:3], 0.0)
    np.testing.assert_allclose(np.diag(R2), [1 / np.radians(5) ** 2, 1 / 2000.0**2])
    both = lqr.design(model, params, 30.0, "both", Q2, R2)
    assert both.L.shape == (2, 4) and max_real(both.A - both.B @ both.L) < 0


def test_bigger_input_weight_means_smaller_gain_and_effort(model, params):
    cheap = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100], 0.01)
    dear = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100], 100.0)
    assert np.linalg.norm(dear.L) < np.linalg.norm(cheap.L)


# ---------------------------------------------------------------------------------------------
# closed-loop critical speed


def _brute_critical(model, params, d, v_max):
    """First sign change of the largest real part on a fine grid, refined by brentq."""
    def f(v):
        return max_real(lqr.closed_loop_matrix(model, params, v, d.L, d.inputs))
    grid = np.linspace(0.05, v_max, 4000)
    vals = np.array([f(v) for v in grid])
    if not (vals > 0).any():
        return None
    k = int(np.argmax(vals > 0))
    return brentq(f, grid[k - 1], grid[k], xtol=1e-12)


@pytest.mark.parametrize("actuator, Q", [("DeltaM", [1e6] * 4), ("DeltaM", [1e5, 1e5, 1e6, 1e7]),
                                         ("DeltaM", [1, 1, 1, 1])])
def test_fixed_gain_critical_speed_is_exact(model, params, actuator, Q):
    d = lqr.design(model, params, 30.0, actuator, Q)
    crit = lqr.fixed_gain_critical_speed(model, params, d, 100.0)
    brute = _brute_critical(model, params, d, 100.0)
    assert crit is not None and brute is not None
    assert crit.vx == pytest.approx(brute, abs=1e-6)  # brentq to 1e-12 on a smooth crossing
    Acl = lqr.closed_loop_matrix(model, params, crit.vx, d.L, d.inputs)
    assert abs(max_real(Acl)) < 1e-6
    assert crit.kind == "oscillatory"
    worst = crit.eigenvalues[np.argmax(crit.eigenvalues.real)]
    assert crit.frequency_hz == pytest.approx(abs(worst.imag) / (2 * np.pi), rel=1e-6)
    # the sweep reports it when it lies inside
    sweep = lqr.closed_loop_sweep(model, params, np.linspace(1, 100, 50), d)
    assert sweep.critical.vx == pytest.approx(crit.vx, rel=1e-12)
    inside = lqr.closed_loop_sweep(model, params, np.linspace(1, 0.9 * crit.vx, 20), d)
    assert inside.critical is None


def test_zero_gain_critical_speed_is_the_open_loop_one(model, params):
    d = lqr.design(model, params, 20.0, "delta_t", np.zeros(4))  # stable plant: L = 0
    crit = lqr.fixed_gain_critical_speed(model, params, d, 100.0)
    open_loop = critical_speed(model, params)
    assert crit.vx == pytest.approx(open_loop.vx, rel=1e-9)
    assert crit.kind == open_loop.kind


def test_closed_loop_characteristic_polynomial_reproduces_the_model_for_zero_gain(model, params):
    c = lqr._closed_loop_charpoly(model, params, np.zeros((1, 4)), ("delta_t",), 50.0)
    exact = model.charpoly_coefficients(params)
    # both are vx^K det(s M - D); the symbolic bound may use a higher K: compare as functions
    for v in (0.5, 7.0, 31.0, 49.0):
        ours = np.polynomial.polynomial.polyval(v, c.T)
        theirs = np.polynomial.polynomial.polyval(v, exact.T)
        ratio = ours / theirs
        assert np.allclose(ratio, ratio[-1], rtol=1e-8), ratio  # same polynomial in s up to a factor


def test_stable_fixed_gains_have_no_critical_speed(model, params):
    d = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100])
    assert lqr.fixed_gain_critical_speed(model, params, d, 100.0) is None
    assert _brute_critical(model, params, d, 100.0) is None


def test_sweep_is_drawn_by_the_stability_plots(model, params):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from labkit import plots

    d = lqr.design(model, params, 30.0, "DeltaM", [1e6] * 4)
    sweep = lqr.closed_loop_sweep(model, params, SPEEDS, d)
    art = plots.plot_damping(sweep, sweep.critical)
    np.testing.assert_allclose(art["modes"][0].get_ydata(), sweep.damping[:, 0])
    assert art["critical"] is not None
    art = plots.plot_locus(sweep)
    assert art["points"].get_offsets().shape == (400, 2)
    plt.close("all")


# ---------------------------------------------------------------------------------------------
# errors


@pytest.mark.parametrize("Q, words", [
    ([1, 2, 3], "4 diagonal weights"),
    (np.ones((3, 3)), "shape (3, 3)"),
    ([1, -2, 3, 4], "Q[1] (weight on Ozc) is negative"),
    ([1, np.nan, 3, 4], "Q[1] (weight on Ozc) must be finite"),
    ([1, 2, np.inf, 4], "must be finite"),
    (np.array([[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
     "Q must be symmetric: Q[0, 1] = 2"),
    (np.array([[1, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]), "positive semi-definite"),
    ("big", "Q must be numbers"),
    ([1j, 1, 1, 1], "Q must be real"),
])
def test_bad_Q_is_refused_with_the_argument_named(model, params, Q, words):
    with pytest.raises(lqr.LQRError) as info:
        lqr.design(model, params, 30.0, "delta_t", Q)
    assert words in str(info.value)


def test_nearly_symmetric_Q_is_symmetrised(model, params):
    Q = np.diag([1.0, 1e8, 1.0, 1e8])
    Q[0, 1], Q[1, 0] = 1.0, 1.0 + 1e-7   # roundoff-size asymmetry, larger than control's 1e-8 absolute
    d = lqr.design(model, params, 30.0, "DeltaM", Q)
    np.testing.assert_array_equal(d.Q, d.Q.T)


@pytest.mark.parametrize("actuator, R, words", [
    ("delta_t", 0.0, "R must be positive"),
    ("delta_t", -1.0, "R must be positive"),
    ("delta_t", [1.0, 2.0], "R must be a number for 1 input"),
    ("both", np.ones((3, 3)), "2 diagonal entries or a 2 × 2 matrix"),
    ("both", [1.0, 0.0], "R[1, 1] must be positive"),
    ("both", np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
    ("delta_t", np.nan, "R must be finite"),
])
def test_bad_R_is_refused(model, params, actuator, R, words):
    with pytest.raises(lqr.LQRError) as info:
        lqr.design(model, params, 30.0, actuator, np.ones(4), R)
    assert words in str(info.value)


@pytest.mark.parametrize("name, suggestion", [("delta_T", "delta_t"), ("deltaM", "DeltaM"),
                                              ("torque", None), ("Both", "both")])
def test_unknown_actuator_names_the_nearest(model, params, name, suggestion):
    with pytest.raises(lqr.LQRError) as info:
        lqr.design(model, params, 30.0, name, np.ones(4))
    text = str(info.value)
    assert f"unknown actuator {name!r}" in text and "'delta_t', 'DeltaM', 'both'" in text
    if suggestion:
        assert f"did you mean {suggestion!r}" in text


@pytest.mark.parametrize("vx", [0.0, -5.0, np.inf, "fast"])
def test_bad_speed_is_refused(model, params, vx):
    with pytest.raises(lqr.LQRError, match="vx must be"):
        lqr.design(model, params, vx, "delta_t", np.ones(4))


class _Uncontrollable:
    """A plant whose unstable mode the input cannot reach (B orthogonal to its left eigenvector)."""

    def state_space(self, params, vx):
        A = np.diag([0.5, -1.0, -2.0, -3.0])
        B = np.zeros((4, 3))
        B[1:, :] = 1.0
        return A, B


def test_not_stabilisable_names_speed_and_actuator(params):
    with pytest.raises(lqr.LQRError) as info:
        lqr.design(_Uncontrollable(), params, 12.5, "DeltaM", np.ones(4))
    text = str(info.value)
    assert "not stabilisable at vx = 12.5 m/s with actuator 'DeltaM'" in text and "0.5" in text


def test_scheduled_sweep_names_the_speed_where_design_fails(params):
    d = lqr._solve(np.diag([-0.5, -1.0, -2.0, -3.0]), np.ones((4, 1)), np.eye(4), np.eye(1), 1.0, "delta_t")

    class Switching(_Uncontrollable):
        def state_space(self, params, vx):
            vx = np.atleast_1d(vx)
            A = np.zeros((vx.size, 4, 4))
            for k, v in enumerate(vx):
                A[k] = np.diag([0.5 if v > 20 else -0.5, -1.0, -2.0, -3.0])
            B = np.zeros((vx.size, 4, 3))
            B[:, 1:, :] = 1.0
            return A, B

    with pytest.raises(lqr.LQRError, match="not stabilisable at vx = 25 m/s"):
        lqr.closed_loop_sweep(Switching(), params, [10.0, 25.0], d, scheduled=True)


@pytest.mark.parametrize("x_max, u_max, words", [
    ([1, 1, 1], 1.0, "x_max must hold 4 sizes"),
    ([1, 0, 1, 1], 1.0, "x_max[1] (Ozc) must be a positive size"),
    ([1, 1, 1, 1], np.inf, "u_max[0] must be a positive size"),
    ([1, 1, 1, 1], [1, 2, 3], "u_max must be one size"),
    ([1, np.nan, 1, 1], 1.0, "x_max[1] (Ozc)"),
])
def test_bryson_refuses_bad_sizes(x_max, u_max, words):
    with pytest.raises(lqr.LQRError) as info:
        lqr.bryson(x_max, u_max)
    assert words in str(info.value)


def test_sweep_refuses_bad_arguments(model, params):
    d = lqr.design(model, params, 30.0, "delta_t", np.ones(4))
    with pytest.raises(TypeError, match="LQRDesign"):
        lqr.closed_loop_sweep(model, params, SPEEDS, d.L)
    with pytest.raises(lqr.LQRError, match="speeds must be a positive"):
        lqr.closed_loop_sweep(model, params, [0.0, 10.0], d)


def test_repr_shows_the_gains_with_units(model, params):
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    text = repr(d)
    assert "torque vectoring ΔM at vx = 30 m/s" in text and "Q = diag(1e+06, 1e+07, 1e+07, 1e+08)" in text
    for unit in ("N·s", "N·m·s/rad", "N·m/rad"):
        assert unit in text
    assert f"{d.L[0, 3]:.4g} N·m/rad" in text
    assert d.inputs == ("DeltaM",) and d.gain_table()[3] == ("DeltaM", "Gamma", d.L[0, 3], "N·m/rad")
    assert "trailer steering δt and torque vectoring ΔM" in repr(
        lqr.design(model, params, 30.0, "both", np.ones(4)))


def test_linear_closed_loop_run_matches_the_matrix_exponential(model, params):
    d = lqr.design(model, params, 35.0, "both", [10, 100, 100, 1000], np.diag([1.0, 1e-6]))
    x0 = np.array([0.1, -0.02, 0.05, 0.03])
    run = labkit.simulate_linear(model, params, 35.0, 4.0, feedback=d, x0=x0, rtol=1e-11, atol=1e-14)
    Acl = d.A - d.B @ d.L
    for k in (50, 150, 400):
        np.testing.assert_allclose(run.x[k], expm(Acl * run.t[k]) @ x0, rtol=1e-7, atol=1e-11)
    np.testing.assert_allclose(run.inputs[:, 1:3], -run.x @ d.L.T, rtol=1e-12, atol=1e-12)


def test_nonlinear_and_linear_closed_loops_agree_for_the_course_input(model, params):
    """Above the open-loop critical speed, both controllers keep the two models together."""
    for act, Q in (("delta_t", [1, 10, 10, 100]), ("DeltaM", [1e6, 1e7, 1e7, 1e8])):
        d = lqr.design(model, params, 35.0, act, Q)
        kw = dict(delta_f=labkit.course_sine_steer, feedback=d)
        nl = labkit.simulate(params, 35.0, 10.0, **kw)
        li = labkit.simulate_linear(model, params, 35.0, 10.0, **kw)
        assert nl.status == "end_time"
        # 0.1° of steering: second-order effects (the speed loss, arctan, cos Γ) are below 1 %
        for name in ("vyc", "Ozc", "dGamma", "Gamma", act):
            a, b = getattr(nl, name), getattr(li, name)
            assert np.abs(a - b).max() < 0.01 * np.abs(b).max(), name


def test_limits_apply_to_a_design(model, params):
    d = lqr.design(model, params, 35.0, "delta_t", [1, 10, 10, 100])
    limit = np.radians(0.01)   # far below what the course manoeuvre asks for
    run = labkit.simulate(params, 35.0, 6.0, delta_f=labkit.course_sine_steer, feedback=d,
                          limits={"delta_t": limit})
    free = labkit.simulate(params, 35.0, 6.0, delta_f=labkit.course_sine_steer, feedback=d)
    assert np.abs(free.delta_t).max() > 2 * limit
    assert np.abs(run.delta_t).max() == pytest.approx(limit, rel=1e-12)


def test_feedback_inputs_contradicting_a_design_are_refused(model, params):
    d = lqr.design(model, params, 35.0, "delta_t", [1, 10, 10, 100])
    with pytest.raises(ValueError, match="contradicts the design"):
        labkit.simulate(params, 35.0, 1.0, feedback=d, feedback_inputs="DeltaM")
    run = labkit.simulate(params, 35.0, 1.0, feedback=d, feedback_inputs="delta_t", Gamma0=0.01)
    assert np.abs(run.delta_t).max() > 0


def test_open_and_closed_loop_sweeps_share_the_speeds(model, params):
    d = lqr.design(model, params, 30.0, "delta_t", np.ones(4))
    open_loop = stability_sweep(model, params, SPEEDS)
    closed = lqr.closed_loop_sweep(model, params, SPEEDS, d, scheduled=True)
    np.testing.assert_array_equal(open_loop.speeds, closed.speeds)
    assert open_loop.min_damping.min() < 0 < closed.min_damping.min()
