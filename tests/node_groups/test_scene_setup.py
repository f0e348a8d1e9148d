"""Camera, sun, world, render settings (node_groups/scene_setup.py) and the whole build
(node_groups/build.py): projection, directions, visibility, light paths,
idempotence, and failed builds that leave nothing behind."""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Euler, Matrix, Vector  # noqa: E402

from rtc_terrain.node_groups import build as B  # noqa: E402
from rtc_terrain.node_groups.mesh import build_terrain_object  # noqa: E402
from rtc_terrain.node_groups.scene_setup import (setup_camera, setup_render,  # noqa: E402
                                                 setup_sun, setup_world)
from rtc_terrain.terrain_model.colour import srgb_to_linear  # noqa: E402
from rtc_terrain.terrain_model.errors import RTCError, SceneValidationError  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.scene import (CameraSpec, GeneratorSpec, ImageSpec,  # noqa: E402
                                             Scene, SunSpec, TerrainSpec)
from rtc_terrain.terrain_model.terrain import sun_direction, terrain_height_at  # noqa: E402


pytestmark = pytest.mark.usefixtures("empty_blend")


def _scene(**kw):
    terrain = kw.pop("terrain", None) or TerrainSpec(
        generator=GeneratorSpec(kind="perlin", width=17, height=17, seed=2, relief_m=10.0),
        cell_size_m=2.0, subdivision_viewport=0, subdivision_render=1)
    return Scene(name="test", terrain=terrain,
                 image=kw.pop("image", ImageSpec(width=64, height=48, samples=4, denoise=False)),
                 **kw)


def _flat(rows=65, cols=65, cell=1.0):
    return Heightmap(np.zeros((rows, cols), np.float32), cell, "flat", "generated")


def _ramp(rows=41, cols=41, cell=1.0):
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    return Heightmap((0.3 * c + 0.1 * r + 50).astype(np.float32), cell, "ramp", "generated")


def _project(cam, point):
    v = world_to_camera_view(bpy.context.scene, cam, Vector(point))
    return float(v.x), float(v.y), float(v.z)


# ---------------------------------------------------------------------------
# camera
# ---------------------------------------------------------------------------

def test_camera_position_and_lens():
    hm = _ramp()
    spec = _scene(camera=CameraSpec(x_m=3.0, y_m=-7.5, height_above_terrain_m=12.0,
                                    heading_deg=0.0, pitch_deg=-20.0, fov_deg=50.0))
    cam = setup_camera(spec, hm)
    z = terrain_height_at(hm, 3.0, -7.5) + 12.0
    assert tuple(cam.matrix_world.to_translation()) == pytest.approx((3.0, -7.5, z), abs=1e-5)
    assert cam.data.sensor_fit == "HORIZONTAL"
    assert math.degrees(cam.data.angle) == pytest.approx(50.0, abs=1e-4)
    assert bpy.context.scene.camera == cam
    ex, ey = hm.extent_m
    far = max(math.dist(cam.matrix_world.to_translation(), (sx * ex / 2, sy * ey / 2, zz))
              for sx in (-1, 1) for sy in (-1, 1) for zz in (0, hm.range_m))
    assert cam.data.clip_end > far


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0, 37.0])
def test_camera_heading_projection(heading):
    hm = _flat()
    spec = _scene(camera=CameraSpec(x_m=0.0, y_m=0.0, height_above_terrain_m=10.0,
                                    heading_deg=heading, pitch_deg=0.0, fov_deg=60.0))
    setup_render(spec)
    cam = setup_camera(spec, hm)
    h = math.radians(heading)
    fwd = Vector((math.sin(h), math.cos(h), 0.0))          # compass: 0 north, 90 east
    right = Vector((math.cos(h), -math.sin(h), 0.0))
    eye = cam.matrix_world.to_translation()
    x, y, depth = _project(cam, eye + 50 * fwd)
    assert (x, y) == pytest.approx((0.5, 0.5), abs=1e-6) and depth > 0
    x, y, _ = _project(cam, eye + 50 * fwd + 5 * right)
    assert x > 0.5 and y == pytest.approx(0.5, abs=1e-6)
    # the horizontal FOV: a point at half the angle to the right is on the right edge
    x, _, _ = _project(cam, eye + 50 * fwd + 50 * math.tan(math.radians(30.0)) * right)
    assert x == pytest.approx(1.0, abs=1e-6)
    x, y, _ = _project(cam, eye + 50 * fwd + Vector((0, 0, 4)))
    assert y > 0.5 and x == pytest.approx(0.5, abs=1e-6)


