"""The adaptive terrain (node_groups/adaptive.py): a coarse mesh displaced by a height
texture, diced by Cycles per pixel — its parts, its agreement with the full mesh and the
reference (AOVs on both paths), and the automatic choice."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

import cycles_probe as cp  # noqa: E402
from rtc_terrain.node_groups import adaptive  # noqa: E402
from rtc_terrain.terrain_model import dicing  # noqa: E402
from rtc_terrain.node_groups import build as B  # noqa: E402
from rtc_terrain.node_groups.material import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups.mesh import assign_material, build_terrain_object  # noqa: E402
from rtc_terrain.terrain_model import reference, scene_io  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402

pytestmark = pytest.mark.usefixtures("empty_blend")

F32 = np.float32


def _heights(rows=97, cols=129, seed=3):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    z = 30 * np.sin(x / 17.0) * np.cos(y / 13.0) + 12 * np.sin((x + 2 * y) / 7.0) + 60
    return (z + rng.normal(0, 0.3, z.shape)).astype(F32)


def test_coarse_indices_keep_every_kth_and_the_last():
    np.testing.assert_array_equal(dicing.coarse_indices(10, 4), [0, 3, 6, 9])
    np.testing.assert_array_equal(dicing.coarse_indices(11, 4), [0, 3, 6, 9, 10])
    np.testing.assert_array_equal(dicing.coarse_indices(5, 256), np.arange(5))
    idx = dicing.coarse_indices(8193, 256)
    assert idx[0] == 0 and idx[-1] == 8192 and len(idx) == 257


def test_coarse_grid_is_the_full_grid_at_the_kept_samples(tmp_path, monkeypatch):
    monkeypatch.setenv("RTC_CACHE", str(tmp_path))
    h = _heights()
    hm = Heightmap(h, 2.5)
    full = build_terrain_object(hm, name="RTC Full", subdivision_render=0)
    ad = build_terrain_object(hm, name="RTC Adaptive", method="adaptive")
    ir, ic = dicing.coarse_indices(97, 256), dicing.coarse_indices(129, 256)
    co_full = np.empty(len(full.data.vertices) * 3, F32)
    full.data.vertices.foreach_get("co", co_full)
    co_ad = np.empty(len(ad.data.vertices) * 3, F32)
    ad.data.vertices.foreach_get("co", co_ad)
    want = co_full.reshape(97, 129, 3)[np.ix_(ir, ic)].reshape(-1)
    np.testing.assert_allclose(co_ad, want, atol=1e-4)
    # the UVs of a kept sample are the full grid's
    uv_full = {}
    for poly in full.data.polygons:
        for li in poly.loop_indices:
            uv_full[full.data.loops[li].vertex_index] = tuple(full.data.uv_layers.active.data[li].uv)
    loops = ad.data.loops
    for li in range(0, len(loops), 97):
        v = loops[li].vertex_index
        r, c = divmod(v, len(ic))
        assert ad.data.uv_layers.active.data[li].uv[:] == pytest.approx(
            uv_full[ir[r] * 129 + ic[c]], abs=1e-6)
    assert ad["rtc_method"] == "adaptive"
    mod = ad.modifiers["RTC Subdivision"]
    assert mod.subdivision_type == "SIMPLE"
    if hasattr(mod, "use_adaptive_subdivision"):
        assert mod.use_adaptive_subdivision and mod.adaptive_space == "PIXEL"
    else:
        assert ad.cycles.use_adaptive_subdivision
        assert bpy.context.scene.cycles.feature_set == "EXPERIMENTAL"
    # building the same object full again switches adaptive dicing off
    build_terrain_object(hm, name="RTC Adaptive", method="vertices")
    mod = ad.modifiers["RTC Subdivision"]
    assert mod.subdivision_type == "CATMULL_CLARK"
    assert not getattr(mod, "use_adaptive_subdivision", False)
    assert not getattr(ad.cycles, "use_adaptive_subdivision", False)


def test_height_texture_holds_z_exactly_and_is_reused(tmp_path):
    h = _heights(33, 47)
    path = adaptive.height_texture(h, tmp_path)
    buf = oiio.ImageBuf(str(path))
    assert (buf.spec().width, buf.spec().height, buf.spec().nchannels) == (47, 33, 1)
    back = np.asarray(buf.get_pixels(oiio.FLOAT)).reshape(33, 47)
    np.testing.assert_array_equal(back, h - h.min())            # row 0 = north = the top
    stamp = path.stat().st_mtime_ns
    assert adaptive.height_texture(h.copy(), tmp_path) == path and path.stat().st_mtime_ns == stamp
    h2 = h.copy()
    h2[5, 5] += 1.0
    assert adaptive.height_texture(h2, tmp_path) != path
    assert not [p for p in tmp_path.iterdir() if ".rtc-tmp" in p.name]


def test_material_displacement_attaches_and_detaches(tmp_path, monkeypatch):
    monkeypatch.setenv("RTC_CACHE", str(tmp_path))
    spec = scene_io.load_scene(cp_scene_path())
    res = B.build_scene(spec, method="adaptive")
    sc = bpy.context.scene
    if "use_adaptive_subdivision" in bpy.types.SubsurfModifier.bl_rna.properties:
        assert res.terrain.modifiers["RTC Subdivision"].use_adaptive_subdivision
    else:                          # 4.2 – 4.4: setup_render must not switch it off again
        assert sc.cycles.feature_set == "EXPERIMENTAL" and res.terrain.cycles.use_adaptive_subdivision
    assert sc.cycles.dicing_rate == adaptive.DICING_PX
    mat = res.material
    assert adaptive.has_displacement(mat) and mat.displacement_method == "DISPLACEMENT"
    tex = mat.node_tree.nodes["RTC Displacement Texture"]
    assert tex.interpolation == "Cubic" and tex.extension == "EXTEND"
    assert tex.image.colorspace_settings.name == "Non-Color" and not tex.image.packed_file
    out = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"][0]
    assert out.inputs["Displacement"].links[0].from_node.name == "RTC Displacement"
    res = B.build_scene(spec, method="vertices")                     # back to the full mesh
    assert not adaptive.has_displacement(res.material)
    assert res.material.displacement_method == "BUMP"
    out = [n for n in res.material.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"][0]
    assert not out.inputs["Displacement"].is_linked


def cp_scene_path():
    import pathlib

    return pathlib.Path(__file__).resolve().parents[2] / "scenes" / "default.toml"


# ---------------------------------------------------------------------------
# renders: the same picture, the same masks as the reference, on both paths
# ---------------------------------------------------------------------------

W, H = 96, 54


def _aov_render(spec, method, folder, heightmap=None):
    res = B.build_scene(spec, method=method, heightmap=heightmap)
    mat = build_terrain_material(res.plan, name=B.MATERIAL_NAME, shading="unlit",
                                 aov_outputs=True,
                                 ambient_rgb=(0.0, 0.0, 0.0))
    assign_material(res.terrain, mat)                     # re-attaches the displacement
    declare_aovs(bpy.context.view_layer, mat)
    scene = bpy.context.scene
    cp.configure_exact_render(scene)
    scene.render.resolution_x, scene.render.resolution_y = W, H
    return res, cp.render_passes(scene, folder)


def _scene():
    """The default scene's layers on a 513² map (so the adaptive coarse mesh keeps every 2nd
    sample and the displacement has work to do), 2 render levels on the full mesh."""
    spec = scene_io.load_scene(cp_scene_path())
    spec.image = dataclasses.replace(spec.image, width=W, height=H, samples=1, denoise=False)
    spec.terrain = dataclasses.replace(spec.terrain, subdivision_render=2)
    spec.camera = dataclasses.replace(spec.camera, y_m=-300.0, height_above_terrain_m=25.0)
    y, x = np.mgrid[0:513, 0:513].astype(np.float64)
    z = 20 * np.sin(x / 9.0) * np.cos(y / 7.0) + 25 * np.sin((x + 2 * y) / 31.0)
    return spec, Heightmap(z.astype(F32), 1.0)


@pytest.mark.render
def test_masks_match_the_reference_on_both_paths_and_the_surfaces_agree(tmp_path, monkeypatch):
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    spec, hm = _scene()
    out = {}
    for method in ("vertices", "adaptive"):
        res, passes = _aov_render(spec, method, tmp_path / method, hm)
        if method == "adaptive":
            assert len(res.terrain.data.vertices) == 257 * 257
        hit = passes["Combined"][..., 3] > 0.999
        assert hit.mean() > 0.5, f"{method}: the camera must see terrain"
        pos = passes["rtc_pos"][..., :3][hit]
        nrm = passes["rtc_nrm"][..., :3][hit]
        ref = reference.evaluate(res.plan, pos.astype(F32), nrm.astype(F32))
        for lp in res.plan.layers[1:]:
            got = passes[f"rtc_eff_{lp.index}"][..., 0][hit]
            err = np.abs(got - ref.effective[lp.index])
            # the node graph and the reference at the same point and normal: float32 apart,
            # except right on a hard edge
            assert np.mean(err > 1e-3) < 0.002, (method, lp.name, float(err.max()))
        out[method] = (hit, passes["rtc_height"][..., 0], passes["rtc_slope"][..., 0], res)
    (hit_f, h_f, s_f, res_f), (hit_a, h_a, s_a, _) = out["vertices"], out["adaptive"]
    both = hit_f & hit_a
    assert (hit_f != hit_a).mean() < 0.01                 # the same silhouette
    relief = res_f.heightmap.max_m - res_f.heightmap.min_m
    assert np.median(np.abs(h_f[both] - h_a[both])) < 0.01 * relief
    assert np.median(np.abs(s_f[both] - s_a[both])) < 2.0          # degrees


# ---------------------------------------------------------------------------
# the automatic choice and the memory guard
# ---------------------------------------------------------------------------


def test_auto_picks_adaptive_when_the_full_mesh_would_not_fit(tmp_path, monkeypatch):
    from rtc_terrain.terrain_model import memory

    monkeypatch.setenv("RTC_CACHE", str(tmp_path))
    spec = scene_io.load_scene(cp_scene_path())
    res = B.build_scene(spec)                                      # auto, plenty of memory
    assert res.terrain["rtc_method"] == "vertices"
    assert not [w for w in res.warnings if "terrain.mesh" in w]
    # a 513² map at 3 levels needs far more as a full mesh than as an adaptive one
    spec.image = dataclasses.replace(spec.image, width=W, height=H)
    spec.terrain = dataclasses.replace(spec.terrain, subdivision_render=3)
    hm = Heightmap(np.tile(_heights(129, 129), (4, 4))[:513, :513], 2.0)
    experimental = bpy.app.version < (5, 0, 0)
    full = memory.estimate(513, 513, 3, W, H, "full")
    ad = memory.estimate(513, 513, 3, W, H, "adaptive", experimental=experimental)
    base = memory.BASE_PART
    assert ad.peak_bytes - ad.parts[base] < (full.peak_bytes - full.parts[base]) / 10
    # what each adds to this process depends on what it holds already (Blender 4.2's
    # experimental adaptive base is about 1.4 GB); the build below needs only the order
    rss = memory.budget().rss_bytes
    grow_full, grow_ad = full.growth_bytes(rss), ad.growth_bytes(rss)
    assert 0 < grow_ad < grow_full / 2
    # MemAvailable such that the adaptive build fits and the full one does not
    avail = (grow_full + grow_ad) / 2 / memory.HEADROOM
    monkeypatch.setenv("RTC_MEMORY_AVAILABLE_MB", str(avail / 2**20))
    res = B.build_scene(spec, heightmap=hm)
    assert res.terrain["rtc_method"] == "adaptive"
    assert [w for w in res.warnings if w.startswith("terrain.mesh: adaptive — the full mesh")]
    spec.terrain = dataclasses.replace(spec.terrain, mesh="full")
    with pytest.raises(memory.MemoryBudgetError) as ei:
        B.build_scene(spec, heightmap=hm)
    msg = str(ei.value)
    assert msg.startswith("terrain.mesh: the build would need about") and "MemAvailable" in msg
    assert "(full mesh)" in msg and "lower terrain.subdivision_render" in msg
    assert bpy.data.objects["RTC Terrain"]["rtc_method"] == "adaptive"   # nothing rebuilt
    monkeypatch.setenv("RTC_MEMORY_AVAILABLE_MB", "1")
    spec.terrain = dataclasses.replace(spec.terrain, mesh="adaptive")
    with pytest.raises(memory.MemoryBudgetError, match="lower image.width/height"):
        B.build_scene(spec, heightmap=hm)


def test_scene_file_mesh_field(tmp_path):
    spec = scene_io.load_scene(cp_scene_path())
    assert spec.terrain.mesh == "auto"
    spec.terrain = dataclasses.replace(spec.terrain, mesh="adaptive")
    back = scene_io.loads_scene(scene_io.dumps_scene(spec))
    assert back.terrain.mesh == "adaptive"
    from rtc_terrain.terrain_model.errors import SceneValidationError

    text = scene_io.dumps_scene(spec).replace('mesh = "adaptive"', 'mesh = "lod"')
    with pytest.raises(SceneValidationError, match="terrain.mesh: 'lod' must be one of"):
        scene_io.loads_scene(text)
