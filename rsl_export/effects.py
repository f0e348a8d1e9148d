"""The effects in the RSL/RIB export: haze as an atmosphere shader, water as a polygon.

What RenderMan (Aqsis 1.8: no ray tracing, no sky model) can carry of the
scene's ``effects`` (see docs/aqsis.md, "Effects"):

* **haze** → ``rtc_haze.sl``, a ``volume`` shader bound with ``Atmosphere``
  (RenderMan's standard ``fog``, with the model's extinction): on every
  surface ``Ci = mix(haze, Ci, exp(−density·length(I)))`` and ``Oi`` likewise
  towards 1, where ``haze`` is the plan's haze radiance — exactly the Cycles
  depth blend. Both haze methods export this (Aqsis has no volume scattering).
* **water** → ``rtc_water.sl``, a ``surface`` shader on one ``Polygon`` over
  the map at the water level: the body colour lit like plastic
  (Ka·ambient() + Kd·diffuse()), a Schlick-Fresnel mix towards the sky's
  colour (a constant stands in for the reflection: Aqsis has no ``trace``),
  a specular highlight of the sun, and a wave bump from ``noise``.
* **physical sky**: not a background (RenderMan has none); its light on the
  terrain is approximated by the ``ambientlight`` (the sky's mean radiance)
  — written by ``rib_writer``.

Files are written only for the effects a scene has.
"""

from __future__ import annotations

import math

import numpy as np

from ..terrain_model.effects import EffectsPlan
from .modules import comment_text
from .numbers import format_float

__all__ = ["HAZE_SHADER", "HAZE_FILE", "WATER_SHADER", "WATER_FILE", "effect_files",
           "render_effect_shaders", "atmosphere_request", "water_polygon", "sky_colour",
           "ambient_for_sky"]

HAZE_SHADER = "rtc_haze"
HAZE_FILE = "rtc_haze.sl"
WATER_SHADER = "rtc_water"
WATER_FILE = "rtc_water.sl"
#: Specular coefficient and roughness of the water's sun highlight (RenderMan's specular()).
WATER_KS = 0.5


def effect_files(fx: EffectsPlan) -> tuple:
    """The effect shader files an export writes for ``fx`` (possibly none)."""
    return ((HAZE_FILE,) if fx.haze is not None else ()) + ((WATER_FILE,) if fx.water is not None else ())


def _colour(values) -> str:
    return "color (" + ", ".join(format_float(np.float32(v)) for v in values) + ")"


def _header(filename, role, scene_name, version) -> list:
    return [f"/* {filename} -- {role}.",
            f" * Written by RTC Terrain {comment_text(version)} for the scene \"{comment_text(scene_name)}\".",
            " * Compile with Aqsis 1.8:  aqsl " + filename + "  (see docs/aqsis.md). */", ""]


def sky_colour(scene, fx: EffectsPlan | None) -> np.ndarray:
    """Linear RGB of the world: the physical sky's mean radiance, else the ambient colour ×
    strength (the water's reflection, the ``rtc_sky`` imager without a picture of the sky)."""
    if fx is not None and fx.sky is not None:
        return np.asarray(fx.sky.mean_radiance, dtype=np.float64)
    from ..terrain_model.colour import srgb_to_linear

    return srgb_to_linear(scene.ambient.colour) * float(scene.ambient.strength)


def _haze_sl(fx, head) -> str:
    h = fx.haze
    return "\n".join(head + [
        "/* Haze (aerial perspective): the surface fades into the haze's lit colour with the",
        " * transmittance exp(-density * distance) -- RenderMan's fog with the model's extinction.",
        f" * density: extinction per metre; haze: what infinitely deep haze looks like (linear). */",
        f"volume {HAZE_SHADER}(",
        f"    float density = {format_float(np.float32(h.density))};",
        f"    color haze = {_colour(h.radiance)})",
        "{",
        "    float transmittance = exp(-density * length(I));",
        "    Ci = mix(haze, Ci, transmittance);",
        "    Oi = mix(color (1, 1, 1), Oi, transmittance);",
        "}", ""])


def _water_sl(scene, fx, head, aov_masks=()) -> str:
    w = fx.water
    f0 = ((w.ior - 1.0) / (w.ior + 1.0)) ** 2
    return "\n".join(head + [
        "/* Water: plastic-like body colour, a Schlick-Fresnel mix towards the sky colour (no",
        " * ray tracing in Aqsis: a constant stands in for the reflection), the sun's highlight,",
        " * and waves bumped from noise (wave_size metres, wave_frequency cycles per metre). */",
        f"surface {WATER_SHADER}(",
        "    float Ka = 1;",
        "    float Kd = 1;",
        f"    float Ks = {format_float(WATER_KS)};",
        f"    float roughness = {format_float(np.float32(max(w.roughness, 0.005)))};",
        f"    float f0 = {format_float(np.float32(f0))};",
        f"    float wave_size = {format_float(np.float32(w.wave_size_m))};",
        f"    float wave_frequency = {format_float(np.float32(w.wave_frequency))};",
        f"    color water = {_colour(w.colour)};",
        f"    color sky = {_colour(sky_colour(scene, fx))}"
        + "".join(f";\n    output varying float {n} = 0" for n in aov_masks) + ")",
        "{",
        "    point Psh = transform(\"shader\", P);",
        "    float h = wave_size * (2 * noise(Psh * wave_frequency) - 1);",
        "    normal Nw = calculatenormal(P + h * normalize(N));",
        "    normal Nf = faceforward(normalize(Nw), I);",
        "    vector V = -normalize(I);",
        "    float c = clamp(Nf . V, 0, 1);",
        "    float fresnel = f0 + (1 - f0) * pow(1 - c, 5);",
        "    color body = water * (Ka * ambient() + Kd * diffuse(Nf));",
        "    Oi = Os;",
        "    Ci = Oi * (mix(body, sky, fresnel) + Ks * specular(Nf, V, roughness));",
        *[f"    {n} = 0;  /* the terrain's layer masks (AOVs): no layer shows on the water */"
          for n in aov_masks],
        "}", ""])


