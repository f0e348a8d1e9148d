"""Big terrains: a coarse mesh, the heights as a texture, Cycles dicing at about a pixel.

Memory then grows with the picture, not with the DEM (``method="adaptive"`` of
``mesh.build_terrain_object``; ``node_groups.memory`` picks it when the full mesh
would not fit):

* **coarse mesh** (``mesh.write_coarse_grid``) — every k-th sample of the map (and the last row and column),
  at the samples' exact positions and heights, so the viewport shows the terrain
  and Cycles' dicing sees its true screen size; at most ``dicing.MAX_QUADS`` quads a
  side. UVs as the full mesh's ("UVMap": u = col/(cols−1), v = 1 − row/(rows−1)).
* **height texture** — z = height − min as a one-channel float32 TIFF
  (``terrain_model.tiff``; a file, not packed: Cycles reads it with OpenImageIO as
  one float channel, 4 bytes a sample, and Blender never holds an RGBA copy). It
  lives in the cache folder (:func:`cache_dir`) under its content hash, so a
  rebuild reuses it.
* **displacement** — in the terrain material: the texture at the sample's texel
  centre (u′ = (u·(cols−1) + ½)/cols, likewise v), *Cubic* interpolation (Cycles'
  cubic is the uniform cubic B-spline of the texels: with the samples as control
  points it is the full mesh's Catmull–Clark limit surface away from the border),
  minus the coarse mesh's own z, as an object-space vector displacement along z;
  ``displacement_method = "DISPLACEMENT"`` (true displacement).
* **adaptive subdivision** — Simple subdivision (the coarse mesh is only a carrier),
  diced by Cycles to :data:`DICING_PX` pixels; Blender 5.0 has it on the
  Subdivision modifier, 4.2 – 4.4 in the Experimental feature set.

Height and slope for the layer masks then come from the displaced surface
(``terrain_inputs``: Texture Coordinate › Object and the smooth normal Cycles computes
after displacement); the full mesh reads the B-spline surface's normal instead
(``material.surface_normal``), which here would need a second map-sized texture.
"""

from __future__ import annotations

import hashlib
import os
import pathlib

import bpy
import numpy as np

from ..terrain_model.atomic import atomic_output
from ..terrain_model.dicing import max_subdivisions
from ..terrain_model.tiff import write_tiff
from .datablocks import active_output, link, new_node, tag

__all__ = ["DICING_PX", "EXPERIMENTAL", "cache_dir", "scene_settings",
           "cached_float_tiff", "height_texture", "heights_image", "set_adaptive_subdivision",
           "attach_displacement", "detach_displacement", "has_displacement"]

#: Cycles' dicing rate for the final render: micropolygon edges of about this many pixels.
DICING_PX = 1.0
#: The viewport's (Cycles rendered preview) dicing rate.
PREVIEW_DICING_PX = 8.0
_NODE = "RTC Displacement"
#: Blender 4.2 – 4.4: adaptive subdivision is in Cycles' Experimental feature set (5.0 has it
#: on the Subdivision modifier).
EXPERIMENTAL = "use_adaptive_subdivision" not in bpy.types.SubsurfModifier.bl_rna.properties
_F32 = np.float32


