"""The ``virtual-lab curve`` and ``demo`` commands, end to end.

Most cases call ``virtual_lab.cli.main`` in-process (fast); a few run ``python -m virtual_lab``
in a subprocess to check the real entry point, exit status and stderr.

Conversion factors: NIST SP 811 (2008) Appendix B, 1 psi = 6894.757293168 Pa.
Collapse of the loose planar array under triaxial compression: each contact at 45° carries
N ∝ σ1 + σ3 and T ∝ σ1 − σ3 (report 99-1 Eq 3.3–3.4 with the OCR signs corrected, DESIGN.md
"Physics notes"), so |T| = fN at σ1/σ3 = (1 + f)/(1 − f) in both formulations.
"""

import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from virtual_lab.cli import main

PSI = 6894.757293168  # [Pa]
# Strains of two runs that differ only in how the same SI inputs were written (units, radius):
# the Newton solve of the consistent formulation stops at a relative residual of 1e-12, so
# the strains agree to ~1e-12; 1e-9 leaves room for that and nothing else.
RTOL_SAME = 1e-9

BASE = ["curve", "--array", "loose-planar", "--formulation", "consistent", "--test", "triaxial",
        "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2", "--sigma3", "10"]


def run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def run_json(argv, capsys):
    rc, out, err = run([*argv, "--format", "json"], capsys)
    assert rc == 0, err
    return json.loads(out)


def eps(res):
    return [(r["eps1"], r["eps3"]) for r in res["rows"]]


def assert_same_strains(a, b):
    assert [r["state"] for r in a["rows"]] == [r["state"] for r in b["rows"]]
    for (a1, a3), (b1, b3) in zip(eps(a), eps(b)):
        if a1 is None:
            assert b1 is None and a3 is None and b3 is None
        else:
            assert b1 == pytest.approx(a1, rel=RTOL_SAME)
            assert b3 == pytest.approx(a3, rel=RTOL_SAME, abs=1e-18)


@pytest.mark.parametrize("formulation", ["published", "consistent"])
def test_json_beyond_collapse(formulation, capsys):
    f, s3 = 0.2, 10.0
    argv = [*BASE, "--to", "8", "--steps", "8"]
    argv[argv.index("consistent")] = formulation
    res = run_json(argv, capsys)
    assert set(res) >= {"array", "formulation", "tangential", "test", "units", "parameters", "rows", "events"}
    assert (res["array"], res["formulation"], res["tangential"], res["test"]) == \
        ("loose-planar", formulation, "mindlin-deresiewicz", "triaxial")
    assert res["units"] == {"stress": "psi", "length": "in", "strain": "in/in"}
    p = res["parameters"]
    assert p["modulus"] == pytest.approx(10e6) and p["radius"] == pytest.approx(0.1)  # default radius 0.1 in
    assert p["sigma3"] == pytest.approx(10.0) and (p["poisson"], p["friction"]) == (0.2, 0.2)
    rows = res["rows"]
    assert [r["dsigma1"] for r in rows] == pytest.approx([1, 2, 3, 4, 5, 6, 7, 8])
    states = [r["state"] for r in rows]
    assert set(states) <= {"elastic", "slipping", "sliding", "failed"}
    assert "failed" in states and states[0] != "failed"
    for r in rows:
        assert {"dsigma1", "sigma1", "sigma3", "eps1", "eps3", "state"} <= set(r)
        if r["state"] == "failed":
            assert r["eps1"] is None and r["eps3"] is None
        else:
            assert math.isfinite(r["eps1"]) and math.isfinite(r["eps3"])
            assert r["eps1"] > 0  # compression positive
            assert r["sigma3"] == pytest.approx(s3) and r["sigma1"] == pytest.approx(s3 + r["dsigma1"])
    strains = [r["eps1"] for r in rows if r["eps1"] is not None]
    assert strains == sorted(strains)
    kinds = [e["kind"] for e in res["events"]]
    assert "collapse" in kinds
    for e in res["events"]:
        assert "kind" in e and "sigma1" in e and math.isfinite(e["sigma1"])
    collapse = next(e for e in res["events"] if e["kind"] == "collapse")
    # located by 14 halvings of a 1 psi step: within 1/16384 psi of the closed form
    assert collapse["sigma1"] == pytest.approx(s3 * (1 + f) / (1 - f), abs=2e-4)
    assert collapse["sigma3"] == pytest.approx(s3)


def test_si_in_pascals_equals_us_in_psi(capsys):
    us = run_json([*BASE, "--to", "8", "--steps", "4"], capsys)
    si = run_json([*BASE[:BASE.index("--modulus")], "--modulus", repr(10e6 * PSI), "--poisson", "0.2",
                   "--friction", "0.2", "--sigma3", repr(10 * PSI), "--radius", repr(0.1 * 0.0254),
                   "--to", repr(8 * PSI), "--steps", "4", "--units", "si"], capsys)
    assert si["units"] == {"stress": "Pa", "length": "m", "strain": "m/m"}
    assert si["parameters"]["sigma3"] == pytest.approx(10 * PSI, rel=1e-12)
    assert_same_strains(us, si)
    for a, b in zip(us["rows"], si["rows"]):
        assert b["sigma1"] == pytest.approx(a["sigma1"] * PSI, rel=1e-12)
    for a, b in zip(us["events"], si["events"]):
        assert b["sigma1"] == pytest.approx(a["sigma1"] * PSI, rel=RTOL_SAME)


