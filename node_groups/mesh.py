"""The terrain mesh: one vertex per heightmap sample, smoothed by Catmull–Clark.

Geometry (object space, metres), for a map of ``rows × cols`` samples with
spacing ``cell``::

    x = (col − (cols − 1)/2) · cell        (east;  column 0 = west edge)
    y = ((rows − 1)/2 − row) · cell        (north; row 0 = north edge)
    z = height − min(height)               (metres above the lowest sample)

Vertex ``row · cols + col`` is sample (row, col). Faces are the
``(rows − 1) · (cols − 1)`` quads between neighbouring samples, wound
counter-clockwise seen from above (normals point up); a UV map "UVMap" spans
0..1 over the map (u east, v north); every face is smooth-shaded.

A Subdivision Surface modifier (Catmull–Clark, limit surface on) turns the
grid into the thesis's surface: on a regular grid the Catmull–Clark limit is
the uniform bicubic B-spline patch surface with the samples as control
points (spec §1). At the map border Catmull–Clark uses boundary rules (the
border interpolates a cubic B-spline of the border samples, corners fixed),
where RenderMan's ``PatchMesh`` simply ends one patch short; the interior is
the same surface.

Two ways to build it (``method``):

``"vertices"`` (default)
    positions, corners, edges and UVs computed with numpy and written with
    attribute ``foreach_set`` (one memcpy each; no per-vertex Python); the
    edges are written explicitly rather than derived (``calc_edges`` hashes
    every corner: at 1025² it alone took longer than the rest of the build).
``"displace"``
    the mesh datablock stays empty; a geometry-nodes modifier makes a Grid
    and offsets it by the heights stored in a float image (nearest-pixel
    lookup at the pixel centres, so the heights are the samples exactly; the
    image is packed, as 32-bit EXR, so a saved .blend keeps it). Same
    surface: without subdivision the evaluated positions equal the
    "vertices" mesh within 1e-4 m (heights bit-identical, x/y within the
    Grid node's float32 rounding, 1.5e-5 m for a 0.37 m cell); subdivided,
    within a few float32 ulps of the coordinates (1.8e-4 m at ±960 m), as
    the vertex order differs — see ``tests/node_groups/test_mesh.py``. Its cost moves from building to every depsgraph
    evaluation, renders included. Measured on 2 shared CPUs
    (``benchmarks/bench_import.py``: load + build + evaluation, subdivision
    off, medians of 5 fresh processes, three runs): 1025² 0.18–0.26 s
    "vertices" vs 0.16–0.33 s "displace", 4097² 3.2–3.9 s vs 3.0–6.1 s — a
    tie within the noise; but peak memory growth is 2.2 GB vs 2.7 GB at
    4097², and every render evaluates "displace" again (about +1.5 s a
    render at 2049²). So "vertices" stays the default; it also keeps
    vertex i = sample i.

Rebuilding with the same name refills the existing object's mesh in place:
no ``.001`` datablocks, the object's transform, the user's modifiers and
material slots are kept.
"""

from __future__ import annotations

import numpy as np

import bpy

from ..terrain_model.dicing import MAX_QUADS, coarse_indices
from ..terrain_model.errors import HeightmapError
from ..terrain_model.heightmap import Heightmap, cell_pair
from .datablocks import TAG, is_rtc, tag
from .objects import get_or_create_object

__all__ = ["build_terrain_object", "grid_arrays", "terrain_positions", "write_grid_mesh",
           "SUBDIVISION_MODIFIER", "DISPLACE_MODIFIER", "UV_NAME", "METHODS",
           "displace_names", "height_texture_name", "set_subdivision", "assign_material",
           "write_coarse_grid"]

#: Name of the modifier RTC manages on the terrain object.
SUBDIVISION_MODIFIER = "RTC Subdivision"
DISPLACE_MODIFIER = "RTC Displace"
SET_MATERIAL_NODE = "RTC Set Material"
UV_NAME = "UVMap"
METHODS = ("vertices", "displace", "adaptive")

_F32 = np.float32
_I32 = np.int32
#: Rows of quads per block in the blocked array builders (a block stays in cache).
_BLOCK_ROWS = 16
_BLOCK_ROWS_UV = 4
#: Attributes ``vertices.add``/``edges.add``/``polygons.add`` create that a terrain does not need.
_SELECTION_ATTRIBUTES = (".select_vert", ".select_edge", ".select_poly")


