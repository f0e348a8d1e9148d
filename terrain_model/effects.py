"""The effects beyond the thesis — sky, haze, water, clouds — compiled for the back ends.

:func:`plan_effects` turns a scene's ``effects`` section into the constants the
Cycles builder (``node_groups/effects.py``) and the RSL/RIB export share, as
the layer plan does for the layers. An effect that is off is ``None`` here,
and the back ends then build nothing for it (docs/effects.md). The clouds'
:class:`CloudPlan` is also the numpy reference of the cloud layer (coverage,
opacity, the ground's transmittance) that both back ends are tested against.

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

__all__ = ["SkyPlan", "HazePlan", "WaterPlan", "CloudPlan", "EffectsPlan", "plan_effects",
           "water_level_m", "plan_clouds", "sky_background_strength", "SKY_SUN_IRRADIANCE",
           "SKY_MEAN_RADIANCE", "WATER_IOR", "CLOUD_NOISE_QUANTILES"]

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
    clouds: "CloudPlan | None" = None
    """The cloud layer (``[effects.clouds]``), None when off."""

    @property
    def world_lights(self) -> bool:
        """Whether the world lights the scene (a physical sky): then no ambient emission."""
        return self.sky is not None

    @property
    def any(self) -> bool:
        return (self.sky is not None or self.haze is not None or self.water is not None
                or self.clouds is not None)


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
    clouds = plan_clouds(scene, heightmap, sky) if getattr(e, "clouds", None) is not None else None
    return EffectsPlan(sky, haze, water, level, clouds)


# ---------------------------------------------------------------------------
# Clouds (issue 18): a noise-shaped layer at an altitude, lit by the sun, casting shadows
# ---------------------------------------------------------------------------

#: The cloud noise N: Cycles' Noise Texture (3-D fBm, normalised, so N ∈ ≈[0, 1]) with this
#: Detail (5 octaves), Roughness and Lacunarity — ``noise.noise_texture_fac``, bit for bit.
CLOUD_DETAIL = 4.0
CLOUD_ROUGHNESS = 0.5
CLOUD_LACUNARITY = 2.0
#: Offset slot of the cloud noise (``plan.layer_noise_offset(seed, slot)``; layers use 0–4).
CLOUD_SLOT = 7
#: The seed's offset (``layer_noise_offset``, metres in ±500) is divided by this: noise units.
CLOUD_OFFSET_DIVISOR = 10.0
#: Percentiles of N at u = 1/32 … 31/32 (measured: 8 seeds × 400² points 0.377 feature sizes
#: apart, made symmetric about 0.5; tests/terrain_model/test_clouds.py re-measures them).
CLOUD_NOISE_QUANTILES = (
    0.3558, 0.3792, 0.3954, 0.4083, 0.4192, 0.4289, 0.4377, 0.4459, 0.4536, 0.4608, 0.4678,
    0.4745, 0.4811, 0.4875, 0.4937, 0.5, 0.5063, 0.5125, 0.5189, 0.5255, 0.5322, 0.5392, 0.5464,
    0.5541, 0.5623, 0.5711, 0.5808, 0.5917, 0.6046, 0.6208, 0.6442)
#: Bounds that N never leaves (|snoise3| ≲ 1.02): the table's ends.
CLOUD_NOISE_LO, CLOUD_NOISE_HI = -0.05, 1.05
#: The smoothstep's edges are at least this far apart (a hard edge without a 0/0).
CLOUD_MIN_EDGE = 1e-4
#: The plane reaches where the camera sees it this many degrees above (below) the horizon ...
CLOUD_HORIZON_DEG = 0.25
#: ... but no farther than this from the map's centre (plus the camera's distance from it).
CLOUD_MAX_VIEW_M = 1.0e5
#: Sun-ray offsets from the map to the cloud layer are capped at this × the height climbed
#: (a sun lower than atan(1/30) ≈ 1.9° shadows from farther than the footprint: see
#: :attr:`CloudPlan.footprint`).
CLOUD_MAX_SHADOW_SLOPE = 30.0


def _u_table(half_width: float):
    """(u, Q(u)) of the cloud noise's quantile function, ends moved out by ``half_width``."""
    u = np.linspace(0.0, 1.0, len(CLOUD_NOISE_QUANTILES) + 2)
    q = np.concatenate([[CLOUD_NOISE_LO - half_width], CLOUD_NOISE_QUANTILES,
                        [CLOUD_NOISE_HI + half_width]])
    return u, q


