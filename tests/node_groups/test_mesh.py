"""The terrain mesh (node_groups/mesh.py): geometry, topology, UVs, modifiers, rebuilds."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import mesh as M  # noqa: E402
from rtc_terrain.node_groups.mesh import (DISPLACE_MODIFIER, SUBDIVISION_MODIFIER,  # noqa: E402
                                          build_terrain_object)
from rtc_terrain.terrain_model.errors import HeightmapError  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.terrain import decimate  # noqa: E402


pytestmark = pytest.mark.usefixtures("empty_blend")


def _hm(rows, cols, cell=2.5, seed=0, base=100.0, relief=40.0):
    rng = np.random.default_rng(seed)
    h = (base + relief * rng.random((rows, cols))).astype(np.float32)
    return Heightmap(h, cell, f"test {rows}x{cols}", "generated")


def _co(mesh):
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _expected(hm):
    rows, cols = hm.heights.shape
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    x = (c - (cols - 1) / 2.0) * hm.cell_size_m
    y = ((rows - 1) / 2.0 - r) * hm.cell_size_m
    z = hm.heights.astype(np.float64) - hm.heights.min()
    return np.stack([x, y, z], -1).reshape(-1, 3)


def _evaluated_co(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    me = obj.evaluated_get(dg).data
    return _co(me)


def _sorted_on_grid(a, step):
    """Rows of ``a`` ordered by their (x, y) lattice position of spacing ``step``."""
    a = np.asarray(a, np.float64)
    kx = np.round(a[:, 0] / step).astype(np.int64)
    ky = np.round(a[:, 1] / step).astype(np.int64)
    order = np.lexsort((ky, kx))
    assert len(set(zip(kx.tolist(), ky.tolist()))) == len(a)
    return a[order]


SHAPES = [(2, 2), (5, 7), (9, 4), (23, 6), (6, 23), (33, 33)]   # 22 rows: partial blocks


@pytest.mark.parametrize("rows,cols", SHAPES)
def test_one_vertex_per_sample_at_the_formula(rows, cols):
    hm = _hm(rows, cols)
    obj = build_terrain_object(hm)
    me = obj.data
    assert len(me.vertices) == rows * cols
    np.testing.assert_allclose(_co(me), _expected(hm), rtol=0, atol=2e-5)


@pytest.mark.parametrize("rows,cols", SHAPES)
def test_quads_edges_and_winding(rows, cols):
    hm = _hm(rows, cols)
    me = build_terrain_object(hm).data
    nf = (rows - 1) * (cols - 1)
    assert len(me.polygons) == nf
    assert len(me.loops) == 4 * nf
    assert len(me.edges) == rows * (cols - 1) + (rows - 1) * cols
    tot = np.empty(nf, np.int32)
    me.polygons.foreach_get("loop_total", tot)
    assert np.all(tot == 4)
    assert me.validate(verbose=False) is False          # nothing to fix
    # explicit edges = the ones Blender derives itself
    derived = bpy.data.meshes.new("derived")
    derived.vertices.add(len(me.vertices))
    derived.loops.add(len(me.loops))
    derived.polygons.add(nf)
    cv = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", cv)
    derived.loops.foreach_set("vertex_index", cv)
    derived.polygons.foreach_set("loop_start", np.arange(0, 4 * nf, 4, dtype=np.int32))
    derived.update(calc_edges=True)

    def edge_set(m):
        e = np.empty(len(m.edges) * 2, np.int32)
        m.edges.foreach_get("vertices", e)
        return set(map(tuple, np.sort(e.reshape(-1, 2), axis=1).tolist()))

    assert edge_set(me) == edge_set(derived)
    # every corner's edge joins it to the next corner
    ce = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("edge_index", ce)
    ev = np.empty(len(me.edges) * 2, np.int32)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(-1, 2)
    quads = cv.reshape(-1, 4)
    pairs = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], -1).reshape(-1, 2), axis=1)
    assert np.array_equal(np.sort(ev[ce], axis=1), pairs)
    # counter-clockwise seen from above: a flat map's normals point up
    flat = Heightmap(np.zeros((rows, cols), np.float32), 1.0)
    fm = build_terrain_object(flat, name="RTC Flat").data
    n = np.empty(len(fm.polygons) * 3, np.float32)
    fm.polygons.foreach_get("normal", n)
    np.testing.assert_allclose(n.reshape(-1, 3), [[0, 0, 1]] * len(fm.polygons), atol=1e-6)


@pytest.mark.parametrize("rows,cols", SHAPES)
def test_uv_map_spans_the_map(rows, cols):
    me = build_terrain_object(_hm(rows, cols)).data
    assert list(me.uv_layers.keys()) == ["UVMap"]
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers["UVMap"].data.foreach_get("uv", uv)
    cv = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", cv)
    r, c = np.divmod(cv, cols)
    np.testing.assert_allclose(uv.reshape(-1, 2)[:, 0], c / (cols - 1), atol=1e-7)
    np.testing.assert_allclose(uv.reshape(-1, 2)[:, 1], 1.0 - r / (rows - 1), atol=1e-7)


def test_centred_heights_above_lowest_and_smooth():
    hm = _hm(6, 11, cell=3.0)
    obj = build_terrain_object(hm)
    co = _co(obj.data)
    assert co[:, 0].min() == pytest.approx(-15.0) and co[:, 0].max() == pytest.approx(15.0)
    assert co[:, 1].min() == pytest.approx(-7.5) and co[:, 1].max() == pytest.approx(7.5)
    assert co[:, 2].min() == 0.0
    assert co[:, 2].max() == pytest.approx(hm.range_m, abs=1e-4)
    # row 0 is north: the first vertex is the north-west corner
    assert tuple(co[0, :2]) == (-15.0, 7.5)
    smooth = np.empty(len(obj.data.polygons), bool)
    obj.data.polygons.foreach_get("use_smooth", smooth)
    assert smooth.all()


def test_custom_properties_and_decimation():
    full = _hm(17, 17, cell=2.0)
    small, rms = decimate(full, 4)
    obj = build_terrain_object(small, decimation=(4, rms))
    assert obj["rtc_generated"] and obj.data["rtc_generated"]
    assert obj["rtc_rows"] == 5 and obj["rtc_cols"] == 5
    assert obj["rtc_cell_size_m"] == pytest.approx(8.0)
    assert obj["rtc_min_elevation_m"] == pytest.approx(small.min_m)
    assert obj["rtc_range_m"] == pytest.approx(small.range_m)
    assert obj["rtc_source"] == full.source
    assert obj["rtc_decimate"] == 4
    assert obj["rtc_decimate_rms_m"] == pytest.approx(rms) and rms > 0


def test_subdivision_modifier():
    obj = build_terrain_object(_hm(4, 5), subdivision_viewport=1, subdivision_render=3)
    mod = obj.modifiers[SUBDIVISION_MODIFIER]
    assert mod.type == "SUBSURF" and mod.subdivision_type == "CATMULL_CLARK"
    assert (mod.levels, mod.render_levels) == (1, 3)
    assert mod.use_limit_surface
    # one Catmull–Clark level on an r×c grid: (2r−1)(2c−1) vertices
    assert len(_evaluated_co(obj)) == 7 * 9


def test_too_small_map_is_an_rtc_error():
    with pytest.raises(HeightmapError, match="at least 2×2"):
        build_terrain_object(Heightmap(np.zeros((1, 5), np.float32)))
    assert len(bpy.data.objects) == 0 and len(bpy.data.meshes) == 0


def test_rebuild_in_place_keeps_transform_modifiers_and_materials():
    obj = build_terrain_object(_hm(5, 6))
    mesh_ptr = obj.data.as_pointer()
    obj.location = (10.0, -3.0, 2.0)
    obj.rotation_euler = (0.0, 0.0, 0.5)
    obj.scale = (2.0, 2.0, 1.0)
    user_mod = obj.modifiers.new("User Smooth", "SMOOTH")
    user_mat = bpy.data.materials.new("User Material")
    obj.data.materials.append(user_mat)
    matrix = obj.matrix_world.copy()

    hm2 = _hm(9, 4, cell=1.0, seed=3)
    obj2 = build_terrain_object(hm2)
    assert obj2 == obj
    assert obj2.data.as_pointer() == mesh_ptr          # same mesh datablock, refilled
    assert len(obj2.data.vertices) == 36
    np.testing.assert_allclose(_co(obj2.data), _expected(hm2), atol=2e-5)
    assert obj2.matrix_world == matrix
    assert [m.name for m in obj2.modifiers] == [SUBDIVISION_MODIFIER, user_mod.name]
    assert list(obj2.data.materials) == [user_mat]
    assert [o.name for o in bpy.data.objects] == ["RTC Terrain"]
    assert [m.name for m in bpy.data.meshes] == ["RTC Terrain"]
    assert list(obj2.data.uv_layers.keys()) == ["UVMap"]


def test_rebuild_replaces_a_foreign_mesh_and_removes_it_when_orphaned():
    obj = build_terrain_object(_hm(3, 3))
    foreign = bpy.data.meshes.new("Someone's mesh")
    old = obj.data
    obj.data = foreign
    bpy.data.meshes.remove(old)
    build_terrain_object(_hm(4, 4))
    assert obj.data.name == "RTC Terrain" and len(obj.data.vertices) == 16
    assert "Someone's mesh" not in bpy.data.meshes
    assert len(bpy.data.meshes) == 1


def test_name_taken_by_another_object_type():
    cam = bpy.data.objects.new("RTC Terrain", bpy.data.cameras.new("c"))
    bpy.context.scene.collection.objects.link(cam)
    from rtc_terrain.node_groups.errors import SetupError

    with pytest.raises(SetupError, match="'RTC Terrain' exists and is a camera, not a mesh"):
        build_terrain_object(_hm(3, 3))


def test_assign_material_takes_slot_zero_and_keeps_the_users():
    obj = build_terrain_object(_hm(3, 3))
    user_mat = bpy.data.materials.new("User")
    obj.data.materials.append(user_mat)
    rtc = bpy.data.materials.new("RTC Terrain")
    rtc["rtc_generated"] = True
    M.assign_material(obj, rtc)
    assert list(obj.data.materials) == [rtc, user_mat]
    rtc2 = bpy.data.materials.new("RTC Terrain 2")
    M.assign_material(obj, rtc2)                        # replaces the RTC one in place
    assert list(obj.data.materials) == [rtc2, user_mat]


# ---------------------------------------------------------------------------
# the alternative: geometry-nodes grid displaced by a float image
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("rows,cols,cell", [(2, 2, 1.0), (17, 9, 0.37), (33, 65, 30.0)])
@pytest.mark.parametrize("levels", [0, 1])
def test_displace_method_gives_the_same_surface(rows, cols, cell, levels):
    # Without subdivision the heights are bit-identical and x, y differ at most by the
    # Grid node's float32 rounding (1.5e-5 m for a 0.37 m cell). Subdividing meshes whose
    # vertices are numbered differently sums in another order, which rounds
    # differently by a few float32 ulps of the coordinates (1.8e-4 m at ±960 m).
    hm = _hm(rows, cols, cell=cell, relief=1234.5 if levels == 0 else 40.0)
    a = build_terrain_object(hm, name="RTC A", method="vertices",
                             subdivision_viewport=levels, subdivision_render=levels)
    b = build_terrain_object(hm, name="RTC B", method="displace",
                             subdivision_viewport=levels, subdivision_render=levels)
    assert len(b.data.vertices) == 0                    # the grid is made at evaluation
    ca, cb = _evaluated_co(a), _evaluated_co(b)
    assert ca.shape == cb.shape
    step = cell / 2 ** levels / 2        # the subdivided lattice is offset by half a cell for even sizes
    ulps = 0 if levels == 0 else 4 * float(np.spacing(np.float32(np.abs(ca).max())))
    np.testing.assert_allclose(_sorted_on_grid(cb, step), _sorted_on_grid(ca, step), rtol=0,
                               atol=1e-4 + ulps)

    dg = bpy.context.evaluated_depsgraph_get()
    eb = b.evaluated_get(dg).data
    assert "UVMap" in eb.uv_layers
    smooth = np.empty(len(eb.polygons), bool)
    eb.polygons.foreach_get("use_smooth", smooth)
    assert smooth.all()


def test_displace_material_and_switching_back():
    obj = build_terrain_object(_hm(5, 5), method="displace")
    mat = bpy.data.materials.new("RTC Terrain")
    M.assign_material(obj, mat)
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    em = obj.evaluated_get(dg).data
    idx = np.empty(len(em.polygons), np.int32)
    em.polygons.foreach_get("material_index", idx)
    assert {em.materials[i].original for i in set(idx.tolist())} == {mat}
    assert [m.name for m in obj.modifiers] == [DISPLACE_MODIFIER, SUBDIVISION_MODIFIER]
    group, image = M.displace_names("RTC Terrain")
    assert group in bpy.data.node_groups and image in bpy.data.images
    assert bpy.data.images[image].packed_file is not None     # survives a saved .blend
    build_terrain_object(_hm(5, 5), method="vertices")
    assert [m.name for m in obj.modifiers] == [SUBDIVISION_MODIFIER]
    assert group not in bpy.data.node_groups and image not in bpy.data.images
    assert len(obj.data.vertices) == 25 and list(obj.data.materials) == [mat]


def test_grid_arrays_match_what_is_written():
    hm = _hm(6, 4)
    arrays = M.grid_arrays(hm.heights, hm.cell_size_m)
    me = bpy.data.meshes.new("floor")
    M.write_grid_mesh(me, hm.heights, hm.cell_size_m, arrays=arrays)
    ref = build_terrain_object(hm).data
    for name, kind in (("position", "vector"), (".corner_vert", "value"),
                       (".edge_verts", "value"), ("UVMap", "vector")):
        a, b = me.attributes[name], ref.attributes[name]
        width = {"vector": 3 if name == "position" else 2}.get(kind, 2 if name == ".edge_verts" else 1)
        va = np.empty(len(a.data) * width, np.float32 if kind == "vector" else np.int32)
        vb = np.empty_like(va)
        a.data.foreach_get(kind, va)
        b.data.foreach_get(kind, vb)
        assert np.array_equal(va, vb), name
