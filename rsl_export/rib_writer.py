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

import dataclasses
import math

import numpy as np

from ..terrain_model.colour import srgb_to_linear
from ..terrain_model.heightmap import Heightmap, terrain_height_at
from ..terrain_model.plan import ScenePlan
from ..terrain_model.scene import Scene
from ..terrain_model.terrain import sun_direction
from .displacement import HEIGHTS_TEXTURE, HEIGHTS_TIFF
from .effects import ambient_for_sky, atmosphere_request, water_polygon
from .effects import cloud_make_texture_requests, cloud_textures, sun_light_request
from .modules import AOV_LINEAR, CONSTANT_SHADING, SHADER_NAME, ShaderParameter, comment_text
from .numbers import format_float, format_float_array, format_int
from .pixel_filter import DEFAULT_PIXEL_FILTER, supersample_of, supersampled_name
from .world import (SHADOW_DEPTH, SHADOW_MAP, SHADOW_RESOLUTION, make_texture_request, sky_request,
                    sun_view)

__all__ = ["RIB_FILE", "IMAGE_FILE", "camera_world_matrix", "world_to_camera_rib",
           "renderman_fov", "pixel_samples", "PIXEL_SAMPLES_RANGE", "rib_string", "control_point_grid",
           "camera_position", "write_rib"]

RIB_FILE = "terrain.rib"
IMAGE_FILE = "terrain.tiff"
#: Near clipping distance (metres), as the Blender camera's clip_start.
CLIP_NEAR_M = 0.01


# --------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------

def camera_position(scene: Scene, heightmap: Heightmap) -> np.ndarray:
    """Camera location (metres, object/world space): map position + height above terrain."""
    cam = scene.camera
    ground = terrain_height_at(heightmap, cam.x_m, cam.y_m)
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


_per_axis = pixel_samples      # write_rib's parameter of that name hides the function there
#: The per-axis PixelSamples an export may ask for (``--pixel-samples``).
PIXEL_SAMPLES_RANGE = (1, 64)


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
    x = (col − (cols−1)/2)·dx, y = ((rows−1)/2 − row)·dy as the reference
    computes them; decimation keeps every ``decimate``-th sample and the last
    (``terrain.decimate``), at their true positions.
    """
    rows, cols = heightmap.heights.shape
    dx, dy = heightmap.cell_xy_m
    ci = _kept(cols, decimate)
    ri = _kept(rows, decimate)[::-1]                  # south → north
    xs = ((ci - (cols - 1) / 2.0) * dx).astype(np.float32)
    ys = (((rows - 1) / 2.0 - ri) * dy).astype(np.float32)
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
# Terrain tiles: the patch mesh in pieces, cut to what the camera sees
# --------------------------------------------------------------------------

#: Patches along each side of one tile (one ``PatchMesh`` of (T + 3)² control points).
TILE_PATCHES = 32
#: Extra field of view (fraction of the half-angle tangents) kept around the frustum when
#: culling, for the pixel filter's reach.
CULL_MARGIN = 0.05
#: Aqsis splits a primitive whose bound reaches the eye plane (camera z ≤ FLT_EPSILON) and drops
#: it after its eyesplits limit with a warning; a tile whose bound reaches this camera z is
#: written as single patches, each of which the culling has kept.
EYE_PLANE_Z = 1e-3


@dataclasses.dataclass(frozen=True)
class ViewCull:
    """The perspective camera's frustum in world space, for culling patches by their hulls."""

    transform: np.ndarray
    """4×4 world → RenderMan camera (row-vector form)."""
    tan_x: float
    tan_y: float
    near: float

    def camera_points(self, pts: np.ndarray) -> np.ndarray:
        """(..., 3) world points → float32 RenderMan camera space."""
        m = self.transform.astype(np.float32)
        return np.asarray(pts, dtype=np.float32) @ m[:3, :3] + m[3, :3]

    def outside_plane(self, cam: np.ndarray, k: int) -> np.ndarray:
        """(...) bool: camera-space points outside frustum plane k (0 near, 1–4 the sides)."""
        x, y, z = cam[..., 0], cam[..., 1], cam[..., 2]
        if k == 0:
            return z < self.near
        if k == 1:
            return x < -self.tan_x * z
        if k == 2:
            return x > self.tan_x * z
        if k == 3:
            return y < -self.tan_y * z
        return y > self.tan_y * z

    def outside(self, cam: np.ndarray) -> np.ndarray:
        """(..., 5) bool: camera-space points outside each frustum plane."""
        return np.stack([self.outside_plane(cam, k) for k in range(5)], axis=-1)

    def hidden(self, cam: np.ndarray, cam2: np.ndarray | None = None) -> np.ndarray:
        """(R−3, C−3) bool for a (R, C, 3) camera-space control grid: patches whose 16 control
        points (the convex hull holds the patch) all lie outside one frustum plane; with
        ``cam2`` (the same grid moved), the 32 points of both."""
        out = np.zeros((cam.shape[0] - 3, cam.shape[1] - 3), dtype=bool)
        for k in range(5):
            o = self.outside_plane(cam, k)
            if cam2 is not None:
                o &= self.outside_plane(cam2, k)
            out |= _window_all(o)
        return out


