"""Fixtures of the report tests: one small run of each kind of test (session-wide)."""

from __future__ import annotations

import pytest
from report_runs import make_run


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """kind -> run file of the small protocols of ``report_runs`` (made once)."""
    folder = tmp_path_factory.mktemp("report_runs")
    return {kind: make_run(folder, kind) for kind in ("repetitive", "stepdown", "t307", "factorial")}
