r"""Private numeric kernel of :mod:`labkit.simulation`: equations of motion, inputs, integration.

The equations of motion: the generalized speeds are :math:`w = [v_x, v_{y,c}, \Omega_{z,c},
\dot\Gamma]` (car-frame velocity of the car CoM, car yaw rate, hitch-angle rate).  Velocities of
every body CoM and tire contact point are written as :math:`v_P = J_P(\Gamma)\, w` (partial
velocities), which gives the mass matrix :math:`\sum m J^T J + I\, \omega_w^T \omega_w` and the
generalized forces :math:`\sum J^T F` minus velocity-product (centripetal/Coriolis) terms —
Kane's method done with numbers.  Slip angles are :math:`\alpha = \delta -
\arctan(v_{lat}/v_{long})` in each axle's body frame; tire forces are :math:`2 k \alpha` (default)
or a friction-limited brush tire, resolved with the cosine and sine of the steering and hitch
angles.

Everything on the integrator's hot path works on plain Python floats (no numpy scalars, no
arrays): at ~10 µs per right-hand side a 20 s run takes a few thousand evaluations.
"""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any

import numpy as np

from . import _names
from . import _validate as V
from .params import Params

#: the nonlinear state: vx, then the linear model's four states, then the car's ground pose
STATE_NAMES = ("vx", *_names.STATE_NAMES, "X", "Y", "psi_c")
#: the linear model's three inputs and the longitudinal force on the car
INPUT_NAMES = (*_names.INPUT_NAMES, "Fx")
GRAVITY = 9.81  # [m/s^2], for the static axle loads of the saturating tire

_atan2, _cos, _sin, _isfinite = math.atan2, math.cos, math.sin, math.isfinite


# ---------------------------------------------------------------------------------------------
# equations of motion


def axle_loads(p: Params) -> tuple[float, float, float]:
    """Static vertical loads of the front, rear and trailer axles [N] (hitch load included)."""
    Lt = p.l1t + p.l2t
    wheelbase = p.l1c + p.l2c
    if not Lt > 0:
        raise ValueError(
            f"axle loads: the trailer length L_t = l1t + l2t = {Lt:g} m must be positive "
            f"(l2t = {p.l2t:g} m puts the trailer axle at or ahead of the hitch)")
    if not wheelbase > 0:
        raise ValueError(f"axle loads: the wheelbase l1c + l2c = {wheelbase:g} m must be positive")
    Ft = p.mt * GRAVITY * p.l1t / Lt              # trailer: moments about the hitch
    Fh = p.mt * GRAVITY - Ft                      # the trailer's weight carried by the hitch
    Ff = (p.mc * GRAVITY * p.l2c - Fh * (p.l3c - p.l2c)) / wheelbase  # moments about the rear axle
    Fr = p.mc * GRAVITY + Fh - Ff
    return Ff, Fr, Ft


def brush_tire(C: float, Fmax: float):
    """Brush (Fiala) axle force ``F(α)``: slope ``C`` at 0, saturating at ``±Fmax`` [N]."""
    a_sl = 3.0 * Fmax / C
    c2 = C * C / (3.0 * Fmax)
    c3 = C**3 / (27.0 * Fmax * Fmax)

    def force(alpha: float) -> float:
        if alpha >= a_sl:
            return Fmax
        if alpha <= -a_sl:
            return -Fmax
        return alpha * (C - c2 * abs(alpha) + c3 * alpha * alpha)

    return force


def slip_angle_function(p: Params):
    """Return ``slips(vx, vy, r, dg, G, delta_f, delta_t) -> (alpha_f, alpha_r, alpha_t)`` [rad].

    The slip angle of each axle in its own body frame, ``delta - atan2(v_lat, |v_long|)``: the
    angle between the wheel's heading and the direction its contact point moves in (the front
    and trailer wheels steered by ``delta_f`` and ``delta_t``).  The dynamics take their tire
    forces from these angles, and :func:`labkit.simulate` stops a run with linear tires when one
    leaves the range of that tire law (``MAX_SLIP_ANGLE`` in :mod:`labkit.simulation`).
    """
    l1c, l2c, l3c, Lt = p.l1c, p.l2c, p.l3c, p.l1t + p.l2t

    def slips(vx, vy, r, dg, G, df, dt):
        c, s = _cos(G), _sin(G)
        rt = r + dg                                   # trailer yaw rate
        avx = abs(vx)
        af = df - _atan2(vy + l1c * r, avx)
        ar = -_atan2(vy - l2c * r, avx)
        ax_ = vx + Lt * s * rt                        # trailer axle velocity, car frame
        ay_ = vy - l3c * r - Lt * c * rt
        vlong, vlat = c * ax_ + s * ay_, c * ay_ - s * ax_
        return af, ar, dt - _atan2(vlat, abs(vlong))

    return slips


