"""The analysis fields as images for the terrain material (``terrain_model.terrain_fields``).

One image per field the plan reads, named ``"RTC Field <name>"``: a one-channel float32
TIFF of the samples (row 0 = north = the image's top) in the height-texture cache
(``adaptive.cache_dir``, under its content hash, written atomically), loaded Non-Color;
packed into the .blend unless the terrain is adaptive (a big DEM keeps the file). The
material reads it with Image Texture *Linear* at the samples' texel centres
(``material._MaterialBuilder.field``), i.e. bilinear interpolation of the samples — the
reference's ``terrain_fields.sample_at``.

The terrain's B-spline surface (``terrain_model.bspline``) likewise, where a layer reads
the smooth normal (``plan.surface_grid``): ``"RTC Surface"``, its control points (the
samples and the phantom ring, z above the lowest sample), read with *Cubic* — Cycles'
uniform cubic B-spline of the texels — which is the surface itself
(``material.surface_normal`` differentiates it).
"""

from __future__ import annotations

import pathlib

import bpy
import numpy as np

from ..terrain_model.bspline import control_points
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.plan import ScenePlan
from ..terrain_model.terrain_fields import compute_fields
from .adaptive import cached_float_tiff, heights_image

__all__ = ["field_image_name", "field_texture", "ensure_field_images", "remove_field_images",
           "SURFACE_IMAGE", "ensure_surface_image"]

_PREFIX = "RTC Field "
#: The image of the surface's control points.
SURFACE_IMAGE = "RTC Surface"


def field_image_name(name: str) -> str:
    return _PREFIX + name


def field_texture(values: np.ndarray, name: str, folder=None) -> pathlib.Path:
    """The one-channel float32 TIFF of ``values`` (rows, cols), written once under its
    content hash (``adaptive.cached_float_tiff``); returns its path."""
    v = np.asarray(values)
    return cached_float_tiff(v, f"field-{name}", f"rtc-field-v1 {name} {v.shape}", folder=folder)


def ensure_field_images(plan: ScenePlan, heightmap: Heightmap, *, pack: bool = True) -> list:
    """Make (or refresh) the image of every field ``plan`` reads; returns the images."""
    images = []
    for name, values in compute_fields(heightmap, plan.fields).items():
        img = heights_image(field_image_name(name), field_texture(values, name))
        if pack and img.packed_file is None:
            img.pack()
        images.append(img)
    return images


def remove_field_images(keep=()) -> None:
    """Remove the field images not named in ``keep`` (a scene that no longer reads them)."""
    for img in [i for i in bpy.data.images if i.name.startswith(_PREFIX) and i.name not in keep]:
        bpy.data.images.remove(img)


def ensure_surface_image(plan: ScenePlan, heightmap: Heightmap, *, pack: bool = True):
    """Make (or refresh) ``"RTC Surface"`` where ``plan.surface_grid`` asks for it, else remove
    it; returns the image or None. A one-channel float32 TIFF of ``bspline.control_points``
    ((rows + 2) × (cols + 2), row 0 = north) under its content hash, 4 bytes a point."""
    if plan.surface_grid is None:
        img = bpy.data.images.get(SURFACE_IMAGE)
        if img is not None:
            bpy.data.images.remove(img)
        return None
    c = control_points(heightmap)
    path = cached_float_tiff(c, "surface", f"rtc-surface-v1 {c.shape}")
    img = heights_image(SURFACE_IMAGE, path)
    if pack and img.packed_file is None:
        img.pack()
    return img
