"""RIB export: the scene parses as RIB, its camera sees what Blender's camera sees, its patch
mesh is the heightmap (with a phantom ring so the B-spline reaches the edges), and a big map
is written streaming."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

import rsl_parser as rp  # noqa: E402

from rtc_terrain.rsl_export import ExportError, export_scene  # noqa: E402
from rtc_terrain.rsl_export.modules import (AOV_LINEAR, AOV_MASK_PREFIX,  # noqa: E402
                                            CONSTANT_SHADING, aov_mask_names, layer_symbols,
                                            shader_parameters)
from rtc_terrain.rsl_export.rib_writer import (camera_position, camera_world_matrix,  # noqa: E402
                                               pixel_samples, renderman_fov, rib_string,
                                               write_rib)
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.colour import srgb_to_linear  # noqa: E402
from rtc_terrain.terrain_model.errors import HeightmapError
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.layers import BumpParams, Conditions, Layer, NoiseParams  # noqa: E402
from rtc_terrain.terrain_model.scene import (AmbientSpec, CameraSpec, ImageSpec, Scene,  # noqa: E402
                                             SunSpec, TerrainSpec)
from rtc_terrain.terrain_model.terrain import plan_for, sun_direction, terrain_height_at  # noqa: E402

_F32 = np.float32


def hills(rows=31, cols=41, cell=5.0, cell_y=None):
    r, c = np.mgrid[0:rows, 0:cols]
    h = 30 * np.exp(-((r - rows * 0.4) ** 2 + (c - cols * 0.55) ** 2) / (rows * cols * 0.08)) \
        + 3 * np.sin(c * 0.4) + 10
    return Heightmap(h.astype(np.float32), cell, cell_size_y_m=cell_y)


def scene_with(camera=None, image=None, sun=None, ambient=None, name="RIB test") -> Scene:
    root = Layer("Base", colours=[(0.3, 0.3, 0.2), (0.4, 0.35, 0.2), (0.2, 0.3, 0.1), (0.5, 0.5, 0.4)],
                 colour_noise=NoiseParams(0.1, 0.8, 4, 0.5),
                 bump=BumpParams(True, NoiseParams(0.3, 0.5, 3, 0.5), size_m=0.2))
    root.children = [Layer("Snow", colours=[(1.0, 1.0, 1.0)] * 4, bump=BumpParams(False), noise_seed=1,
                           conditions=Conditions(use_min_height=True, min_height=0.6, height_unit="ratio",
                                                 crossover_height=0.1))]
    return Scene(name=name, root=root, terrain=TerrainSpec(path="hills.raw", cell_size_m=5.0),
                 camera=camera or CameraSpec(x_m=-20.0, y_m=-90.0, height_above_terrain_m=30.0,
                                             heading_deg=15.0, pitch_deg=-18.0, fov_deg=60.0),
                 image=image or ImageSpec(width=640, height=400, samples=32),
                 sun=sun or SunSpec(azimuth_deg=135.0, elevation_deg=35.0, strength=4.0,
                                    colour=(1.0, 0.98, 0.95)),
                 ambient=ambient or AmbientSpec(colour=(0.55, 0.65, 0.8), strength=0.35))


#: A camera that sees the whole test map from outside (nothing is culled, no patch reaches the
#: eye plane): for the tests of the patch mesh itself.
WHOLE_MAP = CameraSpec(x_m=0.0, y_m=-400.0, height_above_terrain_m=250.0, heading_deg=0.0,
                       pitch_deg=-30.0, fov_deg=60.0)


def export(tmp_path, scene, hm=None, name="out", **kw):
    hm = hm or hills()
    out = tmp_path / name
    export_scene(scene, out, heightmap=hm, **{"noise": "procedural", **kw})
    return out, rp.parse_rib_file(out / "terrain.rib").picture(), hm


# --------------------------------------------------------------------------
# Structure
# --------------------------------------------------------------------------

def test_rib_parses_with_balanced_blocks_and_the_expected_requests(tmp_path):
    out, doc, hm = export(tmp_path, scene_with(camera=WHOLE_MAP))
    full = rp.parse_rib_file(out / "terrain.rib")
    names = [r.name for r in full.requests]
    # frame 1: the sun's depth map; then the shadow map; frame 2: the picture
    shadow_frame = names[:names.index("MakeShadow") + 1]
    assert shadow_frame[:3] == ["Option", "FrameBegin", "Format"]
    assert shadow_frame[-3:] == ["WorldEnd", "FrameEnd", "MakeShadow"]
    picture = [n for k, n in enumerate(r.name for r in doc.requests)
               if k == 0 or n != "PatchMesh" or doc.requests[k - 1].name != "PatchMesh"]
    assert picture == ["FrameBegin", "Format", "PixelSamples", "PixelFilter", "ShadingRate",
                       "ShadingInterpolation", "Exposure",
                       "Quantize", "Display", "Imager", "Projection", "Clipping", "Transform",
                       "WorldBegin", "LightSource", "LightSource", "AttributeBegin", "Attribute",
                       "Surface", "Basis", "PatchMesh", "AttributeEnd", "WorldEnd", "FrameEnd"]
    assert full.find("MakeShadow")[0].args == ["rtc_sun.z", "rtc_sun.shad"]
    assert doc.one("Format").args == [640.0, 400.0, 1.0]
    assert doc.one("PixelSamples").args == [6.0, 6.0]                       # ceil(sqrt(32))
    assert doc.one("Display").args == ["terrain.tiff", "file", "rgb"]
    assert doc.one("ShadingRate").args == [1.0]                            # RenderMan's usual
    assert full.one("Option").args == ["searchpath"] and full.one("Option").params["shader"] == [".:&"]
    proj = doc.one("Projection")
    assert proj.args == ["perspective"]
    assert proj.param("fov")[0] == pytest.approx(
        math.degrees(2 * math.atan(math.tan(math.radians(30)) * 400 / 640)), abs=1e-5)
    assert doc.one("Basis").args == ["b-spline", 1.0, "b-spline", 1.0]
    assert doc.one("Surface").args == ["terrain_shader"]
    text = (out / "terrain.rib").read_text()
    assert text.startswith("##RenderMan RIB\n") and '"RIB test"' in text.splitlines()[1]


@pytest.mark.parametrize("samples, per_axis", [(1, 1), (4, 2), (9, 3), (10, 4), (32, 6), (64, 8),
                                               (1000, 32)])
def test_pixel_samples_from_image_samples(samples, per_axis):
    assert pixel_samples(samples) == per_axis


def test_renderman_fov_is_across_the_smaller_side():
    assert renderman_fov(60.0, 640, 480) == pytest.approx(
        math.degrees(2 * math.atan(math.tan(math.radians(30)) * 0.75)))
    assert renderman_fov(60.0, 480, 640) == pytest.approx(60.0)               # portrait: width is smaller
    assert renderman_fov(60.0, 500, 500) == pytest.approx(60.0)


def test_surface_parameters_match_the_shader_declarations(tmp_path):
    scene = scene_with()
    out, doc, hm = export(tmp_path, scene)
    shader = rp.check_shader_file(out / "terrain_shader.sl")
    surface = doc.one("Surface")
    outputs = [n for n in shader.parameters if n.startswith((AOV_MASK_PREFIX, AOV_LINEAR))]
    assert outputs == aov_mask_names(layer_symbols(plan_for(scene, hm))) + [AOV_LINEAR]
    # outputs are not passed, nor constant_shading under the default smooth interpolation
    assert CONSTANT_SHADING in shader.parameters and f"float {CONSTANT_SHADING}" not in surface.params
    assert len(surface.params) == len(shader.parameters) - len(outputs) - 1
    for key, values in surface.params.items():
        type_, name = key.split()
        declared = shader.parameters[name]
        assert declared.type == type_, key
        expected = np.atleast_1d(np.asarray(declared.value, dtype=_F32))
        assert np.array_equal(np.asarray(values).astype(_F32), expected), key
    plan = plan_for(scene, hm)
    assert [p.name for p in shader_parameters(plan)] == [k.split()[1] for k in surface.params]


def test_lights_carry_sun_and_ambient(tmp_path):
    scene = scene_with(sun=SunSpec(azimuth_deg=200.0, elevation_deg=12.0, strength=3.0,
                                   colour=(1.0, 0.9, 0.7)),
                       ambient=AmbientSpec(colour=(0.5, 0.6, 0.9), strength=0.25))
    _, doc, _ = export(tmp_path, scene)
    amb, sun = doc.find("LightSource")
    assert amb.args == ["ambientlight", 1.0] and sun.args == ["shadowdistant", 2.0]
    assert sun.params["string shadowname"] == ["rtc_sun.shad"]
    assert amb.param("intensity")[0] == pytest.approx(0.25)
    np.testing.assert_allclose(amb.param("lightcolor"), srgb_to_linear((0.5, 0.6, 0.9)), rtol=1e-6)
    assert sun.param("intensity")[0] == pytest.approx(3.0 / math.pi, rel=1e-6)
    np.testing.assert_allclose(sun.param("lightcolor"), srgb_to_linear((1.0, 0.9, 0.7)), rtol=1e-6)
    direction = sun.param("from") - sun.param("to")
    np.testing.assert_allclose(direction / np.linalg.norm(direction), sun_direction(200.0, 12.0),
                               atol=1e-6)


# --------------------------------------------------------------------------
# The terrain
# --------------------------------------------------------------------------

def _control_points(doc):
    """The picture's control grid (all of it: the tests' cameras see the whole map)."""
    grid = doc.control_grid()
    assert not np.isnan(grid).any(), "a part of the map was culled"
    return grid


@pytest.mark.parametrize("cell_y", [None, 7.5], ids=["square", "non-square"])
def test_patch_mesh_is_the_heightmap_plus_a_phantom_ring(tmp_path, cell_y):
    out, doc, hm = export(tmp_path, scene_with(camera=WHOLE_MAP), hills(cell_y=cell_y))
    cp = _control_points(doc)            # its tiles, reassembled
    assert cp.shape == (hm.rows + 2, hm.cols + 2, 3)
    assert not doc.find("Patch")
    pts, _ = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)     # north-up rows
    inner = cp[1:-1, 1:-1]
    assert np.array_equal(inner.astype(_F32), pts[::-1])             # rows run south -> north
    # the ring continues the edge linearly: P_-1 = 2 P_0 - P_1
    np.testing.assert_allclose(cp[0, 1:-1], 2 * cp[1, 1:-1] - cp[2, 1:-1], atol=1e-4)
    np.testing.assert_allclose(cp[1:-1, -1], 2 * cp[1:-1, -2] - cp[1:-1, -3], atol=1e-4)


def test_no_cracks_at_tile_borders_at_the_scale_of_a_16k_map(tmp_path):
    """Coordinates of ±8 km and 4000 m of relief (a 16385² map at 1 m spans the same): the
    tiles that share border control points write them bit for bit alike (no crack), and
    every control point is the reference's float32 position exactly."""
    from rtc_terrain.terrain_model.framing import frame_camera

    base = hills(rows=257, cols=257, cell=64.0)
    h = base.heights - base.heights.min()
    hm = Heightmap((h * np.float32(4000.0 / h.max())).astype(np.float32), 64.0)
    scene = scene_with()
    scene.camera = frame_camera(hm, scene.camera, aspect=scene.image.width / scene.image.height)
    out, doc, _ = export(tmp_path, scene, hm)
    tiles = []
    for r in doc.find("PatchMesh"):
        _, nu, _, nv, _ = r.args
        tiles.append(np.asarray(r.param("P"), dtype=np.float64).reshape(int(nv), int(nu), 3))
    assert len(tiles) >= 16
    grid = _control_points(doc)
    xs, ys = np.unique(grid[0, :, 0]), np.unique(grid[:, 0, 1])
    for t in tiles:                                        # every tile agrees with the others
        j0 = int(np.searchsorted(xs, t[0, 0, 0]))
        i0 = int(np.searchsorted(ys, t[0, 0, 1]))
        np.testing.assert_array_equal(grid[i0:i0 + t.shape[0], j0:j0 + t.shape[1]], t)
    pts, _ = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    assert np.abs(pts[..., :2]).max() == 8192.0 and pts[..., 2].max() == pytest.approx(4000.0)
    assert np.array_equal(grid[1:-1, 1:-1].astype(_F32), pts[::-1])


