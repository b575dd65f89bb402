"""The ``virtual-lab contact`` command, end to end.

Closed forms in the report's units (psi, in, lb give in and in·lb directly):
Hertz contact radius and approach, report 99-1 Eq 2.1–2.2: a = [3(1 − ν²) N r / 4E]^{1/3},
α = 2a²/r; Mindlin–Deresiewicz energy per cycle ±T* at constant N, Johnson (1985) Eq 7.59 for
two identical spheres (DESIGN.md "Physics notes"): W = 9(2 − ν) f² N² / (5 G a) ·
[1 − (1 − x)^{5/3} − (5x/6)(1 + (1 − x)^{2/3})], x = T*/fN.
Conversion factors: NIST SP 811 (2008) Appendix B.
"""

import json
import math
import subprocess
import sys

import pytest

# the in-process runners of the command line, shared with the ``curve`` tests
from test_cli_curve import run, run_json

IN = 0.0254  # [m]
LBF = 4.4482216152605  # [N]
PSI = LBF / IN**2  # [Pa]
E, NU, F, R = 10e6, 0.2, 0.3, 0.1  # psi, -, -, in
# The closed forms and the library's exact Mindlin–Deresiewicz path agree to rounding (cube
# roots, expm1/log1p forms: ~1e-15 relative); 1e-9 allows for a difference of a few ulps in
# the loop energy, a difference of nearly equal numbers.
RTOL = 1e-9
BASE = ["contact", "--modulus", str(E), "--poisson", str(NU), "--friction", str(F), "--radius", str(R)]
KEYS = {"N", "T", "alpha", "delta", "stick_radius", "state", "dissipated"}


def hertz(N):
    a = (3 * (1 - NU**2) * N * R / (4 * E)) ** (1 / 3)
    return a, 2 * a * a / R


def test_json_rows_and_closed_forms(capsys):
    res = run_json([*BASE, "--path", "10:0,10:2,10:-2,10:2,10:4,0:0"], capsys)
    assert set(res) >= {"tangential", "units", "parameters", "rows"}
    assert res["units"] == {"force": "lb", "length": "in", "energy": "in*lb"}
    assert res["parameters"] == {"modulus": pytest.approx(E), "poisson": NU, "friction": F, "radius": pytest.approx(R)}
    rows = res["rows"]
    assert len(rows) == 6
    for r in rows:
        assert KEYS <= set(r)
        assert all(math.isfinite(r[k]) for k in KEYS - {"state"})
    a, alpha = hertz(10.0)
    assert rows[0]["alpha"] == pytest.approx(alpha, rel=RTOL)
    assert rows[0]["stick_radius"] == pytest.approx(a, rel=RTOL)
    assert rows[0]["state"] == "stick" and rows[0]["delta"] == 0.0
    assert [r["state"] for r in rows[1:]] == ["slip", "slip", "slip", "sliding", "open"]
    assert rows[4]["T"] == pytest.approx(F * 10.0)  # capped at fN while sliding
    assert rows[5]["N"] == 0.0 and rows[5]["alpha"] == 0.0
    d = [r["dissipated"] for r in rows]
    assert d == sorted(d) and d[0] == 0.0  # energy dissipated never decreases
    G = E / (2 * (1 + NU))
    x = 2.0 / (F * 10.0)
    W = 9 * (2 - NU) * F**2 * 10.0**2 / (5 * G * a) * (1 - (1 - x) ** (5 / 3) - 5 * x / 6 * (1 + (1 - x) ** (2 / 3)))
    assert d[3] - d[1] == pytest.approx(W, rel=RTOL)  # one cycle +2 -> -2 -> +2 lb


def test_no_slip_law(capsys):
    res = run_json([*BASE, "--path", "10:0,10:2", "--tangential", "no-slip"], capsys)
    assert res["tangential"] == "no-slip"
    assert [r["state"] for r in res["rows"]] == ["stick", "stick"]
    assert [r["dissipated"] for r in res["rows"]] == [0.0, 0.0]


