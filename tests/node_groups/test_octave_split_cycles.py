"""The near/far octave split in Cycles (``image.octaves = "near_far"``, ``plan.far``): per pixel
the near layers' colour nearer than the first level, each level's beyond its band, and in a
band the mix of the two stages by the smoothstep of the camera distance — against the numpy
reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups.material import layer_node_name  # noqa: E402
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.layers import Layer, NoiseParams  # noqa: E402
from rtc_terrain.terrain_model.plan import OctaveSplit, SplitLevel, plan_scene  # noqa: E402

import cycles_probe as cp  # noqa: E402

pytestmark = pytest.mark.render


def _split_plan(heights, bands, caps=(4, 2)):
    """The near plan (7 octaves) with one level per (start, end) band, capped at ``caps``."""
    root = Layer("Base", colours=[(0.1, 0.1, 0.1), (0.9, 0.8, 0.7), (0.2, 0.3, 0.1),
                                  (0.7, 0.9, 0.3)],
                 colour_noise=NoiseParams(0.3, 0.8, 7, 0.6), noise_seed=3)
    rng = float(np.ptp(heights))
    near = plan_scene(root, height_range_m=rng)
    stages = [plan_scene(root, height_range_m=rng, max_colour_octaves=k) for k in caps]
    levels = tuple(SplitLevel(start_m=a, end_m=b, layers=st.layers, footprint_m=1.0)
                   for (a, b), st in zip(bands, stages))
    split = OctaveSplit(levels=levels, predicted_ratio=0.5)
    return dataclasses.replace(near, far=split), near, stages


def test_split_nodes_and_names():
    cp.reset_blender()
    heights, _ = cp.test_heights(17, 8.0)
    plan, near, _ = _split_plan(heights, [(10.0, 12.5), (20.0, 25.0)])
    assert plan.far.differs(0, plan.layers[0])
    assert [k for k, _ in plan.far.stages(0, plan.layers[0])] == [0, 1, 2]
    mat = build_terrain_material(plan, shading="unlit", aov_outputs=True)
    nodes = mat.node_tree.nodes
    mr = nodes["RTC Split 1"]
    assert mr.interpolation_type == "SMOOTHSTEP" and mr.clamp
    assert (mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value) == (10.0, 12.5)
    assert nodes["RTC Split 2"].inputs["From Min"].default_value == 20.0
    outer, inner = nodes[layer_node_name(0, "Near Far 1")], nodes[layer_node_name(0, "Near Far 2")]
    assert outer.inputs[0].links[0].from_node == mr
    assert outer.inputs[2].links[0].from_node == inner           # nested: near, then level 1, 2
    assert nodes[layer_node_name(0, "Colour T1")].node_tree.name.endswith(" 7")
    assert nodes[layer_node_name(0, "Colour T1 Far1")].node_tree.name.endswith(" 4")
    assert nodes[layer_node_name(0, "Colour T1 Far2")].node_tree.name.endswith(" 2")
    # a level that changes nothing for a layer adds no stage
    same, _, _ = _split_plan(heights, [(10.0, 12.5), (20.0, 25.0)], caps=(4, 4))
    assert [k for k, _ in same.far.stages(0, same.layers[0])] == [0, 1]
    # the AOVs stay the near layers' (one per name)
    names = [n.aov_name for n in nodes if n.bl_idname == "ShaderNodeOutputAOV"]
    assert len(names) == len(set(names)) and "rtc_colour_0" in names
    # without a split: no split nodes
    plain = build_terrain_material(near, name="RTC Plain", shading="unlit")
    assert "RTC Split" not in plain.node_tree.nodes


def test_split_colour_follows_the_camera_distance(tmp_path):
    cp.reset_blender()
    scene = bpy.context.scene
    heights, cell = cp.test_heights(33, 16.0)
    obj = cp.make_terrain(heights, cell)
    cam = cp.add_ortho_camera((0.0, 0.0), 14.0, height=float(np.ptp(heights)) + 6.0)
    cp.set_black_world(scene)
    cp.configure_exact_render(scene, 40)
    # distances from the camera over the frame: put the band in their middle
    probe = build_terrain_material(plan_scene(Layer("p"), 1.0), name="RTC Probe",
                                   shading="unlit", aov_outputs=True)
    obj.data.materials.append(probe)
    declare_aovs(bpy.context.view_layer, probe)
    passes = cp.render_passes(scene, tmp_path / "probe")
    hit = passes["Combined"][..., 3].reshape(-1) > 0.999
    pos = passes["rtc_pos"].reshape(-1, 4)[hit, :3].astype(np.float64)
    dist = np.linalg.norm(pos - np.asarray(cam.location), axis=1)
    q = [float(v) for v in np.percentile(dist, [20, 40, 60, 80])]
    plan, near, (mid, far) = _split_plan(heights, [(q[0], q[1]), (q[2], q[3])])

    mat = build_terrain_material(plan, shading="unlit", aov_outputs=True)
    obj.data.materials[0] = mat
    declare_aovs(bpy.context.view_layer, mat)
    passes = cp.render_passes(scene, tmp_path / "split")
    hit = passes["Combined"][..., 3].reshape(-1) > 0.999
    pos = passes["rtc_pos"].reshape(-1, 4)[hit, :3]
    got = passes["Combined"].reshape(-1, 4)[hit, :3]
    d = np.linalg.norm(pos.astype(np.float64) - np.asarray(cam.location), axis=1)

    def smooth(a, b):
        t = np.clip((d - a) / (b - a), 0.0, 1.0)
        return (t * t * (3.0 - 2.0 * t))[:, None]
    w1, w2 = smooth(q[0], q[1]), smooth(q[2], q[3])
    c = [ref.layer_colour(p.layers[0], pos) for p in (near, mid, far)]
    assert min(np.abs(c[0] - c[1]).max(), np.abs(c[1] - c[2]).max()) > 0.02, \
        "the stages must differ for the test to tell"
    for a, b in ((-np.inf, q[0]), (q[0], q[1]), (q[1], q[2]), (q[2], q[3]), (q[3], np.inf)):
        assert ((d > a) & (d < b)).sum() > 60        # pixels in every stage and band
    want = (1.0 - w1) * c[0] + w1 * ((1.0 - w2) * c[1] + w2 * c[2])
    np.testing.assert_allclose(got, want, atol=3e-4)
