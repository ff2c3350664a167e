"""The numeric tests again under other CPUs' rounding: OpenBLAS kernel families forced one by one.

numpy's and scipy's wheels carry OpenBLAS built for many CPUs (DYNAMIC_ARCH): the BLAS/LAPACK
kernels are picked at run time for the processor, so the last digits of eigenvalues, solves and
Riccati gains differ from one machine to the next.  A test that compares floats digit for digit,
or counts iterations, passes on the machine it was written on and fails on the next one (it did:
AVX-512 machines, where OpenBLAS picks its SkylakeX kernels).  ``OPENBLAS_CORETYPE`` forces a
kernel family, so one machine can reproduce the rounding of others: this test runs the numeric
test files in a child pytest under each family of :data:`KERNELS` that the CPU can execute, after
checking (threadpoolctl) that OpenBLAS really took the forced kernel.

Only tests whose results come out of BLAS/LAPACK run again (:data:`NUMERIC`): eigenvalues
(stability, critical speeds, damping maps), linear solves and Riccati gains (LQR), and the
reliability cases that compute with them.  The other reliability cases and the checks' "could
not be analysed" contract cannot depend on the kernel: they refuse an argument, a file or a
folder before any floating-point linear algebra runs (validation, FIFOs, the grading state, the
gradebook, rosters, the student-id rule), or they compute with sympy, which is pure Python
(the expression-size bounds), or they only draw.  One Python process per kernel family checks
the kernel with threadpoolctl and then runs those tests (``pytest.main``), so that the family
costs one interpreter start and one import of numpy, scipy and labkit.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: kernel family → (names OpenBLAS reports for it, the CPU flags it needs).  Haswell (AVX2),
#: SkylakeX (AVX-512) and Prescott (SSE3 only) round three different ways; Sandybridge (AVX)
#: stands in when a CPU lacks AVX-512, so that three families run on every x86-64 machine.
KERNELS = {
    "Haswell": ({"Haswell"}, {"avx2", "fma"}),
    "SkylakeX": ({"SkylakeX"}, {"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"}),
    "Prescott": ({"Prescott", "Katmai"}, {"pni"}),       # OpenBLAS names its Prescott table Katmai
    "Sandybridge": ({"Sandybridge"}, {"avx"}),
}
#: the test files (and tests) whose results come out of LAPACK: eigenvalues, solves, Riccati
NUMERIC = [
    "tests/test_riccati.py",
    "tests/test_variants.py::test_the_pool_is_what_its_generator_makes_from_the_reference",
    "tests/test_variants.py::test_each_variants_dx_correct_is_the_independent_derivation_at_its_parameters",
    "tests/test_lqr.py",
    "tests/test_stability.py",
    "tests/test_reliability.py::test_each_case_is_refused_clearly_or_answered_right",
]
#: reliability cases (by the start of their name) that never reach BLAS/LAPACK: they are
#: refused or answered before any linear algebra (see the module's docstring); every other case,
#: new ones included, runs under each kernel family
NOT_NUMERIC_CASES = ("id_", "grade_", "roster_", "duedate_", "timestamp_", "layout_", "load_params_",
                     "model_load_", "load_student_model_", "load_equations_", "save_equations_",
                     "execute_", "course_", "bomb_", "honest_task4", "parse_params_", "variant_float_",
                     "plot_", "car_schematic_", "animate_", "animation_", "explorer_dpi_", "tuner_dpi_",
                     "explorer_delay_", "explorer_render_dpi_")
#: per kernel family; a run takes 1–3 minutes on a busy 2-core machine
TIME_LIMIT = 900


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def _runnable() -> list[str]:
    flags = _cpu_flags()
    out = [name for name, (_, needs) in KERNELS.items() if needs <= flags]
    if "SkylakeX" in out and "Sandybridge" in out:
        out.remove("Sandybridge")                    # Sandybridge only in SkylakeX's place
    return out


def _environment(kernel: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_L2_SIZE", "PYTEST_ADDOPTS")}
    env["OPENBLAS_CORETYPE"] = kernel
    return env


def _numeric_tests() -> list[str]:
    """:data:`NUMERIC` with the reliability test narrowed to the cases that compute."""
    from tests import reliability_cases as RC

    out = []
    for target in NUMERIC:
        if target.endswith("::test_each_case_is_refused_clearly_or_answered_right"):
            out += [f"{target}[{c.name}]" for c in RC.CASES if not c.name.startswith(NOT_NUMERIC_CASES)]
        else:
            out.append(target)
    return out


#: the child: the kernel OpenBLAS took (threadpoolctl), then, if it is the forced one, the tests
CHILD = """\
import sys
import numpy, scipy.linalg, threadpoolctl
taken = sorted({i.get("architecture") or "?" for i in threadpoolctl.threadpool_info()
                if i.get("internal_api") == "openblas"})
