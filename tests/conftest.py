"""The suite runs the compiled kernels: with numba imported, ``virtual_lab._numba`` never runs a job
interpreted in ``auto`` mode (tests/unit/specimen/test_interpreted.py compares both modes).

The command-line runs the tests start as processes use numba's JIT too: ``VIRTUAL_LAB_AOT=off``
(inherited by them), so that no test waits for the ahead-of-time build of the rig's kernels;
tests/unit/test_aot.py builds and checks that module itself."""

import os

import numba  # noqa: F401

os.environ["VIRTUAL_LAB_AOT"] = "off"
# the run command writes its report in process (no forked helper) in the tests' processes;
# tests/unit/test_report_worker.py checks the helper against it
os.environ["VIRTUAL_LAB_REPORT_WORKER"] = "off"

# hypothesis draws the same examples in every run (derandomize: a seed from each test's name), so
# that the suite is deterministic like everything else; HYPOTHESIS_PROFILE=explore searches afresh
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("deterministic", derandomize=True, database=None)
_hypothesis_settings.register_profile("explore", derandomize=False)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
