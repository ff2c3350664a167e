"""Tests of labkit.simulation: the nonlinear model against independent derivations and physics."""

from __future__ import annotations

import copy
import inspect
import math
import re
import warnings

import numpy as np
import pytest

import labkit
from labkit import _names, _simcore
from labkit.simulation import (
    SimulationResult,
    course_sine_steer,
    lane_change,
    nonlinear_rhs,
    simulate,
    simulate_linear,
    sine_steer,
    step_steer,
)
from tests import mechanics
from tests.conftest import parameter_sets

SPEEDS = (5.0, 20.0, 35.0, 60.0)
G = 9.81




def _param_sets(base: labkit.Params) -> dict[str, labkit.Params]:
    return parameter_sets(base, seed=2024)


PARAM_SETS = ("table1", "com_0.5", "heavy_trailer", "random")


def _numeric_linearisation(params, vx):
    """Central differences of nonlinear_rhs at straight driving, then Richardson extrapolation."""
    y0 = np.array([vx, 0, 0, 0, 0, 0, 0, 0.0])
    u0 = np.zeros(4)

    def derivative(shift, h):
        return (shift(h) - shift(-h)) / (2 * h)

    def richardson(shift, h):
        return (4 * derivative(shift, h / 2) - derivative(shift, h)) / 3

    A = np.empty((4, 4))
    B = np.empty((4, 3))
    for j in range(4):
        e = np.zeros(8)
        e[1 + j] = 1.0
        A[:, j] = richardson(lambda h, e=e: nonlinear_rhs(params, y0 + h * e, u0)[1:5], 1e-4)
    for j, scale in enumerate((1.0, 1.0, 1e4)):  # ΔM in N m is four orders above the angles
        e = np.zeros(4)
        e[j] = scale
        B[:, j] = richardson(lambda h, e=e: nonlinear_rhs(params, y0, u0 + h * e)[1:5], 1e-4) / scale
    return A, B


def _random_states(rng, n, p, scales):
    """Random states at which every axle rolls forward (the course's arctan slip applies)."""
    out = []
    while len(out) < n:
        y = rng.normal(size=8) * scales
        y[0] = rng.uniform(2.0, 50.0)
        vx, vy, Ozc, Gam = y[0], y[1], y[2], y[4]
        # the trailer axle's velocity along the trailer axis (the hitch-relative part is across it)
        if math.cos(Gam) * vx + math.sin(Gam) * (vy - p.l3c * Ozc) > 0.5:
            out.append(y)
    return out


def _static_axle_loads(p):
    """Axle loads [N] (front, rear, trailer) of the car–trailer standing straight, from statics.

    Unknowns: the three axle loads and the vertical hitch force on the trailer, Fh (on the car
    -Fh).  Equations: vertical force balance and moment balance about the ground origin (at the
    car CoM; positions along the common x axis, trailer behind the hitch) for each body.
    """
    x_f, x_r, x_h = p.l1c, -p.l2c, -p.l3c
    x_tc, x_ta = x_h - p.l1t, x_h - p.l1t - p.l2t            # trailer CoM and axle
    # rows: car ΣFz, car ΣM, trailer ΣFz, trailer ΣM; columns: Fzf, Fzr, Fzt, Fh
    M = np.array([[1.0, 1.0, 0.0, -1.0],
                  [x_f, x_r, 0.0, -x_h],
                  [0.0, 0.0, 1.0, 1.0],
                  [0.0, 0.0, x_ta, x_h]])
    rhs = np.array([p.mc * G, 0.0, p.mt * G, p.mt * G * x_tc])
    Fzf, Fzr, Fzt, _ = np.linalg.solve(M, rhs)
    return {"f": Fzf, "r": Fzr, "t": Fzt}


def _assert_matrices_close(num, ref, rtol):
    # entries that are exactly zero in the reference (the Γ row, the δ-columns of structural
    # zeros) must come out zero to roundoff relative to their column's scale
    scale = np.abs(ref).max(axis=0, keepdims=True)
    np.testing.assert_allclose(num, ref, rtol=rtol, atol=1e-12 * scale.max())
    assert np.all(np.abs(num - ref) <= rtol * np.maximum(np.abs(ref), 1e-9 * scale))


# ---------------------------------------------------------------------------------------------
# consistency with the linear model and with the mechanics derivation