def _bspline_point(cp, i, j, s, t):
    """Uniform cubic B-spline surface in patch (i, j) (control rows i..i+3, cols j..j+3) at (s, t)."""
    def basis(x):
        return np.array([(1 - x) ** 3, 3 * x ** 3 - 6 * x ** 2 + 4, -3 * x ** 3 + 3 * x ** 2 + 3 * x + 1,
                         x ** 3]) / 6.0
    bv, bu = basis(s), basis(t)
    block = cp[i:i + 4, j:j + 4]
    return np.einsum("i,j,ijk->k", bv, bu, block)


def test_bspline_surface_reaches_the_map_edges(tmp_path):
    """With the ring the surface ends on the edge samples: along an edge it is the cubic
    B-spline curve of that edge's samples alone and it passes through the corners — the
    boundary rule of Blender's Catmull-Clark Subdivision Surface. Without the ring it would
    stop a whole cell inside the map."""
    out, doc, hm = export(tmp_path, scene_with(camera=WHOLE_MAP))
    cp = _control_points(doc)
    nv, nu, _ = cp.shape
    inner = cp[1:-1, 1:-1]
    edge = cp[1]                                   # the south edge row, phantoms included
    for j in range(nu - 3):                        # south edge: s = 0
        got = _bspline_point(cp, 0, j, 0.0, 0.0)
        np.testing.assert_allclose(got, (edge[j] + 4 * edge[j + 1] + edge[j + 2]) / 6, atol=1e-4)
        np.testing.assert_allclose(got[:2], inner[0, j, :2], atol=1e-4)     # on the edge sample's x, y
    for i in range(nv - 3):                        # east edge: t = 1
        got = _bspline_point(cp, i, nu - 4, 0.0, 1.0)
        col = cp[:, -2]
        np.testing.assert_allclose(got, (col[i] + 4 * col[i + 1] + col[i + 2]) / 6, atol=1e-4)
        np.testing.assert_allclose(got[:2], inner[i, -1, :2], atol=1e-4)
    corners = [((0, 0, 0, 0), inner[0, 0]), ((0, nu - 4, 0, 1), inner[0, -1]),
               ((nv - 4, 0, 1, 0), inner[-1, 0]), ((nv - 4, nu - 4, 1, 1), inner[-1, -1])]
    for (i, j, s_, t_), corner in corners:
        np.testing.assert_allclose(_bspline_point(cp, i, j, s_, t_), corner, atol=1e-4)
    # the surface spans the whole map
    ex, ey = hm.extent_m
    assert inner[0, 0, 0] == pytest.approx(-ex / 2) and inner[-1, -1, 1] == pytest.approx(ey / 2)


