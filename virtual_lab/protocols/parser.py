"""Protocol files: a plain, line-per-step description of a test schedule.

Format (``protocols/*.protocol``): one step per line, ``#`` starts a comment, a step is its
name followed by ``key=value`` options (quote values with spaces: ``sigma3="10 psi"``).
Values with units are converted to SI when the file is parsed, once; a bare number is in
US customary units (psi, in, lb) like the 1966 data sheets, times without a unit in seconds.
The file is parsed into immutable step objects that can be listed and checked without
running anything (``virtual-lab protocol show``); every error names the file and line.

Steps
-----
``specimen``  array, formulation, tangential, modulus, poisson, friction, radius — the
              particulate specimen (or ``model=hypothesis K1= K2= K3=`` for Eq 1.1, or
              ``model=dem`` with ``packing=FILE`` | ``lattice=fcc cells=2`` |
              ``particles=N psd=SPEC seed=K``, ``stress_tol``, ``force_tol``, ``levels``,
              ``calibrate``, ``held_out``, ``surrogate=auto|table|hypothesis``, ``select`` (auto only),
              ``outside=extend|refuse``: the DEM specimen on the recorded cycles, its
              calibrated surrogate on the others)
``seat``      sigma3 (3 psi in 1966), air_release=yes|no — seating and air release
``confine``   sigma3 — raise or lower the confining pressure hydrostatically
``warmup``    cycles, deviator — the dummy cell (steel pipe): the regulator is set, the
              specimen is not loaded; only simulated time passes
``load``      deviator, cycles, on, off, shape=square|haversine, read=…, record=…,
              stop_strain, max_time, label — repetitive loading
``stepdown``  from, to, by, deviator, cycles, record=last — confining-pressure step-down
``sequence``  label, sigma3, deviator, cycles, record=last:N, shape, on, off — one
              AASHTO-style sequence (``contact`` = seating stress kept during rest)
``permanent`` model=power a= b= — empirical permanent strain ε_p = a N^b per load step
``pore``      u_a, u_w, chi — Bishop's effective stress (Eq 5.1) applied to the specimen
``factorial`` array, formulation, test, modulus, poisson, friction (comma lists),
              sigma3 (list), to, steps — specimen-only parametric curves (Figs 4.11–4.13)

Schedules: ``read=1,5,10,…,10000,doubling`` (explicit repetitions, then doubling the last
one), ``record=from:325`` (at every read from 325 on), ``record=last`` / ``last:5`` (the last
cycle(s) of the step), ``record=none``.
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path

from ..errors import InputError, decode_text
from ..units import has_number, parse_quantity, registry, table_quantity
from .commands import FactorialSweep
from .steps import (
    PSI, Confine, DemSpecimenStep, Factorial, Load, Permanent, Pore, Protocol, Schedule, Seat, SpecimenStep, Step,
    StepDown, Warmup,
)

MAX_CYCLES = 10**9
#: longest protocol line [characters]; the shipped ones are under 200.  shlex takes time quadratic
#: in the length of a line, so a longer one (a stray binary or garbage line) is refused before it
MAX_LINE = 4096


class ProtocolError(InputError):
    """An error in a protocol file; ``field`` is ``"<file>:<line>: <step>.<key>"``."""


# ----------------------------------------------------------------------------- parsing
_TIME_KEYS = {"on", "off", "max_time"}


class _Line:
    def __init__(self, path, lineno, step, opts):
        self.path, self.lineno, self.step, self.opts = path, lineno, step, opts
        self.used = set()

    def where(self, key=None):
        return f"{self.path}:{self.lineno}: {self.step}" + (f".{key}" if key else "")

    def err(self, key, value, allowed):
        return ProtocolError(self.where(key), value, allowed)

    def get(self, key, default=None):
        self.used.add(key)
        return self.opts.get(key, default)

    def _given(self, key, required, what):
        """The option's text, None if absent (an error naming ``what`` if required)."""
        v = self.get(key)
        if v is None and required:
            raise self.err(key, None, f"{what} (required)")
        return v

    def _si(self, key, text, kind):
        try:
            return parse_quantity(text, kind, "us", self.where(key))
        except InputError as exc:
            raise ProtocolError(exc.field, exc.value, exc.allowed) from None

    def stress(self, key, default=None, required=False, lo=0.0, hi=1e9):
        v = self._given(key, required, 'a stress, e.g. "10 psi"')
        if v is None:
            return default
        x = self._si(key, v, "stress")
        if not (lo <= x <= hi):
            raise self.err(key, v, f"a stress between {lo:g} and {hi:g} Pa")
        return x

    def stress_list(self, key, lo=0.0, hi=1e7):
        out = []
        for item in self._given(key, True, "a comma-separated list of stresses").split(","):
            x = self._si(key, item, "stress")
            if not (lo <= x <= hi):
                raise self.err(key, item, f"stresses between {lo / PSI:g} and {hi / PSI:g} psi")
            out.append(x)
        return tuple(out)

    def length(self, key, default):
        v = self._given(key, False, "")
        if v is None:
            return default
        x = self._si(key, v, "length")
        if not (x > 0):
            raise self.err(key, v, "a length > 0")
        return x

    def _finite(self, key, text, lo, hi, shown, what, in_range):
        """``float(text)`` if finite and in [lo, hi]; errors name ``shown`` and ``what`` or
        ``in_range``."""
        try:
            x = float(text)
        except ValueError:
            raise self.err(key, shown, what) from None
        if not (math.isfinite(x) and lo <= x <= hi):
            raise self.err(key, shown, f"{in_range} in [{lo:g}, {hi:g}]")
        return x

    def number(self, key, default=None, lo=-math.inf, hi=math.inf, required=False):
        v = self._given(key, required, "a number")
        return default if v is None else self._finite(key, v, lo, hi, v, "a number", "a number")

    def number_list(self, key, lo=-math.inf, hi=math.inf):
        v = self._given(key, True, "a comma-separated list of numbers")
        return tuple(self._finite(key, item, lo, hi, v, "a comma-separated list of numbers", "numbers")
                     for item in v.split(","))

    def integer(self, key, default=None, lo=0, hi=MAX_CYCLES, required=False):
        v = self._given(key, required, f"an integer in [{lo}, {hi}]")
        if v is None:
            return default
        try:
            x = float(v)
        except ValueError:
            raise self.err(key, v, f"an integer in [{lo}, {hi}]") from None
        if not (math.isfinite(x) and x == int(x) and lo <= x <= hi):
            raise self.err(key, v, f"an integer in [{lo}, {hi}]")
        return int(x)

    def _magnitude(self, key, text, unit, example):
        """A bare number, or a quantity with its unit (pint) in ``unit``."""
        try:
            return float(text)
        except ValueError:
            pass
        if not has_number(text):  # pint would read a bare unit ("s", "%") as one of it
            raise self.err(key, text, example)
        number = table_quantity(text, unit)  # the usual units without pint (the same doubles)
        if number is not None:
            return number
        try:
            return float(registry().Quantity(text).to(unit).magnitude)
        except Exception:  # noqa: BLE001 — pint raises many types
            raise self.err(key, text, example) from None

    def time(self, key, default=None, lo=0.0, hi=10 * 365 * 86400.0):
        v = self.get(key)
        if v is None:
            return default
        x = self._magnitude(key, v, "s", 'a time, e.g. "0.2 s" or "30 day"')
        if not (math.isfinite(x) and lo <= x <= hi):
            raise self.err(key, v, f"a time in [{lo:g}, {hi:g}] s")
        return x

    def choice(self, key, choices, default=None):
        v = self.get(key, default)
        if v not in choices:
            raise self.err(key, v, "one of " + ", ".join(choices))
        return v

    def boolean(self, key, default):
        v = self.get(key)
        if v is None:
            return default
        if v.lower() in ("yes", "true", "1", "on"):
            return True
        if v.lower() in ("no", "false", "0", "off"):
            return False
        raise self.err(key, v, "yes or no")

    def strain(self, key):
        v = self.get(key)
        if v is None:
            return None
        x = self._magnitude(key, v, "dimensionless", 'a strain, e.g. "5 %" or 0.05')
        if not (0 < x < 1):
            raise self.err(key, v, "a strain between 0 and 1 (e.g. \"5 %\")")
        return x

    def schedule(self, key):
        v = self.get(key)
        if v is None or v == "none":
            return Schedule()
        if v.startswith("from:"):
            n = v[5:]
            if not n.isdigit() or int(n) < 1:
                raise self.err(key, v, "from:N with N >= 1")
            return Schedule(record_from=int(n))
        if v == "last" or v.startswith("last:"):
            n = v[5:] if v.startswith("last:") else "1"
            if not n.isdigit() or int(n) < 1:
                raise self.err(key, v, "last or last:N with N >= 1")
            return Schedule(last=int(n))
        items = [s.strip() for s in v.split(",") if s.strip()]
        doubling = bool(items) and items[-1] == "doubling"
        if doubling:
            items = items[:-1]
        try:
            reps = tuple(int(s) for s in items)
        except ValueError:
            raise self.err(key, v, "repetitions like 1,5,10,doubling, or from:N, last, last:N, none") from None
        if any(r < 1 for r in reps) or list(reps) != sorted(set(reps)) or (doubling and not reps):
            raise self.err(key, v, "increasing repetitions >= 1 (optionally ending with doubling)")
        return Schedule(explicit=reps, doubling=doubling)

    def finish(self):
        extra = sorted(set(self.opts) - self.used)
        if extra:
            raise self.err(extra[0], self.opts[extra[0]], f"no option '{extra[0]}' for step '{self.step}'")


