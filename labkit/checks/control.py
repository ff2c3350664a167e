"""Checks for the control task (Task 7): an LQR gain for trailer steering or torque vectoring.

The student designs the gain from their own model at the design speed, with their own diagonal
Q and R = 1.  The check recomputes the LQR gain of that Q from the same model, so it judges what
the student computed (a printed gain cannot stand in for it without its Q), and then requires the
gain, held fixed, to keep the closed loop stable over the whole speed range of the task.  Messages
follow :mod:`labkit.checks.findings` (a place and a kind, never the fix): they say what kind of
mistake it is (shape, sign, input column, another R or speed, a speed range where the closed loop
is unstable) and never suggest weights or print a corrected gain.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._names import STATE_NAMES
from .._validate import road_speed
from ..linear_model import LinearModel
from ..params import Params
from .findings import Finding, failed, passed
from .result import CheckResult, never_raises, setup_problem
from .wrong_model import wrong_model_note

__all__ = ["check_lqr_gain", "SPEED_RANGE", "DESIGN_SPEED", "GAIN_RTOL"]

#: the speeds the task asks about [m/s]: the course's damping sweep
SPEED_RANGE = (1.0, 50.0)
#: the speed both controllers are designed at [m/s]
DESIGN_SPEED = 30.0
#: control.lqr and labkit.lqr.design solve the same Riccati equation with the same SciPy solver;
#: different call paths (B sliced as B[:, [1]] or B[:, 1:2], Q as a list or a matrix) agree to
#: ~1e-12, a gain from another R or speed differs by far more than this
GAIN_RTOL = 1e-6

_TITLES = {"delta_t": "Task 7 (LQR gain for trailer steering δt)",
           "DeltaM": "Task 7 (LQR gain for torque vectoring ΔM)"}
_COLUMNS = {"delta_f": 0, "delta_t": 1, "DeltaM": 2}
_INPUT_WORDS = {"delta_f": "front steering δf", "delta_t": "trailer steering δt",
                "DeltaM": "torque vectoring ΔM"}


@never_raises("Task 7 (LQR gain)")
def check_lqr_gain(L: Any, Q: Any, model: LinearModel, params: Params, actuator: str,
                   vx: float = DESIGN_SPEED) -> CheckResult:
    """Task 7: is ``L`` the LQR gain of the weights ``Q`` (R = 1), and does it stabilise 1–50 m/s?

    Parameters
    ----------
    L : array_like, shape (1, 4) or (4,)
        The student's gain, for ``u = -L x`` on ``x = [vyc, Ozc, dGamma, Gamma]``.
    Q : array_like, shape (4,) or diagonal (4, 4)
        The student's state weights.
    model : LinearModel
        The student's own model (the one the gain was designed from).
    params : Params
    actuator : {"delta_t", "DeltaM"}
    vx : float
        The design speed [m/s].
    """
    task = _TITLES.get(actuator, "Task 7 (LQR gain)") if isinstance(actuator, str) else "Task 7 (LQR gain)"
    return _check(task, L, Q, model, params, actuator, vx)


@never_raises("Task 7 (LQR gain)")
def _check(task: str, L: Any, Q: Any, model: LinearModel, params: Params, actuator: Any,
           vx: float) -> CheckResult:
    from .. import lqr

    if not isinstance(actuator, str) or actuator not in _TITLES:
        return CheckResult(task, False, f"unknown actuator {actuator!r}: this check takes "
                                        "'delta_t' or 'DeltaM'")
    problem = setup_problem(task, model=model, params=params)
    if problem is not None:
        return problem
    try:
        vx = road_speed(vx, "vx")
    except ValueError as exc:
        return CheckResult(task, False, f"could not be analysed: {exc}")
    if L is None or Q is None:
        missing = " and ".join(n for n, v in (("Q", Q), ("L", L)) if v is None)
        return CheckResult(task, False, f"no answer yet: set {missing}")
    gain = _as_gain(L)
    if isinstance(gain, Finding):
        return failed(task, [gain])
    weights = _as_diagonal(Q)
    if isinstance(weights, Finding):
        return failed(task, [weights])
    try:
        mine = lqr.design(model, params, vx, actuator, weights, 1.0)
    except lqr.LQRError as exc:
        return failed(task, [Finding("Q", "wrong", why=f"no LQR can be designed with it: {exc}")])
    note = wrong_model_note(model, "this gain and its closed loop are")
    if not _close(gain, mine.L):
        return failed(task, [_which_gain(gain, mine, model, params, vx, weights, actuator)],
                      details=note)
    crit = lqr.fixed_gain_critical_speed(model, params, mine, SPEED_RANGE[1])
    if crit is None:
        zeta = lqr.closed_loop_sweep(model, params, np.linspace(*SPEED_RANGE, 100), mine).min_damping
        return passed(task, f"the LQR gain of your Q; held fixed, it keeps the closed loop stable "
                            f"from {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g} m/s (smallest damping "
                            f"ratio {zeta.min():.2f})", note)
    return CheckResult(task, False, _unstable(crit, model, params, bool(note)), note)


# ---------------------------------------------------------------------------------------------


def _as_gain(L: Any) -> np.ndarray | Finding:
    try:
        arr = np.asarray(L)
        if np.iscomplexobj(arr):
            return Finding("L", "type", why="it has complex entries; a state-feedback gain is real")
        arr = arr.astype(float)
    except (TypeError, ValueError):
        return Finding("L", "type", why=f"it must be an array of numbers, not a {type(L).__name__}")
    if arr.shape == (4,):
        arr = arr[None, :]
    if arr.shape == (4, 1):
        return Finding("L", "shape", why="it has shape (4, 1); a gain has one row per input and "
                                         "one column per state")
    if arr.ndim == 2 and arr.shape[1] == 4 and arr.shape[0] > 1:
        return Finding("L", "shape", why=f"it has {arr.shape[0]} rows, one per input it drives: "
                                         "the design used more columns of B than the actuator's")
    if arr.shape != (1, 4):
        return Finding("L", "shape", why=f"it has shape {arr.shape}; a gain for one actuator has "
                                         "one row and one entry per state vyc, Ozc, dGamma, Gamma")
    if not np.all(np.isfinite(arr)):
        return Finding("L", "type", why="it has entries that are not finite numbers")
    return arr


def _as_diagonal(Q: Any) -> np.ndarray | Finding:
    try:
        arr = np.asarray(Q, dtype=float)
    except (TypeError, ValueError):
        return Finding("Q", "type", why=f"Q must be numbers (four diagonal weights), not a "
                                        f"{type(Q).__name__}")
    if arr.shape == (4, 4):
        if np.count_nonzero(arr - np.diag(np.diag(arr))):
            return Finding("Q", "shape", why="it has entries off the diagonal; the task asks for a "
                                             "diagonal Q")
        arr = np.diag(arr)
    if arr.shape != (4,):
        return Finding("Q", "shape", why=f"it has shape {arr.shape}; Q is four diagonal weights "
                                         "(or a 4 × 4 diagonal matrix)")
    for k, w in enumerate(arr):
        if not np.isfinite(w):
            return Finding("Q", "type", term=f"Q[{k}]", why="a weight that is not a finite number")
        if w < 0:
            return Finding("Q", "sign", term=f"Q[{k}] (weight on {STATE_NAMES[k]})",
                           why="a weight on a squared state is a cost: xᵀQx must never be below 0")
    return arr


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.abs(a - b) <= GAIN_RTOL * np.abs(b).max() + 1e-300))


def _which_gain(gain, mine, model, params, vx, weights, actuator) -> Finding:
    """Name the kind of mistake: sign, input column, R, speed; or say it is not the LQR of Q."""
    import control


    if _close(-gain, mine.L):
        return Finding("L", "sign", why="labkit applies u = -L x, the convention of control.lqr")
    A, B = model.state_space(params, vx)
    for name, col in _COLUMNS.items():
        if name == actuator:
            continue
        try:
            other, _, _ = control.lqr(A, B[:, [col]], mine.Q, mine.R, method="scipy")
        except Exception:  # noqa: BLE001 - no LQR for that column: it is not the explanation
            continue
        other = np.asarray(other, dtype=float)
        if _close(gain, other) or _close(-gain, other):
            return Finding("L", "misfit", why=f"it is the LQR gain for {_INPUT_WORDS[name]} "
                                              f"(column {col} of B), not for {_INPUT_WORDS[actuator]}")
    R = _input_weight_of(gain, model, params, vx, actuator, weights)
    if R is not None:
        return Finding("the input weight R", "setting", why=(
            f"L is the LQR gain of your Q with R = {R:.3g}; the task sets R, only Q is yours to "
            "choose"))
    speed = _design_speed_of(gain, model, params, actuator, weights)
    if speed is not None:
        return Finding("the design speed", "setting", why=(
            f"L is the LQR gain of your Q at about {speed:.3g} m/s, not at the design speed "
            f"{vx:g} m/s"))
    listed = ", ".join(f"{w:g}" for w in weights)
    return Finding("L", "not own", why=f"it is not the LQR gain of your Q = diag({listed}) with "
                                        f"R = 1 for your model at {vx:g} m/s; compute it from A and "
                                        "B of your model at that speed")


def _input_weight_of(gain, model, params, vx, actuator, weights) -> float | None:
    """The input weight R ≠ 1 whose LQR gain (with the student's Q) is ``gain``, or None.

    The decades 1e-12 … 1e12 bracket it (a gain changes by orders of magnitude with R), then a
    bounded search on log10 R finds it to the check's tolerance, so any R a student may have
    typed (1e-6, 0.5, 1e3) is recognised, not only the decades.
    """
    from scipy.optimize import minimize_scalar

    from .. import lqr

    scale = np.abs(gain).max()

    def mismatch(log_r: float) -> float:
        try:
            other = lqr.design(model, params, vx, actuator, weights, 10.0 ** log_r)
        except lqr.LQRError:
            return np.inf
        return float(np.abs(other.L - gain).max() / scale)

    decades = np.arange(-12.0, 13.0)
    errors = [mismatch(d) for d in decades]
    best = float(decades[int(np.argmin(errors))])
    if not np.isfinite(min(errors)):
        return None
    # xatol 1e-9 in log10 R is a relative 2e-9 in R, far inside GAIN_RTOL on the gain
    found = minimize_scalar(mismatch, bounds=(best - 1.0, best + 1.0), method="bounded",
                            options={"xatol": 1e-9})
    R = 10.0 ** float(found.x)
    if abs(R - 1.0) < 1e-6:
        return None  # R = 1 is the task's; the gain differs for another reason
    try:
        other = lqr.design(model, params, vx, actuator, weights, R)
    except lqr.LQRError:
        return None
    return R if _close(gain, other.L) else None


def _design_speed_of(gain, model, params, actuator, weights) -> float | None:
    from .. import lqr

    for v in (10.0, 15.0, 20.0, 25.0, 35.0, 40.0, 45.0, 50.0, 1.0, 5.0, 60.0, 100.0, 108.0):
        try:
            other = lqr.design(model, params, v, actuator, weights, 1.0)
        except lqr.LQRError:
            continue
        if _close(gain, other.L):
            return v
    return None


def _unstable(crit, model, params, wrong_model: bool) -> str:
    """Why a fixed gain fails: where the closed loop is unstable, and what that points to."""
    from ..stability import critical_speed

    lo, hi = SPEED_RANGE
    kind = ("a complex pair of eigenvalues crosses into the right half-plane (growing oscillation)"
            if crit.kind == "oscillatory" else "a real eigenvalue passes through zero (divergence)")
    head = (f"this is the LQR gain of your Q, but held fixed it does not stabilise the whole range "
            f"{lo:g}–{hi:g} m/s")
    open_loop = critical_speed(model, params, v_max=hi)
    if crit.vx < lo:
        text = f"{head}: the closed loop is unstable already at the slowest speeds, below {lo:g} m/s"
        if open_loop is not None and open_loop.vx < lo:
            text += (f"; {kind}. Your model is unstable there without control too, which a "
                     "car–trailer at walking pace is not")
            text += (": the model is the likelier cause (see the note below)" if wrong_model else
                     ": look at the open-loop damping at the slowest speeds")
        else:
            text += (f"; {kind}. Without control your model is stable there: the gain, held "
                     "fixed, destabilises the slow speeds; look at the closed-loop damping at the "
                     "slowest speeds")
        return text
    text = (f"{head}: the closed loop is unstable from {crit.vx:.1f} m/s ({crit.kmh:.0f} km/h) "
            f"on; {kind}")
    if open_loop is not None and abs(open_loop.vx - crit.vx) < 0.01 * open_loop.vx:
        return text + (". That is where the car–trailer becomes unstable without control: the gain "
                       "is too weak to change the dynamics; compare the size of your weights with "
                       "the units of the input")
    return text + (f". The weights decide how hard the controller acts; look at the closed-loop "
                   f"damping with the gain held fixed around {crit.vx:.0f} m/s")