def cloud_edges(coverage: float, softness: float) -> tuple[float, float]:
    """(edge0, edge1) of the coverage smoothstep on the noise N, from coverage and softness.

    The soft edge's half width h = (Q(½ + s/2) − Q(½ − s/2)) / 2 (Q: N's quantile function,
    :data:`CLOUD_NOISE_QUANTILES`; s = softness, so softness 1 spans all of N) and the
    threshold t = Q(1 − coverage), with Q's ends at N's bounds ∓ h: then alpha ≥ ½ on the
    fraction ``coverage`` of the sky (at the table's points), coverage 0 gives alpha ≡ 0 and
    coverage 1 alpha ≡ 1 at every softness. Edges t ∓ h, at least :data:`CLOUD_MIN_EDGE` apart.
    """
    c = min(max(float(coverage), 0.0), 1.0)
    s = min(max(float(softness), 0.0), 1.0)
    u0, q0 = _u_table(0.0)
    h = 0.5 * float(np.interp(0.5 + s / 2, u0, q0) - np.interp(0.5 - s / 2, u0, q0))
    h = max(h, CLOUD_MIN_EDGE / 2)
    u, q = _u_table(h)
    t = float(np.interp(1.0 - c, u, q))
    return t - h, t + h


@dataclass(frozen=True)
class CloudPlan:
    """The cloud layer compiled for the back ends (all lengths metres, terrain-local frame).

    Coverage: alpha(x, y) = smoothstep(edge0, edge1, N(q)), N = Cycles' Noise Texture
    (:data:`CLOUD_DETAIL` …, normalised) at q = ((x, y, 0) + shift) · scale + offset.
    Opacity of the layer: alpha · fade · opacity_max, opacity_max = 1 − exp(−density); the
    fade takes the plane's edge out smoothly (1 inside ``fade_start_m``, 0 at
    ``half_extent_m``, by max(|x|, |y|)). Ground shadow at P: transmittance 1 − opacity at
    the point where the ray from P towards the sun crosses the altitude.
    """

    altitude_m: float
    """Height of the layer above the terrain's lowest point."""
    feature_size_m: float
    scale: np.float32
    """1 / feature size, per metre (float32)."""
    shift: np.ndarray
    """(3,) float32 (−wind x, −wind y, 0), metres, added to P: the pattern moves with the
    wind offset."""
    offset: np.ndarray
    """(3,) float32 seed offset in noise units."""
    edge0: float
    edge1: float
    density: float
    opacity_max: float
    """1 − exp(−density): the opacity of a fully covered point."""
    colour: np.ndarray
    """(3,) linear albedo of the cloud."""
    ambient: np.ndarray
    """(3,) linear radiance the cloud emits for the ambient light when the world lights
    nothing (colour sky): colour × ambient; zero with a physical sky (it lights the plane)."""
    radiance: np.ndarray
    """(3,) linear: how the lit cloud looks (either side), colour × (½·E_sun·max(sin el, 0)/π
    + ambient (colour sky) or ½ the sky's mean radiance (physical sky)) — what the Cycles
    plane (½ diffuse + ½ translucent) shows, and what the RSL imager draws."""
    sun_direction: np.ndarray
    """(3,) unit vector towards the sun."""
    half_extent_m: float
    """The plane covers [−R, R]² around the map's centre."""
    fade_start_m: float
    footprint: tuple
    """(x0, x1, y0, y1): where the sun rays from the map (z from 0 to the terrain's top)
    cross the layer — the region the shadows need (inside the unfaded part)."""
    camera: tuple
    """(x, y, z) of the camera (metres, terrain-local)."""
    method: str = "plane"
    """"plane" or "volume" (Cycles only; ``scene.CloudsSpec.method``)."""
    thickness_m: float = 0.0
    """The volume's slab thickness, metres (its vertical optical depth is alpha·density)."""

    # -- the coverage function (pure numpy, float32 as Cycles) --------------------------
    def noise(self, x, y) -> np.ndarray:
        """N at plane points (x, y) (arrays, metres): float32 in ≈[0, 1]."""
        from .noise import noise_texture_fac

        x, y = np.broadcast_arrays(np.asarray(x, np.float32), np.asarray(y, np.float32))
        p = np.stack([x, y, np.zeros_like(x)], axis=-1)
        q = ((p + self.shift) * np.array([self.scale, self.scale, 0], np.float32)
             + self.offset).astype(np.float32)
        return noise_texture_fac(q, scale=1.0, detail=CLOUD_DETAIL, roughness=CLOUD_ROUGHNESS,
                                 lacunarity=CLOUD_LACUNARITY, normalize=True)

    def alpha(self, x, y) -> np.ndarray:
        """Coverage in [0, 1] (no fade, no density): smoothstep(edge0, edge1, N)."""
        n = self.noise(x, y)
        e0, e1 = np.float32(self.edge0), np.float32(self.edge1)
        t = np.clip((n - e0) / (e1 - e0), np.float32(0), np.float32(1)).astype(np.float32)
        return ((np.float32(3) - np.float32(2) * t) * (t * t)).astype(np.float32)

    def fade(self, x, y) -> np.ndarray:
        """1 inside ``fade_start_m``, smoothly to 0 at the plane's edge (by max(|x|, |y|))."""
        r = np.maximum(np.abs(np.asarray(x, np.float64)), np.abs(np.asarray(y, np.float64)))
        t = np.clip((r - self.fade_start_m) / (self.half_extent_m - self.fade_start_m), 0, 1)
        return 1.0 - t * t * (3 - 2 * t)

    def opacity(self, x, y) -> np.ndarray:
        """Opacity of the layer at plane points: alpha · fade · (1 − exp(−density))."""
        return self.alpha(x, y) * self.fade(x, y) * self.opacity_max

    def crossing(self, points) -> tuple:
        """(x, y, hit) where the rays from ``points`` (..., 3) towards the sun cross the
        layer; ``hit`` False for points above it or a sun at or below the horizon."""
        p = np.asarray(points, dtype=np.float64)
        d = np.asarray(self.sun_direction, dtype=np.float64)
        climb = self.altitude_m - p[..., 2]
        hit = (climb >= 0) & (d[2] > 0)
        k = np.where(hit, climb, 0.0) / d[2] if d[2] > 0 else np.zeros_like(climb)
        return p[..., 0] + k * d[0], p[..., 1] + k * d[1], hit

    def transmittance(self, points) -> np.ndarray:
        """Sunlight let through to ``points`` (..., 3): 1 − opacity at the sun ray's crossing
        (1 above the layer or without sun)."""
        x, y, hit = self.crossing(points)
        return np.where(hit, 1.0 - self.opacity(x, y), 1.0)


