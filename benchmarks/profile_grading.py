"""Where a graded submission's CPU goes inside the sandbox: per notebook, per phase, per cell.

Run from the project root:  python benchmarks/profile_grading.py [--repeat 1] [--untouched]
                                                                  [--phases-only] [--keep DIR]

Makes a scratch course (``make_course`` + ``nbgrader generate_assignment``), fills every answer
cell of the release with the instructor's solution (as benchmarks/bench_grading.py does),
sanitises the notebooks as the grader does, and runs them with
:func:`labkit.instructor.driver.run_submission` directly (no gradebook, no worker pool).  It
prints, each figure with the load average beside it:

* phases measured with one-shot sandboxes (no kernel): bwrap + a bare Python start; the same with
  the guard (its audit hook installed); importing ipykernel's kernelapp under the guard; and the
  heavy libraries a first cell imports (numpy, scipy, sympy, control, matplotlib.pyplot, labkit),
  with and without the guard, so the guard's own share shows;
* per notebook of a complete (or ``--untouched``) submission: the kernel's CPU before its first
  cell (kernel start), in its first cell (its imports), in every later cell together, and the
  whole; the slowest cells by name.

The kernel's CPU is read from ``/proc`` (``sandbox.kernel_cpu``), as the grader accounts it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import nbformat  # noqa: E402

from labkit.instructor import driver, sandbox  # noqa: E402
from labkit.instructor.gradebook import sanitise  # noqa: E402
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader  # noqa: E402
from tests.grading_class import NB, _solved  # noqa: E402

STUDENT = "profile01"


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def submission(course: Path, complete: bool) -> list[tuple[str, object]]:
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    out = []
    for name in NB.values():
        nb = nbformat.read(release / name, as_version=4)
        if complete:
            solved = _solved(source / name)
            for cell in nb.cells:
                meta = cell.metadata.get("nbgrader", {})
                if cell.cell_type == "code" and meta.get("solution"):
                    cell.source = solved[meta["grade_id"]]
        out.append((name, sanitise(course, STUDENT, name, nb)))
    return out


# -- phases without a kernel ------------------------------------------------------------------

HEAVY = ("import numpy, scipy, scipy.linalg, scipy.integrate, sympy, control, matplotlib.pyplot, "
         "labkit, labkit.checks, labkit.handin")


def _inside(box: sandbox.Sandbox, code: str, guard: bool) -> float:
    """CPU seconds (user + system, the process and its children) of ``code`` run by the sandbox's
    Python, started through bwrap as a kernel is; with or without the guard's audit hook."""
    argv = box.kernel_argv(box.run / "none.sock")
    cut = argv.index("--") + 1
    body = code
    if guard:
        guard_src = sandbox._GUARD.split("from ipykernel import kernelapp")[0]
        body = guard_src + "\n" + code
    wrapper = ("import os, sys\n" + body + "\nt = os.times()\n"
               "print('CPU', t.user + t.system + t.children_user + t.children_system)\n")
    proc = subprocess.run([*argv[:cut], sys.executable, "-c", wrapper], capture_output=True, text=True,
                          timeout=300)
    for line in proc.stdout.splitlines():
        if line.startswith("CPU "):
            return float(line.split()[1])
    raise RuntimeError(f"the sandbox said: {proc.stderr[-800:]}")


def phases(box: sandbox.Sandbox, repeat: int) -> None:
    rows = [("bare Python start (no guard)", "pass", False),
            ("Python start + guard", "pass", True),
            ("import ipykernel.kernelapp, no guard", "from ipykernel import kernelapp", False),
            ("import ipykernel.kernelapp + guard", "from ipykernel import kernelapp", True),
            ("heavy imports, no guard", HEAVY, False),
            ("heavy imports + guard", HEAVY, True)]
    print("phases in a one-shot sandbox (CPU s of the sandboxed Python; median of "
          f"{repeat}; the bwrap process itself is not in it):")
    for label, code, guard in rows:
        vals = [_inside(box, code, guard) for _ in range(repeat)]
        print(f"  {label:40s} {statistics.median(vals):6.2f} s   ({load()})")


# -- a whole submission, cell by cell ---------------------------------------------------------

def profile_run(nbs, package: Path, scratch: Path) -> dict:
    cls = driver._client_class()
    per_cell: dict[str, list[tuple[str, float]]] = {}
    starts: dict[str, float] = {}
    original = cls.async_execute_cell

    async def timed(self, cell, index, execution_count=None, **kw):
        name = self.run.name
        before = sandbox.kernel_cpu(self.km, True)
        if name not in starts:
            starts[name] = before
        try:
            return await original(self, cell, index, execution_count=execution_count, **kw)
        finally:
            per_cell.setdefault(name, []).append((driver._cell_name(cell, index),
                                                  sandbox.kernel_cpu(self.km, True) - before))

    cls.async_execute_cell = timed
    try:
        wall = time.perf_counter()
        result = driver.run_submission(nbs, package, sandbox.Limits(), sandboxed=True, scratch=scratch)
        wall = time.perf_counter() - wall
    finally:
        cls.async_execute_cell = original
    return {"result": result, "cells": per_cell, "starts": starts, "wall": wall}


def report(label: str, prof: dict) -> float:
    result = prof["result"]
    total = sum(r.cpu for r in result.notebooks.values())
    print(f"{label}: {total:.1f} s CPU in the sandbox, {prof['wall']:.0f} s wall ({load()})")
    print(f"  {'notebook':28s} {'status':10s} {'start':>6s} {'cell 1':>7s} {'others':>7s} {'total':>7s}")
    for name, run in result.notebooks.items():
        cells = prof["cells"].get(name, [])
        first = cells[0][1] if cells else 0.0
        rest = sum(c for _, c in cells[1:])
        print(f"  {name:28s} {run.status:10s} {prof['starts'].get(name, 0):6.2f} {first:7.2f} "
              f"{rest:7.2f} {run.cpu:7.2f}")
    slow = sorted(((c, n, cell) for n, cells in prof["cells"].items() for cell, c in cells), reverse=True)
    print("  slowest cells: " + "; ".join(f"{n[:2]} {cell} {c:.1f} s" for c, n, cell in slow[:8]))
    return total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="complete submissions to run (median)")
    ap.add_argument("--untouched", action="store_true", help="also run an untouched submission")
    ap.add_argument("--phases-only", action="store_true")
    ap.add_argument("--no-phases", action="store_true")
    ap.add_argument("--keep", type=Path, help="keep the scratch course here (reused when present)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="profile-grading-"))
    course = args.keep or tmp / "course"
    if not (course / "release" / ASSIGNMENT).is_dir():
        make_course(course, force=True)
        run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    print(f"{os.cpu_count()} cores, {load()} at the start")
    t = time.process_time()
    package = sandbox.prepare_package(tmp / "package")
    print(f"prepare_package: {time.process_time() - t:.2f} s CPU in the grader ({load()})")
    box = sandbox.Sandbox(tmp / "phases", package, sandbox.Limits(), True, sandbox.hidden_paths([course]))
    if not args.no_phases:
        phases(box, max(1, args.repeat))
    if args.phases_only:
        return 0
    totals = []
    for i in range(args.repeat):
        prof = profile_run(submission(course, True), package, tmp / f"run{i}")
        totals.append(report(f"complete submission #{i + 1}", prof))
    if totals:
        print(f"median CPU of {len(totals)} complete submission(s): {statistics.median(totals):.1f} s "
              f"({load()})")
    if args.untouched:
        report("untouched submission", profile_run(submission(course, False), package, tmp / "untouched"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
