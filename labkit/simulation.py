r"""Nonlinear simulation of the car–trailer system, plus its linear counterpart for comparison.

The nonlinear model is planar rigid-body mechanics with no small-angle approximation (its
equations of motion, and how they are derived, are in :mod:`labkit._simcore`); its state is

    ``y = [vx, vyc, Ozc, dGamma, Gamma, X, Y, psi_c]``

(:data:`STATE_NAMES`): the car-frame velocity of the car CoM, the car yaw rate, the hitch-angle
rate, the hitch angle :math:`\Gamma = \psi_t - \psi_c`, and the car position and heading in the
ground frame.  :math:`v_x` is a free state, optionally driven by a longitudinal force.

Inputs, each a constant or a function of ``t`` or of ``(t, y)``: front steering ``delta_f`` [rad],
trailer steering ``delta_t`` [rad], torque-vectoring yaw moment ``DeltaM`` [N m] and a
longitudinal force ``Fx`` [N] on the car.  A linear state feedback ``u = -L x`` on
``x = [vyc, Ozc, dGamma, Gamma]`` and per-input actuator limits are built in.  :func:`simulate`
integrates with LSODA (``scipy.integrate.odeint``: automatic switching between non-stiff Adams and
stiff BDF), so aggressive feedback with closed-loop poles near -1e5 still runs.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import Any

import numpy as np

from . import _simcore as core
from . import _validate as V
from .manoeuvres import course_sine_steer, lane_change, sine_steer, step_steer
from .params import Params

__all__ = [
    "SimulationResult", "simulate", "simulate_linear", "nonlinear_rhs",
    "course_sine_steer", "sine_steer", "step_steer", "lane_change",
    "STATE_NAMES", "INPUT_NAMES", "GRAVITY",
]

STATE_NAMES = core.STATE_NAMES
INPUT_NAMES = core.INPUT_NAMES
GRAVITY = core.GRAVITY          # [m/s^2], the one value the model and the notebooks use
JACKKNIFE_ANGLE = math.pi / 2   # |Γ| above this [rad] stops a run ("jackknife")
MIN_SPEED = 1e-3                # vx below this [m/s] stops a run ("low_speed")
#: |slip angle| of an axle above this [rad] stops a run with linear tires ("tire_range").
#: The linear tire law F = 2 k alpha is the tangent of a real tire's curve at alpha = 0: it
#: overstates the force from a few degrees on (the saturating tire shows by how much) and has
#: no friction limit, but up to 90° it still pushes against the wheel's sideways motion (it
#: only takes energy out).  Past 90° the wheel moves backwards relative to its own heading, a
#: state no rolling tire is in, and the law (still growing with alpha, its sign no longer tied
#: to the sliding direction) can put energy in: a run with no drive force then speeds up.  The
#: course's runs stay far below (hitch releases from 15°: under 30°; a jackknife: about 50° at
#: the trailer when |Gamma| passes 90°); a steering command far out of range (unlimited
#: trailer steering of a strong gain) passes it at once.
MAX_SLIP_ANGLE = math.pi / 2
_AXLES = ("front", "rear", "trailer")
#: most output points one run may store (t_end / dt + 1): 5e6 points are about 0.5 GB of
#: results and a few minutes of computing; beyond that a run would exhaust memory
#: the loosest relative tolerance of a run (above it no digit of the answer is kept)
MAX_RTOL = 0.1
MAX_OUTPUT_POINTS = 5_000_000
_BYTES_PER_POINT = 8 * (1 + 8 + 4)   # t, the 8 states and the 4 applied inputs, float64
#: most integrator steps a run may need at the least: t_end / max_step, and at least one per
#: 0.2 s whatever max_step (the run is integrated in pieces of at most 2 s, each restarting the
#: integrator with some ten small steps).  Measured here: 1e4 s of the course run at the default
#: max_step (2e5 steps) took 4.3 s on a lightly loaded machine, so 1e5 steps are a few seconds
#: even on a busy one, and the 2e6 steps of a 1e5 s run would be minutes
MAX_INTEGRATOR_STEPS = 100_000
_STEP_PER_PIECE = 0.2   # [s]


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult:
    """One simulated run: time, states, the inputs actually applied, and why it stopped.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times [s].
    y : ndarray, shape (n, 8)
        States ``[vx, vyc, Ozc, dGamma, Gamma, X, Y, psi_c]`` (:data:`STATE_NAMES`; m/s, m/s,
        rad/s, rad/s, rad, m, m, rad); named views below (``vy`` is another name of ``vyc``).
    delta_f, delta_t, DeltaM, Fx : ndarray, shape (n,)
        Applied inputs [rad, rad, N m, N], after feedback and actuator limits.
    status : {"end_time", "jackknife", "low_speed", "tire_range", "solver_failure"}
        Why the run stopped: it reached ``t_end``; ``|Gamma|`` passed 90°; ``vx`` fell below
        1e-3 m/s; with linear tires, an axle's slip angle passed :data:`MAX_SLIP_ANGLE` (90°:
        outside the tire model's range, where it could put energy in); or the integrator gave
        up (its message is in ``message``).  A run stopped by an event ends with the event point
        itself.
    message : str
        A sentence saying the same, with the time.
    params : Params
        The parameters used (for geometry in plots).
    kind : {"nonlinear", "linear"}
        Which model produced the run.
    """

    t: np.ndarray
    y: np.ndarray
    delta_f: np.ndarray
    delta_t: np.ndarray
    DeltaM: np.ndarray
    Fx: np.ndarray
    status: str
    message: str
    params: Params
    kind: str = "nonlinear"

    # named views of the states ---------------------------------------------------------------
    vx = property(lambda self: self.y[:, 0], doc="Car longitudinal velocity [m/s].")
    vyc = property(lambda self: self.y[:, 1], doc="Car lateral velocity at its CoM [m/s].")
    vy = property(lambda self: self.y[:, 1], doc="The same as ``vyc`` (its name before the state "
                  "names were made one; kept so that code using ``run.vy`` still works) [m/s].")
    Ozc = property(lambda self: self.y[:, 2], doc="Car yaw rate [rad/s].")
    dGamma = property(lambda self: self.y[:, 3], doc="Hitch-angle rate [rad/s].")
    Gamma = property(lambda self: self.y[:, 4], doc="Hitch angle Γ = ψ_t − ψ_c [rad].")
    X = property(lambda self: self.y[:, 5], doc="Car CoM position, ground x [m].")
    Y = property(lambda self: self.y[:, 6], doc="Car CoM position, ground y (left) [m].")
    psi_c = property(lambda self: self.y[:, 7], doc="Car heading [rad] (CCW positive).")

    @property
    def x(self) -> np.ndarray:
        """The linear model's states ``[vyc, Ozc, dGamma, Gamma]``, shape (n, 4)."""
        return self.y[:, 1:5]

    @property
    def psi_t(self) -> np.ndarray:
        """Trailer heading ψ_t = ψ_c + Γ [rad]."""
        return self.psi_c + self.Gamma

    @property
    def hitch(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground position (X, Y) of the hitch [m]."""
        l3c = self.params.l3c
        return self.X - l3c * np.cos(self.psi_c), self.Y - l3c * np.sin(self.psi_c)

    @property
    def X_t(self) -> np.ndarray:
        """Trailer CoM position, ground x [m]."""
        return self.hitch[0] - self.params.l1t * np.cos(self.psi_t)

    @property
    def Y_t(self) -> np.ndarray:
        """Trailer CoM position, ground y [m]."""
        return self.hitch[1] - self.params.l1t * np.sin(self.psi_t)

    @property
    def inputs(self) -> np.ndarray:
        """Applied ``[delta_f, delta_t, DeltaM, Fx]``, shape (n, 4)."""
        return np.column_stack([self.delta_f, self.delta_t, self.DeltaM, self.Fx])

    @property
    def t_stop(self) -> float:
        """Time at which the run ended [s]."""
        return float(self.t[-1])

    def __repr__(self) -> str:
        return (f"SimulationResult({self.kind}, {len(self.t)} points, t = 0..{self.t_stop:g} s, "
                f"status={self.status!r})")


# ---------------------------------------------------------------------------------------------
# public functions


def nonlinear_rhs(params: Params, y: Any, u: Any, *, tire: str = "linear", mu: float = 1.0) -> np.ndarray:
    """Time derivative of the nonlinear model's state (the mass matrix already solved).

    Parameters
    ----------
    params : Params
    y : array_like, shape (8,)
        ``[vx, vyc, Ozc, dGamma, Gamma, X, Y, psi_c]`` in m/s, m/s, rad/s, rad/s, rad, m, m, rad.
    u : array_like, shape (4,) or (3,)
        ``[delta_f, delta_t, DeltaM, Fx]`` in rad, rad, N m, N (``Fx`` 0 if left out).
    tire : {"linear", "saturating"}
        ``"linear"``: F = 2 k α per axle (the course).  ``"saturating"``: a brush (Fiala) tire
        with the same slope at α = 0 and a friction limit ``mu`` times the axle's static load.
    mu : float
        Friction coefficient for the saturating tire [-].

    Returns
    -------
    ndarray, shape (8,)
        ``dy/dt``.
    """
    y = _vector(y, 8, "y")
    u = _vector(u, (3, 4), "u")
    u = np.append(u, 0.0) if u.size == 3 else u
    dyn = core.make_dynamics(_check_params(params), tire, mu)
    vx, vyc, Ozc, dGamma, Gamma, _, _, psi_c = y.tolist()
    return np.array(dyn(vx, vyc, Ozc, dGamma, Gamma, *u.tolist())
                    + core.kinematics(vx, vyc, Ozc, dGamma, psi_c))


@dataclasses.dataclass(frozen=True)
class _RunOptions:
    """The keyword options of :func:`simulate` and :func:`simulate_linear`, defined once.

    Each field is a keyword of both simulators with its default; what each means is written once,
    under "Other Parameters" in :func:`simulate`.  The fields in :data:`_NONLINEAR_ONLY` are
    keywords of :func:`simulate` only.
    """

    # open-loop inputs: constants or functions of t or (t, y)
    delta_f: Any = 0.0
    delta_t: Any = 0.0
    DeltaM: Any = 0.0
    Fx: Any = 0.0
    # state feedback u = -L x and actuator limits
    feedback: Any = None
    feedback_inputs: Any = None
    limits: dict[str, Any] | None = None
    # the start
    x0: Any = None
    Gamma0: float = 0.0
    # the tire model
    tire: str = "linear"
    mu: float = 1.0
    # outputs and integrator
    dt: float = 0.01
    rtol: float = 1e-8
    atol: float | None = None
    max_step: float = 0.05


#: keywords of :func:`simulate` that :func:`simulate_linear` refuses, and why
_NONLINEAR_ONLY = {
    "Fx": "the linear model has no longitudinal dynamics (its speed stays v0)",
    "tire": "the linear model's tires are linear (F = 2 k alpha)",
    "mu": "the linear model's tires are linear (F = 2 k alpha), with no friction limit",
}


def simulate(params: Params, v0: float, t_end: float, **options: Any) -> SimulationResult:
    r"""Simulate the nonlinear car–trailer model from straight driving at speed ``v0``.

    Parameters
    ----------
    params : Params
    v0 : float
        Initial speed [m/s], positive.
    t_end : float
        End time [s], positive.

    Other Parameters
    ----------------
    delta_f, delta_t, DeltaM, Fx : float or callable, optional
        Front steering [rad], trailer steering [rad], yaw moment on the car [N m] and
        longitudinal force on the car [N] (default 0).  Each is a constant, a function ``f(t)``
        or a function ``f(t, y)`` of time [s] and the state ``y`` (shape (8,), order as in
        :class:`SimulationResult`).  Manoeuvres: :data:`course_sine_steer`, :func:`sine_steer`,
        :func:`step_steer`, :func:`lane_change`.
    feedback : array_like, shape (n_inputs, 4) or (4,), or LQRDesign, optional
        Gain ``L`` of a state feedback ``u = -L x`` on ``x = [vyc, Ozc, dGamma, Gamma]`` (SI,
        rad), added to the open-loop inputs above; for example the ``K`` of
        ``control.lqr(A, B[:, [1]], Q, R)`` for trailer steering, or a
        :class:`labkit.lqr.LQRDesign`, whose ``inputs`` say which inputs its ``L`` drives.
    feedback_inputs : str or sequence of str, optional
        Which inputs the rows of ``L`` drive, from ``"delta_f"``, ``"delta_t"``, ``"DeltaM"``,
        ``"Fx"``.  Optional only when ``L`` has 3 rows (then ``delta_f, delta_t, DeltaM``, the
        columns of the linear model's ``B``).
    limits : dict, optional
        Actuator limits per input name: a number ``a`` (the range ``[-a, a]``) or a pair
        ``(low, high)``, in the input's units.  Applied to the total input.
    x0 : array_like, shape (4,), optional
        Initial ``[vyc, Ozc, dGamma, Gamma]`` (default straight driving).
    Gamma0 : float
        Initial hitch angle [rad] (default 0), a shortcut for ``x0 = [0, 0, 0, Gamma0]`` (a
        disturbance).
    tire : {"linear", "saturating"}, optional
        Tire model; see :func:`nonlinear_rhs`.
    mu : float
        Friction coefficient of the saturating tire [-] (default 1).
    dt : float
        Output interval [s] (default 0.01).
    rtol : float
        Relative tolerance of the integrator (default 1e-8).
    atol : float, optional
        Absolute tolerance in SI units (default ``1e-3 * rtol``).
    max_step : float
        Largest integrator step [s] (default 0.05), so that an input starting later is never
        stepped over.  Inputs that carry a ``breakpoints`` attribute (the manoeuvre helpers)
        also restart the integrator at their corners.

    Returns
    -------
    SimulationResult
        The run stops early at a jackknife (|Γ| > 90°), when ``vx`` < 1e-3 m/s, with linear
        tires when an axle's slip angle passes :data:`MAX_SLIP_ANGLE` (status
        ``"tire_range"``: outside the tire model's range), or when the integrator fails;
        ``status`` and ``message`` say which.

    Raises
    ------
    TypeError
        For a keyword that is none of the options above.
    ValueError
        For a non-positive ``v0``, ``t_end``, ``dt`` or tolerance, a ``v0`` above the road-speed
        range (1e4 m/s), a run that would store more than :data:`MAX_OUTPUT_POINTS` output
        points (``t_end / dt``) or need more than :data:`MAX_INTEGRATOR_STEPS` integrator steps
        (``t_end / max_step``: minutes of computing), a gain of the wrong shape,
        unknown input names, bad limits, or an input that returns a non-finite value (the
        message names the input and the time).  Also for a start the run would stop at: ``v0``
        below 1e-3 m/s, or an initial hitch angle (``Gamma0`` or ``x0[3]``) beyond ±90°; and for
        a complex or non-finite gain ``L``.
    """
    params, v0, t_end, opts = _prepare("simulate", params, v0, t_end, options)
    dyn = core.make_dynamics(params, opts.tire, opts.mu)
    u_fn, breaks, y0 = _controls(opts, v0)
    kin = core.kinematics

    def rhs(y, t):
        vx, vyc, Ozc, dGamma, Gamma, _, _, psi_c = y.tolist()
        return dyn(vx, vyc, Ozc, dGamma, Gamma, *u_fn(t, y)) + kin(vx, vyc, Ozc, dGamma, psi_c)

    slips = core.slip_angle_function(params)
    linear_tires = opts.tire == "linear"

    def slip_angles(t, y):
        u = u_fn(t, y)
        return slips(*y[:5].tolist(), u[0], u[1])

    def stop(ts, ys):
        jack = np.abs(ys[:, 4]) > JACKKNIFE_ANGLE
        bad = jack | (ys[:, 0] < MIN_SPEED)
        if linear_tires:   # the saturating tire's force is bounded: its range has no end
            out = np.array([max(abs(a) for a in slip_angles(t, y)) > MAX_SLIP_ANGLE
                            for t, y in zip(ts.tolist(), ys, strict=True)], dtype=bool)
            bad = bad | out
        else:
            out = np.zeros(len(ys), dtype=bool)
        if not bad.any():
            return None
        k = int(np.argmax(bad))
        return k, "jackknife" if jack[k] else "tire_range" if out[k] else "low_speed"

    def describe(status, t, y):
        if status != "tire_range":
            return None
        alphas = [abs(a) for a in slip_angles(t, y)]
        k = int(np.argmax(alphas))
        return (f"outside the tire model's range: the {_AXLES[k]} axle's slip angle reached "
                f"{math.degrees(alphas[k]):.1f} deg at t = {t:.4f} s (past "
                f"{math.degrees(MAX_SLIP_ANGLE):g} deg the wheel moves backwards against its heading "
                "and the linear law F = 2 k alpha can put energy in; see "
                "labkit.simulation.MAX_SLIP_ANGLE); limit the steering or use tire='saturating'")

    return _run(rhs, u_fn, breaks, y0, params=params, t_end=t_end, options=opts, stop=stop,
                kind="nonlinear", describe=describe)


def simulate_linear(model: Any, params: Params, v0: float, t_end: float,
                    **options: Any) -> SimulationResult:
    r"""Simulate the linear model :math:`\dot x = A x + B u` at the constant speed ``v0``.

    Takes the keyword options of :func:`simulate` (documented there, with the same defaults and
    meaning) except ``Fx``, ``tire`` and ``mu``: the linear model has no longitudinal dynamics
    and linear tires.  So the two runs can be overlaid.  ``vx`` stays ``v0``; X, Y and ψ_c are
    integrated from the linear states with the exact planar kinematics, for top views.  The run
    always goes to ``t_end`` (no jackknife stop: the linear model has no notion of large angles).

    The model comes first, unlike in :func:`simulate`, because here it is an argument: the
    linear model (a student's own, or :class:`labkit.LinearModel`) is evaluated at ``params``
    and ``v0``, in the order of ``model.state_space(params, vx)`` and of
    :func:`labkit.stability_sweep`; the nonlinear model is labkit's own, so :func:`simulate`
    has none to take.

    Parameters
    ----------
    model : LinearModel or tuple (A, B)
        A :class:`labkit.LinearModel` (evaluated at ``v0``), or its ``A`` (4, 4) and ``B`` (4, 3).
    params : Params
    v0 : float
        Speed [m/s].
    t_end : float
        End time [s].
    **options
        ``delta_f, delta_t, DeltaM, feedback, feedback_inputs, limits, x0, Gamma0, dt, rtol,
        atol, max_step``, as in :func:`simulate`.

    Returns
    -------
    SimulationResult
        With ``kind="linear"``; its ``Fx`` is 0 (limits on ``"Fx"`` are checked, not applied).

    Raises
    ------
    TypeError
        For a keyword that is not an option of this function (``Fx``, ``tire``, ``mu`` among them).
    ValueError
        As :func:`simulate` (the same ``v0`` and initial hitch-angle limits, so the two runs
        always start alike), and for feedback rows that drive ``"Fx"``.
    """
    params, v0, t_end, opts = _prepare("simulate_linear", params, v0, t_end, options,
                                       refused=_NONLINEAR_ONLY)
    if isinstance(model, tuple):
        A, B = (np.asarray(m, dtype=float) for m in model)
    elif hasattr(model, "state_space"):
        A, B = model.state_space(params, v0)
    else:
        raise TypeError(f"model must be a LinearModel or a tuple (A, B), got {type(model).__name__}")
    if A.shape != (4, 4) or B.shape != (4, 3):
        raise ValueError(f"model: A must be 4x4 and B 4x3, got {A.shape} and {B.shape}")
    u_fn, breaks, y0 = _controls(opts, v0, fixed={
        "Fx": "the linear model has no longitudinal dynamics, so Fx cannot be fed back there; "
              "drop that row of L (or use simulate)"})
    AB = np.hstack([A, B]).tolist()
    kin = core.kinematics

    def rhs(y, t):
        _, vyc, Ozc, dGamma, Gamma, _, _, psi_c = y.tolist()
        z = [vyc, Ozc, dGamma, Gamma, *u_fn(t, y)[:3]]
        xdot = [sum(a * b for a, b in zip(row, z, strict=True)) for row in AB]
        return [0.0, *xdot] + kin(v0, vyc, Ozc, dGamma, psi_c)[1:]

    return _run(rhs, u_fn, breaks, y0, params=params, t_end=t_end, options=opts,
                stop=lambda ts, ys: None, kind="linear")


def _with_options(func: Any, refused: dict[str, str] | None = None) -> Any:
    """Give ``func`` (which takes ``**options``) the signature ``help()`` shows: the options
    of :class:`_RunOptions` as keyword-only parameters, with their defaults."""
    sig = inspect.signature(func)
    fixed = [q for q in sig.parameters.values() if q.kind is not q.VAR_KEYWORD]
    keywords = [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                                  annotation=f.type)
                for f in dataclasses.fields(_RunOptions) if f.name not in (refused or {})]
    func.__signature__ = sig.replace(parameters=fixed + keywords)
    return func


_with_options(simulate)
_with_options(simulate_linear, _NONLINEAR_ONLY)


# ---------------------------------------------------------------------------------------------
# private helpers


def _prepare(caller: str, params: Any, v0: Any, t_end: Any, options: dict[str, Any],
             refused: dict[str, str] | None = None) -> tuple[Params, float, float, _RunOptions]:
    """The checks both simulators make first: the keywords, ``params``, ``v0`` and ``t_end``."""
    refused = refused or {}
    known = [f.name for f in dataclasses.fields(_RunOptions) if f.name not in refused]
    for name in options:
        if name in refused:
            raise TypeError(f"{caller}() got an unexpected keyword argument {name!r}: "
                            f"{refused[name]}; use simulate for it")
        if name not in known:
            raise TypeError(f"{caller}() got an unexpected keyword argument {name!r}"
                            f"{V.suggestion(name, known)}")
    opts = _RunOptions(**options)
    params = _check_params(params)
    v0 = _initial_speed(v0)
    t_end = V.positive(t_end, "t_end", unit="s")
    return params, v0, t_end, opts


def _controls(opts: _RunOptions, v0: float, fixed: dict[str, str] | None = None):
    """The input function ``u_fn(t, y)``, its breakpoints and the initial state ``y0``."""
    u_fn, breaks = core.make_inputs({name: getattr(opts, name) for name in INPUT_NAMES},
                                    opts.feedback, opts.feedback_inputs, opts.limits, fixed=fixed)
    y0 = [v0, *_initial(opts.x0, opts.Gamma0), 0.0, 0.0, 0.0]
    return u_fn, breaks, y0


def _run(rhs, u_fn, breaks, y0, *, params: Params, t_end: float, options: _RunOptions, stop,
         kind: str, describe=None) -> SimulationResult:
    """Integrate ``rhs`` from ``y0`` to ``t_end`` with the output and integrator ``options``."""
    dt = V.positive(options.dt, "dt", unit="s")
    # above 0.1 the solver keeps no digit of the answer: the run would be noise
    rtol = V.in_range(options.rtol, f"{'simulate_linear' if kind == 'linear' else 'simulate'}: rtol",
                      0.0, MAX_RTOL, low_open=True)
    atol = 1e-3 * rtol if options.atol is None else V.positive(options.atol, "atol")
    max_step = V.positive(options.max_step, "max_step", unit="s")
    who = "simulate_linear" if kind == "linear" else "simulate"
    points = t_end / dt + 1
    V.at_most(points, MAX_OUTPUT_POINTS,
              f"{who}: t_end = {t_end:g} s with outputs every dt = {dt:g} s would store "
              f"{points:.3g} output points (about {points * _BYTES_PER_POINT / 1e9:.3g} GB)",
              f"raise dt (e.g. dt = {t_end / MAX_OUTPUT_POINTS:.2g} s or more) or shorten t_end",
              limit_name="labkit.simulation.MAX_OUTPUT_POINTS")
    per_step = min(max_step, _STEP_PER_PIECE)
    steps = t_end / per_step
    raise_it = " or raise max_step" if max_step < _STEP_PER_PIECE else ""
    V.at_most(steps, MAX_INTEGRATOR_STEPS,
              f"{who}: t_end = {t_end:g} s with max_step = {max_step:g} s needs at least {steps:.3g} "
              f"integrator steps (t_end / max_step, and one per {_STEP_PER_PIECE:g} s whatever "
              "max_step; about 10-20 µs each)",
              f"shorten t_end (the course's runs last 20 s; at this max_step at most "
              f"{MAX_INTEGRATOR_STEPS * per_step:g} s){raise_it}",
              limit_name="labkit.simulation.MAX_INTEGRATOR_STEPS")
    t_grid = np.arange(0.0, t_end + 0.5 * dt, dt)
    t_grid[-1] = min(t_grid[-1], t_end)
    if t_grid[-1] < t_end:
        t_grid = np.append(t_grid, t_end)
    t, y, status, msg = core.integrate(rhs, y0, t_grid, breaks, stop, rtol, atol, max_step,
                                       describe=describe)
    u = core.applied_inputs(u_fn, t, y)
    return SimulationResult(t, y, *u.T, status=status, message=msg, params=params, kind=kind)


def _check_params(params: Any) -> Params:
    return V.instance(params, "params", Params, "a labkit.Params (from load_params)")


def _initial_speed(v0: Any) -> float:
    v0 = V.positive(v0, "v0", unit="m/s")
    if v0 < MIN_SPEED:
        raise ValueError(f"v0 = {v0:g} m/s is below the low-speed limit {MIN_SPEED:g} m/s; "
                         "a nonlinear run stops there (status 'low_speed')")
    return V.road_speed(v0, "v0")


def _initial(x0: Any, Gamma0: Any) -> list[float]:
    Gamma0 = V.real(Gamma0, "Gamma0")
    if x0 is None:
        x, name = [0.0, 0.0, 0.0, Gamma0], "Gamma0"
    else:
        x = _vector(x0, 4, "x0").tolist()
        if Gamma0 != 0.0:
            raise ValueError("give either x0 or Gamma0, not both (x0[3] is the initial hitch angle)")
        name = "x0[3] (the initial hitch angle)"
    if abs(x[3]) > JACKKNIFE_ANGLE:
        raise ValueError(
            f"{name} = {x[3]:g} rad ({math.degrees(x[3]):.1f} deg) is beyond the jackknife limit "
            f"|Gamma| <= {JACKKNIFE_ANGLE:.6g} rad (90 deg); a nonlinear run stops there "
            "(status 'jackknife')")
    return x


def _vector(v: Any, n: int | tuple[int, ...], name: str) -> np.ndarray:
    sizes = (n,) if isinstance(n, int) else n
    arr = V.real_array(v, name, finite=False)
    if arr.ndim != 1 or arr.size not in sizes:
        want = " or ".join(str(s) for s in sizes)
        raise ValueError(f"{name} must be a vector of length {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr
