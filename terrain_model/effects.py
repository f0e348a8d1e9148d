"""The effects beyond the thesis — sky, haze, water — compiled for the back ends.

:func:`plan_effects` turns a scene's ``effects`` section into the constants the
Cycles builder (``node_groups/effects.py``) and the RSL/RIB export share, as
the layer plan does for the layers. An effect that is off is ``None`` here,
and the back ends then build nothing for it (docs/effects.md).

Light units are Cycles': sun strength in W/m² (irradiance), radiance such
that a white diffuse surface facing a sun of strength E shows E/π.

Measured constants (bpy 5.0.1, Sky Texture "Multiple Scattering", default air,
aerosol and ozone densities, strength 1; a white diffuse plane facing the sun
or facing up, 64 samples, 1024² world importance map; docs/effects.md, "Sky"):

* :data:`SKY_SUN_IRRADIANCE`: luminance of the normal irradiance of the sky's
  own sun disc, by sun elevation — the physical sky's sun at strength 1;
* :data:`SKY_MEAN_RADIANCE`: the sky without its sun disc seen by a white
  horizontal plane, E_sky/π (the cosine-weighted mean radiance of the upper
  hemisphere), linear RGB.

With ``sky.strength = 1`` the sky's radiance is scaled by sun.strength /
SKY_SUN_IRRADIANCE(elevation): the sky is then as bright next to the sun lamp
as the physical sky is next to its own sun (about 1 : 8 at 30°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .colour import srgb_to_linear
from .heightmap import Heightmap, terrain_height_at

__all__ = ["SkyPlan", "HazePlan", "WaterPlan", "EffectsPlan", "plan_effects", "water_level_m",
           "sky_background_strength", "SKY_SUN_IRRADIANCE", "SKY_MEAN_RADIANCE", "WATER_IOR"]

#: (sun elevation in degrees, luminance of the sky sun's normal irradiance at strength 1).
SKY_SUN_IRRADIANCE = ((2.0, 14.72), (5.0, 42.18), (10.0, 76.93), (20.0, 110.6), (30.0, 125.6),
                      (45.0, 136.3), (60.0, 141.4), (90.0, 144.7))
#: (sun elevation in degrees, (r, g, b) mean sky radiance on a horizontal plane at strength 1).
SKY_MEAN_RADIANCE = ((2.0, (1.895, 1.237, 0.925)), (5.0, (3.248, 2.688, 2.165)),
                     (10.0, (4.190, 4.299, 4.342)), (20.0, (4.175, 5.237, 6.643)),
                     (30.0, (3.866, 5.397, 7.674)), (45.0, (3.562, 5.463, 8.554)),
                     (60.0, (3.299, 5.365, 8.929)), (90.0, (2.861, 4.995, 8.905)))
#: Index of refraction of water (its Fresnel reflectance, 2 % at normal incidence).
WATER_IOR = 1.333
#: Haze volume: margin around terrain and camera, as a fraction of the box size (≥ 1 m).
HAZE_BOX_MARGIN = 0.02


def _interp(elevation_deg: float, table, column=None):
    el = min(max(float(elevation_deg), table[0][0]), table[-1][0])
    xs = [row[0] for row in table]
    if column is None:
        return float(np.interp(el, xs, [row[1] for row in table]))
    return np.array([np.interp(el, xs, [row[1][k] for row in table]) for k in range(3)])


def sky_background_strength(sky_strength: float, sun_strength: float, sun_elevation_deg: float) -> float:
    """Background strength of the physical sky: sky.strength · sun.strength / E_sky_sun(el).

    Below 2° elevation the 2° value is used (the sky sun fades out there, and the
    ratio would explode).
    """
    return float(sky_strength) * float(sun_strength) / _interp(sun_elevation_deg, SKY_SUN_IRRADIANCE)


def water_level_m(scene, height_range_m: float) -> float:
    """The water level in metres above the terrain's lowest point (used whether or not
    the water is drawn: "above_water" heights refer to it)."""
    w = scene.effects.water
    if w.level_unit == "ratio":
        return float(w.level) * float(height_range_m)
    return float(w.level)


@dataclass(frozen=True)
class SkyPlan:
    """A physical sky (the colour sky has no plan: it is the plain background)."""

    strength: float
    """Background strength (Cycles) of the Sky Texture."""
    mean_radiance: np.ndarray
    """(3,) linear: the sky's mean radiance over the upper hemisphere at that strength."""


