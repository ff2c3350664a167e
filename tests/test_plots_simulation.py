"""Tests of labkit.plots.simulation: artists, labels and units, overlays, top view."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.path import Path  # noqa: E402

import labkit.plots as lp  # noqa: E402
from labkit.simulation import course_sine_steer, simulate, simulate_linear, sine_steer  # noqa: E402
from tests import reference  # noqa: E402


@pytest.fixture(scope="module")
def runs(params):
    return [
        simulate(params, 30.0, 20.0, delta_f=course_sine_steer),
        simulate(params, 30.0, 20.0, delta_f=sine_steer(1.0), delta_t=lambda t: 0.001),
        simulate(params.with_trailer_com(-1.5), 35.0, 20.0, Gamma0=0.05),    # jackknifes
    ]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_time_series_eight_panels_several_runs(runs):
    out = lp.plot_time_series(runs, labels=["course", "1 deg", "unstable"])
    axes = out["axes"]
    assert len(axes) == 8 and len(out["lines"]) == 3 and all(len(row) == 8 for row in out["lines"])
    ylabels = [ax.get_ylabel() for ax in axes]
    for text, unit in zip(ylabels, ["deg", "deg", "N m", "m/s", "m/s", "deg/s", "deg/s", "deg"],
                          strict=True):
        assert text.endswith(f"[{unit}]")
    assert r"\delta_f" in ylabels[0] and r"\Gamma" in ylabels[7] and r"\Delta M" in ylabels[2]
    assert axes[-1].get_xlabel() == "time $t$ [s]"
    legend = [t.get_text() for t in out["legend"].get_texts()]
    assert legend[:2] == ["course", "1 deg"]
    assert legend[2].startswith("unstable (jackknife at")
    # angles and angular rates in degrees, every other quantity in SI
    r = runs[1]
    expected = [np.degrees(r.delta_f), np.degrees(r.delta_t), r.DeltaM, r.vx, r.vyc,
                np.degrees(r.Ozc), np.degrees(r.dGamma), np.degrees(r.Gamma)]
    for line, values in zip(out["lines"][1], expected, strict=True):
        np.testing.assert_allclose(line.get_xdata(), r.t)
        np.testing.assert_allclose(line.get_ydata(), values)
    np.testing.assert_allclose(out["lines"][1][1].get_ydata(), np.degrees(0.001))
    # one colour per run, the same in every panel
    for row in out["lines"]:
        assert len({line.get_color() for line in row}) == 1
    assert len({row[0].get_color() for row in out["lines"]}) == 3


def test_time_series_on_given_axes(runs):
    fig, axes = plt.subplots(2, 4)
    out = lp.plot_time_series(runs[0], axes=axes)
    assert out["axes"][5] is axes.ravel()[5]
    assert [t.get_text() for t in out["legend"].get_texts()] == ["run 1"]
    with pytest.raises(ValueError, match="8 Axes"):
        lp.plot_time_series(runs[0], axes=axes.ravel()[:6])
    with pytest.raises(ValueError, match="2 labels for 1 runs"):
        lp.plot_time_series(runs[0], labels=["a", "b"])


def test_linear_vs_nonlinear_overlay(params):
    model = reference.model()
    nl = simulate(params, 30.0, 8.0, delta_f=sine_steer(1.0))
    lin = simulate_linear(model, params, 30.0, 8.0, delta_f=sine_steer(1.0))
    out = lp.plot_linear_vs_nonlinear(nl, lin, labels=["1 deg"])
    assert len(out["axes"]) == 6
    for a, b in zip(out["nonlinear"][0], out["linear"][0], strict=True):
        assert a.get_linestyle() == "-" and b.get_linestyle() == "--"
        assert a.get_color() == b.get_color()
    assert out["axes"][-1].get_ylabel().endswith("[deg]")
    np.testing.assert_allclose(out["linear"][0][1].get_ydata(), 30.0)     # linear: constant speed
    title = out["axes"][5].get_title()
    expected = 100 * np.abs(nl.Gamma - lin.Gamma).max() / np.abs(lin.Gamma).max()
    assert title == f"max difference {expected:.2g} % of peak"
    legend = [t.get_text() for t in out["legend"].get_texts()]
    assert legend == ["1 deg, nonlinear", "1 deg, linear"]
    with pytest.raises(ValueError, match="as many linear as nonlinear"):
        lp.plot_linear_vs_nonlinear([nl, nl], lin)


def test_top_view_outlines(params):
    r = simulate(params, 20.0, 6.0, delta_f=sine_steer(2.0, omega=1.5), Gamma0=0.2)
    fig, ax = plt.subplots()
    out = lp.plot_top_view(r, ax=ax, every=1.0)
    assert out["ax"] is ax
    assert len(out["outlines"]) == 7          # t = 0, 1, ..., 5 s and the last point (6 s)
    np.testing.assert_allclose(out["car_path"].get_ydata(), r.Y)
    np.testing.assert_allclose(out["trailer_path"].get_xdata(), r.X_t)
    assert ax.get_xlabel() == "$X$ [m]" and ax.get_ylabel().startswith("$Y$ [m]")
    hx, hy = r.hitch
    for k, (car, trailer, bar) in zip([0, 100, 200, 300, 400, 500, 600], out["outlines"], strict=True):
        assert Path(car.get_xy()).contains_point((r.X[k], r.Y[k]))
        assert Path(trailer.get_xy()).contains_point((r.X_t[k], r.Y_t[k]))
        assert not Path(car.get_xy()).contains_point((r.X_t[k], r.Y_t[k]))
        np.testing.assert_allclose(bar.get_xydata()[0], [hx[k], hy[k]])
        assert car in ax.patches and trailer in ax.patches
    with pytest.raises(ValueError, match="every must be positive"):
        lp.plot_top_view(r, every=0)


def test_top_view_in_the_co_moving_frame_is_at_true_scale(params):
    """frame="car": every outline over the car's current position, the swing at true scale."""
    r = simulate(params, 20.0, 6.0, delta_f=sine_steer(2.0, omega=1.5), Gamma0=0.2)
    out = lp.plot_top_view(r, every=1.0, frame="car")
    ax = out["ax"]
    assert ax.get_aspect() == 1.0                         # true scale
    np.testing.assert_allclose(out["trailer_path"].get_xdata(), r.X_t - r.X)
    np.testing.assert_allclose(out["trailer_path"].get_ydata(), r.Y_t - r.Y)
    for k, (car, trailer, _) in zip([0, 100, 600], [out["outlines"][i] for i in (0, 1, -1)], strict=True):
        assert Path(car.get_xy()).contains_point((0.0, 0.0))          # the car CoM at the origin
        assert Path(trailer.get_xy()).contains_point((r.X_t[k] - r.X[k], r.Y_t[k] - r.Y[k]))
    assert "moving with the car" in ax.get_xlabel()
    with pytest.raises(ValueError, match="frame must be"):
        lp.plot_top_view(r, frame="trailer")


