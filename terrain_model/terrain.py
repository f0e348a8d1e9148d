"""From a scene's terrain section to a heightmap, and scene-level derived facts."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import pathlib

import numpy as np

from .colour import srgb_to_linear
from .effects import water_level_m
from .errors import FieldError
from .heightmap import Decimation, Heightmap, terrain_height_at
from .layers import iter_preorder
from .plan import ScenePlan, plan_scene
from .reference import LightingSetup
from .scene import Scene, TerrainSpec

__all__ = ["resolve_path", "decimate", "load_terrain", "max_coordinate_m", "plan_for", "octave_planner",
           "fields_for",
           "sun_direction", "lighting_for", "terrain_height_at", "erosion_volumes"]


def resolve_path(spec: TerrainSpec, source_dir: str | None) -> pathlib.Path:
    p = pathlib.Path(spec.path)
    if not p.is_absolute() and source_dir:
        p = pathlib.Path(source_dir) / p
    return p


def decimate(heightmap: Heightmap, factor: int) -> tuple[Heightmap, float]:
    """Keep every ``factor``-th sample in each direction.

    The grid stays uniform (spacing ``cell × factor``): trailing rows/columns
    past the last multiple of ``factor`` are dropped (less than one new cell),
    and a note says how many. Returns the smaller map and the RMS height
    error (metres) of bilinearly re-interpolating it at the original samples
    it spans — what the decimation costs. The smaller map's ``decimation``
    (:class:`~.heightmap.Decimation`) holds the factor, that error and the
    dropped rows and columns; its notes say the same for the user.
    """
    if factor <= 1:
        return heightmap, 0.0
    h = heightmap.heights
    rows = np.arange(0, h.shape[0], factor)
    cols = np.arange(0, h.shape[1], factor)
    if len(rows) < 2 or len(cols) < 2:
        raise FieldError("terrain.decimate", f"{factor} leaves fewer than 2×2 samples of a "
                         f"{h.shape[1]}×{h.shape[0]} map")
    small = h[np.ix_(rows, cols)]
    span = h[: rows[-1] + 1, : cols[-1] + 1].astype(np.float64)
    # bilinear re-interpolation at every original sample the small map spans
    r = np.arange(span.shape[0], dtype=np.float64) / factor
    c = np.arange(span.shape[1], dtype=np.float64) / factor
    ri = np.minimum(r.astype(int), len(rows) - 2)
    ci = np.minimum(c.astype(int), len(cols) - 2)
    tr = (r - ri)[:, None]
    tc = (c - ci)[None, :]
    s = small.astype(np.float64)
    top = s[np.ix_(ri, ci)] * (1 - tc) + s[np.ix_(ri, ci + 1)] * tc
    bottom = s[np.ix_(ri + 1, ci)] * (1 - tc) + s[np.ix_(ri + 1, ci + 1)] * tc
    approx = top * (1 - tr) + bottom * tr
    rms = float(np.sqrt(np.mean((approx - span) ** 2)))
    notes = heightmap.notes + [f"decimated by {factor}: height RMS error {rms:.4g} m"]
    dropped = (int(h.shape[0] - 1 - rows[-1]), int(h.shape[1] - 1 - cols[-1]))
    if any(dropped):
        notes.append(f"decimation dropped the last {dropped[0]} row(s) and {dropped[1]} column(s)")
    out = Heightmap(small, heightmap.cell_size_m * factor, heightmap.source, heightmap.format,
                    None if heightmap.nodata_mask is None
                    else heightmap.nodata_mask[np.ix_(rows, cols)], notes,
                    Decimation(int(factor), rms, *dropped),
                    None if heightmap.cell_size_y_m is None else heightmap.cell_size_y_m * factor)
    return out, rms


def load_terrain(scene: Scene) -> Heightmap:
    """The scene's heightmap (loaded or generated), decimated as the scene asks."""
    t = scene.terrain
    if t.path is not None:
        from .heightmap_io import load_heightmap

        hm = load_heightmap(resolve_path(t, scene.source_dir), format=t.format,
                            width=t.raw_width, byte_order=t.byte_order, flip_ns=t.flip_ns,
                            height_scale=t.height_scale, elevation_range_m=t.elevation_range_m,
                            cell_size_m=t.cell_size_m, cell_size_y_m=t.cell_size_y_m,
                            nodata=t.nodata)
    else:
        from .generators import generate_from_spec

        hm = generate_from_spec(t.generator, cell_size_m=t.cell_size_m or 1.0)
        if t.cell_size_y_m is not None and t.cell_size_y_m != hm.cell_size_m:
            hm.cell_size_y_m = float(t.cell_size_y_m)
        if t.height_scale != 1.0:
            hm.heights *= np.float32(t.height_scale)
    hm, _ = decimate(hm, t.decimate)
    if t.erosion is not None:
        hm = eroded(hm, t.erosion)
    return hm


#: The last eroded maps (a rebuild in the sidebar or the same scene again erodes once).
_ERODED: dict = {}
_ERODED_KEEP = 2


