"""Tests of labkit.plots.stability: the artists drawn match the data they were given."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import labkit  # noqa: E402
from labkit.plots import plot_damping, plot_damping_map, plot_locus  # noqa: E402
from labkit.plots.stability import mode_colors  # noqa: E402
from tests import reference  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    model, params = reference.model(), labkit.load_params()
    sweep = labkit.stability_sweep(model, params, np.linspace(1, 50, 100))
    return model, params, sweep


def test_plot_damping_draws_every_mode_and_the_critical_speed(setup):
    model, params, sweep = setup
    crit = labkit.critical_speed(model, params)
    fig, ax = plt.subplots()
    art = plot_damping(sweep, crit, ax=ax)
    assert len(art["modes"]) == 4
    for group in art["groups"]:  # each group drawn once, by its first mode, with its damping
        first, *hidden = (art["modes"][k] for k in group)
        np.testing.assert_array_equal(first.get_xdata(), sweep.speeds)
        for k in group:
            np.testing.assert_allclose(first.get_ydata(), sweep.damping[:, k], atol=1e-9)
        assert all(len(line.get_xdata()) == 0 for line in hidden)
    assert sorted(k for g in art["groups"] for k in g) == [0, 1, 2, 3]
    vline, text = art["critical"]
    assert vline.get_xdata()[0] == crit.vx
    assert f"{crit.vx:.1f}" in text.get_text() and "oscillatory" in text.get_text()
    assert "m/s" in ax.get_xlabel() and art["kmh_axis"].labkit_unit.get_text() == "km/h"
    assert ax.get_legend() is not None
    plt.close(fig)


def test_plot_damping_legend_names_modes_hidden_under_others(setup):
    """Modes 1 and 4, and 2 and 3, have the same ζ at every course speed: one entry each says so."""
    _, _, sweep = setup
    art = plot_damping(sweep)
    legend = [t.get_text() for t in art["modes"][0].axes.get_legend().get_texts()]
    assert len(legend) == 2, legend
    assert all(text.startswith("modes ") and "same ζ, one curve" in text for text in legend)
    named = sorted(int(n) for text in legend for n in text.split("(")[0][6:].split(","))
    assert named == [1, 2, 3, 4]
    for text in legend:  # the modes an entry names really coincide
        a, b = (int(n) - 1 for n in text.split("(")[0][6:].split(","))
        np.testing.assert_allclose(sweep.damping[:, a], sweep.damping[:, b], atol=1e-9)
    plt.close("all")


def test_mode_colours_do_not_depend_on_the_order_of_the_eigenvalues(setup):
    """The same sweep with its columns permuted gets every mode the same colour."""
    _, _, sweep = setup
    perm = [2, 0, 3, 1]
    shuffled = labkit.StabilitySweep(sweep.speeds, sweep.eigenvalues[:, perm], sweep.damping[:, perm])
    colors, again = mode_colors(sweep), mode_colors(shuffled)
    assert [colors[k] for k in perm] == again
    assert len(set(colors)) == 4
    # and each curve of the plot keeps its colour: compare (ζ curve, colour) of both plots
    drawn = [{(tuple(np.round(line.get_ydata(), 12)), line.get_color())
              for line in plot_damping(s)["modes"] if len(line.get_ydata())} for s in (sweep, shuffled)]
    assert drawn[0] == drawn[1] and len(drawn[0]) == 2
    assert {color for _, color in drawn[0]} == {"tab:blue", "tab:orange"}  # the first colours
    plt.close("all")


def test_plot_damping_without_ax_or_critical(setup):
    _, _, sweep = setup
    art = plot_damping(sweep)
    assert art["critical"] is None
    assert art["modes"][0].axes is not None
    plt.close("all")


def test_plot_locus_colours_by_speed(setup):
    _, _, sweep = setup
    fig, ax = plt.subplots()
    art = plot_locus(sweep, ax=ax)
    offsets = art["points"].get_offsets()
    assert offsets.shape == (400, 2)
    np.testing.assert_allclose(np.sort(offsets[:, 0]), np.sort(sweep.eigenvalues.real.ravel()))
    np.testing.assert_allclose(np.sort(art["points"].get_array()), np.sort(np.repeat(sweep.speeds, 4)))
    assert "speed" in art["colorbar"].ax.get_ylabel()
    plt.close(fig)


def test_plot_damping_map_marks_the_boundary(setup):
    model, params, _ = setup
    dmap = labkit.damping_map(model, params, np.linspace(5, 60, 40), "l2t", np.linspace(-0.5, 1.5, 21))
    fig, ax = plt.subplots()
    art = plot_damping_map(dmap, ax=ax)
    assert art["boundary"] is not None
    np.testing.assert_allclose(art["mesh"].get_array().reshape(dmap.min_damping.shape), dmap.min_damping)
    assert "l_{2,t}" in ax.get_ylabel()
    plt.close(fig)


def test_plot_locus_zooms_on_the_slow_modes(setup):
    _, _, sweep = setup
    fig, ax = plt.subplots()
    plot_locus(sweep, ax=ax, xlim=(-10, 2))
    assert ax.get_xlim() == (-10, 2)
    slow = sweep.eigenvalues[(sweep.eigenvalues.real >= -10)]
    assert ax.get_ylim()[1] >= np.abs(slow.imag).max()
    plt.close(fig)


# -- issue 26: panel titles stand clear of the km/h axis ----------------------------------------------


def test_panel_titles_stand_clear_of_the_kmh_axis(setup):
    """Notebook 04's two panels, each titled: after drawing, no title overlaps any text of the km/h
    axis (its numbers, its unit), and no axis label sits between a title and the numbers (the
    label stacked under the title read as one block with it); the unit is shown, in the figure."""
    model, params, _ = setup
    speeds = np.linspace(1, 50, 100)
    cases = {"CoM over the axle, $l_{2,t}$ = 0": params,
             "CoM 0.65 m ahead of the axle, $l_{2,t}$ = 0.65 m": params.with_trailer_com(0.65)}
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), sharey=True)
    arts = []
    for ax, (title, p) in zip(axes, cases.items(), strict=True):
        arts.append(plot_damping(labkit.stability_sweep(model, p, speeds), ax=ax))
        ax.set_title(title, fontsize=10)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    pad = 2.0 * fig.dpi / 72  # 2 pt of air at least
    for ax, art in zip(axes, arts, strict=True):
        kmh = art["kmh_axis"]
        title = ax.title.get_window_extent(renderer)
        numbers = [t.get_window_extent(renderer) for t in kmh.xaxis.get_ticklabels()
                   if t.get_visible() and t.get_text()]
        numbers = [b for b in numbers  # the ones drawn: ticks inside the axes' speed range
                   if ax.bbox.x0 - 1 <= 0.5 * (b.x0 + b.x1) <= ax.bbox.x1 + 1]
        unit = kmh.labkit_unit
        assert unit.get_visible() and unit.get_text() == "km/h"
        unit_box = unit.get_window_extent(renderer)
        assert numbers
        for box in [*numbers, unit_box]:
            assert not title.padded(pad).overlaps(box), (ax.get_title(), box)
        # the unit stands beside the numbers (same row, right of the last one), inside the figure
        assert unit_box.x0 >= max(b.x1 for b in numbers)
        assert abs(unit_box.y0 - min(b.y0 for b in numbers)) < 3 * pad
        assert fig.bbox.contains(unit_box.x1, unit_box.y1)
        # nothing of the km/h axis between the title and its numbers
        label = kmh.xaxis.label
        if label.get_visible() and label.get_text():
            box = label.get_window_extent(renderer)
            assert not (box.x1 > title.x0 and box.x0 < title.x1 and box.y0 >= max(b.y1 for b in numbers)), \
                f"an axis label ({label.get_text()!r}) sits under the title {ax.get_title()!r}"
    plt.close(fig)