def test_decimation_keeps_every_nth_sample_at_its_true_position(tmp_path):
    hm = hills(rows=11, cols=14, cell=2.0)
    out, doc, _ = export(tmp_path, scene_with(camera=WHOLE_MAP), hm, decimate=4)
    cp = _control_points(doc)
    rows = [0, 4, 8, 10]
    cols = [0, 4, 8, 12, 13]
    assert cp.shape == (len(rows) + 2, len(cols) + 2, 3)
    pts, _ = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    want = pts[np.ix_(rows, cols)][::-1]
    assert np.array_equal(cp[1:-1, 1:-1].astype(_F32), want)
    rib = (out / "terrain.rib").read_text()
    assert "decimate 4" in rib and "decimation height RMS error" in rib


def test_export_rejects_unusable_heightmaps(tmp_path):
    with pytest.raises(HeightmapError, match="a 5×1 map is too small: a heightmap needs at least 2×2"):
        export_scene(scene_with(), tmp_path / "a", heightmap=np.zeros((1, 5), np.float32))
    bad = hills().heights.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ExportError, match="non-finite"):
        export_scene(scene_with(), tmp_path / "b", heightmap=Heightmap(bad, 5.0))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_big_map_is_written_streaming(tmp_path):
    """1025² samples: the RIB text is tens of MB, the writer's peak memory a small fraction."""
    n = 1025
    r, c = np.mgrid[0:n, 0:n]
    hm = Heightmap((40 * np.sin(r / 97.0) * np.cos(c / 61.0) + 0.001 * r * c).astype(np.float32), 1.0)
    scene = scene_with()
    plan = plan_for(scene, hm)
    params = shader_parameters(plan)
    path = tmp_path / "big.rib"
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        tracemalloc.start()
        try:
            write_rib(fh, scene, hm, plan, params, version="test")
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    size = path.stat().st_size
    assert size > 15e6
    print(f"peak {peak / 1e6:.2f} MB for a {size / 1e6:.1f} MB file")
    assert peak < size / 10 and peak < 4e6, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.0f} MB file"
    with open(path, "rb") as fh:                          # the file is complete
        fh.seek(-60, 2)
        assert fh.read().endswith(b"    AttributeEnd\n  WorldEnd\nFrameEnd\n")
    doc = rp.parse_rib_file(path).picture()
    grid = doc.control_grid()
    assert grid.shape[0] <= n + 2 and grid.shape[1] <= n + 2


