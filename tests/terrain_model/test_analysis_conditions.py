"""Layer conditions by terrain analysis (flow, curvature, exposure, deposition, aspect) in the
model: scene files, validation, the plan and the reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rtc_terrain.terrain_model import reference as ref
from rtc_terrain.terrain_model import terrain
from rtc_terrain.terrain_model.errors import SceneValidationError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import FIELD_QUANTITIES, Conditions, Layer, NoiseParams
from rtc_terrain.terrain_model.plan import plan_scene
from rtc_terrain.terrain_model.scene import GeneratorSpec, Scene, TerrainSpec, validate_scene
from rtc_terrain.terrain_model.scene_io import dumps_scene, loads_scene
from rtc_terrain.terrain_model.terrain_fields import (FieldGrid, compute_fields, field_grid,
                                                      sample_at)

F32 = np.float32


def _scene(**cond):
    s = Scene(name="t", terrain=TerrainSpec(generator=GeneratorSpec(width=33, height=33)))
    s.root = Layer("Base")
    s.root.children = [Layer("Child", conditions=Conditions(**cond))]
    return s


def test_scene_file_round_trip_and_defaults():
    text = dumps_scene(_scene(use_min_flow=True, min_flow=1.5, crossover_flow=0.5,
                              use_aspect=True, min_aspect=315.0, max_aspect=45.0,
                              crossover_aspect=15.0, use_max_exposure=True, max_exposure=0.7))
    back = loads_scene(text)
    c = back.root.children[0].conditions
    assert (c.use_min_flow, c.min_flow, c.crossover_flow) == (True, 1.5, 0.5)
    assert (c.use_aspect, c.min_aspect, c.max_aspect, c.crossover_aspect) == (True, 315, 45, 15)
    assert (c.use_max_exposure, c.max_exposure) == (True, 0.7)
    assert not c.use_min_curvature and c.max_exposure == 0.7
    assert Conditions().any_limit() is False
    assert Conditions(use_max_deposition=True).any_limit() is True


@pytest.mark.parametrize("cond, field, words", [
    (dict(use_min_flow=True, min_flow=3.0, use_max_flow=True, max_flow=1.0),
     "conditions.min_flow", "above max_flow"),
    (dict(crossover_curvature=-1.0), "conditions.crossover_curvature", "≥ 0"),
    (dict(min_exposure=float("nan")), "conditions.min_exposure", ""),
    (dict(min_aspect=400.0), "conditions.min_aspect", "0..360"),
    (dict(crossover_aspect=181.0), "conditions.crossover_aspect", "0..180"),
    (dict(use_aspect="yes"), "conditions.use_aspect", ""),
])
def test_bad_analysis_limits_name_the_field(cond, field, words):
    with pytest.raises(SceneValidationError) as info:
        validate_scene(_scene(**cond))
    assert field in str(info.value) and words in str(info.value)


def test_plan_terms_and_aspect_wrap():
    root = Layer("Base")
    root.children = [Layer("A", conditions=Conditions(
        use_min_flow=True, min_flow=1.0, crossover_flow=0.5,
        use_max_curvature=True, max_curvature=0.1,
        use_aspect=True, min_aspect=300.0, max_aspect=60.0, crossover_aspect=20.0,
        use_crossover_noise=True, crossover_noise=NoiseParams(0.5, 1.0, 2, 0.5)))]
    plan = plan_scene(root, height_range_m=10.0)
    terms = {t.kind: t for t in plan.layers[1].mask_terms}
    assert set(terms) == {"min_flow", "max_curvature", "aspect"}
    assert (float(terms["min_flow"].lower), float(terms["min_flow"].upper)) == (1.0, 1.5)
    assert terms["min_flow"].noise_scale == F32(0.5) and terms["max_curvature"].hard
    a = terms["aspect"]
    assert a.centre_deg == 0.0 and (float(a.lower), float(a.upper)) == (40.0, 60.0)
    assert plan.fields == ("flow", "curvature") and plan.uses_aspect


def test_aspect_mask_on_facing_planes():
    """A north-facing plane is in a sector 300 → 60, an east-facing one only in its band's
    soft edge or not at all, and flat ground never."""
    root = Layer("Base")
    root.children = [Layer("N", conditions=Conditions(use_aspect=True, min_aspect=300.0,
                                                      max_aspect=60.0, crossover_aspect=20.0))]
    plan = plan_scene(root, height_range_m=10.0)
    az = np.radians([0.0, 45.0, 55.0, 90.0, 180.0, 330.0])
    tilt = np.radians(20.0)
    n = np.stack([np.sin(tilt) * np.sin(az), np.sin(tilt) * np.cos(az),
                  np.full(az.shape, np.cos(tilt))], -1).astype(F32)
    n = np.concatenate([n, [[0, 0, 1]]]).astype(F32)
    p = np.zeros_like(n)
    m = ref.evaluate(plan, p, n).masks[1]
    assert m[0] == 1.0 and m[5] == 1.0          # north, 330° (inside, away from the edges)
    assert 0.0 < m[2] < 1.0 and m[1] > m[2]     # 45° and 55°: inside the 20° soft edge
    assert m[3] == 0.0 and m[4] == 0.0 and m[6] == 0.0   # east, south, flat


def test_sample_at_is_bilinear_and_north_up():
    v = np.arange(12, dtype=F32).reshape(3, 4)      # row 0 = north
    g = FieldGrid(4, 3, 2.0, 1.0)
    pts = np.array([[g.x0, g.y1, 0], [g.x0 + 2, g.y1, 0], [g.x0, g.y1 - 1, 0],
                    [g.x0 + 1, g.y1 - 0.5, 0], [-100, 100, 0], [100, -100, 0]], F32)
    np.testing.assert_allclose(sample_at(v, g, pts), [0, 1, 4, 2.5, 0, 11])


def test_fields_for_a_scene_and_the_deposition_of_an_eroded_map():
    s = _scene(use_min_deposition=True, min_deposition=0.01, crossover_deposition=0.02,
               use_min_exposure=True, min_exposure=0.5)
    s.terrain.generator = GeneratorSpec(kind="ridged_multi_perlin", width=33, height=33,
                                        seed=2, relief_m=20.0)
    hm = terrain.load_terrain(s)
    plan = terrain.plan_for(s, hm)
    assert plan.fields == ("exposure", "deposition")
    assert any("not eroded" in w for w in plan.warnings)
    from rtc_terrain.terrain_model.erosion import ErosionParams
    s.terrain.erosion = ErosionParams(iterations=30)
    hm = terrain.load_terrain(s)
    assert hm.deposition_m is not None and float(hm.deposition_m.max()) > 0
    plan = terrain.plan_for(s, hm)
    assert not any("not eroded" in w for w in plan.warnings)
    assert plan.field_grid == field_grid(hm)
    fields = terrain.fields_for(plan, hm)
    assert set(fields) == {"exposure", "deposition"}
    np.testing.assert_array_equal(fields["deposition"], hm.deposition_m)
    pts, nrm = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    res = ref.evaluate(plan, pts, nrm, fields=fields)
    assert np.all(np.isfinite(res.masks)) and 0 < float(res.masks[1].mean()) < 1
    with pytest.raises(ValueError, match="needs the exposure field"):
        ref.evaluate(plan, pts, nrm)


def test_every_field_is_finite_on_hard_maps():
    for h in (np.zeros((2, 2)), np.full((5, 7), 1e6), np.eye(9) * 1e4):
        hm = Heightmap(h.astype(F32), 0.5)
        for name, v in compute_fields(hm, FIELD_QUANTITIES).items():
            assert v.shape == h.shape and np.all(np.isfinite(v)), name


def test_scaled_noise_moves_analysis_edges_by_their_crossover():
    root = Layer("Base")
    cross = NoiseParams(0.5, 1.0, 1, 0.5)
    root.children = [Layer("A", conditions=Conditions(use_min_flow=True, min_flow=2.0,
                                                      crossover_flow=1.0,
                                                      use_crossover_noise=True,
                                                      crossover_noise=cross))]
    plan = plan_scene(root, height_range_m=10.0)
    lp = plan.layers[1]
    pts = np.random.default_rng(0).uniform(-20, 20, (200, 3)).astype(F32)
    rn = ref.turbulence(pts, lp.crossover)
    flow = np.full(200, 2.5, F32)
    m = ref.layer_mask(lp, pts, pts[:, 2], np.zeros(200, F32), fields={"flow": flow})
    want = ref.mask_term(lp.mask_terms[0], flow, (rn * F32(1.0)).astype(F32))
    np.testing.assert_array_equal(m, want)
    lp2 = dataclasses.replace(lp, mask_terms=(dataclasses.replace(lp.mask_terms[0],
                                                                   noise_scale=F32(0.0)),))
    m0 = ref.layer_mask(lp2, pts, pts[:, 2], np.zeros(200, F32), fields={"flow": flow})
    np.testing.assert_allclose(m0, 0.5, atol=1e-6)   # no noise: flow 2.5 is mid-band
