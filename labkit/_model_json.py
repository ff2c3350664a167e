"""Model files: the equations of a linear model as JSON expression trees, read within bounds.

A model file holds the four equations as trees of ``add``, ``mul``, ``pow``, numbers and the
lab's own symbols, with a format tag, a version and a SHA-256 checksum of the trees; nothing in
it is ever executed.  Reading is bounded: the file's size, the number of nodes, the nesting
depth, the length of every number, the exponents and what a product or power would expand to
are all checked before sympy builds anything, so no file can make loading slow.

Private to :mod:`labkit.linear_model` (:meth:`LinearModel.save`, :meth:`LinearModel.load`).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any

import sympy as sp

from . import symbols as S
from ._model_equations import ALLOWED, ModelError

__all__ = ["ModelFileError", "MAX_FILE_BYTES", "write", "parse"]

_FORMAT = "labkit-linear-model"
_MAX_NODES = 200_000
_MAX_DEPTH = 200
_MAX_POWER = 12
MAX_FILE_BYTES = 4 * 1024 * 1024    # a saved model is ~10 kB
_MAX_NUMBER_CHARS = 60              # a stored number: a Rational p/q or a float's repr
_MAX_TERMS = 20_000                 # bound on the terms an equation can expand to
_MAX_DEGREE = 40                    # bound on the total degree of a product (numbers count 1)


class ModelFileError(ValueError):
    """A model file is missing, corrupted or not a labkit model file."""


ModelFileError.__module__ = "labkit.linear_model"   # its public home (where users import it from)


def write(equations: tuple[sp.Expr, ...], path: Any) -> Path:
    """Write ``equations`` to the model file ``path`` (see :meth:`LinearModel.save`)."""
    body = [_to_tree(expr) for expr in equations]
    try:
        budget = _Budget()
        for tree in body:
            _from_tree(tree, budget)
    except _TreeError as exc:
        raise ModelFileError(f"cannot save this model: {exc} (load() would refuse the file)") \
            from None
    doc = {
        "format": _FORMAT,
        "version": 1,
        "equations": body,
        "sha256": _digest(body),
    }
    if isinstance(path, bytes) or not isinstance(path, (str, Path)) and \
            not hasattr(path, "__fspath__"):
        raise TypeError(f"save: path must be a file name (str or Path), got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ModelFileError(f"{path}: is a folder; give a file name such as {path / 'model.json'}")
    if not path.parent.is_dir():
        raise ModelFileError(f"{path}: cannot save, the folder {path.parent} does not exist")
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ModelFileError(f"{path}: cannot save the model ({exc.strerror or exc})") from None
    return path


def parse(text: str, path: str | Path) -> list[sp.Expr]:
    """The equations stored in the text of a model file (``path`` names it in messages)."""
    if not isinstance(text, str) or len(text) > MAX_FILE_BYTES:
        raise ModelFileError(f"{path}: not a labkit model file (not text of at most "
                             f"{MAX_FILE_BYTES} characters)")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{path}: not a labkit model file (not valid JSON: {exc})") from None
    except RecursionError:
        raise ModelFileError(f"{path}: not a labkit model file (nested too deeply)") from None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise ModelFileError(f"{path}: not a labkit model file (no '{_FORMAT}' format tag)")
    if doc.get("version") != 1:
        raise ModelFileError(f"{path}: unsupported model file version {doc.get('version')!r}")
    body = doc.get("equations")
    if not isinstance(body, list) or doc.get("sha256") != _digest(body):
        raise ModelFileError(
            f"{path}: the model file is damaged or was edited by hand (checksum mismatch); "
            "re-create it by running the notebook that saves it"
        )
    try:
        return [_from_tree(tree, _Budget()) for tree in body]
    except _TreeError as exc:
        raise ModelFileError(f"{path}: {exc}") from None


_BY_NAME = {str(s): s for s in ALLOWED | set(S.INTERMEDIATES)}
_NUMBER = re.compile(r"^-?\d+(/\d+)?$|^-?\d+(\.\d*)?([eE][-+]?\d+)?$")


class _TreeError(Exception):
    pass


class _Budget:
    def __init__(self) -> None:
        self.nodes = 0


def _to_tree(expr: sp.Basic) -> Any:
    if isinstance(expr, sp.Symbol):
        if str(expr) not in _BY_NAME:
            raise ModelError(f"cannot save the unknown symbol {expr}")
        return {"sym": str(expr)}
    if isinstance(expr, sp.Rational):
        return {"num": str(expr)}
    if isinstance(expr, sp.Float):
        return {"num": repr(float(expr))}
    op = {sp.Add: "add", sp.Mul: "mul", sp.Pow: "pow"}.get(type(expr))
    if op is None:
        raise ModelError(f"cannot save the expression {expr}: only +, *, ** and numbers are stored")
    return {op: [_to_tree(a) for a in expr.args]}


def _from_tree(tree: Any, budget: _Budget, depth: int = 0) -> sp.Expr:
    """Rebuild one stored expression; refuses anything that would take long to build or use.

    Besides the node count and depth, each subtree's size after expansion is bounded (number of
    terms: sums add, products multiply, a power raises) and so is its degree (products add,
    powers multiply; symbols and numbers count 1), so a tower of powers or a power of a long sum
    is refused before sympy builds it.  Numbers are at most a few dozen characters and finite as
    floats (no ``1e999999``).
    """
    _cost(tree, budget)
    return _build(tree, budget, depth)


def _cost(tree: Any, budget: _Budget, depth: int = 0) -> tuple[int, int]:
    """(terms after expansion, degree) of a stored expression, capped; raises _TreeError."""
    if depth > _MAX_DEPTH:
        raise _TreeError("the stored expressions are too large or too deeply nested")
    if not isinstance(tree, dict) or len(tree) != 1:
        raise _TreeError(f"unexpected entry {str(tree)[:60]!r} in the stored equations")
    (key, value), = tree.items()
    if key in ("sym", "num"):
        return 1, 1
    if not isinstance(value, list) or not value or len(value) > _MAX_NODES:
        raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    if key == "pow":
        if len(value) != 2:
            raise _TreeError("unexpected operation 'pow' in the stored equations")
        terms, degree = _cost(value[0], budget, depth + 1)
        n = _small_integer(value[1])
        terms, degree = terms ** n if terms > 1 else 1, degree * n
    else:
        parts = [_cost(v, budget, depth + 1) for v in value]
        if key == "add":
            terms, degree = sum(t for t, _ in parts), max(d for _, d in parts)
        elif key == "mul":
            terms, degree = 1, 0
            for t, d in parts:
                terms, degree = min(terms * t, _MAX_TERMS + 1), degree + d
        else:
            raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    if terms > _MAX_TERMS or degree > _MAX_DEGREE:
        raise _TreeError("the stored expressions are too large (a power or product that would "
                         f"expand to more than {_MAX_TERMS} terms or a degree above {_MAX_DEGREE})")
    return terms, degree


def _small_integer(tree: Any) -> int:
    """|exponent| of a stored power: a small integer, anything else is refused."""
    text = tree.get("num") if isinstance(tree, dict) and len(tree) == 1 else None
    if not isinstance(text, str) or not re.fullmatch(r"-?\d{1,3}", text) or \
            abs(int(text)) > _MAX_POWER:
        raise _TreeError(f"unexpected power {str(tree)[:30]} in the stored equations")
    return abs(int(text))


def _build(tree: Any, budget: _Budget, depth: int = 0) -> sp.Expr:
    budget.nodes += 1
    if budget.nodes > _MAX_NODES or depth > _MAX_DEPTH:
        raise _TreeError("the stored expressions are too large or too deeply nested")
    if not isinstance(tree, dict) or len(tree) != 1:
        raise _TreeError(f"unexpected entry {str(tree)[:60]!r} in the stored equations")
    (key, value), = tree.items()
    if key == "sym":
        if not isinstance(value, str) or value not in _BY_NAME:
            raise _TreeError(f"unknown symbol {str(value)[:60]!r} in the stored equations")
        return _BY_NAME[value]
    if key == "num":
        if isinstance(value, str) and len(value) > _MAX_NUMBER_CHARS:
            raise _TreeError(f"a number of {len(value)} characters in the stored equations is too "
                             f"long (at most {_MAX_NUMBER_CHARS})")
        if not isinstance(value, str) or not _NUMBER.match(value):
            raise _TreeError(f"bad number {str(value)[:60]!r} in the stored equations")
        if "." in value or "e" in value.lower():  # a float: finite, and not flushed to zero
            mantissa, number = value.lower().split("e")[0], float(value)
            if not math.isfinite(number) or (number == 0 and mantissa.strip("-+0.")):
                raise _TreeError(f"number {value[:60]!r} out of range in the stored equations")
        try:
            if "." not in value and "e" not in value.lower():
                return sp.Rational(value)
            return sp.Float(value)
        except (ZeroDivisionError, ValueError, TypeError):
            raise _TreeError(f"bad number {value[:60]!r} in the stored equations") from None
    ops = {"add": sp.Add, "mul": sp.Mul, "pow": sp.Pow}
    if key not in ops or not isinstance(value, list) or (key == "pow" and len(value) != 2):
        raise _TreeError(f"unexpected operation {str(key)[:30]!r} in the stored equations")
    args = [_build(v, budget, depth + 1) for v in value]
    if key == "pow" and not (args[1].is_Integer and abs(int(args[1])) <= _MAX_POWER):
        # equations linear in the states only ever raise parameters to small integer powers
        raise _TreeError(f"unexpected power {str(args[1])[:30]} in the stored equations")
    return ops[key](*args)


def _digest(body: Any) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
