"""Tiny Cycles test renders with shader AOVs (cycles-nodes.md §9–§10).

Scene helpers for the material tests: a triangulated, smooth-shaded grid
terrain made from a height array, an orthographic camera looking straight
down, and a render to a 32-bit float multilayer EXR whose passes (Combined and
every AOV) are read back with OpenImageIO — every part of the multi-part file
Blender 5.0 writes.

Settings for pixel-exact comparison: Cycles CPU, 1 sample, no adaptive
sampling, no denoising, BOX filter 0.01 px, view transform Standard, look
None, exposure 0, gamma 1.
"""

from __future__ import annotations

import pathlib

import bpy
import numpy as np

F32 = np.float32


def reset_blender() -> None:
    """Empty factory state (no objects, one scene "Scene", view layer "ViewLayer")."""
    bpy.ops.wm.read_factory_settings(use_empty=True)


def test_heights(n: int = 49, size_m: float = 24.0) -> tuple[np.ndarray, float]:
    """A varied height field (metres) on n×n samples: tilted, ridged, bumpy, min 0."""
    cell = size_m / (n - 1)
    x = (np.arange(n) - (n - 1) / 2) * cell
    X, Y = np.meshgrid(x, x)
    z = (0.25 * X + 0.1 * Y
         + 3.0 * np.sin(0.35 * X + 0.4) * np.cos(0.28 * Y - 0.3)
         + 2.0 * np.sin(0.55 * Y + 0.45 * X) ** 2
         + 4.0 * np.exp(-((X - 3.0) ** 2 + (Y + 2.0) ** 2) / 10.0))
    return z - z.min(), cell


def make_terrain(heights: np.ndarray, cell_m: float, name: str = "RTC Test Terrain",
                 smooth: bool = True):
    """A triangulated grid mesh object (smooth or flat shaded); z = heights − min, centred.

    Vertex (r, c) sits at x = (c − (n−1)/2)·cell, y = (r − (m−1)/2)·cell.
    Triangles per cell: (00, 10, 11) and (00, 11, 01) in (c, r) offsets.
    """
    z = np.asarray(heights, dtype=np.float64)
    z = z - z.min()
    rows, cols = z.shape
    xs = (np.arange(cols) - (cols - 1) / 2) * cell_m
    ys = (np.arange(rows) - (rows - 1) / 2) * cell_m
    X, Y = np.meshgrid(xs, ys)
    verts = np.stack([X, Y, z], axis=-1).reshape(-1, 3)
    idx = np.arange(rows * cols).reshape(rows, cols)
    v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    v01, v11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], tris.tolist())
    mesh.update()
    mesh.polygons.foreach_set("use_smooth", np.full(len(mesh.polygons), bool(smooth)))
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def mesh_surface(obj) -> dict:
    """Grid facts of a :func:`make_terrain` object (object space, float64)."""
    me = obj.data
    n = len(me.vertices)
    co = np.empty(n * 3)
    me.vertices.foreach_get("co", co)
    nrm = np.empty(n * 3)
    me.vertices.foreach_get("normal", nrm)
    co = co.reshape(-1, 3)
    cols = int(np.sum(np.isclose(co[:, 1], co[0, 1])))
    rows = n // cols
    return {"co": co.reshape(rows, cols, 3), "normal": nrm.reshape(rows, cols, 3),
            "x0": co[0, 0], "y0": co[0, 1], "cell": co[1, 0] - co[0, 0]}


def interpolate_surface(surf: dict, xy: np.ndarray):
    """Height and smooth normal (barycentric over :func:`make_terrain` triangles) at xy."""
    cell = surf["cell"]
    co, nrm = surf["co"], surf["normal"]
    rows, cols = co.shape[:2]
    u = (xy[..., 0] - surf["x0"]) / cell
    v = (xy[..., 1] - surf["y0"]) / cell
    c = np.clip(np.floor(u).astype(int), 0, cols - 2)
    r = np.clip(np.floor(v).astype(int), 0, rows - 2)
    fu, fv = u - c, v - r
    lower = fu >= fv  # triangle (00, 10, 11)
    w00 = np.where(lower, 1 - fu, 1 - fv)
    w10 = np.where(lower, fu - fv, 0.0)
    w11 = np.where(lower, fv, fu)
    w01 = np.where(lower, 0.0, fv - fu)

    def at(a):
        return (w00[..., None] * a[r, c] + w10[..., None] * a[r, c + 1]
                + w11[..., None] * a[r + 1, c + 1] + w01[..., None] * a[r + 1, c])

    n = at(nrm)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return at(co)[..., 2], n