# --------------------------------------------------------------------------
# Camera: RIB projection == Blender projection
# --------------------------------------------------------------------------

def rib_project(doc, points):
    """Normalised image coordinates (x right, y up, 0..1) of world points through the RIB camera."""
    fmt = doc.one("Format").args
    width, height = fmt[0], fmt[1]
    m = np.asarray(doc.one("Transform").args[0], dtype=np.float64).reshape(4, 4)
    fov = math.radians(doc.one("Projection").param("fov")[0])
    aspect = width / height
    if aspect >= 1:
        left, right, bottom, top = -aspect, aspect, -1.0, 1.0
    else:
        left, right, bottom, top = -1.0, 1.0, -1.0 / aspect, 1.0 / aspect
    out = []
    for p in points:
        cam = np.append(np.asarray(p, dtype=np.float64), 1.0) @ m
        sx = cam[0] / (cam[2] * math.tan(fov / 2))
        sy = cam[1] / (cam[2] * math.tan(fov / 2))
        out.append(((sx - left) / (right - left), (sy - bottom) / (top - bottom), cam[2]))
    return np.array(out)


def test_camera_stands_on_the_models_terrain_height():
    hm = hills(rows=17, cols=23, cell=3.0)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(-50, 50, size=(50, 2)):             # inside and outside the map
        scene = scene_with(camera=CameraSpec(x_m=float(x), y_m=float(y), height_above_terrain_m=7.0))
        assert camera_position(scene, hm)[2] == terrain_height_at(hm, x, y) + 7.0