@pytest.mark.parametrize("name", PARAM_SETS)
@pytest.mark.parametrize("vx", SPEEDS)
def test_numeric_linearisation_equals_reference(params, model, name, vx):
    p = _param_sets(params)[name]
    A, B = _numeric_linearisation(p, vx)
    A_ref, B_ref = model.state_space(p, vx)
    # Richardson-extrapolated central differences are accurate to ~1e-10 here (truncation
    # O(h^4) with h = 1e-4, roundoff ~1e-16/h); 1e-6 leaves room and still catches any wrong term
    _assert_matrices_close(A, A_ref, 1e-6)
    _assert_matrices_close(B, B_ref, 1e-6)


@pytest.mark.parametrize("name", PARAM_SETS)
def test_rhs_equals_mechanics_at_random_states(params, name):
    p = _param_sets(params)[name]
    rng = np.random.default_rng(7)
    for y in _random_states(rng, 20, p, [1, 2, 0.5, 0.5, 0.6, 100, 100, 3]):
        u = rng.normal(size=4) * [0.1, 0.1, 2000.0, 3000.0]
        expected = mechanics.rhs(p, y, u)
        # two exact float evaluations of the same mechanics: agreement to roundoff
        np.testing.assert_allclose(nonlinear_rhs(p, y, u), expected, rtol=1e-9,
                                   atol=1e-11 * np.abs(expected).max())


@pytest.mark.parametrize("mu", (1.0, 0.3))
def test_saturating_tire_equals_mechanics_with_brush_tire(params, mu):
    p = params.with_trailer_com(0.5)           # a hitch load, so the car's axle loads change
    loads = _static_axle_loads(p)
    # the statics is right: the axles carry the whole weight, and the hitch load moves weight
    # off the car's front axle compared with the car alone
    assert sum(loads.values()) == pytest.approx((p.mc + p.mt) * G, rel=1e-12)
    assert loads["f"] < p.mc * G * p.l2c / (p.l1c + p.l2c)
    stiff = {"f": 2 * p.kf, "r": 2 * p.kr, "t": 2 * p.kt}

    def tire(alpha, axle):
        return mechanics.tire_brush(stiff[axle], mu * loads[axle], alpha)

    rng = np.random.default_rng(3)
    for y in _random_states(rng, 20, p, [1, 3, 0.8, 0.8, 0.6, 10, 10, 1]):
        u = rng.normal(size=4) * [0.1, 0.1, 2000.0, 0.0]
        expected = mechanics.rhs(p, y, u, tire=tire)
        got = nonlinear_rhs(p, y, u, tire="saturating", mu=mu)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-11 * np.abs(expected).max())


def test_saturating_tire_is_linear_for_small_slip(params):
    p = params
    vx, vy, r, delta_f = 20.0, 1e-5, 1e-6, 1e-6
    y = np.array([vx, vy, r, 0.0, 0.0, 0, 0, 0])
    # the brush force is C α (1 − |α|/α_sl + (α/α_sl)²/3) with α_sl = 3 μ Fz / C: relative to
    # the linear C α it differs by |α|/α_sl to first order.  Slip angles at this state (Γ = 0):
    slips = {"f": delta_f - math.atan2(vy + p.l1c * r, vx), "r": -math.atan2(vy - p.l2c * r, vx),
             "t": -math.atan2(vy - (p.l3c + p.Lt) * r, vx)}
    stiff = {"f": 2 * p.kf, "r": 2 * p.kr, "t": 2 * p.kt}
    loads = _static_axle_loads(p)
    rel = max(abs(slips[k]) * stiff[k] / (3 * loads[k]) for k in slips)
    assert 1e-7 < rel < 1e-5                   # ≈ 1.4e-6 (rear axle)
    # each rhs component sums the three axle forces; in dvx/dt the front force's longitudinal
    # part and the velocity products (m r vy) nearly cancel, which doubles the relative
    # deviation there (2.1 rel measured), so 4 rel; the kinematic rows are identical (atol 0)
    np.testing.assert_allclose(nonlinear_rhs(p, y, [delta_f, 0, 0, 0], tire="saturating"),
                               nonlinear_rhs(p, y, [delta_f, 0, 0, 0]), rtol=4 * rel, atol=0)


def test_small_input_linear_and_nonlinear_agree(params, model):
    # 1 % measure: for each lateral state, max over 0 <= t <= 8 s of |nonlinear − linear|,
    # divided by the peak |linear| of that state over the same span
    nl = simulate(params, 30.0, 8.0, delta_f=course_sine_steer)
    lin = simulate_linear(model, params, 30.0, 8.0, delta_f=course_sine_steer)
    np.testing.assert_array_equal(nl.t, lin.t)
    error = np.abs(nl.x - lin.x).max(axis=0) / np.abs(lin.x).max(axis=0)
    assert np.all(error < 0.01), error
    assert np.all(np.abs(lin.x).max(axis=0) > 0)