def test_psi_and_kpa_quantities_agree(capsys):
    argv = [a for a in BASE]
    k = argv.index("--sigma3")
    a = run_json([*argv[:k], "--sigma3", "30 psi", "--dsigma1", "2,4 psi,6"], capsys)
    b = run_json([*argv[:k], "--sigma3", "206.842718795 kPa", "--dsigma1", "13.789514586 kPa,4,6 psi"], capsys)
    assert b["parameters"]["sigma3"] == pytest.approx(30.0, rel=1e-11)
    assert_same_strains(a, b)


def test_strains_do_not_depend_on_radius(capsys):
    # the --help claim: alpha/r and delta/r are functions of sigma/E only (Eq 2.1-2.4)
    for array in ("loose-3d", "dense-planar"):
        argv = [*BASE, "--to", "6", "--steps", "3"]
        argv[argv.index("loose-planar")] = array
        a = run_json(argv, capsys)
        b = run_json([*argv, "--radius", "1.7"], capsys)
        assert b["parameters"]["radius"] == pytest.approx(1.7)
        assert_same_strains(a, b)


def test_to_steps_equals_the_listed_increments(capsys):
    a = run_json([*BASE, "--to", "4", "--steps", "4"], capsys)
    b = run_json([*BASE, "--dsigma1", "1,2,3,4"], capsys)
    assert a["rows"] == b["rows"]


@pytest.mark.parametrize("test, extra", [("one-dimensional", []), ("proportional", ["--ratio", "0.5"])])
def test_other_tests(test, extra, capsys):
    argv = [*BASE, "--to", "6", "--steps", "3", *extra]
    argv[argv.index("triaxial")] = test
    res = run_json(argv, capsys)
    assert res["test"] == test
    for r in res["rows"]:
        assert math.isfinite(r["eps1"]) and r["state"] != "failed"
        if test == "one-dimensional":
            assert r["eps3"] == 0.0
        else:
            assert r["sigma3"] == pytest.approx(10.0 + 0.5 * r["dsigma1"])
    if extra:
        assert res["parameters"]["ratio"] == 0.5


def test_table_and_csv_show_units(capsys):
    rc, out, _ = run([*BASE, "--to", "8", "--steps", "8"], capsys)
    assert rc == 0
    lines = out.splitlines()
    header = next(line for line in lines if "dsigma1" in line)
    for h in ("dsigma1 [psi]", "sigma1 [psi]", "sigma3 [psi]", "eps1 [in/in]", "eps3 [in/in]", "state"):
        assert h in header
    assert "E = 1e+07 psi" in out and "r = 0.1 in" in out
    assert "collapse" in out and "failed" in out
    rc, out, _ = run([*BASE, "--to", "8 psi", "--steps", "8", "--format", "csv", "--units", "si",
                      "--modulus", "6.9e10", "--sigma3", "68947"], capsys)  # bare numbers in Pa
    assert rc == 0
    lines = out.splitlines()
    assert lines[0] == "dsigma1 [Pa],sigma1 [Pa],sigma3 [Pa],eps1 [m/m],eps3 [m/m],state"
    assert len(lines) == 9
    assert lines[-1].endswith(",,,failed")


BAD_CURVE = [
    (["--modulus", "0"], "--modulus"),
    (["--modulus", "-5 psi"], "--modulus"),
    (["--poisson", "0.5"], "--poisson"),
    (["--poisson", "-0.1"], "--poisson"),
    (["--friction", "-0.1"], "--friction"),
    (["--radius", "0"], "--radius"),
    (["--sigma3", "-10"], "--sigma3"),
    (["--sigma3", "30 in"], "--sigma3"),
    (["--sigma3", "thirty"], "--sigma3"),
    (["--modulus", "10e6 m"], "--modulus"),
    (["--array", "hexagonal"], "--array"),
    (["--formulation", "exact"], "--formulation"),
    (["--test", "shear"], "--test"),
    (["--tangential", "coulomb"], "--tangential"),
    (["--units", "cgs"], "--units"),
    (["--dsigma1", "1,,2"], "--dsigma1"),
    (["--dsigma1", "1;2"], "--dsigma1"),
    (["--dsigma1", "1,x psi"], "--dsigma1"),
    (["--to", "5", "--steps", "0"], "--steps"),
    (["--to", "5", "--steps", "-3"], "--steps"),
    (["--to", "5"], "--steps"),
    (["--to", "0", "--steps", "3"], "--to"),
    (["--to", "5 in", "--steps", "3"], "--to"),
    (["--dsigma1", "1,2", "--steps", "3"], "--steps"),
    (["--test", "proportional"], "--ratio"),
    (["--test", "proportional", "--ratio", "-1"], "--ratio"),
    (["--ratio", "0.5"], "--ratio"),  # only with --test proportional
    (["--array", "fcc", "--formulation", "published"], "--formulation"),
    (["--tangential", "no-slip", "--formulation", "published"], "--tangential"),
]


