"""Tests of labkit.stability: damping sweeps, mode tracking, critical speed, parameter maps."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq, linear_sum_assignment

from labkit import symbols as S
from labkit.linear_model import LinearModel
from labkit.stability import critical_speed, damping_map, damping_ratio, stability_sweep, track_modes


def max_real(model, params, v):
    return np.linalg.eigvals(model.state_space(params, v)[0]).real.max()


def test_damping_ratio_definition():
    lam = np.array([-2.0, 3.0, -1 + 1j, 1 - 1j, 0.0, 4j])
    expected = [1.0, -1.0, 1 / np.sqrt(2), -1 / np.sqrt(2), 0.0, 0.0]
    np.testing.assert_allclose(damping_ratio(lam), expected, atol=1e-15)


def test_sweep_holds_the_eigenvalues_of_a(model, params):
    speeds = np.linspace(1, 50, 100)
    sweep = stability_sweep(model, params, speeds)
    assert sweep.eigenvalues.shape == (100, 4) and sweep.damping.shape == (100, 4)
    for k in (0, 37, 99):
        direct = np.linalg.eigvals(model.state_space(params, speeds[k])[0])
        np.testing.assert_allclose(np.sort_complex(sweep.eigenvalues[k]), np.sort_complex(direct),
                                   rtol=1e-10)
    np.testing.assert_allclose(sweep.damping, damping_ratio(sweep.eigenvalues))
    np.testing.assert_array_equal(sweep.min_damping, sweep.damping.min(axis=1))


def _pairing_cost(a, b):
    return (np.abs(a - b) ** 2).sum()  # track_modes' criterion: sum of squared distances


def test_tracked_modes_pair_each_speed_with_the_nearest_next(model, params):
    speeds = np.linspace(1, 50, 400)
    tracked = stability_sweep(model, params, speeds).eigenvalues
    naive = np.linalg.eigvals(model.state_space(params, speeds)[0])
    naive_worse = 0
    for k in range(len(speeds) - 1):
        # the optimal assignment between consecutive sets, by scipy's Hungarian solver
        cost = np.abs(tracked[k][:, None] - tracked[k + 1][None, :]) ** 2
        rows, cols = linear_sum_assignment(cost)
        best = cost[rows, cols].sum()
        assert _pairing_cost(tracked[k], tracked[k + 1]) <= best * (1 + 1e-12) + 1e-12
        naive_worse += _pairing_cost(naive[k], naive[k + 1]) > best * (1 + 1e-9) + 1e-12
    # LAPACK's own order is not tracking: it swaps branches somewhere on this sweep
    assert naive_worse > 0


def test_track_modes_follows_crossing_branches():
    t = np.linspace(0, 1, 50)
    # real parts cross at t = 0.5 while the imaginary parts keep the branches apart
    branches = np.stack([-1 + 2 * t + 1j, -1 + 2 * t - 1j, 1 - 2 * t + 1.5j, 1 - 2 * t - 1.5j], axis=1)
    rng = np.random.default_rng(0)
    shuffled = np.array([row[rng.permutation(4)] for row in branches])
    shuffled[0] = branches[0]
    np.testing.assert_allclose(track_modes(shuffled), branches)
    assert not np.allclose(np.sort_complex(shuffled), branches)


def test_critical_speed_of_the_course_trailer(model, params):
    crit = critical_speed(model, params)
    assert crit is not None and crit.kind == "oscillatory"
    # independent: bisect the largest real part of the eigenvalues of A
    v_ref = brentq(lambda v: max_real(model, params, v), crit.vx - 2, crit.vx + 2, xtol=1e-10)
    assert abs(crit.vx - v_ref) < 1e-6
    assert max_real(model, params, crit.vx - 0.01) < 0 < max_real(model, params, crit.vx + 0.01)
    # the frequency is that of the pair on the imaginary axis
    lam = np.linalg.eigvals(model.state_space(params, crit.vx)[0])
    pair = lam[np.argmax(lam.real)]
    assert crit.frequency_hz == pytest.approx(abs(pair.imag) / (2 * np.pi), rel=1e-6)
    assert crit.kmh == pytest.approx(3.6 * crit.vx)


@pytest.mark.parametrize("l2t", [0.5, 1.0])
def test_moving_the_com_forward_changes_the_kind(model, params, l2t):
    p = params.with_trailer_com(l2t)
    crit = critical_speed(model, p)
    assert crit is not None and crit.kind == "divergent" and crit.frequency_hz is None
    v_ref = brentq(lambda v: max_real(model, p, v), crit.vx - 2, crit.vx + 2, xtol=1e-10)
    assert abs(crit.vx - v_ref) < 1e-6
    lam = np.linalg.eigvals(model.state_space(p, crit.vx + 1e-3)[0])
    assert abs(lam[np.argmax(lam.real)].imag) < 1e-9


def test_stable_up_to_v_max(model, params):
    crit = critical_speed(model, params)
    assert critical_speed(model, params, v_max=crit.vx - 0.1) is None
    # a sweep's own critical speed is the one up to its top speed, like a closed loop's
    assert stability_sweep(model, params, [1.0, crit.vx - 0.1]).critical is None
    own = stability_sweep(model, params, [crit.vx + 1.0, 1.0]).critical
    # another v_max scales the polynomial differently: the root moves by a few roundoffs
    assert own is not None and own.vx == pytest.approx(crit.vx, rel=1e-12) and own.kind == crit.kind
    with pytest.raises(ValueError, match="v_max"):
        critical_speed(model, params, v_max=-1)


def _oscillators(window: tuple[float, float], late: float) -> LinearModel:
    """Two decoupled oscillators: one unstable only inside a narrow speed window, one above `late`.

    x1' = x2, x2' = -x1 - c1 x2 with c1 = (vx - a)(vx - b): negative damping for a < vx < b;
    x4' = x3, x3' = -x4 - (late - vx) x3: unstable for vx > late.
    """
    a, b = (sp.nsimplify(w) for w in window)
    c1 = (S.vx - a) * (S.vx - b)
    f = [
        -S.vyc_dot + S.Ozc,
        -S.Ozc_dot - S.vyc - c1 * S.Ozc,
        -S.dGamma_dot - S.Gamma - (sp.nsimplify(late) - S.vx) * S.dGamma,
        -S.Gamma_dot + S.dGamma,
    ]
    return LinearModel.from_equations(f)


def test_a_narrow_unstable_window_is_not_missed(params):
    # 2e-5 m/s wide: far narrower than any practical grid over (0, 100] m/s
    m = _oscillators((10.0, 10.00002), 30.0)
    crit = critical_speed(m, params)
    assert crit is not None and crit.kind == "oscillatory"
    assert abs(crit.vx - 10.0) < 1e-6
    assert crit.frequency_hz == pytest.approx(1 / (2 * np.pi), rel=1e-6)
    # and with the window moved above the late instability, the late one comes first
    m2 = _oscillators((40.0, 40.00002), 30.0)
    assert abs(critical_speed(m2, params).vx - 30.0) < 1e-6


def test_divergent_and_unstable_from_the_start(params):
    f = [-S.vyc_dot - S.vyc, -S.Ozc_dot - S.Ozc, -S.dGamma_dot - S.dGamma,
         -S.Gamma_dot + (S.vx - 7) * S.Gamma]
    crit = critical_speed(LinearModel.from_equations(f), params)
    assert crit.kind == "divergent" and abs(crit.vx - 7.0) < 1e-6
    g = [*f[:3], -S.Gamma_dot + (S.vx + 1) * S.Gamma]
    crit = critical_speed(LinearModel.from_equations(g), params)
    assert crit.vx == 0.0 and crit.kind == "divergent"


def test_damping_map_matches_single_sweeps(model, params):
    speeds = np.linspace(2, 60, 30)
    values = np.array([-0.5, 0.0, 0.5, 1.5])
    dmap = damping_map(model, params, speeds, "l2t", values)
    assert dmap.min_damping.shape == (4, 30)
    for k, l2t in enumerate(values):
        sweep = stability_sweep(model, params.with_trailer_com(float(l2t)), speeds)
        np.testing.assert_allclose(dmap.min_damping[k], sweep.min_damping, rtol=1e-9, atol=1e-12)
    scale = damping_map(model, params, speeds, "trailer_scale", [2.0])
    np.testing.assert_allclose(scale.min_damping[0],
                               stability_sweep(model, params.scale_trailer(2.0), speeds).min_damping,
                               rtol=1e-9, atol=1e-12)
    plain = damping_map(model, params, speeds, "kt", [30000.0])
    np.testing.assert_allclose(plain.min_damping[0],
                               stability_sweep(model, params.replace(kt=30000.0), speeds).min_damping,
                               rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="cannot vary"):
        damping_map(model, params, speeds, "colour", [1.0])
    with pytest.raises(ValueError, match="L_t"):
        damping_map(model, params, speeds, "l2t", [7.0])


def test_critical_speed_agrees_with_the_damping_map(model, params):
    """Where the map's minimum damping changes sign is where critical_speed says."""
    speeds = np.linspace(1, 80, 2000)
    for l2t in (-0.3, 0.0, 0.4):
        p = params.with_trailer_com(l2t)
        crit = critical_speed(model, p, v_max=80)
        zeta = stability_sweep(model, p, speeds).min_damping
        first = speeds[np.argmax(zeta < 0)] if np.any(zeta < 0) else None
        if crit is None:
            assert first is None
        else:
            assert first is not None and abs(first - crit.vx) <= speeds[1] - speeds[0]


