r"""Stability of the uncontrolled linear model: damping-ratio sweeps, critical speed, parameter maps.

The damping ratio of an eigenvalue :math:`\lambda = d + i\omega_d` is
:math:`\zeta = -d/\sqrt{d^2 + \omega_d^2}`: 1 for a real negative eigenvalue, -1 for a real
positive one, and negative whenever the mode grows.

:func:`critical_speed` does not search a grid of eigenvalues.  For fixed parameters the
characteristic polynomial :math:`a_4 s^4 + \dots + a_0` of :math:`A(v_x)` has coefficients that are
polynomials in :math:`v_x` (after clearing powers of :math:`1/v_x`).  An eigenvalue can only reach
the imaginary axis where :math:`a_0 = 0` (a real eigenvalue through zero: divergent) or where the
Hurwitz determinant :math:`\Delta_3 = a_1 a_2 a_3 - a_0 a_3^2 - a_4 a_1^2 = 0` (a complex pair
through :math:`\pm i\omega`, :math:`\omega^2 = a_1/a_3`: oscillatory).  All real roots of those
polynomials below ``v_max`` are found, refined by bracketing, and the stability of every interval
between them is tested, so no unstable window can be missed however narrow it is.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.polynomial import polynomial as P

from . import _charpoly as CP
from . import _validate as V
from . import _variations
from .linear_model import LinearModel
from .params import Params

__all__ = [
    "StabilitySweep", "CriticalSpeed", "DampingMap",
    "stability_sweep", "critical_speed", "damping_map", "damping_ratio", "track_modes",
    "charpoly_critical_speed", "MAX_MAP_POINTS",
]

#: most grid points of one :func:`damping_map` (each a 4 × 4 eigenvalue problem, about 5 µs and
#: 256 bytes: 1e6 points are some 5 s and 0.3 GB)
MAX_MAP_POINTS = 1_000_000


@dataclasses.dataclass(frozen=True)
class StabilitySweep:
    """Eigenvalues and damping ratios of A(vx) over a range of speeds.

    Attributes
    ----------
    speeds : ndarray, shape (n,)
        Forward speeds [m/s].
    eigenvalues : ndarray, shape (n, 4), complex
        Eigenvalues [1/s]; column k follows one mode from speed to speed.
    damping : ndarray, shape (n, 4)
        Damping ratios ζ = -Re λ / |λ| [-], same order as ``eigenvalues``.
    critical : CriticalSpeed or None
        The lowest speed up to the top of the sweep at which the system is unstable
        (:func:`critical_speed` with ``v_max = speeds.max()``); None when it is stable up to
        there, or when the sweep was made without a way to find it (``critical_from``).
    critical_from : callable, optional
        A function of no arguments that returns ``critical``, called once, the first time
        ``critical`` is read (:func:`stability_sweep` passes :func:`critical_speed`: an exact
        critical speed costs about as much as the sweep itself, and most sweeps never need it).
    """

    speeds: np.ndarray
    eigenvalues: np.ndarray
    damping: np.ndarray
    critical_from: Callable[[], CriticalSpeed | None] | None = dataclasses.field(
        default=None, kw_only=True, repr=False, compare=False)

    @property
    def min_damping(self) -> np.ndarray:
        """Smallest damping ratio at each speed, shape (n,)."""
        return self.damping.min(axis=1)

    @functools.cached_property
    def critical(self) -> CriticalSpeed | None:
        """The critical speed up to the top of the sweep, or None (see the class docstring)."""
        return self.critical_from() if self.critical_from is not None else None


@dataclasses.dataclass(frozen=True)
class CriticalSpeed:
    """The lowest speed at which the uncontrolled system becomes unstable.

    Attributes
    ----------
    vx : float
        Critical speed [m/s] (0.0 if the model is unstable at every speed).
    kind : {"oscillatory", "divergent"}
        ``"oscillatory"``: a complex pair crosses into the right half-plane (snaking);
        ``"divergent"``: a real eigenvalue passes through zero.
    frequency_hz : float or None
        Frequency of the oscillation at the critical speed [Hz]; None when divergent.
    eigenvalues : ndarray, shape (4,)
        Eigenvalues of A at the critical speed [1/s].
    """

    vx: float
    kind: Literal["oscillatory", "divergent"]
    frequency_hz: float | None
    eigenvalues: np.ndarray

    @property
    def kmh(self) -> float:
        """Critical speed in km/h."""
        return self.vx * 3.6

    def __str__(self) -> str:
        text = f"{self.vx:.2f} m/s ({self.kmh:.1f} km/h), {self.kind}"
        if self.frequency_hz is not None:
            text += f" at {self.frequency_hz:.2f} Hz"
        return text


@dataclasses.dataclass(frozen=True)
class DampingMap:
    """Minimum damping ratio over a grid of one parameter and the speed.

    Attributes
    ----------
    name : str
        What was varied: a parameter name, ``"l2t"`` (CoM moved, L_t kept) or ``"trailer_scale"``.
    values : ndarray, shape (m,)
        The values of that parameter.
    speeds : ndarray, shape (n,)
        Forward speeds [m/s].
    min_damping : ndarray, shape (m, n)
        Smallest damping ratio of the four eigenvalues at each grid point [-].
    """

    name: str
    values: np.ndarray
    speeds: np.ndarray
    min_damping: np.ndarray


def damping_ratio(eigenvalues: np.ndarray) -> np.ndarray:
    """ζ = -Re λ / |λ| elementwise; 0 for λ = 0."""
    eig = _eigenvalue_array(eigenvalues, "damping_ratio")
    mag = np.abs(eig)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(mag > 0, -eig.real / np.where(mag > 0, mag, 1.0), 0.0)
    return zeta


def track_modes(eigenvalues: np.ndarray) -> np.ndarray:
    """Reorder each row of eigenvalues so that column k follows one mode along the rows.

    Between consecutive rows the permutation with the smallest sum of squared distances is
    chosen; all candidate permutations are scored at once (no Python loop over eigenvalues), and
    the chosen permutations are then composed from the first row on.

    Parameters
    ----------
    eigenvalues : ndarray, shape (n, m), complex
        Eigenvalues in arbitrary order per row (m small: m! permutations are scored).

    Returns
    -------
    ndarray, shape (n, m)
    """
    eig = _eigenvalue_array(eigenvalues, "track_modes")
    if eig.ndim != 2:
        raise ValueError(f"track_modes: eigenvalues must be a 2-D array (one row of eigenvalues per "
                         f"speed), got shape {eig.shape}")
    if eig.dtype.kind not in "biufc":
        raise ValueError(f"track_modes: eigenvalues must be numbers, got dtype {eig.dtype}")
    n, m = eig.shape
    if m > 8:
        raise ValueError(f"track_modes: {m} eigenvalues per row is too many (it scores all m! "
                         "orderings; at most 8)")
    if n < 2:
        return eig.copy()
    perms = _permutations(m)
    # squared distances d[k, i, j] between eigenvalue i at row k and eigenvalue j at row k + 1
    diff = eig[1:, None, :] - eig[:-1, :, None]
    d = diff.real**2 + diff.imag**2
    cost = d[:, np.arange(m), perms].sum(axis=2)  # (n-1, m!) cost of every permutation
    step = np.argmin(cost, axis=1).tolist()
    compose = _composition_table(m)
    chosen = [0] * n  # index into perms of the cumulative permutation (0 = identity)
    current = 0
    for k, p in enumerate(step, start=1):
        current = compose[p][current]
        chosen[k] = current
    order = perms[chosen]
    return np.take_along_axis(eig, order, axis=1)


def stability_sweep(model: LinearModel, params: Params, speeds: Any) -> StabilitySweep:
    """Eigenvalues and damping ratios of the uncontrolled system over speeds.

    Parameters
    ----------
    model : LinearModel
    params : Params
    speeds : array_like, shape (n,)
        Forward speeds [m/s], positive.

    Returns
    -------
    StabilitySweep
        Its ``critical`` (the critical speed up to the top of the sweep) is found when first read.
    """
    check_model(model)
    speeds = V.speeds(speeds, "speeds")
    A, _ = model.state_space(params, speeds)
    eig = track_modes(np.linalg.eigvals(A))
    return StabilitySweep(speeds, eig, damping_ratio(eig), critical_from=functools.partial(
        critical_speed, model, params, v_max=float(speeds.max())))


def critical_speed(model: LinearModel, params: Params, v_max: float = 100.0) -> CriticalSpeed | None:
    """Lowest speed in (0, v_max] at which an eigenvalue enters the right half-plane.

    Parameters
    ----------
    model : LinearModel
    params : Params
    v_max : float
        Highest speed considered [m/s].

    Returns
    -------
    CriticalSpeed or None
        None when the system is stable at every speed up to ``v_max``.
    """
    check_model(model)
    v_max = V.road_speed(v_max, "v_max")
    coeffs = model.charpoly_coefficients(params)  # c[i, j]: s^i vx^j
    return charpoly_critical_speed(coeffs, lambda vx: model.state_space(params, vx)[0], v_max)


def charpoly_critical_speed(coeffs: np.ndarray, state_matrix, v_max: float) -> CriticalSpeed | None:
    """The exact method of :func:`critical_speed` for any characteristic polynomial in (s, vx).

    Used by :mod:`labkit.lqr` for a closed loop ``A(vx) - B(vx) L`` with a fixed gain.

    Parameters
    ----------
    coeffs : ndarray, shape (5, J + 1)
        ``coeffs[i, j]``: coefficient of ``s**i * vx**j`` of a polynomial whose roots in s are
        the eigenvalues of ``state_matrix(vx)`` for every vx > 0.
    state_matrix : callable
        ``vx -> A`` (4, 4), for the eigenvalues reported at the critical speed.
    v_max : float
        Highest speed considered [m/s], positive.
    """
    # work in t = vx / v_max on (0, 1], with coefficients scaled to order one
    a = CP.scaled(coeffs, v_max)
    if not all(np.all(np.isfinite(ai)) for ai in a):
        raise ValueError(f"v_max = {v_max:g} m/s is too large: the characteristic polynomial "
                         "overflows at that speed; use a realistic highest speed (e.g. 100)")
    funcs = {"divergent": (a[0], None),
             "oscillatory": (CP.delta3_polynomial(a), lambda t: CP.delta3(a, t)),
             "singular": (a[4], None)}
    candidates = sorted(
        (t, kind) for kind, (poly, fn) in funcs.items() for t in _real_roots(poly, fn) if 0 < t <= 1
    )

    def stable(t: float) -> bool:
        return _is_stable(CP.at(a, t))

    edges = [0.0] + [t for t, _ in candidates] + [1.0]
    for k in range(len(edges) - 1):
        lo, hi = edges[k], edges[k + 1]
        if hi - lo <= 0:
            continue
        if stable(0.5 * (lo + hi)):
            continue
        if k == 0:  # unstable from the lowest speeds on
            kind = _kind_at(a, 0.5 * hi)
            return _result(state_matrix, 0.0, kind, a, 0.5 * hi, v_max)
        t_c, kind = candidates[k - 1]
        # at a simultaneous root prefer the function that really vanishes
        same = [kd for t, kd in candidates if abs(t - t_c) < 1e-12 and kd != "singular"]
        kind = same[0] if same else kind
        if kind == "singular":
            kind = _kind_at(a, min(1.0, t_c + 1e-9))
        return _result(state_matrix, t_c * v_max, kind, a, t_c, v_max)
    return None


def damping_map(
    model: LinearModel, params: Params, speeds: Any, name: str, values: Any
) -> DampingMap:
    """Minimum damping ratio over a grid of one parameter × speed, in one vectorised evaluation.

    Parameters
    ----------
    model : LinearModel
    params : Params
        The base parameters.
    speeds : array_like, shape (n,)
        Forward speeds [m/s].
    name : str
        ``"l2t"`` moves the trailer CoM keeping L_t = l1t + l2t (as
        :meth:`Params.with_trailer_com`); ``"trailer_scale"`` multiplies mt and It by the values
        (as :meth:`Params.scale_trailer`); any other parameter name replaces that value.
    values : array_like, shape (m,)

    Returns
    -------
    DampingMap
    """
    check_model(model)
    V.instance(params, "params", Params, "a labkit.Params (from load_params)")
    speeds = V.speeds(speeds, "speeds")
    values = V.real_array(values, "values", ndim=1, min_size=1)
    V.at_most(values.size * speeds.size, MAX_MAP_POINTS,
              f"damping_map: {values.size} values × {speeds.size} speeds is "
              f"{values.size * speeds.size} eigenvalue problems (about 5 µs each)",
              "use fewer values or speeds (200 × 200 takes a fraction of a second)",
              limit_name="labkit.stability.MAX_MAP_POINTS")
    grid = _variations.grid(params, name, values)
    A, _ = model.state_space(grid, speeds[None, :])
    zeta = damping_ratio(np.linalg.eigvals(A)).min(axis=-1)
    return DampingMap(name, values, speeds, zeta)


# ---------------------------------------------------------------------------------------------


def _eigenvalue_array(eigenvalues: Any, who: str) -> np.ndarray:
    """``eigenvalues`` as a numeric array; None, text or other objects refused, naming them."""
    if eigenvalues is None or isinstance(eigenvalues, (str, bytes)):
        raise TypeError(f"{who}: eigenvalues must be an array of (complex) numbers, got "
                        f"{V.describe(eigenvalues, 40)}")
    try:
        eig = np.asarray(eigenvalues)
    except ValueError as exc:   # ragged lists
        raise TypeError(f"{who}: eigenvalues must be an array of (complex) numbers, got "
                        f"{V.describe(eigenvalues, 40)} ({exc})") from None
    if eig.dtype.kind not in "iufc":
        raise TypeError(f"{who}: eigenvalues must be an array of (complex) numbers, got "
                        f"{V.describe(eigenvalues, 40)} (dtype {eig.dtype})")
    return eig


def check_model(model: Any) -> None:
    """Refuse anything but a :class:`LinearModel`, naming ``model`` (for the studies, too)."""
    V.instance(model, "model", LinearModel, "a labkit.LinearModel (from LinearModel.from_equations, "
               "or the one labkit.saved_work.load_student_model() reads)")


@functools.cache
def _permutations(m: int) -> np.ndarray:
    return np.array(list(itertools.permutations(range(m))))


@functools.cache
def _composition_table(m: int) -> list[list[int]]:
    """table[p][q] = index of the permutation i -> perms[p][perms[q][i]]."""
    perms = [tuple(p) for p in _permutations(m)]
    index = {p: k for k, p in enumerate(perms)}
    return [[index[tuple(p[q[i]] for i in range(m))] for q in perms] for p in perms]


def _real_roots(poly: np.ndarray, evaluate=None) -> list[float]:
    """Real roots of a polynomial (coefficients low to high) where it changes sign.

    The companion-matrix roots are only starting points: a pair of close real roots (a narrow
    unstable window) may come back as a complex pair with a tiny imaginary part, so around every
    nearly real root the sign of the polynomial is tested at the centre and on both sides, and each
    sign change is bisected to full precision.  Roots of even multiplicity (touching zero without a
    sign change) do not change stability and are dropped.  ``evaluate(t)``, if given, computes
    the same function more accurately than the expanded coefficients (used for signs).
    """
    poly = np.trim_zeros(np.asarray(poly, dtype=float), "b")
    if poly.size < 2 or not np.any(poly[1:]):
        return []
    found: list[float] = []
    if evaluate is None:
        def evaluate(t):
            return P.polyval(t, poly)

    def add(lo: float, hi: float) -> None:
        root = _bisect(evaluate, lo, hi)
        if all(abs(root - f) > 1e-12 * max(1.0, abs(root)) for f in found):
            found.append(root)

    for r in P.polyroots(poly):
        x0, im = float(r.real), abs(float(r.imag))
        scale = max(1.0, abs(x0))
        if im > 1e-3 * scale:
            continue
        f0 = evaluate(x0)
        for rel in (1e-10, 1e-8, 1e-6, 1e-4):
            h = 4 * im + rel * scale
            f_lo, f_hi = evaluate(x0 - h), evaluate(x0 + h)
            left, right = f_lo * f0 < 0 or f0 == 0, f_hi * f0 < 0
            if left or right:
                if left:
                    add(x0 - h, x0)
                if right:
                    add(x0, x0 + h)
                break
    # a dense scan of the unit interval as a safety net
    t = np.linspace(0.0, 1.0, 2001)
    vals = evaluate(t)
    for k in np.nonzero(vals[:-1] * vals[1:] < 0)[0]:
        add(t[k], t[k + 1])
    return sorted(found)


def _bisect(evaluate, lo: float, hi: float) -> float:
    """Root of a bracketed sign change, to full double precision (Brent's method)."""
    from scipy.optimize import brentq

    f_lo, f_hi = evaluate(lo), evaluate(hi)
    if f_lo == 0:
        return lo
    if f_hi == 0 or f_lo * f_hi > 0:
        return hi
    return brentq(evaluate, lo, hi, xtol=1e-16, rtol=4 * np.finfo(float).eps, maxiter=200)


def _is_stable(a: list[float]) -> bool:
    a = np.asarray(a, dtype=float)
    if a[4] < 0:
        a = -a
    if np.any(a <= 0):
        return False
    d2 = a[2] * a[3] - a[1] * a[4]
    d3 = a[1] * d2 - a[0] * a[3] ** 2
    return bool(d2 > 0 and d3 > 0)


def _kind_at(a: list[np.ndarray], t: float) -> str:
    vals = np.array(CP.at(a, t))
    roots = np.roots(vals[::-1])
    worst = roots[np.argmax(roots.real)]
    return "oscillatory" if abs(worst.imag) > 1e-9 * max(1.0, abs(worst)) else "divergent"


def _result(state_matrix, vx, kind, a, t, v_max) -> CriticalSpeed:
    eig = np.linalg.eigvals(state_matrix(max(vx, 1e-9 * v_max)))
    freq = None
    if kind == "oscillatory":
        a1, a3 = P.polyval(t, a[1]), P.polyval(t, a[3])
        freq = float(np.sqrt(abs(a1 / a3)) / (2 * np.pi)) if a3 != 0 else None
    return CriticalSpeed(float(vx), kind, freq, np.sort_complex(eig))
