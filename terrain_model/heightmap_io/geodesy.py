"""Degrees → metres on the WGS84 ellipsoid at a given latitude (bpy-free).

Used for geographic grids (SRTM ``.hgt`` tiles, GeoTIFFs in degrees): a
cell of ``dlon`` × ``dlat`` degrees at latitude φ is

* east-west: N·cos φ · dlon (the parallel's arc), N = a / √(1 − e²·sin²φ);
* north-south: M · dlat (the meridian's arc), M = a·(1 − e²) / (1 − e²·sin²φ)^1.5;

with the angles in radians, a = 6 378 137 m and f = 1 / 298.257223563
(e² = f·(2 − f)). The radii are those at φ, so the result is exact for
small angles (a cell) and the grid's spacing is taken at its centre.
"""

from __future__ import annotations

import math

__all__ = ["WGS84_A_M", "WGS84_F", "degrees_to_metres"]

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)


def degrees_to_metres(dlon_deg: float, dlat_deg: float, lat_deg: float) -> tuple[float, float]:
    """(east-west, north-south) metres of ``dlon_deg`` × ``dlat_deg`` degrees at ``lat_deg``.

    ``lat_deg`` must lie in -90..90 (ValueError otherwise); at the poles the
    east-west length is (numerically) 0.
    """
    if not (math.isfinite(lat_deg) and -90.0 <= lat_deg <= 90.0):
        raise ValueError(f"latitude {lat_deg!r}° is outside -90..90")
    phi = math.radians(lat_deg)
    w = 1.0 - _E2 * math.sin(phi) ** 2
    n = WGS84_A_M / math.sqrt(w)
    m = WGS84_A_M * (1.0 - _E2) / w ** 1.5
    return n * math.cos(phi) * math.radians(dlon_deg), m * math.radians(dlat_deg)
