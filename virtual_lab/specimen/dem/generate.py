"""Random polydisperse packings by isotropic compression from a gas (issue 14, item 2).

The recipe of the DEM literature (Thornton 2000; Agnolin & Roux 2007, Phys. Rev. E 76, 061302):

1. **Gas**: the radii of the PSD (:func:`~.packing.sample_radii`) placed at random without
   overlap in a cubic periodic cell at solid fraction ``gas_fraction`` (random sequential
   addition, largest spheres first), all at rest.
2. **Compression**: the cell is compressed isotropically with the contact friction set to
   ``prep_friction`` (the knob of the density: f = 0 gives the densest random packing, a high f a
   loose one) in moves of linear strain ``first_step`` at the strain rate of the inertial number
   I = ε̇ d √(ρ/σ3) = ``inertial_number``, each followed by a relaxation (at most
   ``relax_steps``; not after a move that leaves the mean stress below ``settle_from`` · σ3: a
   gas has nothing to settle, and those relaxations were half the compression's steps), until
   the relaxed mean stress p reaches ``handover`` · σ3.  A move after
   which p exceeds ``overshoot`` · σ3 is undone exactly (restart file) and quartered: the moves
   refine by themselves as the gas jams.
3. **Servo**: the cell servo (:mod:`.servo`) brings the three normal stresses to σ3 to its
   criterion; then the friction is set to the material's ``friction`` and the servo runs again
   (a contact beyond the new Coulomb limit slides).

**Dense packings** (``prep_friction`` = 0 below a material friction > 0; ``method="overcompress"``,
opt-in: ``auto`` stays ``servo``, which reproduces the packings made before; the overcompression's
servo runs at the gain ``SERVO_GAIN["overcompress"]`` = 0.25: at the gain 1 of its first version
the continuous servo at 16 σ3 went into a limit cycle on some seeds and never settled, see
:data:`SERVO_GAIN`): steps 2–3 above (``method="servo"``, the dense
packings made before) spend nearly all their steps in the frictionless servo at σ3: a frictionless
packing compressed at I = 1e-2 carries a dynamic pressure and, held, relaxes towards zero pressure
(0.95 σ3 to 0.30 σ3 in 120,000 steps, 500 spheres), so the servo creeps towards jamming, and near
jamming its shear stiffness is 1/25 of its bulk stiffness (probed), so every correction of a 1–3 %
deviatoric stress error rearranges it (docs/dem.md, "Dense packings made faster").  Instead:

2'. the gas is compressed frictionless to ``jam_factor`` · σ3 (step 2 with that target, the rate
    at its inertial number), where the packing is jammed well past its jamming point, and the
    servo settles it there (unbalanced force to the servo's criterion, stresses to
    ``jam_stress_tol`` = 1 %);
3'. it is unloaded isotropically to σ3 in moves of the Hertzian strain ε_c (1 − (p/σ3)^{2/3})
    (ε_c the contact strain at σ3, :func:`~.servo.contact_strain`), each relaxed with the cell held
    to the servo's unbalanced-force criterion, until the mean stress is within ``unload_tol`` of
    σ3 (2–3 moves for 500 spheres); the contact network stays jammed on the way;
4'. the friction is set to the material's and the servo brings the three stresses to σ3 to the
    same criterion as before (the last 1–3 % of the deviatoric error is then taken by the
    tangential springs: a few hundred steps instead of rearrangements).

The result is a :class:`~.packing.Packing` at σ3 with the LAMMPS restart of its state (contact
history included), its reference cell the cell at σ3 (strains of a test count from there), and in
its metadata the PSD, the seed, the preparation friction, the material, σ3, the servo's reports
and the description (void ratio, coordination, fabric).  Same inputs, same ranks: bit-identical
packing (the gas is drawn from ``numpy.random.default_rng(seed)``; LAMMPS is deterministic).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import InputError, VirtualLabError
from .packing import PSD, Packing, describe, parse_psd, sample_radii
from .servo import Servo, ServoSettings, contact_strain

#: particles of a random packing: below 50 the cell is barely longer than two diameters (30
#: spheres of one seed never settled at sigma3 within 2e6 steps)
MIN_PARTICLES, MAX_PARTICLES = 50, 2_000_000

#: the time step of the preparation, as a fraction of √(m_min / k_max) (see random_packing)
PREP_DT_FRACTION = 0.25


#: the dense preparation (module docstring): the frictionless gas is jammed at this multiple of
#: sigma3, then unloaded (16: the servo there took 11,600-12,500 steps on 500 spheres, against
#: 162,400-401,400 at sigma3; docs/dem.md, "Dense packings made faster")
JAM_FACTOR = 16.0
METHODS = ("auto", "servo", "overcompress")

#: the gain of the preparation's continuous servo per method.  The servo's Jacobian is the
#: Hertzian estimate at the start pressure and is not updated on the continuous path, so a chunk
#: (100 steps) of gain · J⁻¹ (σ_target − σ) is stable only while gain · k_true / k_est < 2; at
#: 16 sigma3 the frictionless packings measured k_true / k_est ≈ 2 (a chunk from 12.0 sigma3
#: reached 20.3 sigma3 aiming at 16): with gain 1 the moves alternated in sign, the stress
#: swinging between 9.5 and 22.5 sigma3 for 350,000 steps (60 spheres, seed 1) — the stall of
#: the overcompression's unsettled seeds.  0.25 leaves a factor 8 (docs/dem.md, "Dense packings:
#: a stable servo").  ``servo`` keeps 1.0, the gain of every packing made before.
SERVO_GAIN = {"servo": 1.0, "overcompress": 0.25}


class PackingFailed(VirtualLabError):
    """The compressed gas did not settle at sigma3 within the servo's budget."""


