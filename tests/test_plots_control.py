"""Tests of labkit.plots.control: the data drawn, units and limit lines."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import labkit  # noqa: E402
from labkit import lqr, performance, plots  # noqa: E402

SPEEDS = np.linspace(1, 50, 60)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def designs(model, params):
    return (lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100]),
            lqr.design(model, params, 30.0, "DeltaM", [1e6] * 4))


def test_min_damping_lines_and_critical_marks(model, params, designs):
    open_loop = labkit.stability_sweep(model, params, SPEEDS)
    crit = labkit.critical_speed(model, params)
    fixed = lqr.closed_loop_sweep(model, params, SPEEDS, designs[1])
    sched = lqr.closed_loop_sweep(model, params, SPEEDS, designs[1], scheduled=True)
    art = plots.plot_min_damping([open_loop, fixed, sched], ["open", "fixed", "scheduled"],
                                 criticals=[crit, fixed.critical, None])
    np.testing.assert_array_equal(art["lines"][1].get_ydata(), fixed.min_damping)
    assert art["lines"][2].get_linestyle() == "--" and art["lines"][1].get_linestyle() == "-"
    assert art["critical"][0].get_xdata()[0] == crit.vx
    assert fixed.critical is not None and art["critical"][1].get_xdata()[0] == fixed.critical.vx
    assert art["critical"][2] is None
    # a sweep's own critical speed is used when none is given, open loop and closed loop alike
    art = plots.plot_min_damping([fixed, open_loop], ["fixed", "open"])
    assert art["critical"][0].get_xdata()[0] == fixed.critical.vx
    assert art["critical"][1].get_xdata()[0] == open_loop.critical.vx
    assert open_loop.critical.vx == pytest.approx(crit.vx, rel=1e-12)   # v_max 50, not 100: roundoff
    with pytest.raises(ValueError, match="label"):
        plots.plot_min_damping([fixed], ["a", "b"])


def test_min_damping_line_styles_can_be_given_per_sweep(model, params, designs):
    fixed = lqr.closed_loop_sweep(model, params, SPEEDS, designs[0])
    sched = lqr.closed_loop_sweep(model, params, SPEEDS, designs[0], scheduled=True)
    art = plots.plot_min_damping([fixed, sched], ["fixed", "scheduled"], styles=[":", "-."])
    assert [line.get_linestyle() for line in art["lines"]] == [":", "-."]
    # without styles: by the sweep (scheduled dashed), whatever was drawn before
    art = plots.plot_min_damping([fixed, sched], ["fixed", "scheduled"])
    assert [line.get_linestyle() for line in art["lines"]] == ["-", "--"]
    with pytest.raises(ValueError, match=r"styles: 1 value\(s\) for 2 sweep\(s\)"):
        plots.plot_min_damping([fixed, sched], ["fixed", "scheduled"], styles=["-"])


def test_min_damping_line_widths_can_be_given_per_sweep(model, params, designs):
    open_loop = labkit.stability_sweep(model, params, SPEEDS)
    fixed = lqr.closed_loop_sweep(model, params, SPEEDS, designs[0])
    art = plots.plot_min_damping([open_loop, fixed], ["open", "fixed"], widths=[0.7, 2.5])
    assert [line.get_linewidth() for line in art["lines"]] == [0.7, 2.5]
    art = plots.plot_min_damping([open_loop, fixed], ["open", "fixed"])
    assert [line.get_linewidth() for line in art["lines"]] == [1.6, 1.6]
    with pytest.raises(ValueError, match=r"widths: 3 value\(s\) for 2 sweep\(s\)"):
        plots.plot_min_damping([open_loop, fixed], ["open", "fixed"], widths=[1, 2, 3])


def test_control_runs_show_kNm_and_the_limits(params, designs):
    limits = {"delta_t": np.radians(5.0), "DeltaM": 3000.0}
    runs = [labkit.simulate(params, 35.0, 6.0, Gamma0=0.1, feedback=d, limits=limits) for d in designs]
    art = plots.plot_control_runs(runs, ["δt", "ΔM"], limits=limits)
    ax_dm = art["axes"][2]
    assert "kN m" in ax_dm.get_ylabel()
    np.testing.assert_allclose(art["lines"][1][2].get_ydata(), runs[1].DeltaM / 1000)
    np.testing.assert_allclose(art["lines"][0][1].get_ydata(), np.degrees(runs[0].delta_t))
    levels = sorted(line.get_ydata()[0] for line in art["limits"])
    np.testing.assert_allclose(levels, [-5.0, -3.0, 3.0, 5.0])  # deg and kN·m
    assert ax_dm.get_ylim()[1] >= np.abs(runs[1].DeltaM).max() / 1000   # rescaled view


def test_robustness_plot_draws_the_map(model, params, designs):
    rmap = performance.robustness_map(model, params, {"none": None, "δt": designs[0]}, "trailer_scale",
                                      [0.5, 1.0, 2.0], SPEEDS)
    art = plots.plot_robustness(rmap)
    np.testing.assert_array_equal(art["damping"][1].get_ydata(), rmap.min_damping[1])
    top = np.where(np.isfinite(rmap.v_stable[0]), rmap.v_stable[0], 50.0)
    np.testing.assert_array_equal(art["stable"][0].get_ydata(), top)
    assert art["axes"][0].get_xscale() == "log"
