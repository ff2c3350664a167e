"""labkit.studies: stability boundaries, steady-state statics, the closed-form divergence speed and
sensitivities, each checked against an independent route to the same number."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import labkit
from labkit import studies
from labkit import symbols as S
from labkit.linear_model import ModelError

from .conftest import parameter_sets


def _kind_and_speed(model, p, v_max):
    crit = labkit.critical_speed(model, p, v_max=v_max)
    return ("stable", np.nan) if crit is None else (crit.kind, crit.vx)


@pytest.mark.parametrize("name, values", [
    ("l2t", np.linspace(-1.0, 2.0, 61)),
    ("trailer_scale", np.geomspace(0.25, 4.0, 17)),
    ("kt", np.geomspace(1e4, 1.6e5, 9)),
])
def test_lower_branch_is_critical_speed_in_value_and_kind(model, params, name, values):
    bounds = studies.stability_boundaries(model, params, name, values, v_max=200.0)
    for value, v, kind in zip(values, bounds.critical, bounds.kind, strict=True):
        expected_kind, expected_v = _kind_and_speed(model, studies.vary(params, name, value), 200.0)
        assert kind == expected_kind, (name, value)
        # both refine the same polynomial roots to full precision; 1e-9 allows for the two
        # scalings of the speed polynomial
        np.testing.assert_allclose(v, expected_v, rtol=1e-9, err_msg=f"{name} = {value}")


def test_the_two_branches_at_the_exercise_points(model, params):
    bounds = studies.stability_boundaries(model, params, "l2t", [0.0, 0.5], v_max=200.0)
    # l2t = 0 (Table 1): the course's snaking at 31.89 m/s, and no divergence at any speed
    assert bounds.kind.tolist() == ["oscillatory", "divergent"]
    assert abs(bounds.oscillatory[0] - 31.89) < 0.005 and np.isnan(bounds.divergent[0])
    # l2t = 0.5: divergence first; the oscillatory branch, if any, lies above it
    assert not bounds.oscillatory[1] < bounds.divergent[1]


def test_handover_is_where_the_kind_of_critical_speed_changes(model, params):
    bounds = studies.stability_boundaries(model, params, "l2t", np.linspace(-1, 2, 31), v_max=200.0)
    (value, speed), = bounds.handover
    below = labkit.critical_speed(model, params.with_trailer_com(value - 1e-6), v_max=200.0)
    above = labkit.critical_speed(model, params.with_trailer_com(value + 1e-6), v_max=200.0)
    assert (below.kind, above.kind) == ("oscillatory", "divergent")
    # the critical speed is continuous there; 1e-6 m of l2t moves it by at most ~1e-2 m/s on
    # these steep branches
    assert abs(below.vx - speed) < 0.05 and abs(above.vx - speed) < 0.05
    assert speed > np.nanmax(bounds.critical)  # here it is the peak of the critical speed
    # with a lower speed ceiling the branches leave the plot before they meet: no hand-over
    assert studies.stability_boundaries(model, params, "l2t", np.linspace(-1, 2, 31)).handover == ()


@pytest.mark.parametrize("case", ["table1", "com_0.5", "heavy_trailer", "com_0.5_heavy",
                                  "com_behind_axle", "random"])
def test_steady_state_statics_closed_form_and_divergent_branch_agree(model, params, case):
    p = parameter_sets(params)[case]
    statics = studies.steady_state_cornering(p)
    closed = studies.divergence_boundary(model).speed(p)
    div = studies.stability_boundaries(model, p, "l2t", [p.l2t], v_max=1e4).divergent[0]
    if statics.oversteered:
        # three independent routes (statics of a steady turn, det D = 0 solved by sympy, the
        # eigenvalue onset of the numeric core) to one speed; 1e-9: round-off of each route
        assert closed == pytest.approx(statics.divergent_speed, rel=1e-9)
        assert div == pytest.approx(statics.divergent_speed, rel=1e-9)
    else:
        assert np.isinf(statics.divergent_speed) and np.isinf(closed) and np.isnan(div)


def test_statics_hitch_load_and_force_balance(params):
    p = params.with_trailer_com(0.5)
    st = studies.steady_state_cornering(p)
    assert st.hitch_mass == pytest.approx(p.mt * 0.5 / p.Lt)
    # per 1 m/s² the axles carry the whole combination's sideways force
    assert st.front_force + st.rear_force + st.trailer_force == pytest.approx(p.mc + p.mt)
    # the car's moments about its CoM balance with the hitch force at l3c behind it
    assert st.front_force * p.l1c - st.rear_force * p.l2c + st.hitch_mass * p.l3c == \
        pytest.approx(0.0, abs=1e-9)
    assert studies.steady_state_cornering(params).hitch_mass == 0.0
    assert not studies.steady_state_cornering(params).oversteered  # Table 1's car understeers
    assert studies.steady_state_cornering(p).oversteered


def test_divergence_boundary_is_det_D_and_refuses_other_forms(model, params):
    boundary = studies.divergence_boundary(model)
    p = params.with_trailer_com(0.5)
    vx = boundary.speed(p)
    _, D, _ = model.matrices(p, vx)
    # det D at the boundary, relative to its size a little away from it
    assert abs(np.linalg.det(D)) < 1e-9 * abs(np.linalg.det(model.matrices(p, 0.5 * vx)[1]))
    assert sp.simplify(boundary.det.subs(S.vx**2, boundary.vx_squared)) == 0
    car_alone_free = model.D.subs(S.kt, 0)  # no trailer tire: det D has no vx^0 term left

    class Fake:
        D = car_alone_free

    with pytest.raises(ModelError, match="not of the form"):
        studies.divergence_boundary(Fake())


def test_sensitivities_against_finite_differences_and_the_closed_form(model, params):
    p = params.with_trailer_com(0.5)
    coarse = studies.critical_speed_sensitivities(model, p).as_dict()  # h = 1e-4
    fine = studies.critical_speed_sensitivities(model, p, rel_step=1e-5).as_dict()
    for name in coarse:
        # truncation O(h^2) times the third log-derivative (large on the steep divergent branch:
        # ~2e-6 at h = 1e-4), round-off ~1e-12 / h: 1e-5 relative between the two steps
        assert coarse[name] == pytest.approx(fine[name], rel=1e-5, abs=1e-9), name
    # the divergent speed in closed form: d ln v / d ln p by sympy, at l2t = 0.5
    boundary = studies.divergence_boundary(model)
    v = sp.sqrt(boundary.vx_squared)
    values = {getattr(S, k): val for k, val in p.to_dict().items()}
    for name in ("mc", "mt", "kf", "kr", "l3c", "l2c"):
        sym = getattr(S, name)
        exact = float((sp.diff(v, sym) * sym / v).subs(values))
        assert coarse[name] == pytest.approx(exact, rel=1e-5), name  # as above
    assert coarse["kt"] == pytest.approx(0.0, abs=1e-9)  # kt is not in the divergent boundary
    assert coarse["Ic"] == pytest.approx(0.0, abs=1e-9) and coarse["It"] == pytest.approx(0.0, abs=1e-9)


def test_sensitivity_of_l2t_is_per_percent_of_Lt(model, params):
    s = studies.critical_speed_sensitivities(model, params, names=["l2t"], rel_step=1e-4)
    d = 1e-4 * params.Lt  # the step, in metres of l2t (l1t follows: L_t kept)
    up, down = (labkit.critical_speed(model, params.with_trailer_com(x)).vx for x in (d, -d))
    base = labkit.critical_speed(model, params).vx
    assert s.as_dict()["l2t"] == pytest.approx((up - down) / base / (2 * d / params.Lt), rel=1e-12)
    assert s.as_dict()["l2t"] > 0  # moving the load forward raises the snaking speed
    lengthen = studies.critical_speed_sensitivities(model, params, names=["l1t"])
    assert lengthen.as_dict()["l1t"] != pytest.approx(s.as_dict()["l2t"], rel=0.1)  # not L_t kept


def test_bad_arguments_are_named(model, params):
    with pytest.raises(ValueError, match="cannot vary 'mass'"):
        studies.stability_boundaries(model, params, "mass", [1.0])
    with pytest.raises(ValueError, match="v_max"):
        studies.stability_boundaries(model, params, "l2t", [0.0], v_max=-1)
    with pytest.raises(ValueError, match="no critical speed"):
        studies.critical_speed_sensitivities(model, params.with_trailer_com(0.5).scale_trailer(0.25))
    with pytest.raises(ValueError, match="kind of instability changes"):
        (x, _), = studies.stability_boundaries(model, params, "l2t", np.linspace(-1, 2, 31),
                                               v_max=200).handover
        studies.critical_speed_sensitivities(model, params.with_trailer_com(x), v_max=200,
                                             rel_step=1e-2)


def test_the_simulated_divergence_is_the_linear_one_at_small_inputs(model, params):
    """Notebook 04 simulates the loaded trailer above its divergent critical speed: for the
    course's tiny input the nonlinear run follows the linear model there too (1 % measure as in
    test_simulation), and the linear hitch angle ends in a one-sided drift growing at the rate
    of the positive real eigenvalue."""
    p = params.with_trailer_com(0.5)
    v0 = labkit.critical_speed(model, p).vx + 3.0
    nl = labkit.simulate(p, v0, 8.0, delta_f=labkit.course_sine_steer)
    lin = labkit.simulate_linear(model, p, v0, 8.0, delta_f=labkit.course_sine_steer)
    error = np.abs(nl.x - lin.x).max(axis=0) / np.abs(lin.x).max(axis=0)
    assert np.all(error < 0.01), error
    lin = labkit.simulate_linear(model, p, v0, 15.0, delta_f=labkit.course_sine_steer)
    late = lin.t > 6.0  # the input ended at 4.1 s; the decaying swing is gone by now
    assert np.all(np.diff(np.sign(lin.Gamma[late])) == 0)  # one-sided
    a, b = np.searchsorted(lin.t, [13.0, 15.0]) - [0, 1]
    rate = np.log(lin.Gamma[b] / lin.Gamma[a]) / (lin.t[b] - lin.t[a])
    lam = np.linalg.eigvals(model.state_space(p, v0)[0]).real.max()
    # the other modes decay at least as e^(-1 t): after 13 s their share is below 1e-4
    assert rate == pytest.approx(lam, rel=1e-3)