def add_ortho_camera(target_world, ortho_scale: float, height: float = 200.0):
    """Orthographic camera straight down (−Z) over ``target_world`` (x, y)."""
    cam = bpy.data.cameras.new("RTC Test Camera")
    cam.type = "ORTHO"
    cam.ortho_scale = ortho_scale
    cam.clip_start = 0.1
    cam.clip_end = 1000.0
    obj = bpy.data.objects.new("RTC Test Camera", cam)
    obj.location = (target_world[0], target_world[1], height)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def add_sun(direction_to_sun=(0.3, -0.4, 0.87), strength: float = 3.0):
    sun = bpy.data.lights.new("RTC Test Sun", "SUN")
    sun.energy = strength
    sun.angle = 0.0
    obj = bpy.data.objects.new("RTC Test Sun", sun)
    d = np.asarray(direction_to_sun, float)
    d /= np.linalg.norm(d)
    # A sun shines along its local −Z: rotate +Z onto d.
    from mathutils import Vector
    obj.rotation_euler = Vector(d).to_track_quat("Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    return obj


def set_black_world(scene) -> None:
    world = bpy.data.worlds.new("RTC Test World")
    world.color = (0.0, 0.0, 0.0)
    if world.node_tree is not None:
        bg = world.node_tree.nodes.get("Background")
        if bg is not None:
            bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
            bg.inputs["Strength"].default_value = 0.0
    scene.world = world


def configure_exact_render(scene, resolution: int = 48) -> None:
    """Cycles CPU, 1 sample at the pixel centre, float EXR output of all passes."""
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = 1
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 0.01
    cy.max_bounces = 0
    cy.use_light_tree = False
    scene.render.resolution_x = resolution
    scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 2
    scene.render.use_persistent_data = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    cy.film_exposure = 1.0
    im = scene.render.image_settings
    if hasattr(im, "media_type"):
        im.media_type = "MULTI_LAYER_IMAGE"
    else:
        im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def read_exr_passes(path) -> dict:
    """Every channel of every part of an EXR, grouped by pass: {pass: (H, W, C) float32}.

    Channel names "ViewLayer.rtc_pos.R" → pass "rtc_pos"; Combined is "Combined".
    Rows are as stored: the top row of the image first.
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot open {path}: {oiio.geterror()}")
    channels = {}
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            data = inp.read_image(sub, 0, 0, spec.nchannels, "float")
            data = np.asarray(data, dtype=F32).reshape(spec.height, spec.width, spec.nchannels)
            for k, cname in enumerate(spec.channelnames):
                channels[cname] = data[..., k]
            sub += 1
    finally:
        inp.close()
    passes: dict = {}
    for cname, arr in channels.items():
        parts = cname.split(".")
        pass_name = parts[-2] if len(parts) >= 2 else "Combined"
        chan = parts[-1]
        passes.setdefault(pass_name, {})[chan] = arr
    out = {}
    order = {"R": 0, "G": 1, "B": 2, "A": 3, "X": 0, "Y": 1, "Z": 2, "V": 0}
    for pass_name, chans in passes.items():
        keys = sorted(chans, key=lambda k: order.get(k, 9))
        out[pass_name] = np.stack([chans[k] for k in keys], axis=-1)
    return out


def render_passes(scene, directory) -> dict:
    """Render the scene's camera view and return :func:`read_exr_passes` of the result."""
    path = pathlib.Path(directory) / "probe.exr"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    if not path.exists():
        cands = sorted(pathlib.Path(directory).glob("probe*.exr"))
        if not cands:
            raise FileNotFoundError(f"render wrote no EXR into {directory}")
        path = cands[0]
    return read_exr_passes(path)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between (unnormalised) vectors, degrees, float64."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    c = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


# ---------------------------------------------------------------------------
# Bump helpers
# ---------------------------------------------------------------------------

def triangle_normals(surf: dict, xy: np.ndarray) -> np.ndarray:
    """Object-space true (face) normal of the :func:`make_terrain` triangle under xy."""
    co, cell = surf["co"], surf["cell"]
    rows, cols = co.shape[:2]
    u = (xy[..., 0] - surf["x0"]) / cell
    v = (xy[..., 1] - surf["y0"]) / cell
    c = np.clip(np.floor(u).astype(int), 0, cols - 2)
    r = np.clip(np.floor(v).astype(int), 0, rows - 2)
    lower = (u - c) >= (v - r)
    p00 = co[r, c]
    a = np.where(lower[..., None], co[r, c + 1], co[r + 1, c + 1])
    b = np.where(lower[..., None], co[r + 1, c + 1], co[r + 1, c])
    ng = np.cross(a - p00, b - p00)
    return ng / np.linalg.norm(ng, axis=-1, keepdims=True)


def _make_orthonormals(n):
    """Cycles' make_orthonormals (util/math_float3.h), vectorised, float64."""
    general = (n[..., 0] != n[..., 1]) | (n[..., 0] != n[..., 2])
    a1 = np.stack([n[..., 2] - n[..., 1], n[..., 0] - n[..., 2], n[..., 1] - n[..., 0]], -1)
    a2 = np.stack([n[..., 2] - n[..., 1], n[..., 0] + n[..., 2], -n[..., 1] - n[..., 0]], -1)
    a = np.where(general[..., None], a1, a2)
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    return a, np.cross(n, a)


def cycles_bump_replica(height_fn, distance, pos_obj, n_obj, ng_obj, rotation, dp, fw):
    """The Bump node's finite-difference normal (cycles-nodes.md §7), object space.

    ``height_fn(points_obj) -> (N,)`` is the height sub-graph (here the oracle's
    turbulence); ``rotation`` the object's 3×3 world rotation (unit scale);
    ``dp`` the compact ray differential (orthographic: ortho_scale / resolution);
    ``fw`` the Filter Width. Strength 1, Invert off.
    """
    rot = np.asarray(rotation, np.float64)
    n_w = np.asarray(n_obj, np.float64) @ rot.T
    ng_w = np.asarray(ng_obj, np.float64) @ rot.T
    a, b = _make_orthonormals(ng_w)
    dx, dy = a * dp, b * dp
    p = np.asarray(pos_obj, np.float64)

    def h(q):
        return np.asarray(height_fn(q.astype(F32)), np.float64)

    hc, hx, hy = h(p), h(p + (dx * fw) @ rot), h(p + (dy * fw) @ rot)
    rx, ry = np.cross(dy, n_w), np.cross(n_w, dx)
    det = np.sum(dx * rx, -1)
    g = (hx - hc)[..., None] * rx + (hy - hc)[..., None] * ry
    out = fw * np.abs(det)[..., None] * n_w - distance * np.sign(det)[..., None] * g
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    return out @ rot


def crease_distance(points, tp, h: float = 1e-3) -> np.ndarray:
    """Estimated distance (metres) from each point to the nearest crease of T.

    T = Σ a_i |snoise3(q f_i)| has a crease (gradient jump) wherever an octave's
    noise crosses 0; the distance is estimated as min_i |n_i| / |∇n_i|.
    """
    from rtc_terrain.terrain_model.noise import snoise3

    q = (np.asarray(points, F32) + tp.offset).astype(F32)
    dist = np.full(q.shape[:-1], np.inf)
    for f in tp.frequencies:
        n0 = snoise3((q * f).astype(F32)).astype(np.float64)
        grad = np.zeros(q.shape, np.float64)
        for axis in range(3):
            e = np.zeros(3, F32)
            e[axis] = h
            grad[..., axis] = (snoise3(((q + e) * f).astype(F32))
                               - snoise3(((q - e) * f).astype(F32))) / (2 * h)
        dist = np.minimum(dist, np.abs(n0) / np.maximum(np.linalg.norm(grad, axis=-1), 1e-12))
    return dist