def test_camera_east_of_centre_for_heading_north():
    hm = _flat()
    spec = _scene(camera=CameraSpec(x_m=0.0, y_m=-20.0, height_above_terrain_m=5.0,
                                    heading_deg=0.0, pitch_deg=-10.0, fov_deg=70.0))
    setup_render(spec)
    cam = setup_camera(spec, hm)
    # a terrain point on the ground ahead, to the east
    x, y, depth = _project(cam, (8.0, -5.0, 0.0))   # 15 m ahead, 18° below the horizon
    assert x > 0.5 and y < 0.5 and depth > 0
    x, _, _ = _project(cam, (-8.0, -5.0, 0.0))
    assert x < 0.5


def test_camera_pitch_straight_down_and_pitch_angle():
    hm = _flat()
    spec = _scene(camera=CameraSpec(x_m=4.0, y_m=2.0, height_above_terrain_m=30.0,
                                    heading_deg=0.0, pitch_deg=-90.0, fov_deg=40.0))
    setup_render(spec)
    cam = setup_camera(spec, hm)
    assert _project(cam, (4.0, 2.0, 0.0))[:2] == pytest.approx((0.5, 0.5), abs=1e-6)
    # heading 0 still means north is "up" in the image when looking straight down
    assert _project(cam, (4.0, 6.0, 0.0))[1] > 0.5
    spec.camera.pitch_deg = -30.0
    cam = setup_camera(spec, hm)
    eye = cam.matrix_world.to_translation()
    d = Vector((0.0, math.cos(math.radians(30)), -math.sin(math.radians(30))))
    assert _project(cam, eye + 40 * d)[:2] == pytest.approx((0.5, 0.5), abs=1e-6)


def test_camera_follows_the_terrain_object():
    hm = _flat(17, 17)
    terrain = build_terrain_object(hm, subdivision_viewport=0)
    terrain.matrix_world = (Matrix.Translation((100.0, -50.0, 7.0))
                            @ Euler((0, 0, math.radians(90)), "XYZ").to_matrix().to_4x4())
    spec = _scene(camera=CameraSpec(x_m=3.0, y_m=0.0, height_above_terrain_m=2.0,
                                    heading_deg=0.0, pitch_deg=0.0, fov_deg=60.0))
    setup_render(spec)
    cam = setup_camera(spec, hm, terrain_object=terrain)
    # terrain-local (3, 0, 2) → world: rotated 90° about z, then moved
    assert tuple(cam.matrix_world.to_translation()) == pytest.approx((100.0, -47.0, 9.0), abs=1e-5)
    # heading 0 = the terrain's north (local +y), which is world −x after the rotation
    eye = cam.matrix_world.to_translation()
    assert _project(cam, eye + Vector((-30.0, 0.0, 0.0)))[:2] == pytest.approx((0.5, 0.5), abs=1e-6)


# ---------------------------------------------------------------------------
# sun and world
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("az,el", [(135.0, 35.0), (0.0, 10.0), (270.0, 60.0), (42.0, 90.0)])
def test_sun_points_from_its_direction(az, el):
    spec = _scene(sun=SunSpec(azimuth_deg=az, elevation_deg=el, strength=3.5, angle_deg=0.53,
                              colour=(1.0, 0.5, 0.25)))
    sun = setup_sun(spec)
    assert sun.type == "LIGHT" and sun.data.type == "SUN"
    travel = (sun.matrix_world.to_3x3() @ Vector((0, 0, -1))).normalized()
    np.testing.assert_allclose(tuple(travel), -sun_direction(az, el), atol=1e-6)
    assert sun.data.energy == pytest.approx(3.5)
    assert sun.data.angle == pytest.approx(math.radians(0.53))
    np.testing.assert_allclose(tuple(sun.data.color), srgb_to_linear((1.0, 0.5, 0.25)), atol=1e-6)