def test_large_input_linear_and_nonlinear_differ(params, model):
    nl = simulate(params, 30.0, 8.0, delta_f=sine_steer(2.0))
    lin = simulate_linear(model, params, 30.0, 8.0, delta_f=sine_steer(2.0))
    error = np.abs(nl.x - lin.x).max(axis=0) / np.abs(lin.x).max(axis=0)
    assert np.all(error > 0.1), error


# ---------------------------------------------------------------------------------------------
# physical sanity


def test_nothing_moves_without_input(params):
    r = simulate(params, 25.0, 10.0)
    assert r.status == "end_time"
    np.testing.assert_array_equal(r.x, 0.0)
    np.testing.assert_array_equal(r.Y, 0.0)
    np.testing.assert_array_equal(r.psi_c, 0.0)
    np.testing.assert_allclose(r.vx, 25.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.X, 25.0 * r.t, rtol=1e-9, atol=1e-9)


def test_energy_drains_in_a_free_run(params):
    r = simulate(params, 20.0, 15.0, Gamma0=math.radians(5.0))
    compiled = mechanics._compiled()
    p = [getattr(params, k) for k in mechanics.PARAM_NAMES]
    energy = []
    for y in r.y:
        vx, vy, Ozc, dG, Gam, X, Y, psi = y
        M = np.asarray(compiled["M"](X, Y, psi, Gam, vx, vy, Ozc, dG, *p, 0, 0, 0, 0, 0, 0, 0),
                       dtype=float)
        w = y[:4]
        energy.append(0.5 * w @ M @ w)
    energy = np.array(energy)
    # kinetic energy never rises (tires only dissipate) beyond integration noise, and falls
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert energy[-1] < energy[0] * (1 - 1e-5)
    assert r.vx[-1] < 20.0


def test_straight_braking_matches_closed_form(params):
    Fx = -20000.0
    r = simulate(params, 30.0, 20.0, Fx=Fx)
    assert r.status == "low_speed"
    # no lateral motion: (mc + mt) dvx/dt = Fx, so vx reaches 1e-3 m/s at this time
    t_stop = (30.0 - 1e-3) * (params.mc + params.mt) / -Fx
    assert r.t_stop == pytest.approx(t_stop, abs=1e-6)
    assert r.vx[-1] == pytest.approx(1e-3, abs=1e-6)
    assert "1e-3" in r.message and "vx" in r.message
    np.testing.assert_allclose(r.Fx, Fx)


@pytest.mark.parametrize("name", ("table1", "com_0.5"))
@pytest.mark.parametrize("factor", (0.9, 1.1))
def test_growth_above_critical_speed_decay_below(params, model, name, factor):
    p = _param_sets(params)[name]
    vc = labkit.critical_speed(model, p).vx
    r = simulate(p, factor * vc, 25.0, Gamma0=math.radians(0.5))
    envelope = [np.abs(r.Gamma[(r.t >= a) & (r.t < a + 5)]).max() for a in (10.0, 20.0)]
    rate = math.log(envelope[1] / envelope[0]) / 10.0
    A, _ = model.state_space(p, factor * vc)
    sigma = np.linalg.eigvals(A).real.max()
    assert np.sign(rate) == np.sign(factor - 1)
    # window maxima sample a 0.4 Hz oscillation and the run slowly loses speed: 15 %
    assert rate == pytest.approx(sigma, rel=0.15)


def test_jackknife_stops_the_run(params):
    p = params.with_trailer_com(-1.5)        # CoM far behind the axle: violently unstable
    r = simulate(p, 35.0, 20.0, Gamma0=0.05)
    assert r.status == "jackknife"
    assert r.t_stop < 20.0
    assert abs(r.Gamma[-1]) == pytest.approx(math.pi / 2, abs=1e-6)
    assert np.all(np.abs(r.Gamma[:-1]) <= math.pi / 2)
    assert "jackknife" in r.message and f"{r.t_stop:.4f}" in r.message


def test_solver_failure_is_reported(params):
    r = simulate(params, 30.0, 5.0, DeltaM=lambda t, y: 1e300 * y[4], Gamma0=1e-3)
    assert r.status == "solver_failure"
    assert "integrator" in r.message and len(r.message) > 40


