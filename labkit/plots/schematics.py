r"""Schematic top views of the car, the trailer and the hitch, for deriving the equations of motion.

Every quantity in the equations of Tasks 1–3 is drawn in its *positive* direction: lateral forces
and velocities to the left (:math:`+y`), yaw rates, moments and angles counter-clockwise seen from
above, and the hitch angle :math:`\Gamma = \psi_t - \psi_c`.  Colours are fixed across the three
pictures: forces and the moment red, velocities and rates blue, lengths grey, angles green.

The car is drawn to the scale of Table 1; the trailer is shortened and its CoM is drawn ahead of
the axle (:math:`l_{2,t} > 0`) so that every length is visible; angles are exaggerated.

Each function takes ``ax=None`` (a new 9 × 4 inch figure is made if it is ``None``), never calls
``plt.show()`` and returns a dict from a quantity's code name to the artists that draw it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.patches import Circle, FancyArrowPatch, Polygon, Wedge
from matplotlib.path import Path

from ._arguments import AXES, AXES_OR_GRID, checked, each, kind  # noqa: F401
from ._figure import subplots

__all__ = ["car_schematic", "trailer_schematic", "hitch_schematic"]

FORCE, VELOCITY, LENGTH, ANGLE, BODY = "#c62828", "#1565c0", "0.45", "#2e7d32", "0.15"
FONTSIZE = 12

# drawing geometry in metres; the car's lengths are those of Table 1
_CAR = {"l1c": 1.5, "l2c": 1.7, "l3c": 2.9, "front": 2.35, "rear": 2.4, "half_width": 0.88}
_TRAILER = {"l1t": 3.6, "l2t": 1.7, "front": 2.5, "rear": 2.5, "half_width": 1.0}
_WHEEL = (0.66, 0.24)  # length, width

Artists = dict[str, list[Artist]]
Point = Sequence[float]

_DRAWING_DOC = """
    Parameters
    ----------
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new 9 × 4 inch figure is created when ``None``.

    Returns
    -------
    dict of str to list of matplotlib.artist.Artist
        The artists of each drawn quantity, keyed by its code name (``"{0}"``, ``"{1}"``, ...).
