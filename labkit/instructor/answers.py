"""Read handed-in answers back into Python objects, trusting nothing in them.

A hand-in (:mod:`labkit.handin`) arrives from a student's sandbox as JSON.  This module turns it
back into numbers, arrays, sympy expressions, :class:`labkit.Params` and models, with the same
care as the model-file loader: nothing is evaluated, imported or unpickled; every size is
bounded before work proportional to it is done; anything unexpected becomes an
:class:`Unreadable` value (which the verdict reports as "could not be read"), never an exception
from deep inside json, ast or sympy.

Sympy expressions come as ``srepr`` text.  It is parsed with :func:`ast.parse` and rebuilt from
a whitelist: the constructors ``Symbol``, ``Integer``, ``Rational``, ``Float``, ``Add``, ``Mul``,
``Pow``, a few elementary functions, ``Eq``, ``Tuple`` and dense matrices, with literal
arguments only.  Integers have at most :data:`MAX_DIGITS` digits and a numeric power an exponent
of at most :data:`MAX_POWER`, so no expression can make sympy compute for long while it is
built.  Nor while it is judged: before sympy sees it, the size the expression would have once
expanded is estimated from the tree (:func:`expansion_size`: sums add terms, products multiply
them, an integer power of a sum counts its multinomial terms, degrees add and multiply alike),
and an expression that would expand to more than :data:`MAX_TERMS` terms or a degree above
:data:`MAX_DEGREE` is refused, as is one nested deeper than :data:`MAX_DEPTH` — an answer built
to be slow, ``(a + b)**640`` for example, is "could not be read", in an instant.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
from typing import Any

__all__ = ["Unreadable", "FileText", "decode", "decode_payload", "parse_srepr", "expansion_size",
           "MAX_PAYLOAD_BYTES", "MAX_DIGITS", "MAX_POWER", "MAX_TERMS", "MAX_DEGREE", "TOO_BIG"]

MAX_PAYLOAD_BYTES = 4_000_000   # one check cell's hand-in (two model files are ~20 kB)
MAX_NODES = 200_000             # tagged items of one payload, and nodes of one expression
MAX_DEPTH = 64                  # nesting of containers, and of an expression
MAX_DIGITS = 60                 # digits of an integer literal
MAX_POWER = 64                  # |exponent| of a power whose base is a number
MAX_TEXT = 2_000_000            # characters of a string, an expression or a file
#: terms one handed-in expression (all entries of a matrix or list together) may expand to;
#: the answers of the lab expand to about 60 at most (a sum of 13 parameters cubed, 455 terms,
#: takes a Task 4 verdict some 8 s)
MAX_TERMS = 500
#: total degree one handed-in expression may reach when expanded (symbols count 1, numbers 0);
#: the answers of the lab have degree 5 at most
MAX_DEGREE = 24
#: the start of the reason an expression built to be slow is refused with
TOO_BIG = "an expression that would be far too large once expanded"


@dataclasses.dataclass(frozen=True)
class Unreadable:
    """An answer that could not be handed in or read back; ``why`` says what it was."""

    why: str

    def __repr__(self) -> str:
        return f"<unreadable answer: {self.why}>"


@dataclasses.dataclass(frozen=True)
class FileText:
    """A hand-off file handed in as text (``text`` None when it was missing: ``why``)."""

    name: str
    text: str | None
    why: str = ""


class _Bad(Exception):
    pass


def decode_payload(raw: Any) -> tuple[str, dict[str, Any]]:
    """``(grade_id, {name: value})`` of one hand-in (a dict, or its JSON text).

    Raises
    ------
    ValueError
        If it is not a hand-in at all (no grade id, not a mapping, too large).
    """
    if isinstance(raw, (str, bytes)):
        if len(raw) > MAX_PAYLOAD_BYTES:
            raise ValueError(f"a hand-in of {len(raw)} bytes is larger than {MAX_PAYLOAD_BYTES}")
        try:
            raw = json.loads(raw)
        except (ValueError, RecursionError) as exc:
            raise ValueError(f"a hand-in that is not JSON ({str(exc)[:80]})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("grade_id"), str) \
            or not isinstance(raw.get("answers"), dict):
        raise ValueError("not a hand-in (no grade_id and answers)")
    budget = [MAX_NODES]
    answers = {}
    for name, value in raw["answers"].items():
        if isinstance(name, str) and len(name) <= 100:
            answers[name] = decode(value, budget)
    return raw["grade_id"][:100], answers


def decode(tree: Any, budget: list[int] | None = None) -> Any:
    """One tagged value (see :func:`labkit.handin.encode`) back as a Python object."""
    budget = [MAX_NODES] if budget is None else budget
    try:
        return _decode(tree, budget, 0)
    except _Bad as exc:
        return Unreadable(str(exc))
    except RecursionError:
        return Unreadable("nested too deeply")


def _decode(tree: Any, budget: list[int], depth: int) -> Any:
    budget[0] -= 1
    if budget[0] < 0 or depth > MAX_DEPTH:
        raise _Bad("too large or nested too deeply")
    if not isinstance(tree, dict) or len(tree) != 1:
        raise _Bad("not a tagged value")
    (tag, value), = tree.items()
    if tag == "none":
        return None
    if tag == "bool" and isinstance(value, bool):
        return value
    if tag == "int" and isinstance(value, str) and _is_integer_text(value):
        return int(value)
    if tag == "float":
        return _float(value)
    if tag == "complex" and isinstance(value, list) and len(value) == 2:
        return complex(_float(value[0]), _float(value[1]))
    if tag == "str" and isinstance(value, str) and len(value) <= MAX_TEXT:
        return value
    if tag in ("list", "tuple") and isinstance(value, list):
        items = [_decode(v, budget, depth + 1) for v in value]
        return items if tag == "list" else tuple(items)
    if tag == "dict" and isinstance(value, list):
        out = {}
        for pair in value:
            if not isinstance(pair, list) or len(pair) != 2:
                raise _Bad("a damaged mapping")
            key = _decode(pair[0], budget, depth + 1)
            try:
                out[key] = _decode(pair[1], budget, depth + 1)
            except TypeError:
                raise _Bad("a mapping with a key that cannot be a key") from None
        return out
    if tag == "array" and isinstance(value, dict):
        return _array(value, budget)
    if tag == "sympy" and isinstance(value, str):
        expr = parse_srepr(value)
        if isinstance(expr, Unreadable) and expr.why.startswith(TOO_BIG):
            raise _Bad(expr.why)   # the whole answer, even when the bomb is one entry of a list
        return expr
    if tag == "params" and isinstance(value, dict):
        return _params(value)
    if tag == "file" and isinstance(value, dict) and isinstance(value.get("name"), str):
        text = value.get("text")
        if isinstance(text, str) and len(text) <= MAX_TEXT:
            return FileText(value["name"], text)
        return FileText(value["name"], None, str(value.get("missing", "not handed in"))[:200])
    if tag == "unreadable" and isinstance(value, dict):
        return Unreadable(f"{str(value.get('type', '?'))[:100]}: {str(value.get('why', ''))[:200]}")
    raise _Bad(f"an unexpected value of kind {str(tag)[:30]!r}")


def _is_integer_text(text: str) -> bool:
    digits = text[1:] if text.startswith("-") else text
    return 0 < len(digits) <= MAX_DIGITS and digits.isascii() and digits.isdigit()


def _float(value: Any) -> float:
    if isinstance(value, bool):
        raise _Bad("a damaged number")
    if isinstance(value, (int, float)):
        return float(value)
    if value in ("nan", "inf", "-inf"):
        return float(value)
    raise _Bad("a damaged number")


def _array(value: dict, budget: list[int]) -> Any:
    import numpy as np

    kind, shape, data = value.get("kind"), value.get("shape"), value.get("data")
    if kind not in ("b", "i", "u", "f", "c") or not isinstance(shape, list) or \
            not isinstance(data, list) or len(shape) > 8 or \
            not all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= MAX_NODES for n in shape):
        raise _Bad("a damaged array")
    size = math.prod(shape)
    budget[0] -= size
    if size != len(data) or budget[0] < 0:
        raise _Bad("a damaged or too large array")
    if kind == "c":
        if not all(isinstance(z, list) and len(z) == 2 for z in data):
            raise _Bad("a damaged array")
        flat = [complex(_float(z[0]), _float(z[1])) for z in data]
        dtype = complex
    elif kind == "f":
        flat, dtype = [_float(x) for x in data], float
    elif kind == "b":
        if not all(isinstance(x, bool) for x in data):
            raise _Bad("a damaged array")
        flat, dtype = data, bool
    else:
        if not all(isinstance(x, int) and not isinstance(x, bool) and abs(x) < 2 ** 63 for x in data):
            raise _Bad("a damaged array")
        flat, dtype = data, np.int64
    return np.array(flat, dtype=dtype).reshape(shape)


def _params(value: dict) -> Any:
    from labkit.params import PARAMETER_INFO, Params, ParamsError

    if set(value) != set(PARAMETER_INFO):
        raise _Bad("a parameter set with other names than Table 1's")
    try:
        return Params(**{k: _float(v) for k, v in value.items()}, source="handed in")
    except (ParamsError, TypeError, ValueError) as exc:
        raise _Bad(f"a parameter set labkit refuses ({str(exc)[:120]})") from None


# -- srepr ---------------------------------------------------------------------------------------

_FUNCTIONS = ("sin", "cos", "tan", "cot", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
              "exp", "log", "Abs", "sign", "re", "im")
_CONSTANTS = ("pi", "E", "I", "oo", "zoo", "nan", "EulerGamma")
_ASSUMPTIONS = frozenset({"real", "positive", "negative", "nonnegative", "nonpositive", "nonzero",
                          "integer", "rational", "finite", "complex", "commutative", "zero",
                          "extended_real", "imaginary", "even", "odd", "prime", "infinite"})


def parse_srepr(text: str) -> Any:
    """A sympy object from its ``srepr`` text, built from a whitelist (never evaluated).

    Returns :class:`Unreadable` for anything outside the whitelist or the size bounds.
    """
    if not isinstance(text, str) or len(text) > MAX_TEXT:
        return Unreadable("an expression that is too long")
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return Unreadable("an expression that could not be read")
    try:
        terms, degree = expansion_size(tree.body)
        if terms > MAX_TERMS or degree > MAX_DEGREE:
            why = " and ".join(w for w, big in ((f"more than {MAX_TERMS} terms", terms > MAX_TERMS),
                                                (f"a degree above {MAX_DEGREE}", degree > MAX_DEGREE))
                               if big)
            return Unreadable(f"{TOO_BIG} ({why}: a power or product of sums such as "
                              f"(a + b)**640, or nested too deeply); the grader does not expand it")
        return _Builder().build(tree.body, 0)
    except _Bad as exc:
        return Unreadable(str(exc))
    except RecursionError:
        return Unreadable("an expression nested too deeply")
    except (TypeError, ValueError, ArithmeticError) as exc:  # sympy refusing the arguments
        return Unreadable(f"an expression sympy refuses ({type(exc).__name__})")


_ATOMS = ("Symbol", "Integer", "Rational", "Float")


def expansion_size(node: ast.AST, depth: int = 0) -> tuple[int, int]:
    """(terms, degree) an ``srepr`` tree (:func:`ast.parse` of it) would have once expanded.

    An upper bound from the tree alone, capped just above :data:`MAX_TERMS`, computed without
    building or expanding anything: symbols are one term of degree 1, numbers one of degree 0;
    a sum adds the terms of its parts (degree: the largest), a product multiplies them (degree:
    the sum); an integer power ``n`` of ``t`` terms has at most C(t + n - 1, n) terms and ``n``
    times the degree (negative powers alike); a function, equation, tuple or matrix counts its
    arguments together.  A tree nested deeper than :data:`MAX_DEPTH` counts as too large.
    """
    cap = MAX_TERMS + 1
    if depth > MAX_DEPTH:
        return cap, MAX_DEGREE + 1
    if isinstance(node, ast.Name):
        return 1, 0
    if isinstance(node, (ast.List, ast.Tuple)):
        return _together([expansion_size(e, depth + 1) for e in node.elts])
    if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
        return 1, 0   # not an expression the builder reads: it refuses it, with its own reason
    name = node.func.id
    if name in _ATOMS:
        return 1, (1 if name == "Symbol" else 0)
    parts = [expansion_size(a, depth + 1) for a in node.args]
    if name == "Add":
        return _together(parts)
    if name == "Mul":
        terms, degree = 1, 0
        for t, d in parts:
            terms, degree = min(terms * t, cap), degree + d
        return terms, degree
    if name == "Pow" and len(parts) == 2:
        (t, d), (te, de) = parts
        n = _exponent(node.args[1])
        if n is None:       # a symbolic exponent: nothing to expand, but bounded all the same
            return min(t + te, cap), d + de
        whole = math.ceil(abs(n))
        return _multinomial(t, whole, cap), min(d * whole, MAX_DEGREE + 1) if d else 0
    terms, degree = _together(parts)   # functions, Eq, Tuple, matrices: their arguments
    return max(terms, 1), degree


def _together(parts: list[tuple[int, int]]) -> tuple[int, int]:
    return min(sum(t for t, _ in parts), MAX_TERMS + 1), max((d for _, d in parts), default=0)


def _exponent(node: ast.AST) -> float | None:
    """The value of a numeric exponent node (``Integer(n)``, ``Rational(p, q)``, ``Float``),
    None for anything else."""
    if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.args):
        return None
    values = []
    for arg in node.args[:2]:
        inner = arg.operand if isinstance(arg, ast.UnaryOp) and isinstance(arg.op, ast.USub) else arg
        if not isinstance(inner, ast.Constant) or type(inner.value) not in (int, str):
            return None
        try:
            value = float(inner.value)
        except (ValueError, OverflowError):
            return None
        if not math.isfinite(value):
            return float(MAX_DEGREE + 1)
        values.append(-value if inner is not arg else value)
    if node.func.id == "Rational" and len(values) == 2 and values[1]:
        return values[0] / values[1]
    return values[0] if node.func.id in ("Integer", "Float", "Rational") else None


def _multinomial(terms: int, n: int, cap: int) -> int:
    """C(terms + n - 1, n), the monomials of a sum of ``terms`` terms to the power ``n``, capped."""
    if terms <= 1 or n <= 1:
        return terms if n else 1
    k = min(n, terms - 1)
    count = 1
    for i in range(1, k + 1):   # C(terms + n - 1, k), exact at every step
        count = count * (terms + n - 1 - k + i) // i
        if count >= cap:
            return cap
    return count


class _Builder:
    def __init__(self) -> None:
        import sympy as sp

        self.sp = sp
        self.nodes = 0

    def build(self, node: ast.AST, depth: int) -> Any:
        sp = self.sp
        self.nodes += 1
        if self.nodes > MAX_NODES or depth > MAX_DEPTH:
            raise _Bad("an expression that is too large")
        if isinstance(node, ast.Name) and node.id in _CONSTANTS:
            return getattr(sp, node.id)
        if isinstance(node, ast.List):
            return [self.build(e, depth + 1) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(self.build(e, depth + 1) for e in node.elts)
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
            raise _Bad("an expression with something other than sympy constructors")
        name = node.func.id
        if name == "Symbol":
            return self._symbol(node)
        if name in ("Integer", "Rational"):
            values = [self._int_literal(a) for a in node.args]
            if node.keywords or not 1 <= len(values) <= 2 or (name == "Integer" and len(values) != 1):
                raise _Bad("a damaged number in an expression")
            return sp.Integer(values[0]) if name == "Integer" else sp.Rational(*values)
        if name == "Float":
            return self._float(node)
        if node.keywords:
            raise _Bad(f"unexpected keywords for {name}")
        if name in ("Add", "Mul"):
            args = [self.build(a, depth + 1) for a in node.args]
            return getattr(sp, name)(*args)
        if name == "Pow":
            if len(node.args) != 2:
                raise _Bad("a damaged power")
            base, exp = (self.build(a, depth + 1) for a in node.args)
            if getattr(exp, "is_number", False) and getattr(base, "is_number", False):
                if not (exp.is_Rational and abs(exp.p) <= MAX_POWER and exp.q <= MAX_POWER):
                    raise _Bad("a power of a number with a large exponent")
            if getattr(exp, "is_Integer", False) and abs(int(exp)) > 10 * MAX_POWER:
                raise _Bad("a power with a large exponent")
            return sp.Pow(base, exp)
        if name in _FUNCTIONS:
            args = [self.build(a, depth + 1) for a in node.args]
            return getattr(sp, name)(*args)
        if name in ("Equality", "Eq"):
            if len(node.args) != 2:
                raise _Bad("a damaged equation")
            return sp.Eq(*(self.build(a, depth + 1) for a in node.args), evaluate=False)
        if name == "Tuple":
            return sp.Tuple(*(self.build(a, depth + 1) for a in node.args))
        if name in ("MutableDenseMatrix", "ImmutableDenseMatrix", "Matrix"):
            if len(node.args) != 1:
                raise _Bad("a damaged matrix")
            rows = self.build(node.args[0], depth + 1)
            if not isinstance(rows, list) or len(rows) > 1000:
                raise _Bad("a damaged matrix")
            cls = sp.ImmutableMatrix if name == "ImmutableDenseMatrix" else sp.Matrix
            return cls(rows)
        raise _Bad(f"an expression that uses {name[:40]!r}, which the grader does not read")

    def _symbol(self, node: ast.Call) -> Any:
        if len(node.args) != 1 or not isinstance(node.args[0], ast.Constant) or \
                not isinstance(node.args[0].value, str) or len(node.args[0].value) > 200:
            raise _Bad("a damaged symbol")
        kwargs = {}
        for kw in node.keywords:
            if kw.arg not in _ASSUMPTIONS or not isinstance(kw.value, ast.Constant) or \
                    not isinstance(kw.value.value, bool):
                raise _Bad("a symbol with unexpected assumptions")
            kwargs[kw.arg] = kw.value.value
        return self.sp.Symbol(node.args[0].value, **kwargs)

    def _int_literal(self, node: ast.AST) -> int:
        negative = isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub)
        inner = node.operand if negative else node
        if not isinstance(inner, ast.Constant) or type(inner.value) is not int or \
                len(str(inner.value)) > MAX_DIGITS:
            raise _Bad("a damaged or too long integer in an expression")
        return -inner.value if negative else inner.value

    def _float(self, node: ast.Call) -> Any:
        if len(node.args) != 1 or not isinstance(node.args[0], ast.Constant) or \
                not isinstance(node.args[0].value, str) or len(node.args[0].value) > 80:
            raise _Bad("a damaged float in an expression")
        precision = 53
        for kw in node.keywords:
            if kw.arg not in ("precision", "dps") or not isinstance(kw.value, ast.Constant) or \
                    type(kw.value.value) is not int or not 1 <= kw.value.value <= 400:
                raise _Bad("a damaged float in an expression")
            precision = kw.value.value if kw.arg == "precision" else None
            if precision is None:
                return self.sp.Float(node.args[0].value, dps=kw.value.value)
        text = node.args[0].value
        try:
            number = float(text)
        except ValueError:
            raise _Bad("a damaged float in an expression") from None
        if not math.isfinite(number) and text.strip().lower() not in ("inf", "-inf", "nan", "+inf"):
            raise _Bad("a float out of range in an expression")
        return self.sp.Float(text, precision=precision)