def test_stiff_closed_loop_finishes(params, model):
    control = pytest.importorskip("control")
    A, B = model.state_space(params, 30.0)
    Bm = B[:, [2]]
    L, _, _ = control.lqr(A, Bm, 1e17 * np.eye(4), np.eye(1), method="scipy")
    poles = np.linalg.eigvals(A - Bm @ L)
    assert poles.real.min() < -5e4             # really stiff: a pole near -1e5 (or beyond)
    r = simulate(params, 30.0, 20.0, delta_f=course_sine_steer, feedback=L, feedback_inputs="DeltaM")
    lin = simulate_linear(model, params, 30.0, 20.0, delta_f=course_sine_steer, feedback=L,
                          feedback_inputs="DeltaM")
    assert r.status == "end_time" and r.t_stop == 20.0
    # the controller works: the hitch angle stays far below the open-loop one
    open_loop = simulate(params, 30.0, 20.0, delta_f=course_sine_steer)
    assert np.abs(r.Gamma).max() < 0.2 * np.abs(open_loop.Gamma).max()
    # How far the two runs may differ, per state relative to its peak: (a) the nonlinear car
    # loses speed (tire drag), and the linear model's coefficients go as 1/vx, so ~ Δvx/v0;
    # (b) sin, cos and arctan differ from their linearisation by (angle)²/6 relative (Γ and the
    # slip angles, ~ vy/vx, stay below 5e-3 rad);
    # (c) each integrator's error at rtol 1e-8, ~2e-7 of the peaks (measured against rtol 1e-10).
    # (a) dominates (9e-6 measured); 1e-4 leaves a factor 5 over the premises checked here
    speed_loss = (30.0 - r.vx.min()) / 30.0
    peaks = np.abs(lin.x).max(axis=0)
    assert speed_loss < 2e-5
    assert np.abs(r.Gamma).max() < 5e-3 and np.abs(r.vyc / r.vx).max() < 5e-3
    error = np.abs(r.x - lin.x).max(axis=0) / peaks
    assert np.all(error < 1e-4), error


def test_linear_run_refuses_feedback_on_fx_and_the_nonlinear_only_keywords(params, model):
    for L, names in ((np.ones((1, 4)), "Fx"), (np.ones((2, 4)), ["delta_t", "Fx"])):
        with pytest.raises(ValueError, match="'Fx': the linear model has no longitudinal "
                                             "dynamics, so Fx cannot be fed back"):
            simulate_linear(model, params, 20.0, 1.0, feedback=L, feedback_inputs=names)
    for keyword, value, why in (("Fx", 100.0, "no longitudinal dynamics"),
                                ("tire", "saturating", "tires are linear"), ("mu", 0.5, "linear")):
        with pytest.raises(TypeError, match=f"simulate_linear.. got an unexpected keyword "
                                            f"argument '{keyword}': the linear model.*{why}"):
            simulate_linear(model, params, 20.0, 1.0, **{keyword: value})


def test_linear_run_reports_the_fx_it_applies(params, model):
    # the linear model has no Fx input: its run reports 0, whatever the limits say
    r = simulate_linear(model, params, 20.0, 1.0, limits={"Fx": (100.0, 200.0)})
    np.testing.assert_array_equal(r.Fx, 0.0)
    with pytest.raises(ValueError, match="low < high"):            # the limit is still checked
        simulate_linear(model, params, 20.0, 1.0, limits={"Fx": -1.0})


def test_feedback_and_limits_are_applied(params, model):
    A, B = model.state_space(params, 30.0)
    L = np.array([[0.1, 0.5, -0.3, 2.0]])
    r = simulate(params, 30.0, 6.0, delta_f=course_sine_steer, feedback=L,
                 feedback_inputs="delta_t", limits={"delta_t": 2e-3, "DeltaM": (-1.0, 5.0)})
    expected = np.clip(-(r.x @ L[0]), -2e-3, 2e-3)
    np.testing.assert_allclose(r.delta_t, expected, rtol=1e-12, atol=1e-15)
    assert np.abs(r.delta_t).max() == pytest.approx(2e-3)     # the limit was reached
    np.testing.assert_allclose(r.delta_f, course_sine_steer(r.t))
    np.testing.assert_array_equal(r.DeltaM, 0.0)


def test_three_row_gain_drives_all_three_inputs(params):
    L = np.zeros((3, 4))
    L[2, 3] = -1e4
    r = simulate(params, 20.0, 1.0, feedback=L, Gamma0=0.01)
    np.testing.assert_allclose(r.DeltaM, 1e4 * r.Gamma)
    np.testing.assert_array_equal(r.delta_f, 0.0)


def test_state_dependent_input_receives_the_state(params):
    seen = []

    def delta_t(t, y):
        seen.append(len(y))
        return -0.5 * y[4]

    r = simulate(params, 20.0, 2.0, delta_t=delta_t, Gamma0=0.02)
    assert set(seen) == {8}
    np.testing.assert_allclose(r.delta_t, -0.5 * r.Gamma)


