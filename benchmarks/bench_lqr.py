"""Benchmark of the LQR core: the scheduled sweep against a control.lqr loop.

Run from the project root:  python benchmarks/bench_lqr.py [--repeats N]

* **Scheduled sweep, 100 speeds (1–50 m/s).**  ``lqr.closed_loop_sweep(..., scheduled=True)``
  (all speeds in one batched Riccati solve, :mod:`labkit.riccati`) against, in the same run and
  interleaved with it, a loop of one ``control.lqr`` per speed over the same 100 speeds (the gains
  only), and against the sweep as labkit computed it before (one checked ``lqr.design`` per
  speed, then the closed-loop eigenvalues).  Medians of N interleaved repeats, wall clock and
  CPU time; the ratio is that of the medians.  Beside it the largest relative difference of the
  gains from control.lqr's over the 100 speeds (Frobenius norm per speed), and how many speeds
  went to control.lqr.  Targets: ≥ 100 × faster than the control.lqr loop, gains equal to 1e-8.
* **Building blocks** of an LQRTuner update (one design, the exact fixed-gain critical speed,
  the fixed-gain sweep).  The panel's own update times are in ``bench_widgets.py``.

The load average (1 and 5 minutes) is printed at the start and the end: on a shared machine
the absolute times scale with it, the ratios much less.  The control.lqr loop is the part that
depends on OpenBLAS's threads (its threads spin on the tiny LAPACK calls when the cores are
busy), so the sweep table is printed twice: as the script was started, and from a child process
with ``OPENBLAS_NUM_THREADS`` the other way (1 if it was unset, unset if it was set).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import control  # noqa: E402
import numpy as np  # noqa: E402

import labkit  # noqa: E402
from labkit import lqr, riccati  # noqa: E402
from labkit.stability import track_modes  # noqa: E402
from labkit.widgets import LQRTuner  # noqa: E402
from tests import reference as R  # noqa: E402

RATIO_TARGET = 100.0
AGREEMENT = 1e-8
SPEEDS = np.linspace(1.0, 50.0, 100)


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def timed(f):
    w, c = time.perf_counter(), time.process_time()
    out = f()
    return time.perf_counter() - w, time.process_time() - c, out


def control_loop(A, B, design):
    """The reference: one control.lqr per speed, the gains only."""
    return np.array([control.lqr(A[k], B[k], design.Q, design.R, method="scipy")[0]
                     for k in range(A.shape[0])])


def former_sweep(model, params, speeds, design):
    """The scheduled sweep as labkit made it before the batched solve: a checked design per speed."""
    A, B_all = model.state_space(params, speeds)
    B = B_all[..., [lqr._B_COLUMN[n] for n in design.inputs]]
    gains = np.array([lqr._solve(A[k], B[k], design.Q, design.R, float(v), design.actuator).L
                      for k, v in enumerate(speeds)])
    return gains, track_modes(np.linalg.eigvals(A - B @ gains))


def scheduled(model, params, repeats: int) -> bool:
    designs = {
        "delta_t, Q = diag(1, 10, 10, 100)": ("delta_t", [1, 10, 10, 100]),
        "DeltaM, Q = diag(1e6, 1e7, 1e7, 1e8)": ("DeltaM", [1e6, 1e7, 1e7, 1e8]),
        "delta_t, LQRTuner start": ("delta_t", LQRTuner.DEFAULT_Q["delta_t"]),
        "DeltaM, LQRTuner start": ("DeltaM", LQRTuner.DEFAULT_Q["DeltaM"]),
    }
    print(f"Scheduled sweep over the same {SPEEDS.size} speeds, median of {repeats} interleaved repeats "
          "(wall / CPU):")
    print(f"  {'design':<38}{'batched':>16}{'control.lqr loop':>20}{'ratio':>8}{'former sweep':>18}"
          f"{'ratio':>8}{'max rel diff':>14}{'to lqr':>8}")
    ok = True
    for name, (actuator, Q) in designs.items():
        d = lqr.design(model, params, 30.0, actuator, Q)
        A, B_all = model.state_space(params, SPEEDS)
        B = B_all[..., [lqr._B_COLUMN[n] for n in d.inputs]]
        new, loop, old = [], [], []
        for _ in range(repeats):
            new.append(timed(lambda d=d: lqr.closed_loop_sweep(model, params, SPEEDS, d, scheduled=True)))
            loop.append(timed(lambda d=d, A=A, B=B: control_loop(A, B, d)))
            old.append(timed(lambda d=d: former_sweep(model, params, SPEEDS, d)))
        sweep, reference = new[-1][2], loop[-1][2]
        diff = float((np.linalg.norm(sweep.gains - reference, axis=(1, 2))
                      / np.linalg.norm(reference, axis=(1, 2))).max())
        handed = int((~riccati.lqr_batch(A, B, d.Q, d.R).accepted).sum())
        nw, nc = (statistics.median(t[i] for t in new) for i in (0, 1))
        lw, lc = (statistics.median(t[i] for t in loop) for i in (0, 1))
        ow, oc = (statistics.median(t[i] for t in old) for i in (0, 1))
        ratio, former = lc / nc, oc / nc   # CPU time: what a core spends, whatever else runs
        ok &= ratio >= RATIO_TARGET and diff <= AGREEMENT
        print(f"  {name:<38}{1e3 * nw:6.2f} /{1e3 * nc:5.2f} ms{1e3 * lw:9.1f} /{1e3 * lc:6.1f} ms"
              f"{ratio:7.0f}×{1e3 * ow:8.1f} /{1e3 * oc:6.1f} ms{former:7.0f}×{diff:14.1e}{handed:8d}")
    print(f"  ratios of CPU-time medians; target >= {RATIO_TARGET:.0f}× faster than the control.lqr loop, "
          f"gains equal to {AGREEMENT:g}: {'ok' if ok else 'MISSED'}")
    return ok


def building_blocks(model, params) -> None:
    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    speeds = np.linspace(1, 50, 50)
    blocks = {
        "one design (control.lqr + checks)": lambda: lqr.design(model, params, 30.0, "DeltaM",
                                                               [1e6, 1e7, 1e7, 1e8]),
        "fixed-gain critical speed (exact)": lambda: lqr.fixed_gain_critical_speed(model, params, d, 50.0),
        "fixed-gain sweep, 50 speeds": lambda: lqr.closed_loop_sweep(model, params, speeds, d),
        "scheduled sweep, 25 speeds (panel)": lambda: lqr.closed_loop_sweep(
            model, params, np.arange(2.0, 50.1, 2.0), d, scheduled=True),
    }
    print("Building blocks of an LQRTuner update (median of 10; wall / CPU):")
    for name, f in blocks.items():
        runs = [timed(f) for _ in range(10)]
        wall, cpu = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        print(f"  {name:<38}{1e3 * wall:8.2f} ms {1e3 * cpu:8.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="interleaved repeats (default 7)")
    parser.add_argument("--sweep-only", action="store_true", help="the sweep table only, once")
    args = parser.parse_args()
    model, params = R.model(), labkit.load_params()
    labkit.critical_speed(model, params)  # compile the characteristic polynomial once
    print(f"{load()}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    scheduled(model, params, args.repeats)
    if args.sweep_only:
        return
    env = dict(os.environ)
    if env.pop("OPENBLAS_NUM_THREADS", None) is None:
        env["OPENBLAS_NUM_THREADS"] = "1"
    print("The same from a child process with the other OpenBLAS setting:", flush=True)
    subprocess.run([sys.executable, __file__, "--sweep-only", "--repeats", str(args.repeats)],
                   env=env, check=True)
    building_blocks(model, params)
    print(f"at the end: {load()}")


if __name__ == "__main__":
    main()
