"""Effects in the model and the RSL/RIB export (no Blender needed): validation and files,
heights relative to the water level (plan, reference, RSL), the effects plan, and the
haze/water shaders — present only when the scene asks for them.

The Cycles side is tests/node_groups/test_effects_cycles.py.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import rsl_parser as rp
from rtc_terrain.rsl_export import EXPORT_FILES, export_scene
from rtc_terrain.rsl_export.effects import HAZE_FILE, WATER_FILE
from rtc_terrain.terrain_model import reference as ref
from rtc_terrain.terrain_model.colour import srgb_to_linear
from rtc_terrain.terrain_model.effects import (SKY_MEAN_RADIANCE, SKY_SUN_IRRADIANCE, plan_effects,
                                               sky_background_strength, water_level_m)
from rtc_terrain.terrain_model.errors import SceneValidationError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import BumpParams, Conditions, Layer, NoiseParams
from rtc_terrain.terrain_model.plan import height_to_metres, plan_scene
from rtc_terrain.terrain_model.scene import (CameraSpec, ImageSpec, Scene, TerrainSpec,
                                             validate_scene)
from rtc_terrain.terrain_model.scene_io import dumps_scene, loads_scene
from rtc_terrain.terrain_model.terrain import plan_for

_F32 = np.float32


def ramp_map(rows=33, cols=33, cell=2.0, relief=20.0) -> Heightmap:
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    h = (relief * (c / (cols - 1)) + 3.0 + 0.0 * r).astype(np.float32)
    return Heightmap(h, cell, "ramp", "generated")


def beach_tree(unit="above_water", lo=-0.5, hi=1.5, cross=0.5, noise=True) -> Layer:
    base = Layer("Grass", colours=[(0.2, 0.4, 0.1)] * 4, bump=BumpParams(enabled=False),
                 noise_seed=1)
    sand = Layer("Beach", colours=[(0.8, 0.7, 0.5)] * 2 + [(0.7, 0.6, 0.4)] * 2,
                 colour_noise=NoiseParams(0.3, 0.7, 2, 0.5), bump=BumpParams(enabled=False),
                 conditions=Conditions(height_unit=unit, use_min_height=True, min_height=lo,
                                       use_max_height=True, max_height=hi, crossover_height=cross,
                                       use_crossover_noise=noise,
                                       crossover_noise=NoiseParams(0.8, 0.3, 2, 0.5)),
                 noise_seed=2)
    base.children.append(sand)
    return base


def scene_with(root=None, **effects) -> Scene:
    s = Scene(name="fx", root=root or beach_tree(),
              terrain=TerrainSpec(path="unused.r16"),
              camera=CameraSpec(x_m=0.0, y_m=-40.0, height_above_terrain_m=8.0, pitch_deg=-15.0),
              image=ImageSpec(width=64, height=48, samples=4, denoise=False))
    for section, values in effects.items():
        target = getattr(s.effects, section)
        for k, v in values.items():
            setattr(target, k, v)
    return s


# --------------------------------------------------------------------------
# The model: fields, validation, files
# --------------------------------------------------------------------------

@pytest.mark.parametrize("section,field,value,message", [
    ("sky", "kind", "nishita", "effects.sky.kind: 'nishita' must be one of"),
    ("sky", "strength", -1.0, "effects.sky.strength: -1.0 must be ≥ 0"),
    ("haze", "method", "fog", "effects.haze.method: 'fog' must be one of"),
    ("haze", "density", -0.1, "effects.haze.density"),
    ("water", "level_unit", "above_water", "effects.water.level_unit: 'above_water' must be one of"),
    ("water", "roughness", 1.5, "effects.water.roughness: 1.5 is outside 0..1"),
    ("water", "wave_frequency", 0.0, "effects.water.wave_frequency: 0.0 must be > 0"),
    ("water", "colour", (0.1, 2.0, 0.1), "effects.water.colour[1]"),
])
def test_bad_effect_fields_are_named(section, field, value, message):
    s = scene_with(**{section: {field: value}})
    with pytest.raises(SceneValidationError) as exc:
        validate_scene(s)
    assert message in str(exc.value)


def test_effects_are_off_by_default_and_round_trip_through_toml():
    s = Scene()
    e = s.effects
    assert (e.sky.kind, e.haze.enabled, e.water.enabled) == ("colour", False, False)
    s = scene_with(sky={"kind": "physical", "strength": 0.8},
                   haze={"enabled": True, "density": 0.002, "method": "volume",
                         "colour": (0.7, 0.75, 0.8)},
                   water={"enabled": True, "level": 0.25, "level_unit": "ratio",
                          "colour": (0.1, 0.2, 0.3), "roughness": 0.1, "wave_size_m": 0.02,
                          "wave_frequency": 1.5})
    back = loads_scene(dumps_scene(s))
    assert back.effects == s.effects
    assert back.root.children[0].conditions.height_unit == "above_water"


def test_above_water_is_a_height_unit_but_not_a_level_unit():
    validate_scene(scene_with())                       # a layer above water: fine
    assert height_to_metres(1.5, "above_water", 20.0, 4.0) == 5.5
    assert height_to_metres(0.5, "ratio", 20.0, 4.0) == 10.0
    assert height_to_metres(3.0, "metres", 20.0, 4.0) == 3.0


def test_water_level_in_metres_or_ratio():
    s = scene_with(water={"level": 0.25, "level_unit": "ratio"})
    assert water_level_m(s, 20.0) == 5.0
    s.effects.water.level_unit = "metres"
    assert water_level_m(s, 20.0) == 0.25


# --------------------------------------------------------------------------
# Heights relative to the water level: the plan shifts band edges, nothing else
# --------------------------------------------------------------------------

def _terms(plan):
    return [(t.kind, float(t.lower), float(t.upper)) for lp in plan.layers for t in lp.mask_terms]


@pytest.mark.parametrize("level", [0.0, 4.0, 7.25])
def test_above_water_limits_are_metres_shifted_by_the_level(level):
    above = plan_scene(beach_tree("above_water"), 20.0, water_level_m=level)
    metres = plan_scene(beach_tree("metres", lo=-0.5 + level, hi=1.5 + level), 20.0)
    assert _terms(above) == _terms(metres)
    assert above.water_level_m == level
    lo, hi = above.layers[1].mask_terms
    assert (float(lo.lower), float(lo.upper)) == (_F32(level - 0.5), _F32(level - 0.5 + 0.5))
    # everything but the band edges is the same plan
    a, m = above.layers[1], metres.layers[1]
    assert a.crossover.frequencies.tolist() == m.crossover.frequencies.tolist()
    np.testing.assert_array_equal(a.colours_linear, m.colours_linear)


def test_other_units_ignore_the_water_level():
    for unit in ("metres", "ratio"):
        assert _terms(plan_scene(beach_tree(unit), 20.0, water_level_m=6.0)) == \
            _terms(plan_scene(beach_tree(unit), 20.0))


def test_plan_for_uses_the_scenes_water_level_and_warns_when_the_water_is_off():
    hm = ramp_map()
    s = scene_with(water={"enabled": True, "level": 0.25, "level_unit": "ratio"})
    plan = plan_for(s, hm)
    assert plan.water_level_m == pytest.approx(0.25 * hm.range_m)
    assert not [w for w in plan.warnings if "water" in w]
    s.effects.water.enabled = False
    plan = plan_for(s, hm)
    assert plan.water_level_m == pytest.approx(0.25 * hm.range_m)       # still the level
    assert [w for w in plan.warnings if "'Beach'" in w and "effects.water is off" in w]


def test_reference_masks_follow_the_water_level():
    hm = ramp_map()
    pts, nrm = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    heights = pts[..., 2]
    slopes = ref.slope_degrees(nrm)
    for level in (2.0, 9.0):
        above = plan_scene(beach_tree("above_water", noise=False), hm.range_m, water_level_m=level)
        metres = plan_scene(beach_tree("metres", lo=-0.5 + level, hi=1.5 + level, noise=False),
                            hm.range_m)
        m_above = ref.layer_mask(above.layers[1], pts, heights, slopes)
        np.testing.assert_array_equal(m_above, ref.layer_mask(metres.layers[1], pts, heights, slopes))
        # fully in the band between level − 0.5 + 0.5 and level + 1.5 − 0.5; out of it elsewhere
        inside = (heights >= level) & (heights <= level + 1.0)
        outside = (heights <= level - 0.5) | (heights >= level + 1.5)
        assert inside.any() and outside.any()
        assert np.all(m_above[inside] == 1.0) and np.all(m_above[outside] == 0.0)


# --------------------------------------------------------------------------
# The effects plan
# --------------------------------------------------------------------------

def test_effects_plan_is_empty_when_nothing_is_asked_for():
    fx = plan_effects(scene_with(), ramp_map())
    assert (fx.sky, fx.haze, fx.water) == (None, None, None) and not fx.any
    assert not fx.world_lights
    # density 0 is no haze either
    fx = plan_effects(scene_with(haze={"enabled": True, "density": 0.0}), ramp_map())
    assert fx.haze is None


def test_sky_strength_balances_the_sky_against_the_lamp():
    s = scene_with(sky={"kind": "physical", "strength": 1.0})
    s.sun.elevation_deg, s.sun.strength = 30.0, 4.5
    fx = plan_effects(s, ramp_map())
    assert fx.world_lights
    table = dict(SKY_SUN_IRRADIANCE)
    assert fx.sky.strength == pytest.approx(4.5 / table[30.0])
    np.testing.assert_allclose(fx.sky.mean_radiance, np.array(dict(SKY_MEAN_RADIANCE)[30.0])
                               * fx.sky.strength)
    # interpolated between the measured elevations, clamped at the ends
    assert sky_background_strength(2.0, 4.5, 25.0) == pytest.approx(
        2.0 * 4.5 / (0.5 * (table[20.0] + table[30.0])))
    assert sky_background_strength(1.0, 1.0, -10.0) == pytest.approx(1.0 / table[2.0])
    assert sky_background_strength(1.0, 1.0, 95.0) == pytest.approx(1.0 / table[90.0])


def test_haze_radiance_is_the_single_scattering_limit():
    s = scene_with(haze={"enabled": True, "density": 0.003, "colour": (0.8, 0.8, 0.9)})
    s.sun.strength, s.sun.colour = 4.0, (1.0, 1.0, 1.0)
    s.ambient.colour, s.ambient.strength = (0.5, 0.6, 0.8), 0.4
    hm = ramp_map()
    h = plan_effects(s, hm).haze
    albedo = srgb_to_linear((0.8, 0.8, 0.9))
    ambient = srgb_to_linear((0.5, 0.6, 0.8)) * 0.4
    np.testing.assert_allclose(h.radiance, albedo * (4.0 / (4 * math.pi) + ambient))
    np.testing.assert_allclose(h.ambient_inscatter, albedo * ambient)
    # the box holds the terrain and the camera
    ex, ey = hm.extent_m
    assert h.box_min[0] < -ex / 2 and h.box_max[0] > ex / 2
    assert h.box_min[1] < min(-ey / 2, s.camera.y_m) and h.box_max[2] > hm.range_m
    # with a physical sky the sky lights the volume itself: no ambient in-scatter
    s.effects.sky.kind = "physical"
    h = plan_effects(s, hm).haze
    assert not np.any(h.ambient_inscatter)


# --------------------------------------------------------------------------
# RSL / RIB
# --------------------------------------------------------------------------

def _export(tmp_path, scene, name="out"):
    files = export_scene(scene, tmp_path / name, heightmap=ramp_map(), noise="procedural")
    return files, rp.parse_rib_file(tmp_path / name / "terrain.rib").picture()


def test_export_without_effects_has_no_effect_files_or_requests(tmp_path):
    files, doc = _export(tmp_path, scene_with())
    assert [f.name for f in files] == list(EXPORT_FILES)
    assert not doc.find("Atmosphere") and not doc.find("Polygon") and not doc.find("PointsPolygons")
    assert [r.args[0] for r in doc.find("Surface")] == ["terrain_shader"]


def test_haze_is_an_atmosphere_shader_computing_the_depth_blend(tmp_path):
    s = scene_with(haze={"enabled": True, "density": 0.004})
    files, doc = _export(tmp_path, s)
    assert [f.name for f in files] == list(EXPORT_FILES[:-1]) + [HAZE_FILE, "terrain.rib"]
    checked = rp.check_shader_file(tmp_path / "out" / HAZE_FILE)
    assert checked.shader.kind == "volume" and checked.shader.name == "rtc_haze"
    h = plan_effects(s, ramp_map()).haze
    atm = doc.one("Atmosphere")
    assert atm.args == ["rtc_haze"]
    assert atm.param("density")[0] == pytest.approx(0.004)
    np.testing.assert_allclose(atm.param("haze"), h.radiance, rtol=1e-6)
    # bound before the terrain's attribute block, so every surface gets it
    names = [r.name for r in doc.requests]
    assert names.index("Atmosphere") < names.index("PatchMesh")
    # run it: Ci = mix(haze, Ci, T), Oi = mix(1, Oi, T) with T = exp(−density·|I|)
    ev = rp.Evaluator(checked, noise=lambda p: np.full(p.shape[:-1], 0.5, _F32))
    dist = np.array([0.0, 100.0, 400.0, 5000.0], _F32)
    I = np.stack([np.zeros(4, _F32), dist, np.zeros(4, _F32)], -1)
    ci0 = np.tile(np.array([0.1, 0.2, 0.3], _F32), (4, 1))
    ev.globals = {"P": rp._t(I), "I": rp._t(I), "N": rp._t(I), "Ci": rp._t(ci0),
                  "Oi": rp._t(np.ones((4, 3), _F32)), "PI": rp._f(np.pi)}
    env = [{name: rp._t(p.value) if p.type == "color" else rp._f(p.value)
            for name, p in checked.parameters.items()}]
    ev.exec_block(checked.shader.body, env)
    t = np.exp(-0.004 * dist.astype(np.float64))[:, None]
    np.testing.assert_allclose(ev.globals["Ci"].data, h.radiance + t * (ci0 - h.radiance),
                               rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(ev.globals["Oi"].data, np.ones((4, 3)), rtol=1e-6)


def test_water_is_a_polygon_at_the_level_with_its_own_surface(tmp_path):
    s = scene_with(water={"enabled": True, "level": 0.25, "level_unit": "ratio"})
    files, doc = _export(tmp_path, s)
    assert [f.name for f in files][-2:] == [WATER_FILE, "terrain.rib"]
    checked = rp.check_shader_file(tmp_path / "out" / WATER_FILE)
    assert checked.shader.kind == "surface" and checked.shader.name == "rtc_water"
    assert {"water", "sky", "roughness", "wave_size", "wave_frequency"} <= set(checked.parameters)
    hm = ramp_map()
    poly = doc.one("PointsPolygons")        # the grid of quads the camera can see
    p = np.asarray(poly.param("P")).reshape(-1, 3)
    ex, ey = hm.extent_m
    np.testing.assert_allclose(p[:, 2], 0.25 * hm.range_m)
    assert np.all(np.abs(p[:, 0]) <= ex / 2 + 1e-3) and np.all(np.abs(p[:, 1]) <= ey / 2 + 1e-3)
    assert np.abs(p[:, 0]).max() == pytest.approx(ex / 2)      # it reaches the map's edge
    assert set(np.atleast_1d(poly.args[0]).astype(int)) == {4}
    assert [r.args[0] for r in doc.find("Surface")] == ["terrain_shader", "rtc_water"]
    assert not doc.find("Atmosphere")


def test_physical_sky_becomes_the_ambient_light(tmp_path):
    s = scene_with(sky={"kind": "physical"})
    _, doc = _export(tmp_path, s)
    amb = [r for r in doc.find("LightSource") if r.args[0] == "ambientlight"][0]
    sky = plan_effects(s, ramp_map()).sky
    np.testing.assert_allclose(amb.param("intensity")[0] * np.asarray(amb.param("lightcolor")),
                               sky.mean_radiance, rtol=1e-6)
    assert not doc.find("Atmosphere") and not doc.find("Polygon")


def test_rsl_band_edges_follow_the_water_level(tmp_path):
    level = 0.25 * ramp_map().range_m
    above = scene_with(water={"enabled": True, "level": 0.25, "level_unit": "ratio"})
    metres = scene_with(root=beach_tree("metres", lo=-0.5 + level, hi=1.5 + level),
                        water={"enabled": True, "level": 0.25, "level_unit": "ratio"})
    _export(tmp_path, above, "above")
    _export(tmp_path, metres, "metres")
    for name in ("setting.h", "resolve_function.h", "terrain_shader.sl"):
        a = (tmp_path / "above" / name).read_text()
        m = (tmp_path / "metres" / name).read_text()
        assert a == m, name
    text = (tmp_path / "above" / "setting.h").read_text()
    edges = [float(v) for v in re.findall(r"#define L1_MIN_HEIGHT_\w+ (\S+)", text)]
    assert _F32(level - 0.5) in [_F32(e) for e in edges]
