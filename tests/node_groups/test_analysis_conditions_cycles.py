"""Terrain-analysis layer conditions (flow, curvature, exposure, deposition, aspect) in Cycles
against the numpy reference, at the points the shader saw.

The real terrain object (``mesh.build_terrain_object``) is rendered top-down (48×48, one
sample at each pixel centre, shader AOVs): on the full mesh with Catmull–Clark subdivision
and on the adaptive path (a coarse carrier displaced by the height texture, Cycles dicing).
The fields come from their images (``field_textures``); the reference looks them up with
``terrain_fields.sample_at`` at the AOV position and evaluates the masks with the AOV normal.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups import field_textures, mesh  # noqa: E402
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.layers import Conditions, Layer, NoiseParams  # noqa: E402
from rtc_terrain.terrain_model.plan import plan_scene  # noqa: E402
from rtc_terrain.terrain_model.terrain_fields import (compute_fields, field_grid,  # noqa: E402
                                                      sample_at)

import cycles_probe as cp  # noqa: E402

pytestmark = pytest.mark.render

RESOLUTION = 48
FIELD_TOL = 2e-4
MASK_TOL = 2e-3
#: Points this close to a band edge (in the term's unit) are left out: a 1-ulp
#: difference in x flips a hard step there.
EDGE_MARGIN = 1e-3


def _heightmap():
    n = 33
    heights, _ = cp.test_heights(n, 24.0)
    hm = Heightmap(heights.astype(np.float32), 24.0 / (n - 1), "test", "generated")
    yy, xx = np.mgrid[0:n, 0:n]
    dep = np.clip(np.sin(xx * 0.4) * np.cos(yy * 0.3), 0.0, None) * 0.5
    return dataclasses.replace(hm, deposition_m=dep.astype(np.float32))


def _plan(hm):
    fields = compute_fields(hm)
    flow_hi = float(np.percentile(fields["flow"], 70))
    cur = fields["curvature"]
    base = Layer("Base", colours=[(0.3, 0.3, 0.3)] * 4, noise_seed=1)
    cross = NoiseParams(0.5, 0.8, 2, 0.5)
    layers = [
        Layer("Flow", colours=[(0.1, 0.2, 0.8)] * 4, noise_seed=2, conditions=Conditions(
            use_min_flow=True, min_flow=flow_hi * 0.6, crossover_flow=flow_hi * 0.4,
            use_crossover_noise=True, crossover_noise=cross)),
        Layer("Convex", colours=[(0.8, 0.2, 0.1)] * 4, noise_seed=3, conditions=Conditions(
            use_min_curvature=True, min_curvature=float(np.percentile(cur, 60)),
            crossover_curvature=float(np.ptp(cur)) * 0.1)),
        Layer("Sheltered", colours=[(0.2, 0.8, 0.1)] * 4, noise_seed=4, conditions=Conditions(
            use_max_exposure=True, max_exposure=float(np.percentile(fields["exposure"], 40)),
            crossover_exposure=0.02)),
        Layer("Deposit", colours=[(0.9, 0.8, 0.5)] * 4, noise_seed=5, conditions=Conditions(
            use_min_deposition=True, min_deposition=0.1, crossover_deposition=0.2)),
        Layer("North", colours=[(0.9, 0.9, 0.9)] * 4, noise_seed=6, conditions=Conditions(
            use_aspect=True, min_aspect=300.0, max_aspect=60.0, crossover_aspect=25.0,
            use_crossover_noise=True, crossover_noise=cross)),
        Layer("East hard", colours=[(0.5, 0.1, 0.5)] * 4, noise_seed=7, conditions=Conditions(
            use_aspect=True, min_aspect=60.0, max_aspect=120.0, crossover_aspect=0.0,
            use_max_slope=True, max_slope=45.0, crossover_slope=5.0)),
    ]
    base.children.extend(layers)
    plan = plan_scene(base, height_range_m=hm.range_m)
    return dataclasses.replace(plan, field_grid=field_grid(hm)), fields


def _render(tmp_path_factory, method: str):
    cp.reset_blender()
    scene = bpy.context.scene
    hm = _heightmap()
    plan, fields = _plan(hm)
    assert plan.fields == ("flow", "curvature", "exposure", "deposition")
    field_textures.ensure_field_images(plan, hm, pack=method != "adaptive")
    obj = mesh.build_terrain_object(hm, method=method, subdivision_viewport=0,
                                    subdivision_render=2)
    cp.add_ortho_camera((0.0, 0.0), 22.0)
    cp.set_black_world(scene)
    mat = build_terrain_material(plan, shading="unlit", aov_outputs=True)
    mesh.assign_material(obj, mat)
    if method == "adaptive":
        from rtc_terrain.node_groups import adaptive
        adaptive.attach_displacement(mat, bpy.data.images[mesh.height_texture_name(obj.name)],
                                     hm.rows, hm.cols)
    declare_aovs(bpy.context.view_layer, mat)
    cp.configure_exact_render(scene, RESOLUTION)
    if method == "adaptive":
        from rtc_terrain.node_groups import adaptive
        adaptive.scene_settings(scene, obj)
    passes = cp.render_passes(scene, tmp_path_factory.mktemp(f"analysis_{method}"))
    hit = passes["Combined"][..., 3].reshape(-1) > 0.999
    flat = {k: v.reshape(-1, v.shape[-1])[hit] for k, v in passes.items()}
    return {"plan": plan, "fields": fields, "hm": hm, "passes": flat,
            "pos": flat["rtc_pos"][:, :3].copy(), "nrm": flat["rtc_nrm"][:, :3].copy(),
            "coverage": float(np.mean(hit))}


@pytest.fixture(scope="module", params=["vertices", "adaptive"])
def render(request, tmp_path_factory):
    return _render(tmp_path_factory, request.param)


def _near_edge(lp, pos, nrm, point_fields):
    """True where some term's x is within EDGE_MARGIN of its (noise-free) edges — or, with
    crossover noise, never left out (the noise moves the edges; compared everywhere)."""
    near = np.zeros(len(pos), bool)
    heights = pos[:, 2]
    slopes = ref.slope_degrees(nrm)
    for t in lp.mask_terms:
        if not t.hard or lp.crossover is not None:
            continue
        x = ref.term_values(t, heights, slopes, nrm, point_fields)
        near |= np.abs(x - t.lower) < EDGE_MARGIN * max(1.0, abs(float(t.lower)))
    return near


def test_fields_survive_the_mesh_path(render):
    """Each field's AOV is the bilinear interpolation of its samples at the shaded point."""
    assert render["coverage"] > 0.9
    grid = render["plan"].field_grid
    for name, values in render["fields"].items():
        got = render["passes"][f"rtc_field_{name}"][:, 0]
        want = sample_at(values, grid, render["pos"])
        scale = max(1.0, float(np.max(np.abs(values))))
        err = float(np.max(np.abs(got - want)))
        print(f"field {name}: max |Cycles − reference| {err:.3g} (scale {scale:.3g})")
        assert err <= FIELD_TOL * scale, f"{name}: max |Cycles − reference| = {err:.3g}"