def test_linear_vs_nonlinear_single_pair_legend_names_the_models(params):
    model = reference.model()
    nl = simulate(params, 30.0, 4.0, delta_f=course_sine_steer)
    lin = simulate_linear(model, params, 30.0, 4.0, delta_f=course_sine_steer)
    legend = [t.get_text() for t in lp.plot_linear_vs_nonlinear(nl, lin)["legend"].get_texts()]
    assert legend == ["nonlinear model", "linear model"]


# -- issue 26: the top view's legend names what fills the picture -------------------------------------


@pytest.mark.parametrize("frame", ["car", "ground"])
def test_top_view_legend_names_the_outlines(runs, frame):
    """The outlines of car and trailer (what the eye sees) have legend entries in their colours,
    first; the thin paths and the drawbar come after; the legend hides no outline."""
    from labkit.plots.legend import legend_covers
    from labkit.plots.simulation import CAR_COLOR, TRAILER_COLOR

    fig, ax = plt.subplots(figsize=(7, 3.6))
    out = lp.plot_top_view(runs[1], ax=ax, every=1.0, frame=frame)
    legend = ax.get_legend()
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[:2] == ["car, every 1 s", "trailer, every 1 s"], texts
    assert {"car CoM path", "trailer CoM path", "drawbar"} <= set(texts[2:])
    handles = legend.legend_handles
    for handle, color in zip(handles[:2], (CAR_COLOR, TRAILER_COLOR), strict=True):
        np.testing.assert_allclose(handle.get_edgecolor()[:3], matplotlib.colors.to_rgb(color))
    fig.canvas.draw()
    car, trailer, _ = out["outlines"][-1]
    assert car.get_label() == texts[0] and trailer.get_label() == texts[1]
    inside = legend.get_window_extent().overlaps(ax.get_window_extent())
    assert not (inside and legend_covers(legend.get_window_extent(), ax))
    plt.close(fig)
