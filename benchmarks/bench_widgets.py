"""Benchmark of the live panels: one slider update of each panel, side by side.

Run from the project root:  python benchmarks/bench_widgets.py [--moves N]

Every slider of :class:`labkit.widgets.TrailerExplorer` and of :class:`labkit.widgets.LQRTuner`
(both actuators) is dragged across its whole range in N moves to distinct positions of its
grid, lowest first (the first move jumps from the slider's start), as a student dragging it
would; the other sliders stay where they start.  The moves of all sliders are interleaved
round by round, so a busy machine slows every panel alike.  Each move is timed as the kernel
spends it: the core's numbers, the artists moved, the figure blitted with Agg and encoded as
PNG (the "drawing" column is that last part).  Medians (and the slowest move) of wall-clock and
CPU time.

Targets: every LQRTuner slider ≤ 30 ms per update (median, wall clock) at a load average ≤ 2;
on a busier machine, its ratio to the slowest TrailerExplorer slider of the same run ≤ 1.0
(TrailerExplorer is the panel students already find instant).  The load average is printed at
the start and the end, and the ratio of the slowest LQRTuner slider to the slowest
TrailerExplorer slider (medians, wall clock and CPU) at the end.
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
from labkit.widgets import FloatLogSlider, LQRTuner, TrailerExplorer  # noqa: E402
from tests import reference as R  # noqa: E402

TARGET = 0.030      # s per LQRTuner update, at load <= 2
LOAD_LIMIT = 2.0
RATIO_TARGET = 1.0  # LQRTuner slider / slowest TrailerExplorer slider, same run


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def walk(slider, moves: int) -> list[float]:
    """``moves`` distinct slider positions spread over its whole range, lowest first."""
    steps = int(round((slider.max - slider.min) / slider.step))
    picks = np.unique(np.round(np.linspace(0, steps, min(moves, steps + 1))).astype(int))
    grid = slider.min + picks * slider.step
    return [float(slider.base ** g) if isinstance(slider, FloatLogSlider) else float(g) for g in grid]


def timed_render(panel, spent: list[float]) -> None:
    """Wrap the panel's render so the time it takes is recorded (the drawing share)."""
    render = panel._render

    @functools.wraps(render)
    def wrapper():
        t0 = time.process_time()
        render()
        spent.append(time.process_time() - t0)

    panel._render = wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=20, help="moves per slider (default 20)")
    args = parser.parse_args()
    start_load = os.getloadavg()[0]
    print(f"{load()}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    model, params = R.model(), labkit.load_params()
    labkit.critical_speed(model, params)  # compile the characteristic polynomial once
    panels = {}
    for name, build in (("TrailerExplorer", lambda: TrailerExplorer(model, params)),
                        ("LQRTuner delta_t", lambda: LQRTuner(model, params, "delta_t")),
                        ("LQRTuner DeltaM", lambda: LQRTuner(model, params, "DeltaM"))):
        t0 = time.perf_counter()
        panels[name] = build()
        print(f"  {name} built in {1e3 * (time.perf_counter() - t0):.0f} ms")
    cases = []   # (panel name, slider key, positions, wall times, CPU times, drawing times)
    for name, panel in panels.items():
        for key, slider in panel.sliders.items():
            cases.append((name, key, walk(slider, args.moves), [], [], []))
    starts: dict = {}
    rounds = max(len(c[2]) for c in cases)
    for i in range(rounds):
        for name, key, positions, wall, cpu, drawing in cases:
            if i >= len(positions):
                continue
            panel = panels[name]
            slider = panel.sliders[key]
            if i == 0:
                starts[(name, key)] = slider.value
            if positions[i] != slider.value:    # an unchanged value fires nothing
                spent: list[float] = []
                timed_render(panel, spent)
                before = panel.renders
                w, c = time.perf_counter(), time.process_time()
                slider.value = positions[i]
                wall.append(time.perf_counter() - w)
                cpu.append(time.process_time() - c)
                drawing.append(sum(spent))
                del panel._render
                assert panel.renders == before + 1   # one render per move, none skipped
            if i == len(positions) - 1:
                slider.value = starts[(name, key)]   # back, untimed, for the other sliders
    for panel in panels.values():
        assert panel.errors == [], panel.errors

    print(f"\nMedian (slowest) of {args.moves} moves per slider across its range, interleaved:")
    print(f"  {'panel':<18}{'slider':<15}{'wall':>10}{'(slowest)':>11}{'CPU':>9}{'drawing CPU':>13}"
          f"{'ratio wall':>12}{'ratio CPU':>11}")
    wall_med = {(c[0], c[1]): statistics.median(c[3]) for c in cases}
    cpu_med = {(c[0], c[1]): statistics.median(c[4]) for c in cases}
    ref_wall = max(v for (name, _), v in wall_med.items() if name == "TrailerExplorer")
    ref_cpu = max(v for (name, _), v in cpu_med.items() if name == "TrailerExplorer")
    worst_lqr = worst_ratio = worst_cpu_ratio = 0.0
    for name, key, _, wall, _cpu, drawing in cases:
        w, c = wall_med[(name, key)], cpu_med[(name, key)]
        if name.startswith("LQRTuner"):
            worst_lqr = max(worst_lqr, w)
            worst_ratio, worst_cpu_ratio = max(worst_ratio, w / ref_wall), max(worst_cpu_ratio, c / ref_cpu)
        print(f"  {name:<18}{key:<15}{1e3 * w:7.1f} ms{1e3 * max(wall):8.1f} ms{1e3 * c:6.1f} ms"
              f"{1e3 * statistics.median(drawing):9.1f} ms{w / ref_wall:12.2f}{c / ref_cpu:11.2f}")
    end_load = os.getloadavg()[0]
    print(f"  ratios: over the slowest TrailerExplorer slider's median ({1e3 * ref_wall:.1f} ms wall, "
          f"{1e3 * ref_cpu:.1f} ms CPU)")
    calm = max(start_load, end_load) <= LOAD_LIMIT
    print(f"slowest LQRTuner slider {1e3 * worst_lqr:.1f} ms (target <= {1e3 * TARGET:.0f} ms at load "
          f"<= {LOAD_LIMIT:g}: " + (("ok" if worst_lqr <= TARGET else "MISSED") if calm else
                                    "not judged, the load was higher")
          + f"); ratio to TrailerExplorer {worst_ratio:.2f} wall, {worst_cpu_ratio:.2f} CPU (target <= "
          f"{RATIO_TARGET:.1f}: {'ok' if worst_ratio <= RATIO_TARGET else 'MISSED'} wall, "
          f"{'ok' if worst_cpu_ratio <= RATIO_TARGET else 'MISSED'} CPU)")
    from labkit.widgets import panel as engine  # how the updates ran BLAS (see _one_blas_thread)
    print("BLAS inside the updates: " + ("one thread (threadpoolctl)" if engine._BLAS and engine._BLAS[0]
                                          else "as the libraries are set (threadpoolctl not installed)"))
    png = panels["LQRTuner DeltaM"].png()
    figure = panels["LQRTuner DeltaM"].figure
    print(f"LQRTuner PNG {len(png) / 1e3:.0f} kB, {figure.get_figwidth() * figure.dpi:.0f} x "
          f"{figure.get_figheight() * figure.dpi:.0f} px; at the end: {load()}")


if __name__ == "__main__":
    main()
