r"""LQR state feedback for the car–trailer: trailer steering δt and torque vectoring ΔM (Task 7).

A design minimises :math:`J = \int_0^\infty (x^T Q x + u^T R u)\,dt` for the linear model at one
speed, :math:`\dot x = A x + B u`, with ``u = -L x`` on ``x = [vyc, Ozc, dGamma, Gamma]`` (m/s,
rad/s, rad/s, rad).  The Riccati equation is solved by :func:`control.lqr` with its SciPy backend
(no slycot needed).

:func:`closed_loop_sweep` holds a gain fixed over speed (what a car with one controller does) or
re-designs it at every speed with the same Q and R (gain scheduling).  With a fixed gain, the
closed loop :math:`A(v_x) - B(v_x) L` has a characteristic polynomial whose coefficients are again
polynomials in :math:`v_x` (after clearing powers of :math:`1/v_x`), so its critical speed comes
from :func:`labkit.stability.charpoly_critical_speed`, the same exact method as
:func:`labkit.critical_speed`.  Their degree in :math:`v_x` is bounded from the model's symbolic
rows, and the coefficients are recovered by least squares through more speeds than unknowns,
which reproduces a polynomial of that degree to roundoff (and is checked to).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from . import _validate as V
from ._charpoly import charpoly_from_eigenvalues, vx_structure
from ._lqr_checks import ACTUATORS, LQRError, check_actuator, check_Q, check_R, numbers
from ._names import STATE_NAMES
from .linear_model import ModelError
from .params import Params
from .stability import CriticalSpeed, StabilitySweep, charpoly_critical_speed, damping_ratio, track_modes

__all__ = ["LQRDesign", "ClosedLoopSweep", "LQRError", "ACTUATORS", "STATES",
           "design", "closed_loop_sweep", "closed_loop_matrix", "bryson"]

#: the state x of the linear model, in order (code names of labkit.symbols; labkit._names)
STATES = STATE_NAMES
_STATE_UNITS = ("m/s", "rad/s", "rad/s", "rad")
_INPUT_UNITS = {"delta_t": "rad", "DeltaM": "N·m"}
_INPUT_TITLES = {"delta_t": "trailer steering δt", "DeltaM": "torque vectoring ΔM"}
_B_COLUMN = {"delta_f": 0, "delta_t": 1, "DeltaM": 2}
# gain units, input unit / state unit, simplified
_GAIN_UNITS = {"delta_t": ("rad·s/m", "s", "s", "rad/rad"),
               "DeltaM": ("N·s", "N·m·s/rad", "N·m·s/rad", "N·m/rad")}
#: largest relative residual of the Riccati equation a design may have: accurate solutions here
#: leave ~1e-15 to 1e-9 of the equation's terms; weights 1e16 or more apart (Q over R) leave
#: 1e-5 to 0.4, and some of those "solutions" do not even stabilise
RICCATI_RTOL = 1e-6
#: most speeds of one scheduled sweep: one Riccati solution each (about 1.3 ms on an idle core,
#: 4–16 ms on a loaded one), so 1000 speeds take 1–16 s
MAX_SCHEDULED_SPEEDS = 1000
#: smallest size Bryson's rule takes: 1 / size² must be a finite float (sqrt(max float) ≈ 1.3e154)
_SMALLEST_SIZE = 1e-154


@dataclasses.dataclass(frozen=True, eq=False)
class LQRDesign:
    """An LQR state feedback ``u = -L x`` for one actuator, designed at one speed.

    Attributes
    ----------
    L : ndarray, shape (m, 4)
        Gain, one row per driven input (``inputs``); units input unit per state unit
        (δt: rad·s/m, s, s, rad/rad; ΔM: N·s, N·m·s/rad, N·m·s/rad, N·m/rad).
    vx : float
        Design speed [m/s].
    actuator : {"delta_t", "DeltaM", "both"}
    Q : ndarray, shape (4, 4)
        State weight (symmetric, positive semi-definite).
    R : ndarray, shape (m, m)
        Input weight (symmetric, positive definite).
    S : ndarray, shape (4, 4)
        Solution of the Riccati equation: the cost from a state x0 is ``x0 @ S @ x0``.
    A : ndarray, shape (4, 4)
        Open-loop state matrix at ``vx``.
    B : ndarray, shape (4, m)
        The columns of the input matrix at ``vx`` that the actuator drives.
    eigenvalues : ndarray, shape (4,), complex
        Closed-loop eigenvalues of ``A - B L`` [1/s], sorted.
    """

    L: np.ndarray
    vx: float
    actuator: str
    Q: np.ndarray
    R: np.ndarray
    S: np.ndarray
    A: np.ndarray
    B: np.ndarray
    eigenvalues: np.ndarray

    @property
    def inputs(self) -> tuple[str, ...]:
        """Names of the inputs the rows of ``L`` drive (as :func:`labkit.simulate` names them)."""
        return ACTUATORS[self.actuator]

    @property
    def damping(self) -> np.ndarray:
        """Closed-loop damping ratios ζ = -Re λ / |λ| [-], same order as ``eigenvalues``."""
        return damping_ratio(self.eigenvalues)

    @property
    def min_damping(self) -> float:
        """The smallest closed-loop damping ratio [-]."""
        return float(self.damping.min())

    def cost(self, x0: Any) -> float:
        """The optimal cost ``J = x0^T S x0`` of the free closed-loop motion from ``x0``."""
        x0 = np.asarray(x0, dtype=float).reshape(4)
        return float(x0 @ self.S @ x0)

    def gain_table(self) -> list[tuple[str, str, float, str]]:
        """Rows ``(input, state, gain, unit)`` of ``L``, for printing."""
        return [(name, STATES[j], float(self.L[i, j]), _GAIN_UNITS[name][j])
                for i, name in enumerate(self.inputs) for j in range(4)]

    def __repr__(self) -> str:
        what = " and ".join(_INPUT_TITLES[n] for n in self.inputs)
        lines = [f"LQRDesign: {what} at vx = {self.vx:g} m/s",
                 f"  Q = {_format_weight(self.Q)},  R = {_format_weight(self.R)}"]
        for i, name in enumerate(self.inputs):
            gains = ", ".join(f"{self.L[i, j]:.4g} {_GAIN_UNITS[name][j]}" for j in range(4))
            lines.append(f"  {name} = -({gains}) · [{', '.join(STATES)}]")
        eig = ", ".join(_format_complex(e) for e in self.eigenvalues)
        lines.append(f"  closed-loop eigenvalues [1/s]: {eig}; min damping ratio {self.min_damping:.3f}")
        return "\n".join(lines)

    __str__ = __repr__


@dataclasses.dataclass(frozen=True)
class ClosedLoopSweep(StabilitySweep):
    """Closed-loop eigenvalues and damping ratios over speed (a :class:`labkit.StabilitySweep`).

    ``plots.plot_damping`` and ``plots.plot_locus`` draw it as they draw an open-loop sweep.

    Attributes
    ----------
    speeds, eigenvalues, damping
        As in :class:`labkit.StabilitySweep`, for ``A(vx) - B(vx) L(vx)``.
    gains : ndarray, shape (n, m, 4)
        The gain used at each speed (all equal to ``design.L`` when not scheduled).
    design : LQRDesign
        The design the sweep started from (its Q, R and actuator; its L when not scheduled).
    scheduled : bool
        True when the gain was re-designed at every speed.
    critical : CriticalSpeed or None
        Lowest speed up to the top of the sweep at which the closed loop is unstable, by the
        exact method of :func:`labkit.critical_speed` (fixed gain).  A scheduled LQR is stable at
        every speed it could be designed for (checked at each speed), so it is None then.
    """

    gains: np.ndarray
    design: LQRDesign
    scheduled: bool


def design(model: Any, params: Params, vx: float, actuator: str, Q: Any, R: Any = 1.0) -> LQRDesign:
    """An LQR for one actuator at one speed: ``u = -L x`` minimising ∫ xᵀQx + uᵀRu dt.

    Parameters
    ----------
    model : LinearModel
        The linear model (its ``state_space`` gives A and B at ``vx``).
    params : Params
    vx : float
        Design speed [m/s], positive.
    actuator : {"delta_t", "DeltaM", "both"}
        Trailer wheel steering [rad], torque-vectoring yaw moment on the car [N·m], or both.
    Q : array_like, shape (4,) or (4, 4)
        The four diagonal weights on ``[vyc, Ozc, dGamma, Gamma]`` (SI units, rad), or the whole
        matrix (symmetric, positive semi-definite).
    R : float or array_like
        Input weight, positive: a number (``R·I`` for ``"both"``), or for ``"both"`` two
        diagonal entries or a 2 × 2 positive definite matrix.  The course uses R = 1.

    Returns
    -------
    LQRDesign

    Raises
    ------
    LQRError
        For a Q or R of the wrong size, not symmetric, negative, non-finite or (R) not positive;
        an unknown actuator (the nearest valid name is suggested); a speed outside the
        road-speed range (0.001–10 000 m/s); a pair (A, B) that is not stabilisable at that
        speed with that actuator; and a Riccati solution that cannot be had, is not accurate
        (relative residual above :data:`RICCATI_RTOL`: Q and R too far apart) or does not
        stabilise the closed loop (a mode on the imaginary axis that Q does not weight, found
        from A and Q before the solve, so the message is the same on every CPU) — the
        message says which.
    """
    inputs = check_actuator(actuator)
    vx = V.road_speed(vx, "vx", error=LQRError)
    Qm = check_Q(Q)
    Rm = check_R(R, len(inputs))
    if not hasattr(model, "state_space"):
        raise TypeError(f"model must be a labkit.LinearModel, got {type(model).__name__}")
    A, B_all = model.state_space(params, vx)
    B = B_all[:, [_B_COLUMN[n] for n in inputs]]
    return _solve(A, B, Qm, Rm, vx, actuator)


def closed_loop_matrix(model: Any, params: Params, vx: Any, L: Any, inputs: tuple[str, ...]) -> np.ndarray:
    """``A(vx) - B(vx) L`` with ``L`` driving ``inputs``; shape (4, 4) or (n, 4, 4) for n speeds."""
    A, B = model.state_space(params, vx)
    B = B[..., [_B_COLUMN[n] for n in inputs]]
    return A - B @ np.asarray(L, dtype=float)


def closed_loop_sweep(model: Any, params: Params, speeds: Any, design: LQRDesign,
                      scheduled: bool = False) -> ClosedLoopSweep:
    """Closed-loop eigenvalues and damping ratios over speed, fixed or scheduled gain.

    Parameters
    ----------
    model : LinearModel
    params : Params
        Parameters of the plant (they may differ from those the design was made for: a
        robustness study).
    speeds : array_like, shape (n,)
        Forward speeds [m/s], positive.
    design : LQRDesign
        From :func:`design`.
    scheduled : bool
        False: ``design.L`` at every speed.  True: an LQR re-designed at every speed with the
        design's Q, R and actuator.

    Returns
    -------
    ClosedLoopSweep
        With the closed-loop critical speed (fixed gain) up to the top of the sweep.

    Raises
    ------
    LQRError
        When scheduled and the LQR cannot be designed at one of the speeds (the speed is named).

    Notes
    -----
    A scheduled sweep solves all speeds at once (:mod:`labkit.riccati`: the stable invariant
    subspace of the stacked Hamiltonian matrices, polished by Newton steps), equal to
    :func:`control.lqr` speed by speed to 1e-8 relative, and falls back to :func:`control.lqr` at
    the speeds where that solve is ill-conditioned.
    """
    if not isinstance(design, LQRDesign):
        raise TypeError(f"design must be an LQRDesign (from labkit.lqr.design), got {type(design).__name__}")
    speeds = V.speeds(speeds, "speeds", error=LQRError)
    if scheduled:
        V.at_most(speeds.size, MAX_SCHEDULED_SPEEDS,
                  f"closed_loop_sweep: a scheduled sweep over {speeds.size} speeds solves "
                  f"{speeds.size} Riccati equations (up to 1.3 ms each on an idle core, 4–16 ms "
                  "on a busy one where one is solved alone)",
                  "use fewer speeds (100 draw a smooth curve)",
                  limit_name="labkit.lqr.MAX_SCHEDULED_SPEEDS", error=LQRError)
    A, B_all = model.state_space(params, speeds)
    B = B_all[..., [_B_COLUMN[n] for n in design.inputs]]
    if scheduled:
        gains, eig = _scheduled(A, B, design, speeds)
    else:
        gains = np.broadcast_to(design.L, (speeds.size, *design.L.shape))
        eig = np.linalg.eigvals(A - B @ gains)
    eig = track_modes(eig)
    critical = None
    if scheduled:
        worst = eig.real.max(axis=1)
        if np.any(worst >= 0):   # cannot happen for a stabilising Riccati solution
            k = int(np.argmax(worst >= 0))
            raise LQRError(f"the scheduled LQR is not stable at vx = {speeds[k]:g} m/s "
                           f"(eigenvalue {_format_complex(eig[k][np.argmax(eig[k].real)])} 1/s)")
    else:
        critical = fixed_gain_critical_speed(model, params, design, float(speeds.max()))
    return ClosedLoopSweep(speeds, eig, damping_ratio(eig), np.array(gains), design, scheduled,
                           critical_from=lambda: critical)


def fixed_gain_critical_speed(model: Any, params: Params, design: LQRDesign,
                              v_max: float = 100.0) -> CriticalSpeed | None:
    """Lowest speed in (0, v_max] at which ``A(vx) - B(vx) design.L`` has an unstable eigenvalue.

    The exact method of :func:`labkit.critical_speed` on the closed loop's characteristic
    polynomial (see the module docstring); None when the closed loop is stable up to ``v_max``.
    """
    v_max = V.road_speed(v_max, "v_max", error=LQRError)
    coeffs = _closed_loop_charpoly(model, params, design.L, design.inputs, v_max)
    return charpoly_critical_speed(
        coeffs, lambda v: closed_loop_matrix(model, params, v, design.L, design.inputs), v_max)


def bryson(x_max: Any, u_max: Any) -> tuple[np.ndarray, float | np.ndarray]:
    r"""Bryson's rule: Q and R from the largest acceptable size of each state and input.

    :math:`Q = \mathrm{diag}(1/x_{max,i}^2)`, :math:`R = \mathrm{diag}(1/u_{max,j}^2)`, so each
    term of the cost is 1 when its quantity is at its acceptable size.  Only the ratio of Q to
    R matters for the gain (``design(..., Q / R, 1)`` gives the same L for one input).

    Parameters
    ----------
    x_max : array_like, shape (4,)
        Acceptable sizes of ``[vyc, Ozc, dGamma, Gamma]`` in m/s, rad/s, rad/s, rad;
        ``numpy.inf`` puts no weight on a state.
    u_max : float or array_like, shape (2,)
        Acceptable size of the input: δt in rad, ΔM in N·m (two values for ``"both"``).

    Returns
    -------
    Q : ndarray, shape (4, 4)
    R : float (one input) or ndarray, shape (2, 2)
    """
    x = numbers(x_max, "x_max")
    if x.shape != (4,):
        raise LQRError(f"x_max must hold 4 sizes, one per state {STATES}, got shape {x.shape}")
    u = numbers(u_max, "u_max")
    if u.ndim > 1 or u.size not in (1, 2):
        raise LQRError(f"u_max must be one size (one input) or two (δt and ΔM), got shape {u.shape}")
    for name, values, allow_inf in (("x_max", x, True), ("u_max", u.ravel(), False)):
        for k, v in enumerate(values):
            if np.isnan(v) or (np.isinf(v) and not allow_inf) or v <= 0:
                which = f"{name}[{k}]" + (f" ({STATES[k]})" if name == "x_max" else "")
                extra = "; use numpy.inf to put no weight on a state" if name == "x_max" else ""
                raise LQRError(f"{which} must be a positive size, got {v}{extra}")
            if v < _SMALLEST_SIZE:
                which = f"{name}[{k}]" + (f" ({STATES[k]})" if name == "x_max" else "")
                raise LQRError(f"{which} = {v:g} is too small: its weight 1/{name}² would be "
                               f"beyond a float; sizes must be at least {_SMALLEST_SIZE:g} (and "
                               "for a usable design far larger)")
    Q = np.diag(1.0 / x**2)
    if u.size == 1:
        return Q, float(1.0 / u.ravel()[0] ** 2)
    return Q, np.diag(1.0 / u.ravel() ** 2)


# ---------------------------------------------------------------------------------------------
# private helpers


def _solve(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, vx: float,
           actuator: str) -> LQRDesign:
    import control

    _check_stabilisable(A, B, vx, actuator)
    where = f"no LQR at vx = {vx:g} m/s for actuator {actuator!r} with this Q and R"
    # decided before the solve, from (A, Q) alone: which of the solver's failures such a problem
    # produces (no solution, an inaccurate one, or one that does not stabilise) depends on the
    # last bits of the BLAS kernel, so the message must not
    axis_mode = _unweighted_axis_mode(A, Q)
    if axis_mode is not None:
        raise LQRError(f"{where}: no Riccati solution stabilises the closed loop (an LQR does not "
                       f"stabilise a mode that Q does not see): {axis_mode}")
    try:
        with np.errstate(all="ignore"):
            K, S, _ = control.lqr(A, B, Q, R, method="scipy")
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise LQRError(f"{where}: the Riccati equation could not be solved ({exc}); "
                       f"{_why_no_solution(A, Q, R)}") from None
    K, S = np.asarray(K, dtype=float), np.asarray(S, dtype=float)
    residual = _riccati_residual(A, B, Q, R, S)
    if not residual <= RICCATI_RTOL:
        raise LQRError(f"{where}: the Riccati solution is not accurate (relative residual "
                       f"{residual:.1e}, at most {RICCATI_RTOL:g} accepted); {_why_no_solution(A, Q, R)}")
    closed = A - B @ K
    eig = np.sort_complex(np.linalg.eigvals(closed))
    margin = eig.real + _axis_tolerance(eig, np.linalg.norm(closed, 2))   # < 0: left of the axis
    worst = eig[np.argmax(margin)]
    if margin.max() >= 0:
        raise LQRError(f"{where}: the Riccati solution does not stabilise the closed loop (its "
                       f"eigenvalue {_format_complex(worst)} 1/s is not left of the imaginary "
                       f"axis); {_why_no_solution(A, Q, R)}")
    return LQRDesign(K, float(vx), actuator, Q, R, S, A, B, eig)


def _axis_tolerance(eig: Any, norm: float) -> Any:
    """How far left of the imaginary axis an eigenvalue must be to count as stable [1/s]:
    1e-9 of its size plus 100 roundoffs of its matrix (``norm``: the matrix's 2-norm)."""
    return 1e-9 * np.abs(eig) + 100 * np.finfo(float).eps * norm


def _riccati_residual(A, B, Q, R, S) -> float:
    """|Aᵀ S + S A - S B R⁻¹ Bᵀ S + Q| relative to the size of its terms (max norm)."""
    terms = [A.T @ S, S @ A, -S @ B @ np.linalg.solve(R, B.T @ S), Q]
    scale = sum(np.abs(t).max() for t in terms)
    return float(np.abs(sum(terms)).max() / scale) if scale > 0 else 0.0


def _unweighted_axis_mode(A: np.ndarray, Q: np.ndarray) -> str | None:
    """A mode of ``A`` on the imaginary axis that ``Q`` does not weight, in words (then no
    stabilising Riccati solution exists), or None.  The axis tolerance (1e-9 of the eigenvalue's
    size) is some 10⁵ roundoffs wide, so the answer is the same whatever BLAS kernel runs."""
    lam, vectors = np.linalg.eig(A)
    on_axis = np.abs(lam.real) <= _axis_tolerance(lam, np.linalg.norm(A, 2))
    size = max(np.abs(Q).max(), 1e-300)
    for k in np.flatnonzero(on_axis):
        v = vectors[:, k]
        if abs(np.conj(v) @ Q @ v) <= 1e-9 * size * np.vdot(v, v).real:
            return (f"the open loop has a mode on the imaginary axis (eigenvalue "
                    f"{_format_complex(lam[k])} 1/s) that Q does not weight, so no optimal "
                    "feedback moves it: put weight on the states of that mode, or design at "
                    "another speed")
    return None


def _why_no_solution(A: np.ndarray, Q: np.ndarray, R: np.ndarray) -> str:
    """The likely cause, in words: an unweighted mode on the imaginary axis, or Q and R too far
    apart for double precision."""
    axis_mode = _unweighted_axis_mode(A, Q)
    if axis_mode is not None:
        return axis_mode
    ratio = np.abs(Q).max() / np.linalg.eigvalsh(R).min()
    if ratio > 1e12:
        return (f"Q and R are {ratio:.1e} apart (the largest weight of Q over the smallest of R): "
                "the Riccati equation cannot be solved in double precision with weights that far "
                "apart; bring them closer together (the course's designs use ratios up to about 1e8)")
    return "other weights, or another design speed, may have a solution"


def _scheduled(A: np.ndarray, B: np.ndarray, design: LQRDesign,
               speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gains and closed-loop eigenvalues of an LQR re-designed at every speed: all speeds in one
    batched solve (:func:`labkit.riccati.lqr_batch`), :func:`control.lqr` where that solve is
    ill-conditioned (which also names the speed where no LQR exists)."""
    from .riccati import _lqr_batch  # A and B from the model, Q and R checked by design()

    batch = _lqr_batch(A, B, design.Q, design.R)
    gains, eig = batch.L, batch.eigenvalues
    for k in np.flatnonzero(~batch.accepted):
        gains[k] = _solve(A[k], B[k], design.Q, design.R, float(speeds[k]), design.actuator).L
        eig[k] = np.linalg.eigvals(A[k] - B[k] @ gains[k])
    return gains, eig


def _check_stabilisable(A: np.ndarray, B: np.ndarray, vx: float, actuator: str) -> None:
    """PBH test: every eigenvalue with Re λ >= 0 must be reachable, rank [A - λI, B] = 4."""
    scale = np.linalg.norm(B, axis=0)
    Bn = B / np.where(scale > 0, scale, 1.0)      # stabilisability does not depend on input units
    norm = np.linalg.norm(A, 2)
    size = max(1.0, norm)
    for lam in np.linalg.eigvals(A):
        if lam.real + _axis_tolerance(lam, norm) < 0:   # stable, whatever the input does
            continue
        sigma = np.linalg.svd(np.hstack([A - lam * np.eye(4), Bn]), compute_uv=False)[-1]
        if sigma < 1e-9 * size:
            raise LQRError(
                f"(A, B) is not stabilisable at vx = {vx:g} m/s with actuator {actuator!r}: the "
                f"mode with eigenvalue {_format_complex(lam)} 1/s cannot be influenced by this "
                "input, so no feedback can stabilise it")


# closed-loop characteristic polynomial ---------------------------------------------------------


def _closed_loop_charpoly(model: Any, params: Params, L: np.ndarray, inputs: tuple[str, ...],
                          v_max: float) -> np.ndarray:
    """``c[i, j]``: coefficient of ``s**i vx**j`` of ``vx**P det(s M - D(vx) + C(vx) L)``."""
    P, J = vx_structure(model)
    n = J + 6                                   # more speeds than unknowns: the fit is checked
    t = 0.5 * (1 - np.cos(np.pi * (np.arange(n) + 0.5) / n))   # Chebyshev nodes on (0, 1)
    speeds = t * v_max
    M = model.matrices(params, speeds)[0]
    Acl = closed_loop_matrix(model, params, speeds, L, inputs)
    detM = np.linalg.det(M) if M.ndim == 3 else np.full(n, np.linalg.det(M))
    values = charpoly_from_eigenvalues(np.linalg.eigvals(Acl)) * (detM * speeds**P)[:, None]
    V = np.vander(t, J + 1, increasing=True)    # columns t^0 .. t^J
    fit, *_ = np.linalg.lstsq(V, values, rcond=None)      # (J + 1, 5): t-power x s-power
    # J is an upper bound: the coefficients that are really zero come out at roundoff (~1e-15 to
    # 1e-11 of their column's largest for J up to ~8), and left in they put spurious roots
    # near vx = 0, where every coefficient vanishes; 1e-9 is far above that noise and far below
    # any term that matters on (0, v_max]
    fit[np.abs(fit) < 1e-9 * np.abs(fit).max(axis=0)] = 0.0
    residual = np.abs(V @ fit - values).max() / np.abs(values).max()
    if not residual < 1e-7:   # a polynomial of degree J is reproduced to ~1e-12
        raise ModelError(f"the closed-loop characteristic polynomial is not a polynomial of degree "
                         f"{J} in vx (fit residual {residual:.1e}); the model's vx dependence is "
                         "not what its equations say")
    return (fit / v_max ** np.arange(J + 1)[:, None]).T


def _format_weight(W: np.ndarray) -> str:
    W = np.atleast_2d(W)
    if np.count_nonzero(W - np.diag(np.diag(W))) == 0:
        d = np.diag(W)
        return f"{d[0]:.4g}" if d.size == 1 else "diag(" + ", ".join(f"{v:.4g}" for v in d) + ")"
    return "[" + "; ".join(", ".join(f"{v:.4g}" for v in row) for row in W) + "]"


def _format_complex(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.4g}"
    return f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}j"
