"""The crossovers filtered over a micropolygon (``modules.STEP_COVER_FUNCTIONS`` and
``SMOOTH_COVER_FUNCTIONS``), in the real Aqsis.

Aqsis shades a grid's vertices and keeps one value a micropolygon for an AOV, so a hard step
evaluated at the vertices puts a layer's edge anywhere within half a micropolygon of where it
lies, and a crossover narrower than a micropolygon likewise. A square patch fills an
orthographic frame (s = 0 … 1 across it); x = 64·s is the pixel column, and the edge
x = 20.3 + 0.37·row is slanted, so it crosses the micropolygons at every phase. At ShadingRate
16 (micropolygons of 4 × 4 pixels) a row's total coverage is where the edge lies in that row,
and for a row of micropolygons the mean over their rows: exact, 64 − edge, for the filtered step and (by symmetry) for a smoothstep 1.5 px wide
centred on it, in the AOVs (each micropolygon's own share) and in Ci (interpolated between
the vertices' shares); pixels off for the raw ``step``. Needs Aqsis; skips with how to get it.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtc_terrain.rsl_export import aqsis
from rtc_terrain.rsl_export.modules import (CENTRE_FUNCTIONS, COVER_HEADER, SMOOTH_COVER_FUNCTIONS,
                                            STEP_COVER_FUNCTIONS)

from aqsis_patch import patch_rib

oiio = pytest.importorskip("OpenImageIO")
TOOLS = aqsis.find_aqsis()
pytestmark = [pytest.mark.render,
              pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")]

SIZE = 64          # pixels a side
EDGE0, TILT = 20.3, 0.37
HALF_BAND = 0.75   # the smoothstep's half width, pixels
MP = 4             # pixels a micropolygon side at ShadingRate 16

SHADER = "\n".join(CENTRE_FUNCTIONS + COVER_HEADER + STEP_COVER_FUNCTIONS
                   + SMOOTH_COVER_FUNCTIONS) + f"""
surface rtc_edge(output varying float out_raw = 0;
                 output varying float out_step = 0;
                 output varying float out_smooth = 0)
{{
    float x = {SIZE} * s;
    float edge = {EDGE0} + {TILT} * ({SIZE} * t);
    float c_step;
    float v_step = rtc_step_cover(edge, x, c_step);
    float c_smooth;
    float v_smooth = rtc_smooth_cover(edge - {HALF_BAND}, edge + {HALF_BAND}, x, c_smooth);
    out_raw = rtc_centre_mask(step(edge, x));
    out_step = c_step;
    out_smooth = c_smooth;
    Oi = 1;
    Ci = color(v_step, v_smooth, 0);
}}
"""

AOVS = ("out_raw", "out_step", "out_smooth")


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    """{AOV or Ci channel: per row of micropolygons (an AOV is one value a micropolygon), the
    rows' mean coverage minus where the edge lies in them (pixels)}."""
    folder = tmp_path_factory.mktemp("step-cover")
    (folder / "rtc_edge.sl").write_text(SHADER)
    aqsis.compile_shader(TOOLS, folder / "rtc_edge.sl")
    (folder / "scene.rib").write_text(patch_rib('"rtc_edge"', AOVS, SIZE))
    aqsis.render_rib(TOOLS, folder, "scene.rib", ["ci.exr"] + [f"{n}.exr" for n in AOVS])
    inner = slice(8, SIZE - 8)      # whole micropolygon rows (4 pixels each, from the top)
    expected = SIZE - (EDGE0 + TILT * (np.arange(SIZE) + 0.5))[inner]
    expected = expected.reshape(-1, MP).sum(axis=1)
    images = {n: np.asarray(oiio.ImageBuf(str(folder / f"{n}.exr")).get_pixels(oiio.FLOAT),
                            dtype=np.float64)[..., 0] for n in AOVS}
    ci = np.asarray(oiio.ImageBuf(str(folder / "ci.exr")).get_pixels(oiio.FLOAT), dtype=np.float64)
    images["ci_step"], images["ci_smooth"] = ci[..., 0], ci[..., 1]
    out = {}
    for n, m in images.items():
        assert np.all(np.isfinite(m)) and m.min() >= 0 and m.max() <= 1 + 1e-6, n
        out[n] = (m[inner].sum(axis=1).reshape(-1, MP).sum(axis=1) - expected) / MP
    return out


def test_the_raw_step_misplaces_the_edge(rows):
    """The trap: at the vertices the step lands the edge up to half a micropolygon off."""
    assert np.abs(rows["out_raw"]).max() > 1.0
    assert np.abs(rows["out_raw"]).mean() > 0.4


@pytest.mark.parametrize("value", ["out_step", "ci_step"])
def test_the_filtered_step_puts_the_edge_where_it_lies(rows, value):
    """In the AOV (one value a micropolygon: the one it covers) and in Ci (interpolated
    between the vertices' boxes)."""
    assert np.abs(rows[value]).max() < 0.1, rows[value]


@pytest.mark.parametrize("value", ["out_smooth", "ci_smooth"])
def test_the_filtered_smoothstep_keeps_its_centre(rows, value):
    """Within 0.15 px (measured 0.08 and 0.04): the smooth one is averaged over a box of the
    trapezoid's variance, not the trapezoid itself."""
    assert np.abs(rows[value]).max() < 0.15, rows[value]
    assert np.abs(rows[value]).mean() < 0.3 * np.abs(rows["out_raw"]).mean()
