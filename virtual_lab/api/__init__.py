"""The public Python API behind the package root (``virtual_lab.Rig``, ``run_protocol``,
``read_record``, ``reduce``); ``virtual_lab.Specimen`` lives in :mod:`virtual_lab.specimen.specimen`.

- :mod:`.rig`  -- :class:`~.rig.Rig`: the rig of :mod:`virtual_lab.rig` built from a rig file
  around a ``virtual_lab.Specimen`` or any specimen model, quantities with units accepted
- :mod:`.runs` -- :func:`~.runs.run_protocol`, :func:`~.runs.read_record`, :func:`~.runs.reduce`
- :mod:`.paths` -- where a relative rig or protocol path is looked for

Each module imports the heavy packages it wraps only where it needs them (reducing a record
never loads the rig).  docs/api.md is the guide.
"""
