r"""Parameter studies of the uncontrolled car–trailer (Tasks 6b, 6c and beyond): numbers, no plots.

* :func:`stability_boundaries` — for every value of one parameter, the lowest speed at which an
  *oscillatory* instability starts (a complex pair crosses the imaginary axis) and the lowest at
  which a *divergent* one starts (a real eigenvalue passes through zero), each on its own; the
  critical speed is the lower of the two, and where they swap is the hand-over point.
* :func:`steady_state_cornering` — the statics of a steady turn, derived here independently of any
  linear model: the share of the trailer's mass the hitch carries sideways, the understeer
  gradient of the car with that load at its hitch, and the speed at which it turns oversteered.
* :func:`divergence_boundary` — the same speed in closed form from a model's own matrices: the
  root of :math:`\det D(v_x) = 0` (a real eigenvalue at zero), with sympy.
* :func:`critical_speed_sensitivities` — percent change of the critical speed per percent change
  of each parameter of Table 1, by central differences.
* :func:`describe_handover` — the sentence notebook 04 prints under its stability map: each
  hand-over with its speed and hitch share, or, for parameters without one, the stable range of
  load positions seen instead.

Physics cross-checks (``tests/test_studies.py``): the lower branch equals
:func:`labkit.critical_speed` in value and kind; the divergent branch, the closed form and the
steady-state statics give one speed; the sensitivities agree for two step sizes and with the
derivative of the closed form.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp
from numpy.polynomial import polynomial as P
from scipy.optimize import brentq

from . import _charpoly as CP
from . import _validate as V
from . import symbols as S
from ._variations import check_name, vary
from .linear_model import LinearModel, ModelError
from .params import PARAMETER_INFO, Params
from .stability import check_model, critical_speed

__all__ = [
    "StabilityBoundaries", "CorneringStatics", "DivergenceBoundary", "Sensitivities",
    "stability_boundaries", "steady_state_cornering", "divergence_boundary",
    "critical_speed_sensitivities", "vary", "describe_handover",
]

#: relative speed step used to tell which way an eigenvalue crosses at a boundary [-]: large
#: enough that the crossing eigenvalue's real part (slope × step) stands clear of round-off in
#: ``eigvals`` (about 1e-13 here), small enough that no second boundary fits in between
_SIDE = 1e-6
#: points of the scan of (0, v_max] for sign changes; a window narrower than v_max / _SCAN is
#: not resolved (0.025 m/s at v_max = 100 m/s: far below anything a plot or a driver notices)
_SCAN = 4001
#: most parameter values of one :func:`stability_boundaries` (each about 15 ms: 1000 take ~15 s)
MAX_VALUES = 1000
#: accepted relative steps of :func:`critical_speed_sensitivities`: below 1e-8 the round-off of
#: the critical speed (~1e-12 relative) is over 1e-4 of the difference; above 0.1 a central
#: difference is no longer a derivative (truncation ~h² ≥ 1 %)
REL_STEP_RANGE = (1e-8, 0.1)


@dataclasses.dataclass(frozen=True)
class StabilityBoundaries:
    """Where each kind of instability starts, for a range of one parameter.

    Attributes
    ----------
    name : str
        What was varied (see :func:`vary`): ``"l2t"``, ``"trailer_scale"`` or a parameter name.
    values : ndarray, shape (m,)
        The values of that parameter.
    oscillatory : ndarray, shape (m,)
        Lowest speed at which a complex eigenvalue pair enters the right half-plane [m/s]; NaN
        where none does up to ``v_max``.
    divergent : ndarray, shape (m,)
        Lowest speed at which a real eigenvalue becomes positive [m/s]; NaN where none does.
    v_max : float
        Highest speed searched [m/s].
    handover : tuple of (float, float)
        ``(value, speed)`` where the two branches cross, so the critical speed changes kind
        (refined by bracketing between grid values where both branches exist).
    """

    name: str
    values: np.ndarray
    oscillatory: np.ndarray
    divergent: np.ndarray
    v_max: float
    handover: tuple[tuple[float, float], ...] = ()

    @property
    def critical(self) -> np.ndarray:
        """The critical speed: the lower branch [m/s]; NaN where stable up to ``v_max``."""
        return np.fmin(self.oscillatory, self.divergent)

    @property
    def kind(self) -> np.ndarray:
        """``"oscillatory"``, ``"divergent"`` or ``"stable"`` for each value (the lower branch)."""
        osc, div = self.oscillatory, self.divergent
        out = np.full(osc.shape, "stable", dtype=object)
        out[np.isfinite(osc) & ~(div < osc)] = "oscillatory"
        out[np.isfinite(div) & ~(osc <= div)] = "divergent"
        return out

@dataclasses.dataclass(frozen=True)
class CorneringStatics:
    """A steady turn of the car–trailer with linear tires (all per unit lateral acceleration).

    Attributes
    ----------
    hitch_mass : float
        ``mt * l2t / L_t`` [kg]: the part of the trailer's mass whose sideways (centripetal) force
        the hitch carries in a steady turn; the rest goes to the trailer's axle.  Positive when
        the CoM is ahead of the axle: the hitch then pulls the car's rear outwards.
    front_force, rear_force, trailer_force : float
        Lateral force on the front, rear and trailer axle per 1 m/s² of lateral acceleration
        [N/(m/s²)].
    understeer_gradient : float
        ``K`` in ``δf = (l1c + l2c)/R + K a_y`` [rad/(m/s²)]: positive understeered, negative
        oversteered.
    divergent_speed : float
        ``sqrt(-(l1c + l2c)/K)`` [m/s] for an oversteered combination (the steady turn needs no
        steering at that speed: a real eigenvalue is at zero); ``inf`` when understeered.
    """

    hitch_mass: float
    front_force: float
    rear_force: float
    trailer_force: float
    understeer_gradient: float
    divergent_speed: float

    @property
    def oversteered(self) -> bool:
        """True when the understeer gradient is negative."""
        return self.understeer_gradient < 0


@dataclasses.dataclass(frozen=True)
class DivergenceBoundary:
    r"""The speed at which :math:`\det D(v_x) = 0`, in closed form.

    Attributes
    ----------
    det : sympy.Expr
        :math:`\det D(v_x)`, factored (D from the model's own equations).
    vx_squared : sympy.Expr
        The :math:`v_x^2` at which it vanishes, in the parameters.
    """

    det: sp.Expr
    vx_squared: sp.Expr

    def speed(self, params: Params) -> float:
        """The boundary speed at these parameters [m/s]; ``inf`` where it has no real root."""
        value = float(self.vx_squared.subs({getattr(S, k): v for k, v in params.to_dict().items()}))
        return float(np.sqrt(value)) if value > 0 else float("inf")


@dataclasses.dataclass(frozen=True)
class Sensitivities:
    """Percent change of the critical speed per percent change of each parameter.

    Attributes
    ----------
    names : tuple of str
        Parameter names (Table 1).
    elasticity : ndarray, shape (len(names),)
        ``(dv/v) / (dp/p)`` [-]; for ``l2t`` (often zero) per percent of ``L_t`` instead:
        ``(dv/v) / (dl2t/L_t)``, with ``l1t`` following so that ``L_t`` is kept.
    critical : CriticalSpeed
        The critical speed at the base parameters.
    rel_step : float
        Relative step of the central differences.
    """

    names: tuple[str, ...]
    elasticity: np.ndarray
    critical: Any
    rel_step: float

    def as_dict(self) -> dict[str, float]:
        """``{name: elasticity}``."""
        return dict(zip(self.names, self.elasticity.tolist(), strict=True))


# ---------------------------------------------------------------------------------------------


def stability_boundaries(model: LinearModel, params: Params, name: str, values: Any,
                         v_max: float = 100.0) -> StabilityBoundaries:
    """The oscillatory and the divergent stability boundary over a range of one parameter.

    For each value the characteristic polynomial :math:`a_4 s^4 + \\dots + a_0` of :math:`A(v_x)`
    (coefficients polynomial in :math:`v_x`, :meth:`LinearModel.charpoly_coefficients`) is
    scanned over (0, v_max] for sign changes of :math:`a_0` (a real eigenvalue through zero) and
    of the Hurwitz determinant :math:`\\Delta_3` (a complex pair through the imaginary axis);
    each is refined by bracketing, and the eigenvalues just below and above it tell whether an
    instability of that kind *starts* there.  The lowest start of each kind is kept.

    Parameters
    ----------
    model : LinearModel
    params : Params
        The base parameters.
    name : str
        ``"l2t"`` (CoM moved, L_t kept), ``"trailer_scale"`` (mt and It scaled) or a parameter.
    values : array_like, shape (m,)
        At least one, at most :data:`MAX_VALUES`.
    v_max : float
        Highest speed searched [m/s], at most 1e4 (``labkit._validate.SPEED_RANGE``: beyond
        it the scaled polynomials lose the low speeds).

    Returns
    -------
    StabilityBoundaries

    Raises
    ------
    ValueError
        For an unknown ``name``, values that are not finite numbers, too many values or a
        ``v_max`` outside the road-speed range, each named.
    """
    _check_model_and_params(model, params)
    check_name(name)
    values = V.real_array(values, "values", ndim=1, min_size=1)
    V.at_most(values.size, MAX_VALUES,
              f"stability_boundaries: values holds {values.size} parameter values, one scan of "
              "the speed range each (about 15 ms)", "use fewer values (a smooth plot needs about 200)",
              limit_name="labkit.studies.MAX_VALUES")
    v_max = V.road_speed(v_max, "v_max")
    osc, div = np.full(values.shape, np.nan), np.full(values.shape, np.nan)
    for k, value in enumerate(values):
        osc[k], div[k] = _onsets(model, vary(params, name, float(value)), v_max)
    # the critical speed changes kind where the sign of (oscillatory - divergent) changes, a
    # missing branch counting as infinitely high; bisect each such interval on the parameter
    def side(o: float, v: float) -> float:  # +1: divergent first, -1: oscillatory first
        if np.isnan(o) and np.isnan(v):
            return np.nan
        return -1.0 if np.isnan(v) or o < v else 1.0

    sides = [side(o, v) for o, v in zip(osc, div, strict=True)]
    handover = []
    for k in range(len(values) - 1):
        if sides[k] * sides[k + 1] >= 0 or np.isnan(sides[k] * sides[k + 1]):
            continue
        lo, hi = float(values[k]), float(values[k + 1])
        for _ in range(60):  # to the last bits of the parameter
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if side(*_onsets(model, vary(params, name, mid), v_max)) == sides[k]:
                lo = mid
            else:
                hi = mid
        o, v = _onsets(model, vary(params, name, 0.5 * (lo + hi)), v_max)
        if np.isfinite(o) and np.isfinite(v):  # else a stable gap (both above v_max) was found
            handover.append((0.5 * (lo + hi), float(min(o, v))))
    return StabilityBoundaries(name, values, osc, div, v_max, tuple(handover))


def steady_state_cornering(params: Params) -> CorneringStatics:
    """Statics of a steady turn: hitch load, axle forces and the understeer gradient.

    In a steady turn with lateral acceleration ``a_y`` the trailer needs ``mt a_y`` sideways and
    has no yaw acceleration, so its moments about its CoM balance: the hitch force ``F_h`` and the
    trailer axle force ``F_t`` satisfy ``F_h + F_t = mt a_y`` and ``F_h l1t = F_t l2t``, hence
    ``F_h = mt (l2t / L_t) a_y``.  The car carries its own ``mc a_y`` plus that hitch force at the
    hitch, ``l3c`` behind its CoM; its two axles share both by moments about the CoM.  The slip
    angles are force / (2 k); the understeer gradient is ``K = (α_f - α_r) / a_y``.

    Parameters
    ----------
    params : Params

    Returns
    -------
    CorneringStatics
    """
    V.instance(params, "params", Params, "a labkit.Params (from labkit.load_params)")
    p = params
    L = p.l1c + p.l2c
    m_h = p.mt * p.l2t / p.Lt
    front = (p.mc * p.l2c + m_h * (p.l2c - p.l3c)) / L   # N per m/s^2
    rear = (p.mc * p.l1c + m_h * (p.l1c + p.l3c)) / L
    trailer = p.mt * p.l1t / p.Lt
    K = front / (2 * p.kf) - rear / (2 * p.kr)             # rad per m/s^2
    v_div = float(np.sqrt(-L / K)) if K < 0 else float("inf")
    return CorneringStatics(m_h, front, rear, trailer, K, v_div)


def divergence_boundary(model: LinearModel) -> DivergenceBoundary:
    r"""The speed where :math:`\det D(v_x) = 0`, solved in closed form with sympy.

    A real eigenvalue of :math:`A = M^{-1} D` is zero exactly where :math:`\det D = 0`
    (:math:`\det A = \det D / \det M`, and M is regular).  Cleared of its denominator, the
    determinant is a polynomial in :math:`v_x`; for the car–trailer it holds :math:`v_x^0` and
    :math:`v_x^2` only, so the boundary is one :math:`v_x^2`.

    Raises
    ------
    ModelError
        If the determinant is not of that form (then no single closed-form speed exists).
    """
    if not isinstance(getattr(model, "D", None), sp.MatrixBase):   # a LinearModel, or its like
        check_model(model)
    det = sp.factor(sp.together(model.D.det()))
    num, _ = sp.fraction(det)
    poly = sp.Poly(sp.expand(num), S.vx)
    coeffs = dict(zip((m[0] for m in poly.monoms()), poly.coeffs(), strict=True))
    if set(coeffs) != {0, 2}:
        raise ModelError(
            "divergence_boundary: det D(vx), cleared of its denominator, is not of the form "
            f"c0 + c2 vx^2 (it has the powers {sorted(coeffs)} of vx)")
    vx2 = sp.factor(-coeffs[0] / coeffs[2])
    return DivergenceBoundary(det, vx2)


def critical_speed_sensitivities(model: LinearModel, params: Params, rel_step: float = 1e-4,
                                 names: Any = None, v_max: float = 200.0) -> Sensitivities:
    """Percent change of the critical speed per percent change of each parameter.

    Central differences of ``ln v_crit`` against ``ln p``: ``(v(p(1+h)) - v(p(1-h))) / (2 h v)``.
    ``l2t`` is stepped by ``h L_t`` instead (its Table 1 value is zero), with ``l1t`` following so
    that ``L_t`` is kept, as when a load is moved.  Every other parameter is changed alone (a
    longer ``l1t`` makes the trailer longer).

    Parameters
    ----------
    model : LinearModel
    params : Params
    rel_step : float
        ``h`` [-]; 1e-4 keeps the truncation error (order ``h²`` times the third
        log-derivative) near 1e-6 even on the steep divergent branch, while the round-off of the
        critical speed (~1e-12 relative) adds only ~1e-8.  Accepted: :data:`REL_STEP_RANGE`.
    names : str or sequence of str, optional
        Parameters of Table 1 (one name as text is a list of one).  Default: all twelve.
    v_max : float
        Highest speed searched [m/s], at most 1e4 (``labkit._validate.SPEED_RANGE``).

    Raises
    ------
    ValueError
        For an unknown name (the nearest is suggested), a step outside :data:`REL_STEP_RANGE`
        or a bad ``v_max``; if the base parameters are stable up to ``v_max``, unstable at
        every speed, or the kind of instability changes within the step (no derivative there).
    """
    _check_model_and_params(model, params)
    names = tuple(PARAMETER_INFO) if names is None else V.names(names, "names", PARAMETER_INFO)
    rel_step = V.in_range(rel_step, "rel_step", *REL_STEP_RANGE)
    v_max = V.road_speed(v_max, "v_max")
    base = critical_speed(model, params, v_max=v_max)
    if base is None or base.vx == 0.0:
        raise ValueError("critical_speed_sensitivities: no critical speed at these parameters "
                         f"({'stable up to' if base is None else 'unstable from'} "
                         f"{v_max if base is None else 0:g} m/s)")
    out = []
    for name in names:
        if name == "l2t":
            step = rel_step * params.Lt
            ends = [params.with_trailer_com(params.l2t + s * step) for s in (1, -1)]
        else:
            value = getattr(params, name)
            ends = [params.replace(**{name: value * (1 + s * rel_step)}) for s in (1, -1)]
        crit = [critical_speed(model, p, v_max=v_max) for p in ends]
        if any(c is None or c.kind != base.kind for c in crit):
            raise ValueError(f"critical_speed_sensitivities: the kind of instability changes "
                             f"when {name} is stepped by {rel_step:g} (relative); no derivative")
        out.append((crit[0].vx - crit[1].vx) / (2 * rel_step * base.vx))
    return Sensitivities(names, np.array(out), base, rel_step)


# ---------------------------------------------------------------------------------------------


def _check_model_and_params(model: Any, params: Any) -> None:
    check_model(model)
    V.instance(params, "params", Params, "a labkit.Params (from load_params)")


def _onsets(model: LinearModel, params: Params, v_max: float) -> tuple[float, float]:
    """(oscillatory onset, divergent onset) [m/s] for one parameter set; NaN for none."""
    a = CP.scaled(model.charpoly_coefficients(params), v_max)  # a[i]: s^i, polynomial in vx/v_max

    def a0(t):
        return P.polyval(t, a[0])

    def delta3(t):
        return CP.delta3(a, t)

    def unstable(v):  # numbers of unstable (complex, real) eigenvalues at speed v
        eig = np.linalg.eigvals(model.state_space(params, v)[0])
        grows = eig.real > 0
        real = np.abs(eig.imag) <= 1e-9 * np.maximum(1.0, np.abs(eig))
        return int(np.sum(grows & ~real)), int(np.sum(grows & real))

    t = np.linspace(0.0, 1.0, _SCAN)[1:]
    low = unstable(t[0] * v_max)
    result = [0.0 if low[0] else np.nan, 0.0 if low[1] else np.nan]
    for which, fn in ((0, delta3), (1, a0)):
        if result[which] == 0.0:
            continue
        f = fn(t)
        for k in np.nonzero(f[:-1] * f[1:] < 0)[0]:
            root = brentq(fn, t[k], t[k + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
            v = root * v_max
            if unstable(v * (1 + _SIDE))[which] > unstable(v * (1 - _SIDE))[which]:
                result[which] = v
                break
    return result[0], result[1]


def describe_handover(bounds: StabilityBoundaries, params: Params) -> str:
    """Where the critical speed changes kind over the load position, as sentences to print.

    Notebook 04 draws the stability map over ``l2t`` and says what the best load position is;
    whether there is a hand-over at all depends on the parameters.  With one (or more), each is
    given with its speed and the share of the trailer's weight it puts on the hitch.  Without
    one, the sentence says what the map shows instead: a range of load positions where neither
    kind of instability starts below ``bounds.v_max`` (the branches do not meet inside the
    plot), or that the critical speed keeps one kind over the whole range.

    Parameters
    ----------
    bounds : StabilityBoundaries
        From :func:`stability_boundaries` with ``name="l2t"``.
    params : Params
        The base parameters (for the trailer length ``L_t``).

    Returns
    -------
    str
        One line per hand-over, or one line saying there is none and what is seen instead.

    Raises
    ------
    TypeError, ValueError
        For ``bounds`` that is not a StabilityBoundaries over ``"l2t"``, or ``params`` that is
        not a Params, naming the argument.
    """
    if not isinstance(bounds, StabilityBoundaries):
        raise TypeError(f"describe_handover: bounds must be a StabilityBoundaries (from "
                        f"labkit.studies.stability_boundaries), got {type(bounds).__name__}")
    if bounds.name != "l2t":
        raise ValueError(f"describe_handover: bounds must be over the load position "
                         f"(name 'l2t'), got {bounds.name!r}; use stability_boundaries(model, "
                         "params, 'l2t', values)")
    if not isinstance(params, Params):
        raise TypeError(f"describe_handover: params must be a labkit Params, got "
                        f"{type(params).__name__}")
    lines = [f"hand-over at l2t = {l2t:.3f} m: {v:.0f} m/s ({3.6 * v:.0f} km/h); "
             f"{100 * l2t / params.Lt:.1f} % of the trailer's weight then rests on the hitch"
             for l2t, v in bounds.handover]
    if lines:
        return "\n".join(lines)
    stable = np.isnan(bounds.critical)
    kinds = {k for k in bounds.kind if k != "stable"}
    if stable.any():
        gap = bounds.values[stable]
        return (f"no hand-over below {bounds.v_max:.0f} m/s for these parameters: from "
                f"l2t = {gap.min():.2f} m to {gap.max():.2f} m neither instability starts below "
                f"{bounds.v_max:.0f} m/s ({100 * gap.min() / params.Lt:.1f} to "
                f"{100 * gap.max() / params.Lt:.1f} % of the trailer's weight on the hitch): the "
                "snaking branch leaves the map before the divergent one comes down into it")
    only = ", ".join(sorted(kinds)) or "none"
    return (f"no hand-over for these parameters: the critical speed is of one kind ({only}) "
            f"over the whole range l2t = {bounds.values.min():g} to {bounds.values.max():g} m")