def render_effect_shaders(scene, fx: EffectsPlan, *, scene_name: str, version: str,
                          aov_masks=()) -> dict:
    """``{file name: text}`` of the effect shaders, in :func:`effect_files` order; the water
    writes 0 to the terrain's mask AOVs ``aov_masks``, as Cycles' water hides the terrain."""
    texts = {}
    if fx.haze is not None:
        texts[HAZE_FILE] = _haze_sl(fx, _header(HAZE_FILE, "the haze (atmosphere shader)",
                                                scene_name, version))
    if fx.water is not None:
        texts[WATER_FILE] = _water_sl(scene, fx, _header(WATER_FILE, "the water surface",
                                                         scene_name, version), aov_masks)
    return texts


def atmosphere_request(fx: EffectsPlan) -> list:
    """RIB lines binding the haze shader (empty without haze)."""
    if fx.haze is None:
        return []
    h = fx.haze
    rgb = " ".join(format_float(np.float32(v)) for v in h.radiance)
    note = (" (the scene asks for the volume method; Aqsis gets the same blend)"
            if h.method == "volume" else "")
    return [f"  # haze: transmittance exp(-density * distance) towards its lit colour{note}",
            f"  Atmosphere \"{HAZE_SHADER}\" \"float density\" [{format_float(np.float32(h.density))}] "
            f"\"color haze\" [{rgb}]"]


#: Quads along each side of the water's grid (the plane is cut so that the camera's culling can
#: leave out what it cannot see: Aqsis drops geometry reaching across the eye plane).
WATER_GRID = 64


def water_polygon(fx: EffectsPlan, cull=None) -> list:
    """RIB lines of the water plane (empty without water): a grid of quads over the map at
    the water level, without the quads that ``cull`` (a ``rib_writer.ViewCull``) cannot see."""
    if fx.water is None:
        return []
    w = fx.water
    hx, hy = w.half_extent_m
    z = np.float32(w.level_m)
    n = WATER_GRID
    xs = np.linspace(-hx, hx, n + 1).astype(np.float32)
    ys = np.linspace(-hy, hy, n + 1).astype(np.float32)
    gx, gy = np.meshgrid(xs, ys)
    corners = np.stack([gx, gy, np.full_like(gx, z)], axis=-1).astype(np.float64)
    keep = np.ones((n, n), dtype=bool)
    if cull is not None:
        out = cull.outside(cull.camera_points(corners))                  # (n+1, n+1, 5)
        quad_out = out[:-1, :-1] & out[1:, :-1] & out[1:, 1:] & out[:-1, 1:]
        keep = ~quad_out.any(axis=-1)
    if not keep.any():
        return ["  # water: not in view"]
    vid = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    qi, qj = np.nonzero(keep)
    quads = np.stack([vid[qi, qj], vid[qi, qj + 1], vid[qi + 1, qj + 1], vid[qi + 1, qj]], axis=-1)
    used, inverse = np.unique(quads.ravel(), return_inverse=True)
    pts = corners.reshape(-1, 3)[used].astype(np.float32)
    p_txt = " ".join(format_float(v) for v in pts.ravel())
    idx = " ".join(str(int(i)) for i in inverse)
    return ["  AttributeBegin",
            "    Attribute \"identifier\" \"string name\" [\"water\"]",
            f"    # water at {format_float(z)} m above the lowest sample, over the map: "
            f"{len(quads)} of {n}x{n} quads in view",
            f"    Surface \"{WATER_SHADER}\"",
            f"    PointsPolygons [{' '.join(['4'] * len(quads))}] [{idx}] \"P\" [{p_txt}]",
            "  AttributeEnd"]


def ambient_for_sky(scene, fx: EffectsPlan):
    """(intensity, linear colour) of the ambientlight: the physical sky's mean radiance, or
    None for the colour sky (the ambient section as before)."""
    if fx.sky is None:
        return None
    rgb = np.asarray(fx.sky.mean_radiance, dtype=np.float64)
    peak = float(np.max(rgb))
    if peak <= 0 or not math.isfinite(peak):
        return 0.0, np.zeros(3)
    return peak, rgb / peak
