"""The world around the terrain in RenderMan: the sky behind it, the sun's shadow map, the display.

* **Sky** → ``rtc_sky.sl``, an ``imager`` shader (``Imager "rtc_sky"``): for
  each pixel it turns the pixel's position into the camera ray's world
  direction and puts the world's radiance behind what the terrain leaves
  uncovered, ``Ci + (1 − alpha)·sky(d)`` — what Cycles' world shows the
  camera: the colour sky's ambient colour × strength, below the horizon the
  haze's radiance when there is haze (the same smooth step over 0.03 of the
  ray's z as ``node_groups.effects.add_horizon_haze``), or, for a physical
  sky, a latitude–longitude picture of Cycles' own sky (``rtc_sky.tif``,
  written when the export is given one: ``world_sky_image``) or else its mean
  radiance. Then it applies the sRGB transfer function exactly, so the 8-bit
  image holds what Cycles' "Standard" view transform writes (``Exposure 1 1``:
  the imager runs after exposure, before quantization).
* **Clouds** (only with ``[effects.clouds]``): the imager also crosses each
  pixel's ray with the cloud layer and mixes the lit cloud in by its opacity —
  behind the surfaces when the camera is below the layer, in front of them when
  above (the layer is above all the terrain, so that is exact).
* **Sun shadows** → a first frame renders the terrain's depth from the sun
  (orthographic, ``Hider "hidden" "depthfilter" "midpoint"``, so a lit
  surface never shadows itself and no bias is needed) into ``rtc_sun.z``;
  ``MakeShadow`` turns it into ``rtc_sun.shad``; the second frame lights the
  terrain with the stock ``shadowdistant`` light reading it — RenderMan's way
  to cast shadows without ray tracing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .effects import (CLOUD_FUNCTIONS_SL, CLOUD_PARAMETER_DECLARATIONS, cloud_parameters,
                      cloud_view_lookup_sl, sky_colour)
from ..terrain_model.tiff import write_tiff
from .modules import comment_text
from .numbers import format_float

__all__ = ["SKY_SHADER", "SKY_FILE", "SKY_TEXTURE", "SKY_TIFF", "SHADOW_DEPTH", "SHADOW_MAP",
           "SHADOW_RESOLUTION", "HORIZON_BAND", "sky_imager_sl", "sky_request", "SunView",
           "sun_view", "write_sky_tiff", "write_texture_tiff",
           "make_texture_request"]

SKY_SHADER = "rtc_sky"
SKY_FILE = "rtc_sky.sl"
#: A lat-long picture of the world (linear float RGB TIFF) and its mipmapped texture.
SKY_TIFF = "rtc_sky.tif"
SKY_TEXTURE = "rtc_sky.tex"
SHADOW_DEPTH = "rtc_sun.z"
SHADOW_MAP = "rtc_sun.shad"
#: Texels of the sun's depth map along its longer side.
SHADOW_RESOLUTION = 2048
#: The camera's near clip (metres), as ``rib_writer.CLIP_NEAR_M`` and Blender's clip_start.
CLIP_NEAR_M = 0.01
#: Colour sky in haze: the background is all haze this far below the horizon (z of the unit
#: view direction), as node_groups.effects.HORIZON_BAND.
HORIZON_BAND = 0.03


def _num(x) -> str:
    return format_float(np.float32(x))


def sky_imager_sl(scene_name: str, version: str, clouds: bool = False) -> str:
    """The text of ``rtc_sky.sl`` (``clouds``: with the cloud layer, :func:`_cloud_imager_sl`)."""
    lines = [
        f"/* {SKY_FILE} -- the world behind the terrain, and the display transform.",
        f" * Written by RTC Terrain {comment_text(version)} for the scene \"{comment_text(scene_name)}\".",
        " * Compile with Aqsis 1.8:  aqsl rtc_sky.sl  (see docs/aqsis.md).",
        " * P is the pixel's raster position (x right, y down, whole pixels); the ray through the",
        " * pixel's centre has the world direction forward + sx * right + sy * up, where right and",
        " * up are already scaled by the tangents of the half field of view. The world's radiance",
        " * fills what the surfaces leave uncovered (1 - alpha); then the sRGB transfer function",
        " * (what Cycles' Standard view transform writes), so use Exposure 1 1. */",
        "",
        "float rtc_srgb(float srgb_in)",
        "{",
        "    float srgb_x = clamp(srgb_in, 0, 1);",
        "    float srgb_e = 0;",
        "    if (srgb_x <= 0.0031308) {",
        "        srgb_e = 12.92 * srgb_x;",
        "    } else {",
        "        srgb_e = 1.055 * pow(srgb_x, 1 / 2.4) - 0.055;",
        "    }",
        "    return srgb_e;",
        "}",
        "",
        *(CLOUD_FUNCTIONS_SL if clouds else ()),
        f"imager {SKY_SHADER}(",
        "    color sky = color (0, 0, 0);",
        "    string skymap = \"\";",
        "    float haze_below_horizon = 0;",
        "    color haze = color (0, 0, 0);",
        f"    float band = {_num(HORIZON_BAND)};",
        "    vector forward = vector (0, 1, 0);",
        "    vector right = vector (1, 0, 0);",
        "    vector up = vector (0, 0, 1);",
        "    float width = 1;",
        "    float height = 1" + (_CLOUD_IMAGER_PARAMS if clouds else "") + ")",
        "{",
        "    float sx = 2 * (xcomp(P) + 0.5) / width - 1;",
        "    float sy = 1 - 2 * (ycomp(P) + 0.5) / height;",
        "    vector d = normalize(forward + sx * right + sy * up);",
        "    color world = sky;",
        "    if (skymap != \"\") {",
        "        /* lat-long: s = 0.5 + atan(x, y) / 2pi (north at the centre, east to the right),",
        "         * t = 0.5 - asin(z) / pi (zenith at the top) */",
        "        float ss = 0.5 + atan(xcomp(d), ycomp(d)) / (2 * PI);",
        "        float tt = 0.5 - asin(clamp(zcomp(d), -1, 1)) / PI;",
        "        world = color texture(skymap, ss, tt, ss, tt, ss, tt, ss, tt);",
        "    }",
        "    if (haze_below_horizon > 0) {",
        "        world = mix(world, haze, smoothstep(0, band, -zcomp(d)));",
        "    }",
        "    color lin = Ci + (1 - alpha) * world;",
        *(_cloud_imager_sl() if clouds else []),
        "    float r_lin = comp(lin, 0);",
        "    float g_lin = comp(lin, 1);",
        "    float b_lin = comp(lin, 2);",
        "    /* one call a statement: aqsl 1.8.4 gives every call of a user function in one",
        "     * expression the first call's result */",
        "    float r_out = rtc_srgb(r_lin);",
        "    float g_out = rtc_srgb(g_lin);",
        "    float b_out = rtc_srgb(b_lin);",
        "    Ci = color (r_out, g_out, b_out);",
        "    Oi = 1;",
        "    alpha = 1;",
        "}", ""]
    return "\n".join(lines)


def sky_request(scene, fx, camera_matrix, width: int, height: int, *, skymap: str = "",
                cloud_textures=()) -> str:
    """The RIB ``Imager`` line for the scene's camera (Blender camera-to-world ``camera_matrix``);
    ``cloud_textures`` (``effects.cloud_textures``) adds the cloud layer's parameters."""
    m = np.asarray(camera_matrix, dtype=np.float64)
    tan_x = math.tan(math.radians(scene.camera.fov_deg) / 2.0)
    tan_y = tan_x * height / width
    right = m[:3, 0] * tan_x
    up = m[:3, 1] * tan_y
    forward = -m[:3, 2]
    colour_sky = fx is None or fx.sky is None
    haze = fx.haze if fx is not None else None
    below = 1 if (haze is not None and colour_sky) else 0
    haze_rgb = haze.radiance if haze is not None else np.zeros(3)

    def arr(v):
        return "[" + " ".join(_num(0.0 if abs(c) < 1e-12 else c) for c in v) + "]"

    parts = [f'Imager "{SKY_SHADER}"',
             f'"color sky" {arr(sky_colour(scene, fx))}']
    if skymap:
        parts.append(f'"string skymap" ["{skymap}"]')
    parts += [f'"float haze_below_horizon" [{below}]', f'"color haze" {arr(haze_rgb)}',
              f'"vector forward" {arr(forward)}', f'"vector right" {arr(right)}',
              f'"vector up" {arr(up)}', f'"float width" [{int(width)}]',
              f'"float height" [{int(height)}]']
    if cloud_textures and fx is not None and fx.clouds is not None:
        parts += _cloud_request(fx, m[:3, 3], cloud_textures)
    return " ".join(parts)


