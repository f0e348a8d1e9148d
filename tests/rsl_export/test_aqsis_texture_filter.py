"""Aqsis's texture filter, measured in the real Aqsis (rsl_export/texture_filter.py).

A tiny orthographic scene shows a square patch whose shader makes one point lookup a texel,
at its centre (as ``rtc_field`` does), and writes it as a float colour. Of the raw values
Aqsis returns the five-point blur ``point_lookup`` models; of ``presharpen``'s texels it
returns the values themselves — a one-texel peak (a flow channel) included. Needs Aqsis;
skips with how to get it.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.rsl_export import aqsis
from rtc_terrain.rsl_export.texture_filter import NEIGHBOUR_WEIGHT, point_lookup, presharpen
from rtc_terrain.terrain_model.tiff import write_tiff

oiio = pytest.importorskip("OpenImageIO")
TOOLS = aqsis.find_aqsis()
pytestmark = [pytest.mark.render,
              pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")]

N = 8          # texels a side
PX = 4         # pixels a texel

SHADER = """
surface rtc_lookup(string map = ""; float n = 8)
{
    float s0 = (floor(s * n) + 0.5) / n;
    float t0 = (floor(t * n) + 0.5) / n;
    float v = float texture(map[0], s0, t0, s0, t0, s0, t0, s0, t0);
    Oi = 1;
    Ci = color(v, v, v);
}
"""

RIB = f"""MakeTexture "v.tif" "v.tex" "clamp" "clamp" "gaussian" 1 1
FrameBegin 1
  Format {N * PX} {N * PX} 1
  PixelSamples 1 1
  PixelFilter "box" 1 1
  Exposure 1 1
  Quantize "rgba" 0 0 0 0
  Hider "hidden" "jitter" [0]
  ShadingRate 0.25
  ShadingInterpolation "constant"
  Display "out.exr" "exr" "rgb" "quantize" [0 0 0 0] "string exrpixeltype" ["float"]
  Projection "orthographic"
  ScreenWindow -1 1 -1 1
  WorldBegin
    Translate 0 0 5
    Surface "rtc_lookup" "string map" ["v.tex"] "float n" [{N}]
    Patch "bilinear" "P" [-1 1 0  1 1 0  -1 -1 0  1 -1 0]
  WorldEnd
FrameEnd
"""


def _aqsis_lookups(folder, texels: np.ndarray) -> np.ndarray:
    """Aqsis's point lookup at each texel centre of ``texels`` (N, N; row 0 = t 0)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_tiff(folder / "v.tif", texels.astype(np.float32))
    (folder / "rtc_lookup.sl").write_text(SHADER)
    aqsis.compile_shader(TOOLS, folder / "rtc_lookup.sl")
    (folder / "scene.rib").write_text(RIB)
    aqsis.render_rib(TOOLS, folder, "scene.rib", ["out.exr"])
    img = oiio.ImageBuf(str(folder / "out.exr")).get_pixels(oiio.FLOAT)[..., 0]
    # a pixel well inside each texel's block (its micropolygons lie inside the texel)
    return np.asarray(img, dtype=np.float64)[PX // 2::PX, PX // 2::PX]


def _values() -> np.ndarray:
    rng = np.random.default_rng(7)
    v = rng.uniform(0.0, 2.0, (N, N))
    v[3, 5] = 12.0                        # a one-texel peak, as a flow channel's
    v[0, 0] = 9.0                         # and one in the corner (clamped edges)
    return v.astype(np.float32)


def test_aqsis_point_lookup_is_the_five_point_blur(tmp_path):
    v = _values()
    got = _aqsis_lookups(tmp_path / "raw", v)
    assert got.shape == (N, N)
    assert got[3, 5] < 12.0 - 0.2 * NEIGHBOUR_WEIGHT * 4 * 10     # the peak comes back lower
    np.testing.assert_allclose(got, point_lookup(v), atol=2e-4)


def test_presharpened_texels_give_the_values_back(tmp_path):
    v = _values()
    got = _aqsis_lookups(tmp_path / "sharp", presharpen(v))
    np.testing.assert_allclose(got, v, atol=2e-4)
