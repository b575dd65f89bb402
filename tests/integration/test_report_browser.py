"""The report page in a real browser (issue 12 item 5): headless Chromium opens ``index.html``.

For a repetitive run on the realistic rig (the main job's schedule, shortened), reported in US
and in SI units, and an AASHTO T 307 run on the ideal rig:

* the page loads with no console message at all (it has no script; a blocked or failed
  resource would be logged) and no script in it;
* every image decodes (``naturalWidth > 0``; the figures are SVG data URIs);
* every link to a sibling file resolves (the hrefs the browser parsed, on disk);
* the numbers marked on the page (headline values and the per-cycle resilient moduli) equal
  those in ``reduction/reduction.json``: their SI values exactly, their text rounded in the
  report's units to half a unit of the last digit shown;
* a full-page screenshot 1280 px wide is written to the test's temporary folder
  (``report-<kind>-<units>-1280.png``) for people to look at.

The page needs no script; the checks run in a test-only wrapper page (in the temporary folder)
whose script reads the page through an iframe and writes its findings into its own DOM, which
``chromium --dump-dom`` prints (no DevTools client, no new dependency).  Chromium is the Debian
package ``chromium`` (``.ci/run`` installs it); without it these tests skip and say so.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from virtual_lab.protocols.engine import run_protocol
from virtual_lab.protocols.parser import parse_protocol
from virtual_lab.report import write_report
from virtual_lab.rig.rigfile import load_rig

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="headless Chromium not found: install the Debian package 'chromium' "
                             "(apt-get install -y chromium; .ci/run does it when it is missing)")

PSI = 4.4482216152605 / 0.0254**2  # NIST SP 811
FACTOR = {"us": {"modulus": 1e3 * PSI, "stress": PSI, "percent": 0.01, "": 1.0},
          "si": {"modulus": 1e6, "stress": 1e3, "percent": 0.01, "": 1.0}}
SPECIMEN = 'specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"\n'
RUNS = {
    "repetitive": ("tti-1966.toml", SPECIMEN + 'seat sigma3="3 psi" air_release=yes\nconfine sigma3="10 psi"\n'
                   'warmup cycles=300 deviator="30 psi"\npermanent model=power a=0.0006 b=0.15\n'
                   'load deviator="30 psi" on="0.2 s" off="1.8 s" shape=square cycles=2000 '
                   'read=1,5,10,20,40,80,160,325,650,1300,doubling record=from:325 stop_strain="5 %" '
                   'label="repetitive loading"\n'),
    "t307": ("ideal.toml", SPECIMEN + 'seat sigma3="3 psi" air_release=yes\n'
             'sequence label="sequence 1" sigma3="3 psi" deviator="2.7 psi" contact="0.3 psi" cycles=3 record=last:2\n'
             'sequence label="sequence 2" sigma3="10 psi" deviator="18.0 psi" contact="2.0 psi" cycles=3 record=last:2\n'),
}

WRAPPER = """<!DOCTYPE html><html><head><meta charset="utf-8"><title>check</title></head><body>
<pre id="result">pending</pre><iframe id="page" src="%s" width="1280" height="900"></iframe>
<script>
document.getElementById('page').addEventListener('load', function () {
  var out = {images: [], links: [], numbers: [], height: 0, scripts: -1, error: null};
  try {
    var d = this.contentDocument;
    for (var i = 0; i < d.images.length; i++) {
      var im = d.images[i];
      out.images.push({alt: im.alt, complete: im.complete, naturalWidth: im.naturalWidth});
    }
    var a = d.querySelectorAll('a[href]');
    for (var i = 0; i < a.length; i++) out.links.push(a[i].getAttribute('href'));
    var n = d.querySelectorAll('[data-json]');
    for (var i = 0; i < n.length; i++) {
      out.numbers.push({key: n[i].dataset.key, si: n[i].dataset.si, json: n[i].dataset.json,
                        kind: n[i].dataset.kind, text: n[i].textContent});
    }
    out.height = d.documentElement.scrollHeight;
    out.scripts = d.scripts.length;
  } catch (e) { out.error = String(e); }
  document.getElementById('result').textContent = JSON.stringify(out);
});
</script></body></html>
"""


def chromium(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
           "--hide-scrollbars", "--allow-file-access-from-files", f"--user-data-dir={tmp / 'chromium-profile'}",
           "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180)


def console_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln or "Page load failed" in ln]


def json_at(doc, path: str):
    for part in path.split("/"):
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


def png_width(path: Path) -> int:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">I", head[16:20])[0]


@pytest.fixture(scope="module")
def run_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("browser_runs")
    out = {}
    for kind, (rig, text) in RUNS.items():
        out[kind] = folder / f"{kind}.h5"
        run_protocol(parse_protocol(text, f"{kind}.protocol"), load_rig(ROOT / "rigs" / rig), out[kind], seed=0)
    return out


@pytest.mark.parametrize("kind, units", [("repetitive", "us"), ("repetitive", "si"), ("t307", "us")])
def test_the_report_page_in_headless_chromium(run_files, kind, units, tmp_path):
    rep = write_report(run_files[kind], tmp_path / "report", units=units)
    index = rep.index
    # what the browser made of the page, read through the test-only wrapper (console messages of
    # the page in its iframe are logged too)
    wrapper = tmp_path / "check.html"
    wrapper.write_text(WRAPPER % index.as_uri(), encoding="utf-8")
    res = chromium(tmp_path, "--virtual-time-budget=15000", "--dump-dom", wrapper.as_uri())
    assert res.returncode == 0, res.stderr[-2000:]
    assert console_lines(res.stderr) == []
    found = re.search(r'<pre id="result">(.*?)</pre>', res.stdout, re.S)
    assert found, res.stdout[:500]
    seen = json.loads(html.unescape(found.group(1)))
    assert seen["error"] is None and seen["scripts"] == 0
    assert len(seen["images"]) >= 3  # the test's plots, the loops, the strips
    for im in seen["images"]:
        assert im["complete"] and im["naturalWidth"] > 0, im
    assert seen["links"]
    for href in seen["links"]:
        assert (index.parent / href).is_file(), href
    doc = json.loads((index.parent / "reduction" / "reduction.json").read_text(encoding="utf-8"))
    checked = 0
    for num in seen["numbers"]:
        if not num["si"]:
            continue
        value = json_at(doc, num["json"])
        assert float(num["si"]) == value, num
        shown = num["text"].strip()
        decimals = len(shown.split(".")[1]) if "." in shown and "e" not in shown else 0
        display = value / FACTOR[units][num["kind"] or ""]
        assert abs(float(shown) - display) <= 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12 * abs(display), num
        checked += 1
    assert checked >= len(doc["cycles"])
    keys = {n["key"] for n in seen["numbers"]}
    assert {f"M_r:{i}" for i in range(len(doc["cycles"]))} <= keys
    assert ({"M_r first", "M_r last", "permanent strain max"} if kind == "repetitive" else {"k1", "k2"}) <= keys
    # a screenshot 1280 px wide, the whole page, for people to look at
    shot = tmp_path / f"report-{kind}-{units}-1280.png"
    height = max(800, min(int(seen["height"]) + 20, 16000))
    res = chromium(tmp_path, f"--window-size=1280,{height}", f"--screenshot={shot}", index.as_uri())
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    assert png_width(shot) == 1280
