"""Benchmark of ``python -m labkit grade`` (issue 12): time per submission, extrapolated to a class.

Run from the project root:  python benchmarks/bench_grading.py [--students N] [--timeout S]

Makes a course folder with ``python -m labkit course`` in a temporary folder, a class of N
synthetic submissions (default 4: two with every code answer taken from the source notebooks,
the slowest kind since every cell then runs to the end, one with the last task unanswered and
one untouched release) and runs the command twice, side by side:

* the first run: generate_assignment, then autograde + generate_feedback per student (timed per
  student), export and the class report;
* the second run on the unchanged class (nothing is graded again; export and report only).

It prints the seconds per submission and extrapolates to 100 submissions of the course's
notebooks.  Target: 100 submissions fit a lab's afternoon (4 h) on one machine.  Wall times
depend on what else the machine runs, so it also prints the load average and the CPU seconds
the nbgrader processes and kernels used per submission (grading runs one kernel at a time, so
on an idle machine the wall time per submission is close to that CPU time).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import nbformat  # noqa: E402

from labkit.instructor import source_notebooks  # noqa: E402
from labkit.instructor.grade import grade_course  # noqa: E402
from labkit.instructor.grade_report import tasks_of  # noqa: E402
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader  # noqa: E402
from tests.test_grade import _answer_cell, _answered  # noqa: E402

AFTERNOON = 4 * 3600  # s


def make_submissions(course: Path, lms: Path, n: int) -> None:
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    names = [p.name for p in sorted(release.glob("*.ipynb"))]
    last = tasks_of(release)[-1]
    for i in range(n):
        kind = ("full", "full", "partial", "untouched")[i % 4]
        folder = lms / f"student{i:02d}_{kind}"
        folder.mkdir(parents=True)
        for name in names:
            nb = (nbformat.read(release / name, as_version=4) if kind == "untouched"
                  else _answered(source / name, release / name))
            if kind == "partial" and name == last.notebook:
                stub = _answer_cell(nbformat.read(release / name, as_version=4), last.grade_id)
                _answer_cell(nb, last.grade_id).source = stub.source
            nbformat.write(nb, folder / name)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--students", type=int, default=4)
    ap.add_argument("--timeout", type=int, default=60, help="cell time limit [s] (the course default)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        course = make_course(Path(tmp) / "course", timeout=args.timeout)
        t0 = time.perf_counter()
        run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force")
        t_release = time.perf_counter() - t0
        make_submissions(course, Path(tmp) / "lms", args.students)
        load0 = os.getloadavg()[0]
        cpu0 = _children_cpu()
        t0 = time.perf_counter()
        first = grade_course(course, Path(tmp) / "lms", progress=sys.stderr)
        t_first = time.perf_counter() - t0
        cpu_first = _children_cpu() - cpu0
        load1 = os.getloadavg()[0]
        t0 = time.perf_counter()
        second = grade_course(course, Path(tmp) / "lms", progress=None)
        t_second = time.perf_counter() - t0
    per = first.seconds
    t_grading = sum(per.values())
    fixed = t_first - t_grading  # import, export, report (nbgrader startup per student is in `per`)
    full = [t for s, t in per.items() if s.endswith("_full")]
    notebooks = ", ".join(p.stem[:2] for p in source_notebooks())
    print(f"\nnotebooks {notebooks}; {len(per)} submissions; cell time limit {args.timeout} s")
    print(f"generate_assignment:                     {t_release:6.1f} s (once)")
    for student, t in sorted(per.items()):
        print(f"  {student:28s} autograde + feedback {t:6.1f} s")
    print(f"per submission: mean {statistics.fmean(per.values()):.1f} s, "
          f"complete answers (slowest) mean {statistics.fmean(full):.1f} s")
    print(f"first run total {t_first:.1f} s (of which export + report + import {fixed:.1f} s); "
          f"CPU time of nbgrader and kernels {cpu_first:.1f} s = {cpu_first / len(per):.1f} s per submission")
    print(f"load average (1 min) at the start / end of the first run: {load0:.1f} / {load1:.1f} "
          f"on {os.cpu_count()} cores")
    print(f"second run, nothing changed: {t_second:.1f} s, graded again: {len(second.graded)}")
    worst = statistics.fmean(full)
    est = t_release + 100 * worst + fixed * 100 / len(per)
    print(f"extrapolated to 100 submissions (all complete, the slowest kind): {est / 60:.0f} min "
          f"= {est / AFTERNOON:.2f} of a 4 h afternoon (wall time at this load)")
    cpu_est = t_release + 100 * cpu_first / len(per)
    print(f"from the CPU time (an otherwise idle core): {cpu_est / 60:.0f} min = "
          f"{cpu_est / AFTERNOON:.2f} of the afternoon")


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes: nbgrader and its kernels."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


if __name__ == "__main__":
    main()