def gas(radii: np.ndarray, solid_fraction: float, rng: np.random.Generator, max_tries: int = 10_000):
    """(positions (n, 3) [m], box (3,) [m]): the spheres at random without overlap in a cubic
    periodic cell of the given solid fraction (random sequential addition on a cell grid)."""
    radii = np.asarray(radii, float)
    if not 0.0 < solid_fraction <= 0.35:
        raise InputError("gas_fraction", solid_fraction, "0 < fraction <= 0.35 (random sequential addition)")
    volume = float(np.sum(4.0 / 3.0 * np.pi * radii**3)) / solid_fraction
    L = volume ** (1.0 / 3.0)
    rmax = float(radii.max())
    if L <= 4.0 * rmax:
        raise InputError("particles", radii.size, "more particles: the cell must be longer than two largest diameters")
    ncell = max(1, int(L // (2.0 * rmax)))
    size = L / ncell
    grid: dict[tuple, list[int]] = {}
    pos = np.empty((radii.size, 3))
    order = np.argsort(-radii, kind="stable")
    for count, i in enumerate(order):
        for _ in range(max_tries):
            x = rng.random(3) * L
            c = tuple((x // size).astype(int) % ncell)
            near = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                    for j in grid.get(((c[0] + dx) % ncell, (c[1] + dy) % ncell, (c[2] + dz) % ncell), ())]
            if near:
                d = pos[near] - x
                d -= L * np.round(d / L)
                if np.any(np.einsum("ij,ij->i", d, d) < (radii[near] + radii[i]) ** 2):
                    continue
            pos[i] = x
            grid.setdefault(c, []).append(int(i))
            break
        else:  # pragma: no cover - at solid fractions <= 0.35 a free place is found at once
            raise RuntimeError(f"no free place for sphere {count} of {radii.size}")
    return pos, np.full(3, L)


def random_packing(psd, particles: int, seed: int, *, modulus: float, poisson: float, friction: float,
                   sigma3: float, prep_friction: float | None = None, gas_fraction: float = 0.25,
                   inertial_number: float = 1e-2, first_step: float = 0.02, chunk_steps: int = 200,
                   relax_steps: int = 4000, handover: float = 0.5, overshoot: float = 2.0, settle_from: float = 0.01,
                   max_steps: int = 5_000_000, settings: ServoSettings | None = None,
                   engine_options: dict | None = None, progress=None, method: str = "auto",
                   jam_factor: float = JAM_FACTOR, jam_stress_tol: float = 0.01, unload_tol: float = 0.02, unload_moves: int = 10,
                   unload_relax_steps: int = 200_000, servo_gain: float | None = None,
                   jam_force_tol: float | None = None, unload_friction: bool = False) -> Packing:
    """A random packing of ``particles`` spheres of the PSD ``psd`` (a :class:`~.packing.PSD` or
    its text, :func:`~.packing.parse_psd`) compressed to the confining pressure ``sigma3`` [Pa]
    with the contact friction ``prep_friction`` (default: ``friction``), then given the material
    (``modulus`` E [Pa], ``poisson`` ν, ``friction`` f); see the module docstring.  ``progress``:
    optional callable(text) told of each stage.  ``method``: ``servo`` (steps 2–3 of the module
    docstring), ``overcompress`` (the dense preparation 2'–4', frictionless ``prep_friction`` and a
    material ``friction`` > 0 only; opt-in) or ``auto`` (``servo``, the packings made before).
    ``servo_gain``: the gain of the preparation's continuous servo (:class:`~.servo.ServoSettings`
    ``gain``; default :data:`SERVO_GAIN` of the method; only without ``settings``).
    ``jam_force_tol``: the unbalanced-force criterion of the overcompression's servo at
    ``jam_factor`` · σ3 (default: the servo's ``force_tol``, that of the packings made before); the
    unloading and the servo at σ3 keep the servo's own criterion.  ``unload_friction``: give the
    packing the material's friction before the unloading 3' instead of after it (a frictionless
    packing of 8,000 spheres held at σ3 did not settle to the criterion within 200,000 steps:
    docs/dem.md, "Dense packings of 8,000 spheres")."""
    from .engine import LammpsEngine

    psd = parse_psd(psd) if not isinstance(psd, PSD) else psd
    if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) or not MIN_PARTICLES <= int(particles) <= MAX_PARTICLES:
        raise InputError("particles", particles, f"an integer {MIN_PARTICLES} <= N <= {MAX_PARTICLES}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise InputError("seed", seed, "an integer >= 0")
    for name, value, ok, allowed in (
            ("modulus", modulus, lambda v: v > 0, "E > 0"),
            ("poisson", poisson, lambda v: 0 <= v < 0.5, "0 <= nu < 0.5"),
            ("friction", friction, lambda v: v >= 0, "f >= 0"),
            ("sigma3", sigma3, lambda v: v > 0, "a confining pressure > 0 (a random packing needs one)"),
            ("prep_friction", friction if prep_friction is None else prep_friction, lambda v: v >= 0, "f >= 0"),
            ("inertial_number", inertial_number, lambda v: 0 < v <= 0.1, "0 < I <= 0.1"),
            ("handover", handover, lambda v: 0 < v < 1, "0 < fraction < 1"),
            ("jam_factor", jam_factor, lambda v: 2 <= v <= 1000, "2 <= factor <= 1000"),
            ("unload_tol", unload_tol, lambda v: 0 < v < 0.5, "0 < tolerance < 0.5"),
            ("jam_stress_tol", jam_stress_tol, lambda v: 0 < v < 0.5, "0 < tolerance < 0.5"),
            ("servo_gain", 1.0 if servo_gain is None else servo_gain, lambda v: 0 < v <= 1, "0 < gain <= 1"),
            ("jam_force_tol", 1e-4 if jam_force_tol is None else jam_force_tol, lambda v: 0 < v < 0.5,
             "0 < unbalanced-force ratio < 0.5")):
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and ok(value)):
            raise InputError(name, value, allowed)
    prep = float(friction if prep_friction is None else prep_friction)
    if method not in METHODS:
        raise InputError("method", method, "one of " + ", ".join(METHODS))
    dense = prep == 0.0 and float(friction) > 0.0
    if unload_friction not in (True, False):
        raise InputError("unload_friction", unload_friction, "True or False")
    if unload_friction and method != "overcompress":
        raise InputError("unload_friction", unload_friction, "only with method='overcompress' (it unloads)")
    if method == "overcompress" and not dense:
        raise InputError("method", method, "overcompress only with prep_friction 0 and a friction > 0 "
                         f"(here prep_friction {prep!r}, friction {float(friction)!r})")
    overcompress = method == "overcompress"  # opt-in: auto stays servo, the packings made before
    if servo_gain is not None and settings is not None:
        raise InputError("servo_gain", servo_gain, "not with settings (give the gain in settings)")
    gain = float(SERVO_GAIN["overcompress" if overcompress else "servo"] if servo_gain is None else servo_gain)
    tell = progress or (lambda text: None)
    rng = np.random.default_rng(int(seed))
    radii = sample_radii(psd, int(particles), rng)
    positions, box = gas(radii, gas_fraction, rng)
    # the preparation's own strain path is no test: its moves need not follow the tangential
    # law to 1e-5 (ServoSettings.path_accuracy), which would make them 100 times longer
    # nor need its servo creep towards sigma3 at the inertial number of a test (1e-3): at 1e-2,
    # the compression's own rate, the servo of the 500-sphere packing took 31,900 steps instead
    # of 159,200 and gave the same density and coordination (docs/dem.md, "Packings")
    servo_settings = settings or ServoSettings(path="continuous", stress_tol=1e-3, path_accuracy=1e-3, gain=gain,
                                                   max_steps=2_000_000, flow_strain=0.2, inertial_number=1e-2)
    # the engine's time step is sized for overlaps of 1 % of a radius (LammpsEngine._time_step);
    # the preparation stays below 2 sigma3, where the mean overlap is 0.16 % of a radius at 30 psi
    # for E = 10e6 psi (Hertzian stiffness 2.5 times smaller): dt_fraction 0.25 is 0.16 of
    # √(m/k) at those contacts, within the usual stable 0.1-0.2; the 500-sphere packing came out
    # with the density and coordination of the 0.15 run (docs/dem.md, "Packings")
    options = {"dt_fraction": PREP_DT_FRACTION, **(engine_options or {})}
    engine = LammpsEngine(positions, radii, box, modulus=modulus, poisson=poisson, friction=prep, **options)
    try:
        # 2. compression (to jam_factor · sigma3 for the dense preparation)
        target_p = float(jam_factor) * float(sigma3) if overcompress else sigma3
        tell(f"compressing {radii.size} spheres from a gas at solid fraction {gas_fraction}"
             + (f" to {float(jam_factor):g} sigma3" if overcompress else ""))
        compression = _compress(engine, radii, target_p, inertial_number, first_step, chunk_steps, relax_steps,
                                handover, overshoot, settle_from, max_steps, 10 * servo_settings.force_tol)
        servo = Servo(engine, servo_settings)
        reports = []
        extra = {}
        if overcompress:
            eps_c = _contact_strain_of(engine, radii, target_p, modulus, poisson)
            tell(f"servo to {float(jam_factor):g} sigma3 without friction (after {engine.steps} steps, "
                 f"{compression['moves']} moves)")
            # the jammed state is an intermediate one: its stresses need not be within 1e-3 of
            # each other (the friction servo at sigma3 takes the deviatoric error), only settled;
            # to 1e-3 the 60-sphere seed 1 did not settle there within 2e6 steps
            jam_settings = dataclasses.replace(servo_settings, stress_tol=max(servo_settings.stress_tol, jam_stress_tol))
            if jam_force_tol is not None:
                jam_settings = dataclasses.replace(jam_settings, force_tol=float(jam_force_tol))
            jam_servo = Servo(engine, jam_settings)
            reports.append(jam_servo.solve(np.full(3, target_p), eps_c).to_dict())
            if not reports[-1]["converged"]:
                raise PackingFailed(f"the frictionless packing did not settle at {float(jam_factor):g} sigma3 "
                                    f"({reports[-1]['reason']}); try another seed or more particles")
            if unload_friction:
                engine.set_friction(float(friction))
            tell(f"unloading to sigma3 (after {engine.steps} steps"
                 + (f", with the material friction {friction})" if unload_friction else ")"))
            extra["unloading"] = _unload(engine, radii, float(sigma3), modulus, poisson, servo_settings.force_tol,
                                         float(unload_tol), int(unload_moves), int(unload_relax_steps))
            engine.set_friction(float(friction))
            eps_c = _contact_strain_of(engine, radii, sigma3, modulus, poisson)
            servo = Servo(engine, servo_settings)  # the tangent of the frictional packing at sigma3
            tell(f"servo to sigma3 with the material friction {friction} (after {engine.steps} steps)")
            reports.append(servo.solve(np.full(3, float(sigma3)), eps_c).to_dict())
        else:
            pk = _packing_of(engine, {})
            desc = describe(pk)
            eps_c = contact_strain(sigma3, float(np.mean(radii)), modulus, poisson, desc["coordination"],
                                   desc["solid_fraction"])
            target = np.full(3, float(sigma3))
            tell(f"servo to sigma3 with the preparation friction {prep} (after {engine.steps} steps, "
                 f"{compression['moves']} moves)")
            reports.append(servo.solve(target, eps_c).to_dict())
            if prep != float(friction):
                engine.set_friction(float(friction))
                tell(f"servo to sigma3 with the material friction {friction}")
                reports.append(servo.solve(target, eps_c).to_dict())
        tell(f"settled at sigma3 after {engine.steps} steps")
        if not reports[-1]["converged"]:
            raise PackingFailed(f"the packing did not settle at sigma3 ({reports[-1]['reason']}); "
                                "try another seed or more particles")
        path = engine.save_state("packing")
        with open(path, "rb") as fh:
            restart = fh.read()
        meta = {"kind": "random", "psd": psd.to_dict(), "particles": int(particles), "seed": int(seed),
                "prep_friction": prep, "gas_fraction": float(gas_fraction), "inertial_number": float(inertial_number),
                "compression": compression, "dt_fraction": float(options["dt_fraction"]),
                "settle_from": float(settle_from),
                "material": {"modulus": float(modulus), "poisson": float(poisson), "friction": float(friction)},
                "sigma3": float(sigma3), "steps": int(engine.steps), "ranks": int(engine.ranks),
                "servo": reports,
                # how it was made: "servo" for every packing made before 2026-12-25 (their files
                # have no "method"); "overcompress": the dense preparation (module docstring)
                "method": "overcompress" if overcompress else "servo", **extra}
        if overcompress:
            meta.update({"jam_factor": float(jam_factor), "jam_stress_tol": float(jam_stress_tol),
                         "unload_tol": float(unload_tol)})
            if jam_force_tol is not None:  # packings made before 2026-12-25 13:00 have the servo's
                meta["jam_force_tol"] = float(jam_force_tol)
            if unload_friction:  # packings made before 2026-12-25 13:30 were unloaded frictionless
                meta["unload_friction"] = True
        if settings is None and (overcompress or gain != SERVO_GAIN["servo"]):
            # packings made before this option (2026-12-25) have no "servo_gain": theirs was 1.0
            meta["servo_gain"] = gain
        packing = _packing_of(engine, meta, restart)
        packing.metadata["description"] = describe(packing)
        return packing
    finally:
        engine.close()


def _compress(engine, radii, target_p, inertial_number, first_step, chunk_steps, relax_steps, handover, overshoot,
              settle_from, max_steps, calm) -> dict:
    """Step 2 of the module docstring with the target pressure ``target_p`` [Pa]: compression in
    isotropic moves, each followed by a relaxation; a move that overshoots (relaxed mean stress
    above overshoot · target) is undone from its restart and quartered, so the steps refine by
    themselves near jamming.  Returns {moves, undone}."""
    d = 2.0 * float(np.mean(radii))
    rate = inertial_number / (d * math.sqrt(engine.density / target_p))
    step = float(first_step)
    compression = {"moves": 0, "undone": 0}
    while True:
        if engine.steps > max_steps:
            raise PackingFailed(f"the gas did not jam within {max_steps} steps")
        before = engine.save_state("compress")
        engine.move(np.full(3, step), max(chunk_steps, int(math.ceil(step / (rate * engine.dt)))))
        state = engine.measure()
        if float(np.mean(state["stress"])) >= settle_from * target_p:
            state = _settle(engine, relax_steps)
        p = float(np.mean(state["stress"]))
        compression["moves"] += 1
        if p > overshoot * target_p:
            engine.load_state(before)
            step *= 0.25
            compression["undone"] += 1
            continue
        if p >= handover * target_p:
            # a packing held by the transient chains of a compression unjams as it settles:
            # judge it settled to the servo's criterion
            settled = _settle(engine, 2 * relax_steps, calm=calm)
            if float(np.mean(settled["stress"])) >= handover * target_p:
                return compression


def _contact_strain_of(engine, radii, pressure, modulus, poisson) -> float:
    """The Hertzian contact strain at ``pressure`` for the engine's current Z and φ."""
    desc = describe(_packing_of(engine, {}))
    return contact_strain(pressure, float(np.mean(radii)), modulus, poisson, desc["coordination"],
                          desc["solid_fraction"])


def _unload(engine, radii, sigma3, modulus, poisson, force_tol, tol, moves, relax_steps) -> dict:
    """Step 3' of the module docstring: isotropic moves of ε_c (1 − (p/σ3)^{2/3}) (Hertz: p ∝
    (ε − ε_J)^{3/2}, and the cell strain from jamming is the contact strain within 4 % on 500
    spheres), each over 400 steps per ε_c (at least 200), relaxed with the cell held to
    ``force_tol``, until |p/σ3 − 1| <= ``tol``.  Returns {moves, steps, pressure (relative)}."""
    steps0 = engine.steps
    state = engine.measure()
    done = 0
    while True:
        ratio = float(np.mean(state["stress"])) / sigma3
        if abs(ratio - 1.0) <= tol and state["unbalanced"] <= force_tol:
            break
        if done >= moves:
            raise PackingFailed(f"the jammed packing did not unload to sigma3 within {moves} moves "
                                f"(mean stress {ratio:.4g} sigma3)")
        eps_c = _contact_strain_of(engine, radii, sigma3, modulus, poisson)
        de = eps_c * (1.0 - max(ratio, 0.0) ** (2.0 / 3.0))
        engine.move(np.full(3, de), max(200, int(math.ceil(400.0 * abs(de) / eps_c))))
        state = _settle(engine, relax_steps, chunk=500, calm=force_tol)
        done += 1
        if state["unbalanced"] > force_tol:
            raise PackingFailed(f"the unloaded packing did not settle within {relax_steps} steps "
                                f"(unbalanced force {state['unbalanced']:.3g})")
    return {"moves": done, "steps": engine.steps - steps0, "pressure": float(np.mean(state["stress"])) / sigma3}


def _settle(engine, steps: int, chunk: int = 200, calm: float = 1e-2) -> dict:
    """Run with the cell held (Cundall damping and drag) up to ``steps`` steps or until the
    unbalanced-force ratio is below ``calm``; the last measurement."""
    state = engine.measure()
    run = 0
    while run < steps and state["unbalanced"] > calm:
        engine.run(chunk)
        run += chunk
        state = engine.measure()
    return state


def _packing_of(engine, meta: dict, restart: bytes | None = None) -> Packing:
    """The engine's current state as a packing whose reference cell is the current cell."""
    pos, rad = engine.gather()
    box = engine.box()
    return Packing(pos, rad, box, box.copy(), meta, restart)


def make_packing(*, lattice: str | None = None, cells: int = 2, radius: float = 0.00254, particles: int | None = None,
                 psd=None, seed: int | None = None, modulus: float, poisson: float, friction: float, sigma3: float,
                 prep_friction: float | None = None) -> Packing:
    """A packing from its parameters, as ``virtual-lab packing make`` and a protocol's ``specimen
    model=dem`` line give them: a regular ``lattice`` (``cells``, ``radius`` [m]; no LAMMPS needed)
    or a random packing of ``particles`` spheres of the PSD ``psd`` with ``seed`` compressed to
    ``sigma3`` [Pa]; the material (``modulus`` [Pa], ``poisson``, ``friction``) goes with it."""
    from .packing import lattice_packing

    if (lattice is None) == (particles is None):
        raise InputError("packing", {"lattice": lattice, "particles": particles},
                         "either a lattice or a number of particles (with psd and seed)")
    for name, value, ok, allowed in (("modulus", modulus, lambda v: v > 0, "E > 0"),
                                     ("poisson", poisson, lambda v: 0 <= v < 0.5, "0 <= nu < 0.5"),
                                     ("friction", friction, lambda v: v >= 0, "f >= 0"),
                                     ("sigma3", sigma3, lambda v: v > 0, "a confining pressure > 0")):
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and ok(value)):
            raise InputError(name, value, allowed)
    if lattice is not None:
        for name, value in (("psd", psd), ("seed", seed), ("prep_friction", prep_friction)):
            if value is not None:
                raise InputError(name, value, "only with a random packing (particles)")
        packing = lattice_packing(lattice, radius, cells)
        packing.metadata.update({"material": {"modulus": float(modulus), "poisson": float(poisson),
                                              "friction": float(friction)}, "sigma3": float(sigma3)})
        packing.metadata["description"] = describe(packing)
        return packing
    if psd is None:
        raise InputError("psd", None, "a particle-size distribution with particles")
    if seed is None:
        raise InputError("seed", None, "an integer >= 0 with particles")
    return random_packing(psd, particles, seed, modulus=modulus, poisson=poisson, friction=friction, sigma3=sigma3,
                          prep_friction=prep_friction)
