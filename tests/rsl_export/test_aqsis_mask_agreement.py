"""The layers' masks in the real Aqsis against Cycles', at RenderMan's usual shading and at the
export's setting for matching Cycles (``--match-cycles``: ShadingRate 0.05, 12×12 pixel samples,
the noise baked, Cycles' pixel filter).

The default scene at 160×100: Cycles (64 spp, shader AOVs) and Aqsis (``Display "+…"`` of the
shader's mask outputs, each its micropolygon's share: docs/aqsis.md "Crossovers filtered
over a micropolygon") from the same camera; IoU of mask > 0.5 over the terrain's pixels. The difference is
along the layers' edges, where a pixel's mask is the band's share of the ground it covers.
Needs Aqsis and the bpy module; skips with how to get them.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytest.importorskip("OpenImageIO")

from rtc_terrain.rsl_export import aqsis  # noqa: E402
from rtc_terrain.rsl_export.export import MATCHING_CYCLES  # noqa: E402
from rtc_terrain.rsl_export.pixel_filter import SUPERSAMPLE  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

TOOLS = aqsis.find_aqsis()
pytestmark = [pytest.mark.render,
              pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")]

#: Each layer's IoU at ShadingRate 1 (RenderMan's usual; measured 0.946–0.968 with the
#: crossovers filtered over the micropolygon, 0.927–0.961 before, and 0.838–0.881 before the
#: AOVs were moved to their micropolygons' centres) ...
MIN_IOU_USUAL = 0.91
#: ... and with the matching setting (measured 0.991–0.993 at 160×100 with ShadingRate 0.05,
#: 12×12 samples, Cycles' masks at the surface's point and the filtered crossovers, with
#: Cycles' pixel filter as with Aqsis's Mitchell; 0.989–0.993
#: without the filtering; 0.976–0.988 at ShadingRate 0.1 with
#: 4×4, 0.968–0.983 with the old ShadingRate 0.03 constant and uncentred AOVs).
MIN_IOU_MATCHED = 0.98


def test_the_matching_setting_brings_aqsis_masks_to_cycles(tmp_path):
    import bench_aqsis as B

    scene = B._sized(load_scene(ROOT / "scenes" / "default.toml"), 160, 100, 16)
    _, cmasks, _, _, plan = B.cycles_render(scene, 64, tmp_path)
    _, usual, _, _, _ = B.aqsis_render(scene, tmp_path)
    # the noise at the image's own 4 texels a pixel: baking 2048 texels takes 30-50 s here,
    # bench_aqsis measures the whole setting
    _, matched, _, _, out = B.aqsis_render(scene, tmp_path,
                                           **{**MATCHING_CYCLES, "noise_resolution": None})
    rib = (out / "terrain.rib").read_text()
    k = SUPERSAMPLE                                 # Cycles' filter: 4x finer, then filtered
    assert f'ShadingRate {MATCHING_CYCLES["shading_rate"] * k * k:g}\n' in rib
    assert f"Format {160 * k} {100 * k} 1\n" in rib and not list(out.glob("*_x4.exr"))
    terrain = cmasks[0] > 0.5
    assert terrain.mean() > 0.5
    report = {}
    for lp in plan.layers[1:]:
        c = cmasks[lp.index]
        if (c[terrain] > 0.5).sum() < 500:        # the default scene's lichen shows nowhere
            continue
        assert np.all(np.isfinite(matched[lp.index])) and np.all(np.isfinite(usual[lp.index]))
        iou_usual = B.iou(usual[lp.index], c, terrain)[0]
        iou_matched = B.iou(matched[lp.index], c, terrain)[0]
        report[lp.name] = (round(iou_usual, 3), round(iou_matched, 3))
        assert iou_usual >= MIN_IOU_USUAL, f"{lp.name}: IoU {iou_usual:.3f} at ShadingRate 1"
        assert iou_matched >= max(MIN_IOU_MATCHED, iou_usual), \
            f"{lp.name}: IoU {iou_usual:.3f} at ShadingRate 1, {iou_matched:.3f} matched"
    print("Aqsis vs Cycles, IoU (ShadingRate 1, matched):", report)
    assert len(report) == 3