def make_dynamics(p: Params, tire: str = "linear", mu: float = 1.0):
    """Return ``dyn(vx, vy, r, dg, G, delta_f, delta_t, DeltaM, Fx) -> [dvx, dvy, dr, ddg]``.

    Generalized speeds w = [vx, vy, r = Ω_zc, dg = Γ̇]; all vectors in car-frame components.
    Partial velocities (columns: vx, vy, r, dg):  car CoM [[1,0,0,0],[0,1,0,0]]; front and rear
    axle [[1,0,0,0],[0,1,±l,0]]; a trailer point at distance ``l`` behind the hitch
    [[1,0,l s,l s],[0,1,-l3c-l c,-l c]] with c, s = cos Γ, sin Γ.  Mass matrix
    Σ m JᵀJ + I ωᵀω, forcing Σ Jᵀ F − Σ m Jᵀ(J̇ w + r ẑ×v).  ``tire`` and ``mu`` are checked here.
    """
    tire = V.choice(tire, "tire", ("linear", "saturating"))
    mu = V.positive(mu, "mu")
    mc, Ic, l1c, l2c, l3c = p.mc, p.Ic, p.l1c, p.l2c, p.l3c
    mt, It, l1t, l2t = p.mt, p.It, p.l1t, p.l2t
    Lt = l1t + l2t
    Cf, Cr, Ct = 2 * p.kf, 2 * p.kr, 2 * p.kt
    m_sum = mc + mt
    if tire == "saturating":
        loads = axle_loads(p)
        if min(loads) <= 0:
            raise ValueError(
                f"saturating tire: an axle carries no load (static loads front, rear, trailer = "
                f"{loads[0]:.0f}, {loads[1]:.0f}, {loads[2]:.0f} N); check l2t and the masses")
        tf, tr, tt = (brush_tire(C, mu * Fz) for C, Fz in zip((Cf, Cr, Ct), loads, strict=True))
    else:
        tf = tr = tt = None

    slips = slip_angle_function(p)

    def dyn(vx, vy, r, dg, G, df, dt, dM, Fx):
        c, s = _cos(G), _sin(G)
        rt = r + dg                                   # trailer yaw rate
        af, ar, at = slips(vx, vy, r, dg, G, df, dt)  # in each axle's body frame
        if tf is None:
            Ff, Fr, Ft = Cf * af, Cr * ar, Ct * at
        else:
            Ff, Fr, Ft = tf(af), tr(ar), tt(at)
        # forces in car-frame components
        Ffx, Ffy = -Ff * _sin(df), Ff * _cos(df)
        ftx, fty = -Ft * _sin(dt), Ft * _cos(dt)      # trailer frame
        Ftx, Fty = c * ftx - s * fty, s * ftx + c * fty
        # partial velocities of the trailer CoM (a, b, d) and axle (aa, ba, da)
        a, b, d = l1t * s, -l3c - l1t * c, -l1t * c
        aa, ba, da = Lt * s, -l3c - Lt * c, -Lt * c
        # velocity-product part of the trailer CoM acceleration
        btx = -r * (vy - l3c * r) + l1t * c * rt * rt
        bty = r * vx + l1t * s * rt * rt
        F0 = Ffx + Ftx + Fx + mc * r * vy - mt * btx
        F1 = Ffy + Fr + Fty - mc * r * vx - mt * bty
        F2 = l1c * Ffy - l2c * Fr + aa * Ftx + ba * Fty + dM - mt * (a * btx + b * bty)
        F3 = aa * Ftx + da * Fty - mt * (a * btx + d * bty)
        # symmetric positive-definite mass matrix (m01 = 0), solved by elimination
        m02 = mt * a
        m12, m13 = mt * b, mt * d
        m22 = Ic + It + mt * (a * a + b * b)
        m23 = It + mt * (a * a + b * d)
        m33 = It + mt * (a * a + d * d)
        l20 = m02 / m_sum
        m22 -= l20 * m02
        m23 -= l20 * m02
        m33 -= l20 * m02
        F2 -= l20 * F0
        F3 -= l20 * F0
        l21, l31 = m12 / m_sum, m13 / m_sum
        m22 -= l21 * m12
        m23 -= l21 * m13
        m33 -= l31 * m13
        F2 -= l21 * F1
        F3 -= l31 * F1
        l32 = m23 / m22
        w3 = (F3 - l32 * F2) / (m33 - l32 * m23)
        w2 = (F2 - m23 * w3) / m22
        w1 = (F1 - m12 * w2 - m13 * w3) / m_sum
        w0 = (F0 - m02 * (w2 + w3)) / m_sum
        return [w0, w1, w2, w3]

    return dyn


