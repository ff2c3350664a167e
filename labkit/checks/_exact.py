"""Exact arithmetic shared by the checks and by ``python -m tests.make_fingerprints``.

Answers are judged at a few fixed parameter points with rational values, in exact rational
arithmetic, so every comparison is an equality and no tolerance is needed.  Helpers here read a
student's expression into coefficients of chosen variables (refusing non-linear terms and unknown
symbols with a message), evaluate coefficients exactly, and hash values for the fingerprint file.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import sympy as sp

from .. import symbols as S
from .._validate import read_text_file
from ..errors import LabSetupError, require_data_file
from ..linear_model import as_expression as _as_expression
from ..linear_model import linear_terms as _linear_terms
from .context import current
from .findings import unknown_name

__all__ = [
    "AnswerError", "FINGERPRINT_FORMAT", "POINT_SYMBOLS", "CODE_NAME", "SYMBOL",
    "as_expression", "rationalize", "split_linear", "evaluate", "fingerprints",
    "point_values",
    "value_hash", "canonical_rows", "same_spelling", "code_text",
]

FINGERPRINT_FORMAT = "labkit-fingerprints"
#: parameters and speed, in the order the fingerprint points list them
POINT_SYMBOLS: dict[str, sp.Symbol] = {**S.PARAMETERS, "vx": S.vx}
#: sympy symbol -> the name it has in labkit.symbols (what a student types)
CODE_NAME: dict[sp.Symbol, str] = {sym: name for name, (sym, _, _) in S.NOTATION.items()}
SYMBOL: dict[str, sp.Symbol] = {name: sym for sym, name in CODE_NAME.items()}
_LATEX_NAMES = {str(sym) for sym in CODE_NAME}


class AnswerError(ValueError):
    """An answer cannot be read (wrong type, unknown symbol, non-linear term, ...)."""


# ---------------------------------------------------------------------------------------------
# reading answers


def as_expression(item: Any, what: str) -> sp.Expr:
    """Turn one answer item (expression or ``Eq``) into a sympy expression meaning ``0 = expr``."""
    if item is None:
        raise AnswerError(f"{what} is None: no answer yet")
    return rationalize(_as_expression(item, what, AnswerError))


def same_spelling(expr: sp.Expr) -> sp.Expr:
    """Replace the other accepted spellings of a quantity (``labkit.symbols.SPELLINGS``) by its name."""
    swap = {SYMBOL[alias]: SYMBOL[name] for name, aliases in S.SPELLINGS.items() for alias in aliases}
    return expr.xreplace(swap)


def code_text(expr: sp.Expr) -> str:
    """``expr`` written with the code names a student types (``vx - 10``, not ``v_x - 10``)."""
    from ..linear_model import code_string

    return code_string(expr)


def rationalize(expr: sp.Expr) -> sp.Expr:
    """Replace floating-point numbers by the fractions they stand for (0.5 -> 1/2)."""
    floats = expr.atoms(sp.Float)
    if not floats:
        return expr
    swap = {}
    for f in floats:
        value = float(f)
        near = Fraction(value).limit_denominator(10**6)
        exact = near if abs(float(near) - value) <= 1e-12 * abs(value) else Fraction(value)
        swap[f] = sp.Rational(exact.numerator, exact.denominator)
    return expr.xreplace(swap)


def split_linear(
    expr: sp.Expr,
    variables: Sequence[sp.Symbol],
    coefficient_symbols: Iterable[sp.Symbol],
    what: str,
    symbol_hints: Mapping[sp.Symbol, str] | None = None,
) -> dict[sp.Symbol, sp.Expr]:
    """Split ``expr`` into ``sum(coefficient * variable)``.

    Parameters
    ----------
    expr : sympy.Expr
    variables : sequence of Symbol
        The quantities the expression must be linear in.
    coefficient_symbols : iterable of Symbol
        The symbols allowed inside coefficients (parameters, vx).
    what : str
        How to name the expression in messages ("f_2", "equation 1").
    symbol_hints : mapping, optional
        Extra words for labkit symbols that do not belong here.

    Raises
    ------
    AnswerError
        For unknown symbols (all listed), undefined functions, a term without a variable, or a
        term that is not linear in the variables.
    """
    allowed = set(variables) | set(coefficient_symbols)
    funcs = sorted({str(a.func) for a in expr.atoms(sp.core.function.AppliedUndef)})
    if funcs:
        raise AnswerError(f"{what} uses undefined function(s) {', '.join(funcs)}; use plain symbols")
    unknown = sorted(expr.free_symbols - allowed, key=str)
    strangers = [s for s in unknown if s not in CODE_NAME and str(s) not in SYMBOL
                 and str(s) not in _LATEX_NAMES]
    if strangers:  # a name not in the notation table: a naming slip, not physics
        known = [CODE_NAME[s] for s in allowed if s in CODE_NAME]
        raise AnswerError(f"{what}: " + "; ".join(unknown_name(str(s), known) for s in strangers))
    if unknown:
        described = "; ".join(_describe(s, allowed, symbol_hints or {}) for s in unknown)
        raise AnswerError(f"{what} contains symbol(s) that do not belong here: {described}")
    return _linear_terms(expr, variables, what, AnswerError)


def evaluate(coefficient: sp.Expr, point: Mapping[sp.Symbol, sp.Rational]) -> Fraction | None:
    """Exact value of a coefficient at a rational point; None if it is not a rational number."""
    value = coefficient.xreplace(point)
    if not value.is_Rational:
        value = sp.nsimplify(value) if value.is_number else value
        if not value.is_Rational:
            return None
    return Fraction(int(value.p), int(value.q))


# ---------------------------------------------------------------------------------------------
# fingerprint data


_MAX_FINGERPRINT_BYTES = 16 * 1024 * 1024   # the files are ~50 kB


def fingerprints() -> dict[str, Any]:
    """The fingerprint data of the current check context (:mod:`labkit.checks.context`).

    The shipped file unless a :func:`~labkit.checks.context.checking` block names another
    (the instructor's set, for the grader's verdicts).  Each file is read once while it stays the
    same on disk.
    """
    path = current().fingerprints
    if path is None:
        return _shipped()
    try:
        st = path.stat()
    except OSError:
        return _read(path)   # read_text_file says what is wrong with it
    return _read_cached(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=1)
def _shipped() -> dict[str, Any]:
    text = require_data_file("fingerprints.json").read_text(encoding="utf-8")
    return _parsed(text, "labkit/data/fingerprints.json")


@functools.lru_cache(maxsize=4)
def _read_cached(path: Path, mtime_ns: int, size: int) -> dict[str, Any]:
    return _read(path)


def _read(path: Path) -> dict[str, Any]:
    text = read_text_file(path, what="fingerprint file", max_bytes=_MAX_FINGERPRINT_BYTES,
                          error=LabSetupError, missing="the fingerprint file is missing; "
                          "regenerate it with python -m tests.make_fingerprints")
    return _parsed(text, str(path))


def _parsed(text: str, where: str) -> dict[str, Any]:
    data = json.loads(text)
    if data.get("format") != FINGERPRINT_FORMAT:
        raise LabSetupError(f"{where} is not a labkit fingerprint file")
    return data


def point_values(point: Mapping[str, str]) -> dict[sp.Symbol, sp.Rational]:
    """Turn a stored point ``{"mc": "1234/7", ...}`` into ``{symbol: Rational}``."""
    return {POINT_SYMBOLS[name]: sp.Rational(value) for name, value in point.items()}


def value_hash(salt: str, key: str, k: int, value: Fraction | None) -> str:
    """Salted hash of an exact value: equal values give equal hashes, nothing else is revealed."""
    text = "irrational" if value is None else f"{value.numerator}/{value.denominator}"
    return hashlib.sha256(f"{salt}|{key}|{k}|{text}".encode()).hexdigest()[:16]


def canonical_rows(
    rows: Sequence[Sequence[Fraction]], pivots: Sequence[int]
) -> list[list[Fraction]] | None:
    """Solve the rows for the pivot columns: ``P^-1 rows`` with ``P = rows[:, pivots]``.

    Two sets of equations describe the same relations exactly when their canonical rows agree.
    Returns None when ``P`` is singular.
    """
    n = len(pivots)
    P = [[row[j] for j in pivots] for row in rows]
    inv = _inverse(P)
    if inv is None:
        return None
    width = len(rows[0])
    return [[sum(inv[r][i] * rows[i][c] for i in range(n)) for c in range(width)] for r in range(n)]


# ---------------------------------------------------------------------------------------------
# private helpers


def _inverse(P: list[list[Fraction]]) -> list[list[Fraction]] | None:
    n = len(P)
    a = [[Fraction(x) for x in row] + [Fraction(int(i == j)) for j in range(n)]
         for i, row in enumerate(P)]
    for col in range(n):
        pivot = next((r for r in range(col, n) if a[r][col] != 0), None)
        if pivot is None:
            return None
        a[col], a[pivot] = a[pivot], a[col]
        inv_p = 1 / a[col][col]
        a[col] = [x * inv_p for x in a[col]]
        for r in range(n):
            if r != col and a[r][col] != 0:
                factor = a[r][col]
                a[r] = [x - factor * y for x, y in zip(a[r], a[col], strict=True)]
    return [row[n:] for row in a]


def _describe(sym: sp.Symbol, allowed: set[sp.Symbol], hints: Mapping[sp.Symbol, str]) -> str:
    name = str(sym)
    code = CODE_NAME.get(sym)
    if code is not None:
        return f"{code} ({hints[sym]})" if sym in hints else f"{code} (not part of this answer)"
    by_name = {str(s): s for s in SYMBOL.values()}
    if name in SYMBOL or name in by_name:
        target = SYMBOL.get(name, by_name.get(name))
        return (f"{name} (a new symbol made with sp.Symbol, not labkit's {CODE_NAME[target]}; "
                f"import {CODE_NAME[target]} from labkit.symbols)")
    return unknown_name(name, [CODE_NAME[s] for s in allowed if s in CODE_NAME])