print("OpenBLAS kernels taken:", " ".join(taken), flush=True)
wanted = set(sys.argv[1].split(","))
if not taken or not set(taken) <= wanted:
    sys.exit(f"OPENBLAS_CORETYPE gave {taken}, not one of {sorted(wanted)}: the tests were not run")
import pytest
sys.exit(pytest.main(["-q", "-o", "addopts=-ra", "-p", "no:cacheprovider", *sys.argv[2:]]))
"""


def test_three_kernel_families_run_on_this_cpu():
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"OpenBLAS's x86 kernel families cannot be forced on {platform.machine()}")
    assert len(_runnable()) >= 3, (_runnable(), sorted(_cpu_flags())[:20])


def test_the_numeric_selection_names_real_tests_and_leaves_out_only_non_numeric_cases():
    from tests import reliability_cases as RC

    chosen = _numeric_tests()
    names = {c.name for c in RC.CASES}
    picked = {t.split("[", 1)[1][:-1] for t in chosen if "[" in t}
    assert picked <= names and len(picked) >= 60, len(picked)
    # the cases that go through LAPACK (eigenvalues, Riccati, solves) are all kept
    for name in ("design_unweighted_mode_on_the_axis", "closed_loop_sweep_to_1e4", "lqr_batch_A_nan",
                 "6a_speeds_high_to_low", "robustness_map_eigenvalue_problems", "damping_ratio_right"):
        assert name in picked, name
    left_out = names - picked
    assert left_out and all(n.startswith(NOT_NUMERIC_CASES) for n in left_out)
    for prefix in NOT_NUMERIC_CASES:     # every prefix leaves out a case (no stale entries)
        assert any(n.startswith(prefix) for n in left_out), prefix
    for target in chosen:
        assert (ROOT / target.split("::")[0]).is_file(), target


@pytest.mark.slow
@pytest.mark.parametrize("kernel", list(KERNELS))
def test_the_numeric_tests_pass_under_each_openblas_kernel(kernel):
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"OpenBLAS's x86 kernel families cannot be forced on {platform.machine()}")
    if kernel not in _runnable():
        pytest.skip(f"{kernel} kernels are not run on this CPU (it lacks "
                    f"{' '.join(sorted(KERNELS[kernel][1] - _cpu_flags())) or 'nothing: three others run'})")
    run = subprocess.run(
        [sys.executable, "-c", CHILD, ",".join(sorted(KERNELS[kernel][0])), *_numeric_tests()],
        env=_environment(kernel), cwd=ROOT, capture_output=True, text=True, timeout=TIME_LIMIT)
    first = run.stdout.splitlines()[:1]
    taken = set(first[0].split(":", 1)[1].split()) if first and first[0].startswith("OpenBLAS") else set()
    assert taken and taken <= KERNELS[kernel][0], \
        f"OPENBLAS_CORETYPE={kernel} gave {taken or 'no OpenBLAS'}: {run.stderr[-2000:]}"
    tail = "\n".join(run.stdout.splitlines()[-30:])
    assert run.returncode == 0, f"under OPENBLAS_CORETYPE={kernel}:\n{tail}\n{run.stderr[-2000:]}"
    assert " passed" in tail and " deselected" not in tail, tail
