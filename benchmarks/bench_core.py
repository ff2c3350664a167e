"""Benchmark of the labkit core: every figure is measured side by side in one run.

Run from the project root:  python benchmarks/bench_core.py

Printed ratios compare labkit with (a) the floor — batched numpy.linalg.eigvals on already
evaluated (n, 4, 4) matrices — and (b) a direct port of the MATLAB hand-out's approach
(substitute numbers into the symbolic matrices and solve, one speed at a time).  Timings are
medians of interleaved repeats, so a busy machine slows both sides alike.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

import labkit  # noqa: E402
from labkit import symbols as S  # noqa: E402
from tests import reference  # noqa: E402


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def interleaved(funcs: dict, repeats: int) -> dict[str, float]:
    """Median wall time of each function, calling them in turn `repeats` times."""
    times: dict[str, list[float]] = {k: [] for k in funcs}
    for _ in range(repeats):
        for name, fn in funcs.items():
            times[name].append(timed(fn)[0])
    return {k: statistics.median(v) for k, v in times.items()}


def direct_port(model, params, speeds):
    """MATLAB-style: subs numbers into the symbolic M and D, then solve and eig, speed by speed."""
    values = {S.PARAMETERS[k]: v for k, v in params.to_dict().items()}
    M0, D0 = model.M.subs(values), model.D.subs(values)
    out = []
    for v in speeds:
        M = np.array(M0.subs(S.vx, v).evalf(), dtype=float)
        D = np.array(D0.subs(S.vx, v).evalf(), dtype=float)
        out.append(np.linalg.eigvals(np.linalg.solve(M, D)))
    return np.array(out)


def main() -> None:
    model, params = reference.model(), labkit.load_params()
    speeds = np.linspace(1, 50, 1000)
    A = model.state_space(params, speeds)[0]

    print("labkit core benchmark  —  python benchmarks/bench_core.py")
    print(f"machine: {sys.platform}, numpy {np.__version__}, sympy {sp.__version__}\n")

    # 1. damping sweep over 1000 speeds -------------------------------------------------------
    t = interleaved({
        "floor": lambda: np.linalg.eigvals(A),
        "build": lambda: model.state_space(params, speeds),
        "sweep": lambda: labkit.stability_sweep(model, params, speeds),
    }, repeats=40)
    n_port = 1000
    t_port, port_eig = timed(direct_port, model, params, speeds[:n_port])
    sweep = labkit.stability_sweep(model, params, speeds)
    agree = np.max(np.abs(np.sort_complex(port_eig) - np.sort_complex(sweep.eigenvalues[:n_port])))
    print("1000-speed damping sweep")
    print(f"  floor: batched eigvals on evaluated A     {t['floor'] * 1e3:8.2f} ms "
          f"({t['floor'] / 1000 * 1e6:.1f} us per matrix)")
    print(f"  building A(vx) (state_space)              {t['build'] * 1e3:8.2f} ms  "
          f"= {t['build'] / t['floor']:.2f} x the eigenvalue solve (target < 0.5)")
    print(f"  labkit.stability_sweep (build+eig+track)  {t['sweep'] * 1e3:8.2f} ms  "
          f"= {t['sweep'] / t['floor']:.2f} x floor (target <= 1.5)")
    print(f"  direct port (subs + solve per speed)      {t_port * 1e3:8.0f} ms  "
          f"= {t_port / t['sweep']:.0f} x slower than labkit (target >= 500)")
    print(f"  port and labkit eigenvalues agree to      {agree:.1e} 1/s\n")

    # 2. critical speed ---------------------------------------------------------------------------
    t_first, crit = timed(labkit.critical_speed, model, params)
    reps = [timed(labkit.critical_speed, model, params)[0] for _ in range(50)]
    def max_re(v):
        return np.linalg.eigvals(model.state_space(params, v)[0]).real.max()
    v_ref = brentq(max_re, crit.vx - 1, crit.vx + 1, xtol=1e-12)
    print("critical_speed")
    print(f"  result: {crit}")
    t_call = statistics.median(reps)
    print(f"  time per call (median of 50)              {t_call * 1e3:8.2f} ms (target <= 5)")
    print(f"  first call, incl. one-off compile         {t_first * 1e3:8.1f} ms")
    print(f"  |v - bisection on max Re(eig)|            {abs(crit.vx - v_ref):.1e} m/s (target <= 1e-6)\n")

    # 3. 200 x 200 minimum-damping map -------------------------------------------------------------
    l2t = np.linspace(-1.0, 2.0, 200)
    vgrid = np.linspace(1.0, 60.0, 200)
    grid = {**params.to_dict(), "l2t": l2t[:, None], "l1t": params.Lt - l2t[:, None]}
    Agrid = model.state_space(grid, vgrid[None, :])[0]
    t = interleaved({
        "map": lambda: labkit.damping_map(model, params, vgrid, "l2t", l2t),
        "floor": lambda: np.linalg.eigvals(Agrid),
    }, repeats=5)
    print("200 x 200 grid of minimum damping over (l2t, vx)")
    print(f"  labkit.damping_map                        {t['map'] * 1e3:8.1f} ms (target <= 500)")
    print(f"  floor: eigvals of the 40000 matrices      {t['floor'] * 1e3:8.1f} ms "
          f"(map = {t['map'] / t['floor']:.2f} x floor)\n")

    # 4. import time ------------------------------------------------------------------------------
    def run(code):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
        return time.perf_counter() - t0
    imports = {"labkit": [], "python": []}
    for _ in range(5):
        imports["labkit"].append(run("import labkit, labkit.symbols, labkit.linear_model, labkit.stability"))
        imports["python"].append(run("pass"))
    lab, bare = statistics.median(imports["labkit"]), statistics.median(imports["python"])
    print("import labkit (with symbols, linear_model, stability), fresh interpreter")
    print(f"  {lab:.2f} s wall, of which {bare:.2f} s is starting Python itself (target <= 1.5 s)")


if __name__ == "__main__":
    main()
