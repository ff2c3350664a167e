"""Benchmark of the live panels (issue 9): time of one slider update, beside the core's share.

Run from the project root:  python benchmarks/bench_widgets.py [--repeats N]

For each slider of :class:`labkit.widgets.TrailerExplorer` the slider is moved N times between
values (alternating, so every move changes something) and the wall time of one update is taken:
the new numbers from the core, the artists moved, the figure rendered with Agg and encoded as
PNG — everything the kernel does before the picture goes to the browser.  Beside it, in the same
run and interleaved with it, the core's own compute for the same change (``critical_speed`` and
``stability_sweep`` for a parameter slider; the eigenvalues at one speed for the ``vx`` slider),
so the share spent drawing is visible.  Target: ≤ 50 ms an update (median).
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

import numpy as np  # noqa: E402

import labkit  # noqa: E402
from labkit.widgets import TrailerExplorer  # noqa: E402
from tests import reference as R  # noqa: E402

TARGET = 0.050  # s per update


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40, help="moves per slider (default 40)")
    args = parser.parse_args()

    model, params = R.model(), labkit.load_params()
    labkit.critical_speed(model, params)  # compile the characteristic polynomial once
    t0 = time.perf_counter()
    panel = TrailerExplorer(model, params)
    build = time.perf_counter() - t0
    speeds = panel.sweep.speeds

    def core(key: str, value: float) -> None:
        current = panel.values | {key: value}
        p = params.with_trailer_com(current["l2t"]).scale_trailer(current["trailer_scale"])
        if key != "vx":
            labkit.stability_sweep(model, p, speeds)
            labkit.critical_speed(model, p)
        labkit.stability_sweep(model, p, [current["vx"]])

    cases = {"l2t": (0.3, 0.55), "trailer_scale": (2.0, 1.0), "vx": (40.0, 25.0)}
    print(f"TrailerExplorer: built in {1e3 * build:.0f} ms; median of {args.repeats} moves per "
          f"slider, core compute and full update interleaved (load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"  {'slider':<15}{'update':>10}{'core':>10}{'drawing etc.':>14}{'renders':>9}")
    worst = 0.0
    for key, pair in cases.items():
        slider = panel.sliders[key]
        t_update, t_core = [], []
        renders = panel.renders
        for i in range(args.repeats):
            value = pair[i % 2]
            t0 = time.perf_counter()
            core(key, value)
            t_core.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            slider.value = value
            t_update.append(time.perf_counter() - t0)
        assert panel.errors == [], panel.errors
        assert panel.renders - renders == args.repeats  # one render per move, none skipped
        up, co = statistics.median(t_update), statistics.median(t_core)
        worst = max(worst, up)
        print(f"  {key:<15}{1e3 * up:8.1f} ms{1e3 * co:8.1f} ms{1e3 * (up - co):10.1f} ms"
              f"{panel.renders - renders:9d}")
    print(f"  slowest median update {1e3 * worst:.1f} ms (target <= {1e3 * TARGET:.0f} ms: "
          f"{'ok' if worst <= TARGET else 'MISSED'}); PNG {len(panel.png()) / 1e3:.0f} kB, "
          f"{panel.figure.get_figwidth() * panel.figure.dpi:.0f} x "
          f"{panel.figure.get_figheight() * panel.figure.dpi:.0f} px")
    np.testing.assert_equal(panel.values["vx"], cases["vx"][(args.repeats - 1) % 2])


if __name__ == "__main__":
    main()
