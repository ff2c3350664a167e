"""The numeric tests again under other CPUs' rounding: OpenBLAS kernel families forced one by one.

numpy's and scipy's wheels carry OpenBLAS built for many CPUs (DYNAMIC_ARCH): the BLAS/LAPACK
kernels are picked at run time for the processor, so the last digits of eigenvalues, solves and
Riccati gains differ from one machine to the next.  A test that compares floats digit for digit,
or counts iterations, passes on the machine it was written on and fails on the next one (it did:
AVX-512 machines, where OpenBLAS picks its SkylakeX kernels).  ``OPENBLAS_CORETYPE`` forces a
kernel family, so one machine can reproduce the rounding of others: this test runs the numeric
test files in a child pytest under each family of :data:`KERNELS` that the CPU can execute, after
checking (threadpoolctl) that OpenBLAS really took the forced kernel.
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
    "tests/test_reliability.py",
]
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


def test_three_kernel_families_run_on_this_cpu():
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"OpenBLAS's x86 kernel families cannot be forced on {platform.machine()}")
    assert len(_runnable()) >= 3, (_runnable(), sorted(_cpu_flags())[:20])


@pytest.mark.slow
@pytest.mark.parametrize("kernel", list(KERNELS))
def test_the_numeric_tests_pass_under_each_openblas_kernel(kernel):
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"OpenBLAS's x86 kernel families cannot be forced on {platform.machine()}")
    if kernel not in _runnable():
        pytest.skip(f"{kernel} kernels are not run on this CPU (it lacks "
                    f"{' '.join(sorted(KERNELS[kernel][1] - _cpu_flags())) or 'nothing: three others run'})")
    env = _environment(kernel)
    probe = subprocess.run(
        [sys.executable, "-c", "import numpy, scipy.linalg, threadpoolctl; "
         "print(' '.join(sorted({i.get('architecture') or '?' for i in threadpoolctl.threadpool_info() "
         "if i.get('internal_api') == 'openblas'})))"],
        env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    taken = set(probe.stdout.split())
    assert taken and taken <= KERNELS[kernel][0], f"OPENBLAS_CORETYPE={kernel} gave {taken}"
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-o", "addopts=-ra", "-p", "no:cacheprovider", *NUMERIC],
        env=env, cwd=ROOT, capture_output=True, text=True, timeout=TIME_LIMIT)
    tail = "\n".join(run.stdout.splitlines()[-30:])
    assert run.returncode == 0, f"under OPENBLAS_CORETYPE={kernel}:\n{tail}\n{run.stderr[-2000:]}"
