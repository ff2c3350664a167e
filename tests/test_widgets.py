"""labkit.widgets: the panels driven without a browser (set slider values, look at the state).

Every expected number comes from the numeric core called directly with the same parameters, so
the tests check that the panel shows exactly what the core says; the fixture fails a test on any
error raised inside a panel update (those would otherwise only land in widget state).
"""

from __future__ import annotations

import asyncio
import base64
import html

import ipywidgets
import matplotlib.pyplot as plt
import numpy as np
import pytest

import labkit
from labkit.widgets import TrailerExplorer, trailer_explorer


@pytest.fixture
def explorer(model, params):
    panel = TrailerExplorer(model, params)
    yield panel
    assert panel.errors == [], panel.errors  # an error inside a callback fails the test


def _classes(widget) -> set[str]:
    return set(widget._dom_classes)


def _find(root, css: str):
    """All widgets under ``root`` that carry the CSS class."""
    found, stack = [], [root]
    while stack:
        w = stack.pop()
        if css in _classes(w):
            found.append(w)
        stack.extend(getattr(w, "children", ()))
    return found


def _same(a, b) -> bool:
    """Two CriticalSpeed results (or None) are equal (its eigenvalue array defeats ``==``)."""
    if a is None or b is None:
        return a is b
    return (a.vx, a.kind, a.frequency_hz) == (b.vx, b.kind, b.frequency_hz) and \
        np.array_equal(a.eigenvalues, b.eigenvalues)


def _expected_readout(crit) -> str:
    return "stable up to 100 m/s" if crit is None else str(crit)


def _marked_expected(model, p, vx):
    A, _ = model.state_space(p, vx)
    return np.sort_complex(np.linalg.eigvals(A))


# ---------------------------------------------------------------------------------------------
# the contract with the browser test and the notebooks


def test_css_classes_and_slider_types(explorer):
    root = explorer.widget
    assert {"labkit-panel", "labkit-trailer-explorer"} <= _classes(root)
    assert set(explorer.sliders) == {"l2t", "trailer_scale", "vx"}
    for key, slider in explorer.sliders.items():
        assert _find(root, f"labkit-slider-{key}") == [slider]
    assert isinstance(explorer.sliders["l2t"], ipywidgets.FloatSlider)
    assert isinstance(explorer.sliders["vx"], ipywidgets.FloatSlider)
    assert isinstance(explorer.sliders["trailer_scale"], ipywidgets.FloatLogSlider)
    (readout,) = _find(root, "labkit-readout")
    (figure,) = _find(root, "labkit-figure")
    (error,) = _find(root, "labkit-error")
    assert isinstance(readout, ipywidgets.HTML) and isinstance(error, ipywidgets.HTML)
    assert isinstance(figure, ipywidgets.Image) and bytes(figure.value).startswith(b"\x89PNG")
    assert readout.value == html.escape(explorer.readout) and error.value == ""


def test_initial_state_is_the_core_at_the_given_parameters(explorer, model, params):
    crit = labkit.critical_speed(model, params)
    assert explorer.params == params
    assert _same(explorer.critical, crit)
    assert explorer.readout == str(crit) == "31.89 m/s (114.8 km/h), oscillatory at 0.40 Hz"
    np.testing.assert_allclose(explorer.marked, _marked_expected(model, params, 25.0),
                               rtol=1e-12)  # the same matrices, only the solver path differs