# ---------------------------------------------------------------------------------------------
# arguments named in errors


@pytest.mark.parametrize("call", [
    lambda p: stability_sweep(None, p, [10.0, 20.0]),
    lambda p: critical_speed(None, p),
    lambda p: damping_map(None, p, [10.0, 20.0], "l2t", [0.0, 0.5]),
])
def test_no_model_is_named(params, call):
    with pytest.raises(TypeError, match="model must be a labkit.LinearModel.*NoneType"):
        call(params)


@pytest.mark.parametrize("bad", ["fast", [50, 100], 1e308, True, None, 1 + 1j, -5.0, np.nan])
def test_v_max_that_is_not_one_speed_is_named(model, params, bad):
    with pytest.raises(ValueError, match="v_max"):
        critical_speed(model, params, v_max=bad)


def test_track_modes_needs_a_table_of_eigenvalues():
    with pytest.raises(ValueError, match=r"2-D array.*shape \(4,\)"):
        track_modes(np.array([1.0, 2.0, 3.0, 4.0]))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_damping_map_names_non_finite_values_not_a_singular_m(model, params, bad):
    with pytest.raises(ValueError, match="values must be finite") as info:
        damping_map(model, params, [10.0, 20.0], "l2t", [0.0, bad])
    assert "singular" not in str(info.value)
    with pytest.raises(ValueError, match="speeds must be a positive, finite speed"):
        damping_map(model, params, [10.0, bad], "l2t", [0.0, 0.5])