def _window_all(a: np.ndarray) -> np.ndarray:
    """AND over every 4×4 window of the first two axes: (R, C, ...) → (R−3, C−3, ...)."""
    r = a[:-3] & a[1:-2] & a[2:-1] & a[3:]
    return r[:, :-3] & r[:, 1:-2] & r[:, 2:-1] & r[:, 3:]


def _window_min(a: np.ndarray) -> np.ndarray:
    r = np.minimum(np.minimum(a[:-3], a[1:-2]), np.minimum(a[2:-1], a[3:]))
    return np.minimum(np.minimum(r[:, :-3], r[:, 1:-2]), np.minimum(r[:, 2:-1], r[:, 3:]))


@dataclasses.dataclass
class TileStats:
    """What the terrain writer emitted (for notes and tests)."""

    patches: int = 0
    tiles: int = 0
    single_patches: int = 0
    culled_patches: int = 0
    eye_plane_pieces: int = 0
    """Refined pieces still across the eye plane after :data:`MAX_REFINE_PIECES`, left out."""


def _control_bands(heightmap: Heightmap, decimate: int, tile: int):
    """Yield (x_row, ys (k,), zs (k, nu)) float32 bands of tile + 3 control rows, overlapping by 3."""
    xs, _, _, _ = control_point_grid(heightmap, decimate)
    x_row = _with_phantoms(xs).astype(np.float32)
    ys, zs = [], []
    for y, z in _patch_rows(heightmap, decimate):
        ys.append(y)
        zs.append(z)
        if len(ys) == tile + 3:
            yield x_row, np.array(ys, dtype=np.float32), np.array(zs, dtype=np.float32)
            ys, zs = ys[-3:], zs[-3:]
    if len(ys) > 3:
        yield x_row, np.array(ys, dtype=np.float32), np.array(zs, dtype=np.float32)


def _points_text(xt, yt, zt) -> str:
    """Rows of "x y z" triples: xt (cols,) strings, yt (rows,) strings, zt (rows, cols) strings."""
    return "\n".join(" ".join(f"{a} {yr} {b}" for a, b in zip(xt, zrow))
                     for yr, zrow in zip(yt, zt))


@dataclasses.dataclass
class _Band:
    """A band of control rows: x (cols,) and y (rows,) float32 with their text, z (rows, cols)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray

    def __post_init__(self):
        self.xt = format_float_array(self.x)
        self.yt = [format_float(v) for v in self.y]

    def net(self, r0: int, c0: int) -> np.ndarray:
        """The 4×4×3 float64 control net of patch (r0, c0)."""
        net = np.empty((4, 4, 3), dtype=np.float64)
        net[..., 0] = self.x[None, c0:c0 + 4]
        net[..., 1] = self.y[r0:r0 + 4, None]
        net[..., 2] = self.z[r0:r0 + 4, c0:c0 + 4]
        return net


def _emit_mesh(w, band: _Band, r0, r1, c0, c1, indent, stats) -> None:
    """Patches rows r0..r1, columns c0..c1 of the band as one PatchMesh (control points
    r0..r1+3, c0..c1+3), formatted here so that memory stays one mesh's text."""
    zt = [format_float_array(z[c0:c1 + 3]) for z in band.z[r0:r1 + 3]]
    stats.tiles += 1
    w(f"{indent}PatchMesh \"bicubic\" {c1 - c0 + 3} \"nonperiodic\" {r1 - r0 + 3} \"nonperiodic\" "
      "\"P\" [\n")
    w(_points_text(band.xt[c0:c1 + 3], band.yt[r0:r1 + 3], zt))
    w(f"\n{indent}]\n")


#: B-spline refinement of one segment's 4 control points into the 5 of its two halves
#: (edge points (P_i + P_i+1)/2, vertex points (P_i-1 + 6 P_i + P_i+1)/8).
_REFINE = np.array([[4, 4, 0, 0], [1, 6, 1, 0], [0, 4, 4, 0], [0, 1, 6, 1], [0, 0, 4, 4]],
                   dtype=np.float64) / 8.0