def test_l2t_and_trailer_scale_recompute_everything_as_the_core_says(explorer, model, params):
    explorer.sliders["l2t"].value = 0.5
    explorer.sliders["trailer_scale"].value = 2.0
    p = params.with_trailer_com(0.5).scale_trailer(2.0)
    assert explorer.params == p
    crit = labkit.critical_speed(model, p)
    assert _same(explorer.critical, crit) and crit.kind == "divergent"
    assert explorer.readout == str(crit)
    sweep = labkit.stability_sweep(model, p, explorer.sweep.speeds)
    drawn = explorer.sweep
    np.testing.assert_allclose(drawn.eigenvalues, sweep.eigenvalues, atol=1e-12)
    curves = [line.get_ydata() for line in explorer._modes if np.isfinite(line.get_ydata()).all()]
    for k in range(4):  # every mode's damping is drawn (by itself or by its pair)
        assert any(np.allclose(c, drawn.damping[:, k], atol=1e-12) for c in curves), k
    for line in explorer._modes:
        np.testing.assert_array_equal(line.get_xdata(), sweep.speeds)
    offsets = explorer._locus.get_offsets()  # the locus drawn
    np.testing.assert_allclose(offsets[:, 0] + 1j * offsets[:, 1], drawn.eigenvalues.ravel(),
                               atol=1e-9)
    assert explorer._crit_line.get_xdata()[0] == crit.vx
    marks = explorer._marks.get_offsets()
    np.testing.assert_allclose(marks[:, 0] + 1j * marks[:, 1], _marked_expected(model, p, 25.0),
                               rtol=1e-12, atol=1e-12)


def test_vx_slider_only_re_marks_the_eigenvalues(explorer, model, params, monkeypatch):
    calls = []
    real = trailer_explorer.critical_speed
    monkeypatch.setattr(trailer_explorer, "critical_speed", lambda *a, **k: calls.append(a) or real(*a, **k))
    before = [line.get_ydata().copy() for line in explorer._modes]
    renders = explorer.renders
    explorer.sliders["vx"].value = 40.0
    assert calls == [] and explorer.renders == renders + 1
    for line, old in zip(explorer._modes, before, strict=True):
        np.testing.assert_array_equal(line.get_ydata(), old)
    expected = _marked_expected(model, params, 40.0)
    np.testing.assert_allclose(explorer.marked, expected, rtol=1e-12)
    marks = explorer._marks.get_offsets()
    np.testing.assert_allclose(marks[:, 0] + 1j * marks[:, 1], expected, rtol=1e-12)
    dots = explorer._vx_dots.get_offsets()
    assert np.all(dots[:, 0] == 40.0)
    np.testing.assert_allclose(np.sort(dots[:, 1]), np.sort(labkit.damping_ratio(expected)))
    explorer.sliders["l2t"].value = 0.3
    assert len(calls) == 1  # a parameter slider does recompute the critical speed


def test_readout_names_stable_divergent_and_oscillatory(explorer, model, params):
    explorer.sliders["l2t"].value = 0.5
    explorer.sliders["trailer_scale"].value = 0.25
    assert explorer.critical is None and explorer.readout == "stable up to 100 m/s"
    assert np.isnan(explorer._crit_line.get_xdata()[0])  # no critical-speed line drawn
    explorer.sliders["trailer_scale"].value = 1.0
    assert explorer.readout.endswith("divergent") and explorer.critical.frequency_hz is None
    explorer.sliders["l2t"].value = -0.5
    assert "oscillatory at" in explorer.readout
    assert explorer.readout == _expected_readout(
        labkit.critical_speed(model, params.with_trailer_com(-0.5)))


def test_the_picture_changes_with_the_sliders(explorer):
    first = explorer.png()
    explorer.sliders["vx"].value = 45.0
    second = explorer.png()
    explorer.sliders["vx"].value = 25.0
    assert first != second and explorer.png() == first  # same state, same pixels (blitting)


def test_values_set_from_code_are_clamped_or_refused_with_a_note(explorer):
    l2t = explorer.sliders["l2t"]
    for bad in ("abc", None, float("nan"), True, [1.0]):
        l2t.value = bad
        assert l2t.value == 0.0
    assert len(explorer.notices) == 5 and "not a number" in explorer.notices[0]
    assert "not a finite number" in explorer.notices[2]
    (notice,) = _find(explorer.widget, "labkit-notice")
    assert "l2t" in notice.value
    l2t.value = 9.0
    assert l2t.value == l2t.max and "outside the slider's range" in explorer.notices[-1]
    assert explorer.params.l2t == l2t.max
    explorer.sliders["trailer_scale"].value = 100.0
    assert explorer.sliders["trailer_scale"].value == 4.0
    l2t.value = 0.5  # a good value clears the note
    assert notice.value == ""


