"""`virtual-lab study`: bad input exits 2 with one line and writes nothing."""

import pytest

from virtual_lab.cli import main


@pytest.mark.parametrize("argv", [
    ["study", "nonsense"],
    ["study", "factorial", "--executor", "threads"],
    ["study", "factorial", "--samples", "10"],
    ["study", "instrument-error", "--samples", "0"],
    ["study", "factorial", "--executor", "serial", "--scheduler", "tcp://127.0.0.1:8786"],
    ["study", "factorial", "--seed", "-1"],
    ["study", "factorial", "--repeats", "2"],
    ["study", "speed-error", "--dem", "--repeats", "0"],
])
def test_bad_study_input_exits_2(argv, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert not out.exists()
