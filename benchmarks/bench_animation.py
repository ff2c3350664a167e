"""Benchmark of the top-view animation (an animation costs only the frames it shows).

Run from the project root:  python benchmarks/bench_animation.py [--repeats N]

For the runs notebooks 03 and 04 animate, the same frames (same figure, same artists, same
size) are made twice, interleaved: by :meth:`TopViewAnimation.to_jshtml` (static part cached,
moving artists blitted over it, the clock written with Pillow) and by matplotlib's own route,
``FuncAnimation(...).to_jshtml()``, which draws the whole figure for every frame.  Printed: the
median wall and CPU time of each, their ratio, the size of the HTML, and the load average (the
machine is shared: the ratio is what to compare).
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

import matplotlib  # noqa: E402

matplotlib.use("Agg")

from matplotlib.animation import FuncAnimation  # noqa: E402

import labkit  # noqa: E402
from labkit import plots  # noqa: E402
from tests import reference  # noqa: E402


def runs():
    model, params = reference.model(), labkit.load_params()
    crit = labkit.critical_speed(model, params)
    moved = params.with_trailer_com(0.5)
    crit5 = labkit.critical_speed(model, moved)
    return {
        "03 snaking (2 m/s above)": (labkit.simulate(params, crit.vx + 2.0, 20.0,
                                                     delta_f=labkit.course_sine_steer), 2.0),
        "04 diverging (l2t = 0.5 m)": (labkit.simulate(moved, crit5.vx + 3.0, 20.0,
                                                       delta_f=labkit.course_sine_steer), 4.0),
    }


def blitted(run, speedup):
    return plots.animate_top_view(run, speedup=speedup).to_jshtml()


def full_redraw(run, speedup):
    """The same frames through FuncAnimation: every frame a complete draw and savefig."""
    anim = plots.animate_top_view(run, speedup=speedup)
    for artist in anim._moving:
        artist.set_animated(False)  # drawn by the full draw, clock included
    movie = FuncAnimation(anim.figure, anim.draw_frame, frames=anim.frame_indices,
                          interval=1000 / anim.fps, blit=False)
    return movie.to_jshtml()


def timed(fn, *args):
    w, c = time.perf_counter(), time.process_time()
    html = fn(*args)
    return time.perf_counter() - w, time.process_time() - c, len(html.encode())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average at the start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    for name, (run, speedup) in runs().items():
        new, old = [], []
        for _ in range(args.repeats):  # interleaved: both see the same machine
            new.append(timed(blitted, run, speedup))
            old.append(timed(full_redraw, run, speedup))
        frames = len(plots.animate_top_view(run, speedup=speedup).frame_indices)
        med = {k: [statistics.median(x[i] for x in v) for i in range(3)] for k, v in
               (("new", new), ("old", old))}
        print(f"{name}: {frames} frames of 900 x 320 px")
        print(f"  blitted (labkit):      {med['new'][0]:6.2f} s wall, {med['new'][1]:6.2f} s CPU, "
              f"{med['new'][2] / 1e6:.2f} MB of HTML")
        print(f"  full redraw per frame: {med['old'][0]:6.2f} s wall, {med['old'][1]:6.2f} s CPU, "
              f"{med['old'][2] / 1e6:.2f} MB of HTML")
        print(f"  ratio (full / blitted): {med['old'][0] / med['new'][0]:.1f} x wall, "
              f"{med['old'][1] / med['new'][1]:.1f} x CPU")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
