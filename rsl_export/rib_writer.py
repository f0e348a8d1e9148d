"""Write the RIB scene ``terrain.rib`` (spec §6) for Aqsis, streaming.

Coordinates. The RIB's world space *is* the terrain's object space of the
model: x east, y north, z up, metres, the map centred on the origin, z the
height above the lowest sample (``reference.grid_points_normals``). So the
shader's "shader" space (the space at the ``Surface`` call, here world) is the
space the numpy reference and the Cycles node groups evaluate in.

Camera. The model's camera stands at (x, y, terrain height + height above
terrain), looks along the compass heading (0 = north, +y) and pitch (0 =
horizontal, negative = down); Blender builds it as
``rotation_euler = (radians(90 + pitch), 0, radians(-heading))`` (XYZ), looking
down its local −z with +y up. RenderMan's camera space is left-handed, +y up,
looking down +z: it is Blender's camera space with z negated. The RIB's
world-to-camera ``Transform`` is therefore ``diag(1, 1, −1) · inverse(camera
matrix)``, written as RenderMan's row-vector matrix (translation in the last
row). ``Projection "perspective" "fov"`` takes the angle across the *smaller*
image dimension; the model's FOV is horizontal, so
``fov = 2·atan(tan(h/2)·min(W, H)/W)``.

Terrain. ``Basis "b-spline" 1 "b-spline" 1`` and one ``PatchMesh "bicubic"``
whose control points are the heightmap samples (rows south → north, so that
u runs east and v north), with one ring of phantom points ``2·P_edge −
P_inner`` around them: a uniform cubic B-spline then starts exactly at the
edge samples, so the surface covers the whole map as Blender's Subdivision
Surface does (without the ring it would stop one sample short of every
edge). The points are written row by row; the text is never held in memory.

Light. ``distantlight`` from the sun direction with intensity
strength/π and the sun's linear colour (RenderMan's ``diffuse()`` has no
1/π, Cycles' diffuse BSDF has); ``ambientlight`` with the ambient colour
(linear) and strength. ``Exposure 1 2.2`` approximates the sRGB display
transform of the Blender render. Aqsis lights cast no shadows here.
"""

from __future__ import annotations

import math

import numpy as np

from ..terrain_model.colour import srgb_to_linear
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.plan import ScenePlan
from ..terrain_model.scene import Scene
from ..terrain_model.terrain import sun_direction
from .modules import SHADER_NAME, ShaderParameter, comment_text
from .numbers import format_float, format_float_array, format_int

__all__ = ["RIB_FILE", "IMAGE_FILE", "camera_world_matrix", "world_to_camera_rib",
           "renderman_fov", "pixel_samples", "rib_string", "control_point_grid", "ground_height",
           "camera_position", "write_rib"]

RIB_FILE = "terrain.rib"
IMAGE_FILE = "terrain.tiff"


# --------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------

def ground_height(heightmap: Heightmap, x_m: float, y_m: float) -> float:
    """``terrain.terrain_height_at`` (bilinear, metres above the lowest sample, clamped to
    the map) computed from the four samples around (x, y) only — the model's function
    copies the whole map to float64, which a streaming export of a 4097² map avoids."""
    h = heightmap.heights
    rows, cols = h.shape
    c = x_m / heightmap.cell_size_m + (cols - 1) / 2.0
    r = (rows - 1) / 2.0 - y_m / heightmap.cell_size_m
    c = min(max(c, 0.0), cols - 1.0)
    r = min(max(r, 0.0), rows - 1.0)
    c0 = min(int(c), cols - 2)
    r0 = min(int(r), rows - 2)
    tc, tr = c - c0, r - r0
    low = heightmap.min_m
    q = h[r0:r0 + 2, c0:c0 + 2].astype(np.float64) - low
    top = q[0, 0] * (1 - tc) + q[0, 1] * tc
    bottom = q[1, 0] * (1 - tc) + q[1, 1] * tc
    return float(top * (1 - tr) + bottom * tr)