def terrain_points(hm, targets):
    return [np.array([x, y, terrain_height_at(hm, x, y)]) for x, y in targets]


CAMERAS = [
    ("landscape", CameraSpec(x_m=-20.0, y_m=-90.0, height_above_terrain_m=30.0, heading_deg=15.0,
                             pitch_deg=-18.0, fov_deg=60.0), ImageSpec(width=640, height=400),
     [(-10.0, -40.0), (20.0, -10.0), (-35.0, 0.0)]),
    ("portrait", CameraSpec(x_m=60.0, y_m=40.0, height_above_terrain_m=55.0, heading_deg=225.0,
                            pitch_deg=-30.0, fov_deg=40.0), ImageSpec(width=300, height=500),
     [(20.0, 0.0), (30.0, 20.0), (0.0, -10.0)]),
    ("east_down", CameraSpec(x_m=-70.0, y_m=5.0, height_above_terrain_m=80.0, heading_deg=90.0,
                             pitch_deg=-55.0, fov_deg=75.0), ImageSpec(width=800, height=450),
     [(-20.0, 0.0), (0.0, 20.0), (-30.0, -25.0)]),
]


@pytest.mark.parametrize("label, camera, image, targets", CAMERAS, ids=[c[0] for c in CAMERAS])
def test_camera_projection_without_blender(tmp_path, label, camera, image, targets):
    """Independent of bpy: the camera sits where the model says and looks where it points."""
    scene = scene_with(camera=camera, image=image)
    _, doc, hm = export(tmp_path, scene)
    eye = camera_position(scene, hm)
    assert eye[2] == pytest.approx(terrain_height_at(hm, camera.x_m, camera.y_m)
                                   + camera.height_above_terrain_m)
    h, p = math.radians(camera.heading_deg), math.radians(camera.pitch_deg)
    ahead = eye + 50 * np.array([math.sin(h) * math.cos(p), math.cos(h) * math.cos(p), math.sin(p)])
    right = eye + 50 * np.array([math.cos(h), -math.sin(h), 0.0])
    centre, to_right = rib_project(doc, [ahead, ahead + (right - eye) * 0.1])
    np.testing.assert_allclose(centre[:2], [0.5, 0.5], atol=1e-6)      # straight ahead: the centre
    assert centre[2] == pytest.approx(50.0, rel=1e-5)                  # in front (+z)
    assert to_right[0] > 0.5 and to_right[1] == pytest.approx(0.5, abs=1e-6)   # east of view: right
    # the horizontal FOV spans the image width
    half = math.radians(camera.fov_deg) / 2
    edge = eye + 50 * (np.array([math.sin(h), math.cos(h), 0.0]) * math.cos(half)
                       + np.array([math.cos(h), -math.sin(h), 0.0]) * math.sin(half))
    if abs(camera.pitch_deg) < 1e-9:
        assert rib_project(doc, [edge])[0][0] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("label, camera, image, targets", CAMERAS, ids=[c[0] for c in CAMERAS])