# ----------------------------------------------------------------------------- one function per step
def _specimen(ln):
    model = ln.choice("model", ("particulate", "hypothesis", "dem"), "particulate")
    if model == "dem":
        return [_dem_specimen(ln)]
    if model == "hypothesis":
        return [SpecimenStep(ln.lineno, model, K1=ln.number("K1", 0.0, 0.0, 0.5),
                             K2=ln.stress("K2", required=True, lo=1e-6, hi=1e15), K3=ln.number("K3", 0.0, 0.0, 1e9))]
    from ..specimen.arrays import ARRAY_NAMES  # numpy only
    from ..specimen.names import TANGENTIAL_LAWS  # not .contact: its kernels are not needed to parse

    return [SpecimenStep(
        ln.lineno, model,
        array=ln.choice("array", ARRAY_NAMES, "loose-3d"),
        formulation=ln.choice("formulation", ("consistent",), "consistent"),
        tangential=ln.choice("tangential", TANGENTIAL_LAWS, "mindlin-deresiewicz"),
        modulus=ln.stress("modulus", 10e6 * PSI, lo=1.0, hi=1e15),
        poisson=ln.number("poisson", 0.2, 0.0, 0.4999999),
        friction=ln.number("friction", 0.3, 0.0, 100.0),
        radius=ln.length("radius", SpecimenStep.radius))]


