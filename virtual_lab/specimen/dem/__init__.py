"""The DEM specimen on LAMMPS (issue 14): packings, the cell servo and the specimen model.

Modules: :mod:`.engine` (the only one importing lammps), :mod:`.packing` (lattices, PSDs,
description, file), :mod:`.generate` (random packings by isotropic compression),
:mod:`.servo` (quasi-static stress control), :mod:`.model` (:class:`~.model.DemSpecimen`, the
``SpecimenModel``), :mod:`.parallel` (curves under ``mpiexec``), :mod:`.surrogate` (the
deformation hypothesis calibrated on DEM responses), :mod:`.table` (the interpolation table),
:mod:`.hybrid` (the calibration, ``auto``'s choice, the DEM with its surrogate),
:mod:`.permanent` (permanent strain against load cycles).  Importing this package does not
import LAMMPS.  See docs/dem.md.
"""
