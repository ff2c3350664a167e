"""Tests of labkit.plots.animation: a camera that keeps the car–trailer in view, cheap sharp frames."""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import PIL.Image  # noqa: E402
import pytest  # noqa: E402
from matplotlib.path import Path  # noqa: E402

import labkit  # noqa: E402
import labkit.plots as lp  # noqa: E402
from labkit.plots.simulation import CAR_COLOR, TRAILER_COLOR  # noqa: E402
from labkit.simulation import course_sine_steer, simulate  # noqa: E402
from tests import reference  # noqa: E402


@pytest.fixture(scope="module")
def snaking(params):
    """Notebook 03's run: 2 m/s above the critical speed, the trailer swings the most."""
    crit = labkit.critical_speed(reference.model(), params)
    return simulate(params, crit.vx + 2.0, 20.0, delta_f=course_sine_steer)


@pytest.fixture(scope="module")
def diverging(params):
    """Notebook 04's run: l2t = 0.5 m, 3 m/s above its divergent critical speed; the combination
    turns away and ends ~150 m to the side of where it started."""
    moved = params.with_trailer_com(0.5)
    crit = labkit.critical_speed(reference.model(), moved)
    return simulate(moved, crit.vx + 3.0, 20.0, delta_f=course_sine_steer)


@pytest.fixture(scope="module")
def jackknife(params):
    return simulate(params.with_trailer_com(-1.5), 35.0, 20.0, Gamma0=0.05)


def _inside(anim, k) -> bool:
    """Both bodies (every corner) inside the axes limits at output index k."""
    anim.draw_frame(k)
    (x0, x1), (y0, y1) = anim.ax.get_xlim(), anim.ax.get_ylim()
    corners = np.vstack([anim._car_patch.get_xy(), anim._trailer_patch.get_xy()])
    return bool(np.all((corners[:, 0] > x0) & (corners[:, 0] < x1) &
                       (corners[:, 1] > y0) & (corners[:, 1] < y1)))


def test_the_diverging_run_of_notebook_04_has_both_bodies_in_every_frame(diverging):
    assert abs(diverging.Y[-1]) > 100.0  # the run this test is about: far from its start
    anim = lp.animate_top_view(diverging, speedup=4.0)
    assert all(_inside(anim, int(k)) for k in anim.frame_indices)
    # true scale at the start, zoomed out once the turned combination no longer fits
    zoom = anim.zoom[anim.frame_indices]
    assert zoom[0] == 1.0 and zoom[-1] > 1.0 and np.all(np.diff(zoom) >= 0)
    assert "zoomed out" in anim.draw_frame(anim.frame_indices[-1])[-1].get_text()


@pytest.mark.parametrize("name", ["snaking", "jackknife"])
def test_other_runs_keep_both_bodies_in_view_too(name, request):
    run = request.getfixturevalue(name)
    anim = lp.animate_top_view(run, fps=5)
    assert all(_inside(anim, int(k)) for k in anim.frame_indices)


