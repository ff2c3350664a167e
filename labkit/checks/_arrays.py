"""Small numeric helpers of the Task 5 checks: an answer as an array, and equality to rounding."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from ._exact import AnswerError

__all__ = ["as_array", "close", "solves"]


def as_array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    if value is None:
        raise AnswerError(f"{name} is None: no answer yet")
    try:
        arr = np.asarray(sp.Matrix(value).evalf() if isinstance(value, sp.MatrixBase) else value,
                         dtype=float)
    except (TypeError, ValueError):
        raise AnswerError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    if len(shape) == 1 and arr.size == shape[0]:
        arr = arr.reshape(shape)  # a column or row vector is fine for dx
    if arr.shape != shape:
        raise AnswerError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise AnswerError(f"{name} contains inf or nan")
    return arr


def close(X: np.ndarray, Y: np.ndarray) -> bool:
    # float64 results of the same 4x4 solve agree to ~1e-12 relative (cond(M) is below ~1e4 for
    # the lab's parameters); a formula mistake changes entries at order one.
    return bool(np.linalg.norm(X - Y) <= 1e-9 * (np.linalg.norm(X) + np.linalg.norm(Y)))


def solves(M: np.ndarray, X: np.ndarray, Y: np.ndarray) -> bool:
    """M X = Y to rounding (same reasoning as :func:`close`)."""
    scale = np.linalg.norm(M) * np.linalg.norm(X) + np.linalg.norm(Y)
    return bool(np.linalg.norm(M @ X - Y) <= 1e-9 * scale)

