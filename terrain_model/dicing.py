"""How finely Cycles will dice an adaptive terrain for a view (bpy-free estimate).

The adaptive terrain (``node_groups/adaptive.py``) is a coarse mesh — every k-th
sample, :func:`coarse_indices` — that Cycles subdivides until its micropolygons
are about ``dicing_px`` pixels on screen. Every coarse quad is diced, seen or
hidden: on screen by its projected size (a quad seen edge-on gets few
micropolygons), off screen by its size at its distance made
``offscreen_scale`` times coarser (Cycles' ``offscreen_dicing_scale``), with at
least one micropolygon a quad and at most 2^max_subdivisions along an edge
(:func:`max_subdivisions`: two a texel).
:func:`micropolygons` sums that over the coarse quads, with the camera placed as
``scene_setup`` places it; ``memory.estimate`` turns it into bytes.
"""

from __future__ import annotations

import math

import numpy as np

from .heightmap import Heightmap, terrain_height_at

__all__ = ["MAX_QUADS", "coarse_indices", "coarse_step", "max_subdivisions", "micropolygons",
           "camera_frame"]

#: At most this many quads along a side of the coarse mesh.
MAX_QUADS = 256


def coarse_indices(n: int, max_quads: int = MAX_QUADS) -> np.ndarray:
    """Sample indices of the coarse mesh along a side of ``n`` samples: every k-th with
    k = ceil((n − 1) / max_quads), and the last one."""
    k = max(1, -(-(n - 1) // max_quads))
    idx = np.arange(0, n, k)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def coarse_step(rows: int, cols: int, max_quads: int = MAX_QUADS) -> int:
    """k: the coarse mesh keeps every k-th sample."""
    return max(1, -(-(max(rows, cols) - 1) // max_quads))


def max_subdivisions(rows: int, cols: int) -> int:
    """Cycles' ``max_subdivisions`` for the adaptive terrain: a coarse edge spanning k samples
    is cut into at most 2k pieces (two a texel: finer shows nothing more), which also bounds
    the micropolygons — and the memory — of any view, however close or orthographic."""
    return max(1, math.ceil(math.log2(coarse_step(rows, cols))) + 1)


def camera_rotation(heading_deg: float, pitch_deg: float) -> np.ndarray:
    """Camera → terrain rotation (3, 3) as ``scene_setup`` builds it: Blender Euler XYZ
    (90° + pitch about x, 0, −heading about z), Rz · Rx; columns = the camera's right, up
    and backward axes."""
    a = math.radians(90.0 + pitch_deg)
    g = math.radians(-heading_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    rz = np.array([[math.cos(g), -math.sin(g), 0], [math.sin(g), math.cos(g), 0], [0, 0, 1]])
    return rz @ rx


def camera_frame(scene, heightmap: Heightmap):
    """(eye (3,), rotation camera→terrain (3, 3), tan(horizontal FOV / 2)) as ``scene_setup``
    places the camera (terrain object at the origin, z above the lowest sample; rotation =
    Blender Euler XYZ (90° + pitch about x, 0, −heading about z): Rz · Rx, as
    ``scene_setup.camera_matrix_local`` builds it)."""
    cam = scene.camera
    z = terrain_height_at(heightmap, cam.x_m, cam.y_m) + float(cam.height_above_terrain_m)
    return (np.array([cam.x_m, cam.y_m, z], np.float64),
            camera_rotation(cam.heading_deg, cam.pitch_deg),
            math.tan(math.radians(cam.fov_deg) / 2.0))


def micropolygons(scene, heightmap: Heightmap, width_px: int, height_px: int,
                  dicing_px: float = 1.0, offscreen_scale: float = 4.0,
                  subdivisions: int | None = None) -> float:
    """The number of micropolygons Cycles makes of the adaptive terrain of ``heightmap`` in
    ``scene``'s view at ``width_px × height_px`` (an estimate; see the module docstring)."""
    h = heightmap.heights
    rows, cols = h.shape
    ir, ic = coarse_indices(rows), coarse_indices(cols)
    dx, dy = heightmap.cell_xy_m
    x = (ic - (cols - 1) / 2.0) * dx
    y = ((rows - 1) / 2.0 - ir) * dy
    z = h[np.ix_(ir, ic)].astype(np.float64) - float(heightmap.min_m)
    X, Y = np.meshgrid(x, y)
    P = np.stack([X, Y, z], axis=-1)
    a, b, c, d = P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]
    n = np.cross(c - a, d - b) / 2.0                      # quad area vector (diagonals)
    area = np.linalg.norm(n, axis=-1)
    centre = (a + b + c + d) / 4.0
    edge = np.maximum(np.linalg.norm(b - a, axis=-1), np.linalg.norm(d - a, axis=-1))
    eye, rot, t = camera_frame(scene, heightmap)
    q = (centre - eye) @ rot                               # camera space: x right, y up, −z ahead
    depth = -q[..., 2]
    dist = np.linalg.norm(centre - eye, axis=-1)
    aspect = height_px / width_px
    margin = edge / np.maximum(depth, 1e-9)               # a quad partly in view counts as in
    on = (depth > 0) & (np.abs(q[..., 0]) <= depth * (t + margin)) \
        & (np.abs(q[..., 1]) <= depth * (t * aspect + margin))
    pixel_at_1m = 2.0 * t / width_px                      # the width of a pixel at 1 m, metres
    view = (centre - eye) / np.maximum(dist, 1e-9)[..., None]
    cos = np.abs((n * view).sum(-1)) / np.maximum(area, 1e-30)
    size_on = np.maximum(depth, 1e-6) * pixel_at_1m * dicing_px
    size_off = np.maximum(dist, 1e-6) * pixel_at_1m * dicing_px * offscreen_scale
    count = np.where(on, area * cos / size_on ** 2, area / size_off ** 2)
    levels = max_subdivisions(rows, cols) if subdivisions is None else int(subdivisions)
    cap = float(4 ** levels)
    return float(np.clip(count, 1.0, cap).sum())
