"""Live coverage preview (spec §4.5) in the 3D viewport.

While it is on, the terrain mesh carries a point-domain ``FLOAT_COLOR``
attribute :data:`ATTRIBUTE` holding, per vertex, the model's preview colours
(``terrain_model.preview.coverage_overlay``): red where the selected layer's
effective mask is 1, orange where it is strictly between 0 and 1, light grey
elsewhere; the 3D views show it as Solid › Attribute, shaded by the viewport's
own lighting, so the terrain's shape stays visible.

Updates: a change of a condition, of the crossover noise or of the selection
recomputes the mask (property ``update`` callbacks, ``properties.py``). The
terrain's points, normals, heights and slopes and the crossover turbulence are
kept in a :class:`~..terrain_model.preview.CoverageCache`; each limit's factor
and each layer's own mask are memoised by their compiled band edges, so moving
one limit re-runs only that limit's smoothstep, the products and one
``foreach_set`` of the colours
(``benchmarks/bench_preview.py`` measures it at 1025²).

Switching it off removes the attribute and puts back every setting it changed
(shading type and colour type of each 3D view, the mesh's active colour
attribute), recorded as JSON in ``scene.rtc.coverage_restore`` so that it
survives saving the file. It creates no datablocks.
"""

from __future__ import annotations

import json
import logging

import numpy as np

import bpy

from ..terrain_model.colour import srgb_to_linear
from ..terrain_model.layers import iter_preorder
from ..terrain_model.plan import plan_scene
from ..terrain_model.preview import CoverageCache, coverage_overlay
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.reference import (aspect_distance, grid_points_normals, mask_term,
                                      term_noise, turbulence)
from ..terrain_model.terrain_fields import compute_fields
from ..node_groups.field_textures import field_image_name
from .convert import props_to_root

log = logging.getLogger(__name__)

ATTRIBUTE = "rtc_coverage"
#: Brightness of the uncovered terrain in the preview colours (the viewport shades it).
BASE_SHADE = 0.8

_state: dict = {}


class PreviewError(Exception):
    """The preview cannot be shown (message meant for the user)."""


# --------------------------------------------------------------------------
# The terrain and its cached quantities
# --------------------------------------------------------------------------


def terrain_object(context):
    """The terrain object the sidebar acts on, or None."""
    props = context.scene.rtc
    obj = props.terrain_object
    if obj is not None and obj.type == "MESH" and obj.name in context.scene.objects:
        return obj
    return None


def _grid_shape(obj):
    mesh = obj.data
    rows, cols = int(obj.get("rtc_rows", 0)), int(obj.get("rtc_cols", 0))
    if rows < 2 or cols < 2:
        raise PreviewError(f"{obj.name!r} is not an RTC terrain (build or import one first)")
    if len(mesh.vertices) != rows * cols:
        raise PreviewError(f"{obj.name!r} has {len(mesh.vertices)} vertices, not the {rows}×{cols} "
                           "grid of its heightmap (was it edited, or built with method='displace'?)")
    return rows, cols


def _cells(obj) -> tuple:
    """(east-west, north-south) spacing of the terrain's samples, metres."""
    dx = float(obj.get("rtc_cell_size_m", 1.0))
    return dx, float(obj.get("rtc_cell_size_y_m", dx))


def _cache_key(obj):
    mesh = obj.data
    return (obj.name, mesh.name, mesh.session_uid, len(mesh.vertices),
            _cells(obj), float(obj.get("rtc_range_m", 0.0)),
            float(obj.get("rtc_min_elevation_m", 0.0)), float(obj.get("rtc_max_elevation_m", 0.0)))


def _terrain_cache(obj) -> dict:
    """The CoverageCache for ``obj``'s vertex grid (rebuilt when the terrain changed)."""
    key = _cache_key(obj)
    entry = _state.get("terrain")
    if entry is not None and entry["key"] == key:
        return entry
    rows, cols = _grid_shape(obj)
    mesh = obj.data
    co = np.empty(rows * cols * 3, np.float32)
    mesh.attributes["position"].data.foreach_get("vector", co)
    z = co.reshape(rows, cols, 3)[:, :, 2]
    dx, dy = _cells(obj)
    points, normals = grid_points_normals(z, dx, dy)
    cache = CoverageCache(points.reshape(-1, 3), normals.reshape(-1, 3))
    range_m = float(np.max(z) - np.min(z))
    ex, ey = (cols - 1) * dx, (rows - 1) * dy
    entry = {
        "key": key,
        "cache": cache,
        "range_m": range_m,
        "max_coord": float(max(ex / 2, ey / 2, range_m, 1.0)),
        "masks": {},
        "terms": {},
        "noise": {},
        "fields": {},
        "grid": (z, dx, dy),
        "colours": np.empty((rows * cols, 4), np.float32),
    }
    _state["terrain"] = entry
    return entry