def test_world_background_is_ambient_and_lights_nothing():
    spec = _scene()
    spec.ambient.colour = (0.2, 0.4, 0.8)
    spec.ambient.strength = 0.5
    world = setup_world(spec)
    assert bpy.context.scene.world == world and world.name == "RTC World"
    bg = world.node_tree.nodes["RTC Background"]
    np.testing.assert_allclose(tuple(bg.inputs["Color"].default_value)[:3],
                               srgb_to_linear((0.2, 0.4, 0.8)), atol=1e-6)
    assert bg.inputs["Strength"].default_value == pytest.approx(0.5)
    out = world.node_tree.nodes["RTC World Output"]
    assert out.inputs["Surface"].links[0].from_node == bg
    vis = world.cycles_visibility
    assert vis.camera is True
    assert (vis.diffuse, vis.glossy, vis.transmission, vis.scatter) == (False, False, False, False)
    assert world.cycles.sampling_method == "NONE"


# ---------------------------------------------------------------------------
# render settings
# ---------------------------------------------------------------------------

def test_render_settings_explicit():
    spec = _scene(image=ImageSpec(width=96, height=72, samples=7, seed=11, denoise=True,
                                  adaptive_threshold=0.02))
    warnings = setup_render(spec)
    sc = bpy.context.scene
    c = sc.cycles
    assert sc.render.engine == "CYCLES" and c.device == "CPU"
    assert (sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage) == (96, 72, 100)
    assert c.samples == 7 and c.seed == 11 and not c.use_animated_seed
    assert c.use_adaptive_sampling and c.adaptive_threshold == pytest.approx(0.02)
    if not warnings:
        assert c.use_denoising and c.denoiser == "OPENIMAGEDENOISE"
    assert sc.view_settings.view_transform == "Standard" and sc.view_settings.look == "None"
    assert sc.view_settings.exposure == 0.0 and sc.view_settings.gamma == 1.0
    assert sc.display_settings.display_device == "sRGB"
    assert (c.max_bounces, c.diffuse_bounces, c.glossy_bounces, c.transmission_bounces,
            c.volume_bounces, c.transparent_max_bounces) == (1, 1, 0, 0, 0, 0)
    assert not c.caustics_reflective and not c.caustics_refractive
    f = sc.render.image_settings
    assert (f.file_format, f.color_mode, f.color_depth) == ("PNG", "RGB", "8")
    assert sc.render.dither_intensity == 0.0


def test_render_overrides_and_switches():
    spec = _scene(image=ImageSpec(width=640, height=480, samples=32, adaptive_threshold=0.0,
                                  denoise=False))
    setup_render(spec, samples=3, resolution=(40, 30), diffuse_bounces=0)
    sc = bpy.context.scene
    assert (sc.render.resolution_x, sc.render.resolution_y) == (40, 30)
    assert sc.cycles.samples == 3
    assert not sc.cycles.use_adaptive_sampling and not sc.cycles.use_denoising
    assert (sc.cycles.max_bounces, sc.cycles.diffuse_bounces) == (0, 0)


def test_engine_eevee_uses_the_image_samples_and_cycles_comes_back():
    from rtc_terrain.node_groups.engines import eevee_identifier, use_engine

    ident = eevee_identifier()
    assert ident == ("BLENDER_EEVEE_NEXT" if bpy.app.version < (4, 5) else "BLENDER_EEVEE")
    setup_render(_scene(image=ImageSpec(width=40, height=30, samples=7, engine="eevee",
                                        denoise=False)))
    sc = bpy.context.scene
    assert sc.render.engine == ident and sc.eevee.taa_render_samples == 7
    assert sc.cycles.samples == 7                 # Cycles' settings are kept as well
    use_engine(sc, "cycles")
    assert sc.render.engine == "CYCLES"
    setup_render(_scene(image=ImageSpec(width=40, height=30, samples=7, engine="auto",
                                        denoise=False)))
    assert sc.render.engine == "CYCLES"           # auto without a target: Cycles


# ---------------------------------------------------------------------------
# the whole build
# ---------------------------------------------------------------------------

_KINDS = ("objects", "meshes", "materials", "node_groups", "lights", "cameras", "images",
          "worlds", "textures")


def _inventory():
    return {k: sorted(i.name for i in getattr(bpy.data, k)) for k in _KINDS}


def test_build_scene_result():
    res = B.build_scene(_scene())
    assert res.terrain.name == "RTC Terrain" and res.terrain.type == "MESH"
    assert len(res.terrain.data.vertices) == 17 * 17
    assert res.terrain.data.materials[0] == res.material and res.material.name == "RTC Terrain"
    assert res.camera.name == "RTC Camera" and bpy.context.scene.camera == res.camera
    assert res.sun.name == "RTC Sun" and res.world.name == "RTC World"
    assert res.heightmap.rows == 17 and len(res.plan.layers) == 1
    assert res.decimation_rms_m == 0.0
    assert res.terrain.modifiers["RTC Subdivision"].render_levels == 1
    for thing in (res.terrain, res.material, res.camera, res.sun, res.world):
        assert thing["rtc_generated"]


