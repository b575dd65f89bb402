"""virtual_lab.Specimen, StressStrainCurve and contact against the code they wrap.

The API adds no computation: its curves must equal the drivers' (virtual_lab.specimen.drivers
on a model from virtual_lab.specimen.models) to the last bit, so the comparisons are exact
(``==``, tolerance 0).  Unit texts and pint quantities are compared with the SI floats they
stand for, obtained independently from pint: equal inputs must give equal outputs, exactly.
"""

import math

import matplotlib
import numpy as np
import pytest

import virtual_lab as vl
from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material, contact_path
from virtual_lab.specimen.deformation_hypothesis import DeformationHypothesis
from virtual_lab.specimen.models import make_model

matplotlib.use("Agg")

PSI = 6894.757293168  # [Pa] NIST SP 811 (the truncated literal of the code base)
E, NU, F, R = 10e6 * PSI, 0.2, 0.2, 0.00254  # Figure 4.13 box, 0.1 in spheres
S3 = 10 * PSI
DS = np.array([2.0, 4.0, 6.0, 8.0]) * PSI  # the README example: collapse between 6 and 8 psi


def assert_same(curve: vl.StressStrainCurve, ref: drivers.Curve):
    """Every array, mask, state and event of the API curve equals the driver's, exactly."""
    got = curve.result
    for name in ("dsigma1", "sigma1", "sigma3", "state"):
        assert np.array_equal(getattr(got, name), getattr(ref, name)), name
    for name in ("eps1", "eps3"):
        a, b = getattr(got, name), getattr(ref, name)
        assert np.array_equal(np.ma.getmaskarray(a), np.ma.getmaskarray(b)), name
        assert np.array_equal(a.filled(0.0), b.filled(0.0)), name
    assert got.events == ref.events


@pytest.mark.parametrize("formulation", ["published", "consistent"])
@pytest.mark.parametrize("array", ["loose-planar", "dense-planar", "loose-3d"])
def test_triaxial_equals_the_driver(array, formulation):
    spec = vl.Specimen(array, formulation, modulus=E, poisson=NU, friction=F, radius=R)
    ref = drivers.triaxial(make_model(array, formulation, Material(E, NU, F, R)), S3, DS)
    assert_same(spec.triaxial(sigma3=S3, dsigma1=DS), ref)


def test_other_tests_equal_the_drivers():
    def model():
        return make_model("fcc", "consistent", Material(E, NU, 0.5, R))

    spec = vl.Specimen("fcc", modulus=E, poisson=NU, friction=0.5, radius=R)
    d = np.array([10.0, 20.0, 30.0]) * PSI
    assert_same(spec.one_dimensional(S3, d), drivers.one_dimensional(model(), S3, d))
    assert_same(spec.proportional(S3, d, ratio=0.4), drivers.proportional(model(), S3, d, 0.4))
    pts = np.array([[30.0, 10.0], [15.0, 10.0], [30.0, 12.0], [5.0, 5.0]]) * PSI
    assert_same(spec.path(S3, pts), drivers.stress_path(model(), S3, pts))
    assert_same(spec.curve("triaxial", S3, d), drivers.run_test(model(), "triaxial", S3, d))


def test_hypothesis_equals_the_driver():
    spec = vl.Specimen.hypothesis(0.3, 5000 * PSI, 20.0)
    assert_same(spec.triaxial(S3, DS), drivers.triaxial(DeformationHypothesis(0.3, 5000 * PSI, 20.0), S3, DS))
    assert spec.parameters == {"K1": 0.3, "K2": 5000 * PSI, "K3": 20.0}


def test_the_same_call_gives_the_same_curve():
    # each test restarts the model from the stress-free state (hydrostatic resets the contacts)
    spec = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=F, radius=R)
    first = spec.triaxial(S3, DS)
    spec.path(S3, [(3 * S3, S3), (S3, S3)])
    assert_same(spec.triaxial(S3, DS), first.result)


def test_events_are_attributes():
    curve = vl.Specimen("loose-3d", "published", modulus=E, poisson=NU, friction=F).triaxial(S3, DS)
    assert curve.state == ["slipping", "slipping", "slipping", "failed"]
    assert curve.collapse.kind == "collapse" and curve.sliding_onset.kind == "sliding_onset"
    # README: collapse at dsigma1 = 6.03711 psi (printed to 6 digits)
    assert curve.collapse.values["dsigma1"] / PSI == pytest.approx(6.03711, abs=5e-6)
    assert curve.contact_opening == []
    assert curve.events == curve.result.events[0]
    assert curve.eps1.shape == (4,) and np.ma.getmaskarray(curve.eps1).tolist() == [False] * 3 + [True]