def test_values_given_to_the_constructor_that_are_clamped_get_a_note(model, params):
    panel = TrailerExplorer(model, params, vx=100.0)
    assert panel.sliders["vx"].value == 80.0
    assert panel.notices == ["vx [m/s]: 100 is outside the slider's range 1 … 80; set to 80"]
    (notice,) = _find(panel.widget, "labkit-notice")
    assert "100 is outside" in notice.value
    panel = TrailerExplorer(model, params.with_trailer_com(1.9), l2t_range=(-1.0, 1.0))
    assert panel.sliders["l2t"].value == 1.0 and "1.9 is outside" in panel.notices[0]
    assert TrailerExplorer(model, params).notices == []


def test_a_mode_keeps_its_colour_and_a_pair_is_one_curve_as_the_sliders_move(explorer):
    """Across a sweep of l2t the line of each colour continues its own curve of the step before
    (it is nearer to it than to any other colour's curve), and each visible curve is one colour."""
    colors = [line.get_color() for line in explorer._modes]
    assert len(set(colors)) == 4
    before = {c: line.get_ydata().copy() for c, line in zip(colors, explorer._modes, strict=True)}
    for l2t in np.arange(-1.0, 2.01, 0.1):
        explorer.sliders["l2t"].value = float(l2t)
        assert [line.get_color() for line in explorer._modes] == colors
        now = {c: line.get_ydata().copy() for c, line in zip(colors, explorer._modes, strict=True)}
        shown = [c for c in colors if np.isfinite(now[c]).all() and np.isfinite(before[c]).all()]
        for c in shown:
            dist = {o: np.abs(now[c] - before[o]).mean() for o in shown}  # over the whole curve
            assert min(dist, key=dist.get) == c or dist[c] <= min(dist.values()) + 1e-9, (l2t, c, dist)
        visible = [now[c] for c in colors if np.isfinite(now[c]).all()]
        for i, a in enumerate(visible):  # no two drawn lines lie on top of each other
            assert all(not np.allclose(a, b, atol=1e-9) for b in visible[i + 1:]), l2t
        before = now


def test_the_picture_is_shown_at_the_size_it_is_rendered(model, params):
    panel = TrailerExplorer(model, params)
    (image,) = _find(panel.widget, "labkit-figure")
    width, height = panel.figure.canvas.get_width_height()
    assert width >= 900  # the figure inch is a CSS inch at the default resolution
    assert image.layout.width == f"{width}px" and image.layout.max_width == "100%"
    sharp = TrailerExplorer(model, params, pixel_ratio=2.0)
    w2, _ = sharp.figure.canvas.get_width_height()
    (image2,) = _find(sharp.widget, "labkit-figure")
    assert w2 == 2 * width and image2.layout.width == f"{width}px"  # twice the pixels, same size
    with pytest.raises(ValueError, match="pixel_ratio"):
        TrailerExplorer(model, params, pixel_ratio=0)


def test_a_pending_update_shows_updating_until_it_is_drawn(explorer):
    (status,) = _find(explorer.widget, "labkit-status")

    async def move():
        explorer.sliders["l2t"].value = 0.3
        seen = (explorer.updating, "updating…" in status.value,
                "labkit-updating" in _classes(explorer.widget))
        await asyncio.sleep(0.3)
        return seen

    assert asyncio.run(move()) == (True, True, True)
    assert not explorer.updating and "updating…" not in status.value
    assert "labkit-updating" not in _classes(explorer.widget)
    explorer.sliders["l2t"].value = 0.4  # outside an event loop: drawn at once, never pending
    assert not explorer.updating


