"""labkit.widgets.LQRTuner driven without a browser: every number shown is the core's."""

from __future__ import annotations

import asyncio
import html

import ipywidgets
import numpy as np
import pytest

import labkit
from labkit import lqr
from labkit.widgets import LQRTuner, lqr_tuner

from .test_widgets import _find, display_gives_the_widget_and_a_static_picture, error_is_shown_and_kept

# coarser than the defaults, so the tests run quickly; what is shown must still be the core's
FAST = dict(speeds=np.linspace(1, 50, 25), scheduled_speeds=np.arange(5.0, 50.1, 5.0), t_end=5.0)


@pytest.fixture(params=["delta_t", "DeltaM"])
def tuner(request, model, params):
    panel = LQRTuner(model, params, request.param, **FAST)
    yield panel
    assert panel.errors == [], panel.errors  # an error inside a callback fails the test


def _q(panel):
    return [panel.sliders[f"q{k}"].value for k in range(1, 5)]


def _expected_design(panel, model, params):
    v = panel.values
    return lqr.design(model, params, v["vx"], panel.actuator, _q(panel), v["R"])


def test_css_classes_and_slider_types(tuner):
    root = tuner.widget
    assert {"labkit-panel", "labkit-lqr-tuner"} <= set(root._dom_classes)
    assert list(tuner.sliders) == ["q1", "q2", "q3", "q4", "R", "vx"]
    for key, slider in tuner.sliders.items():
        assert _find(root, f"labkit-slider-{key}") == [slider]
        expected = ipywidgets.FloatSlider if key == "vx" else ipywidgets.FloatLogSlider
        assert isinstance(slider, expected)
    (readout,) = _find(root, "labkit-readout")
    (figure,) = _find(root, "labkit-figure")
    (error,) = _find(root, "labkit-error")
    assert isinstance(readout, ipywidgets.HTML) and isinstance(figure, ipywidgets.Image)
    assert bytes(figure.value).startswith(b"\x89PNG") and error.value == ""
    assert readout.value == html.escape(tuner.readout)


def test_initial_state_is_the_core(tuner, model, params):
    d = _expected_design(tuner, model, params)
    np.testing.assert_array_equal(tuner.design.L, d.L)
    assert tuner.design.vx == 30.0 and tuner.design.actuator == tuner.actuator
    fixed = lqr.closed_loop_sweep(model, params, tuner.fixed.speeds, d)
    np.testing.assert_array_equal(tuner._fixed_line.get_ydata(), fixed.min_damping)
    sched = lqr.closed_loop_sweep(model, params, tuner.scheduled.speeds, d, scheduled=True)
    np.testing.assert_allclose(tuner._sched_line.get_ydata(), sched.min_damping, rtol=1e-12)
    crit = labkit.critical_speed(model, params)
    run = labkit.simulate(params, crit.vx + 3.0, 5.0, delta_f=labkit.course_sine_steer, feedback=d,
                          limits=LQRTuner.DEFAULT_LIMITS, dt=0.02, rtol=1e-6)   # the panel's run
    np.testing.assert_array_equal(tuner.run.Gamma, run.Gamma)
    np.testing.assert_allclose(tuner._gamma_line.get_ydata(), np.degrees(run.Gamma))
    # the readout: every gain with its unit, and the fixed gain's verdict
    for _, _, g, unit in d.gain_table():
        assert f"{g:.4g} {unit}" in tuner.readout
    verdict = ("fixed gain stable up to 50 m/s" if fixed.critical is None else
               f"fixed gain unstable from {fixed.critical.vx:.1f} m/s")
    assert verdict in tuner.readout
    if tuner.actuator == "DeltaM":   # the default start acts, but not enough at the top speeds
        assert fixed.critical is not None and 40 < fixed.critical.vx < 45


def test_a_weight_slider_redesigns_and_redraws(tuner, model, params):
    first = tuner.png()
    old = tuner.design.L.copy()
    tuner.sliders["q4"].value = tuner.sliders["q4"].value * 100
    d = _expected_design(tuner, model, params)
    np.testing.assert_array_equal(tuner.design.L, d.L)
    assert not np.allclose(d.L, old)
    np.testing.assert_array_equal(tuner._fixed_line.get_ydata(),
                                  lqr.closed_loop_sweep(model, params, tuner.fixed.speeds, d).min_damping)
    effort = getattr(tuner.run, tuner.actuator)
    assert np.abs(effort).max() > 0
    assert tuner.png() != first


