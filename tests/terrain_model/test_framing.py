"""Frame terrain: the whole surface in view, filling the frame, the camera above ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtc_terrain.terrain_model.dicing import camera_frame
from rtc_terrain.terrain_model.framing import frame_camera
from rtc_terrain.terrain_model.heightmap import Heightmap, terrain_height_at
from rtc_terrain.terrain_model.scene import CameraSpec, Scene


def _maps():
    r, c = np.mgrid[0:61, 0:87]
    hill = 94 + 101 * np.exp(-((r - 30) ** 2 + (c - 40) ** 2) / 300.0)      # a volcano, 10 m
    spike = np.zeros((33, 33))
    spike[16, 16] = 500.0
    return {
        "volcano 87×61 at 10 m": Heightmap(hill, 10.0),
        "flat 65²": Heightmap(np.zeros((65, 65)), 2.0),
        "spike 500 m on 64 m": Heightmap(spike, 2.0),
        "non-square 64×93 m cells": Heightmap(hill, 64.4, cell_size_y_m=92.6),
        "long strip 400×9": Heightmap(np.tile(np.linspace(0, 30, 400), (9, 1)), 1.0),
    }


def _project(hm, cam):
    """Every sample in camera coordinates: (x/depth, y/depth, depth)."""
    eye, rot, _ = camera_frame(Scene(camera=cam), hm)
    dx, dy = hm.cell_xy_m
    rows, cols = hm.heights.shape
    X, Y = np.meshgrid((np.arange(cols) - (cols - 1) / 2) * dx,
                       ((rows - 1) / 2 - np.arange(rows)) * dy)
    P = np.stack([X, Y, hm.heights - hm.min_m], axis=-1).reshape(-1, 3) - eye
    local = P @ rot                                  # camera axes: x right, y up, −z forward
    depth = -local[:, 2]
    return local[:, 0] / depth, local[:, 1] / depth, depth


@pytest.mark.parametrize("name", list(_maps()))
@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 0.5])
def test_the_whole_terrain_is_in_view_and_fills_the_frame(name, aspect):
    hm = _maps()[name]
    cam = frame_camera(hm, CameraSpec(fov_deg=50.0), aspect=aspect)
    assert cam.fov_deg == 50.0 and cam.height_above_terrain_m > 0
    sx, sy, depth = _project(hm, cam)
    tan_h = math.tan(math.radians(50.0) / 2)
    tan_v = tan_h / aspect
    assert depth.min() > 0                                      # all in front of the camera
    assert np.abs(sx).max() <= tan_h * (1 + 1e-6)
    assert np.abs(sy).max() <= tan_v * (1 + 1e-6)
    # not lost in the distance: one direction spans most of the frame (margin 1.1)
    fill = max((sx.max() - sx.min()) / (2 * tan_h), (sy.max() - sy.min()) / (2 * tan_v))
    assert fill > 0.6, fill
    eye_z = terrain_height_at(hm, cam.x_m, cam.y_m) + cam.height_above_terrain_m
    assert eye_z > hm.range_m * 0.2 or hm.range_m == 0


def test_the_view_is_oblique_from_the_south_south_west():
    cam = frame_camera(_maps()["volcano 87×61 at 10 m"])
    assert (cam.heading_deg, cam.pitch_deg) == (20.0, -28.0)
    assert cam.x_m < 0 and cam.y_m < 0                           # behind, to the south-west
