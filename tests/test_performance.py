"""Tests of labkit.performance: per-state peak and settling of runs, robustness of fixed gains."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit import lqr, performance
from labkit.stability import critical_speed


@pytest.fixture(scope="module")
def runs(model, params):
    d = lqr.design(model, params, 35.0, "delta_t", [1, 10, 10, 100])
    kw = dict(delta_f=labkit.course_sine_steer)
    return [labkit.simulate(params, 35.0, 20.0, **kw), labkit.simulate(params, 35.0, 20.0, feedback=d, **kw),
            labkit.simulate(params.with_trailer_com(-1.5), 35.0, 20.0, Gamma0=0.05)]  # jackknifes


def test_peak_and_settling_follow_their_definitions(runs):
    table = performance.response_table(runs, ["open", "steered", "jackknife"], t_from=1 + np.pi, band=0.05)
    np.testing.assert_array_equal(table.peak, np.array([np.abs(r.x).max(axis=0) for r in runs]))
    run, k = runs[1], 1
    for i in range(4):
        ts = table.settling[k, i]
        assert np.isfinite(ts)
        after = run.t >= 1 + np.pi + ts
        assert np.all(np.abs(run.x[after, i]) <= 0.05 * table.peak[k, i])   # inside the band from then on
        before = run.t[run.t < 1 + np.pi + ts - 0.011]                       # one step earlier: outside
        assert np.abs(run.x[len(before) - 1, i]) > 0.05 * table.peak[k, i] or ts == 0
    assert np.all(np.isinf(table.settling[0, [0, 2, 3]]))   # growing: never settles
    assert runs[2].status == "jackknife" and np.all(np.isinf(table.settling[2]))
    text = repr(table)
    assert "never" in text and "peak Γ [deg]" in text
    assert f"{np.degrees(table.peak[1, 3]):.3g}" in text
    assert table._repr_markdown_().startswith("| run |")


def test_response_table_refuses_bad_arguments(runs):
    with pytest.raises(ValueError, match="2 label"):
        performance.response_table(runs, ["a", "b"])
    with pytest.raises(ValueError, match="band"):
        performance.response_table(runs, ["a", "b", "c"], band=1.5)


def test_robustness_map_is_the_fixed_gain_physics(model, params):
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    speeds = np.linspace(1, 50, 40)
    rmap = performance.robustness_map(model, params, {"none": None, "tv": d}, "trailer_scale",
                                      [0.5, 1.0, 2.0], speeds)
    assert rmap.labels == ("none", "tv") and rmap.nominal == 1.0
    for j, f in enumerate((0.5, 1.0, 2.0)):
        p = params.scale_trailer(f)
        sweep = lqr.closed_loop_sweep(model, p, speeds, d)
        assert rmap.min_damping[1, j] == sweep.min_damping.min()
        crit = critical_speed(model, p, 50.0)
        assert rmap.v_stable[0, j] == (np.inf if crit is None else crit.vx)
    assert rmap.v_stable[0, 2] < rmap.v_stable[0, 1] < 50   # a heavier trailer snakes earlier
    moved = performance.robustness_map(model, params, {"tv": d}, "l2t", [0.0, 0.5], speeds)
    assert moved.nominal == params.l2t and moved.v_stable.shape == (1, 2)
    with pytest.raises(ValueError, match="trailer_scale"):
        performance.robustness_map(model, params, {"tv": d}, "mt", [1.0], speeds)


def test_trailer_steering_inherits_the_divergence_speed(model, params):
    """A force at the trailer axle has no moment about it: δt cannot move the divergent crossing."""
    d = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100])
    for l2t in (0.4, 0.5):
        p = params.with_trailer_com(l2t)
        open_loop = critical_speed(model, p, 100.0)
        closed = lqr.fixed_gain_critical_speed(model, p, d, 100.0)
        assert open_loop.kind == closed.kind == "divergent"
        assert closed.vx == pytest.approx(open_loop.vx, rel=1e-9)


def test_effort_report_says_how_hard_each_actuator_worked_and_when_a_run_stopped(model, params):
    """The unlimited 15° release with Q_t = [1, 100, 100, 1e4] stops at 0.18 s; the
    report says so with the steering it needed, and for the others their peak, time at the
    limit and hitch angle left, each computed here directly from the runs."""
    v = critical_speed(model, params).vx + 3.0
    limits = {"delta_t": np.radians(5.0), "DeltaM": 3000.0}
    designs = [lqr.design(model, params, v, "delta_t", [1, 100, 100, 1e4]),
               lqr.design(model, params, v, "DeltaM", [1e6, 1e7, 1e7, 1e8])]
    lims = [None, limits, None, limits]
    runs = [labkit.simulate(params, v, 8.0, feedback=d, limits=lim, Gamma0=np.radians(15.0))
            for d, lim in zip([designs[0], designs[0], designs[1], designs[1]], lims, strict=True)]
    labels = ["t free", "t held", "M free", "M held"]
    report = performance.effort_report(runs, labels, lims, t_after=4.0)
    assert report.stopped == ("t free",) and runs[0].status == "tire_range"
    assert report.actuators == ("delta_t", "delta_t", "DeltaM", "DeltaM")
    np.testing.assert_array_equal(report.peak, [np.abs(runs[0].delta_t).max(), np.abs(runs[1].delta_t).max(),
                                                np.abs(runs[2].DeltaM).max(), np.abs(runs[3].DeltaM).max()])
    assert np.isnan(report.at_limit[0]) and np.isnan(report.residual[0])  # stopped before 4 s
    held = np.abs(runs[3].DeltaM) >= 3000.0 * (1 - 1e-9)
    assert report.at_limit[3] == pytest.approx(np.sum(np.diff(runs[3].t)[held[:-1]]))
    assert 0 < report.at_limit[3] < 1.0 and report.peak[3] == pytest.approx(3000.0)
    assert report.residual[2] == np.abs(runs[2].Gamma[runs[2].t >= 4.0]).max()
    lines = repr(report).splitlines()
    assert lines[0].startswith("t free  stopped at 0.00 s (outside the tire model's range: an axle's "
                               "slip angle passed 90°): the command "
                               f"needed up to {np.degrees(report.peak[0]):.0f}° of trailer steering")
    assert "at its limit for" in lines[1] and "|Γ| after 4 s" in lines[1]
    assert "kN·m of yaw moment" in lines[2] and "at its limit" not in lines[2]
    with pytest.raises(ValueError, match="one of each per run"):
        performance.effort_report(runs, labels[:2])


# -- issue 24: windows inside the runs, limits that are limits, costs refused up front -----------


@pytest.fixture(scope="module")
def short(params):
    return labkit.simulate(params, 25.0, 5.0, delta_f=labkit.course_sine_steer)


@pytest.mark.parametrize("t_from", [100.0, 5.001, -1.0, -1e-9])
def test_a_settling_clock_outside_the_run_is_refused(short, t_from):
    with pytest.raises(ValueError, match=rf"t_from = {t_from:g} s is outside runs\[0\] \('a'\), "
                                         r"which runs from 0 s to 5 s"):
        performance.response_table([short], ["a"], t_from=t_from)


def test_a_stopped_run_does_not_bound_the_settling_clock(runs):
    """The jackknifing run stops near 2 s; a clock started later is inside the two full runs,
    and the stopped run is reported as never settling (as before)."""
    assert runs[2].status == "jackknife" and runs[2].t[-1] < 10.0
    table = performance.response_table(runs, ["open", "steered", "jackknife"], t_from=10.0)
    assert np.all(np.isinf(table.settling[2]))
    assert np.all(table.settling[1] >= 0)


def test_t_after_outside_the_run_is_refused(short):
    with pytest.raises(ValueError, match=r"t_after = 6 s is outside runs\[0\]"):
        performance.effort_report([short], ["a"], t_after=6.0)
    with pytest.raises(ValueError, match="t_after must be finite"):
        performance.effort_report([short], ["a"], t_after=float("nan"))


@pytest.mark.parametrize("limits, error, words", [
    ([-5], TypeError, r"limits\[0\] must be None \(no limit\) or a dict"),
    ([{"delta_t": -5}], ValueError, r"limits\[0\]\['delta_t'\] must be positive \(rad\), got -5"),
    ([{"delta_t": 0}], ValueError, r"limits\[0\]\['delta_t'\] must be positive"),
    ([{"DeltaM": float("inf")}], ValueError, r"limits\[0\]\['DeltaM'\] must be finite"),
    ([{"delta_t": (0.1, -0.1)}], ValueError, "low < high"),
    ([{"delta_t": (1, 2, 3)}], ValueError, r"a pair \(low, high\), got shape \(3,\)"),
    ([{"deltaM": 1}], ValueError, "unknown input 'deltaM'.*did you mean 'DeltaM'"),
])
def test_limits_that_are_not_limits_are_refused(short, limits, error, words):
    with pytest.raises(error, match=words):
        performance.effort_report([short], ["a"], limits=limits)


def test_an_asymmetric_limit_is_read_as_the_run_applied_it(model, params):
    d = lqr.design(model, params, 30.0, "delta_t", [1, 1, 1, 1])
    lim = {"delta_t": (-0.004, 0.01)}
    run = labkit.simulate(params, 25.0, 5.0, delta_f=labkit.course_sine_steer, feedback=d, limits=lim)
    report = performance.effort_report([run], ["δt"], [lim], t_after=4.0)
    top = np.isclose(run.delta_t, 0.01, rtol=1e-9, atol=0)
    bottom = np.isclose(run.delta_t, -0.004, rtol=1e-9, atol=0)
    assert top.any() and bottom.any()   # both bounds are reached in this run
    assert report.at_limit[0] == pytest.approx(np.sum(np.diff(run.t)[(top | bottom)[:-1]]), rel=1e-12)


@pytest.mark.parametrize("values, speeds, designs, words", [
    (3000, 3000, 1, r"1 controller\(s\) × 3000 values is 3000 closed loops.*more than the 1000 "
                    r"allowed \(labkit.performance.MAX_CLOSED_LOOPS\); use fewer"),
    (400, 5000, 2, r"2 controller\(s\) × 400 values × 5000 speeds is 4000000 eigenvalue problems.*"
                   r"more than the 1000000 allowed \(labkit.stability.MAX_MAP_POINTS\)"),
])
def test_a_costly_robustness_map_is_refused_before_any_work(model, params, monkeypatch, values,
                                                            speeds, designs, words):
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    monkeypatch.setattr(performance, "closed_loop_sweep", lambda *a: pytest.fail("work started"))
    monkeypatch.setattr(performance, "stability_sweep", lambda *a: pytest.fail("work started"))
    chosen = dict(list({"tv": d, "none": None}.items())[:designs])
    with pytest.raises(ValueError, match=words):
        performance.robustness_map(model, params, chosen, "l2t", np.linspace(-0.5, 0.5, values),
                                   np.linspace(1, 50, speeds))


def test_the_largest_allowed_robustness_map_is_computed(model, params, monkeypatch):
    """At the limit (not above it) the map is made: the limit is a cost bound, not a ban (the
    work itself is replaced by a stand-in here; only the count of closed loops matters)."""
    calls = []
    real_sweep = performance.stability_sweep
    monkeypatch.setattr(performance, "stability_sweep",
                        lambda m, p, v: calls.append(1) or real_sweep(m, params, v))
    monkeypatch.setattr(performance, "critical_speed", lambda *a: None)
    n = performance.MAX_CLOSED_LOOPS
    rmap = performance.robustness_map(model, params, {"none": None}, "trailer_scale",
                                      np.linspace(0.5, 2.0, n), [1.0, 10.0])
    assert rmap.v_stable.shape == (1, n) and len(calls) == n