def plan_clouds(scene, heightmap: Heightmap, sky: SkyPlan | None = None) -> CloudPlan | None:
    """Compile ``scene.effects.clouds`` for ``heightmap`` (None when off).

    Raises :class:`~.errors.SceneValidationError` naming ``effects.clouds.altitude_m`` when
    the layer is below the terrain's top (both are metres above the lowest sample).
    """
    from .errors import SceneValidationError
    from .plan import layer_noise_offset

    c = scene.effects.clouds
    if not c.enabled:
        return None
    top = float(heightmap.range_m)
    alt = float(c.altitude_m)
    if alt < top:
        raise SceneValidationError(
            "effects.clouds.altitude_m", c.altitude_m,
            f"is below the terrain's top ({top:.6g} m above its lowest point): the layer must "
            f"be at least that high", getattr(scene, "source_dir", None))
    f32 = np.float32
    e0, e1 = cloud_edges(c.coverage, c.softness)
    density = float(c.density)
    opacity_max = float(-np.expm1(-density)) if density > 0 else 0.0
    colour = srgb_to_linear(c.colour)
    sun = scene.sun
    az, el = math.radians(sun.azimuth_deg), math.radians(sun.elevation_deg)
    # terrain.sun_direction's formula (terrain imports this module: no import circle)
    d = np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
    e_sun = srgb_to_linear(sun.colour) * float(sun.strength) * max(float(d[2]), 0.0)
    if sky is None:
        ambient = colour * srgb_to_linear(scene.ambient.colour) * float(scene.ambient.strength)
        lit_ambient = ambient
    else:
        ambient = np.zeros(3)
        lit_ambient = colour * 0.5 * np.asarray(sky.mean_radiance, dtype=np.float64)
    radiance = colour * 0.5 * e_sun / math.pi + lit_ambient

    ex, ey = heightmap.extent_m
    x0, x1, y0, y1 = -ex / 2.0, ex / 2.0, -ey / 2.0, ey / 2.0
    if d[2] > 0:
        horiz = math.hypot(d[0], d[1])
        slope = min(horiz / d[2], CLOUD_MAX_SHADOW_SLOPE)
        ux, uy = (d[0] / horiz, d[1] / horiz) if horiz > 0 else (0.0, 0.0)
        offs = [(alt - z) * slope for z in (0.0, top)]
        fx = [x + ux * o for x in (x0, x1) for o in offs]
        fy = [y + uy * o for y in (y0, y1) for o in offs]
        footprint = (min(fx), max(fx), min(fy), max(fy))
    else:
        footprint = (x0, x1, y0, y1)
    cx, cy, cz = _camera_position(scene, heightmap)
    reach_fp = max(abs(v) for v in footprint)
    h = abs(alt - cz)
    view = min(h / math.tan(math.radians(CLOUD_HORIZON_DEG)), CLOUD_MAX_VIEW_M) if h > 0 \
        else CLOUD_MAX_VIEW_M
    half = max(2.0 * reach_fp, view + math.hypot(cx, cy), 1.0)
    shift = np.array([-float(c.wind_offset_m[0]), -float(c.wind_offset_m[1]), 0.0], dtype=f32)
    offset = (layer_noise_offset(int(c.seed), CLOUD_SLOT) / f32(CLOUD_OFFSET_DIVISOR)).astype(f32)
    return CloudPlan(alt, float(c.feature_size_m), f32(1.0) / f32(c.feature_size_m), shift, offset,
                     float(e0), float(e1), density, opacity_max, colour, ambient, radiance,
                     np.asarray(d, dtype=np.float64), float(half), float(half) / 2.0,
                     tuple(float(v) for v in footprint), (cx, cy, cz), str(c.method),
                     float(c.thickness_m) or float(c.feature_size_m) / 4.0)
