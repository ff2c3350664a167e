"""The instructor reference, kept where the tests have always imported it from.

The reference itself is :mod:`labkit.instructor.reference` (left out of the student release and
the sandbox like the rest of ``labkit/instructor``); ``from tests import reference`` gives that
same module object, so a test and the grader never hold two copies of it.
"""

import sys

from labkit.instructor import reference as _reference

sys.modules[__name__] = _reference