@dataclass(frozen=True)
class HazePlan:
    method: str
    """"depth" or "volume" (``HazeSpec.method``)."""
    density: float
    """Extinction per metre."""
    albedo: np.ndarray
    """(3,) linear scattering colour (Principled Volume Color)."""
    ambient_inscatter: np.ndarray
    """(3,) linear radiance the haze scatters from the ambient light when the world does not
    light it (colour sky): albedo × ambient radiance; zero with a physical sky, which lights
    the volume itself."""
    radiance: np.ndarray
    """(3,) linear: what an infinitely deep haze looks like — the depth blend's colour:
    albedo × (sun irradiance / 4π + mean ambient or sky radiance), the single-scattering
    limit of the volume with an isotropic phase function and unshadowed light."""
    box_min: tuple
    """Volume method: the haze box's corners (terrain-local metres) around terrain and camera."""
    box_max: tuple


@dataclass(frozen=True)
class WaterPlan:
    level_m: float
    """Metres above the terrain's lowest point."""
    colour: np.ndarray
    """(3,) linear body colour."""
    roughness: float
    wave_size_m: float
    wave_frequency: float
    half_extent_m: tuple
    """(x, y) half size of the plane: the map's."""
    ior: float = WATER_IOR


@dataclass(frozen=True)
class EffectsPlan:
    sky: SkyPlan | None
    haze: HazePlan | None
    water: WaterPlan | None
    water_level_m: float
    """Also without water: the level ``"above_water"`` heights refer to."""

    @property
    def world_lights(self) -> bool:
        """Whether the world lights the scene (a physical sky): then no ambient emission."""
        return self.sky is not None

    @property
    def any(self) -> bool:
        return self.sky is not None or self.haze is not None or self.water is not None


def _camera_position(scene, heightmap: Heightmap):
    cam = scene.camera
    z = terrain_height_at(heightmap, cam.x_m, cam.y_m) + cam.height_above_terrain_m
    return float(cam.x_m), float(cam.y_m), float(z)


def plan_effects(scene, heightmap: Heightmap) -> EffectsPlan:
    """Compile ``scene.effects`` for ``heightmap`` (see the module docstring)."""
    e = scene.effects
    sun = scene.sun
    level = water_level_m(scene, heightmap.range_m)

    sky = None
    if e.sky.kind == "physical":
        strength = sky_background_strength(e.sky.strength, sun.strength, sun.elevation_deg)
        sky = SkyPlan(strength, _interp(sun.elevation_deg, SKY_MEAN_RADIANCE, column=True) * strength)

    haze = None
    if e.haze.enabled and e.haze.density > 0:
        albedo = srgb_to_linear(e.haze.colour)
        sun_rgb = srgb_to_linear(sun.colour) * float(sun.strength)
        if sun.elevation_deg <= 0:
            sun_rgb = sun_rgb * 0.0
        if sky is None:
            ambient = srgb_to_linear(scene.ambient.colour) * float(scene.ambient.strength)
            inscatter = albedo * ambient
        else:
            # half the sphere is sky; the ground's share is left out
            ambient = 0.5 * sky.mean_radiance
            inscatter = np.zeros(3)
        radiance = albedo * (sun_rgb / (4.0 * math.pi) + ambient)
        ex, ey = heightmap.extent_m
        cx, cy, cz = _camera_position(scene, heightmap)
        lo = np.array([min(-ex / 2, cx), min(-ey / 2, cy), min(0.0, cz)])
        hi = np.array([max(ex / 2, cx), max(ey / 2, cy), max(heightmap.range_m, cz, level)])
        margin = np.maximum(1.0, HAZE_BOX_MARGIN * (hi - lo))
        haze = HazePlan(e.haze.method, float(e.haze.density), albedo, inscatter, radiance,
                        tuple(float(v) for v in lo - margin), tuple(float(v) for v in hi + margin))

    water = None
    if e.water.enabled:
        ex, ey = heightmap.extent_m
        w = e.water
        water = WaterPlan(level, srgb_to_linear(w.colour), float(w.roughness), float(w.wave_size_m),
                          float(w.wave_frequency), (ex / 2.0, ey / 2.0))
    return EffectsPlan(sky, haze, water, level)
