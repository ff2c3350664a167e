"""Helpers for the hidden tests of the notebooks (run by nbgrader when autograding).

What the hidden tests can and cannot guarantee: they run in the same kernel as the student's
answer cells, so they catch accidents and naive tricks (a check function redefined or edited in
the notebook; in Task 5a, the matrices M1, D1, C1 set by hand; in Task 5b, numbers pasted for
``dx``), but not a determined student, who controls that kernel.  An answer cell can, for example,
plant a fake module in ``sys.modules`` (a ``labkit.instructor.grading`` whose :func:`regrade` does
nothing) or patch the import machinery, and no re-import inside the kernel can tell.  Hidden
tests therefore recompute what they can from the student's saved work instead of trusting kernel
variables (Tasks 5a and 5b rebuild M, D, C and A, B from the equations notebook 01 saved),
autograding should run where labkit is installed non-editable and ``tests/`` is not readable, and
the oral examination remains the safeguard.

The hidden tests judge at parameter points of their own: :data:`HIDDEN_FINGERPRINTS`, written by
``python -m tests.make_fingerprints`` next to this module, which the student release does not
ship.  An answer tuned to the points of the shipped ``labkit/data/fingerprints.json`` (a wrong
term that vanishes exactly there) passes the visible check but not the hidden test.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Any

__all__ = ["regrade", "HIDDEN_FINGERPRINTS"]

#: the instructor's fingerprint set: other parameter points and salt than the shipped file's
HIDDEN_FINGERPRINTS = Path(__file__).resolve().parent / "fingerprints.json"


def regrade(check: str, *args: Any) -> None:
    """Run ``labkit.checks.<check>(*args)`` from a fresh ``labkit.checks``, at the hidden points.

    A hidden test calls this after the visible one, so that an answer does not pass because the
    check functions were redefined or edited inside the notebook, by accident or naively, nor
    because it was tuned to the parameter points the release ships.  Afterwards the modules the
    kernel had are put back, so the notebook's own ``checks`` go on as before.  It is no defence against a
    student who replaces modules in ``sys.modules`` (see the module docstring).  The fresh copy
    forgets which findings the visible checks made, so its messages start at the first level;
    whether a check passes never depends on that.

    Raises
    ------
    FileNotFoundError
        If the instructor's fingerprint set is missing (an installation without package data).
    AssertionError
        With the check's message, if it fails.
    """
    if not HIDDEN_FINGERPRINTS.is_file():
        raise FileNotFoundError(f"{HIDDEN_FINGERPRINTS} is missing: the hidden tests need the "
                                "instructor's fingerprint set (python -m tests.make_fingerprints "
                                "writes it; install labkit with its package data)")
    ours = [m for m in sys.modules if m == "labkit.checks" or m.startswith("labkit.checks.")]
    before = {name: sys.modules.pop(name) for name in ours}
    package = sys.modules.get("labkit")
    attribute = getattr(package, "checks", None)
    try:
        fresh = importlib.import_module("labkit.checks")
        importlib.import_module("labkit.checks._exact").use_fingerprints(HIDDEN_FINGERPRINTS)
        result = getattr(fresh, check)(*args)
    finally:  # the kernel goes on with the modules it had (one CheckFailed class, shipped points)
        for name in [m for m in sys.modules if m == "labkit.checks" or m.startswith("labkit.checks.")]:
            del sys.modules[name]
        sys.modules.update(before)
        if package is not None and attribute is not None:
            package.checks = attribute
    if not result.passed:
        raise AssertionError(str(result))