def test_r_and_design_speed_sliders(tuner, model, params):
    tuner.sliders["R"].value = 10.0
    tuner.sliders["vx"].value = 40.0
    d = _expected_design(tuner, model, params)
    assert tuner.design.vx == 40.0 and np.allclose(np.atleast_2d(tuner.design.R), 10.0)
    np.testing.assert_array_equal(tuner.design.L, d.L)
    assert tuner._design_line.get_xdata()[0] == 40.0
    assert "(designed at 40 m/s)" in tuner.readout and "fixed gain" in tuner._title_run.get_text()


def test_a_weak_fixed_gain_shows_its_critical_speed(model, params):
    panel = LQRTuner(model, params, "DeltaM", Q=[100, 100, 100, 100], **FAST)  # the slider minimum
    d = lqr.design(model, params, 30.0, "DeltaM", [100] * 4)
    crit = lqr.fixed_gain_critical_speed(model, params, d, 50.0)
    assert crit is not None
    assert panel._crit_line.get_xdata()[0] == crit.vx
    assert f"fixed gain unstable from {crit.vx:.1f} m/s" in panel.readout
    assert panel.errors == []


def test_the_damping_axes_are_drawn_by_plot_min_damping(model, params, monkeypatch):
    """The panel draws no damping plot of its own: the open loop, its critical mark, the ζ = 0
    line, the labels and the legend are what plots.plot_min_damping drew, and the two lines an
    update moves are two of its lines."""
    calls = []
    real = lqr_tuner.plot_min_damping

    def recording(*args, **kw):
        calls.append((kw["ax"], real(*args, **kw)))
        return calls[-1][1]

    monkeypatch.setattr(lqr_tuner, "plot_min_damping", recording)
    panel = LQRTuner(model, params, "delta_t", **FAST)
    (ax, art), = calls   # called once
    assert ax is panel._legend_axes_lqr[0] and ax.get_legend() is art["legend"]
    open_line, fixed_line, sched_line = art["lines"]
    assert (fixed_line, sched_line) == (panel._fixed_line, panel._sched_line)
    np.testing.assert_array_equal(open_line.get_ydata(),
                                  labkit.stability_sweep(model, params, FAST["speeds"]).min_damping)
    np.testing.assert_array_equal(fixed_line.get_ydata(), panel.fixed.min_damping)
    assert art["critical"][0].get_xdata()[0] == labkit.critical_speed(model, params, v_max=50.0).vx
    assert art["critical"][1:] == [None, None]   # the fixed gain's is the panel's moving line
    # every line on the axes is one plot_min_damping drew, or one of the panel's two markers
    drawn = {*art["lines"], art["critical"][0], art["zero"]}
    assert set(ax.get_lines()) == drawn | {panel._crit_line, panel._design_line}
    assert ax.get_ylabel() == r"smallest damping ratio $\zeta_{min}$ [-]"
    assert panel.errors == []


def test_effort_is_drawn_to_its_full_scale_with_the_limits(model, params):
    panel = LQRTuner(model, params, "delta_t", **FAST)
    effort = np.degrees(panel.run.delta_t)
    drawn = panel._effort_line.get_ydata()
    scale = effort[np.argmax(np.abs(effort))] / drawn[np.argmax(np.abs(effort))]
    assert 1.15 * np.abs(effort).max() <= scale and np.abs(drawn).max() <= 1.0
    np.testing.assert_allclose(drawn * scale, effort)
    assert f"full scale ±{scale:.3g}°" in panel._title_effort.get_text()
    assert panel._limit_lines[0].get_ydata()[0] == pytest.approx(5.0 / scale)
    assert panel.errors == []


def test_values_set_from_code_are_clamped_or_refused(tuner):
    q1 = tuner.sliders["q1"]
    before = q1.value
    q1.value = "big"
    assert q1.value == before and "not a number" in tuner.notices[-1]
    q1.value = -5.0
    assert q1.value == q1.base ** q1.min and "outside the slider's range" in tuner.notices[-1]
    assert tuner.design.Q[0, 0] == q1.value


def test_an_error_inside_an_update_is_shown_and_kept(tuner, monkeypatch):
    q2 = tuner.sliders["q2"].value
    error_is_shown_and_kept(tuner, monkeypatch, lqr, "design",
                            lqr.LQRError("(A, B) is not stabilisable at vx = 30 m/s"), "q2", (q2 * 10, q2))


def test_display_gives_the_widget_and_a_static_picture(tuner):
    display_gives_the_widget_and_a_static_picture(tuner, "LQRTuner(q1=")


