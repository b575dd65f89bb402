"""The virtual rig: hardware around a specimen, one loading cycle at a time.

=====================  ===================================================================
module                 holds
=====================  ===================================================================
:mod:`.rig`            :class:`~.rig.Rig`: state, counters and controls; composes the chains
:mod:`.loading`        the loading chain: timer → valve → hydraulics → cell → specimen
:mod:`.history`        :class:`~.history.LoadHistory`, the seam between the chains; the random streams
:mod:`.measurement`    the measurement chain: bridges → balance units → galvanometers → paper →
                       reader, burette and dial; the calibration sheet
:mod:`.cell_specimen`  the specimen in the cell (σ3, pore pressures, permanent strain)
:mod:`.rigfile`        rig files (TOML) and the typed :class:`~.rigfile.RigSpec`
:mod:`.plot`           a recorded cycle drawn as an oscillograph strip
=====================  ===================================================================

A new component goes to ``virtual_lab.hardware`` (a module with its versions, one line in
``hardware.registry``, its table in ``rigfile.SCHEMA``) and into the chain that uses it.
"""