def _palette() -> np.ndarray:
    """Linear RGBA of (uncovered, crossover band, full) — the model's overlay colours."""
    pal = _state.get("palette")
    if pal is None:
        shade = np.full(3, BASE_SHADE, np.float32)
        srgb = coverage_overlay(shade, np.array([0.0, 0.5, 1.0], np.float32)) / 255.0
        pal = np.ones((3, 4), np.float32)
        pal[:, :3] = srgb_to_linear(srgb)
        _state["palette"] = pal
    return pal


def _noise_key(tp):
    return None if tp is None else (tp.frequencies.tobytes(), tp.amplitudes.tobytes(),
                                    tp.offset.tobytes())


def _term_key(term):
    return (term.kind, term.quantity, float(term.lower), float(term.upper), bool(term.rising),
            float(term.noise_scale), term.centre_deg)


def _field_values(entry, name: str) -> np.ndarray:
    """An analysis field on the preview's vertices (rows·cols,): the built scene's own image
    (``field_textures``: what the render reads) when it matches the mesh's grid, else
    computed from the mesh's heights (deposition 0: the mesh does not know the erosion)."""
    def make():
        z, dx, dy = entry["grid"]
        img = bpy.data.images.get(field_image_name(name))
        if img is not None and tuple(img.size) == (z.shape[1], z.shape[0]):
            px = np.empty(img.size[0] * img.size[1] * img.channels, np.float32)
            img.pixels.foreach_get(px)
            grid = px.reshape(z.shape[0], z.shape[1], img.channels)[::-1, :, 0]  # row 0 = north
            return np.ascontiguousarray(grid, np.float32).reshape(-1)
        hm = Heightmap(z, dx, "preview", "mesh", cell_size_y_m=dy)
        return compute_fields(hm, (name,))[name].reshape(-1)
    return _memo(entry["fields"], name, make, limit=8)


def _term_x(entry, term) -> np.ndarray:
    """The quantity a term compares on the preview's vertices (``reference.term_values``)."""
    cache = entry["cache"]
    if term.quantity == "height":
        return cache.heights
    if term.quantity == "slope":
        return cache.slopes
    if term.quantity == "aspect":
        return _memo(entry["fields"], ("aspect", term.centre_deg),
                     lambda: aspect_distance(term, cache.normals), limit=8)
    return _field_values(entry, term.quantity)


def _memo(table: dict, key, make, limit=64):
    value = table.get(key)
    if value is None:
        if len(table) >= limit:
            table.pop(next(iter(table)))
        value = make()
        table[key] = value
    return value


def _saturation(term, lo: float, hi: float):
    """(x below which the factor's smoothstep is 0, x from which it is 1) for every crossover
    noise value in [lo, hi], with a margin for float32 rounding of the noisy edges."""
    upper = term.lower if term.hard else max(term.upper, term.lower)
    scale = float(term.noise_scale)
    lo, hi = min(lo * scale, hi * scale), max(lo * scale, hi * scale)
    margin = 1e-4 * max(1.0, abs(term.lower), abs(upper), abs(lo), abs(hi))
    return term.lower + lo - margin, upper + hi + margin


def _crossover_where_needed(entry, lp):
    """The layer's crossover noise where its limits can see it, or None without noise:
    ``(indices, values, lo, hi)``. A limit is saturated (exactly 0 or 1) outside its band
    widened by the noise's range [lo, hi], so the noise is evaluated only at points inside
    some limit's widened band, and each point once: the values are kept per noise (a
    condition change reuses them and computes only points new to the band)."""
    tp = lp.crossover
    if tp is None:
        return None
    cache = entry["cache"]
    a = np.asarray(tp.amplitudes, dtype=np.float64)
    lo, hi = float(np.sum(np.minimum(a, 0.0))), float(np.sum(np.maximum(a, 0.0)))
    need = None
    for term in lp.mask_terms:
        x = _term_x(entry, term)
        below, above = _saturation(term, lo, hi)
        open_ = (x >= below) & (x < above)
        need = open_ if need is None else need | open_
    idx = np.flatnonzero(need)
    n = need.size
    store = _memo(entry["noise"], _noise_key(tp),
                  lambda: {"values": np.empty(n, np.float32), "done": np.zeros(n, bool)},
                  limit=16)
    missing = idx[~store["done"][idx]]
    if missing.size:
        store["values"][missing] = turbulence(cache.points[missing], tp)
        store["done"][missing] = True
    return idx, store["values"][idx], lo, hi


