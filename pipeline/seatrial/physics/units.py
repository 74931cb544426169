"""Physical constants and unit factors used across seatrial (one definition each).

docs/conventions.md §2: speeds are m/s inside the code, inputs may be in knots.

References
----------
- The international nautical mile is exactly 1852 m (International Hydrographic
  Conference, 1929; BIPM SI Brochure, 9th ed. (2019), Table 8), so one knot, one
  nautical mile per hour, is exactly 1852/3600 m/s.
- Standard acceleration of gravity g_n = 9.80665 m/s² (exact, by definition:
  3rd CGPM (1901); ISO 80000-3:2019, item 3-9.1).
"""

from __future__ import annotations

__all__ = ["G", "KM_PER_NMI", "KNOT"]

#: one knot [m/s] (exact: 1852 m per hour)
KNOT = 1852.0 / 3600.0
#: kilometres per nautical mile [km] (exact): km/h / KM_PER_NMI = kn (NMEA VTG, VHW)
KM_PER_NMI = 1.852
#: standard acceleration of gravity g_n [m/s^2] (exact by definition, ISO 80000-3)
G = 9.80665