def test_camera_projection_matches_blender(tmp_path, label, camera, image, targets):
    bpy = pytest.importorskip("bpy")
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    scene = scene_with(camera=camera, image=image)
    _, doc, hm = export(tmp_path, scene)
    points = terrain_points(hm, targets)

    bscene = bpy.data.scenes.new(f"rtc_rib_{label}")
    try:
        bscene.render.resolution_x = image.width
        bscene.render.resolution_y = image.height
        bscene.render.resolution_percentage = 100
        bscene.render.pixel_aspect_x = bscene.render.pixel_aspect_y = 1.0
        cam_data = bpy.data.cameras.new(f"rtc_rib_{label}")
        cam_data.sensor_fit = "HORIZONTAL"
        cam_data.angle_x = math.radians(camera.fov_deg)
        cam = bpy.data.objects.new(f"rtc_rib_{label}", cam_data)
        bscene.collection.objects.link(cam)
        cam.location = tuple(camera_position(scene, hm))
        cam.rotation_euler = (math.radians(90.0 + camera.pitch_deg), 0.0, math.radians(-camera.heading_deg))
        bscene.camera = cam
        bscene.view_layers[0].update()
        blender = np.array([tuple(world_to_camera_view(bscene, cam, Vector(p))) for p in points])
    finally:
        for obj in list(bscene.collection.objects):
            data = obj.data
            bpy.data.objects.remove(obj)
            bpy.data.cameras.remove(data)
        bpy.data.scenes.remove(bscene)
    rib = rib_project(doc, points)
    assert np.all((blender[:, :2] > 0) & (blender[:, :2] < 1)), "choose points inside the view"
    np.testing.assert_allclose(rib[:, :2], blender[:, :2], atol=1e-3)
    np.testing.assert_allclose(rib[:, 2], blender[:, 2], rtol=1e-4)      # same depth too


@pytest.mark.parametrize("label, camera, image, targets", CAMERAS, ids=[c[0] for c in CAMERAS])
def test_rib_camera_is_the_addons_camera(label, camera, image, targets):
    """The exporter's camera matrix equals the one node_groups builds for the Cycles scene."""
    pytest.importorskip("bpy")
    from rtc_terrain.node_groups.scene_setup import camera_matrix_local

    scene = scene_with(camera=camera, image=image)
    hm = hills()
    addon = np.array(camera_matrix_local(camera, hm), dtype=np.float64)
    mine = camera_world_matrix(camera_position(scene, hm), camera.heading_deg, camera.pitch_deg)
    np.testing.assert_allclose(mine, addon, atol=1e-5)


# --------------------------------------------------------------------------
# Strings and the RIB parser itself
# --------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["terrain.tiff", 'a "quoted" name', "back\\slash", "new\nline",
                                   "tab\there", "ünïcödé/雪.tif", ""])
def test_rib_strings_are_quoted_and_escaped(value):
    literal = rib_string(value)
    assert literal.isascii() and "\n" not in literal
    tokens = list(rp.tokenize_rib(f"Display {literal} \"file\" \"rgb\""))
    assert tokens[1][0] == "string" and tokens[1][1] == value


def test_display_path_is_escaped_in_the_rib(tmp_path):
    scene = scene_with()
    hm = hills()
    plan = plan_for(scene, hm)
    path = tmp_path / "t.rib"
    with open(path, "w", encoding="ascii") as fh:
        write_rib(fh, scene, hm, plan, shader_parameters(plan), version="v",
                  display_file='C:\\renders\\"my" terrain.tiff')
    doc = rp.parse_rib_file(path).picture()
    assert doc.one("Display").args[0] == 'C:\\renders\\"my" terrain.tiff'


GOOD_RIB = """##RenderMan RIB
Format 4 4 1
Projection "perspective" "fov" [40]
WorldBegin
AttributeBegin
Surface "s" "float Kd" [1] "color tint" [1 0.5 0]
Basis "b-spline" 1 "b-spline" 1
PatchMesh "bicubic" 4 "nonperiodic" 4 "nonperiodic" "P" [%s]
AttributeEnd
WorldEnd
""" % " ".join(["0"] * 48)

