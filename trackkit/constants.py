"""Physical constants used across trackkit and sim2d, defined once.

Gravity is standard gravity, exact by definition (9.80665 m/s², the value of
:data:`scipy.constants.g`, checked below; written as a literal because importing
:mod:`scipy.constants` costs a command ~0.1 s at start-up); the water and air
densities are the paper's values for fresh water and air near 20 °C.

Examples
--------
>>> from trackkit.constants import G_M_S2, RHO_WATER_KG_M3
>>> G_M_S2, RHO_WATER_KG_M3
(9.80665, 998.0)
>>> import scipy.constants
>>> G_M_S2 == scipy.constants.g
True
"""

from __future__ import annotations

G_M_S2: float = 9.80665
"""Standard gravity (m/s²), also the newton-to-gram-force factor (1 gf = G_M_S2 mN)."""
RHO_WATER_KG_M3: float = 998.0
"""Fresh water near 20 °C (the paper's value)."""
RHO_AIR_KG_M3: float = 1.2
"""Air near 20 °C at sea level."""

__all__ = ["G_M_S2", "RHO_AIR_KG_M3", "RHO_WATER_KG_M3"]