def test_si_and_quantities_agree_with_us(capsys):
    us = run_json([*BASE, "--path", "10:0,10:2,5:1"], capsys)
    si = run_json(["contact", "--units", "si", "--modulus", repr(E * PSI), "--poisson", str(NU),
                   "--friction", str(F), "--radius", repr(R * IN),
                   "--path", f"{10 * LBF!r}:0,{10 * LBF!r}:{2 * LBF!r},{5 * LBF!r}:{LBF!r}"], capsys)
    mixed = run_json([*BASE[:-2], "--radius", "2.54 mm", "--path", "44.482216152605 N:0,10 lbf:2,5 lb:4.4482216152605 N"],
                     capsys)
    assert si["units"] == {"force": "N", "length": "m", "energy": "J"}
    factors = {"N": LBF, "T": LBF, "alpha": IN, "delta": IN, "slide": IN, "stick_radius": IN, "dissipated": IN * LBF}
    for a, b, c in zip(us["rows"], si["rows"], mixed["rows"]):
        assert a["state"] == b["state"] == c["state"]
        for key, fac in factors.items():
            assert b[key] == pytest.approx(a[key] * fac, rel=RTOL, abs=1e-30)
            assert c[key] == pytest.approx(a[key], rel=RTOL, abs=1e-30)


def test_table_and_csv_show_units(capsys):
    rc, out, _ = run([*BASE, "--path", "10:0,10:2"], capsys)
    assert rc == 0
    header = next(line for line in out.splitlines() if "alpha" in line)
    for h in ("N [lb]", "T [lb]", "alpha [in]", "delta [in]", "stick_radius [in]", "state", "dissipated [in*lb]"):
        assert h in header
    rc, out, _ = run([*BASE, "--path", "10:0,10:2", "--format", "csv", "--units", "si"], capsys)
    lines = out.splitlines()
    assert lines[0] == "N [N],T [N],alpha [m],delta [m],slide [m],stick_radius [m],state,dissipated [J]"
    assert len(lines) == 3


BAD_CONTACT = [
    (["--modulus", "0"], "--modulus"),
    (["--modulus", "-1e7"], "--modulus"),
    (["--poisson", "0.5"], "--poisson"),
    (["--friction", "-1"], "--friction"),
    (["--radius", "0"], "--radius"),
    (["--radius", "1 psi"], "--radius"),
    (["--path", "10"], "--path"),
    (["--path", "10:"], "--path"),
    (["--path", "10:0,,10:1"], "--path"),
    (["--path", "10:0:1"], "--path"),
    (["--path", "a:b"], "--path"),
    (["--path", "10 in:0"], "--path"),
    (["--path", "nan:0"], "--path"),
    (["--tangential", "coulomb"], "--tangential"),
    (["--units", "imperial"], "--units"),
]


@pytest.mark.parametrize("changes, option", BAD_CONTACT, ids=[" ".join(c) for c, _ in BAD_CONTACT])
def test_bad_input_one_line_exit_2(changes, option, capsys):
    argv = [*BASE, "--path", "10:0"]
    for opt, val in zip(changes[::2], changes[1::2]):
        if opt in argv:
            argv[argv.index(opt) + 1] = val
        else:
            argv += [opt, val]
    rc, out, err = run(argv, capsys)
    assert rc == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("virtual-lab: error: ") and option in lines[0]
    assert "Traceback" not in err


def test_subprocess():
    done = subprocess.run([sys.executable, "-m", "virtual_lab", *BASE, "--path", "10:0,10:2", "--format", "json"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert [r["state"] for r in json.loads(done.stdout)["rows"]] == ["stick", "slip"]
    bad = subprocess.run([sys.executable, "-m", "virtual_lab", *BASE, "--path", "10;0"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1 and "--path" in bad.stderr