def test_the_pictures_of_the_frames_show_both_bodies(diverging, params):
    """Decode every stored frame: each has about as many car- and trailer-coloured pixels as
    the bodies' areas at the frame's zoom (paths and the drawbar cover a few of them)."""
    anim = lp.animate_top_view(diverging, speedup=4.0)
    frames = anim.frames_png()
    assert len(frames) == len(anim.frame_indices)
    bg = np.array(mcolors.to_rgb(anim.ax.get_facecolor()))
    width = anim.ax.get_window_extent().width
    px_per_m = width / np.diff(anim.ax.get_xlim())[0]
    for k, png in zip(anim.frame_indices[::5], frames[::5], strict=True):
        rgb = np.asarray(PIL.Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255
        anim.draw_frame(int(k))
        for patch, color in ((anim._car_patch, CAR_COLOR), (anim._trailer_patch, TRAILER_COLOR)):
            fill = 0.75 * np.array(mcolors.to_rgb(color)) + 0.25 * bg  # alpha 0.75 over the road
            count = np.count_nonzero(np.abs(rgb - fill).max(axis=2) < 0.03)
            xy = patch.get_xy()[:4]
            area = 0.5 * abs(np.dot(xy[:, 0], np.roll(xy[:, 1], 1)) - np.dot(xy[:, 1], np.roll(xy[:, 0], 1)))
            assert count > 0.8 * area * px_per_m**2, (k, color, count, area * px_per_m**2)


def test_the_view_is_at_true_scale_and_frames_are_900_pixels_wide(snaking):
    anim = lp.animate_top_view(snaking)
    width, height = anim.figure.get_size_inches() * anim.figure.dpi
    assert width >= 900 and height >= 300                 # large enough to watch the swing
    anim.figure.canvas.draw()  # apply the aspect
    bbox = anim.ax.get_window_extent()
    (x0, x1), (y0, y1) = anim.ax.get_xlim(), anim.ax.get_ylim()
    assert bbox.width / (x1 - x0) == pytest.approx(bbox.height / (y1 - y0), rel=0.02)
    png = PIL.Image.open(io.BytesIO(anim.frames_png()[0]))
    assert png.size == (round(width), round(height))


def test_the_animation_is_small_has_a_clock_and_opens_no_pyplot_figure(snaking):
    anim = lp.animate_top_view(snaking)
    html = anim.to_jshtml()
    assert len(html.encode()) <= 2 * 1024**2             # stored in an executed notebook
    assert 'class="animation"' in html and html.count("data:image/png;base64,") == len(anim.frame_indices)
    assert anim._repr_html_().count("<img") == 1
    frames = anim.frame_indices
    assert len(frames) > 50
    clock = anim.draw_frame(frames[20])[-1]
    assert clock.get_text().startswith(f"t = {snaking.t[frames[20]]:5.2f} s")
    assert not plt.get_fignums()                          # no duplicate still image in a notebook


def test_the_clock_is_written_into_the_frames(snaking):
    """Pillow writes the clock text: frames with different times differ in the clock's band."""
    anim = lp.animate_top_view(snaking)
    a, b = (np.asarray(PIL.Image.open(io.BytesIO(f)).convert("L")) for f in anim.frames_png()[10:12])
    band = slice(round(a.shape[0] * (1 - anim.ax.get_position().y0)), None)  # below the axes
    left = slice(0, a.shape[1] // 2)
    assert (a[band, left] < 100).sum() > 100               # dark text pixels are there
    assert np.any(a[band, left] != b[band, left])


def test_lane_markings_are_spaced_so_they_never_seem_to_run_backwards(snaking):
    anim = lp.animate_top_view(snaking, speedup=2.0, fps=10)
    step = snaking.vx.max() * 2.0 / 10                    # road driven between two frames [m]
    assert anim._period >= 2.5 * step


def test_the_animation_of_a_jackknife_ends_at_the_stop(jackknife):
    anim = lp.animate_top_view(jackknife, fps=5)
    frames = anim.frame_indices
    assert frames[-1] == len(jackknife.t) - 1
    text = anim.draw_frame(frames[-1])[-1].get_text()
    assert f"{math.degrees(jackknife.Gamma[-1]):+.1f}" in text
    assert len(anim.to_jshtml()) < len(lp.animate_top_view(jackknife, fps=10).to_jshtml())


def test_bad_arguments_are_named(snaking):
    with pytest.raises(ValueError, match="animate_top_view: fps must be positive, got 0"):
        lp.animate_top_view(snaking, fps=0)
    with pytest.raises(ValueError, match="fps must be a positive number.*True/False"):
        lp.animate_top_view(snaking, fps=True)
    with pytest.raises(TypeError, match="SimulationResult"):
        lp.animate_top_view([snaking])


def test_a_rendered_outline_is_where_the_geometry_says(diverging):
    """The car's polygon in view coordinates is the ground outline shifted and scaled."""
    anim = lp.animate_top_view(diverging, speedup=4.0)
    k = int(anim.frame_indices[-1])
    anim.draw_frame(k)
    from labkit.plots.simulation import outline_points

    ground = outline_points(diverging, k)["car"]
    view = anim._car_patch.get_xy()[:4]
    centre = ground.mean(axis=0) - view.mean(axis=0) * anim.zoom[k]
    assert np.allclose(view * anim.zoom[k] + centre, ground)
    assert Path(view).contains_point(view.mean(axis=0))


# -- issue 26: a real click on ▶ starts the animation in JupyterLab -----------------------------------


def test_presses_on_the_player_stay_with_the_player(params):
    """The player's HTML keeps mouse presses from reaching JupyterLab's cell handling (which could
    move the ▶ between press and release, so the click never fired): a script after the player
    stops mousedown and pointerdown at the player of the same id, after its buttons."""
    import re

    run = simulate(params, 20.0, 1.0)
    html = lp.animate_top_view(run, fps=5).to_jshtml()
    (anim_id,) = set(re.findall(r'id="_anim_img([0-9a-f]+)"', html))
    assert f'onclick="anim{anim_id}.play_animation()"' in html  # matplotlib's player, as before
    tail = html[html.index('title="Play"'):]
    keep = tail[tail.index('getElementById("_anim_img'):]
    assert keep.startswith(f'getElementById("_anim_img{anim_id}")')
    assert 'closest(".animation")' in keep
    for event in ("mousedown", "pointerdown"):
        assert f'"{event}"' in keep
    assert "stopPropagation()" in keep and "preventDefault" not in keep  # the click itself goes on


def test_the_player_id_comes_from_the_frames_and_the_count_not_chance(params, monkeypatch):
    """A notebook run twice from a fresh kernel gives the same player HTML (graded copies and
    feedback of two runs compare equal); two players on one page never share an id."""
    import itertools
    import re

    from labkit.plots import animation

    def player_ids(run, fps):
        html = lp.animate_top_view(run, fps=fps).to_jshtml()
        return set(re.findall(r'id="_anim_img([0-9a-f]+)"', html))

    short, longer = simulate(params, 20.0, 0.6), simulate(params, 20.0, 1.0)
    monkeypatch.setattr(animation, "_SHOWN", itertools.count())
    first = [player_ids(short, 5), player_ids(short, 5), player_ids(longer, 5)]
    monkeypatch.setattr(animation, "_SHOWN", itertools.count())  # a fresh kernel
    again = [player_ids(short, 5), player_ids(short, 5), player_ids(longer, 5)]
    assert first == again
    ids = [i for (i,) in first]
    assert len(set(ids)) == 3  # the same run shown twice, and another run: three ids
    assert ids[0][:20] == ids[1][:20] != ids[2][:20]  # the frames' part