def test_bad_arguments_are_named(model, params):
    with pytest.raises(ValueError, match="actuator must be 'delta_t' or 'DeltaM'"):
        LQRTuner(model, params, "both")
    with pytest.raises(TypeError, match="model must be a labkit.LinearModel"):
        LQRTuner("model", params, "delta_t")
    with pytest.raises(TypeError, match="params must be labkit.Params"):
        LQRTuner(model, {}, "delta_t")


def test_a_drag_inside_an_event_loop_is_drawn_once_by_the_timer(tuner, model, params):
    """In a kernel the update runs from the event loop's timer, not from the slider's observer.

    A subclass attribute once shadowed the base panel's timer callback: the timer then raised in
    the event loop (where nothing shows it) and the panel never redrew in JupyterLab, while tests
    that update synchronously passed.  Drive the timer path and watch the loop's errors too.
    """
    async def drag():
        loop_errors = []
        asyncio.get_running_loop().set_exception_handler(lambda loop, ctx: loop_errors.append(ctx))
        renders = tuner.renders
        for factor in (3.0, 10.0, 30.0):  # faster than the panel's delay: one update
            tuner.sliders["q4"].value = tuner.sliders["q4"].value * factor
        assert tuner.renders == renders  # nothing drawn yet: the update waits for the timer
        await asyncio.sleep(1.0)
        return tuner.renders - renders, loop_errors

    drawn, loop_errors = asyncio.run(drag())
    assert loop_errors == [] and drawn == 1
    np.testing.assert_array_equal(tuner.design.L, _expected_design(tuner, model, params).L)


def test_constructor_values_outside_the_sliders_get_a_note(model, params):
    panel = LQRTuner(model, params, "DeltaM", Q=[-1.0, 1e7, 1e7, 1e8], R=1e6, vx=100.0, **FAST)
    notes = "\n".join(panel.notices)
    assert "-1 is outside the slider's range" in notes and "set to 100" in notes
    assert "1e+06 is outside" in notes and "100 is outside the slider's range 5 … 50" in notes
    (notice,) = _find(panel.widget, "labkit-notice")
    assert notice.value.count("outside the slider") == 3
    assert LQRTuner(model, params, "DeltaM", Q=[1e6, 1e7, 1e7, 1e8], **FAST).notices == []


def test_the_legends_never_hide_the_curves_as_the_weights_change(model, params, monkeypatch):
    """Tiny weights let the hitch angle swing through the lower left of its plot, where the
    legend starts: the panel moves it (at least once here), and no legend ever covers a curve."""
    from labkit.plots.legend import legend_covers
    from labkit.widgets import panel as engine

    moved = []
    real = engine.place_legend
    monkeypatch.setattr(engine, "place_legend", lambda ax, **kw: moved.append(ax) or real(ax, **kw))
    panel = LQRTuner(model, params, "delta_t", **FAST)
    axes = panel._legend_axes_lqr
    for q4 in (1e-3, 1e5, 1.0):
        for key in ("q1", "q2", "q3"):
            panel.sliders[key].value = 1e-3 if q4 < 1 else 1.0
        panel.sliders["q4"].value = q4
        panel.settle()
        for ax in axes:
            legend = ax.get_legend()
            assert not legend_covers(legend.get_window_extent(), ax), (q4, ax.get_ylabel())
    assert moved and panel.errors == []


def test_the_design_speed_slider_reuses_the_scheduled_curve(tuner, model, params, monkeypatch):
    """The scheduled gain depends on Q and R only: moving the design speed redraws the fixed
    gain and the run but solves no LQR over the speeds again."""
    calls = []
    sweep = lqr.closed_loop_sweep
    monkeypatch.setattr(lqr, "closed_loop_sweep",
                        lambda *a, scheduled=False: calls.append(scheduled) or sweep(*a, scheduled=scheduled))
    before = tuner.scheduled
    tuner.sliders["vx"].value = 40.0
    assert calls == [False]                     # the fixed-gain sweep only
    assert tuner.scheduled.design is tuner.design and tuner.design.vx == 40.0
    np.testing.assert_array_equal(tuner.scheduled.gains, before.gains)
    tuner.sliders["q2"].value = tuner.sliders["q2"].value * 10
    assert calls == [False, True, False]     # scheduled first, then fixed
    d = _expected_design(tuner, model, params)
    np.testing.assert_allclose(tuner._sched_line.get_ydata(),
                               sweep(model, params, tuner.scheduled.speeds, d, scheduled=True).min_damping,
                               rtol=1e-12)