# ---------------------------------------------------------------------------
# numpy: the grid's arrays
# ---------------------------------------------------------------------------


def terrain_positions(heights: np.ndarray, cell_size_m, out: np.ndarray | None = None) -> np.ndarray:
    """Vertex positions, float32 (rows·cols, 3), row-major (vertex = row·cols + col).

    ``cell_size_m``: metres, one spacing (square cells) or (east-west, north-south).
    x, y from the formula in the module docstring (computed in float64, rounded
    once); z = heights − min(heights) in float32 (metres above the lowest sample).
    ``out``: optional float32 buffer of rows·cols·3 elements to fill.
    """
    h = np.asarray(heights, dtype=_F32)
    rows, cols = h.shape
    dx, dy = cell_pair(cell_size_m)
    co = np.empty((rows, cols, 3), _F32) if out is None else out.reshape(rows, cols, 3)
    co[:, :, 0] = ((np.arange(cols, dtype=np.float64) - (cols - 1) / 2.0) * dx)[None, :]
    co[:, :, 1] = (((rows - 1) / 2.0 - np.arange(rows, dtype=np.float64)) * dy)[:, None]
    np.subtract(h, h.min(), out=co[:, :, 2])
    return co.reshape(-1, 3)


# The topology arrays below are written straight into ``out`` (in the build,
# one reused scratch buffer whose pages are already mapped), by broadcast
# operations with long contiguous inner loops, or in row blocks that stay in
# cache: at 4097² page faults, strided passes and short inner loops cost more
# than the arithmetic.


def _corner_verts(rows: int, cols: int, out: np.ndarray | None = None) -> np.ndarray:
    """int32 (F·4): per quad (r, c) the vertices NW, SW, SE, NE (counter-clockwise from above)."""
    q = np.empty((rows - 1, cols - 1, 4), _I32) if out is None else out.reshape(rows - 1, cols - 1, 4)
    row0 = (np.arange(rows - 1, dtype=_I32) * _I32(cols))[:, None, None]
    col_k = (np.arange(cols - 1, dtype=_I32)[:, None]
             + np.array([0, cols, cols + 1, 1], dtype=_I32)[None, :])[None, :, :]
    np.add(row0, col_k, out=q)
    return q.reshape(-1)


def _edge_count(rows: int, cols: int) -> int:
    return rows * (cols - 1) + (rows - 1) * cols


def _edge_verts(rows: int, cols: int, out: np.ndarray | None = None) -> np.ndarray:
    """int32 (E·2): the west→east edges (row-major, rows·(cols−1)), then the north→south ones."""
    nh = rows * (cols - 1)
    ev = np.empty(2 * _edge_count(rows, cols), _I32) if out is None else out[:2 * _edge_count(rows, cols)]
    c = np.arange(cols, dtype=_I32)
    np.add((np.arange(rows, dtype=_I32) * _I32(cols))[:, None, None],
           (c[:-1, None] + np.array([0, 1], _I32)[None, :])[None, :, :],
           out=ev[:2 * nh].reshape(rows, cols - 1, 2))
    np.add((np.arange(rows - 1, dtype=_I32) * _I32(cols))[:, None, None],
           (c[:, None] + np.array([0, cols], _I32)[None, :])[None, :, :],
           out=ev[2 * nh:].reshape(rows - 1, cols, 2))
    return ev