#: Refinement of one patch stops after this many pieces: what still reaches across the eye
#: plane then is left out (Aqsis would drop it too, after its eyesplits, with a warning) and
#: counted in ``TileStats.eye_plane_pieces``.
MAX_REFINE_PIECES = 256


def _emit_refined(w, net, cull, indent, stats) -> None:
    """One bicubic B-spline patch (4×4×3 control net) that reaches the eye plane: split into
    four (exact knot insertion), breadth first, until each piece is outside the frustum (left
    out) or clear of the eye plane (written as a ``Patch``), at most
    :data:`MAX_REFINE_PIECES` pieces."""
    queue = [net]
    done = 0
    while queue and done < MAX_REFINE_PIECES:
        piece = queue.pop(0)
        done += 1
        cam = cull.camera_points(piece.reshape(-1, 3)).astype(np.float64)
        if any(cull.outside_plane(cam, k).all() for k in range(5)):
            continue
        if cam[:, 2].min() > EYE_PLANE_Z:
            stats.single_patches += 1
            txt = " ".join(format_float(np.float32(v)) for v in piece.ravel())
            w(f"{indent}Patch \"bicubic\" \"P\" [{txt}]\n")
            continue
        fine = np.einsum("ia,jb,abk->ijk", _REFINE, _REFINE, piece)     # 5×5×3
        queue += [fine[i:i + 4, j:j + 4] for i in (0, 1) for j in (0, 1)]
    stats.eye_plane_pieces += len(queue)


def _emit_region(w, band, needed, zmin, r0, r1, c0, c1, indent, stats, cull,
                 near_out=None) -> None:
    """Quadtree: a region with no needed patch is left out; one clear of the eye plane is one
    PatchMesh; otherwise it is halved along its longer side, down to single patches — which
    are refined, or (``near_out``, a list) left for the caller as (x0, x1, y0, y1) windows."""
    if not needed[r0:r1, c0:c1].any():
        return
    if float(zmin[r0:r1, c0:c1].min()) > EYE_PLANE_Z:
        _emit_mesh(w, band, r0, r1, c0, c1, indent, stats)
        return
    if r1 - r0 == 1 and c1 - c0 == 1:
        if near_out is not None:
            near_out.append((float(band.x[c0 + 1]), float(band.x[c0 + 2]),
                             float(band.y[r0 + 1]), float(band.y[r0 + 2])))
            return
        _emit_refined(w, band.net(r0, c0), cull, indent, stats)
        return
    if r1 - r0 >= c1 - c0:
        m = (r0 + r1) // 2
        halves = ((r0, m, c0, c1), (m, r1, c0, c1))
    else:
        m = (c0 + c1) // 2
        halves = ((r0, r1, c0, m), (r0, r1, m, c1))
    for h in halves:
        _emit_region(w, band, needed, zmin, *h, indent, stats, cull, near_out)


def write_terrain_tiles(w, heightmap: Heightmap, decimate: int, *, cull: ViewCull | None = None,
                        tile: int = TILE_PATCHES, indent: str = "    ",
                        z_margin: float = 0.0, near_out=None) -> TileStats:
    """Write the terrain as ``PatchMesh`` tiles (B-spline basis already set), streaming.

    Tiles of ``tile``² patches share their 3 border rows/columns of control points, so the
    surface is exactly the one patch mesh's. With ``cull``, a patch whose 16 control points
    (its convex hull holds it) all lie outside one plane of the view frustum is not needed;
    a tile with no needed patch is left out, and a tile whose control points reach the eye
    plane is halved (a quadtree) until each piece is clear of it or a single needed patch,
    which is refined (exact B-spline subdivision) into ``Patch "bicubic"`` pieces clear of the
    eye plane — so Aqsis never has to split geometry across the eye plane. ``z_margin``
    (metres, a displacement bound) widens every hull by that much up and down for culling and
    in every direction for the eye plane (as Aqsis widens bounds); patches it brings to the
    eye plane are left out and their (x0, x1, y0, y1) windows appended to ``near_out``
    (:func:`write_fine_windows` writes them without displacement).
    """
    stats = TileStats()
    for x_row, ys, zs in _control_bands(heightmap, decimate, tile):
        nr, nu = zs.shape
        npr, npc = nr - 3, nu - 3
        stats.patches += npr * npc
        if cull is not None:
            pts = np.empty((nr, nu, 3), dtype=np.float32)
            pts[..., 0] = x_row[None, :]
            pts[..., 1] = ys[:, None]
            pts[..., 2] = zs
            if z_margin > 0:
                pts[..., 2] = zs - np.float32(z_margin)
                lo = cull.camera_points(pts)
                pts[..., 2] = zs + np.float32(z_margin)
                hi = cull.camera_points(pts)
                needed = ~cull.hidden(lo, hi)
                zmin_patch = np.minimum(_window_min(lo[..., 2]), _window_min(hi[..., 2])) \
                    - np.float32(z_margin)
                del lo, hi
            else:
                cam = cull.camera_points(pts)
                needed = ~cull.hidden(cam)                               # (npr, npc)
                zmin_patch = _window_min(cam[..., 2])
                del cam
            del pts
        band = _Band(x_row, ys, zs)
        for c0 in range(0, npc, tile):
            c1 = min(c0 + tile, npc)
            if cull is None:
                _emit_mesh(w, band, 0, npr, c0, c1, indent, stats)
                continue
            need = needed[:, c0:c1]
            stats.culled_patches += int(need.size - need.sum())
            _emit_region(w, band, needed, zmin_patch, 0, npr, c0, c1, indent, stats, cull,
                         near_out)
    return stats


