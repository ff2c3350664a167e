"""Top-level pytest configuration: the test command must not depend on the caller's environment.

``MPLBACKEND`` set by the caller (CI set-ups often export ``MPLBACKEND=Agg``) reaches every
kernel nbval starts; under ``Agg`` a figure cell displays nothing, and nbval then reports
"Missing output fields from running code: {'text/plain'}" for every figure of the notebooks.
The kernels inherit this process's environment, so the variable is removed here, before any
test or kernel starts: ``python -m pytest`` gives the same result whatever ``MPLBACKEND`` the
caller has.  (The notebooks also select ``%matplotlib inline`` themselves, for JupyterLab
users with the variable set.)  Tests that need a non-interactive backend in this process
select one themselves (``matplotlib.use("Agg")``).

For the same reason ``LABKIT_VARIANTS_SEED`` (an instructor previewing a student's parameter
variant, see ``labkit.variants``) is removed: the committed notebooks hold Table 1's outputs.
Tests that need a variant set it themselves.
"""

import os

os.environ.pop("MPLBACKEND", None)
os.environ.pop("LABKIT_VARIANTS_SEED", None)


# ---------------------------------------------------------------------------------------------
# parallel runs (pytest-xdist), the quick run, and what tests print

import pytest  # noqa: E402

#: tests that share the notebook folder with nbval: tests/test_environment.py runs notebook 01
#: under nbval too, and 01 writes notebooks/car_trailer_equations.json, which nbval's 02 reads
_NOTEBOOK_GROUP = {"tests/test_environment.py"}
#: the longest work units start first, longest first, so that the two workers finish at about
#: the same time (seconds in the last fresh-clone CI run, two workers on 2 cores: test_grade 901
#: for its graded class and 66 for its resume test, test_browser 207, test_course_variants 199,
#: the three OpenBLAS kernel runs of test_blas_kernels 154, 143 and 137, test_install 162,
#: test_full_disk 76, the notebooks 59 with test_environment; everything else under 60)
_LONGEST_FIRST = ("tests/test_grade.py", "tests/test_browser.py", "tests/test_course_variants.py",
                  "tests/test_blas_kernels.py", "tests/test_install.py",
                  "notebooks", "tests/test_student_walk.py", "tests/test_release.py",
                  "tests/test_full_disk.py")
#: files whose tests are each a work unit of their own: test_blas_kernels runs one child pytest
#: per OpenBLAS kernel family, 1-3 minutes each; as one unit they would run one after another
_ONE_UNIT_PER_TEST = {"tests/test_blas_kernels.py"}
#: single tests that are a work unit of their own, so that the other worker can take them while
#: their file's long unit runs: test_grade's resume test does not use the graded class (a
#: session fixture, which must stay in one worker: both workers would grade the class otherwise)
_OWN_UNIT = {"tests/test_grade.py::"
             "test_a_run_killed_halfway_leaves_a_consistent_gradebook_and_the_next_run_resumes"}


def _group(item: pytest.Item) -> str:
    path = item.nodeid.split("::")[0]
    if path.endswith(".ipynb") or path in _NOTEBOOK_GROUP:
        return "notebooks"
    if path in _ONE_UNIT_PER_TEST or item.nodeid in _OWN_UNIT:
        return item.nodeid
    return path


def _rank(item: pytest.Item, rank: dict[str, int]) -> int:
    group = _group(item)
    return rank.get(group if group == "notebooks" else item.nodeid.split("::")[0], len(rank))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """One xdist work unit per test file (per test for :data:`_ONE_UNIT_PER_TEST`) and one for all
    the notebooks (``--dist loadgroup``):
    nbval runs the notebooks in order in one worker, since 02 reads what 01 writes and 03–05 what
    02 writes.  An xdist worker also puts the
    longest units first (its order is the scheduler's queue; without xdist the order stays as
    collected).  The notebooks and the browser test are ``slow`` (left out of the quick run,
    ``-m "not slow"``)."""
    for item in items:
        group = _group(item)
        item.add_marker(pytest.mark.xdist_group(group))
        if group == "notebooks" or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.slow)
    if hasattr(config, "workerinput"):
        rank = {name: k for k, name in enumerate(_LONGEST_FIRST)}
        items.sort(key=lambda item: _rank(item, rank))   # stable: order kept


_NOTEBOOK_SECONDS: dict[str, float] = {}
_PRINTED: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Collects, in the process that prints (under xdist the controller, which receives every
    worker's reports): the seconds of each notebook under nbval, and the text tests hand over
    with ``record_property("printed", text)`` (a worker's own output is not shown)."""
    path = report.nodeid.split("::")[0]
    if path.endswith(".ipynb"):   # the first cell's setup starts the kernel: it counts
        _NOTEBOOK_SECONDS[path] = _NOTEBOOK_SECONDS.get(path, 0.0) + report.duration
    if report.when == "call":
        _PRINTED.extend((report.nodeid, str(value)) for name, value in report.user_properties
                        if name == "printed")


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    for nodeid, text in _PRINTED:
        terminalreporter.write_sep("=", nodeid)
        terminalreporter.write_line(text)
    if _NOTEBOOK_SECONDS:
        terminalreporter.write_sep("=", "notebooks under nbval: seconds each (kernel start included)")
        for path, seconds in sorted(_NOTEBOOK_SECONDS.items()):
            terminalreporter.write_line(f"{seconds:8.2f}s  {path}")
        terminalreporter.write_line(f"{sum(_NOTEBOOK_SECONDS.values()):8.2f}s  all notebooks")