def _corner_edges(rows: int, cols: int, out: np.ndarray | None = None) -> np.ndarray:
    """int32 (F·4): corner k of a quad is the edge from its vertex k to vertex k+1.

    NW→SW (west side: north→south edge (r, c) = nh + r·cols + c), SW→SE (south:
    west→east edge (r+1, c)), SE→NE (east: north→south edge (r, c+1)), NE→NW
    (north: west→east edge (r, c) = r·(cols−1) + c) — indices as in
    :func:`_edge_verts`, nh = rows·(cols−1). Per row of quads that is
    ``pattern + r·(cols−1) + (nh + r)·[1, 0, 1, 0]``, written in row blocks
    (contiguous passes that stay in cache).
    """
    nh = rows * (cols - 1)
    q = np.empty((rows - 1, (cols - 1) * 4), _I32) if out is None else out.reshape(rows - 1, (cols - 1) * 4)
    c = np.arange(cols - 1, dtype=_I32)
    pattern = (c[:, None] + np.array([0, cols - 1, 1, 0], _I32)[None, :]).reshape(-1)
    west_east = np.tile(np.array([1, 0, 1, 0], _I32), cols - 1)
    r = np.arange(rows - 1, dtype=_I32)
    north = r * _I32(cols - 1)
    vertical = _I32(nh) + r
    for r0 in range(0, rows - 1, _BLOCK_ROWS):
        r1 = min(r0 + _BLOCK_ROWS, rows - 1)
        part = q[r0:r1]
        np.multiply(vertical[r0:r1, None], west_east[None, :], out=part)
        part += pattern[None, :]
        part += north[r0:r1, None]
    return q.reshape(-1)


def _corner_uvs(rows: int, cols: int, out: np.ndarray | None = None) -> np.ndarray:
    """float32 (F·4·2): u = col/(cols−1) (east), v = 1 − row/(rows−1) (north).

    Each corner's (u, v) is handled as one uint64 (u's float32 bits low, v's
    high), in row blocks so every pass is contiguous and in cache: a row of
    quads is ``u-part + v[r] + (v[r+1] − v[r])·[0, 1, 1, 0]`` (integer
    arithmetic modulo 2⁶⁴, so every value is exactly u or v again).
    """
    u = (np.arange(cols, dtype=np.float64) / (cols - 1)).astype(_F32).view(np.uint32).astype(np.uint64)
    v = ((1.0 - np.arange(rows, dtype=np.float64) / (rows - 1)).astype(_F32).view(np.uint32)
         .astype(np.uint64) << np.uint64(32))
    step = v[1:] - v[:-1]                      # wraps; exact after the addition
    u_part = u[np.arange(cols - 1)[:, None] + np.array([0, 0, 1, 1])[None, :]].reshape(-1)
    south = np.tile(np.array([0, 1, 1, 0], np.uint64), cols - 1)   # SW, SE take row r+1's v
    n_row = (cols - 1) * 4
    n = (rows - 1) * n_row * 2
    buf = np.empty(n, _F32) if out is None else out[:n]
    q = buf.view(np.uint64).reshape(rows - 1, n_row)
    tmp = np.empty((_BLOCK_ROWS_UV, n_row), np.uint64)
    with np.errstate(over="ignore"):
        for r0 in range(0, rows - 1, _BLOCK_ROWS_UV):
            r1 = min(r0 + _BLOCK_ROWS_UV, rows - 1)
            part, t = q[r0:r1], tmp[:r1 - r0]
            np.add(u_part[None, :], v[r0:r1, None], out=part)
            np.multiply(step[r0:r1, None], south[None, :], out=t)
            part += t
    return buf


def grid_arrays(heights: np.ndarray, cell_size_m) -> dict:
    """All arrays of the terrain grid (what :func:`write_grid_mesh` writes), for a benchmark.

    Keys: ``position`` float32 (N·3), ``corner_vert`` int32 (F·4),
    ``loop_start`` int32 (F), ``edge_verts`` int32 (E·2), ``corner_edge``
    int32 (F·4), ``uv`` float32 (F·4·2).
    """
    rows, cols = np.shape(heights)
    return {
        "position": terrain_positions(heights, cell_size_m).reshape(-1),
        "corner_vert": _corner_verts(rows, cols),
        "loop_start": np.arange(0, 4 * (rows - 1) * (cols - 1), 4, dtype=_I32),
        "edge_verts": _edge_verts(rows, cols),
        "corner_edge": _corner_edges(rows, cols),
        "uv": _corner_uvs(rows, cols),
    }


# ---------------------------------------------------------------------------
# bpy: writing the mesh
# ---------------------------------------------------------------------------


def _check_shape(heightmap: Heightmap) -> None:
    """A Blender mesh indexes its corners with 32-bit ints (a Heightmap is ≥ 2×2 already)."""
    if heightmap.rows * heightmap.cols >= 2 ** 31 // 4:
        raise HeightmapError(heightmap.source or "heightmap",
                             f"has {heightmap.rows}×{heightmap.cols} samples, more than a "
                             "Blender mesh can index", "decimate it (terrain.decimate)")