def _axis_window(n: int, lo: int, hi: int, values: np.ndarray) -> np.ndarray:
    """Control values for samples lo..hi (their neighbours, or phantoms at the map's ends)."""
    idx = np.arange(max(0, lo - 1), min(n - 1, hi + 1) + 1)
    v = values[idx]
    if lo - 1 < 0:
        v = np.concatenate([2 * v[:1] - v[1:2], v])
    if hi + 1 > n - 1:
        v = np.concatenate([v, 2 * v[-1:] - v[-2:-1]])
    return v


def write_fine_windows(w, heightmap: Heightmap, windows, *, cull: ViewCull, indent: str,
                       tile: int = TILE_PATCHES) -> TileStats:
    """Write every sample's patches over the union of ``windows`` ((x0, x1, y0, y1), metres)
    that the camera can see: the same surface as the full patch mesh (control points from
    the neighbouring samples, phantoms only at the map's edges)."""
    stats = TileStats()
    if not windows:
        return stats
    rows, cols = heightmap.heights.shape
    dx, dy = heightmap.cell_xy_m
    win = np.asarray(windows, dtype=np.float64)
    x_west = -(cols - 1) / 2.0 * dx
    y_north = (rows - 1) / 2.0 * dy
    c_lo = max(0, int(np.floor((win[:, 0].min() - x_west) / dx)))
    c_hi = min(cols - 1, int(np.ceil((win[:, 1].max() - x_west) / dx)))
    r_lo = max(0, int(np.floor((y_north - win[:, 3].max()) / dy)))     # north row
    r_hi = min(rows - 1, int(np.ceil((y_north - win[:, 2].min()) / dy)))
    lowest = float(np.min(heightmap.heights))
    xs = _axis_window(cols, c_lo, c_hi, (np.arange(cols) - (cols - 1) / 2.0) * dx)
    ys_n = _axis_window(rows, r_lo, r_hi, ((rows - 1) / 2.0 - np.arange(rows)) * dy)
    ridx = np.arange(max(0, r_lo - 1), min(rows - 1, r_hi + 1) + 1)
    cidx = np.arange(max(0, c_lo - 1), min(cols - 1, c_hi + 1) + 1)
    z = heightmap.heights[np.ix_(ridx, cidx)].astype(np.float64) - lowest
    if r_lo - 1 < 0:
        z = np.concatenate([2 * z[:1] - z[1:2], z])
    if r_hi + 1 > rows - 1:
        z = np.concatenate([z, 2 * z[-1:] - z[-2:-1]])
    if c_lo - 1 < 0:
        z = np.concatenate([2 * z[:, :1] - z[:, 1:2], z], axis=1)
    if c_hi + 1 > cols - 1:
        z = np.concatenate([z, 2 * z[:, -1:] - z[:, -2:-1]], axis=1)
    # south → north, as the patch mesh is written
    band = _Band(xs.astype(np.float32), ys_n[::-1].astype(np.float32),
                 z[::-1].astype(np.float32))
    nr, nu = band.z.shape
    pts = np.empty((nr, nu, 3), dtype=np.float32)
    pts[..., 0] = band.x[None, :]
    pts[..., 1] = band.y[:, None]
    pts[..., 2] = band.z
    cam = cull.camera_points(pts)
    needed = ~cull.hidden(cam)
    xc = (band.x[1:-2] + band.x[2:-1])[None, :] / 2.0
    yc = (band.y[1:-2] + band.y[2:-1])[:, None] / 2.0
    inside = np.zeros(needed.shape, dtype=bool)
    for x0, x1, y0, y1 in win:
        inside |= (xc >= x0) & (xc <= x1) & (yc >= y0) & (yc <= y1)
    needed &= inside
    zmin = _window_min(cam[..., 2])
    npr, npc = needed.shape
    stats.patches = int(inside.sum())
    stats.culled_patches = int(inside.sum() - needed.sum())
    for r0 in range(0, npr, tile):
        for c0 in range(0, npc, tile):
            _emit_region(w, band, needed, zmin, r0, min(npr, r0 + tile), c0, min(npc, c0 + tile),
                         indent, stats, cull)
    return stats


