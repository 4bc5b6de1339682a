"""Physical constants used across trackkit and sim2d, defined once.

Gravity comes from :mod:`scipy.constants` (standard gravity, exact by
definition); the water and air densities are the paper's values for fresh
water and air near 20 °C.

Examples
--------
>>> from trackkit.constants import G_M_S2, RHO_WATER_KG_M3
>>> G_M_S2, RHO_WATER_KG_M3
(9.80665, 998.0)
"""

from __future__ import annotations

from scipy.constants import g as _standard_gravity

G_M_S2: float = float(_standard_gravity)
"""Standard gravity (m/s²), also the newton-to-gram-force factor (1 gf = G_M_S2 mN)."""
RHO_WATER_KG_M3: float = 998.0
"""Fresh water near 20 °C (the paper's value)."""
RHO_AIR_KG_M3: float = 1.2
"""Air near 20 °C at sea level."""

__all__ = ["G_M_S2", "RHO_AIR_KG_M3", "RHO_WATER_KG_M3"]
