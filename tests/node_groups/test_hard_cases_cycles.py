"""The hard-case matrix (tests/hard_cases.py) through Cycles.

For every case with ``cycles=True`` the scene is built with
:func:`node_groups.build.build_scene` on the case's own heightmap
(``heightmap=``), as the add-on builds it (lit material, sun, world, render
settings), then rendered by an orthographic camera looking straight down on
the middle of the terrain (every pixel sees terrain): 16×12 px, 1 sample, no
denoising, a 32-bit float multilayer EXR. Every channel of every pass must be
finite, ≥ 0 and < 1e4.

Cases whose right answer is crisp at the centre of the map (``Case.centre``: a
layer covers everything there, or nothing) are rendered a second time with the material
rebuilt ``shading="unlit"`` with AOVs: the centre pixel's Combined colour must
equal the reference's tree-resolved unlit colour at the object-space point and
normal the shader saw (AOVs ``rtc_pos``/``rtc_nrm``), and the layer's effective
mask there must be the crisp value. ``Case.lit_black`` cases ("Ka = Kd = 0")
are crisp lit: every pixel is black.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import cycles_probe as cp  # noqa: E402
from hard_cases import CASES, point_fields  # noqa: E402

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups.build import MATERIAL_NAME, build_scene  # noqa: E402
from rtc_terrain.terrain_model import reference  # noqa: E402
from rtc_terrain.terrain_model.scene import validate_scene  # noqa: E402

pytestmark = pytest.mark.render

WIDTH, HEIGHT = 16, 12
#: No pixel of a sane render reaches this (sun ≤ a few W/m², colours ≤ 1).
PIXEL_MAX = 1e4
#: Unlit centre colour vs the reference at the shaded point (float32 noise: ~1e-6).
COLOUR_TOL = 1e-4

CYCLES_CASES = [c for c in CASES if c.cycles and c.error is None]


def _terrain_bounds(obj):
    """World-space (min, max) corners of the terrain object's bounding box."""
    from mathutils import Vector

    corners = np.array([tuple(obj.matrix_world @ Vector(c)) for c in obj.bound_box])
    return corners.min(0), corners.max(0)


def _top_down_camera(obj):
    """An orthographic camera straight down over the terrain's middle, inside its edges."""
    lo, hi = _terrain_bounds(obj)
    centre = (lo + hi) / 2
    extent = hi - lo
    # the wider image side spans ortho_scale: keep the whole frame over the terrain
    ortho = 0.8 * min(extent[0], extent[1] * WIDTH / HEIGHT)
    above = max(float(extent[2]), float(extent.max()), 1.0)
    cam = bpy.data.cameras.new("RTC Hard Case Camera")
    cam.type = "ORTHO"
    cam.ortho_scale = float(ortho)
    cam.clip_start = float(above) * 1e-3
    cam.clip_end = float(above) * 3.0
    cam_obj = bpy.data.objects.new("RTC Hard Case Camera", cam)
    cam_obj.location = (float(centre[0]), float(centre[1]), float(hi[2] + above))
    cam_obj.rotation_euler = (0.0, 0.0, 0.0)       # looks along −Z
    bpy.context.scene.collection.objects.link(cam_obj)
    bpy.context.scene.camera = cam_obj
    return cam_obj


def _exr_output(scene):
    im = scene.render.image_settings
    if hasattr(im, "media_type"):          # Blender 5.0
        im.media_type = "MULTI_LAYER_IMAGE"
    else:
        im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    scene.render.resolution_percentage = 100
    scene.render.use_persistent_data = False


def _build(case, method="vertices"):
    scene_spec, heightmap, _, _ = case.make()
    validate_scene(scene_spec)
    cp.reset_blender()
    scene = bpy.context.scene
    result = build_scene(scene_spec, scene, samples=1, resolution=(WIDTH, HEIGHT),
                         heightmap=heightmap, method=method)
    assert (scene.render.resolution_x, scene.render.resolution_y) == (WIDTH, HEIGHT)
    assert scene.cycles.samples == 1 and not scene.cycles.use_denoising
    _top_down_camera(result.terrain)
    _exr_output(scene)
    return result, scene


def _assert_sane(passes, what):
    """Every pass finite; radiance passes (all but the signed position/normal AOVs) in [0, 1e4)."""
    for name, arr in passes.items():
        bad = ~np.isfinite(arr)
        assert not bad.any(), f"{what}: {bad.sum()} non-finite values in pass {name}"
        if name in ("rtc_pos", "rtc_nrm"):
            continue
        assert arr.min() >= 0.0, f"{what}: pass {name} has {arr.min()} < 0"
        assert arr.max() < PIXEL_MAX, f"{what}: pass {name} has {arr.max()} ≥ {PIXEL_MAX}"


def _centre(arr):
    return arr[HEIGHT // 2, WIDTH // 2]


@pytest.mark.parametrize("method", ["vertices", "adaptive"])
@pytest.mark.parametrize("case", CYCLES_CASES, ids=lambda c: c.name)
def test_hard_case_renders_finite(case, method, tmp_path, monkeypatch):
    """Both terrain paths: the full mesh, and the adaptive one (coarse mesh + displacement)."""
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    result, scene = _build(case, method)
    passes = cp.render_passes(scene, tmp_path)
    combined = passes["Combined"]
    assert combined.shape == (HEIGHT, WIDTH, 4)
    _assert_sane(passes, f"{case.name} (lit)")
    assert np.all(combined[..., 3] > 0.999), f"{case.name}: the camera must see only terrain"
    if case.lit_black:
        # the child covers everything and reflects nothing; no ambient term either
        np.testing.assert_array_equal(combined[..., :3], 0.0)

    if case.centre is None:
        return
    layer, crisp = case.centre
    mat = build_terrain_material(result.plan, name=MATERIAL_NAME, shading="unlit",
                                 aov_outputs=True)
    assert mat is result.material
    declare_aovs(bpy.context.view_layer, mat)
    unlit = cp.render_passes(scene, tmp_path / "unlit")
    _assert_sane(unlit, f"{case.name} (unlit)")
    pos = _centre(unlit["rtc_pos"])[:3]
    nrm = _centre(unlit["rtc_nrm"])[:3]
    assert math.isclose(float(np.linalg.norm(nrm)), 1.0, abs_tol=1e-4)
    ref = reference.evaluate(result.plan, pos[None], nrm[None],
                             fields=point_fields(result.plan, result.heightmap, pos[None]))
    assert ref.effective[layer][0] == pytest.approx(crisp, abs=1e-7), (
        f"{case.name}: the centre point {pos} is not where the crisp answer holds")
    got = _centre(unlit["Combined"])[:3]
    np.testing.assert_allclose(got, ref.unlit[0], atol=COLOUR_TOL,
                               err_msg=f"{case.name}: centre colour vs reference")
    # ... and the layer the answer names really is (or is not) the one on screen, which
    # the render can tell apart: the base is grey, the child coloured
    shown, hidden = (layer, 0) if crisp == 1.0 else (0, layer)
    np.testing.assert_allclose(got, ref.colours[shown][0], atol=COLOUR_TOL)
    assert np.max(np.abs(ref.colours[hidden][0] - ref.colours[shown][0])) > 100 * COLOUR_TOL


def test_crisp_cases_exist():
    assert sum(c.centre is not None for c in CYCLES_CASES) >= 5
    assert any(c.lit_black for c in CYCLES_CASES)