def _drop_selection_attributes(mesh) -> None:
    for name in _SELECTION_ATTRIBUTES:
        attr = mesh.attributes.get(name)
        if attr is not None:
            mesh.attributes.remove(attr)


def write_grid_mesh(mesh, heights: np.ndarray, cell_size_m, *, arrays: dict | None = None):
    """Fill an **empty** mesh with the terrain grid of ``heights`` (float32 (rows, cols), metres).

    Every array is computed into one reused scratch buffer (the size of the
    largest, the UVs: F·8 float32) and written with one attribute
    ``foreach_set`` before the next is made, so the peak memory is the mesh
    plus that buffer. ``arrays`` (from :func:`grid_arrays`) writes precomputed
    arrays instead (the benchmark's floor).
    """
    rows, cols = np.shape(heights)
    nv = rows * cols
    nf = (rows - 1) * (cols - 1)
    ne = _edge_count(rows, cols)

    mesh.vertices.add(nv)
    mesh.edges.add(ne)
    mesh.loops.add(4 * nf)
    mesh.polygons.add(nf)
    _drop_selection_attributes(mesh)
    uv_name = mesh.attributes.new(UV_NAME, "FLOAT2", "CORNER").name   # a corner FLOAT2 is a UV map
    attrs = mesh.attributes
    if arrays is None:
        scratch = np.empty(max(8 * nf, 3 * nv, 2 * ne), _F32)
        ints = scratch.view(_I32)
        a = {
            "uv": lambda: _corner_uvs(rows, cols, out=scratch),
            "corner_vert": lambda: _corner_verts(rows, cols, out=ints[:4 * nf]),
            "corner_edge": lambda: _corner_edges(rows, cols, out=ints[:4 * nf]),
            "edge_verts": lambda: _edge_verts(rows, cols, out=ints),
            "loop_start": lambda: np.multiply(np.arange(nf, dtype=_I32), _I32(4), out=ints[:nf]),
            "position": lambda: terrain_positions(heights, cell_size_m, out=scratch[:3 * nv]).reshape(-1),
        }
        get = lambda key: a[key]()  # noqa: E731
    else:
        get = arrays.__getitem__
    attrs[uv_name].data.foreach_set("vector", get("uv"))
    attrs[".corner_vert"].data.foreach_set("value", get("corner_vert"))
    attrs[".corner_edge"].data.foreach_set("value", get("corner_edge"))
    attrs[".edge_verts"].data.foreach_set("value", get("edge_verts"))
    mesh.polygons.foreach_set("loop_start", get("loop_start"))
    attrs["position"].data.foreach_set("vector", get("position"))
    uv_layer = mesh.uv_layers[uv_name]
    uv_layer.active = True
    uv_layer.active_render = True
    mesh.shade_smooth()
    mesh.update()
    return mesh


def write_coarse_grid(mesh, heights: np.ndarray, cell_size_m,
                      max_quads: int = MAX_QUADS) -> tuple:
    """Fill an empty ``mesh`` with the coarse grid of ``heights``; returns the (row, column)
    index arrays it kept. Positions and UVs are the full grid's at those samples (the kept
    spacing is uneven at the last row and column, so both are computed from the indices)."""
    rows, cols = heights.shape
    ir, ic = coarse_indices(rows, max_quads), coarse_indices(cols, max_quads)
    sub = np.ascontiguousarray(heights[np.ix_(ir, ic)], dtype=_F32)
    arrays = grid_arrays(sub, cell_size_m)
    dx, dy = cell_pair(cell_size_m)
    co = arrays["position"].reshape(len(ir), len(ic), 3)
    co[:, :, 0] = ((ic - (cols - 1) / 2.0) * dx)[None, :]
    co[:, :, 1] = (((rows - 1) / 2.0 - ir) * dy)[:, None]
    co[:, :, 2] = sub - _F32(np.min(heights))
    u = (ic / (cols - 1)).astype(_F32)
    v = (1.0 - ir / (rows - 1)).astype(_F32)
    uv_vert = np.stack(np.broadcast_arrays(u[None, :], v[:, None]), axis=-1).reshape(-1, 2)
    arrays["uv"] = uv_vert[arrays["corner_vert"]].reshape(-1)   # per corner, by its vertex
    write_grid_mesh(mesh, sub, cell_size_m, arrays=arrays)
    return ir, ic



