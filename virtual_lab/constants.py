"""Unit factors and physical constants shared by every layer (no imports, no dependencies).

Each factor converts to SI: ``value_si = value * FACTOR`` (``30 * PSI`` is 30 psi in Pa).

References
----------
NIST Special Publication 811 (2008), Appendix B: 1 in = 0.0254 m exactly, 1 ft = 0.3048 m
exactly, 1 lb (mass) = 0.453 592 37 kg exactly, standard gravity 9.806 65 m/s² exactly,
hence 1 lbf = 4.448 221 615 260 5 N and 1 psi = 6894.757 293 168 361 Pa.
"""

INCH = 0.0254  # [m]
FOOT = 0.3048  # [m]
POUND_MASS = 0.45359237  # [kg]
STANDARD_GRAVITY = 9.80665  # [m/s^2]
POUND_FORCE = 4.4482216152605  # [N] = POUND_MASS * STANDARD_GRAVITY
KIP = 1e3 * POUND_FORCE  # [N]
PSI = POUND_FORCE / INCH**2  # [Pa]
KSI = 1e3 * PSI  # [Pa]
PCF = POUND_MASS / FOOT**3  # [kg/m^3] pound (mass) per cubic foot
WATER_DENSITY = 1000.0  # [kg/m^3] nominal, as in soil-mechanics phase relations