def _with(argv, changes):
    argv = list(argv)
    for i in range(0, len(changes), 2):
        opt = changes[i]
        val = changes[i + 1] if i + 1 < len(changes) else None
        if opt in argv:
            argv[argv.index(opt) + 1] = val
        else:
            argv += [opt, val]
    return argv


@pytest.mark.parametrize("changes, option", BAD_CURVE, ids=[" ".join(c) for c, _ in BAD_CURVE])
def test_bad_input_one_line_exit_2(changes, option, capsys):
    argv = list(BASE)
    if not any(c in ("--to", "--dsigma1") for c in changes):
        argv += ["--dsigma1", "1,2"]
    rc, out, err = run(_with(argv, changes), capsys)
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("virtual-lab: error: ") and option in lines[0]
    assert "Traceback" not in err


def test_library_error_names_option_and_users_text(capsys):
    rc, _, err = run([*BASE, "--dsigma1", "1", "--modulus", "-5 psi"], capsys)
    assert rc == 2
    assert err == "virtual-lab: error: --modulus = '-5 psi' is invalid: allowed E > 0\n"


def test_help_states_default_radius(capsys):
    rc, out, _ = run(["curve", "--help"], capsys)
    assert rc == 0
    assert "0.1 in" in out and "do not depend on r" in " ".join(out.split())


def test_subprocess_json_and_bad_input():
    argv = [sys.executable, "-m", "virtual_lab", *BASE, "--to", "8", "--steps", "8", "--format", "json"]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    res = json.loads(done.stdout)
    assert any(r["state"] == "failed" and r["eps1"] is None for r in res["rows"])
    assert "NaN" not in done.stdout and "Infinity" not in done.stdout
    bad = subprocess.run([sys.executable, "-m", "virtual_lab", *BASE, "--dsigma1", "1,2", "--sigma3", "-1"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2
    assert bad.stdout == ""
    assert bad.stderr.splitlines() == ["virtual-lab: error: --sigma3 = '-1' is invalid: allowed a confining pressure >= 0"]


def test_demo_writes_table_and_plot(tmp_path, capsys):
    out_dir = tmp_path / "demo"
    rc, out, err = run(["demo", "--out", str(out_dir)], capsys)
    assert rc == 0, err
    assert "Loose planar array, one-dimensional compression" in out and "Loose 3D array, triaxial" in out
    assert "dsigma1 [psi]" in out and "eps1 [%]" in out
    assert sorted(p.name for p in out_dir.iterdir()) == ["curves.csv", "curves.png"]  # no temporary left
    assert (out_dir / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    csv_lines = (out_dir / "curves.csv").read_text().splitlines()
    assert csv_lines[0].startswith("array,test,formulation,E [psi],nu,f,r [in],sigma3_0 [psi],dsigma1 [psi]")
    assert len(csv_lines) == 1 + 2 * 4 * (60 + 80)
    # a file in the way of --out is bad input, not a traceback
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc, _, err = run(["demo", "--out", str(blocker / "x")], capsys)
    assert rc == 2 and err.startswith("virtual-lab: error: --out = ") and len(err.splitlines()) == 1


# --------------------------------------------------------------------------- README examples
README = Path(__file__).resolve().parents[2] / "README.md"


def readme_examples():
    """(command line, printed text) of each ``$ virtual-lab curve|contact`` console block."""
    text = README.read_text(encoding="utf-8")
    for block in re.findall(r"^```console\n(.*?)^```", text, re.S | re.M):
        command, _, output = block.replace("\\\n", " ").partition("\n")
        if command.startswith(("$ virtual-lab curve", "$ virtual-lab contact")):
            yield shlex.split(command[2:])[1:], output


EXAMPLES = list(readme_examples())


def test_readme_has_the_examples():
    assert [argv[0] for argv, _ in EXAMPLES] == ["curve", "contact"]


@pytest.mark.parametrize("argv, printed", EXAMPLES, ids=[argv[0] for argv, _ in EXAMPLES])
def test_readme_examples_print_what_the_readme_shows(argv, printed, capsys):
    # byte for byte (the command line is a thin layer over the API), except that a README line
    # ending in "; ..." shortens the printed line to what comes before
    rc, out, err = run(argv, capsys)
    assert rc == 0, err
    got, shown = out.splitlines(), printed.splitlines()
    assert len(got) == len(shown)
    for line, readme in zip(got, shown):
        if readme.endswith("; ..."):
            assert line.startswith(readme[:-3])
        else:
            assert line == readme
    assert out.endswith("\n")
