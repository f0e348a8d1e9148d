"""Terrain-analysis layer conditions in the real Aqsis agree with Cycles.

One small eroded scene whose layers are placed by flow, curvature, exposure, deposition and
aspect (with crossover noise) is rendered by Cycles (shader AOVs) and by Aqsis (``Display
"+…"`` of the shader's mask outputs) from the same camera; each layer's coverage must agree
(soft IoU = Σ min / Σ max of the effective masks over the terrain's pixels). Needs Aqsis
and the bpy module; skips with how to get them.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytest.importorskip("OpenImageIO")

from rtc_terrain.rsl_export import aqsis  # noqa: E402
from rtc_terrain.terrain_model.scene_io import loads_scene  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))

TOOLS = aqsis.find_aqsis()
pytestmark = [pytest.mark.render,
              pytest.mark.skipif(TOOLS is None, reason=f"Aqsis is not installed: {aqsis.HOW_TO_GET}")]

#: At most this share of the terrain's pixels may disagree grossly (|Aqsis − Cycles| > 0.5).
MAX_GROSS = 0.03
#: IoU (mask > 0.5) away from the edges of either mask (a 3×3 window spanning > 0.5).
MIN_IOU_OFF_EDGE = 0.95

SCENE = """
schema_version = 1
name = "analysis conditions"

[terrain.generator]
kind = "ridged_multi_perlin"
width = 65
height = 65
seed = 5
relief_m = 30.0
params = { feature_size_m = 60.0, octaves = 5 }

[terrain]
cell_size_m = 1.5

[terrain.erosion]
iterations = 40

[camera]
x_m = 0.0
y_m = -70.0
height_above_terrain_m = 45.0
heading_deg = 0.0
pitch_deg = -38.0
fov_deg = 60.0

[image]
width = 96
height = 60
samples = 16
denoise = false

[[layers]]
name = "Base"
depth = 0
colours = ["#808080", "#808080", "#808080", "#808080"]
bump = { enabled = false }

[[layers]]
name = "Gullies"
depth = 1
colours = ["#2040c0", "#2040c0", "#2040c0", "#2040c0"]
bump = { enabled = false }
[layers.conditions]
use_min_flow = true
min_flow = 0.8
crossover_flow = 0.6
use_crossover_noise = true
crossover_noise = { frequency = 0.3, amplitude = 0.5, octaves = 2, persistence = 0.5 }

[[layers]]
name = "Ridges"
depth = 1
colours = ["#c04020", "#c04020", "#c04020", "#c04020"]
bump = { enabled = false }
[layers.conditions]
use_min_curvature = true
min_curvature = 0.05
crossover_curvature = 0.04

[[layers]]
name = "Hollows"
depth = 1
colours = ["#20c040", "#20c040", "#20c040", "#20c040"]
bump = { enabled = false }
[layers.conditions]
use_max_exposure = true
max_exposure = 0.65
crossover_exposure = 0.04

[[layers]]
name = "Deposits"
depth = 1
colours = ["#e0c080", "#e0c080", "#e0c080", "#e0c080"]
bump = { enabled = false }
[layers.conditions]
use_min_deposition = true
min_deposition = 0.2
crossover_deposition = 0.1

[[layers]]
name = "North faces"
depth = 1
colours = ["#f0f0f0", "#f0f0f0", "#f0f0f0", "#f0f0f0"]
bump = { enabled = false }
[layers.conditions]
use_aspect = true
min_aspect = 300.0
max_aspect = 60.0
crossover_aspect = 20.0
use_min_slope = true
min_slope = 8.0
crossover_slope = 4.0
"""


def _edges(m):
    """True where a pixel's 3×3 neighbourhood spans more than 0.5 of the mask."""
    from numpy.lib.stride_tricks import sliding_window_view

    win = sliding_window_view(np.pad(m, 1, mode="edge"), (3, 3))
    return (win.max(axis=(-1, -2)) - win.min(axis=(-1, -2))) > 0.5


def test_analysis_masks_agree_between_aqsis_and_cycles(tmp_path):
    """Where each layer shows agrees pixel by pixel; only the edges differ (REYES shades at
    micropolygon vertices, ShadingRate 1, and filters with a 2×2 Gaussian; Cycles point-
    samples with a 1.5 px Blackman-Harris): the soft IoU is printed, not tested, because at
    96×60 the thin gullies are mostly edge (measured 0.60–0.87)."""
    import bench_aqsis as B

    scene = loads_scene(SCENE)
    _, cmasks, _, _, plan = B.cycles_render(scene, 16, tmp_path)
    _, amasks, _, _, _ = B.aqsis_render(scene, tmp_path)
    assert plan.fields == ("flow", "curvature", "exposure", "deposition")
    terrain = cmasks[0] > 0.5          # the root's effective mask: 1 on the terrain
    assert terrain.mean() > 0.5
    report = {}
    for lp in plan.layers[1:]:
        a, c = amasks[lp.index], cmasks[lp.index]
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(c))
        share = float(np.mean(c[terrain] > 0.5))
        assert 0.02 < share < 0.95, f"{lp.name}: covers {share:.0%} of the terrain in Cycles"
        gross = float(np.mean((np.abs(a - c) > 0.5)[terrain]))
        keep = terrain & ~_edges(a) & ~_edges(c)
        A, C = (a > 0.5) & keep, (c > 0.5) & keep
        union = int((A | C).sum())
        iou = (A & C).sum() / union if union >= 30 else None
        report[lp.name] = (round(gross, 4), None if iou is None else round(float(iou), 4),
                           round(B.soft_iou(a, c, terrain), 3))
        assert gross <= MAX_GROSS, f"{lp.name}: {gross:.1%} of the terrain disagrees"
        assert iou is None or iou >= MIN_IOU_OFF_EDGE, f"{lp.name}: IoU off the edges {iou:.3f}"
    print("Aqsis vs Cycles (gross share, IoU off the edges, soft IoU):", report)
    assert sum(v[1] is not None for v in report.values()) >= 4
