"""nbgrader's preprocessors get the finished job through nbgrader's own resources, not a global."""

from __future__ import annotations

import copy
import types

import nbformat
import pytest

from labkit.instructor import InstructorError, gradebook


def test_the_job_rides_in_the_resources_through_nbconverts_deep_copy():
    job = types.SimpleNamespace(runs={}, verdicts={})
    resources = {"nbgrader": {"student": "ann"}, gradebook.JOB: gradebook.JobHandle("ann", job)}
    copied = copy.deepcopy(resources)                 # what nbconvert does before preprocessing
    assert gradebook.job_of(copied, "ann") is job
    assert not hasattr(gradebook, "_PENDING")


def test_the_autograde_puts_the_job_into_every_notebooks_resources(tmp_path):
    from nbgrader.coursedir import CourseDirectory

    coursedir = CourseDirectory(root=str(tmp_path))
    app = gradebook._trusted_autograde()(coursedir=coursedir)
    app.job = gradebook.JobHandle("ann", object())
    path = tmp_path / "submitted" / "ann" / gradebook.ASSIGNMENT / "01-a.ipynb"
    resources = app.init_single_notebook_resources(str(path))
    assert resources["nbgrader"]["student"] == "ann" and resources[gradebook.JOB] is app.job


@pytest.mark.parametrize("resources", [{}, {gradebook.JOB: gradebook.JobHandle("bob", object())}],
                         ids=["no job", "another student's"])
def test_a_preprocessor_without_its_students_job_says_where_it_may_run(resources):
    nb = nbformat.v4.new_notebook()
    resources = {**resources, "nbgrader": {"student": "ann", "notebook": "01-a"}}
    with pytest.raises(InstructorError, match=r"no finished sandbox run of 'ann'.*labkit's grader"):
        gradebook.ReplaySandboxRun().preprocess(nb, resources)
