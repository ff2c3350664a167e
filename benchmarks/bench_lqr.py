"""Benchmark of the LQR panel (issue 10): time of one update of LQRTuner, beside the core's share.

Run from the project root:  python benchmarks/bench_lqr.py [--repeats N]

For each slider of :class:`labkit.widgets.LQRTuner` (both actuators) the slider is moved N times
between two values (alternating, so every move changes the design) and the time of one update
is taken: the LQR design, the fixed-gain sweep with its exact critical speed, the scheduled
sweep (one LQR per speed), the nonlinear run of the course manoeuvre, the artists moved and the
figure rendered and encoded as PNG — everything the kernel does before the picture goes to the
browser.  Beside it, interleaved in the same run, the core's own compute for the same change, so
the share spent drawing is visible.  Wall-clock medians, and CPU time (``process_time``) medians:
on a shared machine the wall clock also counts time spent waiting for a core.
Also timed: the building blocks (one design, a 100-speed scheduled sweep, a fixed-gain critical
speed).  Target: ≤ 100 ms an update (median).
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import labkit  # noqa: E402
from labkit import lqr  # noqa: E402
from labkit.widgets import LQRTuner  # noqa: E402
from tests import reference as R  # noqa: E402

TARGET = 0.100  # s per update


def _timed(f):
    w, c = time.perf_counter(), time.process_time()
    f()
    return time.perf_counter() - w, time.process_time() - c


def _median(pairs):
    return statistics.median(p[0] for p in pairs), statistics.median(p[1] for p in pairs)


def _core(model, params, panel, current) -> None:
    """What an update computes, called on the core directly (no panel, no drawing)."""
    q = [current[f"q{k}"] for k in range(1, 5)]
    design = lqr.design(model, params, current["vx"], panel.actuator, q, current["R"])
    lqr.closed_loop_sweep(model, params, panel._speeds, design)
    lqr.closed_loop_sweep(model, params, panel._sched_speeds, design, scheduled=True)
    labkit.simulate(params, panel._run_speed, panel._t_end, delta_f=labkit.course_sine_steer,
                    feedback=design, limits=panel._limits)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="moves per slider (default 20)")
    args = parser.parse_args()
    model, params = R.model(), labkit.load_params()
    labkit.critical_speed(model, params)  # compile the characteristic polynomial once
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")

    d = lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8])
    speeds = np.linspace(1, 50, 100)
    blocks = {
        "one design (control.lqr + checks)": lambda: lqr.design(model, params, 30.0, "DeltaM",
                                                               [1e6, 1e7, 1e7, 1e8]),
        "fixed-gain critical speed (exact)": lambda: lqr.fixed_gain_critical_speed(model, params, d, 50.0),
        "fixed-gain sweep, 100 speeds": lambda: lqr.closed_loop_sweep(model, params, speeds, d),
        "scheduled sweep, 100 speeds": lambda: lqr.closed_loop_sweep(model, params, speeds, d,
                                                                     scheduled=True),
    }
    print("building blocks (median of 10; wall / CPU):")
    for name, f in blocks.items():
        wall, cpu = _median([_timed(f) for _ in range(10)])
        print(f"  {name:<36}{1e3 * wall:8.1f} ms {1e3 * cpu:8.1f} ms")

    worst = worst_cpu = 0.0
    for actuator, pairs in (("delta_t", {"q4": (1000.0, 100.0), "R": (0.1, 1.0), "vx": (40.0, 30.0)}),
                            ("DeltaM", {"q4": (1e9, 1e8), "R": (0.1, 1.0), "vx": (40.0, 30.0)})):
        w0 = time.perf_counter()
        panel = LQRTuner(model, params, actuator)
        build = time.perf_counter() - w0
        print(f"LQRTuner({actuator!r}): built in {1e3 * build:.0f} ms; median of {args.repeats} moves "
              "per slider, core compute and full update interleaved")
        print(f"  {'slider':<8}{'update wall':>13}{'update CPU':>12}{'core CPU':>10}{'drawing etc. CPU':>18}")
        for key, values in pairs.items():
            slider = panel.sliders[key]
            t_update, t_core = [], []
            renders = panel.renders
            for i in range(args.repeats):
                value = values[i % 2]
                current = panel.values | {key: value}
                t_core.append(_timed(functools.partial(_core, model, params, panel, current)))
                t_update.append(_timed(functools.partial(setattr, slider, "value", value)))
            assert panel.errors == [], panel.errors
            assert panel.renders - renders == args.repeats  # one render per move, none skipped
            (uw, uc), (_, cc) = _median(t_update), _median(t_core)
            worst, worst_cpu = max(worst, uw), max(worst_cpu, uc)
            print(f"  {key:<8}{1e3 * uw:10.1f} ms{1e3 * uc:9.1f} ms{1e3 * cc:7.1f} ms"
                  f"{1e3 * (uc - cc):13.1f} ms")
    print(f"slowest median update: {1e3 * worst:.1f} ms wall, {1e3 * worst_cpu:.1f} ms CPU "
          f"(target <= {1e3 * TARGET:.0f} ms: {'ok' if worst <= TARGET else 'MISSED'} on the wall clock, "
          f"{'ok' if worst_cpu <= TARGET else 'MISSED'} in CPU time)")


if __name__ == "__main__":
    main()
