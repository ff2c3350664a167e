"""The notation table of the lab: math symbol, code name, unit and meaning of every quantity."""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp

from .symbols import NOTATION, SPELLINGS

__all__ = ["NotationTable", "notation_table"]


class NotationTable:
    """Rows ``(code name, symbol, unit, meaning)``; shows as a Markdown table in a notebook."""

    def __init__(self, names: Iterable[str]):
        unknown = [n for n in names if n not in NOTATION]
        if unknown:
            raise KeyError(f"not in labkit.symbols.NOTATION: {', '.join(unknown)}")
        self.rows = [(n, *NOTATION[n]) for n in names]

    def _repr_markdown_(self) -> str:
        lines = ["| symbol | code name | unit | meaning |", "|:---:|:---|:---|:---|"]
        for name, sym, unit, meaning in self.rows:
            lines.append(f"| ${sp.latex(sym)}$ | `{name}` | {unit} | {meaning}{_also(name)} |")
        return "\n".join(lines)

    def __repr__(self) -> str:
        width = max(len(n) for n, *_ in self.rows)
        uwidth = max(len(u) for _, _, u, _ in self.rows)
        return "\n".join(f"{n:<{width}}  {u:<{uwidth}}  {m}{_also(n)}" for n, _, u, m in self.rows)


def notation_table(names: Iterable[str] | None = None) -> NotationTable:
    """The notation table, for all of ``labkit.symbols.NOTATION`` or the given code names."""
    return NotationTable(list(NOTATION) if names is None else list(names))


def _also(name: str) -> str:
    """The other accepted spellings of a quantity, as the table shows them."""
    others = SPELLINGS.get(name, ())
    return f" (also accepted: {', '.join(others)})" if others else ""
