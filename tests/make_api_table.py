"""Print the API table of docs/api.md: each public module of labkit and the names of its ``__all__``.

Run from the project root:  python -m tests.make_api_table

The modules are ``labkit`` itself, every public submodule and subpackage that ``import labkit``
offers (``labkit._SUBMODULES``) and ``labkit.instructor``; each row gives the first line of the
module's docstring and its ``__all__`` in order.  ``tests/test_readme.py`` holds docs/api.md's
table to what this prints, so a name added to or dropped from an ``__all__`` shows up there.
"""

from __future__ import annotations

import importlib

import labkit


def public_modules() -> list[str]:
    """``labkit``, its public submodules and subpackages, and ``labkit.instructor``, sorted."""
    return ["labkit", *sorted(f"labkit.{m}" for m in labkit._SUBMODULES), "labkit.instructor"]


def rows() -> list[tuple[str, str, list[str]]]:
    out = []
    for name in public_modules():
        module = importlib.import_module(name)
        summary = (module.__doc__ or "").strip().splitlines()[0].rstrip(".")
        out.append((name, summary, list(module.__all__)))
    return out


def table() -> str:
    lines = ["| module | what it holds | `__all__` |", "|---|---|---|"]
    for name, summary, names in rows():
        listed = ", ".join(f"`{n}`" for n in names)
        lines.append(f"| `{name}` | {summary.replace('|', '/')} | {listed} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(table(), end="")