def _term_factor(term, x, rn):
    """``mask_term`` with the noise ``rn`` of :func:`_crossover_where_needed` (bit for bit the
    same values: the points without noise are saturated)."""
    if rn is None:
        return mask_term(term, x, None)
    idx, values, lo, hi = rn
    _below, above = _saturation(term, lo, hi)
    full = (x >= above).astype(np.float32)        # the smoothstep outside the noisy band
    if not term.rising:
        full = (np.float32(1.0) - full).astype(np.float32)
    if idx.size:
        full[idx] = mask_term(term, x[idx], term_noise(term, values))
    return full


def _layer_mask(entry, lp):
    """The layer's own mask M_L, as ``CoverageCache.layer_mask`` computes it (same
    terms, same order, so bit for bit the same), with each limit's factor memoised:
    moving one limit re-runs only that limit's smoothstep."""
    noise = _noise_key(lp.crossover)
    terms = tuple(_term_key(t) for t in lp.mask_terms)

    def make_layer():
        rn = _crossover_where_needed(entry, lp)
        m = None
        for term, tkey in zip(lp.mask_terms, terms):
            x = _term_x(entry, term)
            f = _memo(entry["terms"], (tkey, noise), lambda: _term_factor(term, x, rn))
            m = f if m is None else (m * f).astype(np.float32)
        return m

    return _memo(entry["masks"], (terms, noise), make_layer, limit=32)


def effective_mask(context, entry=None) -> np.ndarray:
    """The selected layer's effective mask on the terrain's vertices, float32 (rows·cols,).

    Layers are previewed as if enabled (so a disabled layer can be placed
    before it is switched on); the index is the layer's pre-order index.
    """
    props = context.scene.rtc
    obj = terrain_object(context)
    if obj is None:
        raise PreviewError("No terrain object: build, generate or import a terrain first")
    entry = entry or _terrain_cache(obj)
    root = props_to_root(props)
    for e in iter_preorder(root):
        e.layer.enabled = True
    w = props.effects.water        # "above_water" limits are measured from its level
    level = float(w.level) * (entry["range_m"] if w.level_unit == "ratio" else 1.0)
    plan = plan_scene(root, entry["range_m"], entry["max_coord"], water_level_m=level)
    index = min(max(props.active_layer_index, 0), len(plan.layers) - 1)
    eff = None
    i = index
    while i >= 0:
        lp = plan.layers[i]
        if lp.mask_terms:
            m = _layer_mask(entry, lp)
            eff = m if eff is None else (eff * m).astype(np.float32)
        i = lp.parent
    if eff is None:
        eff = np.ones(entry["colours"].shape[0], np.float32)
    return eff


def write_colours(obj, eff: np.ndarray, entry) -> None:
    """Colour the vertices by coverage class and write them with one ``foreach_set``."""
    attr = obj.data.color_attributes.get(ATTRIBUTE)
    if attr is None:
        attr = obj.data.color_attributes.new(ATTRIBUTE, "FLOAT_COLOR", "POINT")
    cls = (eff > 0.0).view(np.uint8) + (eff >= 1.0).view(np.uint8)
    out = entry["colours"]
    np.take(_palette(), cls, axis=0, out=out)
    attr.data.foreach_set("color", out.reshape(-1))
    obj.data.update()


# --------------------------------------------------------------------------
# Viewport settings
# --------------------------------------------------------------------------


def _view3d_spaces(context):
    """(screen name, area index, space) of every 3D view in the open windows."""
    screens = []
    wm = context.window_manager
    for win in getattr(wm, "windows", ()):
        if win.screen is not None and win.screen not in screens:
            screens.append(win.screen)
    if not screens and context.screen is not None:
        screens.append(context.screen)
    for screen in screens:
        for ai, area in enumerate(screen.areas):
            if area.type != "VIEW_3D":
                continue
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    yield screen.name, ai, space


def _tag_redraw(context):
    for win in getattr(context.window_manager, "windows", ()):
        if win.screen is None:
            continue
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def enable(context) -> None:
    """Switch the preview on (raises PreviewError with a message for the user)."""
    props = context.scene.rtc
    if props.coverage_preview:
        update(context)
        return
    obj = terrain_object(context)
    if obj is None:
        raise PreviewError("No terrain object: build, generate or import a terrain first")
    entry = _terrain_cache(obj)
    eff = effective_mask(context, entry)
    mesh = obj.data
    active = mesh.color_attributes.active_color
    restore = {
        "object": obj.name,
        "active_color": active.name if active is not None else None,
        "spaces": [],
    }
    for screen, ai, space in _view3d_spaces(context):
        sh = space.shading
        restore["spaces"].append({"screen": screen, "area": ai, "type": sh.type,
                                  "color_type": sh.color_type})
    write_colours(obj, eff, entry)
    mesh.color_attributes.active_color = mesh.color_attributes[ATTRIBUTE]
    _show_attribute_colours(context)
    props.coverage_restore = json.dumps(restore)
    props.coverage_preview = True
    _state["restore"] = restore
    _tag_redraw(context)


