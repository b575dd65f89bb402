"""``virtual-lab report RUN [--out DIR] [--units us|si]`` in process (``virtual_lab.cli.main``)."""

from __future__ import annotations

import pytest

from virtual_lab.cli import main


def test_report_rebuilds_the_page_from_the_run_file(runs, tmp_path, capsys):
    assert main(["report", str(runs["stepdown"]), "--out", str(tmp_path / "r"), "--units", "si"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["repetition", "σ3", "[kPa]"] and "resilient modulus M_r [MPa]" in out[0]
    files = [p for p in (tmp_path / "r").rglob("*") if p.is_file()]
    assert len(out) == 1 + 3 + 1  # the header, one line per recorded cycle, where the report is
    assert out[-1] == f"report: {tmp_path / 'r' / 'index.html'} ({len(files)} files)"


def test_report_defaults_to_the_folder_next_to_the_run_file(runs, tmp_path, capsys):
    import shutil

    run = tmp_path / "copy.h5"
    shutil.copyfile(runs["factorial"], run)
    assert main(["report", str(run)]) == 0
    assert (tmp_path / "copy-report" / "index.html").is_file()
    assert capsys.readouterr().out.splitlines()[-1].startswith(f"report: {tmp_path / 'copy-report' / 'index.html'}")


@pytest.mark.parametrize("argv, field", [(["report", "nosuch.h5"], "FILE"), (["report", "x.h5", "--units", "cgs"], None)])
def test_bad_input_gives_one_line_and_status_2(argv, field, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("virtual-lab: error:")
    if field:
        assert field in err[0]
