"""Tests of labkit.plots.legend and, per figure of notebooks 03–05, that its legend tells the truth.

For every figure with a legend, drawn as the notebook draws it: each legend entry's colour is
seen in the rendered picture outside the legend (no entry for a colour hidden under another),
each data colour seen belongs to an entry, and the legend's box covers no data point and no
stretch of a data line (or the legend sits outside the axes).  The geometry here is computed
independently of :mod:`labkit.plots.legend` (segments clipped against the box exactly, not
sampled).
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import PIL.Image  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

import labkit  # noqa: E402
from labkit import lqr, performance, plots, studies  # noqa: E402
from labkit.plots.legend import place_legend  # noqa: E402
from tests import reference  # noqa: E402

SPEEDS = np.linspace(1, 50, 100)  # the course's sweep [m/s]
#: a colour counts as seen with this many pixels of it (a few markers' centres)
MIN_PIXELS = 6
#: antialiasing mixes colours only at edges; centres of 3 pt markers and 1.2 pt lines are exact
COLOR_TOL = 0.03


@pytest.fixture(scope="module")
def lab():
    model, params = reference.model(), labkit.load_params()
    crit = labkit.critical_speed(model, params)
    moved = params.with_trailer_com(0.5)
    return {"model": model, "params": params, "crit": crit, "moved": moved}


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


# -- the checks ----------------------------------------------------------------------------------


def _segment_hits_box(p, q, box) -> bool:
    """Liang–Barsky: does the segment p→q meet the closed box (x0, y0, x1, y1)?"""
    x0, y0, x1, y1 = box
    t0, t1 = 0.0, 1.0
    d = q - p
    for pk, qk in ((-d[0], p[0] - x0), (d[0], x1 - p[0]), (-d[1], p[1] - y0), (d[1], y1 - p[1])):
        if pk == 0:
            if qk < 0:
                return False
        else:
            t = qk / pk
            if pk < 0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
            if t0 > t1:
                return False
    return True


def _covered(ax, legend) -> list[str]:
    """What of the axes' data the legend box covers (empty: nothing)."""
    b = legend.get_window_extent()
    box = (b.x0, b.y0, b.x1, b.y1)
    if not b.overlaps(ax.get_window_extent()):
        return []  # outside the axes
    hits = []
    for line in ax.get_lines():
        if not line.get_visible() or line.get_transform() != ax.transData:
            continue
        px = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float))
        finite = np.all(np.isfinite(px), axis=1)
        if line.get_marker() not in ("None", "none", "", " ", None):
            if any(_segment_hits_box(p, p, box) for p in px[finite]):
                hits.append(f"a marker of {line.get_label()!r}")
        if line.get_linestyle() not in ("None", "none", "", " "):
            for a, c, ok in zip(px[:-1], px[1:], finite[:-1] & finite[1:], strict=True):
                if ok and _segment_hits_box(a, c, box):
                    hits.append(f"the line {line.get_label()!r}")
                    break
    for coll in ax.collections:
        if isinstance(coll, PathCollection):
            for p in coll.get_offset_transform().transform(coll.get_offsets()):
                if np.all(np.isfinite(p)) and _segment_hits_box(p, p, box):
                    hits.append("a scatter point")
                    break
    for patch in ax.patches:
        if isinstance(patch, Rectangle) and patch.get_transform() == ax.transData:
            pb = patch.get_window_extent()
            if pb.width > 0 and pb.height > 0 and pb.overlaps(b):
                hits.append(f"a bar {patch.get_label()!r}")
    return hits


def _entry_colors(legend) -> list[np.ndarray]:
    out = []
    for handle in legend.legend_handles:
        color = handle.get_color() if hasattr(handle, "get_color") else handle.get_facecolor()
        out.append(np.array(mcolors.to_rgb(color)))
    return out


def _seen(rgb, region, outside, color) -> int:
    """Pixels of ``color`` inside ``region`` but not inside ``outside`` (boxes in pixel rows/cols)."""
    mask = np.abs(rgb - color).max(axis=2) < COLOR_TOL
    keep = np.zeros_like(mask)
    r0, r1, c0, c1 = region
    keep[r0:r1, c0:c1] = True
    if outside is not None:
        r0, r1, c0, c1 = outside
        keep[r0:r1, c0:c1] = False
    return int(np.count_nonzero(mask & keep))


def _rows_cols(fig, bbox):
    height = fig.canvas.get_width_height()[1]
    return (max(0, int(height - bbox.y1)), int(np.ceil(height - bbox.y0)), max(0, int(bbox.x0)),
            int(np.ceil(bbox.x1)))


