"""The report folder: a self-contained page (no script, nothing fetched), the plots of its test,
numbers that are the reduction's, one unit system, files written atomically."""

from __future__ import annotations

import base64
import csv
import io
import json
import os
from xml.etree import ElementTree
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.reduction import ReductionConfig, reduce_record
from virtual_lab.records import read_record
from virtual_lab.report import INDEX, write_report
from virtual_lab.report.writer import default_folder

PSI = 4.4482216152605 / 0.0254**2
#: SI value of one display unit, per system and kind (NIST SP 811)
FACTOR = {"us": {"modulus": 1e3 * PSI, "stress": PSI, "percent": 0.01, "": 1.0},
          "si": {"modulus": 1e6, "stress": 1e3, "percent": 0.01, "": 1.0}}


class Page(HTMLParser):
    """What the tests read of a page: tags, images, links, checked numbers."""

    def __init__(self, text: str):
        super().__init__()
        self.tags: list[str] = []
        self.images: list[dict] = []
        self.links: list[str] = []
        self.numbers: list[dict] = []
        self.alts: list[str] = []
        self._open: dict | None = None
        self.text_parts: list[str] = []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.images.append(a)
            self.alts.append(a.get("alt", ""))
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
        if "data-si" in a:
            self._open = {**a, "text": ""}
            self.numbers.append(self._open)
        for k, v in a.items():
            if v and ("http://" in v or "https://" in v or "//" == v[:2]):
                raise AssertionError(f"a network address in <{tag} {k}={v[:60]}>")

    def handle_endtag(self, tag):
        if tag in ("span", "td"):
            self._open = None

    def handle_data(self, data):
        self.text_parts.append(data)
        if self._open is not None:
            self._open["text"] += data


def json_at(doc, path: str):
    for part in path.split("/"):
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


def check_numbers(page: Page, doc: dict, system: str) -> int:
    """Every checked number: its SI value is the JSON's, its text that value rounded in the
    report's units (half a unit of its last shown digit)."""
    n = 0
    for num in page.numbers:
        if "data-json" not in num or not num["data-si"]:
            continue
        value = json_at(doc, num["data-json"])
        assert float(num["data-si"]) == value, num
        shown = num["text"].strip()
        decimals = len(shown.split(".")[1]) if "." in shown and "e" not in shown else 0
        display = value / FACTOR[system][num.get("data-kind", "")]
        assert abs(float(shown) - display) <= 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12 * abs(display), num
        n += 1
    return n