def error_is_shown_and_kept(panel, monkeypatch, core, name: str, error: Exception, key: str,
                            moves: tuple[float, float]) -> None:
    """Break ``core.name`` (it raises ``error``) and move slider ``key`` to ``moves[0]``: the
    error is shown in the error box, naming the slider, and kept in ``panel.errors``; mend it and
    move to ``moves[1]``: the box is empty again."""
    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(core, name, broken)
    panel.sliders[key].value = moves[0]  # must not raise
    (box,) = _find(panel.widget, "labkit-error")
    assert panel.errors and f"{type(error).__name__}: {error}" in panel.errors[0]
    assert f"{key} changed" in box.value
    monkeypatch.undo()
    panel.sliders[key].value = moves[1]
    assert box.value == ""  # fine again
    panel.errors.clear()  # expected here; the fixture checks for any other


def test_an_error_inside_an_update_is_shown_and_kept(explorer, monkeypatch):
    error_is_shown_and_kept(explorer, monkeypatch, trailer_explorer, "critical_speed",
                            RuntimeError("core exploded"), "l2t", (0.4, 0.45))


def display_gives_the_widget_and_a_static_picture(panel, text: str) -> None:
    """Displaying ``panel`` gives the widget view, its PNG and a text starting with ``text``."""
    bundle = panel._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert base64.b64decode(bundle["image/png"]) == panel.png()
    assert bundle["text/plain"].startswith(text)


def test_display_gives_the_widget_and_a_static_picture(explorer):
    display_gives_the_widget_and_a_static_picture(explorer, "TrailerExplorer(l2t=0, trailer_scale=1, vx=25)")


def test_the_figure_does_not_go_through_pyplot(model, params):
    before = plt.get_fignums()
    panel = TrailerExplorer(model, params)
    assert plt.get_fignums() == before
    assert type(panel.figure).__name__ == "Figure" and panel.figure.canvas.get_renderer()


def test_bad_arguments_are_named(model, params):
    with pytest.raises(TypeError, match="model must be a labkit.LinearModel"):
        TrailerExplorer("model", params)
    with pytest.raises(TypeError, match="params must be labkit.Params"):
        TrailerExplorer(model, params.to_dict())


# ---------------------------------------------------------------------------------------------
# coalescing inside a running event loop (as in a kernel)


def test_a_drag_inside_an_event_loop_is_drawn_once_with_the_last_value(explorer, model, params):
    async def drag():
        renders = explorer.renders
        for v in np.linspace(0.05, 0.6, 12):  # twelve changes faster than the delay
            explorer.sliders["l2t"].value = float(v)
        assert explorer.renders == renders  # nothing drawn yet: the update is scheduled
        await asyncio.sleep(0.3)
        return explorer.renders - renders

    assert asyncio.run(drag()) == 1
    assert _same(explorer._critical, labkit.critical_speed(model, params.with_trailer_com(0.6)))


def test_reading_the_state_during_a_drag_settles_it_without_a_second_draw(explorer, model, params):
    async def drag():
        renders = explorer.renders
        explorer.sliders["vx"].value = 30.0
        explorer.sliders["vx"].value = 35.0
        marked = explorer.marked  # reading the state settles it now
        after_read = explorer.renders - renders
        await asyncio.sleep(0.2)
        return after_read, explorer.renders - renders, marked

    after_read, total, marked = asyncio.run(drag())
    assert after_read == 1 and total == 1
    np.testing.assert_allclose(marked, _marked_expected(model, params, 35.0), rtol=1e-12)
    assert explorer._vx_line.get_xdata()[0] == 35.0


def test_blitted_layers_give_the_same_picture_as_a_full_redraw(explorer):
    explorer.sliders["l2t"].value = 0.5
    explorer.sliders["vx"].value = 41.0  # redraws only the top layer over the cached sweep
    blitted = explorer.png()
    explorer._redraw_background()  # force the whole figure to be drawn again
    explorer._pending.add("l2t")
    explorer.settle()
    assert explorer.png() == blitted


# -- issue 24: every numeric constructor argument is checked before any work ---------------------