# ---------------------------------------------------------------------------------------------
# manoeuvres and the result object


def test_course_sine_steer_values():
    amp = math.radians(0.1)
    assert course_sine_steer(0.5) == 0.0
    assert course_sine_steer(1.0 + math.pi / 4) == pytest.approx(amp)
    assert course_sine_steer(1.0 + 3 * math.pi / 4) == pytest.approx(-amp)
    assert course_sine_steer(1.0 + math.pi + 0.01) == 0.0
    t = np.linspace(0, 6, 601)
    np.testing.assert_allclose(course_sine_steer(t), [course_sine_steer(float(v)) for v in t])


def test_step_steer_and_ramp():
    s = step_steer(1.0, t0=2.0)
    assert s(1.99) == 0.0 and s(2.0) == pytest.approx(math.radians(1.0))
    ramp = step_steer(1.0, t0=2.0, ramp=0.5)
    assert ramp(2.25) == pytest.approx(math.radians(0.5))
    np.testing.assert_allclose(ramp(np.array([1.0, 2.25, 3.0])), [0.0, math.radians(0.5), math.radians(1)])


def test_lane_change_moves_the_car_sideways(params):
    r = simulate(params, 15.0, 8.0, delta_f=lane_change(15.0, offset=3.5, duration=3.0))
    assert r.Y[-1] == pytest.approx(3.5, rel=0.2)     # kinematic sizing: approximate by design
    assert abs(r.psi_c[-1]) < math.radians(1.0)       # heading back to straight


def test_result_views_and_trailer_geometry(params):
    r = simulate(params, 20.0, 3.0, delta_f=step_steer(1.0), Gamma0=0.1)
    assert isinstance(r, SimulationResult)
    # the linear model's state names (those of labkit.symbols) inside the nonlinear state
    assert labkit.simulation.STATE_NAMES == ("vx", *_names.STATE_NAMES, "X", "Y", "psi_c")
    for k, name in enumerate(labkit.simulation.STATE_NAMES):
        np.testing.assert_array_equal(getattr(r, name), r.y[:, k])
    for k, name in enumerate(_names.STATE_NAMES):
        np.testing.assert_array_equal(getattr(r, name), r.x[:, k])
    np.testing.assert_array_equal(r.vy, r.vyc)       # the name used before, kept as an alias
    np.testing.assert_allclose(r.psi_t, r.psi_c + r.Gamma)
    # the hitch is l3c behind the car CoM and l1t ahead of the trailer CoM
    hx, hy = r.hitch
    np.testing.assert_allclose(np.hypot(hx - r.X, hy - r.Y), params.l3c)
    np.testing.assert_allclose(np.hypot(hx - r.X_t, hy - r.Y_t), params.l1t)
    assert r.y.shape == (len(r.t), 8) and r.inputs.shape == (len(r.t), 4)
    np.testing.assert_allclose(np.diff(r.t), 0.01, atol=1e-12)