def assert_legend_tells_the_truth(ax, data_colors=None, picture=None):
    """The checks of this module, on the axes ``ax`` as rendered (or as ``picture`` shows it:
    the PNG of a panel, whose moving artists only its own renderer draws)."""
    fig = ax.figure
    if picture is None:
        fig.canvas.draw()
    legend = ax.get_legend()
    if legend is None and fig.legends:  # a figure legend: outside every panel, seen anywhere
        legend = fig.legends[0]
        assert not any(legend.get_window_extent().overlaps(a.get_window_extent()) for a in fig.axes)
        region = fig.bbox
    else:
        assert legend is not None, "no legend"
        assert not _covered(ax, legend), _covered(ax, legend)
        region = ax.get_window_extent()
    if picture is None:
        rgb = np.asarray(fig.canvas.buffer_rgba())[:, :, :3] / 255.0
    else:
        rgb = np.asarray(PIL.Image.open(io.BytesIO(picture)).convert("RGB")) / 255.0
    axes_px = _rows_cols(fig, region)
    legend_px = _rows_cols(fig, legend.get_window_extent())
    entries = _entry_colors(legend)
    for color, text in zip(entries, legend.get_texts(), strict=True):
        assert _seen(rgb, axes_px, legend_px, color) >= MIN_PIXELS, \
            f"legend entry {text.get_text()!r}: its colour is nowhere to be seen"
    # every colour that data lines show in the picture has an entry
    for line in ax.get_lines():
        if line.get_transform() != ax.transData or not len(line.get_xdata()):
            continue
        color = np.array(mcolors.to_rgb(line.get_color()))
        if data_colors is not None and not any(np.allclose(color, c) for c in data_colors):
            continue
        if _seen(rgb, axes_px, legend_px, color) >= MIN_PIXELS:
            assert any(np.allclose(color, c, atol=1e-6) for c in entries), \
                f"{line.get_label()!r} shows in colour {color} that no legend entry has"
    return legend


# -- the figures of the notebooks ------------------------------------------------------------------


def test_03_damping_plots(lab):
    sweep = labkit.stability_sweep(lab["model"], lab["params"], SPEEDS)
    assert_legend_tells_the_truth(plots.plot_damping(sweep)["zero"].axes)
    assert_legend_tells_the_truth(plots.plot_damping(sweep, lab["crit"])["zero"].axes)


