"""Write the pool of per-student parameter variants from the instructor reference.

``python -m tests.make_variants`` writes two files (deterministic for :data:`SEED`):

* ``labkit/data/variants.json`` (ships with the student release): for each variant 1 … N its
  twelve parameters, its Task 6b load position ``load_l2t`` and its Task 5b ``dx_correct`` (the
  reference model's ẋ at the course's test point, full precision) — no expected answer;
* ``labkit/instructor/variants_expected.json`` (instructor only): each variant's critical speeds
  (Tasks 6a, 6b, 6c) and the LQR gains of notebook 05's suggested weights (Task 7), for the
  instructor's table of students (``grading_variants.csv``).

Each parameter of Table 1 is drawn within the bounds of :data:`BOUNDS` (inertias through a
radius of gyration, so that a heavier body is not given a tiny inertia) and rounded to values a
data sheet would give.  A draw is kept only if the lab's story holds for it, computed with the
reference model and labkit's exact critical-speed method (:func:`vet`):

1. with the load over the axle (``l2t = 0``) the critical speed is oscillatory, 20–45 m/s;
2. some load position of :data:`LOAD_GRID` gives a divergent critical speed of 20–48 m/s (on the
   1–50 m/s plots of notebook 04); one of those is chosen at random as the variant's Task 6b load;
3. doubling the trailer's mass and yaw inertia lowers the critical speed, both with the load over
   the axle and at the Task 6b load (Task 6c);
4. both LQR designs of notebook 05 at 30 m/s (``Q_delta``, ``Q_M``, R = 1), held fixed, keep the
   closed loop stable from 1 to 50 m/s.

Variant 0 is Table 1: its load position is the exercise's 0.5 m and its ``dx_correct`` the
course's four-decimal one (``labkit/data/fingerprints.json``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from labkit import critical_speed, load_params, lqr
from labkit.checks._exact import fingerprints
from labkit.params import PARAMETER_INFO, Params
from labkit.variants import LOAD_L2T, POOL_FORMAT

from . import reference as R

ROOT = Path(__file__).resolve().parent.parent
OUTPUT = ROOT / "labkit" / "data" / "variants.json"
EXPECTED = ROOT / "labkit" / "instructor" / "variants_expected.json"
SEED = 20250219
N_VARIANTS = 500
#: (low, high, rounding step) per drawn quantity; Ic = k_c mc l1c l2c, It = mt rho_t^2
BOUNDS = {
    "mc": (1400.0, 2100.0, 10.0), "l1c": (1.25, 1.65, 0.01), "l2c": (1.45, 1.90, 0.01),
    "k_c": (0.40, 0.52, None), "l3c": (2.5, 3.3, 0.01), "mt": (1400.0, 2600.0, 10.0),
    "rho_t": (1.0, 1.45, None), "l1t": (5.0, 7.0, 0.01),
    "kf": (32000.0, 48000.0, 100.0), "kr": (32000.0, 48000.0, 100.0), "kt": (32000.0, 48000.0, 100.0),
}
#: Task 6b load positions a variant may get [m] (Table 1's is 0.5)
LOAD_GRID = tuple(round(0.30 + 0.05 * k, 2) for k in range(11))
#: notebook 05's suggested weights and its design speed
Q_DELTA, Q_M, DESIGN_SPEED = [1, 10, 10, 100], [1e6, 1e7, 1e7, 1e8], 30.0
OSCILLATORY = (20.0, 45.0)   # m/s, Task 6a's critical speed at l2t = 0
DIVERGENT = (20.0, 48.0)     # m/s, Task 6b's, to be seen on the 1–50 m/s plots
V_SEARCH = 200.0             # m/s, highest speed searched (as the checks of Task 6b/6c do)


def _round(value: float, step: float) -> float:
    return float(round(round(value / step) * step, 10))


def sample(rng: np.random.Generator) -> Params:
    """One draw of the twelve parameters (l2t = 0: the load over the axle)."""
    u = {k: rng.uniform(lo, hi) for k, (lo, hi, _) in BOUNDS.items()}
    v = {k: _round(u[k], step) for k, (_, _, step) in BOUNDS.items() if step}
    v["Ic"] = _round(u["k_c"] * v["mc"] * v["l1c"] * v["l2c"], 10.0)
    v["It"] = _round(v["mt"] * u["rho_t"] ** 2, 10.0)
    return Params(**v, l2t=0.0)


def story(model, params: Params, load_l2t: float) -> dict[str, Any]:
    """The expected answers of a parameter set with its Task 6b load (what the CSV shows)."""
    moved = params.with_trailer_com(load_l2t)
    crits = {"crit_0": critical_speed(model, params, v_max=V_SEARCH),
             "crit_load": critical_speed(model, moved, v_max=V_SEARCH),
             "crit_heavy": critical_speed(model, moved.scale_trailer(2.0), v_max=V_SEARCH)}
    out: dict[str, Any] = {k: None if c is None else [c.vx, c.kind] for k, c in crits.items()}
    for name, actuator, Q in (("L_delta", "delta_t", Q_DELTA), ("L_M", "DeltaM", Q_M)):
        out[name] = [float(x) for x in lqr.design(model, params, DESIGN_SPEED, actuator, Q).L.ravel()]
    return out


def vet(model, params: Params, rng: np.random.Generator) -> tuple[float, dict] | str:
    """(the chosen Task 6b load, the expected answers) if the story holds, else why it does not."""
    c0 = critical_speed(model, params, v_max=V_SEARCH)
    if c0 is None or c0.kind != "oscillatory" or not OSCILLATORY[0] <= c0.vx <= OSCILLATORY[1]:
        return f"l2t = 0: {c0}"
    heavy0 = critical_speed(model, params.scale_trailer(2.0), v_max=V_SEARCH)
    if heavy0 is None or heavy0.vx >= c0.vx:
        return "a heavier trailer is not less stable at l2t = 0"
    loads = []
    for l2t in LOAD_GRID:
        moved = params.with_trailer_com(l2t)
        c = critical_speed(model, moved, v_max=V_SEARCH)
        if c is None or c.kind != "divergent" or not DIVERGENT[0] <= c.vx <= DIVERGENT[1]:
            continue
        heavy = critical_speed(model, moved.scale_trailer(2.0), v_max=V_SEARCH)
        if heavy is not None and heavy.vx < c.vx:
            loads.append(l2t)
    if not loads:
        return "no load position gives a divergent critical speed in range"
    for actuator, Q in (("delta_t", Q_DELTA), ("DeltaM", Q_M)):
        try:
            design = lqr.design(model, params, DESIGN_SPEED, actuator, Q)
        except lqr.LQRError as exc:
            return f"LQR {actuator}: {exc}"
        if lqr.fixed_gain_critical_speed(model, params, design, 50.0) is not None:
            return f"LQR {actuator}: not stable 1–50 m/s"
    load = float(loads[int(rng.integers(len(loads)))])
    return load, story(model, params, load)


def dx_correct(model, params: Params) -> list[float]:
    """ẋ of the reference model at the course's test point, for ``params``."""
    tp = fingerprints()["test_point"]
    A, B = model.state_space(params, float(tp["vx"]))
    return [float(v) for v in A @ np.array(tp["x"], float) + B @ np.array(tp["u"], float)]


