"""The report's unit systems and its SVG drawing.

Unit factors: NIST SP 811 Appendix B (1 in = 0.0254 m, 1 lbf = 4.4482216152605 N exactly, so
1 psi = 6894.757293168361 Pa, 1 ksi = 1000 psi, 1 pcf (lbf/ft³) = 157.08746 N/m³); the
conversions are single multiplications or divisions, so they are checked to 1e-15.
"""

from __future__ import annotations

import math
from xml.etree import ElementTree

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.report import DisplayUnits, display_units
from virtual_lab.report.svg import Figure, Scale, data_limits, nice_step, tick_text
from virtual_lab.report.units import number

PSI = 4.4482216152605 / 0.0254**2


def test_us_units_are_the_reports():
    u = DisplayUnits("us")
    assert (u.label("stress"), u.label("modulus"), u.label("length"), u.label("strain")) == ("psi", "ksi", "in", "in/in")
    assert u.show(30 * PSI, "stress") == pytest.approx(30.0, rel=1e-15)
    assert u.show(158.25e3 * PSI, "modulus") == pytest.approx(158.25, rel=1e-15)
    assert u.show(0.0254, "length") == pytest.approx(1.0, rel=1e-15)
    assert u.show(0.0045, "percent") == pytest.approx(0.45, rel=1e-15)
    assert u.show(4.4482216152605 / 0.3048**3, "unit weight") == pytest.approx(1.0, rel=1e-15)
    assert u.head("σ3", "stress") == "σ3 [psi]"


def test_si_units():
    u = display_units("si")
    assert (u.label("stress"), u.label("modulus"), u.label("length")) == ("kPa", "MPa", "mm")
    assert u.show(1.09e9, "modulus") == pytest.approx(1090.0, rel=1e-15)
    assert u.text(68947.57, "stress") == "68.95 kPa"
    assert u.text(math.nan, "stress") == "–"


def test_an_unknown_unit_system_names_the_option():
    with pytest.raises(InputError) as err:
        DisplayUnits("imperial")
    assert err.value.field == "--units" and "us" in err.value.allowed and "si" in err.value.allowed


@pytest.mark.parametrize("value, digits, text", [
    (1095.46, 4, "1095"), (0.015058, 4, "0.01506"), (158.25, 5, "158.25"), (1.9e-5, 4, "1.900e-05"),
    (0.0, 4, "0"), (-0.00048, 3, "-0.000480"), (None, 4, "–"), (math.inf, 4, "–")])
def test_numbers_keep_their_significant_digits(value, digits, text):
    assert number(value, digits) == text


@pytest.mark.parametrize("span, count, step", [(10.0, 5, 2.0), (1.0, 4, 0.25), (0.012, 5, 0.0025), (730.0, 6, 200.0)])
def test_nice_steps(span, count, step):
    assert nice_step(span, count) == pytest.approx(step, rel=1e-12)


def test_tick_labels_and_linear_ticks():
    assert [t[1] for t in Scale(0.0, 1.0, False).ticks(4)] == ["0", "0.25", "0.50", "0.75", "1.00"]
    assert tick_text(2e-5, 1e-5) == "2e-5"
    ticks = Scale(-0.0052, 0.0207, False).ticks(6)
    values = [v for v, _, _ in ticks]
    assert values[0] >= -0.0052 and values[-1] <= 0.0207 and 0.0 in [round(v, 12) for v in values]


def test_log_ticks_are_decades():
    ticks = Scale(300.0, 7e5, True).ticks()
    majors = [(v, lab) for v, lab, major in ticks if major]
    assert [v for v, _ in majors] == [1e3, 1e4, 1e5]
    assert [lab for _, lab in majors] == ["1000", "10⁴", "10⁵"]


def test_limits_pad_and_cover_the_data():
    lo, hi = data_limits([np.array([1.0, 2.0, np.nan, 3.0])], log=False)
    assert lo <= 1.0 and hi >= 3.0 and hi - lo < 3.0
    lo, hi = data_limits([np.array([325.0, 640000.0, -1.0, 0.0])], log=True)  # non-positive left out
    assert 100 < lo < 325 and 640000 < hi < 2e6
    assert data_limits([np.zeros(0)], log=False) == (0.0, 1.0)
    lo, hi = data_limits([np.array([5.0, 5.0])], log=False)  # one value: a band around it
    assert lo < 5.0 < hi


def test_figure_is_well_formed_svg_with_size_escaped_text_and_broken_lines():
    fig = Figure(600, 300, cols=2, title="a <title> & more", footer="a footer " * 30)
    p = fig.panel(title="σ3 < 5 psi", xlabel="x", ylabel="y", xlog=True, legend="upper right")
    p.line([1, 10, np.nan, 100, 1000], [1, 2, 3, 4, 5], color="#000000", label="line & co")
    p.markers([1, 10], [1, 2], color="#ff0000", shape="square", filled=False, label="points")
    p.errorbars([1, 10], [1, 2], [0.5, 1.5], [1.5, 2.5], color="#777777")
    p.band([1, 10], [2, 20], [1, 2], [1, 2], color="#00ff00", label="band")
    p.hline(3.0, color="#b22222", label="limit")
    q = fig.panel()
    q.note("nothing here", "upper right")
    doc = fig.svg("t")
    root = ElementTree.fromstring(doc)
    assert root.get("width") == "600" and float(root.get("height")) == pytest.approx(fig.height)
    assert fig.height > 300 + 24  # the title and a footer of several lines
    texts = ["".join(t.itertext()) for t in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "a <title> & more" in texts and "line & co" in texts and "nothing here" in texts
    polylines = root.findall(".//{http://www.w3.org/2000/svg}polyline")
    assert len(polylines) == 2  # the NaN splits the line in two runs
    assert "script" not in doc.lower()
