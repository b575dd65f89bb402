"""The bad-input campaign (issue 13): every command, every file kind, every kind of damage.

Each row of the table is one bad input to one command; every one must get a *clean* answer:

* exit status 2 and exactly one line on stderr, ``virtual-lab: error: ...``, that names what the
  user gave (the option, or the file, with its line where a line is to blame) and quotes no
  more than a short excerpt of it;
* no traceback (``main`` is called in-process, so any exception other than the handled ones
  fails the row);
* nothing half-written: no file appears or changes in the case's folder or next to the shared
  good inputs.

Damaged or incomplete records are the one exception to "exit status 2": a record whose damage
the reader can isolate (a trace whose checksum fails, a digitised channel missing) is read with
the damage flagged on its cycle, and missing readings (they are optional) are noted, as
docs/records.md promises, so there a clean answer is exit status 0 with the flag or note in the
output.

The table is built from the command options (each with the values that are wrong for it), the
file kinds (rig, protocol, calibration sheet, traces, readings, HDF5 record, compliance and
config files, packing) crossed with the kinds of damage, and a few cases found by hand.  A handful of rows run the real entry point in a subprocess.  docs/reliability.md
reports the counts (``python -m pytest tests/integration/test_bad_input_campaign.py -q``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pytest

from virtual_lab.cli import main
from virtual_lab.records import export_digitised, read_record

ROOT = Path(__file__).resolve().parents[2]
IDEAL = ROOT / "rigs" / "ideal.toml"
PREFIX = "virtual-lab: error: "
#: longest error line the campaign accepts (a value is quoted as an excerpt, never whole)
MAX_LINE = 1000
MEGABYTE_LINE = "x" * 1_000_000

MATERIAL = ("--modulus", "10e6", "--poisson", "0.2", "--friction", "0.3")
CURVE = ("curve", "--array", "fcc", "--formulation", "consistent", "--test", "triaxial", *MATERIAL,
         "--sigma3", "10", "--to", "5", "--steps", "2")
CONTACT = ("contact", *MATERIAL, "--radius", "0.1", "--path", "10:0,10:2")
RECORD = ("record", "--rig", "{rig}", "--array", "fcc", "--formulation", "consistent", *MATERIAL,
          "--sigma3", "10", "--deviator", "10", "--cycles", "1", "--out", "{case}/new.h5")
RUN = ("run", "{protocol}", "--rig", "{rig}", "--out", "{case}/run.h5", "--quiet")
PACKING = ("packing", "make", "--lattice", "fcc", *MATERIAL, "--sigma3", "10", "--out", "{case}/p.npz")
PROTOCOL_TEXT = "load deviator=10 cycles=1 record=last\n"


# ----------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class Case:
    """One bad input: ``argv`` with placeholders ({rig}, {protocol}, {record}, {sheet},
    {traces}, {readings}, {bad}: the damaged file, {case}: the case's own folder); ``names``:
    what the error line must contain; ``flag_ok``: a damaged record may be read with a flag."""

    id: str
    argv: tuple[str, ...]
    names: str
    damage: tuple[str, str] | None = None  # (file kind, damage kind): {bad} is made from them
    flag_ok: bool = False
    marks: tuple = field(default=())


def replaced(argv, option, value):
    """``argv`` with the value of ``option`` replaced (or the option added)."""
    argv = list(argv)
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    return tuple(argv)


def removed(argv, option):
    argv = list(argv)
    i = argv.index(option)
    return tuple(argv[:i] + argv[i + 2:])


#: values that are wrong for every number option, whatever its range
NOT_NUMBERS = {"unit only": "psi", "nan": "nan", "inf": "inf", "empty": "", "word": "abc",
               "overflow": "1e400", "list": "1,2", "long": "9" * 5000, "wrong dimension": "3 s"}


def value_cases(command, base, options):
    """Rows for each option of ``options`` (option -> {id: value} of the values wrong for it, on
    top of NOT_NUMBERS unless the option's dict says ``"*": False``)."""
    cases = []
    for option, extra in options.items():
        values = dict(extra)
        if values.pop("*", True):
            values = {**NOT_NUMBERS, **values}
        for vid, value in values.items():
            cases.append(Case(f"{command} {option} {vid}", replaced(base, option, value), option))
    return cases


STRESS = {"negative": "-1", "negative quantity": "-5 psi"}
POSITIVE = {"zero": "0", "negative": "-1"}
RATIO_LIKE = {"negative": "-0.1", "a stress": "1 psi"}

OPTION_CASES = (
    value_cases("curve", CURVE, {
        "--modulus": {**POSITIVE, "ksi": "ksi", "a length": "10 in"},
        "--poisson": {"half": "0.5", "negative": "-0.1", "a stress": "1 psi"},
        "--friction": {"negative": "-1", "a stress": "1 psi"},
        "--radius": {**POSITIVE, "a stress": "10 psi"},
        "--sigma3": {**STRESS, "a length": "2 in"},
        "--to": {"zero": "0", "unit only": "psi", "nan": "nan"},
        "--steps": {"*": False, "zero": "0", "too many": "1000001", "fraction": "1.5", "word": "x"},
    })
    + value_cases("curve --test proportional", replaced(CURVE, "--test", "proportional"), {
        "--ratio": {**RATIO_LIKE, "too steep": "1e6"}})
    + value_cases("curve --dsigma1", removed(removed(CURVE, "--to"), "--steps"), {
        "--dsigma1": {"*": False, "empty item": "1,,2", "a word": "1,abc", "unit only": "5,psi",
                      "nan item": "1,nan", "long garbage": "1," * 3000 + "x"}})
    + value_cases("contact", CONTACT, {
        "--modulus": {**POSITIVE, "overflow of the mechanics": "1e-300", "ksi": "ksi"},
        "--poisson": {"half": "0.5", "negative": "-1"},
        "--friction": {"negative": "-1"},
        "--radius": {**POSITIVE, "tiny": "1e-300"},
        "--path": {"*": False, "one number": "10", "three numbers": "10:0:1", "unit only": "lb:0",
                   "nan": "10:nan", "empty": "", "commas": ",", "overflow": "1e400:0", "wrong dimension": "10 psi:0",
                   "long garbage": "10:0," * 3000 + "x"},
    })
    + [Case("contact --path huge forces", replaced(CONTACT, "--path", "1e300:0,1e300:1e299"), "--modulus")]
    + [Case("contact --modulus 1e-300 --format json", replaced(CONTACT, "--modulus", "1e-300") + ("--format", "json"),
            "--modulus")]
    + value_cases("record", RECORD, {
        "--modulus": {**POSITIVE, "ksi": "ksi"},
        "--poisson": {"half": "0.5"},
        "--friction": {"negative": "-1"},
        "--radius": {**POSITIVE},
        "--sigma3": {**STRESS},
        "--deviator": {**POSITIVE, "beyond the regulator": "1e6", "unit only": "psi"},
        "--cycles": {"*": False, "zero": "0", "too many": "1001", "word": "x", "fraction": "1.5"},
        "--seed": {"*": False, "negative": "-1", "2**63": str(2**63), "word": "x"},
    })
    + value_cases("run", RUN, {
        "--seed": {"*": False, "negative": "-1", "2**63": str(2**63), "word": "x"},
        "--fidelity": {"*": False, "unknown": "medium"},
        "--units": {"*": False, "unknown": "imperial"},
    })
    + value_cases("plot", ("plot", "{record}", "--cycle", "1", "--out", "{case}/plots"), {
        "--cycle": {"*": False, "zero": "0", "beyond": "99", "negative": "-1", "word": "x"},
        "--units": {"*": False, "unknown": "cgs"},
    })
    + value_cases("reduce", ("reduce", "{record}"), {
        "--reading-resolution": {"*": False, "negative": "-1 in", "unit only": "in", "no unit": "0.01",
                                 "nan": "nan in", "a stress": "1 psi", "overflow": "1e400 in", "long": "9" * 5000},
        "--resolution-tolerance": {"*": False, "negative": "-1", "zero": "0", "nan": "nan", "inf": "inf", "word": "x"},
        "--shunt": {"*": False, "unknown": "maybe"},
        "--galvanometer-delay": {"*": False, "unknown": "sometimes"},
        "--format": {"*": False, "unknown": "xml"},
    })
    + [Case("reduce --against-truth of a digitised record", ("reduce", "{sheet}", "--against-truth"),
            "--against-truth")]
    + value_cases("report", ("report", "{record}", "--out", "{case}/report"), {
        "--units": {"*": False, "unknown": "cgs"}})
    + value_cases("study", ("study", "instrument-error", "--out", "{case}/study", "--executor", "serial"), {
        "--seed": {"*": False, "negative": "-1", "word": "x"},
        "--samples": {"*": False, "zero": "0", "negative": "-5", "word": "x"},
        "--executor": {"*": False, "unknown": "threads"},
    })
    + [Case("study unknown name", ("study", "no-such-study", "--out", "{case}/s"), "NAME"),
       Case("study --samples with another study", ("study", "factorial", "--samples", "3", "--out", "{case}/s"),
            "--samples")]
    + value_cases("packing make", PACKING, {
        "--modulus": {**POSITIVE},
        "--poisson": {"half": "0.5"},
        "--friction": {"negative": "-1"},
        "--sigma3": {**STRESS},
        "--radius": {**POSITIVE, "a stress": "1 psi"},
        "--cells": {"*": False, "zero": "0", "negative": "-1", "word": "x"},
    })
    + value_cases("packing make --particles", removed(PACKING, "--lattice") + ("--particles", "20", "--seed", "1"), {
        "--particles": {"*": False, "zero": "0", "negative": "-3", "word": "x"},
        "--psd": {"*": False, "word": "abc", "empty": ""},
    })
)

# ------------------------------------------------------------------ files and their damage
#: damage kinds every text file suffers: (id, bytes of the good file -> bytes of the bad one)
TEXT_DAMAGE = {
    "empty": lambda good: b"",
    "binary": lambda good: bytes(range(256)) * 4,
    "Latin-1 byte in a comment": lambda good: good + "# caf\xe9\n".encode("latin-1"),
    "NUL byte": lambda good: good[: len(good) // 2] + b"\x00" + good[len(good) // 2:],
    "truncated at half": lambda good: good[: len(good) // 2],
    "megabyte garbage line": lambda good: good + MEGABYTE_LINE.encode() + b"\n",
    "UTF-16": lambda good: good.decode("utf-8").encode("utf-16"),
}
#: damage kinds of any file: the path itself is wrong
PATH_DAMAGE = ("missing", "a directory")


def rig_damage():
    text = IDEAL.read_text(encoding="utf-8")
    return {
        **TEXT_DAMAGE,
        "not TOML": lambda good: good + b"[[[ not toml\n",
        "value as text": lambda good: text.replace("value = 500, unit = \"psi\"", "value = \"500\", unit = \"psi\"", 1).encode(),
        "unit only": lambda good: text.replace("value = 500, unit = \"psi\"", "value = \"psi\", unit = \"psi\"", 1).encode(),
        "nan value": lambda good: text.replace("value = 500, unit = \"psi\"", "value = nan, unit = \"psi\"", 1).encode(),
        "negative value": lambda good: text.replace("value = 500, unit = \"psi\"", "value = -500, unit = \"psi\"", 1).encode(),
        "wrong unit": lambda good: text.replace("value = 500, unit = \"psi\"", "value = 500, unit = \"in\"", 1).encode(),
        "unknown table": lambda good: good + b"\n[flux_capacitor]\nx = 1\n",
    }


PROTOCOL_DAMAGE = {
    **TEXT_DAMAGE,
    "unknown step": lambda good: good + b"squash deviator=1\n",
    "unit only": lambda good: b"confine sigma3=psi\n" + good,
    "unbalanced quote": lambda good: b'load deviator="10 psi cycles=1\n',
    "wrong dimension": lambda good: b'load deviator="10 in" cycles=1\n',
    "no loading": lambda good: b"seat\n",
    "huge cycles": lambda good: b"load deviator=10 cycles=1e12\n",
}

SHEET_DAMAGE = {
    **TEXT_DAMAGE,
    "not TOML": lambda good: good + b"\n= = =\n",
    "unknown key": lambda good: good + b'\n[extra]\n"colour [-]" = 1\n',
    "sensitivity as text": lambda good: good.replace(b'"sensitivity [in/in]" = ', b'"sensitivity [in/in]" = "x" #', 1),
    "unit without a number": lambda good: good.replace(b'"sensitivity [in/in]" = ', b'"sensitivity [in/in]" = "in" #', 1),
    "wrong unit": lambda good: good.replace(b'"zero offset [in]"', b'"zero offset [psi]"', 1),
}

CSV_DAMAGE = {
    **TEXT_DAMAGE,
    "header only": lambda good: good.split(b"\n", 1)[0] + b"\n",
    "a word in a cell": lambda good: good.replace(b"\n1,1,0.0001,", b"\n1,1,abc,", 1).replace(b"\n1,after", b"\n1,after", 1)
    if b"time_s" in good else good.replace(b"\n1,after the cycle,", b"\n1,after the cycle,abc", 1),
    "wrong unit in the header": lambda good: good.replace(b"_in", b"_psi", 1),
    "a column missing": lambda good: b"\n".join(b",".join(r.split(b",")[:-1]) for r in good.split(b"\n")),
    "unit only in a cell": lambda good: good.replace(b"\n1,1,0.0001,", b"\n1,1,s,", 1)
    if b"time_s" in good else good.replace(b"after the cycle,", b"after the cycle,cm3", 1),
}

TOML_TABLE_DAMAGE = {  # a compliance or config file
    **TEXT_DAMAGE,
    "not TOML": lambda good: b"[[[\n",
    "unknown key": lambda good: b'[cell]\n"colour [-]" = 1\n',
    "wrong unit": lambda good: b'[cell]\n"piston diameter [psi]" = 1.0\n',
}

HDF5_DAMAGE = {
    "empty": lambda good: b"",
    "text": lambda good: b"this is not a record\n",
    "random bytes": lambda good: np.random.default_rng(1).bytes(4096),
    **{f"truncated at {p} %": (lambda p: lambda good: good[: len(good) * p // 100])(p) for p in (1, 10, 50, 90, 99)},
    **{f"64 bytes zeroed at {p} %": (lambda p: lambda good: good[: len(good) * p // 100] + bytes(64)
                                     + good[len(good) * p // 100 + 64:])(p) for p in (0, 1, 5, 25, 50, 75, 95)},
}
#: structural damage made through h5py: (id, function of an open writable file)
HDF5_EDITS = {
    "no start group": lambda f: f.__delitem__("start"),
    "no channels": lambda f: f.__delitem__("channels"),
    "no cycles": lambda f: f.__delitem__("cycles"),
    "no stop": lambda f: f.__delitem__("stop"),
    "a trace deleted": lambda f: f["cycles/000000/traces"].__delitem__("load"),
    "time deleted": lambda f: f["cycles/000000"].__delitem__("time"),
    "metadata not JSON": lambda f: f["start"].attrs.__setitem__("metadata_json", "{not json"),
    "format attribute wrong": lambda f: f.attrs.__setitem__("format", "something else"),
    "format version from the future": lambda f: f.attrs.__setitem__("format_version", 99),
    "a unit changed": lambda f: f["channels/load/calibration"].attrs.__setitem__("sensitivity_units", "furlong"),
    "sensitivity nan": lambda f: f["channels/load/calibration"].attrs.__setitem__("sensitivity", np.nan),
    "n_cycles wrong": lambda f: f.attrs.__setitem__("n_cycles", 7),
    "trace replaced by text": lambda f: (f["cycles/000000/traces"].__delitem__("load"),
                                         f["cycles/000000/traces"].create_dataset("load", data=np.array([b"x"] * 10))),
    "trace of another length": lambda f: (f["cycles/000000/traces"].__delitem__("load"),
                                          f["cycles/000000/traces"].create_dataset("load", data=np.zeros(7))),
    "time decreasing": lambda f: f["cycles/000000/time"].__setitem__(slice(None), f["cycles/000000/time"][()][::-1]),
}

PACKING_DAMAGE = {
    "empty": lambda good: b"",
    "text": lambda good: b"not a packing\n",
    "a zip of nothing": lambda good: b"PK\x05\x06" + bytes(18),
}

#: file kind -> (damage kinds, the commands that read that kind: argv with {bad})
FILE_KINDS = {
    "rig": (rig_damage(), [("record", replaced(RECORD, "--rig", "{bad}")),
                           ("run", replaced(RUN, "--rig", "{bad}"))]),
    "protocol": (PROTOCOL_DAMAGE, [("protocol show", ("protocol", "show", "{bad}")),
                                   ("run", ("run", "{bad}", "--rig", "{rig}", "--out", "{case}/run.h5", "--quiet"))]),
    "calibration sheet": (SHEET_DAMAGE, [("reduce", ("reduce", "{bad}")),
                                         ("report", ("report", "{bad}", "--out", "{case}/report"))]),
    "traces": (CSV_DAMAGE, [("reduce", ("reduce", "{sheet}"))]),
    "readings": (CSV_DAMAGE, [("reduce", ("reduce", "{sheet}"))]),
    "compliance": (TOML_TABLE_DAMAGE, [("reduce", ("reduce", "{record}", "--compliance", "{bad}"))]),
    # an empty config file is a valid one (every option at its default)
    "config": ({k: v for k, v in TOML_TABLE_DAMAGE.items() if k not in ("empty", "truncated at half")},
               [("reduce", ("reduce", "{record}", "--config", "{bad}"))]),
    "HDF5 record": ({**HDF5_DAMAGE, **HDF5_EDITS}, [("reduce", ("reduce", "{bad}")),
                                                   ("plot", ("plot", "{bad}", "--cycle", "1", "--out", "{case}/plots"))]),
    "packing": (PACKING_DAMAGE, [("packing show", ("packing", "show", "{bad}")),
                                 ("packing curve", ("packing", "curve", "{bad}", "--test", "triaxial", "--sigma3", "10",
                                                    "--dsigma1", "1"))]),
}
#: the traces and readings files are found next to the sheet: their damage is done in place
SHEET_SIBLINGS = {"traces": "dig_traces.csv", "readings": "dig_readings.csv"}
#: file kinds whose bad file needs the .toml / .h5 name its command looks for
SUFFIX = {"rig": ".toml", "protocol": ".protocol", "calibration sheet": "_calibration.toml", "compliance": ".toml",
          "config": ".toml", "HDF5 record": ".h5", "packing": ".npz"}


#: damage that hangs inside h5py / libhdf5 2.0.0 while it reads an attribute (an uninterruptible
#: loop in the C library, found by this campaign; docs/reliability.md): rows of the table (counted as
#: not clean) that are not run, left out of the parametrised list rather than collected and skipped
HANGS = {("HDF5 record", "64 bytes zeroed at 1 %")}


def file_cases():
    cases = []
    for kind, (damages, commands) in FILE_KINDS.items():
        # the traces are found next to the sheet (so only "missing"); the readings are optional
        kinds = list(damages) + {"traces": ["missing"], "readings": []}.get(kind, list(PATH_DAMAGE))
        for damage in kinds:
            for command, argv in commands:
                # a damaged record, or traces or readings that are incomplete, may be read with the
                # damage flagged or noted (the readings are optional: docs/records.md)
                flag_ok = kind in ("HDF5 record", "traces", "readings") and damage not in PATH_DAMAGE
                cases.append(Case(f"{command} {kind}: {damage}", argv, "", (kind, damage), flag_ok=flag_ok))
    return cases


#: outputs (issue 13 items 7, 15, 17): every output path is checked before any work
OUTPUT_CASES = [
    Case("record --out a directory", replaced(RECORD, "--out", "{case}"), "--out"),
    # a missing folder is made (docs/reliability.md, "Output files"); a file in its way is refused
    Case("record --out under a file", replaced(RECORD, "--out", "{rig}/x.h5"), "--out"),
    Case("record --out under /proc", replaced(RECORD, "--out", "/proc/virtual-lab-x.h5"), "--out"),
    Case("run --out a directory", replaced(RUN, "--out", "{case}"), "--out"),
    Case("run --out under /proc", replaced(RUN, "--out", "/proc/virtual-lab-x.h5"), "--out"),
    Case("run --report a file", RUN + ("--report", "{rig}"), "--report"),
    Case("plot --out a file", ("plot", "{record}", "--cycle", "1", "--out", "{rig}"), "--out"),
    Case("reduce --out a file", ("reduce", "{record}", "--out", "{rig}"), "--out"),
    Case("demo --out a file", ("demo", "--out", "{rig}"), "--out"),
    Case("packing make --out a directory", replaced(PACKING, "--out", "{case}"), "--out"),
]

ALL_CASES = OPTION_CASES + file_cases() + OUTPUT_CASES


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The good inputs the bad ones are made from: a rig file, a protocol, a one-cycle record of
    the ideal rig, its digitised export (calibration sheet, traces, readings)."""
    root = tmp_path_factory.mktemp("lab")
    rig = root / "ideal.toml"
    shutil.copy(IDEAL, rig)
    protocol = root / "one.protocol"
    protocol.write_text(PROTOCOL_TEXT, encoding="utf-8")
    record = root / "good.h5"
    argv = [a.replace("{rig}", str(rig)).replace("{case}/new.h5", str(record)) for a in RECORD]
    assert main(argv) == 0
    export_digitised(read_record(record), root / "dig", stem="dig")
    # the export keeps no cell calibration (the record's is a nested table): the ideal cell
    sheet = root / "dig" / "dig_calibration.toml"
    text = sheet.read_text(encoding="utf-8")
    sheet.write_text(text.replace("[record]\n", '[record]\n"cell piston area [in^2]" = 0.0\n', 1), encoding="utf-8")
    assert main(["reduce", str(sheet)]) == 0  # the good digitised record reduces
    files = {"rig": rig, "protocol": protocol, "record": record, "sheet": root / "dig" / "dig_calibration.toml",
             "traces": root / "dig" / "dig_traces.csv", "readings": root / "dig" / "dig_readings.csv"}
    return root, files


def snapshot(*folders) -> dict:
    """Every file under ``folders`` with its size and modification time."""
    out = {}
    for folder in folders:
        for dirpath, dirnames, filenames in os.walk(folder):
            for name in filenames + dirnames:
                p = Path(dirpath) / name
                st = p.lstat()
                out[str(p)] = (st.st_size, st.st_mtime_ns)
    return out


def make_bad(case: Case, files: dict, folder: Path) -> dict:
    """The damaged file of ``case`` in ``folder``; returns the placeholders for its argv."""
    values = {k: str(v) for k, v in files.items()}
    values["case"] = str(folder)
    if case.damage is None:
        return values
    kind, damage = case.damage
    if kind in SHEET_SIBLINGS:  # a copy of the digitised files, one of them damaged
        shutil.copytree(files["sheet"].parent, folder / "dig")
        bad = folder / "dig" / SHEET_SIBLINGS[kind]
        values["sheet"] = str(folder / "dig" / "dig_calibration.toml")
    else:
        bad = folder / ("bad" + SUFFIX[kind])
        if kind == "calibration sheet":  # its traces and readings beside it
            for sibling in SHEET_SIBLINGS.values():
                shutil.copy(files["sheet"].parent / sibling, folder / sibling.replace("dig_", "bad_"))
    values["bad"] = str(bad)
    if damage == "missing":
        bad.unlink(missing_ok=True)
        return values
    if damage == "a directory":
        bad.mkdir()
        return values
    good = {"rig": files["rig"], "protocol": files["protocol"], "calibration sheet": files["sheet"],
            "HDF5 record": files["record"], "traces": files["traces"], "readings": files["readings"]}.get(kind)
    damages = FILE_KINDS[kind][0]
    if damage in HDF5_EDITS:
        shutil.copy(good, bad)
        with h5py.File(bad, "r+") as f:
            HDF5_EDITS[damage](f)
    else:
        bad.write_bytes(damages[damage](good.read_bytes() if good is not None else b""))
    return values


def check_clean(case: Case, rc: int, out: str, err: str, before: dict, after: dict, values: dict) -> None:
    assert "Traceback" not in err, err
    if case.flag_ok and rc == 0:
        # read with the damage flagged on its cycle (docs/records.md), nothing refused
        assert "flag" in out or "note: no" in out or "wrote" in out, out[-2000:]
        return
    assert rc == 2, (rc, err[-2000:])
    assert err.count("\n") == 1 and err.startswith(PREFIX), err[-2000:]
    assert len(err) <= MAX_LINE, f"{len(err)} characters: {err[:300]}"
    name = case.names or (Path(values["bad"]).name if case.damage[0] not in SHEET_SIBLINGS
                          else SHEET_SIBLINGS[case.damage[0]])
    if case.damage is not None and case.damage[1] == "missing" and case.damage[0] in SHEET_SIBLINGS:
        name = "dig_"  # the importer names the file it looked for
    assert name in err, f"{name!r} not named in: {err}"
    appeared = {p for p in after if p not in before}
    changed = {p for p in after if p in before and after[p] != before[p]}
    assert not appeared and not changed, f"written: {sorted(appeared | changed)}"


RUN_CASES = [c for c in ALL_CASES if c.damage not in HANGS]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in RUN_CASES])
def test_bad_input_gets_a_clean_answer(case, lab, tmp_path, capsys, monkeypatch):
    root, files = lab
    folder = tmp_path / "case"
    folder.mkdir()
    values = make_bad(case, files, folder)
    argv = [a.format(**values) if "{" in a and len(a) < 200 else a for a in case.argv]
    monkeypatch.chdir(folder)  # default outputs (out/...) would land here
    before = snapshot(folder, root)
    capsys.readouterr()
    rc = main(argv)
    out, err = capsys.readouterr()
    check_clean(case, rc, out, err, before, snapshot(folder, root), values)


# ----------------------------------------------------------------------------- end to end
SUBPROCESS_CASES = [
    ("contact --modulus 1e-300 --format json", replaced(CONTACT, "--modulus", "1e-300") + ("--format", "json"),
     "--modulus"),
    ("protocol show, a Latin-1 byte", ("protocol", "show", "{latin1}"), "latin1.protocol:1"),
    ("protocol show, a megabyte line", ("protocol", "show", "{long}"), "long.protocol:1"),
    ("reduce, a truncated record", ("reduce", "{truncated}"), "truncated.h5"),
    ("curve --sigma3 psi", replaced(CURVE, "--sigma3", "psi"), "--sigma3"),
]


@pytest.mark.parametrize("argv, names", [c[1:] for c in SUBPROCESS_CASES], ids=[c[0] for c in SUBPROCESS_CASES])
def test_the_entry_point_answers_cleanly(argv, names, lab, tmp_path):
    """The real entry point: exit status 2, one line, no traceback."""
    _, files = lab
    (tmp_path / "latin1.protocol").write_bytes("load deviator=10 # caf\xe9\n".encode("latin-1"))
    (tmp_path / "long.protocol").write_text(MEGABYTE_LINE + "\n", encoding="utf-8")
    (tmp_path / "truncated.h5").write_bytes(files["record"].read_bytes()[:5000])
    values = {"latin1": tmp_path / "latin1.protocol", "long": tmp_path / "long.protocol",
              "truncated": tmp_path / "truncated.h5"}
    argv = [a.format(**values) if a.startswith("{") else a for a in argv]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "virtual_lab", *argv], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(PREFIX) and names in proc.stderr, proc.stderr
    assert len(proc.stderr) <= MAX_LINE


def test_the_table_covers_every_command_and_file_kind():
    """Every subcommand of the parser has rows (so a new command cannot be forgotten)."""
    from virtual_lab.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    commands = set(sub.choices)
    covered = {c.argv[0] for c in ALL_CASES} | {c[1][0] for c in SUBPROCESS_CASES}
    assert commands <= covered, commands - covered
    assert {c.damage[0] for c in ALL_CASES if c.damage} == set(FILE_KINDS)
    # the rows not run (HANGS) are the two that docs/reliability.md reports: reduce and plot
    assert sorted(c.argv[0] for c in ALL_CASES if c not in RUN_CASES) == ["plot", "reduce"]


# ----------------------------------------------------------------------------- issue 13 item 13
DEEP = [
    # (id, argv, the start of the error line: the option and the text typed)
    ("--deviator beyond the regulator", replaced(RECORD, "--deviator", "1e6"), "--deviator = '1e6' is invalid"),
    ("--reading-resolution negative", ("reduce", "{record}", "--reading-resolution", "-1 in"),
     "--reading-resolution = '-1 in' is invalid"),
    ("--seed 2**63", replaced(RUN, "--seed", str(2**63)), f"--seed = {2**63} is invalid"),
    ("an empty compliance TOML", ("reduce", "{record}", "--compliance", "{case}/empty.toml"),
     "--compliance empty.toml: model = None is invalid"),
]


@pytest.mark.parametrize("argv, start", [d[1:] for d in DEEP], ids=[d[0] for d in DEEP])
def test_errors_raised_deep_inside_name_what_was_typed(argv, start, lab, tmp_path, capsys):
    """Issue 13 item 13: these answered ``regulator_pressure = 62052675479``,
    ``config.reading_resolution``, ``start.seed`` and ``empty.toml.model``; the record command
    also left a 0-cycle record behind."""
    _, files = lab
    (tmp_path / "empty.toml").write_bytes(b"")
    values = {**{k: str(v) for k, v in files.items()}, "case": str(tmp_path)}
    capsys.readouterr()
    assert main([a.format(**values) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(PREFIX + start), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.toml"]  # no record, no run file
