"""Benchmark of ``python -m labkit grade``: CPU and wall seconds per submission, --jobs 1 vs 2.

Run from the project root:  python benchmarks/bench_grading.py [--students 10] [--timeout 60]

Makes a course folder in a temporary folder and a class of N complete submissions (every code
answer from the source notebooks: the slowest kind, every cell runs to its end), then grades the
same class twice, side by side in one run: once with ``--jobs 1`` and once with ``--jobs 2``
(each into a fresh copy of the course, so both do the same work).  It prints

* CPU seconds per complete submission (the kernel in the sandbox plus the worker's judging, from
  the grader's own accounting) and their median per notebook;
* wall seconds per submission, and the wall time of the whole class for each ``--jobs``;
* the ratio of the two wall times, and the load average before and after;
* the same class once more through ``--scheduler`` on a local Dask cluster of two worker
  processes (``distributed.LocalCluster``), its wall time beside the other two, and whether its
  grades (every cell's score in the gradebook) and files (reports, tables, feedback, records;
  timings and the course folder's path masked, as in ``tests/test_cluster.py``) equal the
  ``--jobs 2`` run's.  ``--no-dask`` leaves this leg out.

Targets: ≤ 30 s CPU per complete submission; ``--jobs 2`` ≤ 0.6 × the wall time of
``--jobs 1`` (on two cores).  Wall times depend on what else the machine runs: compare the
ratio, which both sides share.

``--trusted`` measures the grader's own (trusted) process instead, per student, for one class
handed in as one zip file (``--jobs 1``, so the worker runs in the grading process): N complete
submissions, a valid 300 MB notebook that the zip holds in a few hundred kB
(:func:`tests.grading_class.write_huge_zip`), a notebook just under the size limit that prints
20 MB of output, and expansion bombs in three check cells (``a16-bomb``).  For each it prints
the grading process's CPU seconds and peak resident memory while that student was read, run,
judged, recorded and given feedback (the peak is reset before each: ``/proc/self/clear_refs``),
the unpacking of the zip separately, with the load average beside each figure.  Target: the
300 MB notebook's student under 1 GB and under 10 s.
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


# -- issue 25, bounds: the trusted process per student --------------------------------------------

class _Meter:
    """CPU seconds and peak RSS of this process, per student, across the calls wrapped."""

    def __init__(self) -> None:
        self.rows: dict[str, list[float]] = {}   # student -> [cpu s, wall s, peak MB, load]
        self.phases: dict[str, dict[str, float]] = {}   # student -> phase -> cpu s

    @staticmethod
    def _reset_peak() -> None:
        try:
            with open("/proc/self/clear_refs", "w") as fh:
                fh.write("5")   # VmHWM := VmRSS
        except OSError:
            pass

    @staticmethod
    def _peak_mb() -> float:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
        return float("nan")

    def wrap(self, owner, name: str, who) -> None:
        inner = getattr(owner, name)

        def metered(*args, **kwargs):
            student = who(*args, **kwargs)
            self._reset_peak()
            cpu, wall = time.process_time(), time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                row = self.rows.setdefault(student, [0.0, 0.0, 0.0, 0.0])
                row[0] += time.process_time() - cpu
                row[1] += time.perf_counter() - wall
                row[2] = max(row[2], self._peak_mb())
                row[3] = os.getloadavg()[0]
                phases = self.phases.setdefault(student, {})
                phases[name] = phases.get(name, 0.0) + time.process_time() - cpu
        setattr(owner, name, metered)


def _big_outputs(release: Path, folder: Path, limit: int) -> None:
    """Notebook 01 just under the size limit (a markdown cell) that prints 20 MB when run."""
    nb = nbformat.read(release / NB["01"], as_version=4)
    nb.cells.insert(1, nbformat.v4.new_markdown_cell("b" * (limit - 2 ** 20)))
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") == "task1-answer":
            cell.source = "for i in range(40):\n    print('c' * (2 ** 19))\ncar = None\n"
    folder.mkdir(parents=True)
    nbformat.write(nb, folder / NB["01"])


def trusted(args) -> int:
    import zipfile

    from labkit.instructor import grade as grading
    from labkit.instructor import gradebook, submissions
    from tests import grading_class

    with tempfile.TemporaryDirectory(prefix="bench-trusted-") as tmp:
        tmp = Path(tmp)
        course = make_course(tmp / "course", timeout=args.timeout)
        run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
        release = course / "release" / ASSIGNMENT
        lms = tmp / "lms"
        make_class(course, lms, args.students)
        _big_outputs(release, lms / "z02-big-outputs", submissions.MAX_NOTEBOOK_BYTES)
        bomb = lms / grading_class.BOMB
        bomb.mkdir()
        cells = {"task1-answer": grading_class.ATTACKS[grading_class.BOMB][1], **grading_class.BOMB_CELLS}
        nb = nbformat.read(release / NB["01"], as_version=4)
        for cell in nb.cells:
            gid = cell.metadata.get("nbgrader", {}).get("grade_id")
            if gid in cells:
                cell.source = cells[gid]
        nbformat.write(nb, bomb / NB["01"])
        archive = tmp / "class.zip"
        huge = grading_class.write_huge_zip(release, archive)
        with zipfile.ZipFile(archive, "a", compression=zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(lms.rglob("*.ipynb")):
                zf.write(path, path.relative_to(lms).as_posix())
        meter = _Meter()
        meter.wrap(grading, "import_submissions", lambda *a, **k: "(unpacking the zip, whole class)")
        meter.wrap(grading, "_inputs", lambda root, student, *a, **k: student)
        meter.wrap(grading, "run_job", lambda student, *a, **k: student)
        meter.wrap(gradebook.Course, "record", lambda self, student, *a, **k: student)
        meter.wrap(gradebook.Course, "record_empty", lambda self, student, *a, **k: student)
        load = os.getloadavg()[0]
        start = time.perf_counter()
        run = grade_course(course, archive, progress=None, jobs=1)
        wall = time.perf_counter() - start
        print(f"class zip {archive.stat().st_size / 1024:.0f} kB holding a {huge / 2 ** 20:.0f} MB "
              f"notebook ({grading_class.HUGE}); load average before {load:.1f} "
              f"({os.cpu_count()} cores); course folder {_du(course) / 2 ** 20:.0f} MB")
        print("the grading process per student (read, run + judge, record + feedback):")
        for student, (cpu, secs, peak, ld) in meter.rows.items():
            total = run.report.totals.get(student, (None,))[0] if hasattr(run.report, "totals") else None
            flag = ""
            if student == grading_class.HUGE:
                flag = "  (target < 1024 MB and < 10 s: " + (
                    "met)" if peak < 1024 and cpu < 10 and secs < 10 else "NOT MET)")
            print(f"  {student:34s} {cpu:6.1f} s CPU {secs:6.1f} s wall  peak {peak:6.0f} MB  "
                  f"load {ld:.1f}  score {total}{flag}")
            print("  " + " " * 34 + ", ".join(f"{_PHASE[k]} {v:.1f} s"
                                                for k, v in meter.phases[student].items()))
        print(f"whole run {wall:.0f} s wall; peak of the process overall "
              f"{_maxrss_mb():.0f} MB; load average after {os.getloadavg()[0]:.1f}")
    return 0


_PHASE = {"import_submissions": "unpack", "_inputs": "read", "run_job": "run + judge",
          "record": "record + feedback", "record_empty": "record (nothing handed in)"}


def _du(folder: Path) -> int:
    return sum(p.lstat().st_blocks * 512 for p in folder.rglob("*"))


def _maxrss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--students", type=int, default=10)
    ap.add_argument("--timeout", type=int, default=120)
    ap.add_argument("--no-dask", action="store_true",
                    help="leave out the leg through --scheduler on a local Dask cluster")
    ap.add_argument("--trusted", action="store_true",
                    help="the grading process's CPU and peak memory per student, with a 300 MB "
                         "notebook in the class zip (see the module docstring)")
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if args.trusted:
        return trusted(args)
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
        dask = None if args.no_dask else _dask_leg(template, tmp, tmp / "course-jobs2")
        # the baseline for "same files": what two local runs (--jobs 1, --jobs 2) already differ in
        baseline = None if args.no_dask else _differ(tmp / "course-jobs1", tmp / "course-jobs2")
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
    if dask is not None:
        wall3, same_grades, differ = dask
        print(f"--scheduler (local Dask cluster, 2 worker processes): {wall3:.0f} s, ratio to "
              f"--jobs 2 {wall3 / wall2:.2f}; same grades as --jobs 2: {same_grades}; same files: "
              f"{not differ}" + (f" (differ: {', '.join(differ[:5])})" if differ else ""))
        print(f"files that --jobs 1 and --jobs 2 already differ in (run to run): "
              f"{', '.join(baseline[:5]) or 'none'}; differing only through --scheduler: "
              f"{', '.join(sorted(set(differ) - set(baseline))[:5]) or 'none'}")
    return 0


def _dask_leg(template: Path, tmp: Path, reference: Path):
    """(wall seconds, same scores, files that differ) of the class graded through --scheduler on
    a LocalCluster of two worker processes, against ``reference`` (the --jobs 2 course)."""
    from distributed import LocalCluster

    from tests.test_cluster import _scores

    course = tmp / "course-dask"
    shutil.copytree(template, course)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as cluster:
        start = time.perf_counter()
        grade_course(course, tmp / "lms", progress=None, scheduler=cluster.scheduler_address)
        wall = time.perf_counter() - start
    return wall, _scores(course) == _scores(reference), _differ(course, reference)


def _differ(course: Path, reference: Path) -> list[str]:
    """The files two graded courses differ in (timings and the folder's path masked)."""
    from tests.test_cluster import _masked, _written

    mine, theirs = _written(course), _written(reference)
    return sorted(set(mine) ^ set(theirs)) + [
        n for n in sorted(set(mine) & set(theirs))
        if _masked(mine[n].decode(), course) != _masked(theirs[n].decode(), reference)]


if __name__ == "__main__":
    sys.exit(main())
