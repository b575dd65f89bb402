"""The suite runs the compiled kernels: with numba imported, ``virtual_lab._numba`` never runs a job
interpreted in ``auto`` mode (tests/unit/specimen/test_interpreted.py compares both modes)."""

import numba  # noqa: F401