@pytest.mark.parametrize("kw, words", [
    (dict(dpi=0), r"TrailerExplorer: dpi must be at least 20 and at most 400 dots per inch, got 0"),
    (dict(dpi=-5), "TrailerExplorer: dpi must be at least 20"),
    (dict(dpi=float("nan")), "TrailerExplorer: dpi must be finite, got nan"),
    (dict(dpi="96"), "TrailerExplorer: dpi must be a real number"),
    (dict(pixel_ratio=0), "TrailerExplorer: pixel_ratio must be at least 0.5"),
    (dict(delay=-1), "TrailerExplorer: delay must be at least 0 and at most 5 s, got -1"),
    (dict(dpi=400, pixel_ratio=4), r"renders 1600 dots per inch .* more than the 800 allowed "
                                   r"\(labkit.widgets.panel.MAX_RENDER_DPI\)"),
    (dict(speeds=np.linspace(1, 80, 100_000)), r"speeds holds 100000 speeds.*5000 allowed "
                                                r"\(labkit.widgets.panel.MAX_PANEL_SPEEDS\)"),
    (dict(v_max=-1), "v_max must be a positive, finite speed"),
])
def test_bad_numbers_are_refused_before_any_work(model, params, monkeypatch, kw, words):
    monkeypatch.setattr(trailer_explorer, "stability_sweep", lambda *a: pytest.fail("work started"))
    with pytest.raises(ValueError, match=words):
        TrailerExplorer(model, params, **kw)


def test_numpy_numbers_are_numbers_for_the_display(model, params):
    panel = TrailerExplorer(model, params, dpi=np.float32(48), pixel_ratio=np.int64(2), delay=0)
    assert panel.figure.get_dpi() == 96.0 and panel.errors == []


# -- issue 26: the explorer's damping curves have a legend --------------------------------------------


@pytest.mark.parametrize("moves", [{}, {"l2t": 0.6}, {"l2t": 0.6, "trailer_scale": 2.0}])
def test_explorer_legend_names_each_curve_shown(model, params, moves):
    """One entry per curve drawn, named as notebook 04's static plot names it (the modes of the
    current sweep, "same ζ, one curve" for coinciding ones), on the very line it names, and placed
    where it hides no curve when there is such a place."""
    from labkit.plots.legend import LOCATIONS, legend_covers
    from labkit.plots.stability import coinciding_modes, mode_name

    panel = TrailerExplorer(model, params)
    for key, value in moves.items():
        panel.sliders[key].value = value
    sweep = panel.sweep
    legend = panel._legend
    assert legend is not None and legend.axes is panel._modes[0].axes
    texts = [t.get_text() for t in legend.get_texts()]
    groups = coinciding_modes(sweep.damping)
    assert sorted(texts) == sorted(mode_name(g) for g in groups)
    by_name = {mode_name(g): g for g in groups}
    for handle, text in zip(legend.legend_handles, texts, strict=True):
        line = next(l for l in panel._modes if l.get_color() == handle.get_color()
                    and len(l.get_xdata()) and np.isfinite(l.get_ydata()).all())
        np.testing.assert_allclose(line.get_ydata(), sweep.damping[:, by_name[text][0]], atol=1e-9)
    assert panel.errors == []
    # it is drawn: the panel's picture changes where the legend is when the legend is hidden
    png = panel.png()
    legend.set_visible(False)
    panel._touch(0)
    panel._render()
    assert panel.png() != png
    # it hides no curve, unless every place inside would (a divergent case fills the axes: ζ = 1
    # along the top, −1 along the bottom, the jump between them, the oscillatory curve)
    ax = legend.axes
    if legend_covers(legend.get_window_extent(), ax):
        handles, labels = legend.legend_handles, texts
        for loc in LOCATIONS:
            trial = ax.legend(handles, labels, loc=loc, fontsize=8)
            assert legend_covers(trial.get_window_extent(), ax), f"{loc} was free"