def kinematics(vx, vy, r, dg, psi):
    """``[dΓ/dt, dX/dt, dY/dt, dψ_c/dt]`` from the car-frame velocities."""
    c, s = _cos(psi), _sin(psi)
    return [dg, vx * c - vy * s, vx * s + vy * c, r]


# ---------------------------------------------------------------------------------------------
# inputs


class InputError(ValueError):
    """An input function returned something that is not a finite number."""


def make_inputs(specs: dict[str, Any], feedback: Any, feedback_inputs: Any, limits: Any,
                fixed: dict[str, str] | None = None):
    """Return ``u_fn(t, y) -> [delta_f, delta_t, DeltaM, Fx]`` and the inputs' breakpoints.

    ``feedback`` is a gain ``L`` or an LQRDesign (duck-typed: ``L`` and ``inputs``, the inputs
    its ``L`` drives).  ``fixed`` maps input names held at their open-loop value (the linear
    model's ``Fx``) to the reason: feedback on them is refused with that reason, limits on them
    are checked but not applied (so the reported input is the one applied).
    """
    fixed = fixed or {}
    feedback, feedback_inputs = _design_gain(feedback, feedback_inputs)
    const = [0.0] * 4
    funcs: list[tuple[int, Any, bool]] = []   # (index, function, takes_state)
    breaks: list[float] = []
    for k, name in enumerate(INPUT_NAMES):
        spec = specs[name]
        if spec is None:
            continue
        if callable(spec):
            funcs.append((k, spec, _takes_state(spec, name)))
            breaks.extend(float(b) for b in getattr(spec, "breakpoints", ()))
        else:
            const[k] = _number(spec, name)
    gains = _feedback(feedback, feedback_inputs, fixed)
    bounds = [b for b in _limits(limits) if INPUT_NAMES[b[0]] not in fixed]

    state_funcs = any(with_y for _, _, with_y in funcs)

    def u_fn(t, y):
        u = const[:]
        # a function of the state gets its own copy: writing into it cannot change the run
        y_in = np.array(y, dtype=float) if state_funcs else y
        for k, f, with_y in funcs:
            value = f(t, y_in) if with_y else f(t)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise InputError(f"input {INPUT_NAMES[k]} returned {value!r} at t = {t:.6g} s; "
                                 "it must return one number") from None
            if not _isfinite(value):
                raise InputError(f"input {INPUT_NAMES[k]} returned {value} at t = {t:.6g} s")
            u[k] = value
        if gains:
            x1, x2, x3, x4 = y[1], y[2], y[3], y[4]
            for k, g1, g2, g3, g4 in gains:
                u[k] -= g1 * x1 + g2 * x2 + g3 * x3 + g4 * x4
        for k, lo, hi in bounds:
            u[k] = lo if u[k] < lo else hi if u[k] > hi else u[k]
        return u

    return u_fn, breaks