def _dem_specimen(ln):
    """``specimen model=dem``: a packing file or the packing's parameters (steps.DemSpecimenStep)."""
    from ..specimen.dem.generate import MAX_PARTICLES, MIN_PARTICLES
    from ..specimen.dem.hybrid import CHOICES
    from ..specimen.dem.packing import LATTICES, PSD_NAMES
    from ..specimen.dem.table import OUTSIDE

    packing, lattice, particles = ln.get("packing"), ln.get("lattice"), ln.get("particles")
    if sum(v is not None for v in (packing, lattice, particles)) != 1:
        raise ln.err("packing", packing, "exactly one of packing=FILE, lattice=loose-3d|fcc, particles=N")
    if packing is not None:
        p = Path(packing)
        if not p.is_absolute() and ln.path and Path(ln.path).parent.joinpath(p).exists():
            p = Path(ln.path).parent / p  # relative to the protocol file
        packing = str(p)
    if lattice is not None and lattice not in LATTICES:
        raise ln.err("lattice", lattice, "one of " + ", ".join(LATTICES))
    psd, seed = ln.get("psd"), ln.integer("seed", None, 0, 2**31 - 1)
    if particles is not None:
        particles = ln.integer("particles", None, MIN_PARTICLES, MAX_PARTICLES)
        if psd is None or seed is None:
            raise ln.err("psd" if psd is None else "seed", None, "psd=SPEC and seed=K with particles=N")
        from ..specimen.dem.packing import parse_psd

        try:
            parse_psd(psd)
        except InputError:
            raise ln.err("psd", psd, "one of " + ", ".join(PSD_NAMES) + ", 'uniform:D' or 'D1:M1,D2:M2,...' [m]") from None
    elif psd is not None or seed is not None:
        raise ln.err("psd" if psd is not None else "seed", psd if psd is not None else seed, "only with particles=N")
    material = [ln.get(k) for k in ("modulus", "poisson", "friction")]
    if packing is None and None in material:
        defaults = SpecimenStep()
        modulus, poisson, friction = defaults.modulus, defaults.poisson, defaults.friction
    else:
        modulus = poisson = friction = None
    surrogate = ln.choice("surrogate", CHOICES, CHOICES[0])
    select = ln.stress_list("select", lo=1e-3) if ln.opts.get("select") else ()
    if select and surrogate != "auto":
        raise ln.err("select", ln.opts.get("select"), "only with surrogate=auto (the sigma3 that choose the surrogate)")
    return DemSpecimenStep(
        ln.lineno, "dem", packing=packing, lattice=lattice, cells=ln.integer("cells", 2, 2, 40), particles=particles,
        psd=psd, seed=seed, packing_sigma3=ln.stress("packing_sigma3", 30 * PSI, lo=1e-3, hi=1e8),
        modulus=ln.stress("modulus", modulus, lo=1.0, hi=1e15), poisson=ln.number("poisson", poisson, 0.0, 0.4999999),
        friction=ln.number("friction", friction, 0.0, 100.0), radius=ln.length("radius", SpecimenStep.radius),
        stress_tol=ln.number("stress_tol", None, 1e-12, 0.1), force_tol=ln.number("force_tol", None, 1e-12, 0.1),
        levels=ln.integer("levels", 3, 2, 50),
        calibrate=ln.stress_list("calibrate", lo=1e-3) if ln.opts.get("calibrate") else (),
        held_out=ln.stress_list("held_out", lo=1e-3) if ln.opts.get("held_out") else (),
        surrogate=surrogate, select=select, outside=ln.choice("outside", OUTSIDE, OUTSIDE[0]))


