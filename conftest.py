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
#: the same time (seconds of one serial run on the shared 2-core machine at a load of 4-6:
#: test_grade about 800 with its graded class, test_browser 350, test_install 300, the notebooks
#: 250 with test_environment, test_student_walk 200, test_release 100, everything else under 60)
_LONGEST_FIRST = ("tests/test_grade.py", "tests/test_browser.py", "tests/test_blas_kernels.py",
                  "tests/test_install.py",
                  "notebooks", "tests/test_student_walk.py", "tests/test_release.py")


def _group(item: pytest.Item) -> str:
    path = item.nodeid.split("::")[0]
    if path.endswith(".ipynb") or path in _NOTEBOOK_GROUP:
        return "notebooks"
    return path


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """One xdist work unit per test file and one for all the notebooks (``--dist loadgroup``):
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
        items.sort(key=lambda item: rank.get(_group(item), len(rank)))   # stable: order kept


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