def camera_position(scene: Scene, heightmap: Heightmap) -> np.ndarray:
    """Camera location (metres, object/world space): map position + height above terrain."""
    cam = scene.camera
    ground = ground_height(heightmap, cam.x_m, cam.y_m)
    return np.array([cam.x_m, cam.y_m, ground + cam.height_above_terrain_m], dtype=np.float64)


def camera_world_matrix(position, heading_deg: float, pitch_deg: float) -> np.ndarray:
    """Blender's camera-to-world matrix (4×4, column vectors) for the model's camera.

    ``T(position) · Rz(−heading) · Rx(90° + pitch)``: Blender's XYZ Euler
    ``(radians(90 + pitch), 0, radians(−heading))``.
    """
    ax = math.radians(90.0 + pitch_deg)
    az = math.radians(-heading_deg)
    cx, sx = math.cos(ax), math.sin(ax)
    cz, sz = math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]], dtype=np.float64)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]], dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] = rz @ rx
    m[:3, 3] = np.asarray(position, dtype=np.float64)
    return m


def world_to_camera_rib(camera_matrix) -> np.ndarray:
    """RenderMan ``Transform`` matrix (4×4, row-vector convention) from a Blender camera matrix.

    RenderMan camera space = Blender camera space with z negated; a point p
    (row vector, homogeneous) maps to ``p · M``.
    """
    view = np.linalg.inv(np.asarray(camera_matrix, dtype=np.float64))   # world → Blender camera
    flip = np.diag([1.0, 1.0, -1.0, 1.0])                                # → left-handed, +z forward
    return (flip @ view).T


def renderman_fov(horizontal_fov_deg: float, width: int, height: int) -> float:
    """RenderMan's fov (degrees, across the smaller image side) from a horizontal FOV."""
    half = math.radians(horizontal_fov_deg) / 2.0
    return math.degrees(2.0 * math.atan(math.tan(half) * min(width, height) / width))


def pixel_samples(samples: int) -> int:
    """Per-axis PixelSamples for an image's total samples: ceil(sqrt(samples)), at least 1."""
    return max(1, math.ceil(math.sqrt(max(1, int(samples))) - 1e-12))


# --------------------------------------------------------------------------
# Text
# --------------------------------------------------------------------------

def rib_string(text) -> str:
    """A RIB string literal: quoted, with ``\\``, ``"`` and control characters escaped.

    Non-ASCII characters become octal escapes of their UTF-8 bytes, so the
    file stays ASCII.
    """
    out = ['"']
    for byte in str(text).encode("utf-8"):
        ch = chr(byte)
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif 32 <= byte < 127:
            out.append(ch)
        else:
            out.append("\\%03o" % byte)
    out.append('"')
    return "".join(out)


def _snap(v: float) -> float:
    """Rounding noise of trigonometry (|v| < 1e-12, e.g. cos 90° = 6e-17) written as 0."""
    return 0.0 if abs(float(v)) < 1e-12 else float(v)


def _array(values) -> str:
    return "[" + " ".join(format_float(_snap(v)) for v in values) + "]"


def _shader_parameter(p: ShaderParameter) -> str:
    return f"{rib_string(p.type + ' ' + p.name)} {_array(p.value)}"


# --------------------------------------------------------------------------
# Terrain control points
# --------------------------------------------------------------------------

def _kept(n: int, factor: int) -> np.ndarray:
    """Sample indices kept by ``terrain.decimate`` (every factor-th and the last)."""
    if factor <= 1:
        return np.arange(n)
    return np.unique(np.r_[np.arange(0, n, factor), n - 1])


def control_point_grid(heightmap: Heightmap, decimate: int = 1):
    """Positions of the (decimated) samples, without phantom ring.

    Returns ``xs`` (float32, west → east), ``ys`` (float32, south → north),
    the kept row indices in south → north order and the kept column indices.
    x = (col − (cols−1)/2)·cell, y = ((rows−1)/2 − row)·cell as the reference
    computes them; decimation keeps every ``decimate``-th sample and the last
    (``terrain.decimate``), at their true positions.
    """
    rows, cols = heightmap.heights.shape
    cell = float(heightmap.cell_size_m)
    ci = _kept(cols, decimate)
    ri = _kept(rows, decimate)[::-1]                  # south → north
    xs = ((ci - (cols - 1) / 2.0) * cell).astype(np.float32)
    ys = (((rows - 1) / 2.0 - ri) * cell).astype(np.float32)
    return xs, ys, ri, ci