"""


def _drawing_doc(*keys: str) -> Callable[[Callable], Callable]:
    """Append the Parameters and Returns every schematic shares, with two of its own keys."""
    def add(func: Callable) -> Callable:
        if func.__doc__ is not None:   # None under python -OO
            func.__doc__ = func.__doc__.rstrip() + "\n" + _DRAWING_DOC.format(*keys)
        return func
    return add


@_drawing_doc("Fyf", "l1c")
@checked(ax=AXES)
def car_schematic(ax: Axes | None = None) -> Artists:
    r"""Draw the single-track car from above with every quantity of Task 1 and its slip angles.

    Shows the body, CoM, steered front wheel (:math:`\delta_f`), rear wheel, hitch, the lengths
    :math:`l_{1,c}, l_{2,c}, l_{3,c}`, the CoM velocities :math:`v_x, v_{y,c}`, the yaw rate
    :math:`\Omega_{z,c}`, the axle forces :math:`F_{y,f}` (normal to the front wheel) and
    :math:`F_{y,r}`, the hitch force :math:`F_{y,hc}`, the yaw moment :math:`\Delta M`, the body
    axes and the slip angles :math:`\alpha_f, \alpha_r` between each wheel and its axle's velocity.
    """
    ax = _prepare(ax)
    g = _CAR
    delta, beta_f, beta_r = np.radians([22.0, 8.0, -18.0])
    art: Artists = _car_body(ax, (0.0, 0.0), 0.0, delta)
    front, rear, hitch = (g["l1c"], 0.0), (-g["l2c"], 0.0), (-g["l3c"], 0.0)

    art["x"] = _arrow(ax, (-g["l3c"] - 0.5, 0), (g["l3c"] + g["l1c"] + 2.9, 0), BODY, "$x$", (0.15, 0),
                      lw=0.8, ls="-.", ha="left")
    art["y"] = _arrow(ax, (0, -1.05), (0, 2.55), BODY, "$y$", (0, 0.13), lw=0.8, ls="-.", va="bottom")
    art["vx"] = _arrow(ax, (0, 0), (0.95, 0), VELOCITY, "$v_x$", (-0.12, -0.22))
    art["vyc"] = _arrow(ax, (0, 0), (0, 0.72), VELOCITY, "$v_{y,c}$", (0.08, 0.02), ha="left")
    art["Ozc"] = _arc(ax, (0, 0), 0.4, 10, 65, VELOCITY, r"$\Omega_{z,c}$", label_angle=22,
                      label_radius=0.78)
    art["DeltaM"] = _arc(ax, (0, 0), 0.6, 100, 178, FORCE, r"$\Delta M$", label_angle=140,
                         label_radius=0.95)

    art["Fyf"] = _arrow(ax, front, 1.25 * _unit(delta + np.pi / 2), FORCE, "$F_{y,f}$", (-0.1, 0.12),
                        va="bottom")
    art["Fyr"] = _arrow(ax, rear, (0, 1.25), FORCE, "$F_{y,r}$", (0, 0.12), va="bottom")
    art["Fyhc"] = _arrow(ax, hitch, (0, 1.25), FORCE, "$F_{y,hc}$", (0, 0.12), va="bottom")

    # front: wheel heading (delta_f from x) and axle velocity (alpha_f from it to the heading)
    art["heading_f"] = _ray(ax, front, delta, 2.3)
    art["vf"] = _arrow(ax, front, 1.9 * _unit(beta_f), VELOCITY, r"$\vec{v}_f$", (0.12, -0.05), ha="left")
    art["delta_f"] = _arc(ax, front, 1.2, 0, np.degrees(delta), ANGLE, r"$\delta_f$",
                          label_angle=np.degrees(delta) + 8, label_radius=1.3)
    art["alpha_f"] = _arc(ax, front, 2.05, np.degrees(beta_f), np.degrees(delta), ANGLE, r"$\alpha_f$",
                          label_radius=2.35)
    # rear: the wheel points along x, its axle moves at beta_r < 0, so alpha_r = -beta_r > 0
    art["vr"] = _arrow(ax, rear, 1.25 * _unit(beta_r), VELOCITY, r"$\vec{v}_r$", (0.12, -0.05), ha="left")
    art["alpha_r"] = _arc(ax, rear, 0.95, np.degrees(beta_r), 0, ANGLE, r"$\alpha_r$",
                          label_radius=1.2)

    art["l1c"] = _dimension(ax, (0, 0), front, -1.3, "$l_{1,c}$")
    art["l2c"] = _dimension(ax, rear, (0, 0), -1.3, "$l_{2,c}$")
    art["l3c"] = _dimension(ax, hitch, (0, 0), -1.95, "$l_{3,c}$")
    art["hitch_tag"] = [_label(ax, (hitch[0] - 0.15, -0.22), "hitch", LENGTH, ha="right",
                               fontsize=FONTSIZE - 2)]
    _frame(ax, (-3.9, 4.6), (-2.25, 1.75))
    return art


@_drawing_doc("Fyt", "l2t")
@checked(ax=AXES)
def trailer_schematic(ax: Axes | None = None) -> Artists:
    r"""Draw the single-axle trailer from above with every quantity of Task 2 and its slip angle.

    Shows the body, hitch at the front, CoM, steered axle (:math:`\delta_t`), the lengths
    :math:`l_{1,t}` (CoM to hitch) and :math:`l_{2,t}` (CoM to axle, drawn positive: CoM ahead of
    the axle), the axle force :math:`F_{y,t}`, the hitch force :math:`F_{y,ht}`, the CoM velocities
    :math:`v_x, v_{y,t}`, the yaw rate :math:`\Omega_{z,t}`, the trailer axes and the slip angle
    :math:`\alpha_t`.
    """
    ax = _prepare(ax)
    g = _TRAILER
    delta, beta = np.radians([20.0, -10.0])
    art: Artists = _trailer_body(ax, (0.0, 0.0), 0.0, delta)
    axle, hitch = (-g["l2t"], 0.0), (g["l1t"], 0.0)

    art["x"] = _arrow(ax, (-g["l2t"] - 1.6, 0), (g["l1t"] + g["l2t"] + 2.6, 0), BODY, "$x_t$",
                      (0.15, 0), lw=0.8, ls="-.", ha="left")
    art["y"] = _arrow(ax, (0, -1.2), (0, 2.7), BODY, "$y_t$", (0, 0.13), lw=0.8, ls="-.", va="bottom")
    art["vx"] = _arrow(ax, (0, 0), (1.0, 0), VELOCITY, "$v_x$", (-0.12, -0.22))
    art["vyt"] = _arrow(ax, (0, 0), (0, 0.8), VELOCITY, "$v_{y,t}$", (0.08, 0.02), ha="left")
    art["Ozt"] = _arc(ax, (0, 0), 0.4, 10, 65, VELOCITY, r"$\Omega_{z,t}$", label_angle=22,
                      label_radius=0.78)

    art["Fyt"] = _arrow(ax, axle, 1.3 * _unit(delta + np.pi / 2), FORCE, "$F_{y,t}$", (-0.1, 0.12),
                        va="bottom")
    art["Fyht"] = _arrow(ax, hitch, (0, 1.3), FORCE, "$F_{y,ht}$", (0, 0.12), va="bottom")

    # as at the car's front: wheel heading (delta_t from x), axle velocity, alpha_t from it to the wheel
    art["heading_t"] = _ray(ax, axle, delta, 1.6)
    art["delta_t"] = _arc(ax, axle, 0.72, 0, np.degrees(delta), ANGLE, r"$\delta_t$",
                          label_angle=np.degrees(delta) + 10, label_radius=0.85)
    art["vt"] = _arrow(ax, axle, 1.25 * _unit(beta), VELOCITY, r"$\vec{v}_t$", (0.12, -0.05), ha="left")
    art["alpha_t"] = _arc(ax, axle, 1.0, np.degrees(beta), np.degrees(delta), ANGLE, r"$\alpha_t$",
                          label_radius=1.25)

    art["l1t"] = _dimension(ax, (0, 0), hitch, -1.5, "$l_{1,t}$")
    art["l2t"] = _dimension(ax, axle, (0, 0), -1.5, "$l_{2,t}$")
    _frame(ax, (-g["l2t"] - 2.0, g["l1t"] + 1.6), (-1.95, 1.85))
    return art


@_drawing_doc("Gamma", "psi_c")
@checked(ax=AXES)
def hitch_schematic(ax: Axes | None = None) -> Artists:
    r"""Draw car and trailer joined at the hitch, with the headings and the hitch angle.

    The car heading :math:`\psi_c` and the trailer heading :math:`\psi_t` are both measured from
    the same fixed direction :math:`X`; the hitch angle :math:`\Gamma = \psi_t - \psi_c` is drawn
    positive (trailer turned counter-clockwise relative to the car); its rate
    :math:`\dot\Gamma` is drawn at the hitch in the same positive sense.
    """
    ax = _prepare(ax)
    psi_c, psi_t = np.radians([10.0, 32.0])
    hitch = np.zeros(2)
    com_c = hitch + _CAR["l3c"] * _unit(psi_c)
    com_t = hitch - _TRAILER["l1t"] * _unit(psi_t)
    art: Artists = {}
    for name, value in _car_body(ax, com_c, psi_c, 0.0).items():
        art[f"car_{name}"] = value
    for name, value in _trailer_body(ax, com_t, psi_t, 0.0).items():
        art[f"trailer_{name}"] = value

    for key, com, psi, axis in (("c", com_c, psi_c, 2.8), ("t", com_t, psi_t, 2.4)):
        art[f"X_{key}"] = _ray(ax, com, 0.0, 2.8, color=LENGTH, label="$X$")
        art[f"x_{key}"] = _arrow(ax, com, axis * _unit(psi), BODY, f"$x_{key}$", 0.22 * _unit(psi),
                                 lw=0.8, ls="-.")
        yaw = np.degrees(psi) + np.array([190, 260, 225])
        art[f"Oz{key}"] = _arc(ax, com, 0.45, *yaw[:2], VELOCITY, rf"$\Omega_{{z,{key}}}$",
                               label_angle=yaw[2], label_radius=0.85)
        art[f"psi_{key}"] = _arc(ax, com, 2.15, 0, np.degrees(psi), ANGLE, rf"$\psi_{key}$",
                                 label_radius=2.45)
    art["car_axis"] = _ray(ax, hitch, psi_c, 3.3)
    art["trailer_axis"] = _ray(ax, hitch, psi_t, 3.2)
    art["Gamma"] = _arc(ax, hitch, 2.1, np.degrees(psi_c), np.degrees(psi_t), ANGLE, r"$\Gamma$",
                        label_radius=2.4)
    art["dGamma"] = _arc(ax, hitch, 2.75, np.degrees(psi_c) + 4, np.degrees(psi_t) - 2, VELOCITY,
                         r"$\dot{\Gamma}$", label_radius=3.1)
    art["caption"] = [ax.text(0.99, 0.08, r"$\Gamma = \psi_t - \psi_c$  (positive counter-clockwise)",
                              transform=ax.transAxes, ha="right", va="bottom", fontsize=FONTSIZE + 1)]
    art["hitch_tag"] = [_label(ax, hitch + (-0.2, 0.3), "hitch", LENGTH, ha="right", fontsize=FONTSIZE - 2)]
    ax.margins(0.03)
    ax.autoscale_view()
    return art


# -- private helpers ----------------------------------------------------------------------------
def _prepare(ax: Axes | None) -> Axes:
    """Return ``ax`` (or a new 9 × 4 inch axes) set to equal aspect with its axes hidden."""
    if ax is None:
        _, ax = subplots(figsize=(9, 4), layout="constrained")
    ax.set_aspect("equal")
    ax.set_axis_off()
    return ax


def _frame(ax: Axes, xlim: Point, ylim: Point) -> None:
    """Fix the visible window (axes that are added to do not rescale patches)."""
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)


def _unit(angle: float) -> np.ndarray:
    """Unit vector at ``angle`` (radians, counter-clockwise from +x)."""
    return np.array([np.cos(angle), np.sin(angle)])


def _placer(origin: Point, psi: float) -> Callable[[Point], np.ndarray]:
    """Map body coordinates (x forward, y left) of a body at ``origin`` with yaw ``psi`` to the plot."""
    rot = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    return lambda p: np.asarray(origin, float) + rot @ np.asarray(p, float)


def _label(ax: Axes, xy: Point, text: str, color: str, **kw) -> Artist:
    """A mathtext label on a faint white box so it stays legible over lines."""
    kw = {"ha": "center", "va": "center", "fontsize": FONTSIZE, **kw}
    return ax.text(*xy, text, color=color, zorder=8,
                   bbox={"boxstyle": "round,pad=0.08", "fc": "white", "ec": "none", "alpha": 0.75}, **kw)


def _arrow(ax: Axes, start: Point, vec: Point, color: str, label: str | None = None,
           offset: Point = (0.0, 0.0), *, lw: float = 2.0, ls: str = "-", **text_kw) -> list[Artist]:
    """Straight arrow from ``start`` along ``vec`` with an optional label offset from its tip."""
    start = np.asarray(start, float)
    tip = start + np.asarray(vec, float)
    patch = FancyArrowPatch(start, tip, arrowstyle="-|>", mutation_scale=10 + 4 * lw, color=color,
                            lw=lw, ls=ls, shrinkA=0, shrinkB=0, zorder=5)
    out: list[Artist] = [ax.add_patch(patch)]
    if label:
        out.append(_label(ax, tip + np.asarray(offset, float), label, color, **text_kw))
    return out


def _arc(ax: Axes, center: Point, radius: float, theta1: float, theta2: float, color: str,
         label: str, *, label_angle: float | None = None, label_radius: float | None = None) -> list[Artist]:
    """Circular arc from ``theta1`` to ``theta2`` (degrees) with its arrowhead at ``theta2``."""
    t = np.radians(np.linspace(theta1, theta2, 40))
    verts = np.asarray(center, float) + radius * np.column_stack([np.cos(t), np.sin(t)])
    patch = FancyArrowPatch(path=Path(verts), arrowstyle="-|>", mutation_scale=13, color=color, lw=1.6,
                            shrinkA=0, shrinkB=0, zorder=5)
    angle = np.radians((theta1 + theta2) / 2 if label_angle is None else label_angle)
    where = np.asarray(center, float) + (label_radius or 1.3 * radius) * _unit(angle)
    return [ax.add_patch(patch), _label(ax, where, label, color)]


def _ray(ax: Axes, start: Point, angle: float, length: float, *, color: str = LENGTH,
         label: str | None = None) -> list[Artist]:
    """Thin dashed reference line from ``start`` at ``angle`` (radians)."""
    end = np.asarray(start, float) + length * _unit(angle)
    out: list[Artist] = ax.plot(*np.column_stack([start, end]), color=color, lw=0.9, ls="--", zorder=3)
    if label:
        out.append(_label(ax, end + 0.2 * _unit(angle), label, color, fontsize=FONTSIZE - 1))
    return out


def _dimension(ax: Axes, p0: Point, p1: Point, y: float, label: str) -> list[Artist]:
    """Horizontal dimension line at height ``y`` between the x-positions of ``p0`` and ``p1``."""
    (x0, y0), (x1, y1) = p0, p1
    out: list[Artist] = []
    for x, yy in ((x0, y0), (x1, y1)):
        out += ax.plot([x, x], [yy, y - 0.12], color=LENGTH, lw=0.7, zorder=2)
    out.append(ax.add_patch(FancyArrowPatch((x0, y), (x1, y), arrowstyle="<|-|>", mutation_scale=10,
                                            color=LENGTH, lw=1.0, shrinkA=0, shrinkB=0, zorder=2)))
    out.append(_label(ax, ((x0 + x1) / 2, y), label, "0.25"))
    return out


def _wheel(ax: Axes, place: Callable[[Point], np.ndarray], center: Point, angle: float) -> Artist:
    """A tyre (dark rectangle) at body point ``center``, turned by ``angle`` (radians)."""
    length, width = _WHEEL
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    pts = [place(np.asarray(center) + rot @ c) for c in corners]
    return ax.add_patch(Polygon(pts, closed=True, fc="0.25", ec="black", lw=1.0, zorder=4))


def _com(ax: Axes, center: Point, r: float = 0.16) -> list[Artist]:
    """The usual centre-of-mass symbol: a circle with two filled quarters."""
    out: list[Artist] = [ax.add_patch(Circle(center, r, fc="white", ec="black", lw=1.2, zorder=6))]
    for start in (0, 180):
        out.append(ax.add_patch(Wedge(center, r, start, start + 90, fc="black", ec="none", zorder=7)))
    return out


def _outline(ax: Axes, place: Callable[[Point], np.ndarray], front: float, rear: float, half: float,
             chamfer: float) -> Artist:
    """A body outline from ``rear`` to ``front`` (body x), ``half`` wide, front corners chamfered."""
    pts = [(-rear, -half), (front - chamfer, -half), (front, -half + chamfer), (front, half - chamfer),
           (front - chamfer, half), (-rear, half)]
    return ax.add_patch(Polygon([place(p) for p in pts], closed=True, fc="#eeeeee", ec=BODY, lw=1.5,
                                zorder=1))


def _car_body(ax: Axes, com: Point, psi: float, delta: float) -> Artists:
    """Outline, axles, wheels, drawbar and CoM of the car, with its CoM at ``com`` and yaw ``psi``."""
    g, place = _CAR, _placer(com, psi)
    art: Artists = {"body": [_outline(ax, place, g["front"], g["rear"], g["half_width"], 0.45)]}
    for key, x in (("front_axle", g["l1c"]), ("rear_axle", -g["l2c"])):
        art[key] = ax.plot(*np.column_stack([place((x, -g["half_width"])), place((x, g["half_width"]))]),
                           color=BODY, lw=0.8, zorder=2)
    art["front_wheel"] = [_wheel(ax, place, (g["l1c"], 0), delta)]
    art["rear_wheel"] = [_wheel(ax, place, (-g["l2c"], 0), 0.0)]
    art["drawbar"] = ax.plot(*np.column_stack([place((-g["rear"], 0)), place((-g["l3c"], 0))]),
                             color=BODY, lw=2.5, zorder=2)
    art["hitch"] = [ax.add_patch(Circle(place((-g["l3c"], 0)), 0.09, fc="white", ec=BODY, lw=1.5,
                                        zorder=6))]
    art["com"] = _com(ax, place((0, 0)))
    return art


def _trailer_body(ax: Axes, com: Point, psi: float, delta: float) -> Artists:
    """Outline, drawbar, axle, wheel and CoM of the trailer, with its CoM at ``com`` and yaw ``psi``."""
    g, place = _TRAILER, _placer(com, psi)
    art: Artists = {"body": [_outline(ax, place, g["front"], g["rear"], g["half_width"], 0.0)]}
    bar = [place(p) for p in ((g["front"], 0.45), (g["l1t"], 0.0), (g["front"], -0.45))]
    art["drawbar"] = ax.plot(*np.column_stack(bar), color=BODY, lw=2.0, zorder=2)
    art["axle"] = ax.plot(*np.column_stack([place((-g["l2t"], -g["half_width"])),
                                            place((-g["l2t"], g["half_width"]))]), color=BODY, lw=0.8,
                          zorder=2)
    art["wheel"] = [_wheel(ax, place, (-g["l2t"], 0), delta)]
    art["hitch"] = [ax.add_patch(Circle(place((g["l1t"], 0)), 0.09, fc="white", ec=BODY, lw=1.5,
                                        zorder=6))]
    art["com"] = _com(ax, place((0, 0)))
    return art
