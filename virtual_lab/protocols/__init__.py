"""Protocols: test schedules as data, and the one engine that replays them on a rig.

=================  ==========================================================================
module             holds
=================  ==========================================================================
``parser``         protocol text → immutable steps (``load_protocol``, ``parse_protocol``)
``steps``          the step classes; each ``describe()``-s itself and yields commands
``commands``       the commands (set σ3, advance N cycles, record, read, ...): frozen data
``program``        a protocol compiled to its command stream (``compile_protocol``)
``summary``        the dry interpretation of the stream (``protocol show``: ``describe``)
``scene``          the scene's fidelity (``SceneFidelity``) and the shakedown detector
``dispatcher``     executes the stream on a rig (one ``match`` over command types)
``engine``         ``run_protocol``: specimen, rig, start block, resume, the run file
=================  ==========================================================================

The report of a run is :mod:`virtual_lab.report`.  docs/protocols.md describes the format,
the step → command table and where a new step goes.
"""