def applied_inputs(u_fn, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The inputs at each output point, shape (n, 4)."""
    return np.array([u_fn(float(tk), yk) for tk, yk in zip(t, y, strict=True)]).reshape(-1, 4)


def _takes_state(f: Any, name: str) -> bool:
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        return False
    params = [q for q in sig.parameters.values()
              if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD) and q.default is q.empty]
    if any(q.kind == q.VAR_POSITIONAL for q in sig.parameters.values()) and len(params) < 2:
        return True   # f(*args) or f(t, *rest): give it (t, y)
    if len(params) == 1:
        return False
    if len(params) == 2:
        return True
    raise ValueError(f"{name} must be a number, a function f(t) or a function f(t, y); "
                     f"{getattr(f, '__name__', f)!r} takes {len(params)} required arguments")


def _number(value: Any, name: str) -> float:
    return V.real(value, name, what="a number or a function of t (or of t and y)")


def _design_gain(feedback: Any, names: Any) -> tuple[Any, Any]:
    """An LQRDesign gives its gain and the inputs it drives; a gain is passed on as it is."""
    if hasattr(feedback, "L") and hasattr(feedback, "inputs"):
        if names is not None and tuple([names] if isinstance(names, str) else names) != feedback.inputs:
            raise ValueError(f"feedback_inputs={names!r} contradicts the design, which drives "
                             f"{feedback.inputs}; leave feedback_inputs out")
        return feedback.L, feedback.inputs
    return feedback, names


def _feedback(L: Any, names: Any, fixed: dict[str, str]) -> list[tuple]:
    if L is None:
        if names is not None:
            raise ValueError("feedback_inputs given without a feedback gain L")
        return []
    L = V.real_array(L, "feedback gain L", finite=False)
    if L.ndim == 1:
        L = L[None, :]
    if L.ndim != 2 or L.shape[1] != 4:
        x = ", ".join(_names.STATE_NAMES)
        raise ValueError(f"feedback gain L must have shape (n_inputs, 4) for x = [{x}], got shape "
                         f"{L.shape}")
    if not np.all(np.isfinite(L)):
        i, j = np.argwhere(~np.isfinite(L))[0]
        raise ValueError(f"feedback gain L must be finite, got {L[i, j]} in row {i}, column {j}")
    if names is None:
        if L.shape[0] != 3:
            raise ValueError(
                f"feedback gain L has {L.shape[0]} row(s): say which inputs they drive, e.g. "
                "feedback_inputs='delta_t' (only a 3-row L defaults to delta_f, delta_t, DeltaM)")
        names = INPUT_NAMES[:3]
    names = [names] if isinstance(names, str) else list(names)
    if len(names) != L.shape[0]:
        raise ValueError(f"feedback_inputs names {len(names)} input(s) but L has {L.shape[0]} "
                         f"row(s) (shape {L.shape})")
    for n in names:
        if n not in INPUT_NAMES:
            raise ValueError(f"feedback_inputs: unknown input {n!r}; choose from {INPUT_NAMES}")
    if len(set(names)) != len(names):
        raise ValueError(f"feedback_inputs lists an input twice: {names}")
    for n in names:
        if n in fixed:
            raise ValueError(f"feedback_inputs: {n!r}: {fixed[n]}")
    return [(INPUT_NAMES.index(n), *row) for n, row in zip(names, L.tolist(), strict=True)]


def _limits(limits: Any) -> list[tuple[int, float, float]]:
    if limits is None:
        return []
    if not isinstance(limits, dict):
        raise ValueError(f"limits must be a dict such as {{'delta_t': 0.2}}, got {limits!r}")
    out = []
    for name, value in limits.items():
        if name not in INPUT_NAMES:
            raise ValueError(f"limits: unknown input {name!r}; choose from {INPUT_NAMES}")
        if np.ndim(value) == 0:
            hi = _number(value, f"limits[{name!r}]")
            lo = -hi
        else:
            pair = V.real_array(value, f"limits[{name!r}]", finite=False).ravel()
            if pair.size != 2:
                raise ValueError(f"limits[{name!r}] must be a number a or a pair (low, high)")
            lo, hi = (_number(v, f"limits[{name!r}]") for v in pair)
        if not lo < hi:
            raise ValueError(f"limits[{name!r}]: need low < high, got ({lo:g}, {hi:g})")
        out.append((INPUT_NAMES.index(name), lo, hi))
    return out


# ---------------------------------------------------------------------------------------------
# integration


def integrate(rhs, y0, t_grid, breaks, stop, rtol, atol, max_step, chunk=2.0, describe=None):
    """Integrate with LSODA over ``t_grid``, restarting at input breakpoints, stopping on events.

    Returns ``t, y, status, message``.  The run is cut into pieces (at breakpoints and at most
    ``chunk`` seconds long) so that an event is found soon after it happens; its time is then
    refined by bisection to 1e-9 s.  ``stop(ts, ys)`` takes times of shape (m,) and the states
    at them, shape (m, 8), and returns ``(index of the first row that ends the run, status
    name)`` or None.  ``describe(status, t, y)``, if given, words the message of an event
    status it knows (None for the others, which get the messages written here).
    """
    from scipy.integrate import ODEintWarning, odeint

    t_end = float(t_grid[-1])
    knots = {0.0, t_end}
    for b in breaks:              # a breakpoint next to an output time is moved onto it
        if 0.0 < b < t_end:
            i = int(np.searchsorted(t_grid, b))
            near = min((t_grid[j] for j in (i - 1, i) if 0 <= j < len(t_grid)),
                       key=lambda tj: abs(tj - b))
            knots.add(float(near) if abs(near - b) < 1e-9 else float(b))
    # chunk ends on output times, so they need no extra output point
    step = max(1, int(round(chunk / max(float(t_grid[1] - t_grid[0]), 1e-12)))) if len(t_grid) > 1 else 1
    knots |= set(t_grid[step::step].tolist())
    knots = sorted(knots)
    opts = dict(rtol=rtol, atol=atol, hmax=max_step, mxstep=100_000, full_output=True)

    def solve(y_start, times):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ODEintWarning)
            try:
                ys, info = odeint(rhs, y_start, times, tcrit=[times[-1]], **opts)
            except InputError as exc:
                raise ValueError(str(exc)) from None
        ok = info["message"] == "Integration successful."
        return ys, ok, info["message"]

    ts, ys = [np.zeros(1)], [np.asarray(y0, dtype=float)[None, :]]
    on_grid = set(t_grid.tolist())
    y_start = ys[0][0]
    # each piece's output times by bisection (linear total cost, not a scan of the grid per piece)
    starts = np.searchsorted(t_grid, knots[:-1], side="right")
    stops = np.searchsorted(t_grid, knots[1:], side="left")
    for a, b, i0, i1 in zip(knots[:-1], knots[1:], starts, stops, strict=True):
        inner = t_grid[i0:i1]
        times = np.concatenate([[a], inner, [b]])
        seg, ok, message = solve(y_start, times)
        if not ok or not np.all(np.isfinite(seg)):
            return (*_stack(ts, ys), "solver_failure",
                    f"the integrator stopped between t = {a:g} s and {b:g} s: {message.strip()}")
        event = stop(times[1:], seg[1:])
        if event is not None:
            k = event[0] + 1
            t_ev, y_ev, status = _refine(solve, stop, times[k - 1], seg[k - 1], times[k])
            ts += [times[1:k], np.array([t_ev])]
            ys += [seg[1:k], y_ev[None, :]]
            text = describe(status, t_ev, y_ev) if describe is not None else None
            return (*_stack(ts, ys), status, text or _event_message(status, t_ev, y_ev))
        end = len(times) if b in on_grid else len(times) - 1   # breakpoints are not outputs
        ts.append(times[1:end])
        ys.append(seg[1:end])
        y_start = seg[-1]
    return (*_stack(ts, ys), "end_time", f"reached the end time t = {t_end:g} s")


def _stack(ts, ys):
    return np.concatenate(ts), np.concatenate(ys)


def _refine(solve, stop, ta, ya, tb):
    """Bisect for the first time in (ta, tb] at which ``stop`` fires; return (t, y, status)."""
    lo, hi = float(ta), float(tb)
    y_hi = status = None
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        seg, ok, _ = solve(ya, np.array([ta, mid]))
        event = stop(np.array([mid]), seg[-1:]) if ok else (0, None)
        if event is None:
            lo = mid
        else:
            hi = mid
            if ok:
                y_hi, status = seg[-1], event[1]
    if y_hi is None:
        y_hi = solve(ya, np.array([ta, hi]))[0][-1]
        status = (stop(np.array([hi]), y_hi[None, :]) or (0, "solver_failure"))[1]
    return hi, y_hi, status


def _event_message(status: str, t: float, y: np.ndarray) -> str:
    if status == "jackknife":
        return f"jackknife: |Gamma| reached {math.degrees(abs(y[4])):.1f} deg at t = {t:.4f} s"
    text = f"the car's longitudinal velocity vx fell below 1e-3 m/s at t = {t:.4f} s"
    speed = math.hypot(y[0], y[1])
    if speed > 0.1:
        text += f" (it still moves at {speed:.1f} m/s: sliding sideways or spinning)"
    return text
