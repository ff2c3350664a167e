"""A speed the student wrote as an answer (Tasks 6a–6c): one positive number in m/s, or why not.

Every check that takes a speed reads it here, so each accepts the same spellings (an int, a
float, a numpy scalar or 0-d array) and refuses the rest with the same words.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from ..stability import CriticalSpeed
from .findings import Finding

__all__ = ["speed_answer"]


def speed_answer(value: Any, name: str) -> float | Finding:
    """``value`` as a speed [m/s], or the :class:`Finding` that says why it is not one.

    Refused, each with a finding on ``name``: None (no answer yet), text (a quoted number
    included), True/False, a :class:`~labkit.stability.CriticalSpeed` (its ``.vx`` is meant),
    several values, a complex or other non-real number, and a number that is not a positive,
    finite speed.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()   # numpy's one-number array: a number
    if value is None:
        return Finding(name, "no answer")
    if isinstance(value, (str, bytes)):
        return Finding(name, "type", why=f"it is text ({value!r}); write the speed as a number in "
                                         "m/s, without quotes")
    if isinstance(value, (bool, np.bool_)):
        return Finding(name, "type", why="it is True or False; write a speed in m/s")
    if isinstance(value, CriticalSpeed):
        return Finding(name, "type", why="it is a CriticalSpeed result; its .vx is the speed in m/s")
    if isinstance(value, np.ndarray) or (not isinstance(value, numbers.Number)
                                         and hasattr(value, "__len__")):
        return Finding(name, "shape", why=f"it is a {type(value).__name__} of values; write one "
                                          "speed in m/s")
    if not isinstance(value, numbers.Real):
        return Finding(name, "type", why=f"it is a {type(value).__name__}; write a real number "
                                         "in m/s")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        return Finding(name, "type", why=f"{v:g} is not a positive speed in m/s")
    return v