def _seat(ln):
    return [Seat(ln.lineno, ln.stress("sigma3", 3 * PSI, hi=1e7), ln.boolean("air_release", True))]


def _confine(ln):
    return [Confine(ln.lineno, ln.stress("sigma3", required=True, hi=1e7))]


def _warmup(ln):
    return [Warmup(ln.lineno, ln.integer("cycles", 0), ln.stress("deviator", 0.0, hi=1e7),
                   ln.time("on", 0.2, 1e-3, 100.0), ln.time("off", 1.8, 1e-3, 1000.0))]


def _load(ln, sequence=False):
    step = Load(
        ln.lineno,
        deviator=ln.stress("deviator", required=True, hi=1e7),
        cycles=ln.integer("cycles", 1, 1),
        on=ln.time("on", 0.1 if sequence else 0.2, 1e-3, 100.0),
        # the rig records a 0.1 s rest level before the pulse and needs 0.2 s after it
        off=ln.time("off", 0.9 if sequence else 1.8, 0.3, 1000.0),
        shape=ln.choice("shape", ("square", "haversine"), "haversine" if sequence else "square"),
        contact=ln.stress("contact", 0.0, hi=1e7),
        read=ln.schedule("read"),
        record=ln.schedule("record"),
        stop_strain=ln.strain("stop_strain"),
        max_time=ln.time("max_time"),
        label=ln.get("label", "") or "",
    )
    if sequence:
        sigma3 = ln.stress("sigma3", None, hi=1e7)
        if sigma3 is not None:
            return [Confine(ln.lineno, sigma3), step]
    return [step]


def _sequence(ln):
    return _load(ln, sequence=True)


def _stepdown(ln):
    step = StepDown(ln.lineno, ln.stress("from", required=True, hi=1e7), ln.stress("to", required=True, hi=1e7),
                    ln.stress("by", required=True, lo=1.0, hi=1e7), ln.stress("deviator", required=True, hi=1e7),
                    ln.integer("cycles", 50, 1), ln.time("on", 0.2, 1e-3, 100.0), ln.time("off", 1.8, 0.3, 1000.0))
    if step.stop > step.start:
        raise ln.err("to", ln.opts.get("to"), f"a pressure below from = {ln.opts.get('from')}")
    rec = ln.get("record", "last")
    if rec != "last":
        raise ln.err("record", rec, "last (one record at the end of each level)")
    return [step]


def _permanent(ln):
    return [Permanent(ln.lineno, ln.choice("model", ("power",), "power"), ln.number("a", required=True, lo=0.0, hi=0.5),
                      ln.number("b", required=True, lo=0.0, hi=1.0))]


