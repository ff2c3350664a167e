"""Helpers for the hidden tests of the notebooks (run by nbgrader when autograding)."""

from __future__ import annotations

import importlib
import sys
from typing import Any

__all__ = ["regrade"]


def regrade(check: str, *args: Any) -> None:
    """Run ``labkit.checks.<check>(*args)`` from a freshly imported copy of ``labkit.checks``.

    A hidden test calls this after the visible one, so that an answer cannot pass by redefining
    or editing the check functions inside the notebook.

    Raises
    ------
    AssertionError
        With the check's message, if it fails.
    """
    for name in [m for m in sys.modules if m == "labkit.checks" or m.startswith("labkit.checks.")]:
        del sys.modules[name]
    fresh = importlib.import_module("labkit.checks")
    result = getattr(fresh, check)(*args)
    if not result.passed:
        raise AssertionError(str(result))