def _show_attribute_colours(context) -> None:
    for _screen, _ai, space in _view3d_spaces(context):
        space.shading.type = "SOLID"
        space.shading.color_type = "VERTEX"


def _restore_viewports(restore: dict) -> None:
    """Put each recorded 3D view's shading back (views that are gone are skipped)."""
    screens = bpy.data.screens
    for s in restore.get("spaces", ()):
        screen = screens.get(s.get("screen", ""))
        if screen is None or s.get("area", -1) >= len(screen.areas):
            continue
        area = screen.areas[s["area"]]
        for space in area.spaces:
            if space.type == "VIEW_3D":
                try:
                    space.shading.type = s["type"]
                    space.shading.color_type = s["color_type"]
                except (TypeError, KeyError):
                    pass
                break


def disable(context) -> None:
    """Switch the preview off: remove the attribute, restore what ``enable`` changed."""
    props = context.scene.rtc
    try:
        restore = json.loads(props.coverage_restore) if props.coverage_restore else {}
    except ValueError:
        restore = {}
    names = [restore.get("object")] if restore.get("object") else []
    if props.terrain_object is not None:
        names.append(props.terrain_object.name)
    for name in dict.fromkeys(names):
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "MESH":
            continue
        attrs = obj.data.color_attributes
        attr = attrs.get(ATTRIBUTE)
        if attr is not None:
            attrs.remove(attr)
        prev = restore.get("active_color")
        if prev and attrs.get(prev) is not None:
            attrs.active_color = attrs[prev]
        obj.data.update()
    _restore_viewports(restore)
    props.coverage_restore = ""
    props.coverage_preview = False
    _state.pop("terrain", None)
    _state.pop("restore", None)
    _tag_redraw(context)


def update(context) -> None:
    """Recompute and rewrite the colours (the preview must be on)."""
    obj = terrain_object(context)
    if obj is None:
        raise PreviewError("No terrain object: the coverage preview was switched off")
    entry = _terrain_cache(obj)
    eff = effective_mask(context, entry)
    write_colours(obj, eff, entry)
    attrs = obj.data.color_attributes
    if attrs.active_color is None or attrs.active_color.name != ATTRIBUTE:
        attrs.active_color = attrs[ATTRIBUTE]
    _tag_redraw(context)


def on_settings_changed(context) -> None:
    """Property update callback: refresh the preview when it is on (never raises)."""
    try:
        scene = context.scene
        if scene is None or not scene.rtc.coverage_preview:
            return
        update(context)
    except Exception as exc:  # an update callback must not raise into the UI
        log.warning("RTC coverage preview not updated: %s", exc)


def on_terrain_rebuilt(context) -> None:
    """The terrain mesh was rebuilt: drop the cache; re-apply the colours if the preview is on."""
    _state.pop("terrain", None)
    on_settings_changed(context)


def clear_cache() -> None:
    _state.clear()


def sync_after_undo(context) -> None:
    """Undo and redo bring back the scene's preview flag, attribute and record, but not the
    3D views' shading (screens are not undone): match the views to the flag. The record of
    what to restore is kept outside the undone data too (``_state``), so undoing Show
    Coverage puts the views back as they were, and redoing it shows the colours again."""
    scene = getattr(context, "scene", None)
    if scene is None or not hasattr(scene, "rtc"):
        return
    props = scene.rtc
    kept = _state.get("restore")
    if not props.coverage_preview and kept is not None:
        _restore_viewports(kept)
        _state.pop("restore", None)
        _state.pop("terrain", None)
        _tag_redraw(context)
    elif props.coverage_preview and kept is None:
        try:
            _state["restore"] = json.loads(props.coverage_restore or "{}")
        except ValueError:
            _state["restore"] = {}
        _show_attribute_colours(context)
        _state.pop("terrain", None)
        _tag_redraw(context)


@bpy.app.handlers.persistent
def _load_post(*_args):
    clear_cache()


@bpy.app.handlers.persistent
def _undo_redo_post(*_args):
    try:
        sync_after_undo(bpy.context)
    except Exception as exc:  # a handler must not raise into Blender
        log.warning("RTC coverage preview not synchronised after undo: %s", exc)


handlers = ((bpy.app.handlers.load_post, _load_post),
            (bpy.app.handlers.undo_post, _undo_redo_post),
            (bpy.app.handlers.redo_post, _undo_redo_post))
