"""Small-strain moduli of a DEM specimen at a hydrostatic state, and their power law in the mean
stress (issue 14, item 3, random packings).

:func:`small_strain_moduli` brings the specimen to the hydrostatic stress p (its own servo and
criterion), relaxes it further to an unbalanced-force ratio ``force_tol``, and measures its
tangent stiffness J = dσ_i/dε_j (3×3) by three probe moves of ``probe_strain`` times the
contact strain, each relaxed to the same criterion and undone from a restart
(:meth:`~.servo.Servo.probe`).  From J:

* the bulk modulus K = Σ_ij J_ij / 9 (the response to an isotropic strain increment);
* from the compliance S = J⁻¹, the Young's modulus along the loading axis E = 1/S_zz (lateral
  stresses held, as in a triaxial test) and ν = −S_xz / S_zz.

Hertzian effective-medium theory (Walton 1987; Digby 1981) gives K ∝ (Z φ)^{2/3} p^{1/3}: the
exponent 1/3 at constant coordination Z, more when Z grows with p (Makse et al. 1999,
Phys. Rev. Lett. 83, 5070).  :func:`power_law` fits log modulus against log p;
:func:`emt_exponent` is the exponent that theory gives with the coordination measured at the
end pressures.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import InputError
from .packing import Packing, describe
from .servo import Servo, ServoSettings


def small_strain_moduli(model, pressure: float, *, probe_strain: float = 0.05, force_tol: float = 1e-5,
                        max_relax_steps: int = 200_000) -> dict | None:
    """Moduli of ``model`` (a :class:`~.model.DemSpecimen`) at the hydrostatic ``pressure`` [Pa]
    (module docstring), or None when the servo did not converge there.  Returns ``E``, ``K``
    [Pa], ``nu``, ``jacobian`` (3×3) [Pa], ``stress`` (3,) [Pa], ``coordination``,
    ``mechanical_coordination``, ``rattlers``, ``solid_fraction`` of the state at p, and
    ``steps`` (time steps run)."""
    if not (isinstance(pressure, (int, float)) and math.isfinite(pressure) and pressure > 0):
        raise InputError("pressure", pressure, "a mean stress > 0 [Pa]")
    if not (0 < probe_strain <= 0.5):
        raise InputError("probe_strain", probe_strain, "0 < fraction of the contact strain <= 0.5")
    steps0 = model.engine.steps
    if not bool(model.hydrostatic(float(pressure))[0]):
        return None
    probe = Servo(model.engine, ServoSettings(force_tol=force_tol, max_relax_steps=max_relax_steps,
                                              probe_strain=probe_strain))
    base, _ = probe.relax()
    pos, rad = model.engine.gather()
    box = model.engine.box()
    desc = describe(Packing(pos, rad, box, box.copy()))
    jac = probe.probe(model._contact_strain(float(pressure)))
    comp = np.linalg.inv(jac)
    return {"pressure": float(pressure), "E": float(1.0 / comp[2, 2]), "nu": float(-comp[0, 2] / comp[2, 2]),
            "K": float(np.sum(jac) / 9.0), "jacobian": jac.tolist(), "stress": [float(s) for s in base["stress"]],
            "unbalanced": float(base["unbalanced"]), "coordination": desc["coordination"],
            "mechanical_coordination": desc["mechanical_coordination"], "rattlers": desc["rattlers"],
            "solid_fraction": desc["solid_fraction"], "steps": int(model.engine.steps - steps0)}


def power_law(pressures, moduli) -> dict:
    """Least-squares fit log M = log A + n log p: ``exponent`` n, its standard error ``stderr``
    (0 with two points), ``max_rel_residual`` the largest |M/fit − 1|."""
    x, y = np.log(np.asarray(pressures, float)), np.log(np.asarray(moduli, float))
    if x.size < 2 or not np.all(np.isfinite(y)) or np.ptp(x) == 0:
        raise InputError("moduli", list(np.exp(y)), "positive moduli at two or more distinct pressures")
    A = np.vstack([x, np.ones_like(x)]).T
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    resid = y - A @ coef
    se = math.sqrt(float(resid @ resid) / (x.size - 2) / float(((x - x.mean()) ** 2).sum())) if x.size > 2 else 0.0
    return {"exponent": float(coef[0]), "stderr": se, "max_rel_residual": float(np.max(np.abs(np.expm1(resid))))}


def emt_exponent(p_low: float, p_high: float, z_low: float, z_high: float, phi_low: float = 1.0,
                 phi_high: float = 1.0) -> float:
    """The exponent of Hertzian effective-medium theory between two pressures,
    K ∝ (Z φ)^{2/3} p^{1/3}, with the coordination (and solid fraction) measured at each."""
    return 1.0 / 3.0 + (2.0 / 3.0) * math.log((z_high * phi_high) / (z_low * phi_low)) / math.log(p_high / p_low)