# ---------------------------------------------------------------------------
# "displace": geometry nodes Grid + heights image
# ---------------------------------------------------------------------------


def height_texture_name(name: str) -> str:
    """The image (a file in the cache) that ``method="adaptive"`` displaces object ``name`` by."""
    return f"{name} Height Texture"


def displace_names(name: str) -> tuple[str, str]:
    """(node group name, image name) used by ``method="displace"`` for object ``name``."""
    return f"{name} Displace", f"{name} Heights"


def _heights_image(image_name: str, z: np.ndarray):
    """A float image holding z (metres) in R, G and B; row 0 of the image = south edge."""
    rows, cols = z.shape
    img = bpy.data.images.get(image_name)
    if img is not None and (tuple(img.size) != (cols, rows) or not img.is_float):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(image_name, cols, rows, alpha=False, float_buffer=True,
                                  is_data=True)
    tag(img)
    img.colorspace_settings.is_data = True
    px = np.ones((rows, cols, 4), _F32)
    south_up = z[::-1]
    px[..., 0] = south_up
    px[..., 1] = south_up
    px[..., 2] = south_up
    img.pixels.foreach_set(px.reshape(-1))
    del px
    img.update()
    # Packed, so that a saved .blend keeps the heights (packed float images are EXR, 32-bit).
    img.pack()
    return img


def _displace_group(group_name: str, image, rows: int, cols: int, cell: tuple, material=None):
    ng = bpy.data.node_groups.get(group_name)
    if ng is not None and ng.bl_idname != "GeometryNodeTree":
        raise HeightmapError(group_name, "a node group of this name exists and is not geometry nodes",
                             "rename it")
    if ng is None:
        ng = bpy.data.node_groups.new(group_name, "GeometryNodeTree")
    tag(ng)
    ng.nodes.clear()
    ng.interface.clear()
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    if hasattr(ng, "is_modifier"):
        ng.is_modifier = True
    n = ng.nodes
    link = ng.links.new
    n.new("NodeGroupInput")
    gout = n.new("NodeGroupOutput")
    grid = n.new("GeometryNodeMeshGrid")
    dx, dy = cell
    grid.inputs["Size X"].default_value = (cols - 1) * dx
    grid.inputs["Size Y"].default_value = (rows - 1) * dy
    grid.inputs["Vertices X"].default_value = cols
    grid.inputs["Vertices Y"].default_value = rows
    pos = n.new("GeometryNodeInputPosition")
    # Image lookup at the pixel centre of sample (row, col): u = 0.5 + x/(cols·cell), v = 0.5 + y/(rows·cell)
    to_uv = n.new("ShaderNodeVectorMath")
    to_uv.operation = "MULTIPLY_ADD"
    to_uv.inputs[1].default_value = (1.0 / (cols * dx), 1.0 / (rows * dy), 0.0)
    to_uv.inputs[2].default_value = (0.5, 0.5, 0.0)
    tex = n.new("GeometryNodeImageTexture")
    tex.interpolation = "Closest"
    tex.extension = "EXTEND"
    tex.inputs["Image"].default_value = image
    sep = n.new("FunctionNodeSeparateColor")
    comb = n.new("ShaderNodeCombineXYZ")
    setpos = n.new("GeometryNodeSetPosition")
    store = n.new("GeometryNodeStoreNamedAttribute")
    store.data_type = "FLOAT2"
    store.domain = "CORNER"
    store.inputs["Name"].default_value = UV_NAME
    smooth = n.new("GeometryNodeSetShadeSmooth")
    # A Grid made by geometry nodes has no materials of its own: the object's
    # material goes in here (see assign_material).
    setmat = n.new("GeometryNodeSetMaterial")
    setmat.name = SET_MATERIAL_NODE
    setmat.inputs["Material"].default_value = material
    link(pos.outputs["Position"], to_uv.inputs[0])
    link(to_uv.outputs["Vector"], tex.inputs["Vector"])
    link(tex.outputs["Color"], sep.inputs[0])
    link(sep.outputs[0], comb.inputs["Z"])
    link(grid.outputs["Mesh"], setpos.inputs["Geometry"])
    link(comb.outputs["Vector"], setpos.inputs["Offset"])
    link(setpos.outputs["Geometry"], store.inputs["Geometry"])
    link(grid.outputs["UV Map"], store.inputs["Value"])
    link(store.outputs["Geometry"], smooth.inputs["Geometry"])
    link(smooth.outputs["Geometry"], setmat.inputs["Geometry"])
    link(setmat.outputs["Geometry"], gout.inputs[0])
    return ng


