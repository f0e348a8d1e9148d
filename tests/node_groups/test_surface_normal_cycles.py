"""The layers' smooth normal in Cycles is the B-spline surface's (``plan.surface_grid``,
``material.surface_normal``): per pixel, at the point Cycles shades, its normal and slope
AOVs equal ``bspline.surface_normals`` there, at any subdivision level — where the mesh's
interpolated normal, which moved layer edges with ``subdivision_render``, does not."""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups.build import MATERIAL_NAME, build_scene  # noqa: E402
from rtc_terrain.node_groups.field_textures import SURFACE_IMAGE  # noqa: E402
from rtc_terrain.terrain_model import bspline  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

import cycles_probe as cp  # noqa: E402

pytestmark = pytest.mark.render

RES = 40
#: Degrees: what the central differences and float32 leave (measured 0.007° at both levels).
TOLERANCE_DEG = 0.02


def _spec(level: int):
    spec = load_scene(pathlib.Path(__file__).resolve().parents[2] / "scenes" / "default.toml")      # Grass, Rock, Snow read the slope
    terrain = dataclasses.replace(spec.terrain, subdivision_render=level)
    return dataclasses.replace(spec, terrain=terrain)


def _heightmap():
    heights, cell = cp.test_heights(33, 24.0)
    # rougher than the probe's default: a ripple of a few cells, where a coarse mesh's
    # interpolated normal is visibly off the surface's
    n = heights.shape[0]
    x = (np.arange(n) - (n - 1) / 2) * cell
    X, Y = np.meshgrid(x, x)
    heights = heights + 0.6 * np.sin(1.9 * X) * np.cos(1.3 * Y)
    return Heightmap(heights - heights.min(), cell_size_m=cell)


def _render(tmp_path, level, mesh_normal=False):
    cp.reset_blender()
    scene = bpy.context.scene
    hm = _heightmap()
    result = build_scene(_spec(level), scene, samples=1, heightmap=hm, method="vertices")
    plan = result.plan
    if mesh_normal:
        plan = dataclasses.replace(plan, surface_grid=None)
    mat = build_terrain_material(plan, name=MATERIAL_NAME, shading="unlit", aov_outputs=True)
    declare_aovs(scene.view_layers[0], mat)
    cp.configure_exact_render(scene, RES)
    cp.add_ortho_camera((0.0, 0.0), 20.0, height=float(np.ptp(hm.heights)) + 10.0)
    passes = cp.render_passes(scene, tmp_path / f"L{level}{'m' if mesh_normal else ''}")
    seen = passes["Combined"][..., 3] > 0.999
    return hm, result, passes, seen


def _exact(hm, pos):
    return np.array([bspline.surface_normals(hm, np.array([p[0]]), np.array([p[1]]))[0, 0]
                     for p in pos])


@pytest.mark.parametrize("level", [1, 3])
def test_slope_is_the_surface_normal_at_any_subdivision(tmp_path, monkeypatch, level):
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    hm, result, passes, seen = _render(tmp_path, level)
    assert result.plan.surface_grid is not None
    assert bpy.data.images[SURFACE_IMAGE].size[:] == (hm.cols + 2, hm.rows + 2)
    assert seen.sum() > 0.9 * RES * RES
    pos = passes["rtc_pos"][..., :3][seen].astype(np.float64)
    nrm = passes["rtc_nrm"][..., :3][seen].astype(np.float64)
    slope = passes["rtc_slope"][..., 0][seen].astype(np.float64)
    exact = _exact(hm, pos)
    angle = cp.angle_deg(nrm, exact)
    exact_slope = np.degrees(np.arccos(np.clip(np.abs(exact[:, 2]), 0, 1)))
    assert np.all(np.isfinite(angle))
    assert angle.max() < TOLERANCE_DEG, f"normal off the surface's by up to {angle.max():.3f}°"
    assert np.abs(slope - exact_slope).max() < TOLERANCE_DEG
    assert np.ptp(exact_slope) > 20.0                     # the map has slopes to tell apart


def test_the_mesh_normal_was_off_the_surface(tmp_path, monkeypatch):
    """What the surface normal replaces: on the coarse mesh the interpolated normal is
    degrees off (so the check above can fail), and the plan without ``surface_grid``
    still builds that material."""
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    hm, _, passes, seen = _render(tmp_path, 1, mesh_normal=True)
    pos = passes["rtc_pos"][..., :3][seen].astype(np.float64)
    nrm = passes["rtc_nrm"][..., :3][seen].astype(np.float64)
    angle = cp.angle_deg(nrm, _exact(hm, pos))
    assert np.percentile(angle, 90) > 10 * TOLERANCE_DEG