def _with_phantoms(values: np.ndarray) -> np.ndarray:
    """1-D float64: prepend 2·v0 − v1, append 2·v_last − v_prev."""
    v = np.asarray(values, dtype=np.float64)
    return np.concatenate([[2 * v[0] - v[1]], v, [2 * v[-1] - v[-2]]])


def _patch_rows(heightmap: Heightmap, decimate: int):
    """Yield (y, z row) of the control points, south → north, phantom rows and columns included.

    y is a float32 scalar, z a float32 array of length cols + 2 (x is the same
    for every row: ``_with_phantoms(xs)``). z = float32(height − lowest sample).
    """
    _, ys, ri, ci = control_point_grid(heightmap, decimate)
    lowest = float(np.min(heightmap.heights))
    heights = heightmap.heights
    y_all = _with_phantoms(ys).astype(np.float32)

    def z_row(r):
        z = (heights[r, ci].astype(np.float64) - lowest).astype(np.float32)
        return _with_phantoms(z)

    yield y_all[0], (2 * z_row(ri[0]) - z_row(ri[1])).astype(np.float32)
    for k, r in enumerate(ri):
        yield y_all[k + 1], z_row(r).astype(np.float32)
    yield y_all[-1], (2 * z_row(ri[-1]) - z_row(ri[-2])).astype(np.float32)


# --------------------------------------------------------------------------
# The file
# --------------------------------------------------------------------------

