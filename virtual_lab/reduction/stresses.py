"""Forces, stresses and strains of the specimen from the ram force and the head movement.

Deviator force (the load cell sits on the ram piston, report 99-1 Ch. IV Fig 4.8):

    F_dev = max(F_ram + W − σ3 A_p + F_f, 0)                                             (S1)
    F_f   = −(F_0 + c_p σ3) clip(v / v_b, −1, 1)        (friction_model = "velocity")
    F_f   = −F_c on the loading branch, +F_c on the unloading branch, 0 at rest ("branch")

with W the weight of piston and head, A_p the piston area (the cell pressure pushes the piston
out: the *uplift* σ3 A_p), v the head velocity (downward positive).  The piston cannot pull the
head, hence the max.

Stresses on the current section A = V/H (specimen volume from the burette, height from the dial):

    q = σ1 − σ3 = F_dev / A,   σ1 = σ3 + q                                                 (S2)

Strain of the specimen, compression positive, from the rest level before the pulse:

    ε(t) = [Δh(t) − (δ_c(F_dev(t)) − δ_c(F_rest))] / H_ref                               (S3)

with Δh the head movement, δ_c the static cell compliance and H_ref the initial height H0
(``strain_reference = "initial"``, the engineering strain of the report) or the height at the
cycle ("current").

Stress invariants at the peak (universal model): θ = σ1 + 2σ3, τ_oct = (√2/3)(σ1 − σ3).     (S4)

References
----------
Report 99-1, Ch. IV "Triaxial compression cells"; Ch. V "Elastic Strain in the Triaxial Cell";
NCHRP 1-28A (2004) for θ and τ_oct of the universal model.
"""

from __future__ import annotations

import math

import numpy as np

from virtual_lab.records import CellCalibration

SQRT2_3 = math.sqrt(2.0) / 3.0


def friction_force(cell: CellCalibration, sigma3: float, head_velocity: np.ndarray | None = None,
                   branch: np.ndarray | None = None) -> np.ndarray | float:
    """F_f of Eq S1 [N]: from the head velocity [m/s] (regularised sign), or from a branch code
    array (+1 loading, −1 unloading, 0 rest) when ``branch`` is given."""
    Fc = cell.friction + cell.friction_per_pressure * max(sigma3, 0.0)
    if Fc == 0.0:
        return 0.0
    if branch is not None:
        return -Fc * np.asarray(branch, dtype=float)
    return -Fc * np.clip(np.asarray(head_velocity, dtype=float) / cell.friction_velocity_band, -1.0, 1.0)


def deviator_force(ram_force, sigma3: float, cell: CellCalibration, friction=0.0) -> np.ndarray:
    """Eq S1: deviator force on the specimen [N] from the ram force [N], σ3 [Pa] and the cell."""
    F = np.asarray(ram_force, dtype=float) + cell.head_weight - sigma3 * cell.piston_area + friction
    return np.maximum(F, 0.0)


def deviator_stress(deviator_force, area: float) -> np.ndarray:
    """Eq S2: q = F_dev / A [Pa]; area [m^2] > 0."""
    return np.asarray(deviator_force, dtype=float) / area


def axial_strain(head_movement, cell_deflection, height: float) -> np.ndarray:
    """Eq S3: ε = (Δh − δ_c) / H [-]; head movement and cell deflection [m] from rest, H [m]."""
    return (np.asarray(head_movement, dtype=float) - cell_deflection) / height


def invariants(sigma1: float, sigma3: float) -> tuple[float, float]:
    """Eq S4: (θ, τ_oct) [Pa] of an axisymmetric state σ1, σ2 = σ3."""
    return sigma1 + 2.0 * sigma3, SQRT2_3 * (sigma1 - sigma3)