def test_breakpoint_between_output_times_is_not_an_output(params):
    r = simulate(params, 20.0, 5.0, delta_f=course_sine_steer, dt=0.1)
    np.testing.assert_allclose(r.t, np.arange(51) * 0.1, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("kwargs, match", [
    (dict(v0=0.0), "v0 must be positive"),
    (dict(v0=-3.0), "v0 must be positive"),
    (dict(t_end=0.0), "t_end must be positive"),
    (dict(t_end=float("nan")), "t_end must be finite"),
    (dict(feedback=np.zeros((1, 3)), feedback_inputs="delta_t"), r"shape \(n_inputs, 4\)"),
    (dict(feedback=np.zeros((2, 4))), "say which inputs"),
    (dict(feedback=np.zeros((2, 4)), feedback_inputs="delta_t"), "names 1 input"),
    (dict(feedback=np.zeros((1, 4)), feedback_inputs="steer"), "unknown input 'steer'"),
    (dict(limits={"delta_t": -1.0}), "low < high"),
    (dict(limits={"dM": 1.0}), "unknown input 'dM'"),
    (dict(delta_f="0.1 deg"), "delta_f must be a number"),
    (dict(delta_f=lambda a, b, c: 0.0), "takes 3 required arguments"),
    (dict(tire="pacejka"), "tire must be"),
    (dict(mu=0.0), "mu must be positive"),
    (dict(dt=0.0), "dt must be positive"),
    (dict(x0=[0, 0, 0]), "x0 must be a vector of length 4"),
])
def test_bad_arguments(params, kwargs, match):
    args = dict(v0=20.0, t_end=2.0) | kwargs
    with pytest.raises(ValueError, match=match):
        simulate(params, **args)


def _run(kind, params, model, **kwargs):
    args = dict(v0=20.0, t_end=1.0) | kwargs
    if kind == "linear":
        return simulate_linear(model, params, **args)
    return simulate(params, **args)


@pytest.mark.parametrize("kind", ("nonlinear", "linear"))
@pytest.mark.parametrize("kwargs, match", [
    (dict(Gamma0=2.0), r"Gamma0 = 2 rad \(114\.6 deg\) is beyond the jackknife limit .*1\.5708 rad"),
    (dict(Gamma0=-1.6), r"Gamma0 = -1\.6 rad .* beyond the jackknife limit .*90 deg"),
    (dict(x0=[0, 0, 0, 1.7]), r"x0\[3\] \(the initial hitch angle\) = 1\.7 rad .*jackknife limit"),
    (dict(v0=1e-4), r"v0 = 0\.0001 m/s is below the low-speed limit 0\.001 m/s"),
], ids=("Gamma0=2", "Gamma0=-1.6", "x0", "v0=1e-4"))
def test_start_beyond_a_stop_limit_is_refused(params, model, kind, kwargs, match):
    with pytest.raises(ValueError, match=match):
        _run(kind, params, model, **kwargs)


@pytest.mark.parametrize("kind", ("nonlinear", "linear"))
def test_start_at_the_stop_limits_is_accepted(params, model, kind):
    r = _run(kind, params, model, v0=1e-3)                 # at the limit, nothing moves
    assert r.status == "end_time"
    np.testing.assert_allclose(r.vx, 1e-3, rtol=1e-12)
    _run(kind, params, model, Gamma0=-math.pi / 2, t_end=0.01)


@pytest.mark.parametrize("kind", ("nonlinear", "linear"))
@pytest.mark.parametrize("L", [
    np.array([[0.1 + 1e-3j, 0, 0, 0]]),
    [[0, 0, 0, complex(1, -2)]],
    np.array([[1, 0, 0, complex(0, np.inf)]]),
], ids=("array", "list", "inf imaginary"))
def test_complex_feedback_gain_is_refused(params, model, kind, L):
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # no ComplexWarning on the way
        with pytest.raises(ValueError, match="feedback gain L must be real"):
            _run(kind, params, model, feedback=L, feedback_inputs="delta_t")


def test_complex_gain_with_zero_imaginary_part_is_its_real_part(params):
    L = np.array([[0.1, 0.5, -0.3, 2.0]])
    real = simulate(params, 20.0, 2.0, feedback=L, feedback_inputs="delta_t", Gamma0=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cplx = simulate(params, 20.0, 2.0, feedback=L + 0j, feedback_inputs="delta_t", Gamma0=0.01)
    np.testing.assert_array_equal(cplx.y, real.y)


@pytest.mark.parametrize("kind", ("nonlinear", "linear"))
@pytest.mark.parametrize("entry, shown", [
    (float("nan"), "nan in row 0, column 2"),
    (float("-inf"), "-inf in row 0, column 2"),
    (10**400, "a number too large for a float"),
], ids=("nan", "-inf", "1e400"))
def test_non_finite_feedback_gain_is_refused(params, model, kind, entry, shown):
    L = [[0.0, 1.0, entry, 0.0]]
    with pytest.raises(ValueError, match=f"feedback gain L must be finite, got {shown}"):
        _run(kind, params, model, feedback=L, feedback_inputs="DeltaM")


@pytest.mark.parametrize("kwargs, match", [
    (dict(x0=np.array([0, 0, 0, 0.01 + 0.1j])), "x0 must be real"),
    (dict(limits={"delta_t": np.complex128(0.1 + 0.1j)}), r"limits\['delta_t'\] must be real"),
    (dict(limits={"delta_t": np.array([-0.1, 0.1 + 1j])}), r"limits\['delta_t'\] must be real"),
    (dict(delta_f=np.complex128(0.01 + 0.01j)), "delta_f must be real"),
    (dict(v0=np.complex128(20 + 1j)), "v0 must be real"),
], ids=("x0", "limit", "limit pair", "delta_f", "v0"))
def test_other_complex_arguments_are_refused(params, kwargs, match):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=match):
            simulate(params, **(dict(v0=20.0, t_end=1.0) | kwargs))


def _unchecked(params, **changes):
    """A copy of ``params`` with ``changes`` set behind Params' own checks (as a bug might)."""
    p = copy.copy(params)
    for k, v in changes.items():
        object.__setattr__(p, k, v)
    return p


@pytest.mark.parametrize("change, match", [
    (dict(l2t=-6.0), r"L_t = l1t \+ l2t = 0 m must be positive"),      # l1t = 6: axle at the hitch
    (dict(l2t=-7.5), r"L_t = l1t \+ l2t = -1\.5 m must be positive"),
    (dict(l2c=-1.5), r"wheelbase l1c \+ l2c = 0 m must be positive"),
], ids=("L_t=0", "L_t<0", "wheelbase=0"))
def test_axle_loads_refuse_non_positive_lengths(params, change, match):
    assert params.l1t == 6.0 and params.l1c == 1.5
    p = _unchecked(params, **change)
    with pytest.raises(ValueError, match=match):
        _simcore.axle_loads(p)
    with pytest.raises(ValueError, match=match):
        nonlinear_rhs(p, [20.0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0], tire="saturating")


@pytest.mark.parametrize("value", (float("nan"), float("inf")))
def test_non_finite_input_names_input_and_time(params, value):
    with pytest.raises(ValueError, match=r"input delta_t returned (nan|inf) at t = ") as info:
        simulate(params, 20.0, 5.0, delta_t=lambda t: value if t > 2.5 else 0.0)
    t = float(re.search(r"t = ([0-9.e+-]+) s", str(info.value)).group(1))
    assert 2.5 < t < 2.6


def test_input_returning_non_number(params):
    with pytest.raises(ValueError, match=r"input DeltaM returned \[1, 2\]"):
        simulate(params, 20.0, 1.0, DeltaM=lambda t: [1, 2])


def test_params_type_and_keyword_names_are_checked(params):
    with pytest.raises(TypeError, match="labkit.Params"):
        simulate({"mc": 1}, 20.0, 1.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'gamma0'; did you mean 'Gamma0'"):
        simulate(params, 20.0, 1.0, gamma0=0.1)
    # every keyword the two simulators had when each spelt out its own, with its default; the
    # signature help() shows is the shared one
    before = dict(delta_f=0.0, delta_t=0.0, DeltaM=0.0, Fx=0.0, feedback=None, feedback_inputs=None,
                  limits=None, x0=None, Gamma0=0.0, tire="linear", mu=1.0, dt=0.01, rtol=1e-8,
                  atol=None, max_step=0.05)
    linear = {k: v for k, v in before.items() if k not in ("Fx", "tire", "mu")}
    for func, first, keywords in ((simulate, ["params", "v0", "t_end"], before),
                                  (simulate_linear, ["model", "params", "v0", "t_end"], linear)):
        sig = inspect.signature(func).parameters
        assert list(sig) == first + list(keywords)
        assert {k: q.default for k, q in sig.items() if q.kind is q.KEYWORD_ONLY} == keywords


def test_nonlinear_rhs_checks_shapes(params):
    with pytest.raises(ValueError, match="y must be a vector of length 8"):
        nonlinear_rhs(params, np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match="u must be a vector of length 3 or 4"):
        nonlinear_rhs(params, np.ones(8), np.zeros(2))


# ---------------------------------------------------------------------------------------------
# bounded runs, inputs that cannot corrupt the run, arguments named


def test_an_input_writing_into_the_state_changes_nothing(params):
    def meddling(t, y):
        y[:] = 0.0  # writes into the array it was given
        return 0.0

    clean = simulate(params, 30.0, 4.0, Gamma0=0.1)
    run = simulate(params, 30.0, 4.0, Gamma0=0.1, DeltaM=meddling)
    np.testing.assert_array_equal(run.y, clean.y)  # same equations, same steps: bit for bit
    assert np.abs(run.Gamma).max() == pytest.approx(0.1)


def test_a_run_too_long_to_store_is_refused_at_once(params):
    import time

    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"t_end = 1e\+07 s.*output points.*raise dt"):
        simulate(params, 30.0, 1e7)
    with pytest.raises(ValueError, match="output points"):
        simulate_linear((np.zeros((4, 4)), np.zeros((4, 3))), params, 30.0, 1e5, dt=1e-3)
    assert time.perf_counter() - start < 1.0  # refused before any array is allocated


@pytest.mark.parametrize("bad", [True, False])
def test_true_is_not_a_speed_or_a_number(params, bad):
    with pytest.raises(ValueError, match="v0.*True/False"):
        simulate(params, bad, 1.0)
    with pytest.raises(ValueError, match="t_end.*True/False"):
        simulate(params, 30.0, bad)


# -- issue 26: runs outside the tire model's range stop and say so -----------------------------------


def _slip_angles_from_geometry(run: SimulationResult, k: int) -> np.ndarray:
    """The three axles' slip angles at output ``k`` [rad], from ground-frame rigid-body velocities
    (written here independently of labkit's car-frame formulas)."""
    p = run.params
    vx, vy, r, dg, G_, _, _, psi = run.y[k]
    psi_t = psi + G_
    e_c, n_c = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
    e_t, n_t = np.array([np.cos(psi_t), np.sin(psi_t)]), np.array([-np.sin(psi_t), np.cos(psi_t)])
    v_c = vx * e_c + vy * n_c

    def spin(w, arm):  # ω ẑ × arm
        return w * np.array([-arm[1], arm[0]])

    v_front = v_c + spin(r, p.l1c * e_c)
    v_rear = v_c + spin(r, -p.l2c * e_c)
    v_axle_t = v_c + spin(r, -p.l3c * e_c) + spin(r + dg, -(p.l1t + p.l2t) * e_t)

    def slip(v, e, n, steer):
        return steer - math.atan2(v @ n, abs(v @ e))

    return np.array([slip(v_front, e_c, n_c, run.delta_f[k]), slip(v_rear, e_c, n_c, 0.0),
                     slip(v_axle_t, e_t, n_t, run.delta_t[k])])


@pytest.fixture(scope="module")
def strong_trailer_gain(params, model):
    v = labkit.critical_speed(model, params).vx + 3.0
    return v, labkit.lqr.design(model, params, v, "delta_t", [1, 100, 100, 1e4])


def test_unlimited_trailer_steering_stops_outside_the_tire_range(params, strong_trailer_gain):
    """A 15° release under a strong trailer-steering gain with no limit commands a steering angle
    beyond any tire's range at once: the run stops there with status and message saying so."""
    v, design = strong_trailer_gain
    r = simulate(params, v, 8.0, feedback=design, Gamma0=math.radians(15.0))
    assert r.status == "tire_range"
    assert r.t_stop < 0.1
    slips = _slip_angles_from_geometry(r, len(r.t) - 1)
    assert np.abs(slips).max() > labkit.simulation.MAX_SLIP_ANGLE
    assert np.argmax(np.abs(slips)) == 2  # the trailer's axle
    assert r.message.startswith("outside the tire model's range: the trailer axle's slip angle")
    assert "90 deg" in r.message and "tire='saturating'" in r.message
    assert f"{r.t_stop:.4f}" in r.message
    # the legend of a plot says it in the same words
    from labkit.plots.simulation import _labels
    assert _labels([r], ["δt"]) == [f"δt (outside the tire model's range at {r.t_stop:.2f} s)"]


def test_runs_inside_the_tire_range_are_not_stopped(params, strong_trailer_gain):
    """The same release with the steering limited to 5°, and with the saturating tire (whose force
    is bounded) unlimited: no stop; every slip angle of the limited run stays below the bound."""
    v, design = strong_trailer_gain
    held = simulate(params, v, 3.0, feedback=design, Gamma0=math.radians(15.0),
                    limits={"delta_t": math.radians(5.0)})
    assert held.status == "end_time"
    worst = max(np.abs(_slip_angles_from_geometry(held, k)).max() for k in range(0, len(held.t), 5))
    assert 0.2 < worst < labkit.simulation.MAX_SLIP_ANGLE  # it does slip (>11°), within the range
    sat = simulate(params, v, 1.0, feedback=design, Gamma0=math.radians(15.0), tire="saturating")
    assert sat.status != "tire_range"


def test_a_jackknife_is_still_a_jackknife(params):
    """The jackknife stop comes before the tire-range stop (the trailer slips about 50° then)."""
    r = simulate(params.with_trailer_com(-1.5), 35.0, 20.0, Gamma0=0.05)
    assert r.status == "jackknife"
    assert np.abs(_slip_angles_from_geometry(r, len(r.t) - 1)).max() < labkit.simulation.MAX_SLIP_ANGLE


def test_slip_angles_of_the_stop_agree_with_the_geometry(params):
    """labkit's slip-angle function (the one the stop and the tire forces use) agrees with the
    ground-frame computation at every 20th point of a swinging run."""
    r = simulate(params, 33.0, 6.0, delta_f=course_sine_steer, delta_t=0.02)
    slips = _simcore.slip_angle_function(params)
    for k in range(0, len(r.t), 20):
        ours = slips(*r.y[k, :5], r.delta_f[k], r.delta_t[k])
        np.testing.assert_allclose(ours, _slip_angles_from_geometry(r, k), atol=1e-12)