def _remove_displace(obj, name: str) -> None:
    mod = obj.modifiers.get(DISPLACE_MODIFIER)
    if mod is not None:
        obj.modifiers.remove(mod)
    group_name, image_name = displace_names(name)
    ng = bpy.data.node_groups.get(group_name)
    if ng is not None and is_rtc(ng) and ng.users == 0:
        bpy.data.node_groups.remove(ng)
    img = bpy.data.images.get(image_name)
    if img is not None and is_rtc(img) and img.users == 0:
        bpy.data.images.remove(img)


# ---------------------------------------------------------------------------
# the object
# ---------------------------------------------------------------------------


def set_subdivision(obj, viewport: int, render: int):
    """Get or add the RTC Subdivision Surface modifier and set every option explicitly."""
    mod = obj.modifiers.get(SUBDIVISION_MODIFIER)
    if mod is not None and mod.type != "SUBSURF":
        obj.modifiers.remove(mod)
        mod = None
    if mod is None:
        mod = obj.modifiers.new(SUBDIVISION_MODIFIER, "SUBSURF")
    mod.subdivision_type = "CATMULL_CLARK"
    mod.levels = int(viewport)
    mod.render_levels = int(render)
    mod.quality = 3
    mod.use_limit_surface = True
    mod.uv_smooth = "PRESERVE_BOUNDARIES"
    mod.boundary_smooth = "ALL"
    mod.use_creases = False
    mod.use_custom_normals = False
    mod.show_only_control_edges = True
    if hasattr(mod, "use_adaptive_subdivision"):        # Blender ≥ 5.0 (adaptive.py turns it on)
        mod.use_adaptive_subdivision = False
    elif hasattr(obj.cycles, "use_adaptive_subdivision"):
        obj.cycles.use_adaptive_subdivision = False
    return mod


def _order_modifiers(obj) -> None:
    """RTC Displace first, RTC Subdivision right after it; the user's others keep their order."""
    mods = obj.modifiers
    target = 0
    for name in (DISPLACE_MODIFIER, SUBDIVISION_MODIFIER):
        idx = mods.find(name)
        if idx < 0:
            continue
        if idx != target:
            mods.move(idx, target)
        target += 1


def _object_for(name: str, collection):
    """The terrain object ``name`` (``objects.get_or_create_object``) and its emptied mesh."""
    obj = get_or_create_object(name, "MESH", collection or bpy.context.scene.collection)
    mesh = obj.data
    if len(mesh.vertices) or len(mesh.polygons):
        mesh.clear_geometry()          # in place: keeps the datablock and its material slots
    return obj, mesh