def build(n: int = N_VARIANTS, seed: int = SEED, log=None) -> tuple[dict, dict]:
    """(the pool document, the instructor's expected answers); deterministic for ``seed``."""
    model = R.model()
    rng = np.random.default_rng(seed)
    table1 = load_params()
    seen = {tuple(table1.to_dict().values())}
    rows, expected, tried = [], {"0": story(model, table1, LOAD_L2T)}, 0
    while len(rows) < n:
        tried += 1
        params = sample(rng)
        key = tuple(params.to_dict().values())
        verdict = vet(model, params, rng)
        if isinstance(verdict, str) or key in seen:
            continue
        seen.add(key)
        load, answers = verdict
        number = len(rows) + 1
        rows.append([number, list(key), load, dx_correct(model, params)])
        expected[str(number)] = answers
        if log and number % 50 == 0:
            log(f"{number} variants ({tried} draws)")
    pool = {"format": POOL_FORMAT, "version": 1, "generator": "python -m tests.make_variants",
            "seed": seed, "names": list(PARAMETER_INFO),
            "table1": {"load_l2t": LOAD_L2T,
                       "dx_correct": [float(v) for v in fingerprints()["test_point"]["dx_correct"]]},
            "variants": rows}
    answers = {"format": "labkit-variants-expected", "version": 1,
               "what": {"crit_0": "Task 6a: critical speed [m/s] and kind, l2t = 0",
                        "crit_load": "Task 6b: the same with the load at load_l2t (L_t kept)",
                        "crit_heavy": "Task 6c: the same with mt and It doubled as well",
                        "L_delta": f"Task 7a: LQR gain for delta_t, Q = diag({Q_DELTA}), R = 1, at "
                               f"{DESIGN_SPEED:g} m/s",
                        "L_M": f"Task 7b: LQR gain for DeltaM, Q = diag({Q_M}), R = 1, at "
                               f"{DESIGN_SPEED:g} m/s"},
               "variants": expected}
    return pool, answers


def render(doc: dict) -> str:
    """Stable text: one variant per line."""
    inner = {k: v for k, v in doc.items() if k != "variants"}
    head = json.dumps(inner, indent=1)[:-2]
    items = doc["variants"]
    if isinstance(items, dict):
        body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in items.items())
        return f"{head},\n \"variants\": {{\n{body}\n }}\n}}\n"
    body = ",\n".join(f"  {json.dumps(row)}" for row in items)
    return f"{head},\n \"variants\": [\n{body}\n ]\n}}\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.make_variants", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only say whether the files are up to date")
    args = parser.parse_args(argv)
    pool, answers = build(log=lambda m: print(m, file=sys.stderr))
    stale = 0
    for path, doc in ((OUTPUT, pool), (EXPECTED, answers)):
        text = render(doc)
        if args.check:
            same = path.is_file() and path.read_text(encoding="utf-8") == text
            print("up to date" if same else f"{path} is out of date")
            stale += not same
            continue
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path} ({len(text) // 1024} kB)")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
