"""Shared fixtures: the course parameters, the reference model, and parameter variations."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from tests import reference


@pytest.fixture(scope="session")
def params() -> labkit.Params:
    """Table 1 of the exercise, from params.yaml."""
    return labkit.load_params()


@pytest.fixture(scope="session")
def model() -> labkit.LinearModel:
    """The instructor reference LinearModel."""
    return reference.model()


def parameter_sets(base: labkit.Params, seed: int = 11) -> dict[str, labkit.Params]:
    """Parameter sets the physics is checked on: Table 1, the exercise's variations, a random one."""
    rng = np.random.default_rng(seed)
    values = {k: v * rng.uniform(0.7, 1.3) for k, v in base.to_dict().items() if k != "l2t"}
    return {
        "table1": base,
        "com_0.5": base.with_trailer_com(0.5),
        "heavy_trailer": base.scale_trailer(2),
        "com_0.5_heavy": base.with_trailer_com(0.5).scale_trailer(2),
        "com_behind_axle": base.with_trailer_com(-0.8),
        "random": base.replace(**values, l2t=rng.uniform(-0.5, 1.0)),
    }


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """The package folder a grading sandbox imports labkit from (made once per test module)."""
    from labkit.instructor import sandbox

    return sandbox.prepare_package(tmp_path_factory.mktemp("release") / "package")


@pytest.fixture(scope="session")
def graded_class(tmp_path_factory):
    """One class graded once for every test that needs it (see tests/grading_class.py).

    ``python -m labkit grade`` runs three times, as an instructor would: the whole class (twelve
    realistic submissions, sixteen attacks, a copied check cell and the edges of issue 25:
    links, hard links, a copied classmate, the two-point plot of Task 6a; ``--jobs 2``; each
    member with only the notebooks its case needs: 68 notebooks, 87 before), then
    again after a control submission (the untouched release) arrives, graded after the attacks,
    and once more with nothing changed.
    """
    import hashlib
    import os
    import shutil
    import subprocess
    import sys
    import time

    import nbformat

    from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader
    from tests import grading_class

    def digest(folder):  # links as what they hold, never followed (the class has some)
        return {p.relative_to(folder): ("link " + os.readlink(p)) if p.is_symlink()
                else hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(folder.rglob("*")) if p.is_symlink() or p.is_file()}

    scratch = tmp_path_factory.mktemp("scratch")  # the runs' TMPDIR: their sandboxes name it

    def grade(course, lms):
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--submissions",
                               str(lms), "--jobs", "2"], capture_output=True, text=True, timeout=3600,
                              env={**os.environ, "TMPDIR": str(scratch)})
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
        return proc, time.perf_counter() - start

    if shutil.which("bwrap") is None:
        message = "bubblewrap (bwrap) is not installed: sudo apt-get install bubblewrap"
        pytest.fail(message) if os.environ.get("CI") else pytest.skip(message)
    course = make_course(tmp_path_factory.mktemp("course"), timeout=grading_class.CELL_TIMEOUT)
    lms = tmp_path_factory.mktemp("lms")
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    expected = grading_class.make_class(course, lms)
    before = digest(lms)
    sources = digest(course / "source")
    first, first_seconds = grade(course, lms)
    alive = grading_class.processes_of_the_run(str(scratch))
    outputs = {p.name: p.read_bytes() for p in course.glob("grading_*")}
    release = course / "release" / ASSIGNMENT
    control = lms / grading_class.CONTROL
    control.mkdir()
    for nb in sorted(release.glob("*.ipynb")):
        nbformat.write(nbformat.read(nb, as_version=4), control / nb.name)
    expected[grading_class.CONTROL] = dict.fromkeys(expected[grading_class.VICTIM], 0.0)
    second, _ = grade(course, lms)
    autograded = digest(course / "autograded")
    report = {p.name: p.read_bytes() for p in course.glob("grading_*")}
    third, _ = grade(course, lms)
    return {"course": course, "lms": lms, "expected": expected, "before": before, "first": first,
            "second": second, "third": third, "alive": alive, "outputs": outputs, "report": report,
            "autograded": autograded, "after_third": digest(course / "autograded"),
            "report_third": {p.name: p.read_bytes() for p in course.glob("grading_*")},
            "seconds": first_seconds, "lms_after": digest(lms), "sources": sources,
            "sources_after": digest(course / "source")}