def cache_dir() -> pathlib.Path:
    """Where height textures are kept: ``$RTC_CACHE`` or ``~/.cache/rtc-terrain`` (XDG), then
    ``heights/``."""
    base = os.environ.get("RTC_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "rtc-terrain")
    return pathlib.Path(base) / "heights"


def cached_float_tiff(values: np.ndarray, stem: str, salt: str, offset: float | None = None,
                      folder=None) -> pathlib.Path:
    """The one-channel float32 TIFF of ``values`` − ``offset`` (row 0 = the image's top) in the
    cache folder, named ``<stem>-<cols>x<rows>-<hash>.tif`` after ``salt`` and the values and
    written once (atomically); returns its path."""
    folder = pathlib.Path(folder) if folder is not None else cache_dir()
    v = np.ascontiguousarray(values, dtype=_F32)
    digest = hashlib.sha256(salt.encode())
    for r in range(0, v.shape[0], 1024):
        digest.update(v[r:r + 1024].tobytes())
    path = folder / f"{stem}-{v.shape[1]}x{v.shape[0]}-{digest.hexdigest()[:20]}.tif"
    if path.is_file() and path.stat().st_size >= v.nbytes:
        return path
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_output(path, overwrite=True) as tmp:
        write_tiff(tmp, v, offset=offset)
    return path


def height_texture(heights: np.ndarray, folder=None) -> pathlib.Path:
    """The one-channel float32 TIFF of z = heights − min (row 0 = north = the image's top),
    written once (atomically) under its content hash; returns its path."""
    h = np.ascontiguousarray(heights, dtype=_F32)
    lo = _F32(h.min())
    return cached_float_tiff(h, "heights", f"rtc-heights-v1 {h.shape} {float(lo)!r}",
                             offset=float(lo), folder=folder)


def heights_image(name: str, path) -> "bpy.types.Image":
    """The image datablock ``name`` reading ``path`` (replaced if it read another file):
    Non-Color, no alpha, not packed."""
    path = str(path)
    img = bpy.data.images.get(name)
    if img is not None and bpy.path.abspath(img.filepath) != path:
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.load(path, check_existing=False)
        img.name = name
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "NONE"
    tag(img)
    return img


def set_adaptive_subdivision(obj, scene, modifier, dicing_px: float = DICING_PX) -> None:
    """Simple subdivision diced by Cycles at ``dicing_px`` pixels (Blender 5.0: on the
    modifier; 4.2 – 4.4: the object's Cycles settings and the Experimental feature set)."""
    modifier.subdivision_type = "SIMPLE"
    modifier.levels = 0
    modifier.render_levels = 1
    if not EXPERIMENTAL:                                       # Blender ≥ 5.0
        modifier.use_adaptive_subdivision = True
        modifier.adaptive_space = "PIXEL"
        modifier.adaptive_pixel_size = float(dicing_px)
    else:
        obj.cycles.use_adaptive_subdivision = True
        obj.cycles.dicing_rate = 1.0
    scene_settings(scene, obj, dicing_px)


def scene_settings(scene, obj, dicing_px: float = DICING_PX) -> None:
    """The scene's side of adaptive dicing for the terrain ``obj``: the dicing rates, the
    subdivision limit (``dicing.max_subdivisions``: two micropolygons a texel at most, which
    bounds the memory of any view) and on Blender 4.2 – 4.4 the Experimental feature set
    (without it Cycles ignores adaptive subdivision). Called again after
    ``scene_setup.setup_render``, which sets every render option."""
    if EXPERIMENTAL:
        scene.cycles.feature_set = "EXPERIMENTAL"
    scene.cycles.dicing_rate = float(dicing_px)
    scene.cycles.preview_dicing_rate = PREVIEW_DICING_PX
    scene.cycles.max_subdivisions = max_subdivisions(int(obj["rtc_rows"]), int(obj["rtc_cols"]))


def has_displacement(material) -> bool:
    """True when ``material`` carries RTC's height displacement."""
    return material is not None and material.node_tree is not None \
        and f"{_NODE} Texture" in material.node_tree.nodes


def detach_displacement(material) -> None:
    """Remove RTC's displacement nodes; the material bump-maps only (``BUMP``)."""
    if material is None or material.node_tree is None:
        return
    tree = material.node_tree
    for n in [n for n in tree.nodes if n.name.startswith(_NODE)]:
        tree.nodes.remove(n)
    material.displacement_method = "BUMP"


def attach_displacement(material, image, rows: int, cols: int) -> bool:
    """Displace ``material``'s surface to the height texture (see the module docstring).

    Idempotent (earlier nodes replaced). Returns False (and changes nothing) when the
    material has no output node.
    """
    detach_displacement(material)
    tree = material.node_tree
    out = active_output(tree)
    if out is None:
        return False
    x, y = out.location.x - 1400.0, out.location.y - 700.0

    def node(idname, role, dx, dy, **props):
        return new_node(tree, idname, f"{_NODE} {role}", (x + dx, y + dy), rtc_tag=True, **props)

    uv = node("ShaderNodeUVMap", "UV", 0, 0)
    uv.uv_map = "UVMap"
    texel = node("ShaderNodeMapping", "Texel Centres", 200, 0, vector_type="POINT")
    texel.inputs["Scale"].default_value = ((cols - 1) / cols, (rows - 1) / rows, 1.0)
    texel.inputs["Location"].default_value = (0.5 / cols, 0.5 / rows, 0.0)
    link(tree, uv.outputs["UV"], texel.inputs["Vector"])
    tex = node("ShaderNodeTexImage", "Texture", 400, 0, interpolation="Cubic",
               extension="EXTEND")
    tex.image = image
    link(tree, texel.outputs["Vector"], tex.inputs["Vector"])
    coords = node("ShaderNodeTexCoord", "Coordinates", 400, -300)
    base = node("ShaderNodeSeparateXYZ", "Base", 600, -300)
    link(tree, coords.outputs["Object"], base.inputs[0])
    dz = node("ShaderNodeMath", "Offset", 800, 0, operation="SUBTRACT")
    link(tree, tex.outputs["Color"], dz.inputs[0])
    link(tree, base.outputs["Z"], dz.inputs[1])
    vec = node("ShaderNodeCombineXYZ", "Vector", 1000, 0)
    link(tree, dz.outputs[0], vec.inputs["Z"])
    disp = node("ShaderNodeVectorDisplacement", "", 1200, 0, space="OBJECT")
    disp.name = _NODE
    disp.inputs["Midlevel"].default_value = 0.0
    disp.inputs["Scale"].default_value = 1.0
    link(tree, vec.outputs["Vector"], disp.inputs["Vector"])
    link(tree, disp.outputs["Displacement"], out.inputs["Displacement"])
    material.displacement_method = "DISPLACEMENT"
    return True