def test_an_update_that_leaves_the_gain_unchanged_reuses_the_run(tuner, monkeypatch):
    run, fixed = tuner.run, tuner.fixed
    monkeypatch.setattr(lqr_tuner, "simulate", lambda *a, **k: pytest.fail("the run was simulated again"))
    tuner._pending = {"q1"}      # an update with the same slider values (as after a clamped move)
    tuner.settle()
    assert tuner.run is run and tuner.fixed.critical == fixed.critical
    assert tuner.renders > 1 and tuner.errors == []


# -- issue 24: every numeric constructor argument is checked before any work ---------------------


@pytest.mark.parametrize("kw, error, words", [
    (dict(dpi=0), ValueError, "LQRTuner: dpi must be at least 20 and at most 400 dots per inch, got 0"),
    (dict(delay=float("inf")), ValueError, "LQRTuner: delay must be finite"),
    (dict(limits={"delta_t": -1}), ValueError, r"limits\['delta_t'\] must be positive \(rad\), got -1"),
    (dict(limits={"DeltaM": 0}), ValueError, r"limits\['DeltaM'\] must be positive \(N·m\)"),
    (dict(limits={"delta_t": (-0.1, 0.1)}), ValueError, "one positive bound a"),
    (dict(limits={"dt": 0.1}), ValueError, "unknown input 'dt'"),
    (dict(limits=[0.1]), TypeError, "limits must be a dict"),
    (dict(t_end=1e4), ValueError,
     r"t_end = 10000 s .* 60 allowed \(labkit.widgets.lqr_tuner.MAX_RUN_SECONDS\)"),
    (dict(dt=1e-5), ValueError, r"8e\+05 output points .* 20000 allowed"),
    (dict(rtol=1e-15), ValueError, "rtol must be at least 1e-10 and at most 0.01, got 1e-15"),
    (dict(rtol=0.5), ValueError, "rtol must be at least 1e-10"),
    (dict(scheduled_speeds=np.linspace(1, 50, 2000)), ValueError,
     r"scheduled_speeds holds 2000 speeds.*1000 allowed \(labkit.lqr.MAX_SCHEDULED_SPEEDS\)"),
    (dict(speeds=np.linspace(1, 50, 6000)), ValueError, r"6000 speeds.*MAX_PANEL_SPEEDS"),
])
def test_bad_numbers_are_refused_before_any_work(model, params, monkeypatch, kw, error, words):
    monkeypatch.setattr(lqr_tuner, "stability_sweep", lambda *a: pytest.fail("work started"))
    monkeypatch.setattr(lqr_tuner, "simulate", lambda *a, **k: pytest.fail("work started"))
    with pytest.raises(error, match=words):
        LQRTuner(model, params, "delta_t", **kw)


def test_limits_given_are_the_limits_drawn(model, params):
    panel = LQRTuner(model, params, "delta_t", limits={"delta_t": np.float64(0.05)}, **FAST)
    assert panel.errors == [] and panel._limits == {"delta_t": 0.05}
    assert np.abs(panel.run.delta_t).max() <= 0.05 * (1 + 1e-9)


# -- issue 28: a faster update must still draw what the core says, for every slider ----------


@pytest.mark.parametrize("key, factor", [("q1", 100.0), ("q2", 100.0), ("q3", 0.01), ("q4", 100.0),
                                         ("R", 10.0), ("vx", None)])
def test_each_slider_moves_every_artist_to_the_cores_numbers(model, params, key, factor):
    """One move of one slider: every moving artist (both damping curves, the critical and
    design-speed marks, the hitch angle, the effort and its limit lines) holds what labkit's core
    computes, directly, for the sliders' new values, and the picture changed."""
    for actuator in ("delta_t", "DeltaM"):
        panel = LQRTuner(model, params, actuator, **FAST)
        first = panel.png()
        slider = panel.sliders[key]
        slider.value = 40.0 if factor is None else slider.value * factor
        v = panel.values
        assert v[key] != (30.0 if factor is None else v[key] / factor)   # the slider moved
        d = lqr.design(model, params, v["vx"], actuator, _q(panel), v["R"])
        np.testing.assert_array_equal(panel.design.L, d.L)
        fixed = lqr.closed_loop_sweep(model, params, FAST["speeds"], d)
        sched = lqr.closed_loop_sweep(model, params, FAST["scheduled_speeds"], d, scheduled=True)
        np.testing.assert_array_equal(panel._fixed_line.get_xdata(), FAST["speeds"])
        np.testing.assert_array_equal(panel._fixed_line.get_ydata(), fixed.min_damping)
        np.testing.assert_allclose(panel._sched_line.get_ydata(), sched.min_damping, rtol=1e-12)
        assert panel._design_line.get_xdata()[0] == v["vx"]
        crit = np.nan if fixed.critical is None else fixed.critical.vx
        np.testing.assert_array_equal(panel._crit_line.get_xdata(), [crit, crit])
        run_speed = labkit.critical_speed(model, params, v_max=50.0).vx + 3.0
        run = labkit.simulate(params, run_speed, FAST["t_end"], delta_f=labkit.course_sine_steer,
                              feedback=d, limits=LQRTuner.DEFAULT_LIMITS, dt=0.02, rtol=1e-6)
        np.testing.assert_array_equal(panel._gamma_line.get_xdata(), run.t)
        np.testing.assert_array_equal(panel._gamma_line.get_ydata(), np.degrees(run.Gamma))
        factor_u = np.degrees(1.0) if actuator == "delta_t" else 1e-3
        effort = getattr(run, actuator) * factor_u
        scale = lqr_tuner._nice_ceiling(1.15 * np.abs(effort).max())
        np.testing.assert_allclose(panel._effort_line.get_ydata(), effort / scale, rtol=1e-12)
        level = LQRTuner.DEFAULT_LIMITS[actuator] * factor_u / scale
        assert [line.get_ydata()[0] for line in panel._limit_lines] == pytest.approx([level, -level])
        assert panel.png() != first and panel.errors == []


