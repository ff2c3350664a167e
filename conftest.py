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