def test_to_pandas_columns_units_and_values():
    curve = vl.Specimen("loose-3d", "published", modulus=E, poisson=NU, friction=F).triaxial(S3, DS)
    table = curve.to_pandas()
    assert list(table.columns) == ["dsigma1 [Pa]", "sigma1 [Pa]", "sigma3 [Pa]", "eps1 [-]", "eps3 [-]", "state"]
    assert table["dsigma1 [Pa]"].tolist() == DS.tolist()
    assert table["sigma3 [Pa]"].tolist() == [S3] * 4
    assert table["eps1 [-]"].iloc[:3].tolist() == curve.eps1[:3].tolist()
    assert math.isnan(table["eps1 [-]"].iloc[3]) and table["state"].iloc[3] == "failed"


def test_parameter_sets_give_one_curve_each():
    frictions = [0.2, 0.3, 0.5]
    sets = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=frictions, radius=R)
    assert sets.P == 3
    family = sets.triaxial(S3, DS)
    assert len(family) == 3 and family.eps1.shape == (3, 4) and len(family.events) == 3
    for p, f in enumerate(frictions):
        alone = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=f, radius=R).triaxial(S3, DS)
        assert_same(family[p], alone.result)
        assert family[p].parameters == {"modulus": E, "poisson": NU, "friction": f, "radius": R}
    table = family.to_pandas()
    assert list(table.columns[:5]) == ["set", "modulus [Pa]", "poisson [-]", "friction [-]", "radius [m]"]
    assert table["set"].tolist() == [0] * 4 + [1] * 4 + [2] * 4
    assert table["friction [-]"].tolist() == [0.2] * 4 + [0.3] * 4 + [0.5] * 4
    with pytest.raises(InputError) as err:
        family[3]
    assert err.value.field == "set"


def test_per_set_confining_pressure():
    sets = vl.Specimen("loose-3d", modulus=[E, E], poisson=NU, friction=F, radius=R)
    both = sets.triaxial([S3, 2 * S3], DS)
    second = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=F, radius=R).triaxial(2 * S3, DS)
    assert_same(both[1], second.result)
    with pytest.raises(InputError) as err:
        sets.triaxial([S3, S3, S3], DS)
    assert err.value.field == "sigma3"


def test_unit_texts_and_quantities_equal_si_floats():
    from virtual_lab import units

    ureg = units.registry()
    e_si = ureg.Quantity(10e6, "psi").to("Pa").magnitude  # what pint makes of the text
    s3_si = ureg.Quantity(20, "kPa").to("Pa").magnitude
    d_si = ureg.Quantity([2.0, 4.0, 6.0], "psi").to("Pa").magnitude
    r_si = ureg.Quantity(0.1, "inch").to("m").magnitude
    si = vl.Specimen("loose-3d", modulus=e_si, poisson=NU, friction=F, radius=r_si).triaxial(s3_si, d_si)
    texts = vl.Specimen("loose-3d", modulus="10e6 psi", poisson="0.2", friction="20 %", radius="0.1 in")
    assert texts.parameters == {"modulus": e_si, "poisson": NU, "friction": F, "radius": r_si}
    assert_same(texts.triaxial("20 kPa", ["2 psi", "4 psi", "6 psi"]), si.result)
    import pint

    other = pint.UnitRegistry()  # a user's own registry
    quantities = vl.Specimen("loose-3d", modulus=other.Quantity(10e6, "psi"), poisson=NU, friction=F,
                             radius=other.Quantity(0.1, "inch"))
    assert_same(quantities.triaxial(other.Quantity(20, "kPa"), other.Quantity([2.0, 4.0, 6.0], "psi")), si.result)


