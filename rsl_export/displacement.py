"""Big terrains for RenderMan: a coarse patch mesh displaced by the heights as a texture.

The RIB of a big DEM stays small (the Cycles side does the same: ``node_groups/adaptive.py``):

* the patch mesh keeps every k-th sample (``terrain_model.dicing.coarse_indices``, at most
  256 patches a side, halved until the displacement bound is below half the camera's
  height above the ground: Aqsis widens bounds in every direction, and a bound reaching the
  eye plane means eyesplits), so the RIB holds thousands of control points, not millions;
* ``rtc_heights.tif`` (one float channel, z = height − lowest sample, row 0 = north;
  ``terrain_model.tiff``) becomes ``rtc_heights.tex`` through ``MakeTexture``;
* the displacement shader ``rtc_heights`` puts every micropolygon vertex at the uniform
  cubic B-spline of the 4×4 samples around it (16 point lookups at texel centres, the same
  surface as the full patch mesh and as Cycles' cubic texture), and N to that surface's
  smooth normal (the B-spline's derivatives); the surface shader then sees the displaced P
  and N;
* ``displacementbound`` is the largest vertical distance between the coarse and the full
  surface (:func:`displacement_bound`), and culling widens each patch's hull by it.

Chosen when ``terrain.mesh`` is "adaptive", or "auto" with more than
:data:`FULL_RIB_SAMPLES` samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..terrain_model.dicing import coarse_step
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.tiff import write_tiff
from .numbers import format_float

__all__ = ["HEIGHTS_SL", "HEIGHTS_TIFF", "HEIGHTS_TEXTURE", "FULL_RIB_SAMPLES", "DisplacedTerrain",
           "displaced_terrain", "displacement_bound", "heights_shader", "write_heights_tiff"]

HEIGHTS_SL = "rtc_heights.sl"
HEIGHTS_TIFF = "rtc_heights.tif"
HEIGHTS_TEXTURE = "rtc_heights.tex"
SHADER_NAME = "rtc_heights"
#: Up to this many samples, "auto" writes every sample as a control point (2049²).
FULL_RIB_SAMPLES = 2049 * 2049
#: The displacement bound is kept below this share of the camera's height above the ground.
EYE_CLEARANCE = 0.5


@dataclasses.dataclass(frozen=True)
class DisplacedTerrain:
    """How the RIB writes a displaced terrain."""

    step: int
    """Every ``step``-th sample (and the last) is a control point of the coarse mesh."""
    bound_m: float
    """The displacement bound, metres."""
    cols: int
    rows: int
    cell_xy_m: tuple
    """(east-west, north-south) spacing of the samples, metres."""

    def shader_request(self) -> str:
        """The ``Displacement`` request (the texture's name and the map's geometry)."""
        dx, dy = self.cell_xy_m
        x0 = -(self.cols - 1) / 2.0 * dx
        y1 = (self.rows - 1) / 2.0 * dy
        return (f'Displacement "{SHADER_NAME}" "string map" ["{HEIGHTS_TEXTURE}"] '
                f'"float cols" [{self.cols}] "float rows" [{self.rows}] '
                f'"float cellx" [{format_float(dx)}] "float celly" [{format_float(dy)}] '
                f'"float x0" [{format_float(x0)}] '
                f'"float y1" [{format_float(y1)}]')

    def bound_request(self) -> str:
        return (f'Attribute "displacementbound" "float sphere" [{format_float(self.bound_m)}] '
                '"string coordinatesystem" ["object"]')


def displaced_terrain(scene, heightmap: Heightmap) -> DisplacedTerrain | None:
    """The displaced RIB terrain ``scene`` asks for (``terrain.mesh``), or None for the full
    patch mesh."""
    mode = scene.terrain.mesh
    n = heightmap.rows * heightmap.cols
    if mode == "full" or (mode == "auto" and n <= FULL_RIB_SAMPLES):
        return None
    rows, cols = heightmap.heights.shape
    step = coarse_step(rows, cols)
    # Aqsis widens every patch's bound by the displacement bound in all directions; a bound
    # near the camera's height above the ground would make patches below the camera reach
    # its eye plane (eyesplits), so the coarse mesh is refined until the bound is clear of it
    clear = EYE_CLEARANCE * float(scene.camera.height_above_terrain_m)
    fine = fine_curvature(heightmap)
    bound = displacement_bound(heightmap, step, fine=fine)
    while bound > clear and step > 1:
        step = max(1, -(-step // 2))
        bound = displacement_bound(heightmap, step, fine=fine)
    return DisplacedTerrain(step, bound, cols, rows, heightmap.cell_xy_m)


def _kept(n: int, step: int) -> np.ndarray:
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _second_difference(a) -> float:
    """The largest |second difference| along either axis of a 2-D array."""
    a = np.asarray(a, dtype=np.float64)
    out = 0.0
    if a.shape[0] > 2:
        out = max(out, float(np.max(np.abs(a[2:] - 2 * a[1:-1] + a[:-2]))))
    if a.shape[1] > 2:
        out = max(out, float(np.max(np.abs(a[:, 2:] - 2 * a[:, 1:-1] + a[:, :-2]))))
    return out


def fine_curvature(heightmap: Heightmap, block: int = 512) -> float:
    """The samples' largest second difference (block by block; one pass over the map)."""
    h = heightmap.heights
    rows = h.shape[0]
    return max(_second_difference(h[max(0, r0 - 1):min(rows, r0 + block + 1)])
               for r0 in range(0, rows, block))


