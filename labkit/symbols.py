r"""The notation of the lab as sympy symbols.

Sign convention (as in the course's own files)
-----------------------------------------------
* Lateral forces and velocities are positive to the left, yaw angles and rates positive
  counter-clockwise seen from above.
* The hitch angle is the trailer's yaw minus the car's yaw, :math:`\Gamma = \psi_t - \psi_c`
  (positive when the trailer is turned counter-clockwise relative to the car).
* ``l2t`` is measured from the trailer CoM back to its axle (positive: CoM ahead of the axle);
  ``l3c`` from the car CoM back to the hitch.
* Tire forces per axle are :math:`F_{y,i} = 2 k_i \alpha_i`.

State, inputs and derivatives
-----------------------------
``x = Matrix([vyc, Ozc, dGamma, Gamma])`` is the state :math:`[v_{y,c}, \Omega_{z,c}, \dot\Gamma,
\Gamma]`.  ``xdot = Matrix([vyc_dot, Ozc_dot, dGamma_dot, Gamma_dot])`` holds the symbols for its
time derivative; note that ``Gamma_dot`` (the derivative of the fourth state, shown as
:math:`\frac{d\Gamma}{dt}`) and ``dGamma`` (the third state :math:`\dot\Gamma`) are different
symbols, which is why one of the four equations is ``0 = -Gamma_dot + dGamma``.  The inputs are
``u = Matrix([delta_f, delta_t, DeltaM])``; the speed ``vx`` and the twelve parameters of
``params.yaml`` (``mc, Ic, l1c, l2c, l3c, mt, It, l1t, l2t, kf, kr, kt``) are symbols too.

Intermediate quantities that the derivation names (tire and hitch forces, slip angles, the
trailer's own velocities) have symbols here as well, so the equations can be written step by step
and then combined with ``.subs``.
"""

from __future__ import annotations

import sympy as sp

from .params import PARAMETER_INFO

__all__ = [
    "x", "xdot", "u", "vx", "vyc", "Ozc", "dGamma", "Gamma",
    "vyc_dot", "Ozc_dot", "dGamma_dot", "Gamma_dot",
    "delta_f", "delta_t", "DeltaM",
    "mc", "Ic", "l1c", "l2c", "l3c", "mt", "It", "l1t", "l2t", "kf", "kr", "kt",
    "Fyf", "Fyr", "Fyt", "Fyhc", "Fyht", "alpha_f", "alpha_r", "alpha_t",
    "vyt", "Ozt", "vyt_dot", "Ozt_dot",
    "PARAMETERS", "STATES", "STATE_DERIVATIVES", "INPUTS", "INTERMEDIATES", "NOTATION",
    "SPELLINGS",
]

# -- state and its derivative -------------------------------------------------------------------
vyc = sp.Symbol("v_{y,c}", real=True)
Ozc = sp.Symbol(r"\Omega_{z,c}", real=True)
dGamma = sp.Symbol(r"\dot{\Gamma}", real=True)
Gamma = sp.Symbol(r"\Gamma", real=True)

vyc_dot = sp.Symbol(r"\dot{v}_{y,c}", real=True)
Ozc_dot = sp.Symbol(r"\dot{\Omega}_{z,c}", real=True)
dGamma_dot = sp.Symbol(r"\ddot{\Gamma}", real=True)
Gamma_dot = sp.Symbol(r"\frac{d\Gamma}{dt}", real=True)

x = sp.Matrix([vyc, Ozc, dGamma, Gamma])
xdot = sp.Matrix([vyc_dot, Ozc_dot, dGamma_dot, Gamma_dot])

# -- inputs and speed ---------------------------------------------------------------------------
delta_f = sp.Symbol(r"\delta_f", real=True)
delta_t = sp.Symbol(r"\delta_t", real=True)
DeltaM = sp.Symbol(r"\Delta M", real=True)
u = sp.Matrix([delta_f, delta_t, DeltaM])
vx = sp.Symbol("v_x", positive=True)

# -- parameters (one symbol per params.yaml key; l2t may be negative) ----------------------------
_LATEX = {
    "mc": "m_c", "Ic": "I_c", "l1c": "l_{1,c}", "l2c": "l_{2,c}", "l3c": "l_{3,c}",
    "mt": "m_t", "It": "I_t", "l1t": "l_{1,t}", "l2t": "l_{2,t}",
    "kf": "k_f", "kr": "k_r", "kt": "k_t",
}
PARAMETERS: dict[str, sp.Symbol] = {
    name: sp.Symbol(_LATEX[name], real=True, positive=name != "l2t") for name in PARAMETER_INFO
}
mc, Ic, l1c, l2c, l3c, mt, It, l1t, l2t, kf, kr, kt = PARAMETERS.values()