# --------------------------------------------------------------------------
# The cloud layer in the imager (issue 18)
# --------------------------------------------------------------------------

#: The imager's cloud parameters: the shared ones (``effects.CLOUD_PARAMETER_DECLARATIONS``),
#: the camera's position (world metres, as floats: no space transform), the lit cloud's
#: radiance and the camera's near clip (a layer nearer than that is not seen, as in Cycles).
_CLOUD_IMAGER_PARAMS = "".join(";\n    " + d for d in CLOUD_PARAMETER_DECLARATIONS + (
    "float eye_x = 0", "float eye_y = 0", "float eye_z = 0", "color cloud = color (1, 1, 1)",
    "float clip = 0.01"))


def _cloud_imager_sl() -> list:
    """The imager's cloud term: the pixel's ray (and its four corner rays, for the texture
    filter) crosses the layer at eye + (altitude − eye_z)/v_z · v; there the layer's opacity o
    (baked alpha × fade × opacity). Seen from below (camera under the layer) the clouds are
    behind everything the surfaces show: the world behind them becomes mix(world, cloud, o);
    seen from above they are in front of everything: the whole pixel mixes towards the
    cloud. Rays along the layer, away from it or meeting it nearer than ``clip`` see none."""
    corners = []
    lines = ["    if (view_map != \"\") {",
             "        float hgt = altitude - eye_z;",
             "        vector vc = forward + sx * right + sy * up;",
             "        float vz = zcomp(vc);",
             "        float kc = 0;",
             "        if (vz * hgt > 0) {",
             "            kc = hgt / vz;",
             "        }",
             "        if (kc * length(vc) > clip) {",
             "            float px = 1 / width;",
             "            float py = 1 / height;"]
    for k, (dx, dy) in enumerate(((-1, 1), (1, 1), (-1, -1), (1, -1))):
        sxe = f"sx {'-' if dx < 0 else '+'} px"
        sye = f"sy {'-' if dy < 0 else '+'} py"
        lines += [f"            vector v{k} = forward + ({sxe}) * right + ({sye}) * up;",
                  f"            float z{k} = zcomp(v{k});",
                  "            if (hgt > 0) {",
                  f"                z{k} = max(z{k}, 0.25 * vz);",
                  "            } else {",
                  f"                z{k} = min(z{k}, 0.25 * vz);",
                  "            }",
                  f"            float x{k} = eye_x + hgt / z{k} * xcomp(v{k});",
                  f"            float y{k} = eye_y + hgt / z{k} * ycomp(v{k});"]
        corners.append((f"x{k}", f"y{k}"))
    lines += ["            float xc = eye_x + kc * xcomp(vc);",
              "            float yc = eye_y + kc * ycomp(vc);",
              *cloud_view_lookup_sl("            ", "xc", "yc", "cover", corners),
              "            float o = opacity * cover;",
              "            if (hgt > 0) {",
              "                lin = Ci + (1 - alpha) * mix(world, cloud, o);",
              "            } else {",
              "                lin = mix(lin, cloud, o);",
              "            }",
              "        }",
              "    }"]
    return lines


