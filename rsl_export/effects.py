"""The effects in the RSL/RIB export: haze as an atmosphere shader, water as a polygon, clouds.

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
* **clouds** → ``rtc_sun.sl``, a ``light`` shader that replaces the sun's
  ``LightSource``: RenderMan's ``shadowdistant`` times 1 − opacity at the
  crossing of the sun ray with the layer, from the coverage baked with the
  model's Cycles noise (``rtc_clouds_shadow.tif`` over the sun-shadow
  footprint, ``rtc_clouds_view.tif`` over the whole layer); what the camera
  sees of the layer is a term of the ``rtc_sky`` imager (``world.py``).

Files are written only for the effects a scene has.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..terrain_model.effects import EffectsPlan
from .modules import comment_text
from .numbers import format_float

__all__ = ["HAZE_SHADER", "HAZE_FILE", "WATER_SHADER", "WATER_FILE", "effect_files",
           "render_effect_shaders", "atmosphere_request", "water_polygon", "sky_colour",
           "ambient_for_sky", "SUN_SHADER", "SUN_FILE", "CloudTexture", "cloud_textures",
           "cloud_texture_files", "bake_cloud_texture", "cloud_parameters",
           "render_cloud_shaders", "sun_light_request", "cloud_make_texture_requests"]

HAZE_SHADER = "rtc_haze"
HAZE_FILE = "rtc_haze.sl"
WATER_SHADER = "rtc_water"
WATER_FILE = "rtc_water.sl"
#: Specular coefficient and roughness of the water's sun highlight (RenderMan's specular()).
WATER_KS = 0.5


def effect_files(fx: EffectsPlan) -> tuple:
    """The effect shader files an export writes for ``fx`` (possibly none)."""
    return ((HAZE_FILE,) if fx.haze is not None else ()) + ((WATER_FILE,) if fx.water is not None else ()) \
        + ((SUN_FILE,) if getattr(fx, "clouds", None) is not None else ())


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
        " * density: extinction per metre; haze: what infinitely deep haze looks like (linear). */",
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


# ---------------------------------------------------------------------------
# Clouds (issue 18): the sun's cloud shadows in a light shader, the layer in the sky imager
# ---------------------------------------------------------------------------

SUN_SHADER = "rtc_sun"
SUN_FILE = "rtc_sun.sl"
#: The cloud coverage (alpha, the model's ``CloudPlan.alpha``) baked with the model's own
#: Cycles noise: linearly over the sun-shadow footprint ("shadow", for the light), and over
#: the whole layer with an asinh mapping centred under the camera ("view", for the imager:
#: texels small overhead, growing with the distance as the picture's pixels do).
CLOUD_SHADOW_TIFF, CLOUD_SHADOW_TEXTURE = "rtc_clouds_shadow.tif", "rtc_clouds_shadow.tex"
CLOUD_VIEW_TIFF, CLOUD_VIEW_TEXTURE = "rtc_clouds_view.tif", "rtc_clouds_view.tex"
#: Texels along a cloud texture's longer side, per pixel of the image's longer side, and their
#: bounds: the shadow texture 2 (256–1024), the view texture 4 (256–2048; measured: the sky's
#: coverage IoU against the reference was 0.94 at 2.7 texels per pixel, 0.97 at 4, 0.99 at 11).
CLOUD_SHADOW_TEXELS = (2, 256, 1024)
CLOUD_VIEW_TEXELS = (4, 256, 2048)
#: The shadow texture reaches this fraction beyond the footprint on each side.
CLOUD_SHADOW_MARGIN = 0.02


@dataclasses.dataclass(frozen=True)
class CloudTexture:
    """A baked cloud texture of ``cols`` × ``rows`` texels (row 0 = north).

    "linear": over x0 .. x0 + width, y0 .. y0 + height: s = (x − x0)/width,
    t = (y0 + height − y)/height. "asinh" (``scale`` L, centre x0, y0):
    s = ½ + asinh((x − x0)/L)/width, t = ½ − asinh((y − y0)/L)/height, so width = 2·asinh(Rx/L)
    covers x0 ± Rx.
    """

    tiff: str
    texture: str
    mapping: str
    x0: float
    y0: float
    width: float
    height: float
    cols: int
    rows: int
    scale: float = 1.0

    def texel_xy(self):
        """(xs west → east, ys north → south) of the texel centres, metres."""
        s = (np.arange(self.cols) + 0.5) / self.cols
        t = (np.arange(self.rows) + 0.5) / self.rows
        if self.mapping == "linear":
            return self.x0 + s * self.width, (self.y0 + self.height) - t * self.height
        return (self.x0 + self.scale * np.sinh((s - 0.5) * self.width),
                self.y0 - self.scale * np.sinh((t - 0.5) * self.height))

    def st(self, x, y):
        """Texture coordinates of plane points (numpy; the shaders' formulas)."""
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        if self.mapping == "linear":
            return (x - self.x0) / self.width, (self.y0 + self.height - y) / self.height
        return (0.5 + np.arcsinh((x - self.x0) / self.scale) / self.width,
                0.5 - np.arcsinh((y - self.y0) / self.scale) / self.height)


def cloud_texels(image_width: int, image_height: int, which=CLOUD_SHADOW_TEXELS) -> int:
    """Texels along a cloud texture's longer side for an image of that size (``which``:
    :data:`CLOUD_SHADOW_TEXELS` or :data:`CLOUD_VIEW_TEXELS`)."""
    per_pixel, lo, hi = which
    return int(min(hi, max(lo, per_pixel * max(int(image_width), int(image_height)))))


def cloud_textures(fx: EffectsPlan, image_width: int, image_height: int) -> tuple:
    """(shadow, view) :class:`CloudTexture` of the plan's clouds, or () without clouds."""
    c = getattr(fx, "clouds", None)
    if c is None:
        return ()
    texels = cloud_texels(image_width, image_height, CLOUD_SHADOW_TEXELS)
    x0, x1, y0, y1 = c.footprint
    mx, my = CLOUD_SHADOW_MARGIN * max(x1 - x0, 1.0), CLOUD_SHADOW_MARGIN * max(y1 - y0, 1.0)
    x0, x1, y0, y1 = x0 - mx, x1 + mx, y0 - my, y1 + my
    w, h = x1 - x0, y1 - y0
    longest = max(w, h)
    shadow = CloudTexture(CLOUD_SHADOW_TIFF, CLOUD_SHADOW_TEXTURE, "linear", float(x0), float(y0),
                          float(w), float(h), max(2, int(round(texels * w / longest))),
                          max(2, int(round(texels * h / longest))))
    cx, cy, cz = c.camera
    r = c.half_extent_m
    size = max(x1 - x0, y1 - y0)
    scale = max(abs(c.altitude_m - cz), size / 8.0, 1.0)
    ax = 2.0 * math.asinh((r + abs(cx)) / scale)
    ay = 2.0 * math.asinh((r + abs(cy)) / scale)
    n = cloud_texels(image_width, image_height, CLOUD_VIEW_TEXELS)
    view = CloudTexture(CLOUD_VIEW_TIFF, CLOUD_VIEW_TEXTURE, "asinh", float(cx), float(cy),
                        float(ax), float(ay), n, n, float(scale))
    return shadow, view


def cloud_texture_files(fx: EffectsPlan) -> tuple:
    """The cloud TIFFs an export writes (none without clouds)."""
    return (CLOUD_SHADOW_TIFF, CLOUD_VIEW_TIFF) if getattr(fx, "clouds", None) is not None else ()


def bake_cloud_texture(clouds, tex: CloudTexture, rows_per_chunk: int = 128) -> np.ndarray:
    """(rows, cols) uint16: alpha (``CloudPlan.alpha``, no fade or density) at the texel
    centres, 0..65535."""
    xs, ys = tex.texel_xy()
    out = np.empty((tex.rows, tex.cols), dtype=np.uint16)
    for r0 in range(0, tex.rows, rows_per_chunk):
        yc = ys[r0:r0 + rows_per_chunk]
        a = clouds.alpha(xs[None, :], yc[:, None]).astype(np.float64)
        out[r0:r0 + len(yc)] = np.round(np.clip(a, 0.0, 1.0) * 65535.0)
    return out


def cloud_make_texture_requests(textures) -> list:
    """``MakeTexture`` lines of the cloud textures: black outside (no cloud beyond them)."""
    return [f'MakeTexture "{t.tiff}" "{t.texture}" "black" "black" "gaussian" 1 1'
            for t in textures]


def _num(v) -> str:
    return format_float(np.float32(v))


def cloud_parameters(fx: EffectsPlan, textures) -> list:
    """The cloud parameters shared by the ``rtc_sun`` light and the ``rtc_sky`` imager (RIB
    parameter list items)."""
    c = fx.clouds
    shadow, view = textures
    return [f'"string shadow_map" ["{shadow.texture}"]',
            f'"float shadow_x0" [{_num(shadow.x0)}]', f'"float shadow_y0" [{_num(shadow.y0)}]',
            f'"float shadow_w" [{_num(shadow.width)}]', f'"float shadow_h" [{_num(shadow.height)}]',
            f'"string view_map" ["{view.texture}"]',
            f'"float view_x0" [{_num(view.x0)}]', f'"float view_y0" [{_num(view.y0)}]',
            f'"float view_w" [{_num(view.width)}]', f'"float view_h" [{_num(view.height)}]',
            f'"float view_scale" [{_num(view.scale)}]',
            f'"float altitude" [{_num(c.altitude_m)}]', f'"float opacity" [{_num(c.opacity_max)}]',
            f'"float fade0" [{_num(c.fade_start_m)}]', f'"float fade1" [{_num(c.half_extent_m)}]']


#: Declarations of :func:`cloud_parameters` in both shaders (defaults: no clouds).
CLOUD_PARAMETER_DECLARATIONS = (
    'string shadow_map = ""', "float shadow_x0 = 0", "float shadow_y0 = 0", "float shadow_w = 1",
    "float shadow_h = 1", 'string view_map = ""', "float view_x0 = 0", "float view_y0 = 0",
    "float view_w = 1", "float view_h = 1", "float view_scale = 1", "float altitude = 0",
    "float opacity = 0", "float fade0 = 0", "float fade1 = 1")

#: RSL helpers (before the shader): asinh, which RSL lacks.
CLOUD_FUNCTIONS_SL = (
    "float rtc_asinh(float asinh_u)",
    "{",
    "    float asinh_a = abs(asinh_u);",
    "    float asinh_r = log(asinh_a + sqrt(asinh_a * asinh_a + 1));",
    "    if (asinh_u < 0) {",
    "        asinh_r = -asinh_r;",
    "    }",
    "    return asinh_r;",
    "}",
    "")


def _view_st(i: str, out: str, k: str, x: str, y: str) -> list:
    """s, t of the view texture at (x, y): one call of rtc_asinh a statement (aqsl 1.8.4 gives
    every call of a user function in one expression the first call's result)."""
    return [f"{i}float {out}_ax{k} = rtc_asinh(({x} - view_x0) / view_scale);",
            f"{i}float {out}_ay{k} = rtc_asinh(({y} - view_y0) / view_scale);",
            f"{i}float {out}_sv{k} = 0.5 + {out}_ax{k} / view_w;",
            f"{i}float {out}_tv{k} = 0.5 - {out}_ay{k} / view_h;"]


def _fade_sl(i: str, out: str, x: str, y: str) -> list:
    return [f"{i}float {out}_r = max(abs({x}), abs({y}));",
            f"{i}float {out}_fade = 1 - smoothstep(fade0, fade1, {out}_r);"]


def cloud_shadow_lookup_sl(indent: str, x: str, y: str, out: str) -> list:
    """RSL statements (light shader): ``out`` = the coverage at the plane point (x, y) times
    the layer's edge fade — the shadow texture inside its rectangle, else the view texture;
    both looked up unconditionally (no texture() in a varying conditional), filtered by the
    shading grid's derivatives."""
    i = indent
    return [f"{i}float {out}_sn = ({x} - shadow_x0) / shadow_w;",
            f"{i}float {out}_tn = (shadow_y0 + shadow_h - {y}) / shadow_h;",
            *_view_st(i, out, "", x, y),
            f"{i}float {out}_an = float texture(shadow_map[0], {out}_sn, {out}_tn);",
            f"{i}float {out}_av = float texture(view_map[0], {out}_sv, {out}_tv);",
            f"{i}float {out}_in = step(0, {out}_sn) * step({out}_sn, 1) * step(0, {out}_tn)"
            f" * step({out}_tn, 1);",
            *_fade_sl(i, out, x, y),
            f"{i}float {out} = mix({out}_av, {out}_an, {out}_in) * {out}_fade;"]


def cloud_view_lookup_sl(indent: str, x: str, y: str, out: str, corners) -> list:
    """RSL statements (imager): ``out`` = the view texture's coverage filtered over the
    quadrilateral of the plane points ``corners`` (four (x, y) expressions: the pixel's
    footprint), times the edge fade at (x, y)."""
    i = indent
    lines = []
    for k, (cx, cy) in enumerate(corners):
        lines += _view_st(i, out, str(k), cx, cy)
    quad = ", ".join(f"{out}_sv{k}, {out}_tv{k}" for k in range(4))
    return lines + [f"{i}float {out}_av = float texture(view_map[0], {quad});",
                    *_fade_sl(i, out, x, y),
                    f"{i}float {out} = {out}_av * {out}_fade;"]


def _sun_sl(head) -> str:
    decl = ";\n".join("    " + d for d in CLOUD_PARAMETER_DECLARATIONS)
    return "\n".join(head + [
        "/* The sun: RenderMan's shadowdistant (a distant light reading the terrain's shadow map)",
        " * with the cloud layer's shadow: the ray from the shaded point towards the sun crosses",
        " * the layer (world z = altitude) at c; the light is scaled by 1 - opacity * alpha(c) *",
        " * fade(c), alpha baked from the model's Cycles noise (the shadow texture over the",
        " * sun-shadow footprint, else the view texture). opacity = 1 - exp(-density). */",
        "", *CLOUD_FUNCTIONS_SL,
        f"light {SUN_SHADER}(",
        "    float intensity = 1;",
        "    color lightcolor = 1;",
        "    point from = point \"shader\" (0, 0, 0);",
        "    point to = point \"shader\" (0, 0, 1);",
        "    string shadowname = \"\";",
        "    float samples = 16;",
        "    float width = 1;",
        decl + ")",
        "{",
        "    solar(to - from, 0.0) {",
        "        Cl = intensity * lightcolor;",
        "        if (shadowname != \"\") {",
        "            Cl *= 1 - shadow(shadowname, Ps, \"samples\", samples, \"swidth\", width,",
        "                             \"twidth\", width);",
        "        }",
        "        vector Lw = normalize(vtransform(\"world\", from - to));",
        "        float lz = zcomp(Lw);",
        "        if (shadow_map != \"\" && lz > 0) {",
        "            point Pw = transform(\"world\", Ps);",
        "            float climb = altitude - zcomp(Pw);",
        "            float k = max(climb, 0) / lz;",
        "            float cx = xcomp(Pw) + k * xcomp(Lw);",
        "            float cy = ycomp(Pw) + k * ycomp(Lw);",
        *cloud_shadow_lookup_sl("            ", "cx", "cy", "cover"),
        "            Cl *= 1 - opacity * cover * step(0, climb);",
        "        }",
        "    }",
        "}", ""])


def render_cloud_shaders(fx: EffectsPlan, *, scene_name: str, version: str) -> dict:
    """``{file name: text}``: ``rtc_sun.sl`` with clouds, else nothing."""
    if getattr(fx, "clouds", None) is None:
        return {}
    return {SUN_FILE: _sun_sl(_header(SUN_FILE, "the sun with the clouds' shadows (light shader)",
                                      scene_name, version))}


def sun_light_request(fx: EffectsPlan, textures, intensity: float, colour, direction,
                      shadow_map: str | None) -> str:
    """The ``LightSource "rtc_sun"`` line (clouds only): the stock shadowdistant's parameters
    plus :func:`cloud_parameters`."""
    def arr(v):
        return "[" + " ".join(format_float(0.0 if abs(float(c)) < 1e-12 else float(c))
                              for c in v) + "]"

    parts = [f'LightSource "{SUN_SHADER}" 2', f'"intensity" [{format_float(intensity)}]',
             f'"lightcolor" {arr(colour)}', f'"from" {arr(direction)}', '"to" [0 0 0]']
    if shadow_map:
        parts += [f'"string shadowname" ["{shadow_map}"]', '"float samples" [16]']
    return " ".join(parts + cloud_parameters(fx, textures))