# -- named intermediate quantities ---------------------------------------------------------------
Fyf = sp.Symbol("F_{y,f}", real=True)
Fyr = sp.Symbol("F_{y,r}", real=True)
Fyt = sp.Symbol("F_{y,t}", real=True)
Fyhc = sp.Symbol("F_{y,hc}", real=True)
Fyht = sp.Symbol("F_{y,ht}", real=True)
alpha_f = sp.Symbol(r"\alpha_f", real=True)
alpha_r = sp.Symbol(r"\alpha_r", real=True)
alpha_t = sp.Symbol(r"\alpha_t", real=True)
vyt = sp.Symbol("v_{y,t}", real=True)
Ozt = sp.Symbol(r"\Omega_{z,t}", real=True)
vyt_dot = sp.Symbol(r"\dot{v}_{y,t}", real=True)
Ozt_dot = sp.Symbol(r"\dot{\Omega}_{z,t}", real=True)

STATES = tuple(x)
STATE_DERIVATIVES = tuple(xdot)
INPUTS = tuple(u)

# code name -> (symbol, unit, meaning): the notation table of notebook 01 is built from this.
NOTATION: dict[str, tuple[sp.Symbol, str, str]] = {
    "vyc": (vyc, "m/s", "car lateral velocity at its CoM (state x1)"),
    "Ozc": (Ozc, "rad/s", "car yaw rate (state x2)"),
    "dGamma": (dGamma, "rad/s", "hitch-angle rate (state x3)"),
    "Gamma": (Gamma, "rad", "hitch angle, trailer yaw minus car yaw (state x4)"),
    "vyc_dot": (vyc_dot, "m/s^2", "time derivative of x1"),
    "Ozc_dot": (Ozc_dot, "rad/s^2", "time derivative of x2"),
    "dGamma_dot": (dGamma_dot, "rad/s^2", "time derivative of x3"),
    "Gamma_dot": (Gamma_dot, "rad/s", "time derivative of x4 (equals x3)"),
    "delta_f": (delta_f, "rad", "front steering angle (input)"),
    "delta_t": (delta_t, "rad", "trailer steering angle (input)"),
    "DeltaM": (DeltaM, "N m", "torque-vectoring yaw moment on the car (input)"),
    "vx": (vx, "m/s", "forward speed (constant in the linear model)"),
    **{name: (PARAMETERS[name], unit, text) for name, (unit, text) in PARAMETER_INFO.items()},
    "Fyf": (Fyf, "N", "lateral force of the front axle (both tires)"),
    "Fyr": (Fyr, "N", "lateral force of the rear axle"),
    "Fyt": (Fyt, "N", "lateral force of the trailer axle"),
    "Fyhc": (Fyhc, "N", "lateral hitch force acting on the car"),
    "Fyht": (Fyht, "N", "lateral hitch force acting on the trailer"),
    "alpha_f": (alpha_f, "rad", "front slip angle"),
    "alpha_r": (alpha_r, "rad", "rear slip angle"),
    "alpha_t": (alpha_t, "rad", "trailer slip angle"),
    "vyt": (vyt, "m/s", "trailer lateral velocity at its CoM, in the trailer frame"),
    "Ozt": (Ozt, "rad/s", "trailer yaw rate"),
    "vyt_dot": (vyt_dot, "m/s^2", "time derivative of the trailer lateral velocity"),
    "Ozt_dot": (Ozt_dot, "rad/s^2", "trailer yaw acceleration"),
}
INTERMEDIATES = tuple(NOTATION[k][0] for k in (
    "Fyf", "Fyr", "Fyt", "Fyhc", "Fyht", "alpha_f", "alpha_r", "alpha_t",
    "vyt", "Ozt", "vyt_dot", "Ozt_dot"))

#: other spellings every check accepts for a quantity: code name -> the names that may stand for it.
#: In the kinematics and balances (Tasks 1–3) ``Gamma_dot`` means the hitch-angle rate Γ̇ as much
#: as ``dGamma`` does; in Task 4 both are accepted anyway, the fourth equation links them.
SPELLINGS: dict[str, tuple[str, ...]] = {"dGamma": ("Gamma_dot",)}
