"""Helpers of the rig tests (used by conftest.py and the tests): rig texts, a cheaper
realistic rig, specimen models.

Cost: a recorded cycle of rigs/tti-1966.toml takes ~20 ms at its 2 kHz internal rate (the
speed-error study's choice; tests/benchmarks/bench_rig.py) and grows with the rate (the hydraulics, galvanometers and reader
run at every internal sample); the realistic-rig tests run the file at ``FAST_RATE`` = 2 kHz
(20 samples per period of the 100-Hz load galvanometer and 400 per 0.2-s pulse) whatever its
default, and share cycles through session-scoped fixtures (conftest.py).

Units: NIST SP 811 (2008) Appendix B, 1 in = 0.0254 m, 1 psi = 6894.757293168 Pa.
"""

import re
from pathlib import Path

from virtual_lab.rig.rig import Rig
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

ROOT = Path(__file__).resolve().parents[3]
RIGS = ROOT / "rigs"
TTI = RIGS / "tti-1966.toml"
IDEAL = RIGS / "ideal.toml"

PSI = 6894.757293168  # [Pa]
IN = 0.0254  # [m]
LBF = 4.4482216152605  # [N]

FAST_RATE = 2000  # [Hz] internal rate of the cheaper realistic rig
SIGMA3 = 20 * PSI  # [Pa] one of the report's confining pressures (Ch IV "The Parametric Study")
DEVIATOR = 10 * PSI  # [Pa]


def tti_text() -> str:
    return TTI.read_text(encoding="utf-8")


def fast_tti_text(rate: int = FAST_RATE) -> str:
    """rigs/tti-1966.toml with its internal rate set to ``rate`` [Hz]."""
    return with_rig_setting(tti_text(), "internal_rate", rate)


def with_rig_setting(text: str, key: str, value) -> str:
    """A rig text with the value of ``[rig] key`` replaced (a string value is quoted)."""
    value = f'"{value}"' if isinstance(value, str) else repr(value)
    pat = re.compile(rf"^({key} = \{{ value = )[^,]+(,)", re.M)
    assert len(pat.findall(text)) == 1, f"the rig text has no single [rig] {key}: update with_rig_setting"
    return pat.sub(lambda m: f"{m.group(1)}{value}{m.group(2)}", text)


def specimen(E_psi: float = 10e6, array: str = "fcc", friction: float = 0.5):
    """A consistent-formulation specimen that carries the 10-psi deviator at sigma3 = 20 psi."""
    return make_model(array, "consistent", Material(E_psi * PSI, 0.2, friction, 0.1 * IN))


def make_rig(spec, seed: int = 7, E_psi: float = 10e6, sigma3: float = SIGMA3, **kw) -> Rig:
    return Rig(spec, specimen(E_psi, **kw), sigma3, seed=seed)