def test_analysis_masks_match_reference(render):
    plan, pos, nrm = render["plan"], render["pos"], render["nrm"]
    point_fields = {n: sample_at(v, plan.field_grid, pos) for n, v in render["fields"].items()}
    res = ref.evaluate(plan, pos, nrm, fields=point_fields)
    shown = 0
    for lp in plan.layers[1:]:
        i = lp.index
        got = render["passes"][f"rtc_mask_{i}"][:, 0]
        ok = ~_near_edge(lp, pos, nrm, point_fields)
        err = float(np.max(np.abs(got - res.masks[i])[ok]))
        print(f"mask {lp.name}: max err {err:.3g}, left out {int(np.sum(~ok))}, covered {float(np.mean(res.masks[i] > 0.5)):.2f}")
        assert err <= MASK_TOL, f"layer {lp.name!r}: max |Cycles − reference| mask = {err:.3g}"
        # every condition selects some and leaves out some of the terrain
        assert 0.02 < float(np.mean(res.masks[i] > 0.5)) < 0.98, lp.name
        shown += 1
    assert shown == 6


def test_aspect_of_the_normal():
    """Aspect: 0 north, 90 east; flat ground faces nowhere (180° from every centre)."""
    from rtc_terrain.terrain_model.plan import MaskTerm
    east = MaskTerm("aspect", "aspect", np.float32(10), np.float32(20), False, centre_deg=90.0)
    n = np.array([[0.5, 0.0, 0.866], [0.0, 0.5, 0.866], [-0.5, 0.0, 0.866], [0, 0, 1.0]],
                 np.float32)
    d = ref.aspect_distance(east, n)
    np.testing.assert_allclose(d, [0.0, 90.0, 180.0, 180.0], atol=1e-3)