BAD_RIBS = [
    (GOOD_RIB.replace("AttributeEnd\n", ""), "WorldEnd does not close AttributeBegin"),
    (GOOD_RIB.replace("WorldEnd\n", ""), "never closed"),
    (GOOD_RIB.replace(" ".join(["0"] * 48), " ".join(["0"] * 47)), "needs 48 floats"),
    (GOOD_RIB.replace('"color tint" [1 0.5 0]', '"color tint" [1 0.5]'), "needs 3 values"),
    (GOOD_RIB.replace('"float Kd"', '"Kd"'), "neither declared inline nor predeclared"),
    (GOOD_RIB.replace('Surface "s"', 'Surface "s'), "unterminated string"),
    (GOOD_RIB.replace("Format 4 4 1", "Format 4 4"), "Format: too few arguments"),
    (GOOD_RIB.replace("Format 4 4 1", 'Format 4 4 "one"'), "Format: expected a number"),
    (GOOD_RIB.replace("Format 4 4 1", "Frobnicate 1"), "unknown request"),
    (GOOD_RIB.replace("Format 4 4 1\n", "").replace("WorldBegin\n", "WorldBegin\nFormat 4 4 1\n"),
     "Format inside the world block"),
    (GOOD_RIB.replace('Surface "s" "float Kd" [1] "color tint" [1 0.5 0]\n', "")
     .replace("Projection", 'Surface "s"\nProjection'), "Surface outside the world block"),
    (GOOD_RIB.replace("[40]", "[40"), "unexpected request inside an array"),
    (GOOD_RIB.replace("WorldEnd", "WorldEnd ["), "without ']'"),
    (GOOD_RIB.replace('"bicubic" 4', '"bicubic" 3'), "needs 36 floats"),
    (GOOD_RIB.replace("Format 4 4 1", "Format 4.5 4 1"), "expected an integer"),
]


def test_rib_parser_accepts_a_small_scene():
    doc = rp.parse_rib(GOOD_RIB)
    assert doc.one("Surface").params["color tint"].tolist() == [1, 0.5, 0]


@pytest.mark.parametrize("text, message", BAD_RIBS, ids=[m for _, m in BAD_RIBS])
def test_rib_parser_rejects_malformed_rib(text, message):
    with pytest.raises(rp.RIBError, match=message.replace("[", r"\[").replace("]", r"\]")):
        rp.parse_rib(text)


def test_shading_rate_is_the_users(tmp_path):
    """``shading_rate`` (rtc export-rsl --shading-rate, Export › Shading Rate) is the
    picture's ShadingRate; a value that is not > 0 is one ExportError naming it, nothing
    written."""
    from rtc_terrain.rsl_export.rsl_writer import ExportError

    _, doc, _ = export(tmp_path, scene_with(camera=WHOLE_MAP), shading_rate=0.25)
    assert doc.one("ShadingRate").args == [0.25]
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ExportError, match="shading rate") as exc:
            export(tmp_path, scene_with(camera=WHOLE_MAP), name=f"bad{bad}", shading_rate=bad)
        assert "--shading-rate" in str(exc.value)
        assert not (tmp_path / f"bad{bad}").exists()


def test_shading_interpolation_is_the_users(tmp_path):
    """``shading_interpolation`` (--shading-interpolation, Export › Interpolation) is the
    picture's ShadingInterpolation, "smooth" unless chosen; anything else is one ExportError
    naming the option, nothing written."""
    from rtc_terrain.rsl_export.rsl_writer import ExportError

    _, doc, _ = export(tmp_path, scene_with(camera=WHOLE_MAP))
    assert doc.one("ShadingInterpolation").args == ["smooth"]
    assert f"float {CONSTANT_SHADING}" not in doc.one("Surface").params
    _, doc, _ = export(tmp_path, scene_with(camera=WHOLE_MAP), name="c",
                       shading_interpolation="constant")
    assert doc.one("ShadingInterpolation").args == ["constant"]
    # under constant interpolation the shader centres Ci too (modules.CONSTANT_SHADING)
    surfaces = [r for r in doc.requests if r.name == "Surface" and r.args == ["terrain_shader"]]
    assert surfaces and all(np.array_equal(r.params[f"float {CONSTANT_SHADING}"], [1])
                            for r in surfaces)
    for bad in ("Constant", "linear", "", None):
        with pytest.raises(ExportError, match="shading interpolation") as exc:
            export(tmp_path, scene_with(camera=WHOLE_MAP), name=f"bad{bad}",
                   shading_interpolation=bad)
        assert "--shading-interpolation" in str(exc.value)
        assert not (tmp_path / f"bad{bad}").exists()


