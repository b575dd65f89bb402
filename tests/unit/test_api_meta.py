"""Meta-tests of the public API, in the style of python-control's ``docstrings_test`` and
``kwargs_test``: every public function, class, method and property of the package root has a
docstring that names units, every parameter is named in its docstring, and every ``**kwargs``
refuses an unknown keyword with an InputError naming it.

New public names are picked up automatically: a new ``**kwargs`` without a case in
``KWARGS_CALLS`` fails ``test_every_kwargs_has_a_case``.
"""

import inspect
import re

import pytest

import virtual_lab
from virtual_lab.errors import InputError

#: a unit in brackets ([Pa], [m], [-], [N/m], ...), SI, or an explicit "no unit"
UNITS = re.compile(r"\[(Pa|kPa|m|N|J|s|-|%|psi|in|lb|m\^3)[^\]]*\]|\bSI\b|no unit")
#: exceptions carry no physical values
NO_UNITS = {"InputError"}
#: result objects are built by the API, not by users: their constructors are not documented
RESULTS = {"StressStrainCurve", "ContactResponse"}


def public_members():
    """(qualified name, object, signature owner) of every public API callable and property
    defined by the API's own classes (members inherited from the rig package are its own)."""
    for name in virtual_lab.__all__:
        if name == "__version__":
            continue
        obj = getattr(virtual_lab, name)
        yield name, obj
        if inspect.isclass(obj) and name not in NO_UNITS and name != "Event":
            for member, value in vars(obj).items():
                if member.startswith("_"):
                    continue
                if isinstance(value, (classmethod, staticmethod)):
                    value = value.__func__
                if callable(value) or isinstance(value, property):
                    yield f"{name}.{member}", value


def parameters(obj):
    func = obj.fget if isinstance(obj, property) else obj
    if inspect.isclass(func):
        func = func.__init__
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


MEMBERS = sorted(public_members(), key=lambda item: item[0])


@pytest.mark.parametrize("name, obj", MEMBERS, ids=[m[0] for m in MEMBERS])
def test_docstring_names_units(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and len(doc) > 20, f"{name} has no docstring"
    if name not in NO_UNITS:
        assert UNITS.search(doc), f"{name}: the docstring names no unit"


#: the members whose parameters users pass: not the result classes (their constructors are not
#: called by users), the exceptions, nor Event (a shared class of its own module)
DOCUMENTED_PARAMETERS = [(name, obj) for name, obj in MEMBERS
                         if name not in RESULTS and name not in NO_UNITS and name != "Event"]


@pytest.mark.parametrize("name, obj", DOCUMENTED_PARAMETERS, ids=[m[0] for m in DOCUMENTED_PARAMETERS])
def test_every_parameter_is_documented(name, obj):
    doc = inspect.getdoc(obj)
    for parameter in parameters(obj):
        assert re.search(rf"\b{re.escape(parameter)}\b", doc), f"{name}: parameter {parameter!r} not in the docstring"


def _specimen():
    return virtual_lab.Specimen("fcc", modulus=6.9e10, poisson=0.2, friction=0.5)


#: a valid call of each public callable with **kwargs, given one extra keyword
KWARGS_CALLS = {
    "Rig.__init__": lambda **kw: virtual_lab.Rig("rigs/ideal.toml", _specimen(), 2e5, **kw),
    "Rig.from_file": lambda **kw: virtual_lab.Rig.from_file("rigs/ideal.toml", _specimen(), 2e5, **kw),
    "reduce": lambda **kw: virtual_lab.reduce("no-such-run.h5", **kw),
}


def kwargs_members():
    for name, obj in MEMBERS:
        func = obj.fget if isinstance(obj, property) else obj
        candidates = [(name, func)]
        if inspect.isclass(func) and "__init__" in vars(func):
            candidates = [(f"{name}.__init__", func.__init__)]
        for qualified, f in candidates:
            try:
                sig = inspect.signature(f)
            except (TypeError, ValueError):
                continue
            if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
                yield qualified


KWARGS = sorted(set(kwargs_members()))


def test_every_kwargs_has_a_case():
    assert KWARGS, "the API has **kwargs (reduce, Rig): the scan found none"
    missing = [name for name in KWARGS if name not in KWARGS_CALLS]
    assert not missing, f"add a valid call to KWARGS_CALLS for {missing}"


@pytest.mark.parametrize("name", KWARGS)
def test_kwargs_refuse_an_unknown_keyword(name):
    with pytest.raises(InputError) as err:
        KWARGS_CALLS[name](no_such_option=1)
    assert err.value.field == "no_such_option"
    assert "no_such_option" in str(err.value)