def eroded(heightmap: Heightmap, params) -> Heightmap:
    """``heightmap`` after ``erosion.erode(heightmap, params)`` (the eroded map with its
    notes), kept for the same heights, spacing and parameters."""
    from .erosion import erode

    key = (hashlib.sha256(heightmap.heights.tobytes()).hexdigest(), heightmap.heights.shape,
           heightmap.cell_xy_m, params)
    entry = _ERODED.get(key)
    if entry is None:
        result = erode(heightmap, params)
        entry = (dataclasses.replace(result.heightmap, deposition_m=result.deposition),
                 {name: float(getattr(result, name)) for name in EROSION_VOLUMES})
        if len(_ERODED) >= _ERODED_KEEP:
            _ERODED.pop(next(iter(_ERODED)))
        _ERODED[key] = entry
    hit = entry[0]
    return dataclasses.replace(hit, heights=hit.heights.copy(), notes=list(hit.notes))


#: The numbers of :class:`~.erosion.ErosionResult` kept with each eroded map.
EROSION_VOLUMES = ("volume_before_m3", "volume_after_m3", "volume_out_m3", "suspended_m3",
                   "water_out_m3", "time_step_s")


def erosion_volumes(eroded_map: Heightmap, params) -> dict | None:
    """The volume balance (:data:`EROSION_VOLUMES` → float) of the erosion with ``params``
    that made ``eroded_map`` (a map :func:`eroded` or :func:`load_terrain` returned, heights
    unchanged), from :func:`eroded`'s cache — no second erosion; None when it is no longer
    cached (only the last few are kept)."""
    for key, (hit, volumes) in list(_ERODED.items()):
        if key[3] == params and key[2] == eroded_map.cell_xy_m \
                and np.array_equal(hit.heights, eroded_map.heights):
            return dict(volumes)
    return None


def max_coordinate_m(heightmap: Heightmap) -> float:
    """Bound on |P| over the centred terrain (metres): for the octave cap."""
    ex, ey = heightmap.extent_m
    return float(max(ex / 2, ey / 2, heightmap.range_m, 1.0))


def octave_planner(scene: Scene, heightmap: Heightmap, **quality):
    """``planner(octave_caps) -> ScenePlan``: the scene's layer tree compiled for this terrain
    (water level, coordinate bound) with the given ``plan_scene`` caps (None = every octave);
    ``quality`` are further ``plan_scene`` options. What the near/far split compiles its
    levels with (``quality.octave_split``)."""
    level = water_level_m(scene, heightmap.range_m)

    def planner(caps):
        return plan_scene(scene.root, heightmap.range_m, max_coordinate_m(heightmap),
                          water_level_m=level, octave_caps=caps, **quality)
    return planner


def plan_for(scene: Scene, heightmap: Heightmap, **quality) -> ScenePlan:
    """Compile the scene's layer tree for this terrain.

    ``"above_water"`` height limits are measured from the scene's water level
    (``effects.water``); when the water itself is off the plan warns that they
    refer to an invisible level.
    """
    level = water_level_m(scene, heightmap.range_m)
    given = "octave_caps" in quality                 # explicit caps: no scene cap, no split
    caps = quality.pop("octave_caps", None)
    split = not given and scene.image.octaves == "near_far"
    if not given and scene.image.octaves != "full":
        from .quality import scene_octave_caps

        caps = scene_octave_caps(scene, heightmap)
    planner = octave_planner(scene, heightmap, **quality)
    plan = planner(caps)
    if split:
        from .quality import octave_split

        plan = dataclasses.replace(plan, far=octave_split(scene, heightmap, plan, planner))
    if plan.fields:
        from .terrain_fields import field_grid, field_notes

        plan = dataclasses.replace(plan, field_grid=field_grid(heightmap), warnings=plan.warnings
                                   + tuple(field_notes(heightmap, plan.fields)))
    if plan.reads_normal:
        from .bspline import control_grid

        plan = dataclasses.replace(plan, surface_grid=control_grid(heightmap))
    if not scene.effects.water.enabled:
        names = [lp.name for lp in plan.layers
                 if lp.mask_terms and _layer_unit(scene, lp.index) == "above_water"]
        if names:
            plan = dataclasses.replace(plan, warnings=plan.warnings + tuple(
                f"layer {n!r}: heights are above the water level ({level:g} m), but "
                "effects.water is off" for n in names))
    return plan


def fields_for(plan: ScenePlan, heightmap: Heightmap) -> dict | None:
    """The analysis fields ``plan`` reads, on the map's sample grid (``{name: float32
    (rows, cols)}``; :func:`.terrain_fields.compute_fields`), or None when it reads none."""
    if not plan.fields:
        return None
    from .terrain_fields import compute_fields

    return compute_fields(heightmap, plan.fields)


def _layer_unit(scene: Scene, plan_index: int) -> str | None:
    """Height unit of the ``plan_index``-th *enabled* layer in pre-order."""
    skipped, k = set(), 0
    for entry in iter_preorder(scene.root):
        if entry.parent in skipped or not entry.layer.enabled:
            skipped.add(entry.index)
            continue
        if k == plan_index:
            return entry.layer.conditions.height_unit
        k += 1
    return None


def sun_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector towards the sun (x east, y north, z up) from compass azimuth/elevation."""
    az = math.radians(azimuth_deg)
    el = math.radians(elevation_deg)
    return np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])


def lighting_for(scene: Scene) -> LightingSetup:
    """Sun and ambient of the scene in scene-linear RGB (for the reference)."""
    sun_rgb = srgb_to_linear(scene.sun.colour) * scene.sun.strength
    amb_rgb = srgb_to_linear(scene.ambient.colour) * scene.ambient.strength
    return LightingSetup(sun_direction(scene.sun.azimuth_deg, scene.sun.elevation_deg).astype(np.float32),
                         sun_rgb.astype(np.float32), amb_rgb.astype(np.float32))
