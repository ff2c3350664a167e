"""Write ``labkit/data/fingerprints.json`` from the instructor reference (``tests/reference.py``).

Run ``python -m tests.make_fingerprints`` after changing the reference or the checks; the test
``tests/test_fingerprints.py`` fails while a committed file is out of date.

It writes two files of the same form from different seeds: ``labkit/data/fingerprints.json``,
which the visible checks use and the student release ships, and
``labkit/instructor/fingerprints.json``, the hidden tests' set (other points, other salt), which
the release does not ship (see :mod:`labkit.instructor.verdicts`).

The file holds numbers only:

* ``points``: a few parameter points (all twelve parameters and vx) with rational values, l2t
  non-zero and of both signs so that no term can hide behind a zero;
* ``derivation``: for Tasks 1–3, salted hashes of the exact reference coefficients at each point
  (for Tasks 1 and 2 after solving the pair of equations for its two derivatives), which lets a
  check compare a student's value without the file revealing it;
* ``linear_system``: exact A and B at each point, for the reference and for models with one
  typical mistake built by editing the reference's building blocks (``MUTANTS``);
* ``test_point``: the course's test point and ẋ there, rounded to the four decimals the course
  gives.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import sys
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from labkit import load_params
from labkit import symbols as S
from labkit.checks import derivation, equation_terms
from labkit.checks._exact import FINGERPRINT_FORMAT, POINT_SYMBOLS
from labkit.linear_model import LinearModel

from . import reference as R

OUTPUT = Path(__file__).resolve().parent.parent / "labkit" / "data" / "fingerprints.json"
HIDDEN_OUTPUT = Path(__file__).resolve().parent.parent / "labkit" / "instructor" / "fingerprints.json"
SEED = 20240917
HIDDEN_SEED = 77140411  # any other seed: the hidden points must not be the shipped ones
N_POINTS = 3

# the course's test point (Task 5): vx, x = [vyc, Ozc, dGamma, Gamma], u = [delta_f, delta_t, DeltaM]
TEST_POINT = {"vx": 1, "x": [1, 2, 1, 4], "u": [0.1, 0.2, 1000]}


def _mutations() -> dict[str, dict[str, Any]]:
    """One typical mistake each, as replacements for building blocks of ``tests/reference.py``."""
    car, trailer = R.car, R.trailer
    swap = {S.l1c: S.l2c, S.l2c: S.l1c}
    return {
        "car_vx_omega": {"car": [car[0] - S.mc * S.vx * S.Ozc, car[1]]},
        "trailer_vx_omega": {"trailer": [trailer[0] - S.mt * S.vx * S.Ozt, trailer[1]]},
        "car_hitch_moment_missing": {"car": [car[0], car[1] - S.l3c * S.Fyhc]},
        "car_hitch_moment_sign": {"car": [car[0], car[1] - 2 * S.l3c * S.Fyhc]},
        "trailer_hitch_moment_sign": {"trailer": [trailer[0], trailer[1] + 2 * S.l1t * S.Fyht]},
        "hitch_force_sign": {"car": [e.subs(S.Fyhc, -S.Fyhc) for e in car]},
        "car_lever_swap_moment": {"car": [car[0], car[1].subs(swap, simultaneous=True)]},
        "trailer_frame_term": {"vyt_dot": R.vyt_dot + S.vx * S.dGamma},
        "trailer_slip_gamma": {"SLIPS": {**R.SLIPS, S.alpha_t: R.alpha_t - S.Gamma}},
        "delta_t_sign": {"SLIPS": {**R.SLIPS, S.alpha_t: R.alpha_t.subs(S.delta_t, -S.delta_t)}},
        "deltaM_sign": {"car": [car[0], car[1] + 2 * S.DeltaM]},
    }


MUTANTS = tuple(_mutations())


@contextlib.contextmanager
def _patched(**changes: Any) -> Iterator[None]:
    old = {name: getattr(R, name) for name in changes}
    try:
        for name, value in changes.items():
            setattr(R, name, value)
        yield
    finally:
        for name, value in old.items():
            setattr(R, name, value)


def mutant_equations(name: str) -> list[sp.Expr]:
    """The reference's Task 4 equations with one mistake (see ``MUTANTS``)."""
    with _patched(**_mutations()[name]):
        return R.equations()


