"""Effects in Cycles: an effect that is off leaves no node, object, world volume or bounce;
one that is on is built as reviewed (snapshots) and renders as it should (tiny renders:
the sky's sun where the lamp's light comes from, the haze blend's transmittance, the
water's reflection of the sky).

Snapshots are tests/snapshots/effects_*.json; regenerate with ``RTC_UPDATE_SNAPSHOTS=1``
and review the diff.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

from rtc_terrain.node_groups import build as B  # noqa: E402
from rtc_terrain.node_groups import effects as FX  # noqa: E402
from node_snapshot import check_snapshot, snapshot_material, snapshot_tree  # noqa: E402
from rtc_terrain.node_groups.material import build_terrain_material  # noqa: E402
from rtc_terrain.terrain_model.effects import plan_effects  # noqa: E402
from rtc_terrain.terrain_model.layers import BumpParams, Conditions, Layer, NoiseParams  # noqa: E402
from rtc_terrain.terrain_model.plan import plan_scene  # noqa: E402
from rtc_terrain.terrain_model.scene import (CameraSpec, GeneratorSpec, ImageSpec, Scene,  # noqa: E402
                                             SunSpec, TerrainSpec)
from rtc_terrain.terrain_model.terrain import sun_direction  # noqa: E402

_KINDS = ("objects", "meshes", "materials", "node_groups", "lights", "cameras", "images",
          "worlds", "textures")


pytestmark = pytest.mark.usefixtures("empty_blend")


def small_root() -> Layer:
    base = Layer("Soil", colours=[(0.35, 0.3, 0.2), (0.4, 0.32, 0.22)] * 2,
                 colour_noise=NoiseParams(0.2, 0.7, 2, 0.5),
                 bump=BumpParams(True, NoiseParams(0.4, 0.7, 2, 0.5), size_m=0.2), noise_seed=1)
    sand = Layer("Beach", colours=[(0.8, 0.72, 0.5)] * 4, bump=BumpParams(enabled=False),
                 conditions=Conditions(height_unit="above_water", use_min_height=True,
                                       min_height=-0.5, use_max_height=True, max_height=1.0,
                                       crossover_height=0.5),
                 noise_seed=2)
    base.children.append(sand)
    return base


def fx_scene(**effects) -> Scene:
    s = Scene(name="fx", root=small_root(),
              terrain=TerrainSpec(generator=GeneratorSpec(kind="perlin", width=17, height=17, seed=2,
                                                          relief_m=10.0),
                                  cell_size_m=2.0, subdivision_viewport=0, subdivision_render=0),
              camera=CameraSpec(x_m=0.0, y_m=-20.0, height_above_terrain_m=6.0, pitch_deg=-20.0),
              image=ImageSpec(width=32, height=24, samples=2, denoise=False))
    for section, values in effects.items():
        for k, v in values.items():
            setattr(getattr(s.effects, section), k, v)
    return s


ALL = dict(sky={"kind": "physical"}, haze={"enabled": True, "density": 0.01},
           water={"enabled": True, "level": 0.3, "level_unit": "ratio"})


def _inventory():
    return {k: sorted(i.name for i in getattr(bpy.data, k)) for k in _KINDS}


def _node_names(tree):
    return {n.name for n in tree.nodes}


def _bounces():
    c = bpy.context.scene.cycles
    return (c.max_bounces, c.diffuse_bounces, c.glossy_bounces, c.transmission_bounces,
            c.volume_bounces, c.transparent_max_bounces)


# --------------------------------------------------------------------------
# Absence: an effect that is off leaves nothing
# --------------------------------------------------------------------------

def test_no_effects_no_nodes_no_objects_no_bounces():
    res = B.build_scene(fx_scene())
    assert res.water is None and res.haze is None and not res.effects.any
    assert _node_names(res.world.node_tree) == {"RTC Background", "RTC World Output"}
    out = res.world.node_tree.nodes["RTC World Output"]
    assert not out.inputs["Volume"].is_linked
    assert res.world.cycles_visibility.diffuse is False and res.world.cycles_visibility.glossy is False
    assert res.world.cycles.sampling_method == "NONE"
    assert not [n for n in res.material.node_tree.nodes if "Haze" in n.name]
    assert [n for n in res.material.node_tree.nodes if n.name.endswith("Ambient Emission")]
    assert _inventory()["objects"] == ["RTC Camera", "RTC Sun", "RTC Terrain"]
    assert _bounces() == (1, 1, 0, 0, 0, 0)


def test_switched_off_effects_are_byte_for_byte_the_plain_build():
    """Effect settings that are present but off change nothing (snapshot equality)."""
    plain = fx_scene()
    B.build_scene(plain)
    want = (snapshot_material(bpy.data.materials["RTC Terrain"]),
            snapshot_tree(bpy.data.worlds["RTC World"].node_tree), _inventory(), _bounces())
    off = fx_scene(sky={"kind": "colour", "strength": 3.0},
                   haze={"enabled": False, "density": 0.05, "method": "volume"},
                   water={"enabled": False, "level": 0.3, "level_unit": "ratio"})
    # the beach band still follows the (invisible) level: compare with the same level
    plain.effects.water.level, plain.effects.water.level_unit = 0.3, "ratio"
    B.build_scene(plain)
    want = (snapshot_material(bpy.data.materials["RTC Terrain"]),) + want[1:]
    res = B.build_scene(off)
    got = (snapshot_material(res.material), snapshot_tree(res.world.node_tree), _inventory(),
           _bounces())
    assert got == want
    assert [w for w in res.warnings if "effects.water is off" in w]


def test_turning_effects_off_again_removes_what_they_built():
    B.build_scene(fx_scene())
    plain = _inventory()
    B.build_scene(fx_scene(**ALL))
    assert "RTC Water" in _inventory()["objects"]
    B.build_scene(fx_scene(haze={"enabled": True, "method": "volume"}))
    assert "RTC Haze" in _inventory()["objects"] and "RTC Water" not in _inventory()["objects"]
    res = B.build_scene(fx_scene())
    assert _inventory() == plain
    assert _node_names(res.world.node_tree) == {"RTC Background", "RTC World Output"}
    assert _bounces() == (1, 1, 0, 0, 0, 0)


# --------------------------------------------------------------------------
# Presence: each effect builds what it needs
# --------------------------------------------------------------------------

def test_physical_sky_lights_the_terrain_instead_of_the_ambient_term():
    res = B.build_scene(fx_scene(sky={"kind": "physical"}))
    nodes = res.world.node_tree.nodes
    sky = nodes["RTC Sky"]
    assert sky.sky_type in ("MULTIPLE_SCATTERING", "NISHITA")
    assert sky.sun_disc is False
    assert nodes["RTC Background"].inputs["Color"].links[0].from_node == sky
    assert nodes["RTC Background"].inputs["Strength"].default_value == pytest.approx(
        res.effects.sky.strength)
    toward = res.sun.matrix_world.to_3x3() @ Vector((0, 0, 1))
    el, rot = FX.sky_sun_angles(toward)
    assert (sky.sun_elevation, sky.sun_rotation) == pytest.approx((el, rot), abs=1e-6)
    assert math.degrees(rot) == pytest.approx(res_scene_azimuth(), abs=1e-4)
    vis = res.world.cycles_visibility
    assert (vis.camera, vis.diffuse, vis.glossy, vis.scatter) == (True, True, True, True)
    assert res.world.cycles.sampling_method == "MANUAL"
    assert not [n for n in res.material.node_tree.nodes if n.name.endswith("Ambient Emission")]
    assert not nodes["RTC World Output"].inputs["Volume"].is_linked
    assert _bounces() == (1, 1, 0, 0, 0, 0)


def res_scene_azimuth():
    return fx_scene().sun.azimuth_deg % 360.0


def test_sky_follows_a_rotated_terrain():
    spec = fx_scene(sky={"kind": "physical"})
    res = B.build_scene(spec)
    res.terrain.rotation_euler = (0.0, 0.0, math.radians(30.0))   # turned 30° anticlockwise
    bpy.context.view_layer.update()
    res = B.build_scene(spec)
    sky = res.world.node_tree.nodes["RTC Sky"]
    assert math.degrees(sky.sun_rotation) == pytest.approx((spec.sun.azimuth_deg - 30.0) % 360,
                                                           abs=1e-4)


def test_depth_haze_in_the_materials_and_below_the_horizon():
    res = B.build_scene(fx_scene(haze={"enabled": True, "density": 0.01},
                                 water={"enabled": True, "level": 2.0}))
    h = res.effects.haze
    for mat in (res.material, bpy.data.materials["RTC Water"]):
        names = _node_names(mat.node_tree)
        assert set(FX.HAZE_NODES) <= names, mat.name
        out = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"
               and n.is_active_output][0]
        assert out.inputs["Surface"].links[0].from_node.name == "RTC Haze Mix"
        em = mat.node_tree.nodes["RTC Haze Emission"]
        np.testing.assert_allclose(tuple(em.inputs["Color"].default_value)[:3], h.radiance,
                                   rtol=1e-6)
        assert mat.node_tree.nodes["RTC Haze Optical Depth"].inputs[1].default_value == \
            pytest.approx(-0.01)
    assert set(FX.HORIZON_NODES) <= _node_names(res.world.node_tree)
    assert res.haze is None and "RTC Haze" not in bpy.data.objects
    assert _bounces()[4] == 0


def test_volume_haze_is_a_box_not_a_world_volume():
    res = B.build_scene(fx_scene(haze={"enabled": True, "density": 0.01, "method": "volume"}))
    assert res.haze is not None and res.haze.name == "RTC Haze"
    assert not [n for n in res.material.node_tree.nodes if n.name in FX.HAZE_NODES]
    assert not res.world.node_tree.nodes["RTC World Output"].inputs["Volume"].is_linked
    vol = bpy.data.materials["RTC Haze"].node_tree.nodes["RTC Haze Volume"]
    assert vol.inputs["Density"].default_value == pytest.approx(0.01)
    assert vol.inputs["Emission Strength"].default_value == pytest.approx(0.01)   # colour sky
    corners = [res.haze.matrix_world @ Vector(v.co) for v in res.haze.data.vertices]
    cam = res.camera.matrix_world.to_translation()
    lo = Vector([min(c[k] for c in corners) for k in range(3)])
    hi = Vector([max(c[k] for c in corners) for k in range(3)])
    assert all(lo[k] < cam[k] < hi[k] for k in range(3))
    assert _bounces() == (1, 1, 0, 0, 0, 0)        # single scattering: no volume bounce


def test_water_plane_material_and_one_glossy_bounce():
    res = B.build_scene(fx_scene(water={"enabled": True, "level": 0.3, "level_unit": "ratio"}))
    w = res.water
    assert w is not None and w.name == "RTC Water" and w["rtc_generated"]
    zs = {round((w.matrix_world @ v.co).z, 5) for v in w.data.vertices}
    assert zs == {round(0.3 * res.heightmap.range_m, 5)}
    ex, ey = res.heightmap.extent_m
    xs = sorted({round((w.matrix_world @ v.co).x, 5) for v in w.data.vertices})
    assert xs == [round(-ex / 2, 5), round(ex / 2, 5)]
    mat = w.data.materials[0]
    bsdf = mat.node_tree.nodes["RTC Water BSDF"]
    assert bsdf.inputs["IOR"].default_value == pytest.approx(1.333)
    assert bsdf.inputs["Normal"].links[0].from_node.name == "RTC Water Bump"
    assert _bounces() == (1, 1, 1, 0, 0, 0)
    assert res.world.cycles_visibility.glossy is True
    assert res.world.cycles_visibility.diffuse is False    # colour sky: still lights nothing
    # the beach band is placed from the level: its band edges are the level's
    lo = res.plan.layers[1].mask_terms[0]
    assert float(lo.lower) == pytest.approx(0.3 * res.heightmap.range_m - 0.5, abs=1e-5)


def test_flat_water_has_no_wave_nodes():
    res = B.build_scene(fx_scene(water={"enabled": True, "level": 1.0, "wave_size_m": 0.0}))
    names = _node_names(res.water.data.materials[0].node_tree)
    assert names == {"RTC Water BSDF", "RTC Water Output"}


def test_rebuild_with_effects_is_idempotent():
    spec = fx_scene(**ALL)
    B.build_scene(spec)
    first = _inventory()
    snaps = (snapshot_material(bpy.data.materials["RTC Terrain"]),
             snapshot_material(bpy.data.materials["RTC Water"]))
    B.build_scene(spec)
    assert _inventory() == first
    assert (snapshot_material(bpy.data.materials["RTC Terrain"]),
            snapshot_material(bpy.data.materials["RTC Water"])) == snaps
    assert not [n for names in first.values() for n in names if ".0" in n]


# --------------------------------------------------------------------------
# Reviewed snapshots of what the effects add
# --------------------------------------------------------------------------

def test_snapshot_effects_world_physical_sky_with_haze():
    res = B.build_scene(fx_scene(sky={"kind": "physical"}, haze={"enabled": True, "density": 0.01}))
    check_snapshot("effects_world_sky_haze", snapshot_tree(res.world.node_tree))


def test_snapshot_effects_terrain_material_with_depth_haze():
    plan = plan_scene(small_root(), 10.0, water_level_m=3.0)
    mat = build_terrain_material(plan, ambient_rgb=(0.1, 0.11, 0.13))
    s = fx_scene(haze={"enabled": True, "density": 0.002})
    from rtc_terrain.terrain_model.heightmap import Heightmap
    hm = Heightmap(np.zeros((9, 9), np.float32), 1.0, "flat", "generated")
    assert FX.add_haze_blend(mat, plan_effects(s, hm).haze)
    assert FX.add_haze_blend(mat, plan_effects(s, hm).haze)      # idempotent
    check_snapshot("effects_terrain_haze", snapshot_material(mat))


def test_snapshot_effects_water_material():
    res = B.build_scene(fx_scene(water={"enabled": True, "level": 2.0}))
    check_snapshot("effects_water", snapshot_material(res.water.data.materials[0]))


# --------------------------------------------------------------------------
# Tiny renders
# --------------------------------------------------------------------------

def _render_exr(path, res=(8, 8), samples=1):
    import OpenImageIO as oiio

    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y = res
    sc.cycles.samples = samples
    sc.cycles.use_denoising = False
    sc.cycles.use_adaptive_sampling = False
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]


def _aim(cam, azimuth_deg, elevation_deg, fov_deg=6.0):
    cam.data.lens_unit = "FOV"
    cam.data.angle = math.radians(fov_deg)
    cam.rotation_euler = (math.radians(90.0 + elevation_deg), 0.0, math.radians(-azimuth_deg))


def test_render_the_sky_is_brightest_where_the_lamp_light_comes_from(tmp_path):
    spec = fx_scene(sky={"kind": "physical"})
    spec.sun = SunSpec(azimuth_deg=110.0, elevation_deg=20.0, strength=4.0)
    res = B.build_scene(spec)
    res.terrain.hide_render = True
    cam = res.camera
    toward = res.sun.matrix_world.to_3x3() @ Vector((0, 0, 1))
    np.testing.assert_allclose(tuple(toward), sun_direction(110.0, 20.0), atol=1e-6)
    lum = {}
    for label, az in (("sun", 110.0), ("mirrored", 250.0), ("opposite", 290.0)):
        _aim(cam, az, 20.0)
        px = _render_exr(tmp_path / f"{label}.exr")
        lum[label] = float(px.mean())
    assert lum["sun"] > 2.0 * lum["mirrored"] and lum["sun"] > 2.0 * lum["opposite"], lum


def _flat_scene(**effects):
    s = fx_scene(**effects)
    s.root = Layer("Grey", colours=[(0.5, 0.5, 0.5)] * 4, bump=BumpParams(enabled=False), ka=0.0)
    s.terrain = TerrainSpec(generator=GeneratorSpec(kind="perlin", width=9, height=9, seed=1,
                                                    relief_m=0.0),
                            cell_size_m=50.0, subdivision_viewport=0, subdivision_render=0)
    s.camera = CameraSpec(x_m=0.0, y_m=0.0, height_above_terrain_m=20.0, pitch_deg=-90.0,
                          fov_deg=5.0)
    s.sun = SunSpec(azimuth_deg=0.0, elevation_deg=90.0, strength=3.0, angle_deg=0.0,
                    colour=(1.0, 1.0, 1.0))
    return s


def test_render_depth_haze_has_the_transmittance_of_its_distance(tmp_path):
    B.build_scene(_flat_scene())
    plain = _render_exr(tmp_path / "plain.exr", samples=2)
    density = math.log(2.0) / 20.0                    # T = 1/2 over the camera's 20 m
    res = B.build_scene(_flat_scene(haze={"enabled": True, "density": density}))
    hazy = _render_exr(tmp_path / "hazy.exr", samples=2)
    L = res.effects.haze.radiance
    centre = (slice(3, 5), slice(3, 5))
    want = 0.5 * plain[centre].reshape(-1, 3).mean(0) + 0.5 * np.asarray(L)
    np.testing.assert_allclose(hazy[centre].reshape(-1, 3).mean(0), want, rtol=0.01)


def test_render_water_reflects_the_sky(tmp_path):
    spec = _flat_scene(water={"enabled": True, "level": 1.0, "wave_size_m": 0.0,
                              "roughness": 0.0})
    spec.camera = CameraSpec(x_m=0.0, y_m=-150.0, height_above_terrain_m=10.0, pitch_deg=-8.0,
                             fov_deg=4.0)
    spec.ambient.strength = 1.0
    res = B.build_scene(spec)
    on = _render_exr(tmp_path / "on.exr", samples=2)
    res.world.cycles_visibility.glossy = False
    off = _render_exr(tmp_path / "off.exr", samples=2)
    sky = np.asarray(res.world.node_tree.nodes["RTC Background"].inputs["Color"].default_value)[:3]
    # grazing view (8°): Fresnel reflects a good part of the sky
    assert float(on.mean()) > float(off.mean()) + 0.1 * float(sky.mean()), (on.mean(), off.mean())
