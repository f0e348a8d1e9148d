"""Terrain helpers: decimation and its error, height lookup, sun direction."""

import pathlib

import numpy as np
import pytest

from rtc_terrain.terrain_model import terrain
from rtc_terrain.terrain_model.errors import FieldError
from rtc_terrain.terrain_model.heightmap import Decimation, Heightmap
from rtc_terrain.terrain_model.layers import Layer
from rtc_terrain.terrain_model.scene import GeneratorSpec, Scene, TerrainSpec

ROOT = pathlib.Path(__file__).resolve().parents[2]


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


def test_decimate_puts_factor_and_rms_on_the_map():
    bumpy = Heightmap(np.random.default_rng(0).random((34, 35)).astype(np.float32), 1.0)
    assert bumpy.decimation is None
    same, rms0 = terrain.decimate(bumpy, 1)
    assert same is bumpy and rms0 == 0.0 and same.decimation is None
    small, rms = terrain.decimate(bumpy, 4)           # rows 0..32, cols 0..32 kept
    assert small.decimation == Decimation(factor=4, rms_m=rms, dropped_rows=1, dropped_cols=2)
    assert isinstance(small.decimation.factor, int) and isinstance(small.decimation.dropped_rows, int)
    assert bumpy.decimation is None                    # the input is left alone


def test_load_terrain_records_the_scenes_decimation():
    spec = TerrainSpec(generator=GeneratorSpec(kind="perlin", width=33, height=33, seed=3), decimate=4)
    hm = terrain.load_terrain(Scene(terrain=spec))
    full = terrain.load_terrain(Scene(terrain=TerrainSpec(generator=spec.generator)))
    assert full.decimation is None
    _, rms = terrain.decimate(full, 4)
    assert hm.decimation.factor == 4 and hm.decimation.rms_m == rms > 0
    assert any(n.startswith("decimated by 4: height RMS error") for n in hm.notes)


def test_decimate_and_plan_errors_carry_field_and_reason():
    with pytest.raises(FieldError) as err:
        terrain.decimate(Heightmap(np.zeros((5, 5), np.float32)), 5)
    assert err.value.field == "terrain.decimate"
    assert err.value.reason == "5 leaves fewer than 2×2 samples of a 5×5 map"
    assert str(err.value) == f"{err.value.field}: {err.value.reason}"
    scene = Scene(root=Layer(name="Base", enabled=False))
    with pytest.raises(FieldError) as err:
        terrain.plan_for(scene, Heightmap(np.zeros((3, 3), np.float32)))
    assert (err.value.field, err.value.reason) == ("layers[0].enabled", "the base layer cannot be disabled")
    assert isinstance(err.value, ValueError)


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


def test_a_scene_with_erosion_loads_eroded_and_keeps_its_volume(tmp_path):
    """[terrain.erosion] in a scene file: load_terrain erodes after decimating (closed edges:
    the volume stays), once per map and parameters (a second load is the cached result)."""
    from rtc_terrain.terrain_model import scene_io, terrain
    from rtc_terrain.terrain_model.erosion import volume_m3

    text = (ROOT / "scenes" / "desert.toml").read_text()
    text = text.replace("[terrain.generator]", "[terrain.erosion]\niterations = 60\n"
                        "thermal_iterations = 5\n\n[terrain.generator]", 1)
    (tmp_path / "eroded.toml").write_text(text)
    scene = scene_io.load_scene(tmp_path / "eroded.toml")
    assert scene.terrain.erosion.iterations == 60
    plain = scene_io.load_scene(ROOT / "scenes" / "desert.toml")
    before, after = terrain.load_terrain(plain), terrain.load_terrain(scene)
    assert after.heights.shape == before.heights.shape
    assert float(np.abs(after.heights - before.heights).max()) > 0.01
    ref = float(before.heights.min())
    v0, v1 = (volume_m3(h.heights, h.cell_xy_m, ref) for h in (before, after))
    assert abs(v1 - v0) <= 1e-4 * v0
    assert any(n.startswith("eroded: 60 hydraulic") for n in after.notes)
    again = terrain.load_terrain(scene)
    assert np.array_equal(again.heights, after.heights) and again.heights is not after.heights
