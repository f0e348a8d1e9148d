"""A camera that shows the whole terrain from a pleasant oblique angle ("Frame terrain").

The view direction is fixed (heading and pitch, by default from the south-south-west,
looking 28° down); the camera then backs off along it from the terrain's centre until
every point of the surface (the heights, subsampled to at most ``MAX_SIDE`` a side, and
the map's corners) lies inside the frame, with ``margin`` to spare. Positions are
terrain-local metres as ``scene_setup`` places the camera: x east and y north of the map
centre, z above the lowest sample.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dicing import camera_rotation
from .heightmap import Heightmap, terrain_height_at
from .scene import CameraSpec

__all__ = ["frame_camera", "surface_points", "MAX_SIDE", "HEADING_DEG", "PITCH_DEG"]

#: Most samples a side the framing looks at (the outline of the surface, not its detail).
MAX_SIDE = 129
#: The view: from the south-south-west (compass degrees of the view direction) ...
HEADING_DEG = 20.0
#: ... looking this far down (degrees; 0 horizontal).
PITCH_DEG = -28.0
#: Least height of the camera above the ground under it, as a fraction of its distance.
CLEARANCE = 0.05


def surface_points(heightmap: Heightmap, max_side: int = MAX_SIDE) -> np.ndarray:
    """(N, 3) float64 points of the surface: every k-th sample and the last, each way."""
    rows, cols = heightmap.rows, heightmap.cols
    ir = np.unique(np.r_[np.arange(0, rows, max(1, -(-rows // max_side))), rows - 1])
    ic = np.unique(np.r_[np.arange(0, cols, max(1, -(-cols // max_side))), cols - 1])
    dx, dy = heightmap.cell_xy_m
    z = heightmap.heights[np.ix_(ir, ic)].astype(np.float64) - heightmap.min_m
    x = (ic - (cols - 1) / 2.0) * dx
    y = ((rows - 1) / 2.0 - ir) * dy
    X, Y = np.meshgrid(x, y)
    return np.stack([X.ravel(), Y.ravel(), z.ravel()], axis=-1)


def frame_camera(heightmap: Heightmap, camera: CameraSpec | None = None, *,
                 aspect: float = 16 / 9, heading_deg: float = HEADING_DEG,
                 pitch_deg: float = PITCH_DEG, margin: float = 1.1) -> CameraSpec:
    """``camera`` (default: a new CameraSpec) moved so that the whole terrain is in view.

    ``aspect``: image width / height (> 0); the field of view is ``camera.fov_deg``
    (horizontal). ``margin`` ≥ 1: the terrain fills 1/margin of the frame. Keeps the
    field of view; sets position, height above the terrain, heading and pitch.
    """
    cam = camera if camera is not None else CameraSpec()
    r = camera_rotation(heading_deg, pitch_deg)
    right, up, fwd = r[:, 0], r[:, 1], -r[:, 2]
    pts = surface_points(heightmap)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    q = pts - centre
    tan_h = math.tan(math.radians(cam.fov_deg) / 2.0) / max(margin, 1.0)
    tan_v = tan_h / max(aspect, 1e-6)
    along = q @ fwd
    # a point at depth d + along must satisfy |q·right| ≤ tan_h·depth and |q·up| ≤ tan_v·depth
    need = np.maximum(np.abs(q @ right) / tan_h, np.abs(q @ up) / tan_v) - along
    dist = max(float(need.max()), 1e-3 * max(heightmap.extent_m + (1.0,)))
    eye = centre - dist * fwd
    ground = terrain_height_at(heightmap, float(eye[0]), float(eye[1]))
    height = max(float(eye[2]) - ground, CLEARANCE * dist)
    return dataclasses.replace(cam, x_m=float(eye[0]), y_m=float(eye[1]),
                               height_above_terrain_m=height, heading_deg=float(heading_deg),
                               pitch_deg=float(pitch_deg))
