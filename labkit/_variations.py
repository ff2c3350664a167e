"""The parameter variations of the studies, defined once on top of :class:`labkit.Params`.

``"l2t"`` moves the trailer CoM keeping L_t = l1t + l2t (:meth:`Params.with_trailer_com`),
``"trailer_scale"`` multiplies mt and It by one factor (:meth:`Params.scale_trailer`), and any
other name of Table 1 replaces that value (:meth:`Params.replace`).  Used by
:func:`labkit.damping_map` (a grid of values) and :mod:`labkit.studies` (one value at a time);
private to labkit (:func:`labkit.studies.vary` is its public name).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _validate as V
from .params import PARAMETER_INFO, Params

__all__ = ["VARIABLES", "check_name", "vary", "grid"]

#: every name that can be varied
VARIABLES = ("l2t", "trailer_scale", *(k for k in PARAMETER_INFO if k != "l2t"))


def check_name(name: Any) -> None:
    """Refuse a name that is not in :data:`VARIABLES` (the nearest one is suggested)."""
    if not isinstance(name, str) or name not in VARIABLES:
        raise ValueError(f"cannot vary {V.describe(name)}: use a parameter name, 'l2t' or "
                         f"'trailer_scale'{V.suggestion(name, VARIABLES)}")


def vary(params: Params, name: str, value: float) -> Params:
    """One parameter variation: ``"l2t"`` (L_t kept), ``"trailer_scale"`` or a parameter name.

    Raises
    ------
    ValueError
        For an unknown name (``ParamsError`` for a bad value).
    """
    check_name(name)
    if name == "l2t":
        return params.with_trailer_com(value)
    if name == "trailer_scale":
        return params.scale_trailer(value)
    return params.replace(**{name: value})


def grid(params: Params, name: str, values: np.ndarray) -> dict[str, np.ndarray]:
    """``{parameter: column of values}``, one row per entry of ``values`` (each one :func:`vary`),
    for a vectorised :meth:`LinearModel.state_space` over a grid of values × speeds."""
    check_name(name)
    varied = [vary(params, name, float(v)) for v in np.ravel(values)]
    return {k: np.array([getattr(p, k) for p in varied])[:, None] for k in PARAMETER_INFO}