def _pore(ln):
    return [Pore(ln.lineno, ln.stress("u_a", 0.0, lo=-1e7, hi=1e7), ln.stress("u_w", 0.0, lo=-1e7, hi=1e7),
                 ln.number("chi", 1.0, 0.0, 1.0))]


def _factorial(ln):
    from ..specimen.arrays import ARRAY_NAMES
    from ..specimen.drivers import TESTS

    sweep = FactorialSweep(
        array=ln.choice("array", ARRAY_NAMES),
        formulation=ln.choice("formulation", ("published", "consistent"), "published"),
        test=ln.choice("test", TESTS),
        modulus=tuple(x * PSI for x in ln.number_list("modulus", 1.0, 1e12)),
        poisson=ln.number_list("poisson", 0.0, 0.4999999),
        friction=ln.number_list("friction", 0.0, 100.0),
        sigma3=ln.stress_list("sigma3"),
        to=ln.stress("to", required=True, lo=1e-6, hi=1e8),
        steps=ln.integer("steps", 50, 1, 100_000),
        label=ln.get("label", "") or "",
        ratio=ln.number("ratio", None, 0.0, 1000.0),
        radius=ln.length("radius", FactorialSweep.radius))
    if sweep.test == "proportional" and sweep.ratio is None:
        raise ln.err("ratio", None, "a ratio m = dsigma3/dsigma1 for test=proportional")
    if sweep.test != "proportional" and sweep.ratio is not None:
        raise ln.err("ratio", sweep.ratio, "no ratio unless test=proportional")
    return [Factorial(ln.lineno, sweep)]


#: step name -> the function that reads its options into steps (a ``sequence`` line with
#: ``sigma3`` becomes a ``confine`` and a ``load`` step)
_PARSERS = {"specimen": _specimen, "seat": _seat, "confine": _confine, "warmup": _warmup, "load": _load,
            "stepdown": _stepdown, "sequence": _sequence, "permanent": _permanent, "pore": _pore,
            "factorial": _factorial}
STEP_KINDS = tuple(_PARSERS)

def parse_protocol(text: str, path: str = "<protocol>") -> Protocol:
    """Parse protocol text into immutable steps (errors name the file and line)."""
    steps: list[Step] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        body = raw.strip()
        if not body or body.startswith("#"):
            continue
        if len(body) > MAX_LINE:
            raise ProtocolError(f"{path}:{lineno}", body, f"a step line of at most {MAX_LINE} characters "
                                                          f"(this one has {len(body)})")
        try:
            tokens = shlex.split(body, comments=True)
        except ValueError as exc:
            raise ProtocolError(f"{path}:{lineno}", raw.strip(), f"a step with key=value options ({exc})") from None
        if not tokens:
            continue
        name, rest = tokens[0], tokens[1:]
        if name not in STEP_KINDS:
            raise ProtocolError(f"{path}:{lineno}", name, "a step among " + ", ".join(STEP_KINDS))
        opts: dict[str, str] = {}
        for tok in rest:
            if "=" not in tok:
                raise ProtocolError(f"{path}:{lineno}: {name}", tok, "key=value options")
            key, val = tok.split("=", 1)
            if key in opts:
                raise ProtocolError(f"{path}:{lineno}: {name}.{key}", val, "each option once")
            opts[key] = val
        ln = _Line(path, lineno, name, opts)
        new = _PARSERS[name](ln)
        ln.finish()
        if name == "specimen" and any(s.kind == "specimen" for s in steps):
            raise ProtocolError(f"{path}:{lineno}: specimen", body, "one specimen line per protocol")
        steps.extend(new)
    if not any(s.LOADING for s in steps):
        raise ProtocolError(f"{path}:1", "(no loading)", "at least one load, sequence, stepdown or factorial step")
    name = Path(path).stem if path else "protocol"
    return Protocol(tuple(steps), text, str(path), name)


def load_protocol(path: str | Path) -> Protocol:
    """Read and parse a protocol file (errors name the file and line)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError("PROTOCOL", str(path), f"a readable protocol file ({exc.strerror})") from None
    try:
        text = decode_text(data, p)
    except InputError as exc:
        raise ProtocolError(exc.field, exc.value, exc.allowed) from None
    return parse_protocol(text, str(p))
