"""Probe of labkit's bad inputs and faults: rerun them and print how labkit answers each.

Run from the project root:  python benchmarks/probe_reliability.py [--timeout S] [--no-contract]

Every case of ``tests/reliability_cases.py`` is run in a forked process, killed after the time
limit, and classified: ``clear`` (a refusal that names the argument, its value and what is
accepted), ``handled`` (the right answer, checked independently), ``unclear``, ``silently
wrong``, ``hang``, ``lost work``.  Then the "could not be analysed" contract of every public check
(wrong arity, None and wrong types in every argument).  Target: 0 silently wrong,
0 hangs, 0 lost work, at most 5 unclear.  The exit status is 1 when the target is missed.

Not probed here: the instructor-side cases (``course --force``, ``--submissions
class.zip``, students without a notebook, the non-editable recipe), which go with sandboxed
grading.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import labkit  # noqa: E402
from tests import reliability_cases as RC  # noqa: E402

TARGET = {"silently wrong": 0, "hang": 0, "lost work": 0, "unclear": 5}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=60.0,
                        help="seconds before a case counts as a hang (default 60)")
    parser.add_argument("--no-contract", action="store_true",
                        help="skip the contract cases of the checks")
    args = parser.parse_args()
    print(f"labkit from {Path(labkit.__file__).parent}; load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min)")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        env = RC.make_env(Path(tmp))
        print(f"set-up (model, designs, FIFOs): {time.perf_counter() - start:.1f} s\n")
        counts = _table("the bad inputs and faults", RC.CASES, env, args.timeout, show_all=True)
        if not args.no_contract:
            contract = _table("the contract of every check", RC.contract_cases(), env,
                              args.timeout, show_all=False)
            counts = counts + contract
    print("\nall cases: " + _counts(counts))
    missed = [f"{k}: {counts[k]} (target ≤ {v})" for k, v in TARGET.items() if counts[k] > v]
    print("target met: 0 silently wrong, 0 hangs, 0 lost work, ≤ 5 unclear" if not missed
          else "target MISSED: " + "; ".join(missed))
    return 1 if missed else 0


def _table(title: str, cases, env, timeout: float, show_all: bool) -> collections.Counter:
    print(f"== {title} ({len(cases)} cases)")
    counts: collections.Counter = collections.Counter()
    slowest = 0.0
    for case in cases:
        verdict, detail, seconds = RC.run(case, env, timeout)
        counts[verdict] += 1
        slowest = max(slowest, seconds)
        if show_all or verdict not in RC.GOOD:
            text = " ".join(detail.split())
            text = text if len(text) <= 120 else text[:117] + "..."
            print(f"  {verdict:<14} {seconds:6.2f} s  {case.name:<40} [{case.was}]  {text}")
    print(f"  -> {_counts(counts)}; slowest case {slowest:.2f} s\n")
    return counts


def _counts(counts: collections.Counter) -> str:
    return ", ".join(f"{counts[v]} {v}" for v in RC.VERDICTS)


if __name__ == "__main__":
    sys.exit(main())