def test_pixel_samples_are_the_users(tmp_path):
    """``pixel_samples`` (--pixel-samples, Export › Pixel Samples) is the picture's
    PixelSamples per axis, ceil(sqrt(image.samples)) unless given; outside 1..64 (or not a
    whole number) it is one ExportError naming the option, nothing written."""
    from rtc_terrain.rsl_export.rib_writer import pixel_samples
    from rtc_terrain.rsl_export.rsl_writer import ExportError

    def picture_samples(doc):            # the last frame is the picture (the first: shadows)
        return [r for r in doc.requests if r.name == "PixelSamples"][-1].args

    scene = scene_with(camera=WHOLE_MAP)
    _, doc, _ = export(tmp_path, scene)
    own = pixel_samples(scene.image.samples)
    assert picture_samples(doc) == [own, own]
    _, doc, _ = export(tmp_path, scene, name="p", pixel_samples=own + 7)
    assert picture_samples(doc) == [own + 7, own + 7]
    for bad in (0, 65, 2.5, True):
        with pytest.raises(ExportError, match="pixel samples") as exc:
            export(tmp_path, scene, name=f"bad{bad}", pixel_samples=bad)
        assert "--pixel-samples" in str(exc.value)
        assert not (tmp_path / f"bad{bad}").exists()


def test_cycles_pixel_filter_renders_the_picture_finer_with_a_box(tmp_path):
    """``pixel_filter="cycles"`` (--pixel-filter cycles, Export › Pixel Filter): the picture
    frame at 4× the size with a one-pixel box, ShadingRate × 16 and PixelSamples ⌈n / 4⌉ (the
    same micropolygons and samples a final pixel), the image and every AOV as uncompressed
    float ``*_x4.exr``, the imager told the finer size; the shadow frame and the terrain are
    as with Aqsis's own filter. Another value: one ExportError naming the option."""
    from rtc_terrain.rsl_export.rsl_writer import ExportError

    scene = scene_with(camera=WHOLE_MAP)
    w, h = scene.image.width, scene.image.height
    own, _, _ = export(tmp_path, scene, name="own", aovs=True, shading_rate=0.05,
                       pixel_samples=12)
    out, doc, _ = export(tmp_path, scene, name="fine", aovs=True, shading_rate=0.05,
                         pixel_samples=12, pixel_filter="cycles")
    req = {r.name: r.args for r in doc.requests}
    assert req["Format"] == [4 * w, 4 * h, 1]
    assert req["PixelSamples"] == [3, 3]
    assert req["PixelFilter"] == ["box", 1, 1]
    assert req["ShadingRate"] == [pytest.approx(0.8)]
    assert req["Quantize"] == ["rgba", 0, 0, 0, 0]
    displays = [r.args for r in doc.requests if r.name == "Display"]
    assert displays[0][:3] == ["terrain_x4.exr", "exr", "rgb"]
    assert all(d[0].endswith("_x4.exr") for d in displays)
    lines = [ln for ln in (out / "terrain.rib").read_text().split("# Frame 2")[1].splitlines()
             if ln.strip().startswith("Display")]
    assert len(lines) == len(displays) and all('"string exrcompression" ["none"]' in ln for ln in lines)
    assert len(displays) == 1 + sum(1 for r in rp.parse_rib_file(own / "terrain.rib").picture()
                                    .requests if r.name == "Display" and r.args[0][0] == "+")
    rib, own_rib = (out / "terrain.rib").read_text(), (own / "terrain.rib").read_text()
    assert f'"float width" [{4 * w}] "float height" [{4 * h}]' in rib
    assert rib.split("# Frame 2")[0] == own_rib.split("# Frame 2")[0]
    assert rib.split("WorldBegin")[-1] == own_rib.split("WorldBegin")[-1]
    with pytest.raises(ExportError, match="pixel filter 'gaussian'") as exc:
        export(tmp_path, scene, name="bad", pixel_filter="gaussian")
    assert "--pixel-filter" in str(exc.value) and not (tmp_path / "bad").exists()
