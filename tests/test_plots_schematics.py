"""Tests for labkit.plots.schematics: the figures run, draw where asked and show the notation.

The required labels are taken from ``labkit.symbols`` (each symbol's LaTeX name), so a label that
drifts from the notation of the equations fails here.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402
from matplotlib.path import Path  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from labkit import symbols as S  # noqa: E402
from labkit.plots import car_schematic, hitch_schematic, trailer_schematic  # noqa: E402

# every symbol that the equations of Tasks 1-3 take from each picture
REQUIRED = {
    car_schematic: [S.Fyf, S.Fyr, S.Fyhc, S.DeltaM, S.delta_f, S.alpha_f, S.alpha_r, S.vx, S.vyc,
                    S.Ozc, S.l1c, S.l2c, S.l3c],
    trailer_schematic: [S.Fyt, S.Fyht, S.delta_t, S.alpha_t, S.vx, S.vyt, S.Ozt, S.l1t, S.l2t],
    hitch_schematic: [S.Gamma, S.Ozc, S.Ozt, S.dGamma],
}
EXTRA = {  # labels with no sympy symbol of their own
    car_schematic: ["$x$", "$y$"],
    trailer_schematic: ["$x_t$", "$y_t$"],
    hitch_schematic: [r"$\psi_c$", r"$\psi_t$", "$X$", r"\Gamma = \psi_t - \psi_c"],
}
FUNCTIONS = list(REQUIRED)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _artists(result: dict) -> list[Artist]:
    return [artist for group in result.values() for artist in group]


def _texts(ax) -> list[str]:
    return [t.get_text() for t in ax.findobj(Text)]


def _ends(arrow) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start, a middle point of the shaft and the tip of a FancyArrowPatch, in data coordinates.

    Its path is the shaft (first sub-path) followed by the ``-|>`` head drawn as side, tip, side.
    """
    path = arrow.get_path()
    head = np.flatnonzero(path.codes == Path.MOVETO)[1]
    return path.vertices[0], path.vertices[head // 2], path.vertices[head + 1]


@pytest.mark.parametrize("draw", FUNCTIONS, ids=lambda f: f.__name__)
def test_runs_without_ax_and_returns_artists(draw):
    result = draw()
    assert isinstance(result, dict) and result
    artists = _artists(result)
    assert artists and all(isinstance(a, Artist) for a in artists)
    ax = artists[0].axes
    assert all(a.axes is ax for a in artists)
    assert tuple(ax.figure.get_size_inches()) == pytest.approx((9, 4))
    assert not ax.axison and ax.get_aspect() == 1.0


@pytest.mark.parametrize("draw", FUNCTIONS, ids=lambda f: f.__name__)
def test_draws_on_the_given_ax(draw):
    fig, (other, ax) = plt.subplots(1, 2)
    result = draw(ax)
    assert len(fig.axes) == 2
    assert all(a.axes is ax for a in _artists(result))
    assert not other.patches and not other.texts and not other.lines
    assert ax.patches and ax.texts


@pytest.mark.parametrize("draw", FUNCTIONS, ids=lambda f: f.__name__)
def test_every_symbol_of_the_equations_is_labelled(draw):
    texts = _texts(_artists(draw())[0].axes)
    names = [symbol.name for symbol in REQUIRED[draw]] + EXTRA[draw]
    missing = [name for name in names if not any(name in t for t in texts)]
    assert not missing, f"{draw.__name__} lacks labels {missing}; it has {texts}"


@pytest.mark.parametrize("draw", FUNCTIONS, ids=lambda f: f.__name__)
def test_labels_are_valid_mathtext_and_do_not_overlap(draw):
    ax = _artists(draw())[0].axes
    fig = ax.figure
    fig.canvas.draw()  # raises on a malformed mathtext label
    renderer = fig.canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in ax.texts if t.get_text()]
    clashes = [(a, b) for i, (a, box_a) in enumerate(boxes) for b, box_b in boxes[i + 1:]
               if box_a.overlaps(box_b)]
    assert not clashes, clashes


def test_forces_point_to_the_left():
    """Lateral forces are drawn in their positive direction, +y (the front one normal to the wheel)."""
    for draw, keys in ((car_schematic, ("Fyr", "Fyhc", "Fyf")), (trailer_schematic, ("Fyt", "Fyht"))):
        result = draw()
        for key in keys:
            (x0, y0), _, (x1, y1) = _ends(result[key][0])
            assert y1 - y0 > 0.5, key
    (x0, _), _, (x1, _) = _ends(car_schematic()["Fyf"][0])
    assert x1 < x0  # tilted back by delta_f, i.e. perpendicular to the steered wheel


@pytest.mark.parametrize(("draw", "keys"), [
    (car_schematic, ["Ozc", "DeltaM", "delta_f", "alpha_f", "alpha_r"]),
    (trailer_schematic, ["Ozt", "delta_t", "alpha_t"]),
    (hitch_schematic, ["Gamma", "psi_c", "psi_t", "Ozc", "Ozt"]),
], ids=["car", "trailer", "hitch"])
def test_angles_and_rates_are_drawn_counter_clockwise(draw, keys):
    """Every arc of an angle, a rate or the moment turns counter-clockwise (its positive sense)."""
    result = draw()
    for key in keys:
        start, middle, tip = _ends(result[key][0])
        (a, b), (c, d) = middle - start, tip - middle
        assert a * d - b * c > 0, key  # start -> middle -> tip turns left


def test_hitch_angle_runs_from_the_car_heading_to_the_trailer_heading():
    """Gamma's arc starts on the car's heading and ends on the trailer's (hitch at the origin)."""
    result = hitch_schematic()
    start, _, tip = _ends(result["Gamma"][0])
    arc = np.degrees([np.arctan2(start[1], start[0]), np.arctan2(tip[1], tip[0])])
    psi_c, psi_t = (np.degrees(np.arctan2(*(tip - start)[::-1]))
                    for start, _, tip in (_ends(result[k][0]) for k in ("x_c", "x_t")))
    assert psi_t > psi_c  # trailer turned counter-clockwise relative to the car: Gamma > 0
    # 1.5°: the head of a curved arrow is laid along its last chord, so its tip falls ~1° short
    assert arc == pytest.approx([psi_c, psi_t], abs=1.5)
