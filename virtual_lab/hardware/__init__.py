"""Hardware components of the virtual TTI 1966 repetitive triaxial laboratory.

One module per physical component (cam timer and solenoid valve, hydraulics, triaxial cell,
bridges and transducers, bridge balance units, galvanometers and oscillograph paper, paper
reader, burette).  Each declares its versions (``full``, ``static``, ``ideal``, ...) in a
``VERSIONS`` mapping, collected in :mod:`.registry`; every component has an ideal (null)
version with the same interface.  Shared input checks are in :mod:`.validation`.  Modules here
import only numpy, scipy, numba and the project's shared modules (errors, events, constants).
"""