def test_bare_numbers_never_import_pint(tmp_path):
    import subprocess
    import sys

    code = ("import sys, virtual_lab as vl\n"
            "s = vl.Specimen('loose-3d', modulus=6.9e10, poisson=0.2, friction=0.2)\n"
            "c = s.triaxial(7e4, [1e4, 2e4]); vl.contact([10.0], [0.0], modulus=6.9e10, poisson=0.2, friction=0.3, radius=0.00254)\n"
            "assert 'pint' not in sys.modules, 'pint imported for bare numbers'\n"
            "assert 'pandas' not in sys.modules and 'matplotlib' not in sys.modules\n"
            "s.triaxial('10 psi', [1e4]); assert 'pint' not in sys.modules  # a unit of units.PINT_FACTORS\n"
            "s.triaxial('0.7 bar', [1e4]); assert 'pint' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)


@pytest.mark.parametrize("changes, field", [
    ({"array": "loose-4d"}, "array"),
    ({"modulus": -1.0}, "modulus"),
    ({"modulus": "psi"}, "modulus"),          # a unit without its number
    ({"modulus": "30 in"}, "modulus"),        # the wrong dimension
    ({"modulus": float("nan")}, "modulus"),
    ({"poisson": 0.5}, "poisson"),
    ({"friction": -0.1}, "friction"),
    ({"radius": "0 mm"}, "radius"),
    ({"formulation": "exact"}, "formulation"),
    ({"tangential": "coulomb"}, "tangential"),
    ({"modulus": [E, E], "friction": [F, F, F]}, "modulus, poisson, friction, radius"),
])
def test_bad_specimen_input_names_the_field(changes, field):
    args = {"array": "loose-3d", "formulation": "consistent", "tangential": "mindlin-deresiewicz",
            "modulus": E, "poisson": NU, "friction": F, "radius": R, **changes}
    with pytest.raises(InputError) as err:
        vl.Specimen(args.pop("array"), args.pop("formulation"), args.pop("tangential"), **args)
    assert err.value.field == field
    assert str(err.value).startswith(f"{field} = ")


@pytest.mark.parametrize("call, field", [
    (lambda s: s.triaxial("psi", DS), "sigma3"),
    (lambda s: s.triaxial(-S3, DS), "sigma3"),
    (lambda s: s.triaxial(S3, []), "dsigma1"),
    (lambda s: s.triaxial(S3, ["2 psi", "x"]), "dsigma1"),
    (lambda s: s.proportional(S3, DS, ratio=-1), "ratio"),
    (lambda s: s.proportional(S3, DS, ratio=[0.1, 0.2]), "ratio"),
    (lambda s: s.curve("proportional", S3, DS), "ratio"),
    (lambda s: s.curve("biaxial", S3, DS), "test"),
    (lambda s: s.path(S3, [1.0, 2.0]), "path"),
    (lambda s: s.path([S3, S3], [(S3, S3)]), "sigma3"),
])
def test_bad_test_input_names_the_field(call, field):
    spec = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=F, radius=R)
    with pytest.raises(InputError) as err:
        call(spec)
    assert err.value.field == field


def test_hypothesis_bad_input():
    with pytest.raises(InputError) as err:
        vl.Specimen.hypothesis(0.3, "-5 MPa", 1.0)
    assert err.value.field == "K2"
    with pytest.raises(InputError) as err:
        vl.Specimen.hypothesis(0.7, 5e6, 1.0)
    assert err.value.field == "K1"


def test_from_model_wraps_any_specimen_model():
    model = make_model("fcc", "consistent", Material(E, NU, 0.5, R))
    spec = vl.Specimen.from_model(model)
    assert spec.model is model and spec.new_model() is not model
    ref = drivers.triaxial(make_model("fcc", "consistent", Material(E, NU, 0.5, R)), S3, DS)
    assert_same(spec.triaxial(S3, DS), ref)
    with pytest.raises(InputError) as err:
        vl.Specimen.from_model(object())
    assert err.value.field == "model"


def test_new_model_is_fresh_and_equal():
    spec = vl.Specimen("fcc", modulus=E, poisson=NU, friction=0.5, radius=R)
    fresh = spec.new_model()
    assert fresh is not spec.model and type(fresh) is type(spec.model)
    assert_same(vl.Specimen.from_model(fresh).triaxial(S3, DS), spec.triaxial(S3, DS).result)


def test_plot_returns_axes_with_the_curve():
    curve = vl.Specimen("loose-3d", "published", modulus=E, poisson=NU, friction=F).triaxial(S3, DS)
    ax = curve.plot(units="us")
    assert isinstance(ax, matplotlib.axes.Axes)
    x, y = ax.lines[0].get_data()
    # the hydrostatic origin, then the three carried points; psi and percent
    assert np.allclose(y, [0.0, 2.0, 4.0, 6.0], rtol=1e-12)
    assert np.allclose(x[1:], 100.0 * curve.eps1[:3], rtol=1e-12)
    assert ax.get_ylabel() == "Δσ1 [psi]"
    family = vl.Specimen("loose-3d", modulus=E, poisson=NU, friction=[0.2, 0.5], radius=R).triaxial(S3, DS)
    assert isinstance(family.plot(ax=None, strain="eps3"), matplotlib.axes.Axes)
    with pytest.raises(InputError):
        curve.plot(strain="eps2")


def test_contact_equals_contact_path():
    N = [10.0, 10.0, 10.0, 12.0, 0.0]
    T = [0.0, 2.0, -2.0, 3.0, 0.0]
    ref = contact_path(Material(E, NU, 0.3, R), N, T)
    got = vl.contact(N, T, modulus=E, poisson=NU, friction=0.3, radius=R)
    for key in ("N", "T", "alpha", "delta", "slide", "stick_radius", "dissipated"):
        assert np.array_equal(getattr(got, key), ref[key]), key
    assert got.state == ref["state"]
    table = got.to_pandas()
    assert list(table.columns) == ["N [N]", "T [N]", "alpha [m]", "delta [m]", "slide [m]", "stick_radius [m]",
                                   "state", "dissipated [J]"]
    assert isinstance(got.plot(), matplotlib.axes.Axes)
    with pytest.raises(InputError) as err:
        vl.contact(N, T, modulus=[E, E], poisson=NU, friction=0.3, radius=R)
    assert err.value.field == "modulus"
