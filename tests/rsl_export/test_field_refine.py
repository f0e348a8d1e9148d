"""The refined field textures of the RSL export (rsl_export/field_refine.py): the shader's
bilinear over the refined texels is the bilinear over the map's samples, exactly; the
factor keeps big maps within MAX_TEXELS; the export writes and declares the refined grid."""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.rsl_export import field_refine as FR
from rtc_terrain.terrain_model.terrain_fields import FieldGrid, sample_at


@pytest.mark.parametrize("k", [1, 2, 4])
def test_refined_bilinear_is_the_samples_bilinear(k):
    rng = np.random.default_rng(3)
    values = rng.random((7, 9)).astype(np.float32) * 10
    values[3, 4] = 80.0                          # a one-cell ridge: what Aqsis's filter blurred
    grid = FieldGrid(9, 7, 2.5, 1.5)
    fine = FR.refined_grid(grid, k)
    refined = FR.refine_values(values, k)
    assert refined.shape == (fine.rows, fine.cols) == (6 * k + 1, 8 * k + 1)
    assert (fine.x0, fine.y1) == pytest.approx((grid.x0, grid.y1))
    np.testing.assert_array_equal(refined[::k, ::k], values)     # the samples kept exactly
    pts = np.stack([rng.uniform(grid.x0 - 1, -grid.x0 + 1, 4000),
                    rng.uniform(-grid.y1 - 1, grid.y1 + 1, 4000), np.zeros(4000)], axis=1)
    np.testing.assert_allclose(sample_at(refined, fine, pts), sample_at(values, grid, pts),
                               atol=2e-5)


def test_refine_factor_keeps_textures_bounded():
    assert FR.refine_factor(FieldGrid(257, 129, 1.0, 1.0)) == FR.REFINE
    big = FieldGrid(2049, 2049, 1.0, 1.0)
    k = FR.refine_factor(big)
    assert k == 1 and FR.refined_grid(big, k).cols <= FR.MAX_TEXELS
    mid = FieldGrid(1025, 700, 1.0, 1.0)
    assert FR.refined_grid(mid, FR.refine_factor(mid)).cols <= FR.MAX_TEXELS


def test_export_writes_the_refined_fields(tmp_path):
    """Mountains (flow and deposition layers): the texture is 4 texels a cell, presharpened
    (Aqsis's point lookup at its texel centres gives the refined samples back, where the raw
    samples would come back blurred), and the shader's RTC_FIELD_* defines name that grid."""
    import pathlib

    from rtc_terrain.rsl_export.export import export_scene
    from rtc_terrain.rsl_export.modules import field_texture_files
    from rtc_terrain.rsl_export.texture_filter import point_lookup
    from rtc_terrain.terrain_model.terrain_fields import compute_fields
    from rtc_terrain.terrain_model.scene_io import load_scene
    from rtc_terrain.terrain_model.terrain import load_terrain
    oiio = pytest.importorskip("OpenImageIO")

    root = pathlib.Path(__file__).resolve().parents[2]
    scene = load_scene(root / "scenes" / "mountains.toml")
    hm = load_terrain(scene)
    export_scene(scene, tmp_path / "out", heightmap=hm, noise="procedural")
    k = FR.refine_factor(FieldGrid(hm.cols, hm.rows, *hm.cell_xy_m))
    assert k == FR.REFINE
    spec = oiio.ImageInput.open(str(tmp_path / "out" / field_texture_files("flow")[0]))
    try:
        assert (spec.spec().height, spec.spec().width) == ((hm.rows - 1) * k + 1,
                                                            (hm.cols - 1) * k + 1)
    finally:
        spec.close()
    texels = oiio.ImageBuf(str(tmp_path / "out" / field_texture_files("flow")[0])).get_pixels(
        oiio.FLOAT)[..., 0]
    want = FR.refine_values(compute_fields(hm, ("flow",))["flow"], k)
    np.testing.assert_allclose(point_lookup(texels), want, atol=1e-4)
    assert np.max(np.abs(point_lookup(want) - want)) > 0.1      # unsharpened it would blur
    setting = (tmp_path / "out" / "setting.h").read_text()
    assert f"#define RTC_FIELD_COLS {(hm.cols - 1) * k + 1}" in setting
