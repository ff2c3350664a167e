"""Checking the arguments of an LQR design: the actuator, the weights Q and R (private).

Each check names the argument, its value and what is accepted, and raises :class:`LQRError`
(defined here, importable from :mod:`labkit.lqr` where users meet it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _validate as V
from ._names import STATE_NAMES as STATES

__all__ = ["LQRError", "ACTUATORS", "check_actuator", "check_Q", "check_R", "numbers"]

#: actuator name -> the inputs it drives (names of labkit.simulate)
ACTUATORS = {"delta_t": ("delta_t",), "DeltaM": ("DeltaM",), "both": ("delta_t", "DeltaM")}
_SYMMETRY_RTOL = 1e-10   # |Q - Q^T| allowed relative to max |Q|: roundoff of a computed Q


class LQRError(ValueError):
    """A design that cannot be made: bad Q or R, unknown actuator, (A, B) not stabilisable."""


LQRError.__module__ = "labkit.lqr"   # its public home (where users import it from)


def check_actuator(actuator: Any) -> tuple[str, ...]:
    if isinstance(actuator, str) and actuator in ACTUATORS:
        return ACTUATORS[actuator]
    raise LQRError(f"actuator: unknown actuator {actuator!r}{V.suggestion(actuator, ACTUATORS)} "
                   f"(choose from {', '.join(repr(v) for v in ACTUATORS)})")


def numbers(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array (complex entries refused, non-finite ones kept for the caller)."""
    return V.real_array(value, name, finite=False, what="numbers", error=LQRError)


def check_Q(Q: Any) -> np.ndarray:
    q = numbers(Q, "Q")
    if q.shape == (4,):
        q = np.diag(q)
        diagonal = True
    elif q.shape == (4, 4):
        diagonal = False
    else:
        raise LQRError(f"Q must be the 4 diagonal weights (one per state {', '.join(STATES)}) or a "
                       f"4 × 4 matrix, got shape {q.shape}")
    bad = np.argwhere(~np.isfinite(q))
    if bad.size:
        i, j = bad[0]
        where = f"Q[{i}] (weight on {STATES[i]})" if diagonal else f"Q[{i}, {j}]"
        raise LQRError(f"{where} must be finite, got {q[i, j]}")
    for i in range(4):
        if q[i, i] < 0:
            where = f"Q[{i}]" if diagonal else f"Q[{i}, {i}]"
            raise LQRError(f"{where} (weight on {STATES[i]}) is negative ({q[i, i]:g}); weights "
                           "must be zero or positive")
    size = np.abs(q).max()
    asym = np.abs(q - q.T)
    if asym.max() > _SYMMETRY_RTOL * size:
        i, j = np.unravel_index(np.argmax(asym), asym.shape)
        raise LQRError(f"Q must be symmetric: Q[{i}, {j}] = {q[i, j]:g} but Q[{j}, {i}] = "
                       f"{q[j, i]:g}")
    q = 0.5 * (q + q.T)   # exactly symmetric: python-control checks symmetry with an absolute tolerance
    if not diagonal and size > 0:
        smallest = np.linalg.eigvalsh(q).min()
        if smallest < -1e-12 * size:
            raise LQRError(f"Q must be positive semi-definite (xᵀQx ≥ 0 for every x); its smallest "
                           f"eigenvalue is {smallest:.3g}")
    return q


def check_R(R: Any, m: int) -> np.ndarray:
    r = numbers(R, "R")
    if r.size == 1 and r.ndim <= 2:
        r = float(r.ravel()[0]) * np.eye(m)
    elif m == 2 and r.shape == (2,):
        r = np.diag(r)
    elif r.shape != (m, m):
        want = "a number" if m == 1 else "a number, 2 diagonal entries or a 2 × 2 matrix"
        raise LQRError(f"R must be {want} for {m} input(s), got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise LQRError(f"R must be finite, got {r.tolist()}")
    if m == 1 or np.count_nonzero(r - np.diag(np.diag(r))) == 0:
        for k, v in enumerate(np.diag(r)):
            if v <= 0:
                where = "R" if m == 1 else f"R[{k}, {k}]"
                raise LQRError(f"{where} must be positive (R > 0: every input must cost something), "
                               f"got {v:g}")
        return r
    if np.abs(r - r.T).max() > _SYMMETRY_RTOL * np.abs(r).max():
        raise LQRError(f"R must be symmetric, got {r.tolist()}")
    r = 0.5 * (r + r.T)
    if np.linalg.eigvalsh(r).min() <= 0:
        raise LQRError(f"R must be positive definite (uᵀRu > 0 for every u ≠ 0), got {r.tolist()}")
    return r