def displacement_bound(heightmap: Heightmap, step: int, block: int = 512,
                       fine: float | None = None) -> float:
    """A bound (metres) on the vertical distance between the full B-spline surface of the
    samples and the coarse one of every ``step``-th sample: the samples' largest distance
    from the coarse samples' bilinear interpolation, plus what a uniform cubic B-spline can
    move off its control points on either grid (a quarter of the largest second
    difference; ``fine``: :func:`fine_curvature`, if already known), plus 0.1 % of the
    relief."""
    h = heightmap.heights
    rows, cols = h.shape
    ir, ic = _kept(rows, step), _kept(cols, step)
    coarse = h[np.ix_(ir, ic)].astype(np.float64)
    c = np.arange(cols, dtype=np.float64)
    jc = np.clip(np.searchsorted(ic, c, side="right") - 1, 0, len(ic) - 2)
    fc = (c - ic[jc]) / (ic[jc + 1] - ic[jc])
    worst = 0.0
    for r0 in range(0, rows, block):
        r = np.arange(r0, min(rows, r0 + block), dtype=np.float64)
        jr = np.clip(np.searchsorted(ir, r, side="right") - 1, 0, len(ir) - 2)
        fr = ((r - ir[jr]) / (ir[jr + 1] - ir[jr]))[:, None]
        top = coarse[jr][:, jc] * (1 - fc) + coarse[jr][:, jc + 1] * fc
        bottom = coarse[jr + 1][:, jc] * (1 - fc) + coarse[jr + 1][:, jc + 1] * fc
        interp = top * (1 - fr) + bottom * fr
        worst = max(worst, float(np.max(np.abs(h[r0:r0 + len(r)] - interp))))
    if fine is None:
        fine = fine_curvature(heightmap, block)
    relief = float(heightmap.max_m - heightmap.min_m)
    return worst + (_second_difference(coarse) + fine) / 4.0 + 1e-3 * relief + 1e-3


def write_heights_tiff(path, heightmap: Heightmap) -> None:
    """``rtc_heights.tif``: z = height − lowest sample, float32, row 0 = north."""
    write_tiff(path, np.asarray(heightmap.heights, dtype=np.float32),
               offset=float(np.min(heightmap.heights)))


def heights_shader(scene_name: str, version: str) -> str:
    """The ``rtc_heights`` displacement shader (see the module docstring)."""
    return "\n".join([
        f"/* rtc_heights.sl -- written by RTC Terrain {version} for \"{scene_name}\".",
        " * Displaces the coarse patch mesh to the uniform cubic B-spline of the heights:",
        " * map = rtc_heights.tex (z above the lowest sample, row 0 = north), the samples",
        " * cols x rows at cellx (east-west) x celly (north-south) metres, x0 = the west",
        " * column's x, y1 = the north row's y. */",
        "",
        "float rtc_bspline_w(float t; float k)",
        "{",
        "    float w = 0;",
        "    if (k == 0) w = (1 - t) * (1 - t) * (1 - t) / 6;",
        "    else if (k == 1) w = (3 * t * t * t - 6 * t * t + 4) / 6;",
        "    else if (k == 2) w = (-3 * t * t * t + 3 * t * t + 3 * t + 1) / 6;",
        "    else w = t * t * t / 6;",
        "    return w;",
        "}",
        "",
        "float rtc_bspline_dw(float t; float k)",
        "{",
        "    float w = 0;",
        "    if (k == 0) w = -(1 - t) * (1 - t) / 2;",
        "    else if (k == 1) w = (3 * t * t - 4 * t) / 2;",
        "    else if (k == 2) w = (-3 * t * t + 2 * t + 1) / 2;",
        "    else w = t * t / 2;",
        "    return w;",
        "}",
        "",
        "displacement rtc_heights(string map = \"\"; float cols = 2, rows = 2, cellx = 1,",
        "                         celly = 1, x0 = 0, y1 = 0)",
        "{",
        "    point Po = transform(\"object\", P);",
        "    float c = (xcomp(Po) - x0) / cellx;",
        "    float r = (y1 - ycomp(Po)) / celly;",
        "    float c0 = floor(c);",
        "    float r0 = floor(r);",
        "    float fc = c - c0;",
        "    float fr = r - r0;",
        "    float z = 0, dzdc = 0, dzdr = 0;",
        "    float j, i;",
        "    for (j = 0; j < 4; j += 1) {",
        "        float rr = clamp(r0 + j - 1, 0, rows - 1);",
        "        float tt = (rr + 0.5) / rows;",
        "        float wr = rtc_bspline_w(fr, j);",
        "        float dwr = rtc_bspline_dw(fr, j);",
        "        for (i = 0; i < 4; i += 1) {",
        "            float cc = clamp(c0 + i - 1, 0, cols - 1);",
        "            float ss = (cc + 0.5) / cols;",
        "            float h = float texture(map[0], ss, tt, ss, tt, ss, tt, ss, tt);",
        "            float wc = rtc_bspline_w(fc, i);",
        "            z += wr * wc * h;",
        "            dzdc += wr * rtc_bspline_dw(fc, i) * h;",
        "            dzdr += dwr * wc * h;",
        "        }",
        "    }",
        "    P = transform(\"object\", \"current\", point(xcomp(Po), ycomp(Po), z));",
        "    /* the surface's own smooth normal: (-dz/dx, -dz/dy, 1), rows run southwards */",
        "    normal No = normal(-dzdc / cellx, dzdr / celly, 1);",
        "    N = normalize(ntransform(\"object\", \"current\", No));",
        "}",
        "",
    ])