def test_the_legend_check_still_sees_a_static_artist_and_a_moved_one(model, params, monkeypatch):
    """The panel keeps the points of the static artists between updates: a static line put
    under the legend (with the legend made anew) and a moving line put there both move it."""
    from labkit.widgets import panel as engine

    moved = []
    real = engine.place_legend
    monkeypatch.setattr(engine, "place_legend", lambda ax, **kw: moved.append(ax) or real(ax, **kw))
    panel = LQRTuner(model, params, "delta_t", **FAST)
    ax = panel._legend_axes_lqr[1]          # the hitch angle's axes
    del moved[:]                            # (the first update may have placed it already)
    panel._clear_legends()
    assert moved == []                      # nothing under it: it stays
    # a moving artist under the legend: the hitch-angle line, pushed into its box
    legend = ax.get_legend()
    x0, y0 = ax.transData.inverted().transform(legend.get_window_extent().get_points().mean(axis=0))
    panel._gamma_line.set_data([x0, x0 + 1e-3], [y0, y0])
    panel._clear_legends()
    assert moved == [ax] and ax.get_legend() is not legend
    # a static artist under the (new) legend: noticed once the kept points are for another legend
    legend = ax.get_legend()
    x0, y0 = ax.transData.inverted().transform(legend.get_window_extent().get_points().mean(axis=0))
    panel._gamma_line.set_data([], [])
    ax.plot([x0, x0 + 1e-3], [y0, y0], color="k")
    ax.legend(loc=legend._loc, fontsize=8)  # same place, a new legend object
    panel._clear_legends()
    assert moved == [ax, ax]


def test_an_update_leaves_the_blas_threads_as_they_were(tuner):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    before = [lib["num_threads"] for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"]
    seen = []
    real = lqr.design

    def design(*a, **k):
        seen.append([lib["num_threads"] for lib in threadpoolctl.threadpool_info()
                     if lib["user_api"] == "blas"])
        return real(*a, **k)

    lqr_tuner.lqr.design, saved = design, real
    try:
        tuner.sliders["q1"].value = tuner.sliders["q1"].value * 10
    finally:
        lqr_tuner.lqr.design = saved
    assert seen and all(n == 1 for n in seen[0])           # one thread inside the update
    assert [lib["num_threads"] for lib in threadpoolctl.threadpool_info()
            if lib["user_api"] == "blas"] == before


def test_the_panel_png_holds_exactly_the_rendered_pixels(tuner):
    """The panel writes its PNG itself (zlib, no row filter): decoded, it is the canvas's RGB."""
    import io

    import PIL.Image

    from labkit.widgets.panel import png_bytes

    tuner.sliders["q3"].value = tuner.sliders["q3"].value * 10
    picture = PIL.Image.open(io.BytesIO(tuner.png()))
    assert picture.mode == "RGB" and picture.size == tuner._canvas.get_width_height()
    np.testing.assert_array_equal(np.asarray(picture),
                                  np.asarray(tuner._canvas.buffer_rgba())[..., :3])
    rng = np.random.default_rng(28)       # odd sizes and every byte value, alpha dropped
    rgba = rng.integers(0, 256, size=(7, 13, 4), dtype=np.uint8)
    decoded = np.asarray(PIL.Image.open(io.BytesIO(png_bytes(rgba))))
    np.testing.assert_array_equal(decoded, rgba[..., :3])
