"""The compiled passes of the loading chain give the doubles of the numpy code they replace.

``virtual_lab.rig._chain_kernels`` repeats, element by element, the operations of
``LoadingChain.run`` after the hydraulics (the seating load, ``TriaxialCell.force_on_specimen``,
``loading._strains_along``, σ1, ``TriaxialCell.compliance_history`` and the head movement).
Equality is exact by construction, so the tests compare bytes: one differing bit fails.  The
inputs include signed zeros, where numpy's maximum, minimum, clip and sign pick a particular
zero, and forces that sit on the levels, repeat them or lie outside them.
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.triaxial_cell import TriaxialCell, TriaxialCellParams
from virtual_lab.rig import _chain_kernels as HK
from virtual_lab.rig.grid import gradient, time_grid
from virtual_lab.rig.loading import LoadingChain, _strains_along


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _zeros_mixed(rng, x, frac=0.2):
    """x with a fraction of its elements replaced by +0 or −0."""
    x = x.copy()
    pick = rng.random(x.size) < frac
    x[pick] = np.where(rng.random(pick.sum()) < 0.5, 0.0, -0.0)
    return x


def test_numpy_helpers_pick_numpys_zero():
    vals = np.array([0.0, -0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 2.5e-300])
    a, b = np.meshgrid(vals, vals)
    a, b = a.ravel(), b.ravel()
    mx = np.array([HK._maximum(x, y) for x, y in zip(a, b)])
    mn = np.array([HK._minimum(x, y) for x, y in zip(a, b)])
    assert same(mx, np.maximum(a, b)) and same(mn, np.minimum(a, b))
    for lo, hi in ((0.0, 1.0), (-0.0, 1.0), (-1.0, 0.0), (-1.0, -0.0), (0.0, 0.0), (-0.0, 0.0)):
        assert same(np.array([HK._clip(x, lo, hi) for x in vals]), np.clip(vals, lo, hi))


@pytest.mark.parametrize("friction_model", ["regularised", "sign"])
def test_deviator_force_is_the_cells(friction_model):
    rng = np.random.default_rng(11)
    cell = TriaxialCell(TriaxialCellParams(), friction_model=friction_model)
    chain = LoadingChain.__new__(LoadingChain)
    chain.cell = cell
    for trial in range(40):
        n = int(rng.integers(2, 600))
        ram = _zeros_mixed(rng, rng.normal(size=n) * 10 ** rng.uniform(-2, 4))
        v = _zeros_mixed(rng, rng.normal(size=n) * 10 ** rng.uniform(-7, -3))
        contact = [0.0, -0.0, 25.0][trial % 3]
        sigma3 = [0.0, -0.0, 137895.0, 3.3e5][trial % 4]
        F_ram, F_dev = chain._deviator_force(ram, contact, sigma3, v)
        ref_ram = np.maximum(ram, 0.0) + contact
        ref_dev = np.maximum(cell.force_on_specimen(ref_ram, sigma3, v), 0.0)
        assert same(F_ram, ref_ram) and same(F_dev, ref_dev)
    bad = np.ones(5)
    bad[2] = np.nan
    with pytest.raises(InputError, match="piston_velocity"):  # the cell's own error
        chain._deviator_force(np.ones(5), 0.0, 1e5, bad)


@pytest.mark.parametrize("friction_model", ["regularised", "sign"])
def test_velocity_and_forces_is_the_gradient_then_the_forces(friction_model):
    """The one compiled call of a cycle (velocity_and_forces) against grid.gradient then
    _deviator_force, bit for bit, on the rig's grid (non-uniform steps in floating point) and on
    a uniform one (the two-call path), with a NaN (the cell's own error after the velocity)."""
    rng = np.random.default_rng(12)
    chain = LoadingChain.__new__(LoadingChain)
    chain.cell = TriaxialCell(TriaxialCellParams(), friction_model=friction_model)
    for t in (time_grid(4000, 2000.0), time_grid(300, 1000.0), np.arange(50) * 0.5):
        for trial in range(6):
            x = np.cumsum(rng.normal(size=t.size)) * 1e-6
            ram = _zeros_mixed(rng, rng.normal(size=t.size) * 10 ** rng.uniform(-2, 4))
            contact, sigma3 = [0.0, 25.0][trial % 2], [0.0, 137895.0, 3.3e5][trial % 3]
            v, F_ram, F_dev = chain._velocity_and_forces(x, t, ram, contact, sigma3)
            v_ref = gradient(x, t)
            ref_ram, ref_dev = chain._deviator_force(ram, contact, sigma3, v_ref)
            assert same(v, v_ref) and same(v, np.gradient(x, t)) and same(F_ram, ref_ram) and same(F_dev, ref_dev)
    x = np.zeros(4000)
    x[7] = np.nan
    with pytest.raises(InputError, match="piston_velocity"):
        chain._velocity_and_forces(x, time_grid(4000, 2000.0), np.ones(4000), 0.0, 1e5)


def _levels(rng, F_dev, npts):
    i_pk = int(np.argmax(F_dev))
    F_pk = float(F_dev[i_pk])
    lev_up = np.linspace(F_dev[0], F_pk, npts + 1)
    lev_dn = np.linspace(F_pk, F_dev[-1], npts + 1)[1:]
    e_up = np.cumsum(rng.uniform(0, 1e-5, size=(npts + 1, 2)), axis=0) * [1.0, -0.3]
    dn = e_up[-1] - np.cumsum(rng.uniform(0, 1e-5, size=(npts, 2)), axis=0) * [1.0, -0.3]
    return i_pk, F_pk, lev_up, lev_dn, e_up, dn


def test_strains_along_is_the_numpy_code():
    """Pulses with noise (the running maximum and minimum move back and forth), a flat top
    (repeated levels), zero forces of either sign, and a pulse that never unloads (the
    unloading branch's levels collapse to one value)."""
    rng = np.random.default_rng(12)
    t = np.linspace(0, 1, 900)
    for trial in range(60):
        F = 1000 * np.clip((t - 0.1) / 0.05, 0, 1) * (t < 0.4) + 1000 * np.clip(1 - (t - 0.4) / 0.08, 0, 1) * (t >= 0.4)
        F = F + rng.normal(size=t.size) * [0.0, 1.0, 30.0][trial % 3]
        if trial % 4 == 1:
            F = np.minimum(F, 700.0)  # a flat top: the peak's level repeats
        F = _zeros_mixed(rng, np.maximum(F, 0.0), 0.05)
        if trial % 10 == 9:  # no unloading: the unloading branch's levels all one value
            F = _zeros_mixed(rng, 1000 * np.clip((t - 0.1) / 0.05, 0, 1), 0.05)
        args = (F,) + _levels(rng, F, int(rng.integers(2, 60)))
        e1, e3, covered = HK.strains_along(*args)
        r1, r3 = _strains_along(*args)
        assert covered and same(e1, r1) and same(e3, r3)
    # the peak at the first sample (no pulse) is left to the numpy code, as are unsorted levels
    F = np.zeros(50)
    assert not HK.strains_along(F, *_levels(rng, F, 4))[2]
    F = np.r_[0.0, 5.0, 10.0, 4.0, 0.0]
    i_pk, F_pk, lev_up, lev_dn, e_up, dn = _levels(rng, F, 4)
    assert not HK.strains_along(F, i_pk, F_pk, lev_up[::-1].copy(), lev_dn, e_up, dn)[2]


@pytest.mark.parametrize("n, rate", [(4000, 2000.0), (701, 10_000.0)])
def test_history_tail_is_the_numpy_code(n, rate):
    rng = np.random.default_rng(13)
    for grid in ("uniform", "uneven"):
        t = time_grid(n, rate) if grid == "uniform" else np.cumsum(rng.uniform(0.5, 1.5, n)) / rate
        for params in (TriaxialCellParams(), TriaxialCellParams(bedding_time=0.3, seating_force=10.0)):
            cell = TriaxialCell(params)
            chain = LoadingChain.__new__(LoadingChain)
            chain.cell = cell
            F = _zeros_mixed(rng, np.maximum(rng.normal(size=n).cumsum() * 30, -5.0), 0.05)
            eps1 = rng.normal(size=n).cumsum() * 1e-6
            s1, u_c, head = chain._tail(t, F, eps1, 137895.0, 0.018, 0.3)
            ref_s1 = 137895.0 + F / 0.018
            ref_uc = np.asarray(cell.compliance_history(t, F), float)
            ref_uc = ref_uc - ref_uc[0]
            assert same(s1, ref_s1) and same(u_c, ref_uc) and same(head, (eps1 - eps1[0]) * 0.3 + ref_uc)


def test_channel_signal_is_output_then_calibration_step():
    """The measurement chain's one pass against the balance unit's two calls, on the chain of
    the rig file (both channels), and the unit's own errors for a bad excitation."""
    from pathlib import Path

    from virtual_lab.rig.measurement import MeasurementChain
    from virtual_lab.rig.rigfile import load_rig

    chain = MeasurementChain.from_spec(load_rig(Path(__file__).resolve().parents[3] / "rigs" / "tti-1966.toml"))
    rng = np.random.default_rng(14)
    t = time_grid(4000, 2000.0)
    for c, scale in (("load", 3000.0), ("deflection", 1e-3)):
        bal, tr = chain.balance[c], chain.transducers[c]
        for trial in range(10):
            ratio = np.asarray(tr.ratio(rng.normal(size=t.size) * scale), float)
            exc = chain.excitation(c, 3, trial, t)
            setting = [0.0, -0.0, 1.5e-5][trial % 3]
            sh0, sh1 = sorted(rng.uniform(0, 2.2, 2))
            if trial == 0:
                sh0, sh1 = float(t[100]), float(t[300])  # the window's ends on samples
            u = np.asarray(bal.output(ratio, exc, setting), float)
            ref = bal.add_calibration_step(t, u, sh0, sh1, tr.bridge, exc)
            assert same(chain._signal(c, ratio, exc, setting, t, sh0, sh1), ref)
        bad = exc.copy()
        bad[7] = -1.0
        with pytest.raises(InputError, match="excitation"):
            chain._signal(c, ratio, bad, 0.0, t, 0.5, 0.7)
    balance = chain._balance("load")
    assert chain._balance("load") == balance == chain.balance["load"].balance(chain._unloaded_ratio["load"])
