"""Quality caps without bias in Cycles: a capped colour turbulence adds the mean of the
octaves it dropped (``TurbulencePlan.bias``), exactly as the reference does."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.layers import Layer, NoiseParams  # noqa: E402
from rtc_terrain.terrain_model.plan import plan_scene  # noqa: E402

import cycles_probe as cp  # noqa: E402

pytestmark = pytest.mark.render


def test_capped_turbulence_keeps_the_mean_in_cycles(tmp_path):
    cp.reset_blender()
    scene = bpy.context.scene
    heights, cell = cp.test_heights(33, 16.0)
    obj = cp.make_terrain(heights, cell)
    cp.add_ortho_camera((0.0, 0.0), 14.0)
    cp.set_black_world(scene)
    root = Layer("Base", colours=[(0.1, 0.1, 0.1), (0.9, 0.8, 0.7), (0.2, 0.3, 0.1),
                                  (0.7, 0.9, 0.3)],
                 colour_noise=NoiseParams(0.3, 0.8, 7, 0.6), noise_seed=3)
    plan = plan_scene(root, height_range_m=float(np.ptp(heights)), max_colour_octaves=2)
    t1 = plan.layers[0].colour_turbulence[0]
    assert t1.octaves == 2 and t1.bias > 0.05
    mat = build_terrain_material(plan, shading="unlit", aov_outputs=True)
    obj.data.materials.append(mat)
    declare_aovs(bpy.context.view_layer, mat)
    cp.configure_exact_render(scene, 32)
    passes = cp.render_passes(scene, tmp_path)
    hit = passes["Combined"][..., 3].reshape(-1) > 0.999
    pos = passes["rtc_pos"].reshape(-1, 4)[hit, :3]
    got = passes["rtc_t_0_0"].reshape(-1, passes["rtc_t_0_0"].shape[-1])[hit, 0]
    want = ref.turbulence(pos, t1)
    np.testing.assert_allclose(got, want, atol=1e-4)
    colour = passes["Combined"].reshape(-1, 4)[hit, :3]
    np.testing.assert_allclose(colour, ref.layer_colour(plan.layers[0], pos), atol=2e-4)
