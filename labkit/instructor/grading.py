"""Helpers for the hidden tests of the notebooks (run by nbgrader when autograding).

What the hidden tests can and cannot guarantee: they run in the same kernel as the student's
answer cells, so they catch accidents and naive tricks (a check function redefined or edited in
the notebook; in Task 5a, the matrices M1, D1, C1 set by hand), but not a determined student, who
controls that kernel.  An answer cell can, for example, plant a fake module in ``sys.modules``
(a ``labkit.instructor.grading`` whose :func:`regrade` does nothing) or patch the import
machinery, and no re-import inside the kernel can tell.  Hidden tests therefore recompute what
they can from the student's saved work instead of trusting kernel variables (Task 5a rebuilds M,
D and C from the equations notebook 01 saved), autograding should run where labkit is installed
non-editable and ``tests/`` is not readable, and the oral examination remains the safeguard.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

__all__ = ["regrade"]


def regrade(check: str, *args: Any) -> None:
    """Run ``labkit.checks.<check>(*args)`` from a freshly imported copy of ``labkit.checks``.

    A hidden test calls this after the visible one, so that an answer does not pass because the
    check functions were redefined or edited inside the notebook, by accident or naively.  It is
    no defence against a student who replaces modules in ``sys.modules`` (see the module
    docstring).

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