def test_04_damping_plots_side_by_side(lab):
    """As notebook 04 draws them: two panels in one wide figure; the ζ = −1 dots of the
    divergent case (37–50 m/s) must stay visible."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), sharey=True)
    for ax, p in zip(axes, (lab["params"], lab["moved"]), strict=True):
        plots.plot_damping(labkit.stability_sweep(lab["model"], p, SPEEDS), ax=ax)
        ax.set_title("a title", fontsize=10)
    for ax in axes:
        assert_legend_tells_the_truth(ax)


def test_05_damping_plots(lab):
    model, params = lab["model"], lab["params"]
    ctrl_t = lqr.design(model, params, 30.0, "delta_t", [1, 10, 10, 100])
    ctrl_M = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    sweeps = [labkit.stability_sweep(model, params, SPEEDS)]
    for ctrl in (ctrl_t, ctrl_M):
        sweeps += [lqr.closed_loop_sweep(model, params, SPEEDS, ctrl),
                   lqr.closed_loop_sweep(model, params, SPEEDS, ctrl, scheduled=True)]
    art = plots.plot_min_damping(sweeps, ["open loop", "t fixed", "t scheduled", "M fixed", "M scheduled"],
                                 criticals=[lab["crit"], *(s.critical for s in sweeps[1:])],
                                 colors=["k", "C0", "C0", "C1", "C1"])
    assert_legend_tells_the_truth(art["zero"].axes)
    fixed_M = sweeps[3]
    assert_legend_tells_the_truth(plots.plot_damping(fixed_M, fixed_M.critical)["zero"].axes)


def test_04_stability_maps_and_sensitivities(lab):
    model, params, moved = lab["model"], lab["params"], lab["moved"]
    bounds = studies.stability_boundaries(model, params, "l2t", np.linspace(-1.0, 2.0, 61), v_max=200.0)
    art = plots.plot_stability_boundaries(bounds, marks=(0.0, 0.5), v_top=160.0)
    assert_legend_tells_the_truth(art["unstable"].axes)
    bounds_k = studies.stability_boundaries(model, moved, "trailer_scale", np.geomspace(0.25, 4.0, 41),
                                            v_max=200.0)
    art = plots.plot_stability_boundaries(bounds_k, marks=(1.0, 2.0), v_top=100.0)
    assert_legend_tells_the_truth(art["unstable"].axes)
    sens = [studies.critical_speed_sensitivities(model, p) for p in (params, moved)]
    art = plots.plot_sensitivities(sens, ["l2t = 0", "l2t = 0.5 m"])
    assert_legend_tells_the_truth(art["zero"].axes)


def test_simulation_figures(lab):
    model, params, crit = lab["model"], lab["params"], lab["crit"]
    runs = [labkit.simulate(params, v, 20.0, delta_f=labkit.course_sine_steer)
            for v in (crit.vx - 3, crit.vx + 2)]
    assert_legend_tells_the_truth(plots.plot_time_series(runs, labels=["below", "above"])["axes"][0])
    assert_legend_tells_the_truth(plots.plot_top_view(runs[1], frame="car")["ax"])
    small = dict(delta_f=labkit.course_sine_steer)
    art = plots.plot_linear_vs_nonlinear(labkit.simulate(params, 30.0, 8.0, **small),
                                         labkit.simulate_linear(model, params, 30.0, 8.0, **small))
    assert_legend_tells_the_truth(art["axes"][0])


def test_05_control_figures(lab):
    model, params, crit = lab["model"], lab["params"], lab["crit"]
    limits = {"delta_t": np.radians(5.0), "DeltaM": 3000.0}
    v_run = crit.vx + 3
    designs = [lqr.design(model, params, v_run, "delta_t", [1, 100, 100, 1e4]),
               lqr.design(model, params, v_run, "DeltaM", [1e6, 1e7, 1e7, 1e8])]
    hard = [labkit.simulate(params, v_run, 8.0, feedback=d, limits=lim, Gamma0=np.radians(15.0))
            for d in designs for lim in (None, limits)]
    assert hard[0].status != "end_time"  # the early stop of this unlimited run is part of the picture
    art = plots.plot_control_runs(hard, ["δt unlimited", "δt limited", "ΔM unlimited", "ΔM limited"],
                                  limits=limits)
    assert_legend_tells_the_truth(art["axes"][0])
    controllers = {"no control": None, "trailer steering": designs[0], "torque vectoring": designs[1]}
    rmap = performance.robustness_map(model, params, controllers, "l2t", np.linspace(0, 0.5, 6), SPEEDS)
    art = plots.plot_robustness(rmap, colors=["k", "C0", "C1"])
    assert_legend_tells_the_truth(art["axes"][0])


@pytest.mark.parametrize("actuator", ["delta_t", "DeltaM"])
def test_05_the_lqr_panel(lab, actuator):
    from labkit.widgets import LQRTuner

    panel = LQRTuner(lab["model"], lab["params"], actuator, speeds=np.linspace(1, 50, 25),
                     scheduled_speeds=np.arange(5.0, 50.1, 5.0), t_end=5.0)
    for ax in panel._legend_axes_lqr:
        assert_legend_tells_the_truth(ax, picture=panel.png())


# -- the checks themselves can fail ----------------------------------------------------------------


def test_the_checks_catch_a_legend_over_data_and_a_hidden_colour():
    fig, ax = plt.subplots()
    x = np.linspace(0, 1, 50)
    ax.plot(x, np.zeros_like(x) - 0.9, "o", color="tab:blue", label="under")
    ax.plot(x, np.zeros_like(x) - 0.9, "o", color="tab:orange", label="over")  # hides the blue
    ax.set_ylim(-1, 1)
    ax.legend(loc="lower left")
    with pytest.raises(AssertionError, match="covers|marker"):
        assert_legend_tells_the_truth(ax)
    ax.legend(loc="upper right")
    with pytest.raises(AssertionError, match="'under'.*nowhere"):
        assert_legend_tells_the_truth(ax)


def test_place_legend_takes_a_free_corner_or_goes_outside():
    fig, ax = plt.subplots()
    x = np.linspace(0, 1, 200)
    ax.plot(x, 1 - x, color="C0", label="a line through lower right and upper left")
    ax.plot(x, np.full_like(x, -0.02), "o", ms=3, color="C1", label="dots along the bottom")
    ax.set_ylim(-0.05, 1.05)
    legend = place_legend(ax, fontsize=8)
    assert legend._loc == 1  # upper right: the first free one in the order tried
    assert_legend_tells_the_truth(ax)
    ax.plot(x, 0.5 + 0.5 * np.sin(40 * x), color="C2", label="a curve everywhere")
    legend = place_legend(ax, fontsize=8)
    fig.canvas.draw()
    assert not legend.get_window_extent().overlaps(ax.get_window_extent())
