"""The choices of the reduction (``ReductionConfig``) and the soil inputs it may override.

Where each input comes from (first found wins): the ``ReductionConfig`` field, else the
record's operator data sheet (``virtual_lab.records.operator_sheet``: an ``"operator sheet"``
table in ``Start.metadata``, or the loose keys of older records; docs/records.md):

=====================  ==========================================  =====================================
input                  ReductionConfig field                       operator sheet of the record
=====================  ==========================================  =====================================
piston area, weight,   ``cell = CellCalibration(...)``             ``cell`` (loose key ``"cell"``)
friction
cell compliance        ``compliance = CellCompliance(...)``        ``compliance`` (``"cell compliance"``)
confining pressure σ3  ``sigma3`` (number, list per cycle,         a channel of quantity ``"pressure"``;
                       {label: value})                             then ``confining``
                                                                   (``"confining pressure [Pa]"``)
specific gravity Gs    ``material.specific_gravity``               ``specific_gravity``, default 2.653
                                                                   (``records.CALICHE_GRAVEL``)
water content w0       ``material.water_content``                  ``water_content``
dry mass               ``material.dry_mass``                       ``dry_mass`` (or ``Start.specimen``)
=====================  ==========================================  =====================================

A missing cell calibration is an error (``CellCalibration.none()`` says "no piston
corrections" explicitly); a missing compliance means no correction (noted in the result);
a missing σ3 is an error.  Values in a TOML config file carry their units in brackets (SI, or
in, lbf, psi, ... — the exact factors of ``virtual_lab.records``).

References
----------
Report 99-1, Ch. IV "Triaxial compression cells" (1-in piston in two ball bushings),
"Engineering Characteristics of the Material" (Gs = 2.653, Tex-201-F), Ch. V "Elastic Strain in
the Triaxial Cell".
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from virtual_lab.errors import InputError

from virtual_lab.records import CALICHE_GRAVEL, CellCalibration, CellCompliance
from virtual_lab.records.keyed import KeyedMapping, non_negative, number
from virtual_lab.records.sheet import check_specific_gravity, check_water_content, confining_from_keyed

from .compliance import fit_compliance

#: Specific gravity of the research material (report 99-1, Ch. IV, Tex-201-F), the default Gs.
GS_REPORT = CALICHE_GRAVEL.specific_gravity
#: Standard gravity [m/s^2] (unit weights from masses).
GRAVITY = 9.80665
#: Density of water [kg/m^3] used with Gs (specific gravity is relative to water at 4 °C).
WATER_DENSITY = 1000.0
#: Reference pressure of the universal model [Pa] (one atmosphere, NCHRP 1-28A).
PA = 101_325.0

MAX_RESOLUTION = 0.01  # [m] nobody reads an oscillograph to coarser than a centimetre of paper
SHUNT_MODES = ("check", "rescale", "ignore")
ZERO_MODES = ("calibration", "rest")
DELAY_MODES = ("ignore", "correct")
FRICTION_MODELS = ("velocity", "branch")
STRAIN_REFERENCES = ("initial", "current")
EQ11_MODULI = ("secant", "resilient")


@dataclass(frozen=True)
class MaterialProperties:
    """Soil properties for unit weight and degree of saturation.

    specific_gravity : Gs of the solids [-]; None -> the operator sheet, else 2.653
    water_content    : initial water content w0 = M_w / M_d [-]; None -> the operator sheet
    dry_mass         : M_d [kg]; None -> the operator sheet (or ``Start.specimen.dry_mass``)
    water_density    : ρ_w [kg/m^3]
    gravity          : g [m/s^2]
    """

    specific_gravity: float | None = None
    water_content: float | None = None
    dry_mass: float | None = None
    water_density: float = WATER_DENSITY
    gravity: float = GRAVITY

    def __post_init__(self):
        if self.specific_gravity is not None:
            check_specific_gravity("material.specific_gravity", self.specific_gravity)
        if self.water_content is not None:
            check_water_content("material.water_content", self.water_content)
        if self.dry_mass is not None:
            non_negative("material.dry_mass", self.dry_mass, positive=True)
        non_negative("material.water_density", self.water_density, positive=True)
        non_negative("material.gravity", self.gravity, positive=True)


@dataclass(frozen=True)
class ReductionConfig:
    """Every choice of the reduction (defaults in brackets; see docs/reduction.md).

    cell               : CellCalibration, None -> the operator sheet (required somewhere)
    compliance         : CellCompliance, None -> the operator sheet, else no correction
    sigma3             : confining pressure [Pa]: a number, a list (one per cycle) or {label: value};
                         None -> pressure channel, then the operator sheet
    material           : MaterialProperties (Gs, w0, dry mass)
    channels           : {"load": name, "deflection": name}; None -> by name, else by quantity
    pressure_channel   : name of a cell-pressure channel to read σ3 from (None: the one of quantity
                         ``"pressure"`` if there is exactly one)
    shunt              : "check" (measure the step, flag a mismatch), "rescale" (also scale the
                         sensitivity by the measured step), "ignore"                   ["check"]
    shunt_tolerance    : relative mismatch of the shunt step that raises a flag       [0.02]
    load_zero          : "calibration" (F = (x − z)/s) or "rest" (F = (x − x_rest)/s + rest_ram_force)
    deflection_zero    : "rest" (head movement from the rest level before the pulse) or "calibration"
    rest_ram_force     : ram force at rest when load_zero = "rest" [N]                 [0]
    galvanometer_delay : "ignore" or "correct" (advance each trace by its galvanometer's low-frequency
                         delay 2ζ/ω_n from the channel descriptor)                     ["ignore"]
    friction_model     : "velocity" (Eq S1 with the head velocity) or "branch" (−F_c while loading,
                         +F_c while unloading, 0 at rest)                              ["velocity"]
    strain_reference   : "initial" (strain = movement / H0) or "current" (/ H at the cycle)
    settle             : time after the pulse and the shunt step before the trace counts as at rest [s]
    pulse_window       : (t0, t1) [s] to search the pulse in; None: the whole cycle
    shunt_window       : (t0, t1) [s] to search the shunt step in; None: outside the pulse
    min_pulse_fraction : an excursion counts when it exceeds this fraction of the largest [0.05]
    noise_factor       : ... and this many times the trace's noise                    [6]
    failure_strain     : arbitrary failure: permanent axial strain                    [0.05]
    last_cycles        : cycles averaged per AASHTO T 307 sequence (the last five)    [5]
    sigma3_tolerance   : relative difference under which two σ3 are one level         [0.01]
    eq11_modulus       : modulus the Eq 1.1 fit uses, "secant" or "resilient"         ["secant"]
    paper_width        : paper width [m]: samples on or outside [0, W] count as off the paper (None: only < 0)
    reading_resolution : the step the traces were read to [m of paper]: None (found from each trace:
                         the grid its readings lie on, 0 for a continuous trace), a number for both
                         channels, or {channel: number}                                 [None]
    resolution_tolerance : flag ``low_resolution`` when the reading resolution alone can move the
                         resilient modulus by more than this fraction                    [0.05]
    """

    cell: CellCalibration | None = None
    compliance: CellCompliance | None = None
    sigma3: float | Sequence[float] | Mapping[str, float] | None = None
    material: MaterialProperties = field(default_factory=MaterialProperties)
    channels: Mapping[str, str] | None = None
    pressure_channel: str | None = None
    shunt: str = "check"
    shunt_tolerance: float = 0.02
    load_zero: str = "calibration"
    deflection_zero: str = "rest"
    rest_ram_force: float = 0.0
    galvanometer_delay: str = "ignore"
    friction_model: str = "velocity"
    strain_reference: str = "initial"
    settle: float = 0.05
    pulse_window: tuple[float, float] | None = None
    shunt_window: tuple[float, float] | None = None
    min_pulse_fraction: float = 0.05
    noise_factor: float = 6.0
    failure_strain: float = 0.05
    last_cycles: int = 5
    sigma3_tolerance: float = 0.01
    eq11_modulus: str = "secant"
    paper_width: float | None = None
    reading_resolution: float | Mapping[str, float] | None = None
    resolution_tolerance: float = 0.05

    def __post_init__(self):
        choices = {"shunt": SHUNT_MODES, "load_zero": ZERO_MODES, "deflection_zero": ZERO_MODES,
                   "galvanometer_delay": DELAY_MODES, "friction_model": FRICTION_MODELS,
                   "strain_reference": STRAIN_REFERENCES, "eq11_modulus": EQ11_MODULI}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"config.{name}", getattr(self, name), "one of " + ", ".join(allowed))
        if self.cell is not None and not isinstance(self.cell, CellCalibration):
            raise InputError("config.cell", self.cell, "a CellCalibration or None")
        if self.compliance is not None and not isinstance(self.compliance, CellCompliance):
            raise InputError("config.compliance", self.compliance, "a CellCompliance or None")
        if not isinstance(self.material, MaterialProperties):
            raise InputError("config.material", self.material, "a MaterialProperties")
        for name, positive in (("shunt_tolerance", True), ("settle", False), ("min_pulse_fraction", True),
                               ("noise_factor", False), ("failure_strain", True), ("sigma3_tolerance", False)):
            non_negative(f"config.{name}", getattr(self, name), positive=positive)
        if not 0 < self.min_pulse_fraction < 1:
            raise InputError("config.min_pulse_fraction", self.min_pulse_fraction, "0 < fraction < 1")
        number(self.rest_ram_force, "config.rest_ram_force")
        if isinstance(self.last_cycles, bool) or not isinstance(self.last_cycles, int) or self.last_cycles < 1:
            raise InputError("config.last_cycles", self.last_cycles, "an integer >= 1")
        for name in ("pulse_window", "shunt_window"):
            w = getattr(self, name)
            if w is not None:
                if (not isinstance(w, (tuple, list)) or len(w) != 2
                        or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in w) or w[1] <= w[0]):
                    raise InputError(f"config.{name}", w, "(t0, t1) with t0 < t1 [s], or None")
                object.__setattr__(self, name, (float(w[0]), float(w[1])))
        if self.paper_width is not None:
            non_negative("config.paper_width", self.paper_width, positive=True)
        non_negative("config.resolution_tolerance", self.resolution_tolerance, positive=True)
        rr = self.reading_resolution
        if isinstance(rr, Mapping):
            for ch, v in rr.items():
                if not isinstance(ch, str):
                    raise InputError("config.reading_resolution", ch, "channel names (text) as keys")
                non_negative(f"config.reading_resolution.{ch}", v)
                if v > MAX_RESOLUTION:
                    raise InputError(f"config.reading_resolution.{ch}", v, f"0 to {MAX_RESOLUTION:g} m of paper")
            object.__setattr__(self, "reading_resolution", {k: float(v) for k, v in rr.items()})
        elif rr is not None:
            non_negative("config.reading_resolution", rr)
            if rr > MAX_RESOLUTION:
                raise InputError("config.reading_resolution", rr, f"0 to {MAX_RESOLUTION:g} m of paper "
                                                                  "(inches read as metres?)")
            object.__setattr__(self, "reading_resolution", float(rr))
        if self.channels is not None:
            if not isinstance(self.channels, Mapping) or set(self.channels) - {"load", "deflection"}:
                raise InputError("config.channels", self.channels, "a mapping with the keys 'load' and/or 'deflection'")

    def replace(self, **changes) -> "ReductionConfig":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ files
    @classmethod
    def from_mapping(cls, doc: Mapping[str, Any], where: str = "config") -> "ReductionConfig":
        """From a dict shaped like the TOML file (docs/reduction.md "Config file")."""
        if not isinstance(doc, Mapping):
            raise InputError(where, doc, "a table")
        known = {"cell", "compliance", "confining", "material", "options"}
        unknown = set(doc) - known
        if unknown:
            key = sorted(unknown)[0]
            raise InputError(f"{where}.{key}", "(table)", "one of the tables " + ", ".join(sorted(known)))
        kwargs: dict[str, Any] = {}
        if "cell" in doc:
            kwargs["cell"] = CellCalibration.from_mapping(doc["cell"], f"{where}.cell")
        if "compliance" in doc:
            kwargs["compliance"] = CellCompliance.from_mapping(doc["compliance"], f"{where}.compliance",
                                                               fit=fit_compliance)
        if "confining" in doc:
            k = KeyedMapping(doc["confining"], f"{where}.confining")
            kwargs["sigma3"] = confining_from_keyed(k)
            pc = k.text("pressure channel")
            if pc is not None:
                kwargs["pressure_channel"] = pc
            k.check_all_used()
        if "material" in doc:
            k = KeyedMapping(doc["material"], f"{where}.material")
            kwargs["material"] = MaterialProperties(
                specific_gravity=k.quantity("specific gravity", "dimensionless"),
                water_content=k.quantity("water content", "dimensionless"),
                dry_mass=k.quantity("dry mass", "mass"))
            k.check_all_used()
        if "options" in doc:
            k = KeyedMapping(doc["options"], f"{where}.options")
            for name in ("shunt", "load_zero", "deflection_zero", "galvanometer_delay", "friction_model",
                         "strain_reference", "eq11_modulus"):
                v = k.text(name.replace("_", " "))
                if v is not None:
                    kwargs[name] = v
            for name, dim in (("settle", "time"), ("paper_width", "length"), ("rest_ram_force", "force"),
                              ("reading_resolution", "length")):
                v = k.quantity(name.replace("_", " "), dim)
                if v is not None:
                    kwargs[name] = v
            for name in ("shunt_tolerance", "min_pulse_fraction", "noise_factor", "failure_strain",
                         "sigma3_tolerance", "resolution_tolerance"):
                v = k.raw(name.replace("_", " "))
                if v is not None:
                    kwargs[name] = number(v, f"{where}.options.{name}")
            v = k.raw("last cycles")
            if v is not None:
                kwargs["last_cycles"] = v
            for name in ("pulse_window", "shunt_window"):
                v = k.quantities(name.replace("_", " "), "time")
                if v is not None:
                    kwargs[name] = tuple(v)
            k.check_all_used()
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> "ReductionConfig":
        """Read a TOML config file (tables ``[cell]``, ``[compliance]``, ``[confining]``,
        ``[material]``, ``[options]``)."""
        p = Path(path)
        try:
            doc = tomllib.loads(p.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InputError("--config", str(p), f"a readable TOML file ({exc})") from None
        return cls.from_mapping(doc, p.name)

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary of the options (the resolved cell and compliance are reported apart)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in ("cell", "compliance", "material", "sigma3", "channels")}
        if isinstance(out["reading_resolution"], Mapping):
            out["reading_resolution"] = dict(out["reading_resolution"])
        for k in ("pulse_window", "shunt_window"):
            if out[k] is not None:
                out[k] = list(out[k])
        return out