@pytest.fixture(scope="module")
def reports(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    return {kind: write_report(path, out / kind) for kind, path in runs.items()}


@pytest.mark.parametrize("kind", ["repetitive", "stepdown", "t307", "factorial"])
def test_the_page_is_self_contained(reports, kind):
    rep = reports[kind]
    text = rep.index.read_text(encoding="utf-8")
    page = Page(text)  # raises on any network address in an attribute
    assert "script" not in page.tags and "link" not in page.tags and "iframe" not in page.tags
    assert page.images, "every page has figures"
    for img in page.images:
        src = img["src"]
        assert src.startswith("data:image/svg+xml;base64,")
        svg = ElementTree.fromstring(base64.b64decode(src.split(",", 1)[1]))
        assert float(svg.get("width")) == float(img["width"]) > 0 and float(svg.get("height")) > 0
    for href in page.links:
        assert (rep.index.parent / href).is_file(), href
    names = {p.relative_to(rep.index.parent).as_posix() for p in rep.files}
    assert INDEX in names and set(page.links) <= names


@pytest.mark.parametrize("kind, present, absent", [
    ("repetitive", ["resilient modulus, permanent strain, volume and saturation against repetitions"],
     ["moduli against confining pressure with the Eq 1.1 line", "curve fans of the factorials"]),
    ("stepdown", ["moduli against confining pressure with the Eq 1.1 line"],
     ["resilient modulus, permanent strain, volume and saturation against repetitions"]),
    ("t307", ["resilient modulus against bulk stress with the universal model"],
     ["resilient modulus, permanent strain, volume and saturation against repetitions"]),
    ("factorial", ["curve fans of the factorials"], ["stress-strain loops of the recorded cycles"]),
])
def test_the_plots_are_chosen_by_the_test(reports, kind, present, absent):
    page = Page(reports[kind].index.read_text(encoding="utf-8"))
    for alt in present:
        assert alt in page.alts
    for alt in absent:
        assert alt not in page.alts
    if kind != "factorial":
        assert "stress-strain loops of the recorded cycles" in page.alts
        assert "oscillograph strips of the first and last recorded cycles" in page.alts


@pytest.mark.parametrize("kind", ["repetitive", "stepdown", "t307"])
def test_numbers_on_the_page_are_the_reductions(reports, kind):
    rep = reports[kind]
    doc = json.loads((rep.index.parent / "reduction" / "reduction.json").read_text(encoding="utf-8"))
    page = Page(rep.index.read_text(encoding="utf-8"))
    n = check_numbers(page, doc, "us")
    cycles = len(doc["cycles"])
    assert n >= cycles  # at least the resilient modulus of every recorded cycle
    keys = {num["data-key"] for num in page.numbers}
    assert {f"M_r:{i}" for i in range(cycles)} <= keys
    if kind == "stepdown":
        assert {"K2", "K3"} <= keys
    if kind == "t307":
        assert {"k1", "k2", "T307 M_r:1", "T307 M_r:3"} <= keys


def test_one_unit_system_per_report(runs, reports, tmp_path):
    us = reports["repetitive"]
    si = write_report(runs["repetitive"], tmp_path / "si", units="si")
    page_us = Page(us.index.read_text(encoding="utf-8"))
    page_si = Page(si.index.read_text(encoding="utf-8"))
    assert [n["data-si"] for n in page_us.numbers] == [n["data-si"] for n in page_si.numbers]
    doc = json.loads((si.index.parent / "reduction" / "reduction.json").read_text(encoding="utf-8"))
    assert check_numbers(page_si, doc, "si") > 0
    head_us = next(csv.reader(io.StringIO((us.index.parent / "recorded_cycles.csv").read_text())))
    head_si = next(csv.reader(io.StringIO((si.index.parent / "recorded_cycles.csv").read_text())))
    assert head_us[:4] == ["repetition", "label", "sigma3 [psi]", "deviator peak [psi]"]
    assert "resilient modulus [ksi]" in head_us and "resilient modulus [MPa]" in head_si
    assert not any("psi" in h or "ksi" in h for h in head_si)
    text_si = "".join(page_si.text_parts)
    assert "kPa" in text_si and "MPa" in text_si and " psi" not in text_si.replace("psi\"", "")
    # the summary ``run`` prints is in the report's units and has M_r
    assert "resilient modulus M_r [MPa]" in si.summary_text().splitlines()[0]
    assert "resilient modulus M_r [ksi]" in us.summary_text().splitlines()[0]
    # the machine tables stay SI whatever the report's units
    assert (si.index.parent / "reduction" / "cycles.csv").read_bytes() == (us.index.parent / "reduction" /
                                                                          "cycles.csv").read_bytes()


def test_the_human_table_holds_the_reductions_values(reports):
    rep = reports["repetitive"]
    rows = list(csv.DictReader(io.StringIO((rep.index.parent / "recorded_cycles.csv").read_text())))
    red = rep.reduction
    assert [int(r["repetition"]) for r in rows] == [10, 20, 40]
    got = np.array([float(r["resilient modulus [ksi]"]) for r in rows])
    np.testing.assert_allclose(got * 1e3 * PSI, red.cycles["resilient modulus [Pa]"], rtol=1e-14)
    truth = np.array([float(r["truth resilient modulus [ksi]"]) for r in rows])
    assert np.all(np.abs(got / truth - 1) < 0.05)  # the synthetic record's truth is there


def test_a_given_reduction_is_used(runs, tmp_path):
    """``reduce --out`` passes the reduction it made with the user's options."""
    rec = read_record(runs["repetitive"])
    red = reduce_record(rec, ReductionConfig(eq11_modulus="resilient"), source="x")
    rep = write_report(runs["repetitive"], tmp_path / "r", reduction=red, record=rec)
    assert rep.reduction is red
    doc = json.loads((tmp_path / "r" / "reduction" / "reduction.json").read_text())
    assert doc["options"]["eq11_modulus"] == "resilient"
    other = reduce_record(read_record(runs["t307"]))  # 6 cycles, not 3
    with pytest.raises(InputError):
        write_report(runs["repetitive"], tmp_path / "bad", reduction=other, record=rec)


def test_a_record_that_cannot_be_reduced_still_gets_a_page(reports):
    rep = reports["factorial"]  # no recorded cycle: the reduction has nothing to reduce
    assert (rep.index.parent / "factorial_curves.csv").is_file()
    text = rep.index.read_text(encoding="utf-8")
    assert "Factorial curve fans" in text and "8 curves" in text.replace("</div>", "")


def test_the_default_folder_is_next_to_the_run_file():
    assert default_folder("out/run.h5") == Path("out/run-report")


def test_nothing_is_replaced_when_a_write_fails(runs, tmp_path, monkeypatch):
    folder = tmp_path / "r"
    write_report(runs["stepdown"], folder)
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    calls = {"n": 0}
    real = os.replace

    def failing_replace(src, dst):
        calls["n"] += 1
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(InputError) as err:
        write_report(runs["stepdown"], folder, units="si")
    monkeypatch.setattr(os, "replace", real)
    assert err.value.field == "--out" and calls["n"] == 1
    after = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert after == before  # the old report, whole, and no temporary left


def test_a_file_where_the_folder_should_be_is_refused(runs, tmp_path):
    (tmp_path / "x").write_text("not a folder")
    with pytest.raises(InputError) as err:
        write_report(runs["stepdown"], tmp_path / "x")
    assert err.value.field == "--out"


def test_a_digitised_record_gets_the_same_page(runs, tmp_path):
    """A digitised record (CSV traces + calibration sheet; no protocol, no truth, no nested
    metadata) reports like a run file: the kind of test from its readings, loops without a truth,
    the strips; given the operator's data (σ3, the cell) through the reduction's config."""
    from virtual_lab.reduction import CellCalibration
    from virtual_lab.records import export_digitised

    files = export_digitised(read_record(runs["repetitive"]), tmp_path / "dig", stem="rec")
    sheet = tmp_path / "dig" / "rec_calibration.toml"
    assert sheet.is_file()
    bare = write_report(sheet, tmp_path / "bare")  # no σ3, no cell: not reduced, still a page
    assert bare.data.reduction is None and "not reduced" in bare.data.reduction_error
    assert (tmp_path / "bare" / "reduction" / "reduction_error.txt").is_file()
    assert "oscillograph strips of the first and last recorded cycles" in Page(bare.index.read_text()).alts
    cfg = ReductionConfig(sigma3=10 * PSI, cell=CellCalibration.none())
    rep = write_report(sheet, tmp_path / "r", config=cfg)
    text = rep.index.read_text(encoding="utf-8")
    assert rep.data.kinds.repetitive and rep.data.kinds.source.startswith("the record")
    assert rep.data.comparison is None and "A real record has no truth" in text
    page = Page(text)
    assert "stress-strain loops of the recorded cycles" in page.alts
    doc = json.loads((tmp_path / "r" / "reduction" / "reduction.json").read_text())
    assert check_numbers(page, doc, "us") >= 3
    assert files is not None
