"""Where Aqsis takes an AOV's value in a micropolygon, and the export's fix, in the real Aqsis.

Aqsis 1.8 stores an output variable (an AOV such as a layer's mask) from a micropolygon's
first grid vertex, its lowest (u, v) corner, under either ShadingInterpolation, and Ci from
it too under "constant": the picture of such a value is shifted by half a micropolygon.
``modules.CENTRE_FUNCTIONS`` (what the terrain shader applies to its colour AOV, and to Ci
under constant interpolation; its masks are computed for the micropolygon directly,
``test_aqsis_step_cover.py``) moves the value to the micropolygon's centre. A square patch filling
an orthographic frame has s = 0 … 1 across it and t = 0 … 1 down it, so a pixel's unbiased
value is s or t at its centre; at ShadingRate 16 (micropolygons of about 4 × 4 pixels) the raw
AOV is pixels off and the centred one is not. Needs Aqsis; skips with how to get it.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.rsl_export import aqsis
from rtc_terrain.rsl_export.modules import CENTRE_FUNCTIONS, CONSTANT_SHADING

from aqsis_patch import patch_rib

oiio = pytest.importorskip("OpenImageIO")
TOOLS = aqsis.find_aqsis()
pytestmark = [pytest.mark.render,
              pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")]

SIZE = 64      # pixels a side

SHADER = "\n".join(CENTRE_FUNCTIONS) + f"""
surface rtc_ramp(float {CONSTANT_SHADING} = 0;
                 output varying float out_raw_s = 0;
                 output varying float out_s = 0;
                 output varying float out_t = 0)
{{
    out_raw_s = s;
    out_s = rtc_centre_mask(s);
    out_t = rtc_centre_mask(t);
    Oi = 1;
    Ci = color(s, t, 0);
    if ({CONSTANT_SHADING} != 0) {{
        Ci = rtc_centre_colour(Ci);
    }}
}}
"""

AOVS = ("out_raw_s", "out_s", "out_t")


def _rib(interpolation: str) -> str:
    constant = 1 if interpolation == "constant" else 0
    return patch_rib(f'"rtc_ramp" "float {CONSTANT_SHADING}" [{constant}]', AOVS, SIZE,
                     interpolation=interpolation, options='  Hider "hidden" "jitter" [0]\n')


def _read(path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT), dtype=np.float64)


def _bias_px(values: np.ndarray, axis: str) -> float:
    """Mean of (value − the ramp at the pixel's centre), in pixels, over the inner pixels."""
    centre = (np.arange(SIZE) + 0.5) / SIZE
    expected = centre[None, :] if axis == "s" else centre[:, None]
    inner = slice(8, SIZE - 8)     # away from the frame's edge, where the filter clamps
    return float(np.mean((values - expected)[inner, inner]) * SIZE)


@pytest.fixture(scope="module", params=["smooth", "constant"])
def rendered(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"centre-{request.param}")
    (folder / "rtc_ramp.sl").write_text(SHADER)
    aqsis.compile_shader(TOOLS, folder / "rtc_ramp.sl")
    (folder / "scene.rib").write_text(_rib(request.param))
    aqsis.render_rib(TOOLS, folder, "scene.rib", ["ci.exr"] + [f"{n}.exr" for n in AOVS])
    out = {n: _read(folder / f"{n}.exr")[..., 0] for n in AOVS}
    ci = _read(folder / "ci.exr")
    out["ci_s"], out["ci_t"] = ci[..., 0], ci[..., 1]
    return request.param, out


def test_aqsis_takes_an_aov_from_the_micropolygons_first_vertex(rendered):
    """The trap itself: the raw AOV lags the ramp by about half a micropolygon (2 px)."""
    _, out = rendered
    assert _bias_px(out["out_raw_s"], "s") < -1.0


def test_centred_aovs_are_unbiased(rendered):
    _, out = rendered
    assert abs(_bias_px(out["out_s"], "s")) < 0.1
    assert abs(_bias_px(out["out_t"], "t")) < 0.1


def test_ci_is_unbiased_under_either_interpolation(rendered):
    """Smooth interpolation blends Ci between the vertices (unbiased as it is); under
    constant interpolation the shader centres it (``constant_shading`` 1 from the RIB)."""
    interpolation, out = rendered
    assert abs(_bias_px(out["ci_s"], "s")) < 0.1, interpolation
    assert abs(_bias_px(out["ci_t"], "t")) < 0.1, interpolation