def build_terrain_object(heightmap: Heightmap, *, name: str = "RTC Terrain", collection=None,
                         subdivision_viewport: int = 1, subdivision_render: int = 2,
                         method: str = "vertices", decimation: tuple = (1, 0.0)):
    """Build (or rebuild in place) the terrain object for ``heightmap``.

    Parameters
    ----------
    heightmap : Heightmap
        float32 heights in metres, (rows, cols) ≥ (2, 2), row 0 = north.
    name : str
        Object (and mesh) name. An existing mesh object of this name is reused:
        its mesh is refilled, its transform, other modifiers and materials kept.
    collection : bpy.types.Collection, optional
        Where a new object is linked (default: the context scene's collection).
    subdivision_viewport, subdivision_render : int
        Catmull–Clark levels of the "RTC Subdivision" modifier (0..6).
    method : {"vertices", "displace", "adaptive"}
        How the grid is made (see the module docstring; "adaptive": ``adaptive.py``).
    decimation : (int, float)
        (factor, RMS height error in metres) of a :func:`~..terrain_model.terrain.decimate`
        already applied to ``heightmap``; recorded on the object.

    Returns
    -------
    bpy.types.Object
        With custom properties ``rtc_generated``, ``rtc_min_elevation_m``,
        ``rtc_max_elevation_m``, ``rtc_range_m``, ``rtc_cell_size_m`` (east-west),
        ``rtc_cell_size_y_m`` (north-south), ``rtc_rows``,
        ``rtc_cols``, ``rtc_source``, ``rtc_format``, ``rtc_method``,
        ``rtc_decimate``, ``rtc_decimate_rms_m``.
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not one of {METHODS}")
    _check_shape(heightmap)
    heights = heightmap.heights
    cell = heightmap.cell_xy_m
    obj, mesh = _object_for(name, collection)
    if method == "vertices":
        _remove_displace(obj, name)
        write_grid_mesh(mesh, heights, cell)
    elif method == "adaptive":
        from . import adaptive

        _remove_displace(obj, name)
        write_coarse_grid(mesh, heights, cell)
        adaptive.heights_image(height_texture_name(name), adaptive.height_texture(heights))
    else:
        rows, cols = heights.shape
        z = np.subtract(heights, heights.min(), dtype=_F32)
        group_name, image_name = displace_names(name)
        image = _heights_image(image_name, z)
        del z
        first = mesh.materials[0] if len(mesh.materials) else None
        ng = _displace_group(group_name, image, rows, cols, cell, first)
        mod = obj.modifiers.get(DISPLACE_MODIFIER)
        if mod is not None and mod.type != "NODES":
            obj.modifiers.remove(mod)
            mod = None
        if mod is None:
            mod = obj.modifiers.new(DISPLACE_MODIFIER, "NODES")
        mod.node_group = ng
        mesh.update()
    mod = set_subdivision(obj, subdivision_viewport, subdivision_render)
    _order_modifiers(obj)

    lo, hi = heightmap.min_m, heightmap.max_m
    factor, rms = decimation
    props = {
        TAG: True,
        "rtc_min_elevation_m": lo,
        "rtc_max_elevation_m": hi,
        "rtc_range_m": hi - lo,
        "rtc_cell_size_m": cell[0],
        "rtc_cell_size_y_m": cell[1],
        "rtc_rows": heightmap.rows,
        "rtc_cols": heightmap.cols,
        "rtc_source": str(heightmap.source),
        "rtc_format": str(heightmap.format),
        "rtc_method": method,
        "rtc_decimate": int(factor),
        "rtc_decimate_rms_m": float(rms),
    }
    for key, value in props.items():
        obj[key] = value
    if method == "adaptive":
        adaptive.set_adaptive_subdivision(obj, obj.users_scene[0] if obj.users_scene
                                          else bpy.context.scene, mod)
    return obj


def assign_material(obj, material) -> None:
    """Make ``material`` the terrain's material (slot 0), keeping the user's other slots.

    An RTC material already in a slot is replaced there; otherwise slot 0 is
    taken and a non-RTC material that held it moves to a new slot at the end.
    With ``method="displace"`` the geometry-nodes Set Material node gets it too
    (a generated Grid carries no materials of its own).
    """
    mats = obj.data.materials
    if len(mats) == 0:
        mats.append(material)
    else:
        for k, m in enumerate(mats):
            if m is material:
                break
            if m is not None and is_rtc(m):
                mats[k] = material
                break
        else:
            displaced = mats[0]
            mats[0] = material
            if displaced is not None:
                mats.append(displaced)
    mod = obj.modifiers.get(DISPLACE_MODIFIER)
    if mod is not None and mod.type == "NODES" and mod.node_group is not None:
        node = mod.node_group.nodes.get(SET_MATERIAL_NODE)
        if node is not None:
            node.inputs["Material"].default_value = material
    from . import adaptive

    if obj.get("rtc_method") == "adaptive":
        image = bpy.data.images.get(height_texture_name(obj.name))
        adaptive.attach_displacement(material, image, int(obj["rtc_rows"]), int(obj["rtc_cols"]))
    else:
        adaptive.detach_displacement(material)
