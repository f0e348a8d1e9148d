"""From a scene's terrain section to a heightmap, and scene-level derived facts."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from .colour import srgb_to_linear
from .heightmap import Heightmap
from .plan import ScenePlan, plan_scene
from .reference import LightingSetup
from .scene import Scene, TerrainSpec


def resolve_path(spec: TerrainSpec, source_dir: str | None) -> pathlib.Path:
    p = pathlib.Path(spec.path)
    if not p.is_absolute() and source_dir:
        p = pathlib.Path(source_dir) / p
    return p


def decimate(heightmap: Heightmap, factor: int) -> tuple[Heightmap, float]:
    """Keep every ``factor``-th sample (and the last row/column).

    Returns the smaller map and the RMS height error (metres) of bilinearly
    re-interpolating it at the original samples — what the decimation costs.
    """
    if factor <= 1:
        return heightmap, 0.0
    h = heightmap.heights
    rows = np.unique(np.r_[np.arange(0, h.shape[0], factor), h.shape[0] - 1])
    cols = np.unique(np.r_[np.arange(0, h.shape[1], factor), h.shape[1] - 1])
    small = h[np.ix_(rows, cols)]
    # bilinear re-interpolation at every original sample
    r = np.arange(h.shape[0], dtype=np.float64)
    c = np.arange(h.shape[1], dtype=np.float64)
    ri = np.clip(np.searchsorted(rows, r, side="right") - 1, 0, len(rows) - 2)
    ci = np.clip(np.searchsorted(cols, c, side="right") - 1, 0, len(cols) - 2)
    tr = ((r - rows[ri]) / (rows[ri + 1] - rows[ri]))[:, None]
    tc = ((c - cols[ci]) / (cols[ci + 1] - cols[ci]))[None, :]
    s = small.astype(np.float64)
    a = s[np.ix_(ri, ci)]
    b = s[np.ix_(ri, ci + 1)]
    cc = s[np.ix_(ri + 1, ci)]
    d = s[np.ix_(ri + 1, ci + 1)]
    approx = (a * (1 - tc) + b * tc) * (1 - tr) + (cc * (1 - tc) + d * tc) * tr
    rms = float(np.sqrt(np.mean((approx - h) ** 2)))
    out = Heightmap(small, heightmap.cell_size_m * factor, heightmap.source, heightmap.format,
                    None if heightmap.nodata_mask is None
                    else heightmap.nodata_mask[np.ix_(rows, cols)],
                    heightmap.notes + [f"decimated by {factor}: height RMS error {rms:.4g} m"])
    return out, rms


def load_terrain(scene: Scene) -> Heightmap:
    """The scene's heightmap (loaded or generated), decimated as the scene asks."""
    t = scene.terrain
    if t.path is not None:
        from .heightmap_io import load_heightmap

        hm = load_heightmap(resolve_path(t, scene.source_dir), format=t.format,
                            width=t.raw_width, byte_order=t.byte_order, flip_ns=t.flip_ns,
                            height_scale=t.height_scale, elevation_range_m=t.elevation_range_m,
                            cell_size_m=t.cell_size_m, nodata=t.nodata)
    else:
        from .generators import generate_from_spec

        hm = generate_from_spec(t.generator, cell_size_m=t.cell_size_m or 1.0)
        if t.height_scale != 1.0:
            hm.heights *= np.float32(t.height_scale)
    hm, _ = decimate(hm, t.decimate)
    return hm


def max_coordinate_m(heightmap: Heightmap) -> float:
    """Bound on |P| over the centred terrain (metres): for the octave cap."""
    ex, ey = heightmap.extent_m
    return float(max(ex / 2, ey / 2, heightmap.range_m, 1.0))


def plan_for(scene: Scene, heightmap: Heightmap, **quality) -> ScenePlan:
    """Compile the scene's layer tree for this terrain."""
    return plan_scene(scene.root, heightmap.range_m, max_coordinate_m(heightmap), **quality)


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


def terrain_height_at(heightmap: Heightmap, x_m: float, y_m: float) -> float:
    """Bilinear height (metres above the lowest sample) at map-centred (x, y)."""
    h = heightmap.heights.astype(np.float64) - heightmap.min_m
    rows, cols = h.shape
    c = x_m / heightmap.cell_size_m + (cols - 1) / 2.0
    r = (rows - 1) / 2.0 - y_m / heightmap.cell_size_m
    c = min(max(c, 0.0), cols - 1.0)
    r = min(max(r, 0.0), rows - 1.0)
    c0 = min(int(c), cols - 2)
    r0 = min(int(r), rows - 2)
    tc, tr = c - c0, r - r0
    top = h[r0, c0] * (1 - tc) + h[r0, c0 + 1] * tc
    bottom = h[r0 + 1, c0] * (1 - tc) + h[r0 + 1, c0 + 1] * tc
    return float(top * (1 - tr) + bottom * tr)
