"""Benchmark of the nonlinear simulation, every figure measured side by side in one run.

Run from the project root:  python benchmarks/bench_simulation.py [--quick]

The course manoeuvre (v0 = 30 m/s, one period of 0.1° sin(2(t − 1)) front steering, 20 s,
outputs every 10 ms) at rtol 1e-8 is simulated by

* labkit.simulate (hand-written Kane form in plain floats, LSODA via scipy.integrate.odeint);
* the straightforward baseline: the sympy.physics.mechanics model of
  tests/mechanics.py with its sympy expressions evaluated at every step (numbers substituted
  with ``xreplace``, mass matrix solved with numpy), integrated with
  scipy.integrate.solve_ivp(method="LSODA") at the same tolerances and step limit.  It needs
  about 11 ms per call, so it is run over the first SHORT seconds only (steering starts at
  1 s), side by side with labkit over the same span; the full-run figure is extrapolated from
  its cost per call and the number of calls the same integrator needs for the whole run;
* for context, two faster baselines: the same sympy expressions lambdified to numpy code,
  under solve_ivp and under odeint (the latter separates the right-hand side's cost from the
  integrator driver's).

Timings are medians of interleaved repeats, so a busy machine slows all sides alike.  The
symbolic derivation and lambdify (a few seconds, done once) are not timed.

Scaling with the simulated time: the same manoeuvre run for 900 s, 3600 s and
14400 s (outputs every 10 ms, up to 1.44 million points); the cost per simulated second must
stay about constant (linear total cost; it used to grow with t_end: quadratic).  Run only this
part with ``--scaling``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.integrate import odeint, solve_ivp  # noqa: E402

import labkit  # noqa: E402
from labkit.simulation import course_sine_steer, simulate  # noqa: E402
from tests import mechanics  # noqa: E402

V0, T_END, DT, RTOL = 30.0, 20.0, 0.01, 1e-8
ATOL = 1e-3 * RTOL          # labkit's default absolute tolerance (SI units)
MAX_STEP = 0.05             # labkit's default largest step [s]
SHORT = 2.0                 # span of the slow baseline [s]


def run_labkit(params, t_end=T_END):
    return simulate(params, V0, t_end, delta_f=course_sine_steer, rtol=RTOL)


def sympy_rhs(params, evaluate=False):
    fn = mechanics.rhs_evaluate if evaluate else mechanics.rhs

    def rhs(t, y):
        return fn(params, y, [course_sine_steer(t), 0.0, 0.0, 0.0])
    return rhs


def run_baseline_solve_ivp(params, t_end, evaluate=False):
    t_eval = np.arange(0.0, t_end + DT / 2, DT)
    y0 = [V0, 0, 0, 0, 0, 0, 0, 0]
    sol = solve_ivp(sympy_rhs(params, evaluate), (0.0, t_end), y0, method="LSODA", t_eval=t_eval,
                    rtol=RTOL, atol=ATOL, max_step=MAX_STEP)
    return sol.t, sol.y.T, sol.nfev


def run_baseline_odeint(params, t_end):
    t_eval = np.arange(0.0, t_end + DT / 2, DT)
    rhs = sympy_rhs(params)
    y = odeint(lambda y, t: rhs(t, y), [V0, 0, 0, 0, 0, 0, 0, 0], t_eval, rtol=RTOL, atol=ATOL,
               hmax=MAX_STEP, tcrit=[1.0, 1.0 + np.pi], mxstep=100_000)
    return t_eval, y


def interleaved(funcs: dict, repeats: int) -> dict[str, float]:
    times: dict[str, list[float]] = {k: [] for k in funcs}
    for _ in range(repeats):
        for name, fn in funcs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


SCALING_T_END = (900.0, 3600.0, 14400.0)   # simulated seconds


def scaling(params, quick: bool) -> None:
    """Cost of one run against its simulated time, and the cost per simulated second."""
    spans = SCALING_T_END[:2] if quick else SCALING_T_END
    run_labkit(params, 20.0)  # warm up
    rows = []
    for t_end in spans:
        t0 = time.perf_counter()
        run = run_labkit(params, t_end)
        rows.append((t_end, len(run.t), time.perf_counter() - t0))
    print("scaling with the simulated time (course manoeuvre, outputs every 10 ms):")
    print(f"  {'t_end [s]':>10} {'outputs':>10} {'wall [s]':>9} {'ms per simulated s':>19}")
    for t_end, n, wall in rows:
        print(f"  {t_end:10.0f} {n:10d} {wall:9.2f} {wall / t_end * 1e3:19.3f}")
    growth = (rows[-1][2] / rows[-1][0]) / (rows[0][2] / rows[0][0])
    print(f"  cost per simulated second, {rows[-1][0]:.0f} s run vs {rows[0][0]:.0f} s run: "
          f"{growth:.2f}x (linear cost: about 1; target <= 2: {'met' if growth <= 2 else 'MISSED'})")


def main() -> None:
    quick = "--quick" in sys.argv
    params = labkit.load_params()
    if "--scaling" in sys.argv:
        scaling(params, quick)
        return
    t0 = time.perf_counter()
    mechanics._compiled()                       # derive + lambdify once, outside the timings
    setup = time.perf_counter() - t0
    run_labkit(params)                          # warm up (imports scipy)
    ref = run_labkit(params)
    # the baseline over the full 20 s: check first that it is the same problem
    t_b, y_b, nfev = run_baseline_solve_ivp(params, T_END)
    diff = np.abs(y_b[:, 1:5] - ref.y[:, 1:5]).max(axis=0) / np.abs(ref.y[:, 1:5]).max(axis=0)

    _, y_s, _ = run_baseline_solve_ivp(params, SHORT, evaluate=True)
    short_ref = run_labkit(params, SHORT)
    diff_s = np.abs(y_s[:, 1:5] - short_ref.y[:, 1:5]).max() / np.abs(short_ref.y[:, 1:5]).max()

    repeats = 3 if quick else 5
    times = interleaved({
        "labkit": lambda: run_labkit(params),
        "labkit short": lambda: run_labkit(params, SHORT),
        "lambdify + solve_ivp": lambda: run_baseline_solve_ivp(params, T_END),
        "lambdify + odeint": lambda: run_baseline_odeint(params, T_END),
    }, repeats)
    slow = interleaved({"evaluate": lambda: run_baseline_solve_ivp(params, SHORT, evaluate=True)},
                       1 if quick else 2)["evaluate"]
    _, _, nfev_short = run_baseline_solve_ivp(params, SHORT)
    per_call = slow / nfev_short
    slow_full = per_call * nfev
    lab, lab_s = times["labkit"], times["labkit short"]
    print(f"nonlinear car–trailer simulation, course manoeuvre: v0 = {V0:g} m/s, {T_END:g} s, "
          f"rtol = {RTOL:g}, atol = {ATOL:g}, outputs every {DT:g} s")
    print(f"medians of interleaved repeats ({repeats} for fast runs); sympy derivation + lambdify "
          f"{setup:.1f} s once, not timed")
    print(f"  labkit.simulate, 20 s            {lab * 1e3:9.1f} ms   real-time factor "
          f"{T_END / lab:6.0f}x   status {ref.status!r}")
    print(f"  sympy evaluated at each step + solve_ivp, first {SHORT:g} s only (slow): "
          f"{slow:.2f} s, {nfev_short} calls, {per_call * 1e3:.1f} ms per call")
    print(f"      labkit over the same {SHORT:g} s: {lab_s * 1e3:.1f} ms  ->  labkit "
          f"{slow / lab_s:.0f}x faster (measured side by side)")
    print(f"      extrapolated to 20 s ({nfev} calls): {slow_full:.1f} s  ->  labkit "
          f"{slow_full / lab:.0f}x faster")
    for name in ("lambdify + solve_ivp", "lambdify + odeint"):
        print(f"  sympy {name:<27}{times[name] * 1e3:9.1f} ms   real-time factor "
              f"{T_END / times[name]:6.0f}x   labkit {times[name] / lab:.1f}x faster")
    print(f"  (the baselines solve the same problem: lateral states agree with labkit to "
          f"{max(diff.max(), diff_s):.1e} of their peaks)")
    print(f"targets: <= 0.2 s wall: {'met' if lab <= 0.2 else 'MISSED'}; >= 100x real time: "
          f"{'met' if T_END / lab >= 100 else 'MISSED'}; >= 20x faster than evaluating the sympy "
          f"expressions at each step: {'met' if slow / lab_s >= 20 else 'MISSED'}")
    scaling(params, quick)


if __name__ == "__main__":
    main()