# --------------------------------------------------------------------------
# The file
# --------------------------------------------------------------------------

def _shadow_decimation(heightmap: Heightmap, decimate: int, resolution: int) -> int:
    """Decimation for the depth map's terrain: about one control point per texel, never finer
    than the beauty pass."""
    longest = max(heightmap.rows, heightmap.cols)
    return max(int(decimate), int(math.ceil(longest / max(resolution, 1))))


def default_shadow_resolution(scene: Scene) -> int:
    """Depth-map texels along its longer side: 4 per pixel of the image's longer side,
    256 to 2048."""
    return int(min(SHADOW_RESOLUTION, max(256, 4 * max(scene.image.width, scene.image.height))))


def casts_shadows(scene: Scene) -> bool:
    """The sun casts shadows when it is above the horizon and shines."""
    return scene.sun.elevation_deg > 0.0 and scene.sun.strength > 0.0


#: The picture's ShadingRate unless the export is told otherwise (RenderMan's usual 1).
DEFAULT_SHADING_RATE = 1.0
#: RenderMan's ShadingInterpolation: "smooth" (Gouraud between the shaded micropolygon
#: vertices, the default) or "constant" (one value a micropolygon, which the terrain shader
#: moves to the micropolygon's centre: ``modules.CONSTANT_SHADING``).
SHADING_INTERPOLATIONS = ("smooth", "constant")
DEFAULT_SHADING_INTERPOLATION = "smooth"


