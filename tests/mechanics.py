r"""An independent derivation of the nonlinear car–trailer model with sympy.physics.mechanics.

Kane's method on inertial coordinates ``q = [X, Y, psi_c, Gamma]`` (car CoM position, car
heading, hitch angle) with generalized speeds ``w = [vx, vy, Ozc, dGamma]`` defined by kinematic
differential equations (car-frame velocity of the car CoM, car yaw rate, hitch-angle rate).
Nothing here is shared with ``labkit``: positions are written with sympy vectors and
differentiated by sympy, partial velocities, mass matrix and forcing come from ``KanesMethod``.

Used by the tests (a) to check :func:`labkit.nonlinear_rhs` at random states and inputs,
(b) linearised exactly (symbolic Jacobian at straight driving) as a second, independent
derivation of the linear model, :func:`linear_state_space`, and (c) as the "evaluate the sympy
expressions at every step" baseline of ``benchmarks/bench_simulation.py``.

The derivation takes a few seconds; it is cached for the whole test session.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import sympy as sp
import sympy.physics.mechanics as me

PARAM_NAMES = ("mc", "Ic", "l1c", "l2c", "l3c", "mt", "It", "l1t", "l2t", "kf", "kr", "kt")


@functools.lru_cache(maxsize=1)
def derive() -> dict:
    """Derive the equations of motion; returns the sympy objects by name (cached)."""
    X, Y, psi, G = me.dynamicsymbols("X Y psi Gamma")
    vx, vy, r, dg = me.dynamicsymbols("v_x v_y Omega_zc dGamma")
    P = dict(zip(PARAM_NAMES, sp.symbols(PARAM_NAMES, real=True), strict=True))
    mc, Ic, l1c, l2c, l3c, mt, It, l1t, l2t = (P[k] for k in PARAM_NAMES[:9])
    df, dt, dM, Fx = sp.symbols("delta_f delta_t DeltaM F_x", real=True)
    Ff, Fr, Ft = sp.symbols("F_f F_r F_t", real=True)         # axle forces, tire model later

    N = me.ReferenceFrame("N")
    Cf = me.ReferenceFrame("C")
    Cf.orient_axis(N, N.z, psi)
    Tf = me.ReferenceFrame("T")
    Tf.orient_axis(Cf, Cf.z, G)                                # Γ = ψ_t − ψ_c
    Wf = me.ReferenceFrame("Wf")
    Wf.orient_axis(Cf, Cf.z, df)                               # steered front wheel
    Wt = me.ReferenceFrame("Wt")
    Wt.orient_axis(Tf, Tf.z, dt)                               # steered trailer wheel

    O = me.Point("O")
    O.set_vel(N, 0)
    Pc = O.locatenew("Pc", X * N.x + Y * N.y)
    Pf = Pc.locatenew("Pf", l1c * Cf.x)
    Pr = Pc.locatenew("Pr", -l2c * Cf.x)
    H = Pc.locatenew("H", -l3c * Cf.x)
    Pt = H.locatenew("Pt", -l1t * Tf.x)
    Pa = Pt.locatenew("Pa", -l2t * Tf.x)                       # l2t: CoM ahead of the axle
    for point in (Pc, Pf, Pr, H, Pt, Pa):
        point.set_vel(N, point.pos_from(O).dt(N))

    qd = [X.diff(), Y.diff(), psi.diff(), G.diff()]
    kd = [vx - Pc.vel(N).dot(Cf.x), vy - Pc.vel(N).dot(Cf.y), r - psi.diff(), dg - G.diff()]
    qd_sol = sp.solve(kd, qd, dict=True)[0]
    qd_sol = {k: sp.simplify(v) for k, v in qd_sol.items()}

    def in_u(expr):
        return sp.simplify(me.msubs(expr, qd_sol))

    car = me.RigidBody("car", Pc, Cf, mc, (me.inertia(Cf, 0, 0, Ic), Pc))
    trailer = me.RigidBody("trailer", Pt, Tf, mt, (me.inertia(Tf, 0, 0, It), Pt))
    loads = [
        (Pf, Ff * Wf.y), (Pr, Fr * Cf.y), (Pa, Ft * Wt.y), (Pc, Fx * Cf.x), (Cf, dM * Cf.z),
    ]
    kane = me.KanesMethod(N, q_ind=[X, Y, psi, G], u_ind=[vx, vy, r, dg], kd_eqs=kd)
    kane.kanes_equations([car, trailer], loads)

    # slip angles α = δ − arctan(v_lat / v_long), each in its body's frame
    def components(point, frame):
        v = point.vel(N)
        return in_u(v.dot(frame.x)), in_u(v.dot(frame.y))

    (vfx, vfy), (vrx, vry), (vax, vay) = (components(Pf, Cf), components(Pr, Cf),
                                          components(Pa, Tf))
    slips = [df - sp.atan(vfy / vfx), -sp.atan(vry / vrx), dt - sp.atan(vay / vax)]
    return {
        "q": [X, Y, psi, G], "w": [vx, vy, r, dg], "params": P, "inputs": [df, dt, dM, Fx],
        "forces": [Ff, Fr, Ft], "M": kane.mass_matrix, "f": kane.forcing,
        "qdot": [qd_sol[v] for v in qd], "slips": slips,
    }


@functools.lru_cache(maxsize=1)
def _compiled():
    """Lambdified slips, mass matrix and forcing: ``(params, q, w, inputs, forces) -> numbers``."""
    d = derive()
    dyn = {s: sp.Symbol(f"_{k}") for k, s in enumerate(d["q"] + d["w"])}
    args = [*(dyn[s] for s in d["q"] + d["w"]), *d["params"].values(), *d["inputs"], *d["forces"]]

    def fn(expr):
        return sp.lambdify(args, me.msubs(expr, dyn), modules="numpy", cse=True)

    return {"slips": fn(sp.Matrix(d["slips"])), "M": fn(d["M"]), "f": fn(d["f"]),
            "qdot": fn(sp.Matrix(d["qdot"]))}


def rhs(params, y, u, tire=None) -> np.ndarray:
    """``dy/dt`` for ``y = [vx, vy, Ozc, dGamma, Gamma, X, Y, psi_c]`` and ``u = [δf, δt, ΔM, Fx]``.

    Parameters
    ----------
    params : labkit.Params
    tire : callable, optional
        ``tire(alpha, axle) -> F`` with ``axle`` in ``("f", "r", "t")``; default ``2 k α``.
    """
    c = _compiled()
    vx, vy, r, dg, G, X, Y, psi = (float(v) for v in y)
    p = [getattr(params, k) for k in PARAM_NAMES]
    base = [X, Y, psi, G, vx, vy, r, dg, *p, *(float(v) for v in u)]
    alpha = np.asarray(c["slips"](*base, 0.0, 0.0, 0.0), dtype=float).ravel()
    if tire is None:
        forces = [2 * params.kf * alpha[0], 2 * params.kr * alpha[1], 2 * params.kt * alpha[2]]
    else:
        forces = [tire(a, axle) for a, axle in zip(alpha, "frt", strict=True)]
    args = [*base, *forces]
    wdot = np.linalg.solve(np.asarray(c["M"](*args), dtype=float),
                           np.asarray(c["f"](*args), dtype=float).ravel())
    qdot = np.asarray(c["qdot"](*args), dtype=float).ravel()   # [dX, dY, dpsi, dGamma]
    return np.array([*wdot, qdot[3], qdot[0], qdot[1], qdot[2]])


@functools.lru_cache(maxsize=1)
def _plain():
    """The equations with plain symbols in place of q(t), w(t), ready for ``xreplace``."""
    d = derive()
    names = {s: sp.Symbol(f"_{k}") for k, s in enumerate(d["q"] + d["w"])}
    return {"states": [names[s] for s in d["q"] + d["w"]],
            "slips": [me.msubs(e, names) for e in d["slips"]],
            "M": me.msubs(d["M"], names), "f": me.msubs(d["f"], names),
            "qdot": [me.msubs(e, names) for e in d["qdot"]]}


def rhs_evaluate(params, y, u) -> np.ndarray:
    """Like :func:`rhs` (linear tires), but evaluating the sympy expressions themselves.

    The straightforward approach: substitute the numbers into the symbolic slip angles, mass
    matrix and forcing at every call (``xreplace``, the cheapest sympy substitution), then solve
    with numpy.  About a thousand times slower than :func:`rhs`; the benchmark baseline.
    """
    d, e = derive(), _plain()
    vx, vy, r, dg, G, X, Y, psi = (float(v) for v in y)
    values = dict(zip(e["states"], map(sp.Float, (X, Y, psi, G, vx, vy, r, dg)), strict=True))
    values.update({d["params"][k]: sp.Float(getattr(params, k)) for k in PARAM_NAMES})
    values.update(zip(d["inputs"], (sp.Float(float(v)) for v in u), strict=True))
    alpha = [float(a.xreplace(values)) for a in e["slips"]]
    k = (params.kf, params.kr, params.kt)
    values.update(zip(d["forces"], (sp.Float(2 * ki * ai) for ki, ai in zip(k, alpha, strict=True)),
                      strict=True))
    M = np.array(e["M"].xreplace(values), dtype=float)
    f = np.array(e["f"].xreplace(values), dtype=float).ravel()
    qdot = [float(q.xreplace(values)) for q in e["qdot"]]
    return np.array([*np.linalg.solve(M, f), qdot[3], qdot[0], qdot[1], qdot[2]])


@functools.lru_cache(maxsize=1)
def _linearised():
    """Exact Jacobians of the forcing at straight driving, compiled in (params, vx)."""
    d = derive()
    X, Y, psi, G = d["q"]
    vx, vy, r, dg = d["w"]
    P = d["params"]
    forces = dict(zip(d["forces"], (2 * P["kf"] * d["slips"][0], 2 * P["kr"] * d["slips"][1],
                                    2 * P["kt"] * d["slips"][2]), strict=True))
    f = d["f"].subs(forces)
    states = [vy, r, dg, G]
    inputs = d["inputs"][:3]
    v = sp.Symbol("v", positive=True)
    point = {vx: v, vy: 0, r: 0, dg: 0, G: 0, psi: 0, X: 0, Y: 0,
             **{s: 0 for s in d["inputs"]}}

    def at_point(expr):
        return me.msubs(expr, point)

    Jx = at_point(f.jacobian(states))
    Ju = at_point(f.jacobian(inputs))
    f0 = at_point(f)
    M0 = at_point(d["M"])
    args = [*P.values(), v]
    return sp.lambdify(args, [M0, Jx, Ju, f0], modules="numpy", cse=True)


def linear_state_space(params, vx: float) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (4, 4) and ``B`` (4, 3) on ``x = [vy, Ozc, dGamma, Gamma]``, ``u = [δf, δt, ΔM]``.

    The mechanics model with linear tires, linearised exactly at straight driving at ``vx``.
    The ``vx`` equation decouples there (checked: its row of the Jacobian is zero).
    """
    M0, Jx, Ju, f0 = (np.asarray(m, dtype=float) for m in _linearised()(
        *(getattr(params, k) for k in PARAM_NAMES), float(vx)))
    if not np.allclose(f0, 0.0, atol=1e-9):
        raise AssertionError(f"straight driving is not an equilibrium: forcing {f0.ravel()}")
    Aw = np.linalg.solve(M0, Jx)      # d(wdot)/dx, rows vx, vy, Ozc, dGamma
    Bw = np.linalg.solve(M0, Ju)
    if np.abs(Aw[0]).max() > 1e-9 * max(1.0, np.abs(Aw).max()) or np.abs(Bw[0]).max() > 1e-12 * max(
            1.0, np.abs(Bw).max()):
        raise AssertionError("the vx equation does not decouple at straight driving")
    A = np.vstack([Aw[1:], [0.0, 0.0, 1.0, 0.0]])
    B = np.vstack([Bw[1:], np.zeros(3)])
    return A, B


def tire_brush(C: float, Fmax: float, alpha: float) -> float:
    """Brush (Fiala) axle force written out for the tests: slope C at 0, limit ±Fmax."""
    a_sl = 3 * Fmax / C
    if abs(alpha) >= a_sl:
        return math.copysign(Fmax, alpha)
    return C * alpha - C**2 / (3 * Fmax) * abs(alpha) * alpha + C**3 / (27 * Fmax**2) * alpha**3
