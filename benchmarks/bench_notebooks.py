"""Benchmark of the notebooks and of every check.

Run from the project root:  python benchmarks/bench_notebooks.py [--repeats N] [--no-checks]
[--cells [SECONDS]] [--against TREE]

* Notebooks: 01 to 05, each executed from a fresh kernel (kernel start included), in order (each
  reads the files the one before wrote), without writing it back, as ``python -m labkit execute``
  runs them; the figure is the median over the repeats, the load average is printed before each
  notebook.  Targets: 01–05 together ≤ 40 s at a load average ≤ 2 (the load is
  printed, on a busier machine the times scale with it); 01 and 02 together ≤ 20 s; 04 ≤ 30 s.
* ``--against TREE``: the notebooks of another copy of the project (a worktree of main) and of
  this tree alternately, each kernel importing its own tree's labkit; both times and their ratio.
* Checks: wall time of one call on a right answer and on a wrong one (the wrong one is the
  slower path: it also tests every recognised mistake); median of 5 calls, each with sympy's
  cache cleared first, so every call does all its sympy work as a first call would.  Target:
  ≤ 1 s a call.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
# the kernels import this tree's labkit too (an editable install elsewhere would win otherwise: a
# benchmark run in a copy or a worktree would time another tree's code)
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])

import numpy as np  # noqa: E402
from sympy.core.cache import clear_cache  # noqa: E402

from labkit import LinearModel, checks, critical_speed, load_params  # noqa: E402
from labkit import symbols as S  # noqa: E402
from labkit.checks import wrong_model  # noqa: E402
from labkit.instructor import source_notebooks  # noqa: E402
from labkit.instructor.execute import execute_notebook  # noqa: E402
from tests import reference as R  # noqa: E402


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        clear_cache()
        wrong_model.passes_task4.cache_clear()  # the Task 4 verdict the model checks keep per model
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def notebook_times(repeats: int, cells: float | None = None) -> dict[str, list[float]]:
    """Seconds per notebook per run; with ``cells``, also print every step (kernel start, each
    code cell) that took at least ``cells`` seconds."""
    runs: dict[str, list[float]] = {}
    for _ in range(repeats):
        for path in source_notebooks():
            load = os.getloadavg()[0]
            steps: list = []
            t0 = time.perf_counter()
            execute_notebook(path, write=False, cell_times=steps)
            runs.setdefault(path.name, []).append(time.perf_counter() - t0)
            print(f"  {path.name:<28}{runs[path.name][-1]:6.1f} s   (load average {load:.1f} before)",
                  flush=True)
            if cells is not None:
                for label, seconds in steps:
                    if seconds >= cells:
                        print(f"      {label:<24}{seconds:6.2f} s")
    return runs


def compare_trees(other: Path, repeats: int) -> None:
    """Each notebook of ``other`` (another copy of the project, e.g. a worktree of main) and of this
    tree, alternately from fresh kernels each importing its own tree's labkit; print both times,
    their ratio and the load."""
    mine, theirs = ROOT, other.resolve()
    names = [p.name for p in source_notebooks()]
    if not (theirs / "notebooks").is_dir():
        sys.exit(f"--against {other}: no notebooks/ folder there (give the root of a labkit tree)")
    times: dict[tuple[Path, str], list[float]] = {}
    saved = os.environ["PYTHONPATH"]
    try:
        for _ in range(repeats):
            for name in names:
                for tree in (theirs, mine):
                    os.environ["PYTHONPATH"] = os.pathsep.join([str(tree), *saved.split(os.pathsep)[1:]])
                    load = os.getloadavg()[0]
                    t0 = time.perf_counter()
                    execute_notebook(tree / "notebooks" / name, write=False)
                    times.setdefault((tree, name), []).append(time.perf_counter() - t0)
                    print(f"  {name:<24}{'this tree' if tree == mine else 'other':<10}"
                          f"{times[tree, name][-1]:6.1f} s   (load average {load:.1f} before)", flush=True)
    finally:
        os.environ["PYTHONPATH"] = saved
    print(f"medians of {repeats} run(s): other ({theirs}) / this tree ({mine})")
    total = {tree: 0.0 for tree in (theirs, mine)}
    for name in names:
        a, b = (statistics.median(times[tree, name]) for tree in (theirs, mine))
        total[theirs] += a
        total[mine] += b
        print(f"  {name:<24}{a:6.1f} s {b:6.1f} s   this/other {b / a:5.2f}")
    print(f"  {'01-05 together':<24}{total[theirs]:6.1f} s {total[mine]:6.1f} s   this/other "
          f"{total[mine] / total[theirs]:5.2f}   (load average at the end {os.getloadavg()[0]:.1f})")


def check_calls() -> dict[str, tuple]:
    """name -> (check, right answer args, wrong answer args)."""
    f = R.equations()
    wrong_f = [e.xreplace({S.kt: S.kt / 2}) for e in f]
    M, D, C = LinearModel.from_equations(f).matrices(load_params(), 1.0)
    A, B = np.linalg.solve(M, D), np.linalg.solve(M, C)
    tp = checks.test_point()
    dx = A @ tp.x + B @ tp.u
    model, params = R.model(), load_params()
    moved = params.with_trailer_com(0.5)
    crit = critical_speed(model, moved)
    A1, B1 = LinearModel.from_equations(wrong_f).state_space(load_params(), tp.vx)
    dx1 = A1 @ tp.x + B1 @ tp.u  # a wrong model's own dx: the check explains it with the equations
    return {
        "check_car_equations": (checks.check_car_equations, (R.car,),
                                ([R.car[0] - S.mc * S.vx * S.Ozc, R.car[1]],)),
        "check_trailer_equations": (checks.check_trailer_equations, (R.trailer,),
                                    ([R.trailer[0], R.trailer[1] + 2 * S.l2t * S.Fyt],)),
        "check_trailer_yaw_rate": (checks.check_trailer_yaw_rate, (R.Ozt,), (S.Ozc - S.dGamma,)),
        "check_trailer_acceleration": (checks.check_trailer_acceleration, (R.vyt_dot,),
                                       (R.vyt_dot + S.vx * S.dGamma,)),
        "check_slip_angles": (checks.check_slip_angles, ([R.alpha_f, R.alpha_r, R.alpha_t],),
                              ([-R.alpha_f, R.alpha_r, R.alpha_t],)),
        "check_linear_system": (checks.check_linear_system, (f,), (wrong_f,)),
        "check_state_matrices": (checks.check_state_matrices, (A, B, M, D, C), (A.T, B, M, D, C)),
        "check_test_point": (checks.check_test_point, (dx, A, B, f), (dx1, A1, B1, wrong_f)),
        "check_load_moved": (checks.check_load_moved, (moved, crit.vx, crit.kind, model, params),
                             (params.replace(l2t=0.5), crit.kmh, "oscillatory", model, params)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1, help="runs of 01-05 (default 1)")
    parser.add_argument("--no-checks", action="store_true", help="notebooks only")
    parser.add_argument("--cells", type=float, nargs="?", const=0.2, default=None, metavar="SECONDS",
                        help="also print the kernel start and every cell taking at least SECONDS "
                             "(default 0.2)")
    parser.add_argument("--against", type=Path, metavar="TREE",
                        help="time the notebooks of another copy of the project side by side with "
                             "this tree's (e.g. a worktree of main) and print the ratios; nothing else")
    args = parser.parse_args()
    if args.against is not None:
        compare_trees(args.against, args.repeats)
        return

    print(f"Notebooks (fresh kernel each, in order; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})")
    start_load = os.getloadavg()[0]
    runs = notebook_times(args.repeats, args.cells)
    nb = {name: statistics.median(t) for name, t in runs.items()}
    print(f"medians of {args.repeats} run(s):")
    for name, t in nb.items():
        print(f"  {name:<28}{t:6.1f} s")
    load = os.getloadavg()[0]
    total = sum(nb.values())
    verdict = ("ok" if total <= 40 else "MISSED") if max(load, start_load) <= 2 else \
        f"not judged at load {max(load, start_load):.1f}"
    print(f"  {'01-05 together':<28}{total:6.1f} s   (target <= 40 s at load <= 2: {verdict})")
    first = sum(t for name, t in nb.items() if name[:2] in ("01", "02"))
    print(f"  {'01 and 02 together':<28}{first:6.1f} s   (target <= 20 s: "
          f"{'ok' if first <= 20 else 'MISSED'})")
    nb04 = next(t for name, t in nb.items() if name.startswith("04"))
    print(f"  {'04 alone':<28}{nb04:6.1f} s   (target <= 30 s: {'ok' if nb04 <= 30 else 'MISSED'})")
    print(f"  load average at the end {load:.1f}")
    if args.no_checks:
        return

    print("\nChecks (median of 5 calls, sympy cache cleared before each; right / wrong answer)")
    worst = 0.0
    for name, (check, right, wrong) in check_calls().items():
        assert check(*right).passed and not check(*wrong).passed, name
        t_right = median_time(lambda c=check, a=right: c(*a), 5)
        t_wrong = median_time(lambda c=check, a=wrong: c(*a), 5)
        worst = max(worst, t_right, t_wrong)
        print(f"  {name:<28}{1e3 * t_right:7.0f} ms {1e3 * t_wrong:7.0f} ms")
    print(f"  {'slowest call':<28}{1e3 * worst:7.0f} ms   (target <= 1000 ms: "
          f"{'ok' if worst <= 1 else 'MISSED'})")


if __name__ == "__main__":
    main()