def make_points(rng: random.Random, avoid: list[dict[str, Fraction]] | None = None
                ) -> list[dict[str, Fraction]]:
    """Rational parameter points around Table 1 (values deliberately not round).

    No value equals one of the same parameter in ``avoid`` (the shipped points, when making the
    hidden ones): a wrong term tuned to vanish at a shipped value must not vanish here.
    """
    ranges = {
        "mc": (1000, 2600), "Ic": (1200, 4000), "l1c": (0.8, 2.0), "l2c": (1.0, 2.2),
        "l3c": (1.8, 3.5), "mt": (600, 2800), "It": (800, 5000), "l1t": (2.5, 7.0),
        "l2t": (0.2, 1.5), "kf": (20000, 90000), "kr": (20000, 90000), "kt": (20000, 90000),
        "vx": (3, 35),
    }
    taken = {name: {abs(p[name]) for p in avoid or []} for name in ranges}
    points = []
    for k in range(N_POINTS):
        point = {}
        for name, (lo, hi) in ranges.items():
            while True:
                q = rng.choice((3, 7, 11, 13))
                value = Fraction(rng.randint(int(lo * q), int(hi * q)), q)
                if value not in taken[name]:
                    break
            point[name] = value
        point["l2t"] *= -1 if k % 2 else 1  # both signs of l2t
        points.append(point)
    return points


def exact_state_space(model: LinearModel, point: dict[str, Fraction]) -> dict[str, list[list[str]]]:
    """Exact A = M^-1 D and B = M^-1 C at a point, as strings 'p/q'."""
    values = {POINT_SYMBOLS[n]: sp.Rational(v.numerator, v.denominator) for n, v in point.items()}
    M, D, C = (X.xreplace(values) for X in (model.M, model.D, model.C))
    A, B = M.LUsolve(D), M.LUsolve(C)
    as_text = [[str(Fraction(int(v.p), int(v.q))) for v in A.row(r)] for r in range(4)]
    return {"A": as_text, "B": [[str(Fraction(int(v.p), int(v.q))) for v in B.row(r)]
                                 for r in range(4)]}


def build(seed: int = SEED) -> dict[str, Any]:
    """Compute the whole fingerprint document (deterministic for a seed).

    Any seed but :data:`SEED` makes points that share no value with the shipped file's.
    """
    rng = random.Random(seed)
    avoid = None if seed == SEED else make_points(random.Random(SEED))
    points = make_points(rng, avoid)
    salt = f"{rng.getrandbits(64):016x}"
    stored = [{n: str(v) for n, v in p.items()} for p in points]
    doc: dict[str, Any] = {"format": FINGERPRINT_FORMAT, "version": 1, "salt": salt,
                           "points": stored}
    doc["derivation"] = {
        "task1": derivation.fingerprint_balance(derivation.TASK1, R.car, stored, salt),
        "task2": derivation.fingerprint_balance(derivation.TASK2, R.trailer, stored, salt),
        "task3a": derivation.fingerprint_items(derivation.TASK3A, [R.Ozt], stored, salt),
        "task3b": derivation.fingerprint_items(derivation.TASK3B, [R.vyt_dot], stored, salt),
        "task3c": derivation.fingerprint_items(
            derivation.TASK3C, [R.alpha_f, R.alpha_r, R.alpha_t], stored, salt),
    }
    reference = R.model()
    mutants = {name: LinearModel.from_equations(mutant_equations(name)) for name in MUTANTS}
    doc["linear_system"] = {
        "reference": [exact_state_space(reference, p) for p in points],
        "mutants": {name: [exact_state_space(m, p) for p in points] for name, m in mutants.items()},
    }
    _check_distinct(doc["linear_system"])
    A, B = reference.state_space(load_params(), TEST_POINT["vx"])
    dx = A @ np.array(TEST_POINT["x"], float) + B @ np.array(TEST_POINT["u"], float)
    doc["test_point"] = {**TEST_POINT, "dx_correct": [round(float(v), 4) for v in dx]}
    return doc


def _check_distinct(data: dict[str, Any]) -> None:
    """Every mutant must change the model, and no two may give the same one."""
    seen = {json.dumps(data["reference"]): "reference"}
    for name, entries in data["mutants"].items():
        key = json.dumps(entries)
        if key in seen:
            raise RuntimeError(f"mutant {name!r} gives the same model as {seen[key]!r}: the "
                               "mutation did not take effect or duplicates another")
        seen[key] = name
    missing = set(MUTANTS) - set(equation_terms._MISTAKES)
    if missing:
        raise RuntimeError(f"labkit.checks.equation_terms._MISTAKES has no description for {sorted(missing)}")


def render(doc: dict[str, Any]) -> str:
    """The file's text (stable formatting)."""
    return json.dumps(doc, indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.make_fingerprints", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true",
                        help="only report whether the committed file is up to date")
    args = parser.parse_args(argv)
    stale = []
    for path, seed in ((OUTPUT, SEED), (HIDDEN_OUTPUT, HIDDEN_SEED)):
        text = render(build(seed))
        current = path.read_text(encoding="utf-8") if path.exists() else ""
        if args.check:
            print("up to date" if current == text else f"{path} is out of date")
            stale += [path] if current != text else []
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path} ({len(text) // 1024} kB)")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