def test_build_scene_decimation():
    spec = _scene()
    spec.terrain.decimate = 4
    res = B.build_scene(spec)
    assert res.heightmap.rows == 5 and len(res.terrain.data.vertices) == 25
    assert res.decimation_rms_m > 0
    assert res.terrain["rtc_decimate"] == 4
    assert res.terrain["rtc_decimate_rms_m"] == pytest.approx(res.decimation_rms_m)


def test_rebuild_is_idempotent_without_orphans():
    spec = _scene()
    B.build_scene(spec)
    first = _inventory()
    for _ in range(2):
        B.build_scene(spec)
    assert _inventory() == first
    names = [n for names in first.values() for n in names]
    assert not [n for n in names if ".0" in n], names
    assert first["objects"] == ["RTC Camera", "RTC Sun", "RTC Terrain"]
    assert first["meshes"] == ["RTC Terrain"] and first["materials"] == ["RTC Terrain"]
    assert first["cameras"] == ["RTC Camera"] and first["lights"] == ["RTC Sun"]
    assert first["worlds"] == ["RTC World"]
    for kind in ("meshes", "materials", "node_groups", "lights", "cameras", "worlds"):
        for idb in getattr(bpy.data, kind):
            assert idb.users > 0, (kind, idb.name)


def test_rebuild_changed_scene_keeps_one_of_each():
    spec = _scene()
    B.build_scene(spec)
    spec.terrain.generator.width = 9
    spec.camera.heading_deg = 90.0
    spec.sun.elevation_deg = 70.0
    res = B.build_scene(spec, resolution=(32, 24), samples=2)
    inv = _inventory()
    assert inv["objects"] == ["RTC Camera", "RTC Sun", "RTC Terrain"]
    assert inv["meshes"] == ["RTC Terrain"] and inv["materials"] == ["RTC Terrain"]
    assert len(res.terrain.data.vertices) == 9 * 17
    assert bpy.context.scene.render.resolution_x == 32 and bpy.context.scene.cycles.samples == 2


def test_rebuild_with_the_displace_method():
    spec = _scene()
    B.build_scene(spec, method="displace")
    first = _inventory()
    B.build_scene(spec, method="displace")
    assert _inventory() == first
    B.build_scene(spec)        # back to vertices
    inv = _inventory()
    assert inv["images"] == [] and not [g for g in inv["node_groups"] if "Displace" in g]


def _assert_failed_build_leaves_nothing(spec, error=RTCError):
    before = _inventory()
    with pytest.raises(error):
        B.build_scene(spec)
    assert _inventory() == before


def test_missing_heightmap_leaves_nothing(tmp_path):
    spec = _scene(terrain=TerrainSpec(path="does_not_exist.r16"))
    spec.source_dir = str(tmp_path)
    _assert_failed_build_leaves_nothing(spec)
    # also on top of an existing build: that one stays untouched
    good = _scene()
    res = B.build_scene(good)
    nverts = len(res.terrain.data.vertices)
    _assert_failed_build_leaves_nothing(spec)
    assert len(bpy.data.objects["RTC Terrain"].data.vertices) == nverts


def test_invalid_generator_leaves_nothing():
    spec = _scene()
    spec.terrain.generator.params = {"no_such_parameter": 3}
    _assert_failed_build_leaves_nothing(spec)
    spec = _scene()
    spec.terrain.generator.kind = "volcano"
    _assert_failed_build_leaves_nothing(spec, SceneValidationError)


def test_failure_while_creating_removes_what_was_created():
    def broken_material(plan, **kw):
        bpy.data.materials.new("RTC Terrain")
        bpy.data.node_groups.new("RTC Half Built", "ShaderNodeTree")
        raise RuntimeError("boom")

    before = _inventory()
    with pytest.raises(RuntimeError, match="boom"):
        B.build_scene(_scene(), material_builder=broken_material)
    assert _inventory() == before


def test_disabled_base_layer_is_a_validation_error():
    spec = _scene()
    spec.root.enabled = False
    _assert_failed_build_leaves_nothing(spec, SceneValidationError)
