"""Benchmark of ``python -m labkit grade``: CPU and wall seconds per submission, --jobs 1 vs 2.

Run from the project root:  python benchmarks/bench_grading.py [--students 10] [--timeout 60]

Makes a course folder in a temporary folder and a class of N complete submissions (every code
answer from the source notebooks: the slowest kind, every cell runs to its end), then grades the
same class twice, side by side in one run: once with ``--jobs 1`` and once with ``--jobs 2``
(each into a fresh copy of the course, so both do the same work).  It prints

* CPU seconds per complete submission (the kernel in the sandbox plus the worker's judging, from
  the grader's own accounting) and their median per notebook;
* wall seconds per submission, and the wall time of the whole class for each ``--jobs``;
* the ratio of the two wall times, and the load average before and after.

Targets: ≤ 30 s CPU per complete submission; ``--jobs 2`` ≤ 0.6 × the wall time of
``--jobs 1`` (on two cores).  Wall times depend on what else the machine runs: compare the
ratio, which both sides share.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import nbformat  # noqa: E402

from labkit.instructor.grade import RECORDS, grade_course  # noqa: E402
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader  # noqa: E402
from tests.grading_class import NB, _solved  # noqa: E402


def make_class(course: Path, lms: Path, n: int) -> None:
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    solved = {k: _solved(source / name) for k, name in NB.items()}
    for i in range(n):
        folder = lms / f"student{i:02d}"
        folder.mkdir(parents=True)
        for key, name in NB.items():
            nb = nbformat.read(release / name, as_version=4)
            for cell in nb.cells:
                meta = cell.metadata.get("nbgrader", {})
                if cell.cell_type == "code" and meta.get("solution"):
                    cell.source = solved[key][meta["grade_id"]]
            nbformat.write(nb, folder / name)


def per_notebook(course: Path, key: str) -> dict[str, float]:
    """Median of ``key`` ("seconds" wall, "cpu" of the kernel) per notebook over the class."""
    times: dict[str, list[float]] = {}
    for path in (course / RECORDS).glob("*.json"):
        for name, nb in json.loads(path.read_text())["notebooks"].items():
            times.setdefault(name, []).append(nb.get(key, 0.0))
    return {n: statistics.median(v) for n, v in sorted(times.items())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--students", type=int, default=10)
    ap.add_argument("--timeout", type=int, default=120)
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory(prefix="bench-grading-") as tmp:
        tmp = Path(tmp)
        template = make_course(tmp / "template", timeout=args.timeout)
        run_nbgrader(template, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
        make_class(template, tmp / "lms", args.students)
        load_before = os.getloadavg()
        results = {}
        for jobs in (1, 2):
            course = tmp / f"course-jobs{jobs}"
            shutil.copytree(template, course)
            start = time.perf_counter()
            run = grade_course(course, tmp / "lms", progress=None, jobs=jobs)
            results[jobs] = (time.perf_counter() - start, run, per_notebook(course, "seconds"),
                            per_notebook(course, "cpu"))
        load_after = os.getloadavg()
    wall1, run1, nb1, cpu1 = results[1]
    wall2, run2, _, _ = results[2]
    cpu = sorted(run1.cpu.values())
    per = sorted(run1.seconds.values())
    print(f"load average before {load_before[0]:.1f}, after {load_after[0]:.1f} "
          f"({os.cpu_count()} cores)")
    print(f"{args.students} complete submissions")
    print(f"CPU per submission (--jobs 1): median {statistics.median(cpu):.1f} s, max {cpu[-1]:.1f} s "
          "(target <= 30 s)")
    print(f"wall per submission (--jobs 1): median {statistics.median(per):.1f} s")
    print("per notebook (--jobs 1, median): " + ", ".join(
        f"{n[:2]} {cpu1[n]:.1f} s CPU / {s:.1f} s wall" for n, s in nb1.items()))
    print(f"class wall time: --jobs 1 {wall1:.0f} s, --jobs 2 {wall2:.0f} s, "
          f"ratio {wall2 / wall1:.2f} (target <= 0.60)")
    print(f"scores: --jobs 1 {sorted({t for t, _ in run1.report.totals.values()})}, "
          f"--jobs 2 {sorted({t for t, _ in run2.report.totals.values()})}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
