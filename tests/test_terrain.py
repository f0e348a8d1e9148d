"""Terrain helpers: decimation and its error, height lookup, sun direction."""

import numpy as np
import pytest

from rtc_terrain.terrain_model import terrain
from rtc_terrain.terrain_model.heightmap import Heightmap


def test_decimate_keeps_a_uniform_grid_and_reports_rms():
    x = np.arange(11, dtype=np.float32)
    plane = Heightmap(np.add.outer(x, 2 * x), 1.0)
    small, rms = terrain.decimate(plane, 3)          # 0,3,6,9: one row/col dropped
    assert small.heights.shape == (4, 4) and small.cell_size_m == 3.0
    assert rms < 1e-9                                  # a plane interpolates exactly
    assert any("dropped the last 1 row(s)" in n for n in small.notes)
    bumpy = Heightmap(np.random.default_rng(0).random((33, 33)).astype(np.float32), 1.0)
    _, rms2 = terrain.decimate(bumpy, 4)
    assert 0.1 < rms2 < 0.5
    with pytest.raises(ValueError, match="terrain.decimate"):
        terrain.decimate(plane, 11)


def test_terrain_height_at_centre_corners_and_outside():
    h = np.array([[10, 20], [30, 40]], np.float32)      # row 0 = north
    hm = Heightmap(h, 2.0)
    assert terrain.terrain_height_at(hm, 0, 0) == pytest.approx(15.0)   # mean − min 10
    assert terrain.terrain_height_at(hm, -1, 1) == pytest.approx(0.0)   # NW corner
    assert terrain.terrain_height_at(hm, 1, -1) == pytest.approx(30.0)  # SE corner
    assert terrain.terrain_height_at(hm, 99, -99) == pytest.approx(30.0)


def test_sun_direction_compass():
    np.testing.assert_allclose(terrain.sun_direction(0, 0), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(terrain.sun_direction(90, 0), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(terrain.sun_direction(0, 90), [0, 0, 1], atol=1e-12)
