"""Factors that can vanish: an equation is right only if it is right at every speed and parameter.

The checks compare answers at a few parameter points.  An equation multiplied by a factor such
as ``vx - 10`` or ``l2t`` agrees with a right one wherever the factor is not zero, so it would pass
there and fail where the factor vanishes (``M`` singular at 10 m/s, or at ``l2t = 0`` of Table 1).
This module finds such factors, exactly: a factor whose sign sympy can prove from the symbols'
assumptions (masses, inertias, stiffnesses, lever arms and ``vx`` positive; ``l2t`` real) never
vanishes and is fine; any other factor can be zero for some admissible values and is refused.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy as sp

__all__ = ["vanishing_factor", "can_vanish"]


def can_vanish(factor: sp.Expr) -> bool:
    """True unless ``factor``'s sign is fixed by the assumptions on its symbols (a non-zero number,
    ``mc``, ``l1c + l2c``, ``l2t**2 + 1``, ...)."""
    if not factor.free_symbols:
        return factor == 0
    return not (factor.is_positive or factor.is_negative)


def vanishing_factor(expr: sp.Expr, variables: Sequence[sp.Symbol],
                     coefficients: Mapping[sp.Symbol, sp.Expr] | None = None
                     ) -> tuple[str, sp.Expr] | None:
    """A factor of ``expr`` that can vanish: ``("carries", g)`` for a factor ``g`` of every term,
    ``("divides", g)`` for one of its denominator, or None.

    Parameters
    ----------
    expr : sympy.Expr
        Linear in ``variables`` (already checked); coefficients rational in the parameters.
    variables : sequence of Symbol
        The quantities the expression is linear in (states, derivatives, inputs, forces).
    coefficients : mapping, optional
        ``{variable: coefficient}`` of ``expr`` if already known (saves splitting it again).
    """
    terms = (sp.collect(sp.expand(expr), list(variables), evaluate=False) if coefficients is None
             else coefficients)
    parts = [c.as_numer_denom() for v, c in terms.items() if v != 1 and c != 0]
    # denominators: almost always a product of positive symbols (vx, a mass), provably non-zero
    for _, den in parts:
        if not can_vanish(den):
            continue
        for fac, _ in sp.factor_list(sp.fraction(sp.cancel(den))[0])[1]:
            if can_vanish(fac):
                return "divides", fac
    # a factor common to every term divides each numerator; one provably non-zero numerator
    # (2*kf, -mc, ...) rules that out without any polynomial algebra
    nums = [num for num, _ in parts]
    if not nums or any(not can_vanish(num) for num in nums):
        return None
    content = sp.gcd_list(nums) if len(nums) > 1 else nums[0]
    for fac, _ in sp.factor_list(content)[1]:
        if can_vanish(fac):
            return "carries", fac
    return None
