"""Clouds (issue 18) in Cycles: the plane ``RTC Clouds`` and its material.

* absent → nothing: no object, no material, no transparent bounce (also when the section is
  there but switched off);
* present → the plane at the altitude (carried by the terrain's transform), the reviewed
  node graph (snapshot ``tests/snapshots/effects_clouds.json``), 2 transparent bounces, a
  camera clip end beyond the plane; switching it off again removes it;
* tiny renders against the numpy reference (``CloudPlan``):
  - the plane's coverage seen straight down (its alpha as emission): IoU of alpha ≥ ½ ≥ 0.95;
  - the cloud shadows on flat white ground (sun 60° up, opaque clouds): the rendered
    transmittance's IoU of T < ½ ≥ 0.95 and its mean error small;
* the hard-case matrix's cloud cases (tests/hard_cases.py ``CLOUD_CASES``): 16×12 px,
  1 sample, every pass finite, the picture not black.

``RTC_CLOUDS_REPORT=1`` prints the measured IoUs (docs/effects.md quotes them).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from hard_cases import CLOUD_CASES  # noqa: E402
from node_snapshot import check_snapshot, snapshot_material  # noqa: E402

from rtc_terrain.node_groups import build as B  # noqa: E402
from rtc_terrain.node_groups import clouds as CL  # noqa: E402
from rtc_terrain.terrain_model.layers import BumpParams, Layer  # noqa: E402
from rtc_terrain.terrain_model.scene import (CameraSpec, GeneratorSpec, ImageSpec, Scene,  # noqa: E402
                                             SunSpec, TerrainSpec, validate_scene)

pytestmark = pytest.mark.usefixtures("empty_blend")

_KINDS = ("objects", "meshes", "materials", "node_groups", "lights", "cameras", "images", "worlds")
IOU_MIN = 0.95


def _report(what, value):
    if os.environ.get("RTC_CLOUDS_REPORT"):
        print(f"\n[clouds] {what}: {value}")


def flat_scene(**clouds) -> Scene:
    """A flat white 256 m map, ambient off, Ka 0: the picture is the sunlight that arrives."""
    s = Scene(name="clouds",
              root=Layer("White", colours=[(1.0, 1.0, 1.0)] * 4, bump=BumpParams(enabled=False),
                         ka=0.0),
              terrain=TerrainSpec(generator=GeneratorSpec(kind="perlin", width=33, height=33,
                                                          seed=1, relief_m=0.0),
                                  cell_size_m=8.0, subdivision_viewport=0, subdivision_render=0),
              camera=CameraSpec(x_m=0.0, y_m=-150.0, height_above_terrain_m=10.0, pitch_deg=5.0),
              sun=SunSpec(azimuth_deg=120.0, elevation_deg=60.0, strength=math.pi, angle_deg=0.0,
                          colour=(1.0, 1.0, 1.0)),
              image=ImageSpec(width=32, height=24, samples=2, denoise=False))
    s.ambient.strength = 0.0
    c = s.effects.clouds
    c.enabled, c.altitude_m, c.feature_size_m, c.coverage, c.density = True, 80.0, 60.0, 0.5, 1e6
    c.softness, c.seed = 0.2, 4
    for k, v in clouds.items():
        setattr(c, k, v)
    return s


def _inventory():
    return {k: sorted(i.name for i in getattr(bpy.data, k)) for k in _KINDS}


def _bounces():
    c = bpy.context.scene.cycles
    return (c.max_bounces, c.diffuse_bounces, c.glossy_bounces, c.transmission_bounces,
            c.volume_bounces, c.transparent_max_bounces)


# --------------------------------------------------------------------------
# Absence and presence
# --------------------------------------------------------------------------

def test_switched_off_clouds_build_nothing():
    plain = flat_scene()
    plain.effects.clouds.enabled = False
    res = B.build_scene(plain)
    assert res.clouds is None and res.effects.clouds is None
    assert "RTC Clouds" not in _inventory()["objects"]
    assert "RTC Clouds" not in _inventory()["materials"]
    assert _bounces()[-1] == 0
    want = (snapshot_material(bpy.data.materials["RTC Terrain"]), _inventory(), _bounces(),
            bpy.context.scene.camera.data.clip_end)
    off = flat_scene(coverage=0.9, density=2.0, wind_offset_m=(3.0, 4.0))
    off.effects.clouds.enabled = False
    B.build_scene(off)
    got = (snapshot_material(bpy.data.materials["RTC Terrain"]), _inventory(), _bounces(),
           bpy.context.scene.camera.data.clip_end)
    assert got == want


def test_clouds_are_a_plane_at_the_altitude_with_transparent_bounces():
    res = B.build_scene(flat_scene())
    c = res.effects.clouds
    obj = res.clouds
    assert obj is not None and obj.name == CL.CLOUDS_NAME
    z = [(obj.matrix_world @ v.co).z for v in obj.data.vertices]
    assert z == pytest.approx([80.0] * 4)
    xs = [(obj.matrix_world @ v.co).x for v in obj.data.vertices]
    assert max(xs) == pytest.approx(c.half_extent_m) and min(xs) == pytest.approx(-c.half_extent_m)
    assert _bounces()[-1] == CL.TRANSPARENT_BOUNCES
    assert _bounces()[:-1] == (1, 1, 0, 0, 0)              # nothing else changes
    assert res.camera.data.clip_end >= CL.clip_end_for(c)
    # seen by camera, reflection and shadow rays; not by diffuse bounces (docs/effects.md)
    assert obj.visible_camera and obj.visible_glossy and obj.visible_shadow
    assert not obj.visible_diffuse
    mat = obj.data.materials[0]
    names = {n.name for n in mat.node_tree.nodes}
    assert names == set(CL.CLOUD_NODES) - {"RTC Clouds Ambient", "RTC Clouds Lit"}  # ambient 0
    assert mat.cycles.emission_sampling == "NONE"


def test_snapshot_clouds_material():
    s = flat_scene()
    s.ambient.strength = 0.35
    res = B.build_scene(s)
    check_snapshot("effects_clouds", snapshot_material(res.clouds.data.materials[0]))


def test_turning_clouds_off_again_removes_the_plane():
    plain = flat_scene()
    plain.effects.clouds.enabled = False
    B.build_scene(plain)
    before, bounces = _inventory(), _bounces()
    B.build_scene(flat_scene())
    assert "RTC Clouds" in _inventory()["objects"]
    B.build_scene(plain)
    assert _inventory() == before and _bounces() == bounces


def test_the_plane_follows_a_moved_terrain():
    res = B.build_scene(flat_scene())
    res.terrain.location = (100.0, -50.0, 7.0)
    bpy.context.view_layer.update()
    B.build_scene(flat_scene())
    obj = bpy.data.objects["RTC Clouds"]
    assert tuple(obj.matrix_world.translation) == pytest.approx((100.0, -50.0, 87.0))


def test_a_layer_below_the_top_is_refused_before_anything_is_built():
    from rtc_terrain.terrain_model.errors import SceneValidationError

    s = flat_scene(altitude_m=5.0)
    s.terrain.generator.relief_m = 30.0
    with pytest.raises(SceneValidationError) as err:
        B.build_scene(s)
    assert "effects.clouds.altitude_m: 5.0 is below the terrain's top (30 m" in str(err.value)
    assert not bpy.data.objects


# --------------------------------------------------------------------------
# Tiny renders against the reference
# --------------------------------------------------------------------------

N = 48
SPAN = 200.0


def _render_exr(path, samples=4):
    import OpenImageIO as oiio

    sc = bpy.context.scene
    sc.render.resolution_x = sc.render.resolution_y = N
    sc.cycles.samples = samples
    sc.cycles.use_denoising = False
    sc.cycles.use_adaptive_sampling = False
    sc.cycles.filter_width = 0.01                  # sample at the pixel centres
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]


def _top_down(z, centre=(0.0, 0.0)):
    cam = bpy.data.cameras.new("Clouds Test Camera")
    cam.type = "ORTHO"
    cam.ortho_scale = SPAN
    cam.clip_start, cam.clip_end = 0.1, 1000.0
    obj = bpy.data.objects.new("Clouds Test Camera", cam)
    obj.location = (centre[0], centre[1], z)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj


def _pixel_xy(centre=(0.0, 0.0)):
    k = (np.arange(N) + 0.5 - N / 2) * SPAN / N
    return np.meshgrid(centre[0] + k, centre[1] - k)      # row 0 = north


def _iou(a, b):
    return float((a & b).sum()) / max(float((a | b).sum()), 1.0)


def test_render_the_planes_coverage_is_the_reference_alpha(tmp_path):
    res = B.build_scene(flat_scene(wind_offset_m=(17.0, -9.0)))
    c = res.effects.clouds
    mat = res.clouds.data.materials[0]
    tree = mat.node_tree
    em = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(CL.cloud_alpha_socket(mat), em.inputs["Strength"])
    tree.links.new(em.outputs[0], tree.nodes["RTC Clouds Output"].inputs["Surface"])
    res.terrain.hide_render = True
    centre = (30.0, 20.0)
    _top_down(c.altitude_m + 20.0, centre)
    px = _render_exr(tmp_path / "alpha.exr")[..., 0]
    x, y = _pixel_xy(centre)
    want = c.alpha(x, y)
    iou = _iou(px >= 0.5, want >= 0.5)
    _report("Cycles plane alpha IoU", round(iou, 4))
    _report("Cycles plane alpha mean |diff|", round(float(np.abs(px - want).mean()), 5))
    assert 0.2 < float((want >= 0.5).mean()) < 0.8        # a pattern, not a flat field
    assert iou >= IOU_MIN
    assert float(np.abs(px - want).mean()) < 0.03


def test_render_cloud_shadows_are_the_reference_transmittance(tmp_path):
    res = B.build_scene(flat_scene(), diffuse_bounces=0)
    c = res.effects.clouds
    _top_down(40.0)
    px = _render_exr(tmp_path / "shadow.exr", samples=4)
    lit = math.sin(math.radians(60.0))                    # white, sun strength π: E cos / π
    t = px.mean(axis=-1) / lit
    x, y = _pixel_xy()
    want = c.transmittance(np.stack([x, y, np.zeros_like(x)], -1))
    iou = _iou(t < 0.5, want < 0.5)
    _report("Cycles shadow IoU", round(iou, 4))
    _report("Cycles shadow mean |dT|", round(float(np.abs(t - want).mean()), 5))
    assert 0.2 < float((want < 0.5).mean()) < 0.8
    assert iou >= IOU_MIN
    assert float(np.abs(t - want).mean()) < 0.03


# --------------------------------------------------------------------------
# Hard cases
# --------------------------------------------------------------------------

def _exr_multilayer(scene):
    im = scene.render.image_settings
    if hasattr(im, "media_type"):
        im.media_type = "MULTI_LAYER_IMAGE"
    else:
        im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"


@pytest.mark.parametrize("case", [c for c in CLOUD_CASES if c.error is None],
                         ids=lambda c: c.name)
def test_cloud_hard_case_renders_finite_and_not_black(case, tmp_path):
    import OpenImageIO as oiio

    scene_spec, heightmap, _, _ = case.make()
    validate_scene(scene_spec)
    scene = bpy.context.scene
    res = B.build_scene(scene_spec, scene, samples=1, resolution=(16, 12), heightmap=heightmap)
    assert res.clouds is not None
    _exr_multilayer(scene)
    scene.render.filepath = str(tmp_path / "case.exr")
    bpy.ops.render.render(write_still=True)
    buf = oiio.ImageBuf(str(tmp_path / "case.exr"))
    px = buf.get_pixels(oiio.FLOAT)
    assert px is not None and np.all(np.isfinite(px)), case.name
    rgb = px[..., :3]
    assert rgb.min() >= 0 and rgb.max() < 1e4
    assert float(rgb.mean()) > 1e-3, f"{case.name}: a black frame"


# --------------------------------------------------------------------------
# The volume method
# --------------------------------------------------------------------------

def test_the_volume_method_is_a_slab_of_scattering_volume():
    res = B.build_scene(flat_scene(method="volume", thickness_m=12.0))
    obj = res.clouds
    zs = sorted({round(v.co.z, 6) for v in obj.data.vertices})
    assert zs == [0.0, 12.0] and len(obj.data.polygons) == 6          # closed, from the altitude up
    assert obj.matrix_world.translation.z == pytest.approx(80.0)
    nodes = obj.data.materials[0].node_tree.nodes
    assert "RTC Clouds Volume" in nodes and "RTC Clouds Transparent" not in nodes
    out = nodes["RTC Clouds Output"]
    assert out.inputs["Volume"].is_linked and not out.inputs["Surface"].is_linked
    ext = nodes["RTC Clouds Extinction"].inputs[1].default_value
    assert ext == pytest.approx(1e6 / 12.0)
    # back to the plane: the same object, a single quad again
    res = B.build_scene(flat_scene())
    assert len(res.clouds.data.polygons) == 1 and "RTC Clouds Volume" not in \
        res.clouds.data.materials[0].node_tree.nodes


def test_render_volume_cloud_shadows_are_the_reference_transmittance(tmp_path):
    """Opaque clouds (density 1e6): the volume's shadow is exp(−alpha·density) at the sun
    ray's crossing (the plane's is 1 − alpha·(1 − e^−density): with density 1e6 the volume
    shades the clouds' soft edges too)."""

    res = B.build_scene(flat_scene(method="volume", thickness_m=2.0, softness=0.05),
                        diffuse_bounces=0)
    # the opaque slab shades where the sun ray meets its bottom, the altitude
    c = res.effects.clouds
    _top_down(40.0)
    px = _render_exr(tmp_path / "shadow.exr", samples=1)   # opaque: no marching noise
    lit = math.sin(math.radians(60.0))
    t = px.mean(axis=-1) / lit
    x, y = _pixel_xy()
    cx, cy, hit = c.crossing(np.stack([x, y, np.zeros_like(x)], -1))
    alpha = c.opacity(cx, cy) / c.opacity_max          # alpha · fade
    want = np.where(hit, np.exp(-alpha * c.density), 1.0)   # the volume's Beer–Lambert
    assert np.all(np.isfinite(t))
    iou = _iou(t < 0.5, want < 0.5)
    _report("Cycles volume shadow IoU", round(iou, 4))
    assert 0.2 < float((want < 0.5).mean()) < 0.8
    assert iou >= IOU_MIN