def test_adaptive_and_plain_plans_build_no_surface(tmp_path, monkeypatch):
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    cp.reset_blender()
    hm = _heightmap()
    result = build_scene(_spec(1), bpy.context.scene, samples=1, heightmap=hm,
                         method="adaptive")
    assert result.plan.surface_grid is None                # the displaced dicing is the surface
    assert SURFACE_IMAGE not in bpy.data.images
    assert not any(n.name.startswith("RTC Surface") for n in result.material.node_tree.nodes)
    # a full mesh builds it, and a rebuild whose layers read no normal removes it again
    build_scene(_spec(1), bpy.context.scene, samples=1, heightmap=hm, method="vertices")
    assert SURFACE_IMAGE in bpy.data.images
    spec = _spec(1)
    plain = dataclasses.replace(spec, root=dataclasses.replace(spec.root, children=[]))
    result = build_scene(plain, bpy.context.scene, samples=1, heightmap=hm, method="vertices")
    assert result.plan.surface_grid is None and SURFACE_IMAGE not in bpy.data.images


#: Metres: how far above or below the B-spline surface the masks' point may be at the 99th
#: percentile (measured 1.3e-4 m at 12°, 1e-5 m at 30°; the facets: 7 cm) …
SURFACE_GAP_M = 1e-3
#: … and the share of pixels beyond it (measured 0.3 % at 12°, 0.08 % at 30°: where three
#: steps do not settle, at most 2.6 cm off).
FAR_SHARE = 0.01


def _oblique_camera(hm, pitch_deg: float):
    """A perspective camera south of the map, looking north and down by ``pitch_deg``."""
    import math

    cam = bpy.data.cameras.new("RTC Oblique Camera")
    cam.lens_unit = "FOV"
    cam.angle = math.radians(40.0)
    obj = bpy.data.objects.new("RTC Oblique Camera", cam)
    top = float(hm.heights.max())
    obj.location = (0.0, -16.0, top + 2.0)
    obj.rotation_euler = (math.radians(90.0 - pitch_deg), 0.0, 0.0)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj


def _point_gaps(tmp_path, on_surface: bool, camera):
    cp.reset_blender()
    scene = bpy.context.scene
    hm = _heightmap()
    result = build_scene(_spec(1), scene, samples=1, heightmap=hm, method="vertices")
    mat = build_terrain_material(result.plan, name=MATERIAL_NAME, shading="unlit",
                                 aov_outputs=True, on_surface=on_surface)
    declare_aovs(scene.view_layers[0], mat)
    cp.configure_exact_render(scene, RES)
    camera(hm)
    passes = cp.render_passes(scene, tmp_path / f"gap{int(on_surface)}")
    seen = passes["Combined"][..., 3] > 0.999
    pos = passes["rtc_pos"][..., :3][seen].astype(np.float64)
    height = passes["rtc_height"][..., 0][seen].astype(np.float64)
    surface = np.array([bspline.surface_heights(hm, np.array([p[0]]), np.array([p[1]]))[0, 0]
                        for p in pos])
    nrm = passes["rtc_nrm"][..., :3][seen].astype(np.float64)
    return seen, pos, height, surface, cp.angle_deg(nrm, _exact(hm, pos))


@pytest.mark.parametrize("view", ["top", "oblique"])
def test_masks_read_the_surface_point_along_the_ray(tmp_path, monkeypatch, view):
    """The masks' point (``material.surface_point``): Cycles hits the subdivision-1 mesh's
    facets, centimetres off the surface on this rough map; the point the masks read (AOV
    ``rtc_pos``, ``rtc_height``) lies on the B-spline surface, looking straight down and at
    a grazing 12° — where the facet's hit point (``on_surface=False``) does not."""
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    if view == "top":
        def camera(hm):
            cp.add_ortho_camera((0.0, 0.0), 20.0, height=float(np.ptp(hm.heights)) + 10.0)
    else:
        def camera(hm):
            _oblique_camera(hm, 12.0)
    seen, pos, height, surface, angle = _point_gaps(tmp_path, True, camera)
    assert seen.sum() > 0.3 * RES * RES
    gap = np.abs(pos[:, 2] - surface)
    assert np.all(np.isfinite(gap)) and np.all(np.isfinite(angle))
    assert np.percentile(gap, 99) < SURFACE_GAP_M, f"p99 {np.percentile(gap, 99):.5f} m off"
    assert np.mean(gap > SURFACE_GAP_M) < FAR_SHARE
    assert gap.max() < 0.1
    assert np.abs(height - pos[:, 2]).max() < 1e-5
    assert angle.max() < TOLERANCE_DEG
    _, fpos, _, fsurface, _ = _point_gaps(tmp_path, False, camera)
    facet_gap = np.abs(fpos[:, 2] - fsurface)
    assert np.percentile(facet_gap, 90) > 10 * SURFACE_GAP_M, facet_gap.max()
