"""Cycles' pixel filter for an Aqsis picture (rsl_export/pixel_filter.py), bpy-free.

* ``blackman_harris_down`` is Cycles' Blackman-Harris (the window over twice the filter
  width) summed over the k× sub-pixels: it equals a direct 2-D weighted sum, keeps a
  constant, and its weights reach ± 1.5 px (12 sub-pixels a side at k = 4).
* ``finish`` turns Aqsis's ``*_x4.exr`` into the outputs at the scene's size: the picture
  as 8-bit RGB TIFF (clipped, rounded), an AOV as a float OpenEXR with its channel names;
  the fine pictures go; a missing or misshapen one is one ExportError naming it, and no
  output is written or removed.
* A 4× picture that would not fit in memory is refused before anything is rendered or
  written, in the words of the CLI and of the panel.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from rtc_terrain.rsl_export.pixel_filter import (aqsis_images, blackman_harris_down, finish,
                                                 supersampled_name)
from rtc_terrain.rsl_export.rsl_writer import ExportError
from rtc_terrain.terrain_model.exr import read_exr, write_exr


def _bh(d, width=1.5):
    if abs(d) > width:
        return 0.0
    v = 2 * math.pi * (d / (2 * width) + 0.5)
    return 0.35875 - 0.48829 * math.cos(v) + 0.14128 * math.cos(2 * v) - 0.01168 * math.cos(3 * v)


def test_blackman_harris_down_is_the_direct_weighted_sum():
    k = 4
    img = np.random.default_rng(3).random((8 * k, 10 * k))
    out = blackman_harris_down(img, k)
    assert out.shape == (8, 10)
    for py, px in ((4, 5), (0, 0), (7, 9)):           # inner, and the borders renormalised
        acc = norm = 0.0
        for y in range(img.shape[0]):
            for x in range(img.shape[1]):
                wgt = _bh((y + 0.5) / k - (py + 0.5)) * _bh((x + 0.5) / k - (px + 0.5))
                acc += wgt * img[y, x]
                norm += wgt
        assert out[py, px] == pytest.approx(acc / norm, rel=1e-12)
    assert np.allclose(blackman_harris_down(np.full((6 * k, 6 * k, 3), 0.3), k), 0.3)
    spike = np.zeros((16 * k, 16 * k))
    spike[8 * k, 8 * k] = 1.0                          # a sub-pixel just below-right of a centre
    reach = np.nonzero(blackman_harris_down(spike, k)[8])[0]
    assert (reach.min(), reach.max()) == (7, 9)        # ± 1.5 px: the pixel and one beside


def test_names():
    assert supersampled_name("terrain.tiff") == "terrain_x4.exr"
    assert supersampled_name("out_eff_Rock.exr") == "out_eff_Rock_x4.exr"
    assert aqsis_images(["terrain.tiff", "a.exr"], "mitchell") == ["terrain.tiff", "a.exr"]
    assert aqsis_images(["terrain.tiff", "a.exr"], "cycles") == ["terrain_x4.exr", "a_x4.exr"]


def test_finish_writes_the_outputs_at_the_scenes_size(tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    rng = np.random.default_rng(5)
    rgb = rng.random((40, 64, 3)).astype(np.float32) * 1.2 - 0.1    # sRGB, some out of 0..1
    mask = rng.random((40, 64)).astype(np.float32)
    write_exr(tmp_path / "terrain_x4.exr", rgb[..., ::-1], channels=("layer_0.B", "layer_0.G",
                                                                     "layer_0.R"))
    write_exr(tmp_path / "out_eff_Rock_x4.exr", mask, channels=("layer_0.R",))
    written = finish(tmp_path, ["terrain.tiff", "out_eff_Rock.exr"], (16, 10))
    assert [p.name for p in written] == ["terrain.tiff", "out_eff_Rock.exr"]
    assert not list(tmp_path.glob("*_x4.exr"))
    img = oiio.ImageBuf(str(tmp_path / "terrain.tiff"))
    spec = img.spec()
    assert (spec.width, spec.height, spec.nchannels, spec.format) == (16, 10, 3, oiio.UINT8)
    want = np.clip(np.floor(blackman_harris_down(rgb, 4) * 255 + 0.5), 0, 255)
    assert np.array_equal(img.get_pixels(oiio.UINT8), want.astype(np.uint8))
    px, channels, _ = read_exr(tmp_path / "out_eff_Rock.exr")
    assert channels == ["layer_0.R"] and px.shape == (10, 16, 1)
    assert np.allclose(px[..., 0], blackman_harris_down(mask, 4), atol=1e-6)


def test_finish_refuses_a_missing_or_misshapen_picture_and_writes_nothing(tmp_path):
    write_exr(tmp_path / "terrain_x4.exr", np.zeros((40, 64, 3), np.float32),
              channels=("R", "G", "B"))
    write_exr(tmp_path / "out_eff_Rock_x4.exr", np.zeros((40, 60), np.float32))
    with pytest.raises(ExportError, match="out_eff_Rock_x4.exr.*expected 64x40"):
        finish(tmp_path, ["terrain.tiff", "out_eff_Rock.exr"], (16, 10))
    with pytest.raises(ExportError, match="out_eff_Snow_x4.exr.*cannot read"):
        finish(tmp_path, ["terrain.tiff", "out_eff_Snow.exr"], (16, 10))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out_eff_Rock_x4.exr",
                                                          "terrain_x4.exr"]


def test_a_picture_too_big_to_filter_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    from rtc_terrain.rsl_export.pixel_filter import check_memory, memory_needed
    from rtc_terrain.terrain_model.memory import MemoryBudget
    from rtc_terrain.rtc_addon.renderman import export_renderman
    from rtc_terrain.terrain_model.scene_io import load_scene

    assert memory_needed((320, 200)) == 12 * 1280 * 800 * 3
    check_memory(tmp_path, (320, 200), budget=MemoryBudget(10 << 30, None, 0))     # fits
    with pytest.raises(ExportError, match=r"about 35 MB to filter the 1280x800 picture") as exc:
        check_memory(tmp_path, (320, 200), budget=MemoryBudget(10 << 20, None, 0))
    assert "--pixel-filter mitchell" in str(exc.value)
    assert "Pixel Filter to Mitchell" in exc.value.panel_message()
    monkeypatch.setenv("RTC_MEMORY_AVAILABLE_MB", "1")
    scene = load_scene(pathlib.Path(__file__).resolve().parents[2] / "scenes" / "default.toml")
    with pytest.raises(ExportError, match="Cycles' pixel filter would need"):
        export_renderman(scene, tmp_path / "out", render=True, pixel_filter="cycles")
    assert not (tmp_path / "out").exists()