def _cloud_request(fx, eye, textures) -> list:
    c = fx.clouds
    rgb = " ".join(_num(v) for v in c.radiance)
    return cloud_parameters(fx, textures) + [
        f'"float eye_x" [{_num(eye[0])}]', f'"float eye_y" [{_num(eye[1])}]',
        f'"float eye_z" [{_num(eye[2])}]', f'"color cloud" [{rgb}]',
        f'"float clip" [{_num(CLIP_NEAR_M)}]']


@dataclasses.dataclass(frozen=True)
class SunView:
    """The sun's orthographic camera over the terrain, for the shadow depth map."""

    transform: np.ndarray
    """4×4 world → camera, RenderMan row-vector form."""
    window: tuple
    """ScreenWindow (left, right, bottom, top) in metres."""
    resolution: tuple
    """(width, height) texels."""
    near: float
    far: float


def sun_view(extent_m, z_max_m: float, sun_dir, resolution: int = SHADOW_RESOLUTION) -> SunView:
    """An orthographic camera looking along −``sun_dir`` that sees the whole terrain box.

    ``extent_m`` = (x, y) size of the map centred on the origin; z from 0 to ``z_max_m``.
    """
    s = np.asarray(sun_dir, dtype=np.float64)
    s = s / np.linalg.norm(s)
    f = -s
    helper = np.array([0.0, 0.0, 1.0]) if abs(f[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    r = np.cross(helper, f)
    r /= np.linalg.norm(r)
    u = np.cross(f, r)
    ex, ey = (float(v) for v in extent_m)
    zt = max(float(z_max_m), 0.0)
    corners = np.array([[x, y, z] for x in (-ex / 2, ex / 2) for y in (-ey / 2, ey / 2)
                        for z in (0.0, zt)])
    centre = np.array([0.0, 0.0, zt / 2])
    radius = float(np.max(np.linalg.norm(corners - centre, axis=1))) + 1.0
    origin = centre + s * 2.0 * radius
    basis = np.stack([r, u, f], axis=1)                  # columns: camera x, y, z in world
    cam = (corners - origin) @ basis
    lo, hi = cam.min(axis=0), cam.max(axis=0)
    pad = 0.01 * max(hi[0] - lo[0], hi[1] - lo[1], 1e-6)
    x0, x1, y0, y1 = lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad
    w, h = x1 - x0, y1 - y0
    if w >= h:
        rw = int(resolution)
        rh = max(16, int(math.ceil(resolution * h / w)))
        h_fit = w * rh / rw
        cy = (y0 + y1) / 2
        y0, y1 = cy - h_fit / 2, cy + h_fit / 2
    else:
        rh = int(resolution)
        rw = max(16, int(math.ceil(resolution * w / h)))
        w_fit = h * rw / rh
        cx = (x0 + x1) / 2
        x0, x1 = cx - w_fit / 2, cx + w_fit / 2
    m = np.eye(4)
    m[:3, :3] = basis
    m[3, :3] = -origin @ basis
    near = max(1e-3, float(lo[2]) * 0.5)
    far = float(hi[2]) * 1.5 + 1.0
    return SunView(m, (x0, x1, y0, y1), (rw, rh), near, far)


def write_sky_tiff(path, rgb) -> None:
    """Write (rows, cols, 3) linear RGB as a float TIFF (row 0 = zenith) for ``MakeTexture``."""
    write_texture_tiff(path, np.asarray(rgb, dtype=np.float32)[..., :3])


def write_texture_tiff(path, pixels) -> None:
    """Write (rows, cols, 3) float32 or uint16 pixels as a TIFF (row 0 = the top) for
    ``MakeTexture`` (``tiff.write_tiff``: no OpenImageIO needed inside Blender)."""
    write_tiff(path, pixels)


def make_texture_request() -> str:
    """``MakeTexture`` of the sky picture: periodic in azimuth, clamped at the poles."""
    return f'MakeTexture "{SKY_TIFF}" "{SKY_TEXTURE}" "periodic" "clamp" "gaussian" 1 1'
