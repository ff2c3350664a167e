"""Manoeuvres for :func:`labkit.simulate`: front-steering inputs as functions of time.

Each helper returns a callable ``f(t)`` giving the steering angle in radians; it works on a float
(fast, for the integrator) and on an array (for plotting), and carries a ``breakpoints``
attribute (the corners of the signal) at which :func:`labkit.simulate` restarts its integrator.
Amplitudes are given in degrees, as in the course text.  Also importable from
:mod:`labkit.simulation`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from . import _validate as V
from .params import Params

#: the longest lane change [s] (an hour: longer than any run)
MAX_DURATION = 3600.0

__all__ = ["course_sine_steer", "sine_steer", "step_steer", "lane_change"]


@dataclasses.dataclass(frozen=True)
class _SineSteer:
    """``amplitude * sin(omega (t - t0))`` for ``periods`` periods from ``t0``, else 0 [rad]."""

    amplitude: float
    omega: float
    t0: float
    periods: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "_t1", self.t0 + self.periods * 2 * math.pi / self.omega)

    @property
    def breakpoints(self) -> tuple[float, float]:
        return (self.t0, self._t1)

    def __repr__(self) -> str:
        return (f"sine_steer(amplitude_deg={math.degrees(self.amplitude):.6g}, "
                f"omega={self.omega:.6g}, t0={self.t0:g}, periods={self.periods:g})")

    def __call__(self, t):
        t1 = self._t1
        if isinstance(t, (float, int)):
            return self.amplitude * math.sin(self.omega * (t - self.t0)) if self.t0 <= t <= t1 else 0.0
        t = np.asarray(t, dtype=float)
        on = (t >= self.t0) & (t <= t1)
        return np.where(on, self.amplitude * np.sin(self.omega * (t - self.t0)), 0.0)


@dataclasses.dataclass(frozen=True)
class _StepSteer:
    """0 before ``t0``, a linear ramp over ``ramp`` seconds, then ``amplitude`` [rad]."""

    amplitude: float
    t0: float
    ramp: float = 0.0

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return (self.t0, self.t0 + self.ramp) if self.ramp > 0 else (self.t0,)

    def __repr__(self) -> str:
        return (f"step_steer(amplitude_deg={math.degrees(self.amplitude):.6g}, t0={self.t0:g}, "
                f"ramp={self.ramp:g})")

    def __call__(self, t):
        if isinstance(t, (float, int)):
            if t < self.t0:
                return 0.0
            if self.ramp > 0 and t < self.t0 + self.ramp:
                return self.amplitude * (t - self.t0) / self.ramp
            return self.amplitude
        t = np.asarray(t, dtype=float)
        if self.ramp > 0:
            return self.amplitude * np.clip((t - self.t0) / self.ramp, 0.0, 1.0)
        return np.where(t >= self.t0, self.amplitude, 0.0)


def sine_steer(amplitude_deg: float = 0.1, omega: float = 2.0, t0: float = 1.0,
               periods: float = 1.0) -> Callable:
    """A sine steer: ``δf(t) = A sin(ω (t − t0))`` for ``periods`` periods from ``t0``, else 0.

    Parameters
    ----------
    amplitude_deg : float
        Amplitude A [deg] (the returned function gives radians).
    omega : float
        Angular frequency ω [rad/s], positive.
    t0 : float
        Start [s].
    periods : float
        Number of periods, positive.

    Returns
    -------
    callable
        ``f(t) -> δf`` [rad], vectorised over arrays, with a ``breakpoints`` attribute.
    """
    omega = V.positive(omega, "omega", unit="rad/s")
    periods = V.positive(periods, "periods")
    return _SineSteer(math.radians(V.real(amplitude_deg, "amplitude_deg")), omega,
                      V.real(t0, "t0"), periods)


def step_steer(amplitude_deg: float = 0.5, t0: float = 1.0, ramp: float = 0.0) -> Callable:
    """A step steer of ``amplitude_deg`` [deg] at ``t0`` [s], optionally ramped over ``ramp`` [s].

    Returns
    -------
    callable
        ``f(t) -> δf`` [rad], vectorised, with a ``breakpoints`` attribute.
    """
    ramp = V.real(ramp, "ramp")
    if ramp < 0:
        raise ValueError(f"ramp must be zero or positive (s), got {ramp!r}")
    return _StepSteer(math.radians(V.real(amplitude_deg, "amplitude_deg")), V.real(t0, "t0"), ramp)


def lane_change(vx: float, offset: float = 3.5, duration: float = 3.0, t0: float = 1.0,
                params: Params | None = None) -> Callable:
    """A single lane change: one sine period of front steering sized for a lateral ``offset``.

    The amplitude comes from the kinematic (neutral-steer) relation a_y ≈ vx² δ / (l1c + l2c):
    one sine period of length ``duration`` then moves the car sideways by about
    ``vx² A duration² / (2π (l1c + l2c))``, set equal to ``offset``.  Understeer and the trailer
    make the real offset differ somewhat; scale ``offset`` if a run must hit a lane exactly.

    Parameters
    ----------
    vx : float
        The speed the manoeuvre is planned for [m/s].
    offset : float
        Lateral offset to the left [m] (negative: to the right).
    duration : float
        Duration of the steering period [s].
    t0 : float
        Start [s].
    params : Params, optional
        For the wheelbase; default Table 1 (3.2 m).

    Returns
    -------
    callable
        ``f(t) -> δf`` [rad], vectorised, with a ``breakpoints`` attribute.
    """
    vx = V.road_speed(vx, "lane_change: vx")
    # longer than any run (and the amplitude, ~1/duration², would underflow past 1e150 s)
    duration = V.in_range(duration, "lane_change: duration", 0.0, MAX_DURATION, unit="s",
                          low_open=True)
    wheelbase = 3.2 if params is None else params.l1c + params.l2c
    amplitude = 2 * math.pi * wheelbase * V.real(offset, "offset") / (vx**2 * duration**2)
    return _SineSteer(amplitude, 2 * math.pi / duration, V.real(t0, "t0"))


course_sine_steer = sine_steer(0.1, 2.0, 1.0)
"""The course's manoeuvre: one period of 0.1° · sin(2 (t − 1)) from t = 1 s; ``δf(t)`` in rad."""