def write_rib(fh, scene: Scene, heightmap: Heightmap, plan: ScenePlan, parameters, *,
              version: str, decimate: int = 1, decimation_note: str = "",
              display_file: str = IMAGE_FILE, shader: str = SHADER_NAME, effects=None) -> None:
    """Write the RIB scene to the text file ``fh``, streaming the patch mesh row by row.

    ``heightmap`` is the terrain as Cycles sees it (z is measured from its
    lowest sample); ``decimate`` keeps every n-th sample for the patch mesh
    only. ``parameters`` are the shader's :class:`ShaderParameter` list. A non-finite
    height raises ValueError when its row is reached (``export_scene`` checks first).
    ``effects`` (an ``EffectsPlan``) adds the haze ``Atmosphere``, the water
    ``Polygon`` and, for a physical sky, an ambient light of the sky's mean
    radiance (``effects.py``).
    """
    from .effects import ambient_for_sky, atmosphere_request, water_polygon

    rows, cols = heightmap.heights.shape
    if rows < 2 or cols < 2:
        raise ValueError(f"the heightmap is {cols}×{rows} samples; a patch mesh needs at least 2×2")
    im = scene.image
    cam = scene.camera
    w = fh.write

    position = camera_position(scene, heightmap)
    cam_matrix = camera_world_matrix(position, cam.heading_deg, cam.pitch_deg)
    transform = world_to_camera_rib(cam_matrix)
    fov = renderman_fov(cam.fov_deg, im.width, im.height)
    ps = pixel_samples(im.samples)
    ex, ey = heightmap.extent_m
    reach = math.hypot(ex, ey) + heightmap.range_m + abs(float(position[2]))
    far = max(1000.0, 4.0 * reach)

    sun_dir = sun_direction(scene.sun.azimuth_deg, scene.sun.elevation_deg)
    sun_rgb = srgb_to_linear(scene.sun.colour)
    amb_rgb = srgb_to_linear(scene.ambient.colour)
    amb_strength = float(scene.ambient.strength)
    amb_note = f"colour (linear) x strength {format_float(scene.ambient.strength)}"
    sky_ambient = ambient_for_sky(scene, effects) if effects is not None else None
    if sky_ambient is not None:
        amb_strength, amb_rgb = sky_ambient
        amb_note = "the physical sky's mean radiance (the sky itself is not exported)"

    xs, ys, _, _ = control_point_grid(heightmap, decimate)
    nu, nv = len(xs) + 2, len(ys) + 2

    w("##RenderMan RIB\n")
    w(f"# {RIB_FILE} -- written by RTC Terrain {comment_text(version)} from the scene "
      f"\"{comment_text(scene.name)}\".\n")
    w("# Render (see docs/aqsis.md):  aqsl -I. terrain_shader.sl  &&  aqsis terrain.rib\n")
    w("# World space = the terrain's object space: x east, y north, z up, metres,\n")
    w("# z = height above the lowest sample. RenderMan camera space: left-handed, y up, +z forward.\n")
    w('Option "searchpath" "shader" [".:&"]\n')
    w(f"Format {format_int(im.width)} {format_int(im.height)} 1\n")
    w(f"# image samples {format_int(im.samples)} -> ceil(sqrt) per axis\n")
    w(f"PixelSamples {ps} {ps}\n")
    w("# gain 1, gamma 2.2: close to the sRGB display transform of the Blender render\n")
    w("Exposure 1 2.2\n")
    w(f"Display {rib_string(display_file)} \"file\" \"rgb\"\n")
    w(f"# horizontal FOV {format_float(cam.fov_deg)} deg -> RenderMan fov across the smaller "
      f"image side\n")
    w(f"Projection \"perspective\" \"fov\" [{format_float(fov)}]\n")
    w(f"Clipping 0.01 {format_float(far)}\n")
    w(f"# camera at ({', '.join(format_float(v) for v in position)}) m, heading "
      f"{format_float(cam.heading_deg)} deg, pitch {format_float(cam.pitch_deg)} deg;\n")
    w("# world-to-camera = diag(1, 1, -1) * inverse(Blender camera matrix), row-vector form\n")
    w(f"Transform {_array(transform.ravel())}\n")
    w("WorldBegin\n")
    w(f"  # ambient: {amb_note}\n")
    w(f"  LightSource \"ambientlight\" 1 \"intensity\" [{format_float(amb_strength)}] "
      f"\"lightcolor\" {_array(amb_rgb)}\n")
    w(f"  # sun: azimuth {format_float(scene.sun.azimuth_deg)} deg, elevation "
      f"{format_float(scene.sun.elevation_deg)} deg; intensity = strength "
      f"{format_float(scene.sun.strength)} / pi\n")
    w(f"  LightSource \"distantlight\" 2 \"intensity\" [{format_float(scene.sun.strength / math.pi)}] "
      f"\"lightcolor\" {_array(sun_rgb)} \"from\" {_array(sun_dir)} \"to\" [0 0 0]\n")
    for line in (atmosphere_request(effects) if effects is not None else []):
        w(line + "\n")
    w("  AttributeBegin\n")
    w(f"    Surface {rib_string(shader)}\n")
    for p in parameters:
        w(f"      {_shader_parameter(p)}\n")
    w("    Basis \"b-spline\" 1 \"b-spline\" 1\n")
    note = f"; {comment_text(decimation_note)}" if decimation_note else ""
    w(f"    # {cols}x{rows} samples, decimate {decimate} -> {nu - 2}x{nv - 2} control points "
      f"+ a ring of phantom points{note}\n")
    w("    # rows south -> north; in each row x west -> east: x y z\n")
    w(f"    PatchMesh \"bicubic\" {nu} \"nonperiodic\" {nv} \"nonperiodic\" \"P\" [\n")
    xs_txt = format_float_array(_with_phantoms(xs).astype(np.float32))
    for y, z_row in _patch_rows(heightmap, decimate):
        ys_txt = format_float(y)
        zs_txt = format_float_array(z_row)
        w(" ".join([f"{a} {ys_txt} {b}" for a, b in zip(xs_txt, zs_txt)]))
        w("\n")
    w("    ]\n")
    w("  AttributeEnd\n")
    for line in (water_polygon(effects) if effects is not None else []):
        w(line + "\n")
    w("WorldEnd\n")