def write_rib(fh, scene: Scene, heightmap: Heightmap, plan: ScenePlan, parameters, *,
              version: str, decimate: int = 1, decimation_note: str = "",
              display_file: str = IMAGE_FILE, shader: str = SHADER_NAME, effects=None,
              shadows: bool | None = None, skymap: str = "",
              shadow_resolution: int | None = None, aovs=(), textures=(),
              displaced=None, shading_rate: float = DEFAULT_SHADING_RATE,
              shading_interpolation: str = DEFAULT_SHADING_INTERPOLATION,
              pixel_samples: int | None = None,
              pixel_filter: str = DEFAULT_PIXEL_FILTER) -> TileStats:
    """Write the RIB scene to the text file ``fh``, streaming the patch mesh row band by band.

    ``heightmap`` is the terrain as Cycles sees it (z is measured from its
    lowest sample); ``decimate`` keeps every n-th sample for the patch mesh
    only. ``parameters`` are the shader's :class:`ShaderParameter` list. A non-finite
    height raises ValueError when its row is reached (``export_scene`` checks first).
    ``effects`` (an ``EffectsPlan``) adds the haze ``Atmosphere``, the water
    ``Polygon`` and, for a physical sky, an ambient light of the sky's mean
    radiance (``effects.py``). ``shadows`` (default: :func:`casts_shadows`) adds
    the sun's depth-map frame; ``skymap`` names a lat-long texture of the sky
    for the ``rtc_sky`` imager; ``aovs`` names shader outputs to write as extra float
    OpenEXR displays ``<name>.exr`` (``modules.aov_mask_names``, ``AOV_LINEAR``); ``textures``
    (tiff, texture) pairs of baked noise for ``MakeTexture``; ``displaced`` (a
    ``displacement.DisplacedTerrain``) writes the coarse patch mesh displaced by the height
    texture instead of every sample; ``shading_rate`` and ``shading_interpolation`` (one of
    :data:`SHADING_INTERPOLATIONS`) the picture's ``ShadingRate`` and ``ShadingInterpolation``;
    ``pixel_samples`` its ``PixelSamples`` per axis (None: ceil(sqrt(image samples)));
    ``pixel_filter`` "mitchell" (Aqsis's ``"mitchell" 2 2``) or "cycles": the picture
    ``pixel_filter.SUPERSAMPLE``× finer with a box, the same micropolygons and samples a
    final pixel, into uncompressed float ``*_x4.exr`` files for ``pixel_filter.finish``.
    Returns what was written of the terrain.
    """
    rows, cols = heightmap.heights.shape
    im = scene.image
    cam = scene.camera
    w = fh.write
    shadows = casts_shadows(scene) if shadows is None else bool(shadows)
    shadow_res = int(shadow_resolution or default_shadow_resolution(scene))

    position = camera_position(scene, heightmap)
    cam_matrix = camera_world_matrix(position, cam.heading_deg, cam.pitch_deg)
    transform = world_to_camera_rib(cam_matrix)
    fov = renderman_fov(cam.fov_deg, im.width, im.height)
    ps = _per_axis(im.samples) if pixel_samples is None else int(pixel_samples)
    ex, ey = heightmap.extent_m
    reach = math.hypot(ex, ey) + heightmap.range_m + abs(float(position[2]))
    far = max(1000.0, 4.0 * reach)
    near = CLIP_NEAR_M

    sun_dir = sun_direction(scene.sun.azimuth_deg, scene.sun.elevation_deg)
    sun_rgb = srgb_to_linear(scene.sun.colour)
    amb_rgb = srgb_to_linear(scene.ambient.colour)
    amb_strength = float(scene.ambient.strength)
    amb_note = f"colour (linear) x strength {format_float(scene.ambient.strength)}"
    sky_ambient = ambient_for_sky(scene, effects) if effects is not None else None
    if sky_ambient is not None:
        amb_strength, amb_rgb = sky_ambient
        amb_note = "the physical sky's mean radiance (the sky itself is the rtc_sky imager)"

    if displaced is not None:
        decimate = max(int(decimate), displaced.step)
    margin = displaced.bound_m if displaced is not None else 0.0
    xs, ys, _, _ = control_point_grid(heightmap, decimate)
    nu, nv = len(xs) + 2, len(ys) + 2
    note = f"; {comment_text(decimation_note)}" if decimation_note else ""

    w("##RenderMan RIB\n")
    w(f"# {RIB_FILE} -- written by RTC Terrain {comment_text(version)} from the scene "
      f"\"{comment_text(scene.name)}\".\n")
    w("# Render (see docs/aqsis.md): compile every .sl here with aqsl, then  aqsis terrain.rib\n")
    w("# World space = the terrain's object space: x east, y north, z up, metres,\n")
    w("# z = height above the lowest sample. RenderMan camera space: left-handed, y up, +z forward.\n")
    w('Option "searchpath" "shader" [".:&"]\n')

    if displaced is not None:
        w("# the heights (z above the lowest sample) for the rtc_heights displacement\n")
        w(f"MakeTexture {rib_string(HEIGHTS_TIFF)} {rib_string(HEIGHTS_TEXTURE)} \"clamp\" "
          "\"clamp\" \"box\" 1 1\n")
    if shadows:
        tmax = float(heightmap.range_m) + 1.0
        sv = sun_view(heightmap.extent_m, tmax, sun_dir, shadow_res)
        sdec = _shadow_decimation(heightmap, decimate, max(sv.resolution))
        w("# Frame 1: the terrain's depth seen from the sun (orthographic), for the shadow map;\n")
        w("# midpoint depth: halfway between the first and second surface, so nothing shadows itself\n")
        w("FrameBegin 1\n")
        w(f"  Format {sv.resolution[0]} {sv.resolution[1]} 1\n")
        w("  PixelSamples 1 1\n")
        w("  PixelFilter \"box\" 1 1\n")
        w("  ShadingRate 4\n")
        w("  Hider \"hidden\" \"depthfilter\" \"midpoint\"\n")
        w(f"  Display {rib_string(SHADOW_DEPTH)} \"zfile\" \"z\"\n")
        w("  Projection \"orthographic\"\n")
        x0, x1, y0, y1 = sv.window
        w(f"  ScreenWindow {format_float(x0)} {format_float(x1)} {format_float(y0)} {format_float(y1)}\n")
        w(f"  Clipping {format_float(sv.near)} {format_float(sv.far)}\n")
        w(f"  Transform {_array(sv.transform.ravel())}\n")
        w("  WorldBegin\n")
        w("    AttributeBegin\n")
        w("      Attribute \"identifier\" \"string name\" [\"terrain (sun depth)\"]\n")
        w("      Surface \"constant\"\n")
        if displaced is not None:
            sdec = max(sdec, displaced.step)
            w(f"      {displaced.bound_request()}\n")
            w(f"      {displaced.shader_request()}\n")
        w("      Basis \"b-spline\" 1 \"b-spline\" 1\n")
        w(f"      # decimate {sdec}: about one control point per depth texel\n")
        write_terrain_tiles(w, heightmap, sdec, indent="      ")
        w("    AttributeEnd\n")
        w("  WorldEnd\n")
        w("FrameEnd\n")
        w(f"MakeShadow {rib_string(SHADOW_DEPTH)} {rib_string(SHADOW_MAP)}\n")

    for tif, tex in textures:
        w(f"MakeTexture {rib_string(tif)} {rib_string(tex)} \"clamp\" \"clamp\" \"gaussian\" 1 1\n")
    clouds = cloud_textures(effects, im.width, im.height) if effects is not None else ()
    if clouds:
        w("# the cloud layer's coverage, baked from the model's Cycles noise (near: the sun-shadow\n")
        w("# footprint, far: the whole layer), for the rtc_sun light and the rtc_sky imager\n")
        for line in cloud_make_texture_requests(clouds):
            w(line + "\n")
    if skymap:
        w("# the picture of Cycles' world (lat-long) as a texture for the rtc_sky imager\n")
        w(make_texture_request() + "\n")
    k = supersample_of(pixel_filter)
    w("# Frame 2: the picture\n")
    w("FrameBegin 2\n")
    if k > 1:
        w(f"  # Cycles' pixel filter (--pixel-filter cycles): {k}x the scene's "
          f"{format_int(im.width)}x{format_int(im.height)} with a one-pixel box, the same\n")
        w("  # micropolygons and samples a final pixel; `rtc export-rsl --render` filters the\n")
        w(f"  # *_x{k}.exr pictures with Cycles' Blackman-Harris (rsl_export/pixel_filter.py)\n")
    w(f"  Format {format_int(im.width * k)} {format_int(im.height * k)} 1\n")
    if pixel_samples is None:
        w(f"  # image samples {format_int(im.samples)} -> ceil(sqrt) per axis\n")
    else:
        w("  # PixelSamples as the export asked (--pixel-samples)\n")
    w(f"  PixelSamples {math.ceil(ps / k)} {math.ceil(ps / k)}\n")
    if k > 1:
        w("  PixelFilter \"box\" 1 1\n")
    else:
        w("  # Cycles' pixel filter is Blackman-Harris 1.5 px (sigma 0.42 px); of Aqsis's filters\n")
        w("  # Mitchell 2x2 (its central lobe, sigma 0.42 px) comes closest to it (docs/aqsis.md)\n")
        w("  PixelFilter \"mitchell\" 2 2\n")
    w(f"  ShadingRate {format_float(shading_rate * k * k)}\n")
    w(f"  ShadingInterpolation {rib_string(shading_interpolation)}\n")
    w("  # no gain or gamma here: the rtc_sky imager writes the sRGB transfer function exactly\n")
    w("  Exposure 1 1\n")
    fine = '"string exrpixeltype" ["float"]'
    if k > 1:
        fine += ' "string exrcompression" ["none"]'
        w("  Quantize \"rgba\" 0 0 0 0\n")
        w(f"  Display {rib_string(supersampled_name(display_file))} \"exr\" \"rgb\" {fine}\n")
    else:
        w("  Quantize \"rgba\" 255 0 255 0.5\n")
        w(f"  Display {rib_string(display_file)} \"file\" \"rgb\"\n")
    for name in aovs:
        kind = "color" if name == AOV_LINEAR else "float"
        shown = supersampled_name(name + ".exr") if k > 1 else name + ".exr"
        w(f"  Declare {rib_string(name)} \"varying {kind}\"\n")
        w(f"  Display {rib_string('+' + shown)} \"exr\" {rib_string(name)} "
          f"\"quantize\" [0 0 0 0] {fine}\n")
    w("  # the world behind the terrain (Cycles' world as the camera sees it) and sRGB\n")
    imager = sky_request(scene, effects, cam_matrix, im.width * k, im.height * k, skymap=skymap,
                         cloud_textures=clouds)
    w(f"  {imager}\n")
    w(f"  # horizontal FOV {format_float(cam.fov_deg)} deg -> RenderMan fov across the smaller "
      f"image side\n")
    w(f"  Projection \"perspective\" \"fov\" [{format_float(fov)}]\n")
    w(f"  Clipping {format_float(near)} {format_float(far)}\n")
    w(f"  # camera at ({', '.join(format_float(v) for v in position)}) m, heading "
      f"{format_float(cam.heading_deg)} deg, pitch {format_float(cam.pitch_deg)} deg;\n")
    w("  # world-to-camera = diag(1, 1, -1) * inverse(Blender camera matrix), row-vector form\n")
    w(f"  Transform {_array(transform.ravel())}\n")
    w("  WorldBegin\n")
    w(f"    # ambient: {amb_note}\n")
    w(f"    LightSource \"ambientlight\" 1 \"intensity\" [{format_float(amb_strength)}] "
      f"\"lightcolor\" {_array(amb_rgb)}\n")
    w(f"    # sun: azimuth {format_float(scene.sun.azimuth_deg)} deg, elevation "
      f"{format_float(scene.sun.elevation_deg)} deg; intensity = strength "
      f"{format_float(scene.sun.strength)} / pi\n")
    light = "shadowdistant" if shadows else "distantlight"
    if clouds:
        w("    # the sun with the clouds' shadows (rtc_sun.sl: shadowdistant + the cloud term)\n")
        w("    " + sun_light_request(effects, clouds, scene.sun.strength / math.pi, sun_rgb, sun_dir,
                                  SHADOW_MAP if shadows else None) + "\n")
    else:
        w(f"    LightSource \"{light}\" 2 \"intensity\" [{format_float(scene.sun.strength / math.pi)}] "
          f"\"lightcolor\" {_array(sun_rgb)} \"from\" {_array(sun_dir)} \"to\" [0 0 0]")
        if shadows:
            w(f" \"string shadowname\" [{rib_string(SHADOW_MAP)}] \"float samples\" [16]")
        w("\n")
    for line in (atmosphere_request(effects) if effects is not None else []):
        w("  " + line + "\n")
    w("    AttributeBegin\n")
    w("      Attribute \"identifier\" \"string name\" [\"terrain\"]\n")
    surface = [_shader_parameter(p) for p in parameters]
    if shading_interpolation == "constant":     # Ci to the micropolygon's centre (modules)
        surface.append(f"{rib_string('float ' + CONSTANT_SHADING)} [1]")
    w(f"      Surface {rib_string(shader)}\n")
    for line in surface:
        w(f"        {line}\n")
    if displaced is not None:
        w(f"      # a coarse patch mesh (every {displaced.step}th sample) displaced to the full "
          "surface by the height texture\n")
        w(f"      {displaced.bound_request()}\n")
        w(f"      {displaced.shader_request()}\n")
    w("      Basis \"b-spline\" 1 \"b-spline\" 1\n")
    w(f"      # {cols}x{rows} samples, decimate {decimate} -> {nu - 2}x{nv - 2} control points "
      f"+ a ring of phantom points{note}\n")
    w(f"      # tiles of up to {TILE_PATCHES}x{TILE_PATCHES} patches sharing their border control "
      "points; rows south -> north, in each row x west -> east: x y z;\n")
    w("      # patches the camera cannot see are left out\n")
    tan_x = math.tan(math.radians(cam.fov_deg) / 2.0) * (1.0 + CULL_MARGIN) + 2.0 / im.width
    tan_y = math.tan(math.radians(cam.fov_deg) / 2.0) * im.height / im.width * (1.0 + CULL_MARGIN) \
        + 2.0 / im.height
    view = ViewCull(transform, tan_x, tan_y, near)
    near = [] if displaced is not None else None
    stats = write_terrain_tiles(w, heightmap, decimate, cull=view, indent="      ",
                                z_margin=margin, near_out=near)
    w("    AttributeEnd\n")
    if near:
        w("    # near the camera (where the displacement bound would reach the eye plane): every\n")
        w("    # sample's patches, not displaced -- the same surface\n")
        w("    AttributeBegin\n")
        w("      Attribute \"identifier\" \"string name\" [\"terrain (near)\"]\n")
        w(f"      Surface {rib_string(shader)}\n")
        for line in surface:
            w(f"        {line}\n")
        w("      Basis \"b-spline\" 1 \"b-spline\" 1\n")
        fine = write_fine_windows(w, heightmap, near, cull=view, indent="      ")
        stats.single_patches += fine.single_patches
        stats.eye_plane_pieces += fine.eye_plane_pieces
        w("    AttributeEnd\n")
    for line in (water_polygon(effects, view) if effects is not None else []):
        w("  " + line + "\n")
    w("  WorldEnd\n")
    w("FrameEnd\n")
    return stats
