"""The terrain's maps for other tools (``rtc export-maps``, the sidebar's *Export Maps*).

:func:`export_maps` writes, at the final map's sample grid (after the scene's
decimation and erosion, ``terrain.load_terrain``), row 0 = north, column 0 = west:

* ``height.exr`` — the true elevation, metres (the heightmap's own values, not
  relative to the lowest sample);
* ``flow.exr`` (log10 of the cells drained, 0 on ridges), ``curvature.exr`` (mean
  curvature, 1/m, convex positive), ``exposure.exr`` (sky-view factor 0..1) —
  :func:`.terrain_fields.compute_fields`, the very fields layer conditions read;
* ``aspect.exr`` — compass degrees the slope faces (downhill), [0, 360), 0 north,
  90 east (:func:`.analysis.aspect`); :data:`FLAT_ASPECT` (−1) on flat samples;
* ``deposition.exr`` (metres laid down) and ``erosion.json`` (the volume balance and
  the parameters) — only when the scene is eroded (``[terrain.erosion]``);
* ``weights/<layer>.png`` — each layer's *visible* weight, how much of it reaches the
  final colour (``reference.visible_weights``: its effective mask times 1 − the
  effective mask of every later layer), 16-bit grey, value/65535; the weights of all
  layers sum to exactly 65535 at every sample (:func:`quantise_weights`);
  ``weights.json`` names the files, their order, the size and the cell size.

Every EXR is uncompressed scanline, one FLOAT channel named :data:`EXR_CHANNEL` ("Y",
OpenEXR's grey), written by :mod:`.exr` (no OpenImageIO needed); no file holds NaN.
Outputs are atomic (:mod:`.atomic`): every file is written to a temporary file beside
its target and all of them are renamed into place only when all were written; on any
error nothing is left behind (and folders this call created are removed again). An
existing file is refused unless ``overwrite``, checked before anything is computed.
bpy-free.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import re
import time

import numpy as np

from .atomic import OVERWRITE_FIX, PendingOutput
from .errors import OutputError, RTCError

__all__ = ["export_maps", "MapsResult", "safe_name", "layer_file_names", "visible_layer_weights",
           "quantise_weights", "aspect_map", "map_file_names", "FIELD_MAPS", "FLAT_ASPECT",
           "EXR_CHANNEL", "WEIGHT_MAX", "WEIGHTS_DIR", "WEIGHTS_JSON", "EROSION_JSON",
           "HEIGHT_FILE"]

HEIGHT_FILE = "height.exr"
#: The analysis fields written as ``<name>.exr`` (deposition only for an eroded scene).
FIELD_MAPS = ("flow", "curvature", "exposure")
ASPECT_FILE = "aspect.exr"
DEPOSITION_FILE = "deposition.exr"
EROSION_JSON = "erosion.json"
WEIGHTS_DIR = "weights"
WEIGHTS_JSON = "weights.json"
#: The value of ``aspect.exr`` on flat samples (slope ≤ ``analysis.FLAT_SLOPE``): no aspect.
FLAT_ASPECT = -1.0
#: The one channel of every EXR: OpenEXR's luminance/grey channel.
EXR_CHANNEL = "Y"
#: A weight of 1 in the 16-bit PNGs.
WEIGHT_MAX = 65535

_DESCRIPTIONS = {
    "height": "elevation, metres (true heights, not relative)",
    "flow": "flow accumulation, log10(1 + upslope cells) (0 on ridges)",
    "curvature": "mean curvature, 1/m, convex positive",
    "exposure": "sky-view factor, 0..1",
    "aspect": f"aspect, compass degrees the slope faces (0 north, 90 east); {FLAT_ASPECT:g} = flat",
    "deposition": "metres laid down by erosion",
}


def safe_name(text: str) -> str:
    """A file-name-safe form of ``text`` (letters, digits, ``_ . -``; runs of anything else
    become one ``_``); "layer" when nothing is left. The one implementation (the preview's
    coverage file names use it too)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "layer"


def layer_file_names(names) -> list:
    """``weights/<name>.png`` for each layer name: :func:`safe_name`, no leading dot (no
    hidden files), unique even on a case-insensitive file system (``_2``, ``_3`` … added)."""
    out, taken = [], set()
    for name in names:
        stem = safe_name(str(name)).lstrip(".") or "layer"
        candidate, k = stem, 1
        while candidate.lower() in taken:
            k += 1
            candidate = f"{stem}_{k}"
        taken.add(candidate.lower())
        out.append(f"{WEIGHTS_DIR}/{candidate}.png")
    return out


def map_file_names(eroded: bool) -> list:
    """The files :func:`export_maps` writes besides the layer weights, in order."""
    names = [HEIGHT_FILE] + [f"{f}.exr" for f in FIELD_MAPS] + [ASPECT_FILE]
    if eroded:
        names += [DEPOSITION_FILE, EROSION_JSON]
    return names + [WEIGHTS_JSON]


def aspect_map(heightmap) -> np.ndarray:
    """Compass degrees each sample's slope faces, float32 [0, 360), :data:`FLAT_ASPECT` where
    flat (``analysis.aspect`` at the map's true spacings)."""
    from .analysis import aspect

    a = aspect(heightmap.heights, heightmap.cell_xy_m)
    deg = np.array(a.degrees, dtype=np.float32)
    deg[a.flat] = FLAT_ASPECT
    return deg


def visible_layer_weights(plan, heightmap, fields=None) -> np.ndarray:
    """float32 (layers, rows, cols): how much of each plan layer reaches the final colour at
    each sample (``reference.visible_weights`` of the effective masks, the masks evaluated
    by the reference at the map's vertex grid with ``fields`` — ``terrain.fields_for``).
    They sum to 1 at each sample (within float32)."""
    from . import reference

    pts, nrm = reference.grid_points_normals(heightmap.heights, *heightmap.cell_xy_m)
    heights = pts[..., 2]
    slopes = reference.slope_degrees(nrm)
    masks = np.ones((len(plan.layers),) + heights.shape, np.float32)
    for lp in plan.layers:
        masks[lp.index] = reference.layer_mask(lp, pts, heights, slopes, nrm, fields)
    del pts
    return reference.visible_weights(plan, reference.effective_masks(plan, masks))


def quantise_weights(weights) -> np.ndarray:
    """Weights (layers, ...) in [0, 1] summing to 1 → uint16 codes (value/65535) that sum to
    exactly :data:`WEIGHT_MAX` wherever the weights sum to 1: each weight is rounded down and
    the codes still missing go, one each, to the layers with the largest remainders — so no
    code is more than 1 from the weight × 65535."""
    w = np.clip(np.asarray(weights, np.float64), 0.0, 1.0) * WEIGHT_MAX
    if w.ndim < 1 or w.shape[0] < 1:
        raise ValueError(f"expected (layers, ...) weights, got shape {w.shape}")
    q = np.floor(w)
    count = w.shape[0]
    short = np.clip(WEIGHT_MAX - q.sum(axis=0), 0, count)
    rest = w - q
    del w
    if count <= _PAIRWISE_LAYERS:           # rank = layers ahead (larger remainder, ties by order)
        rank = np.zeros(rest.shape, np.int16)
        for i in range(count):
            for j in range(count):
                if j != i:
                    rank[i] += (rest[j] >= rest[i]) if j < i else (rest[j] > rest[i])
    else:
        rank = np.argsort(np.argsort(-rest, axis=0, kind="stable"), axis=0, kind="stable")
    q += rank < short
    return np.minimum(q, WEIGHT_MAX).astype(np.uint16)


#: Weights :func:`export_maps` quantises at a time (rows × columns × layers).
_QUANTISE_BLOCK = 1 << 22

#: Up to this many layers :func:`quantise_weights` ranks the remainders by pairwise comparison
#: (faster than two sorts along the layer axis).
_PAIRWISE_LAYERS = 12


@dataclasses.dataclass(frozen=True)
class MapsResult:
    """What :func:`export_maps` wrote."""

    folder: pathlib.Path
    files: tuple
    """Every written file (absolute paths), in order: the EXRs, erosion.json, weights.json,
    then the weight PNGs in layer order."""
    cols: int
    rows: int
    cell_xy_m: tuple
    layers: tuple
    """(layer name, file relative to the folder) in the plan's order."""
    eroded: bool
    erosion: dict | None
    """erosion.json's content when eroded, else None."""
    warnings: tuple
    seconds: dict
    """Time of each step, seconds ("terrain", "flow", ..., "weights", "write")."""


def _refuse_existing(paths, overwrite: bool, fix: str) -> None:
    for p in paths:
        if p.is_dir():
            raise OutputError(p, "is a folder; cannot replace it with a file",
                              "remove or rename it, or choose another folder")
        if p.exists() and not overwrite:
            raise OutputError(p, "already exists; refusing to overwrite it", fix)


def _make_folders(folder: pathlib.Path) -> list:
    """Create ``folder`` and its missing parents; the ones created, innermost last."""
    missing = []
    p = folder
    while not p.is_dir():
        if p.exists():
            raise OutputError(p, "is a file, not a folder", "choose a folder")
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    created = []
    try:
        for p in reversed(missing):
            p.mkdir()
            created.append(p)
    except OSError as exc:
        _remove_folders(created)
        raise OutputError(folder, f"cannot create the folder: {exc.strerror or exc}",
                          None) from None
    return created


def _remove_folders(created) -> None:
    for p in reversed(created):
        try:
            p.rmdir()                   # only if still empty
        except OSError:
            pass


def _exr_writer(values, what: str, hm):
    from .exr import write_exr

    text = (f"RTC Terrain {what}: {_DESCRIPTIONS[what]}; {hm.cols}x{hm.rows} samples of "
            f"{hm.cell_x_m:g} x {hm.cell_y_m:g} m; row 0 north, column 0 west")

    def write(tmp):
        write_exr(tmp, values, channels=(EXR_CHANNEL,), attributes={"comments": text})
    return write


def _json_writer(data):
    text = json.dumps(data, indent=2, ensure_ascii=False) + "\n"

    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    return write


def _png_writer(codes):
    from .png import encode_png_grey16

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(encode_png_grey16(codes))
    return write


def _finite(values, what, out_dir) -> np.ndarray:
    v = np.ascontiguousarray(values, dtype=np.float32)
    if not np.isfinite(v).all():
        raise OutputError(out_dir / f"{what}.exr", f"the {what} map holds non-finite values")
    return v


def _erosion_record(params, volumes) -> dict:
    return {
        "volume_before_m3": volumes["volume_before_m3"],
        "volume_after_m3": volumes["volume_after_m3"],
        "volume_out_m3": volumes["volume_out_m3"],
        "suspended_m3": volumes["suspended_m3"],
        "water_out_m3": volumes["water_out_m3"],
        "time_step_s": volumes["time_step_s"],
        "parameters": dataclasses.asdict(params),
        "note": "Volumes of material above the un-eroded map's lowest sample, before and after "
                "erosion (suspended sediment laid down where it was included), and the "
                "sediment carried over open edges (0 with closed edges): volume_before_m3 − "
                "volume_out_m3 = volume_after_m3 up to float rounding. deposition.exr holds "
                "the metres laid down at each sample.",
    }


def _unique_keys(names) -> list:
    """The layer names, a repeated one as "name #2", "name #3" … (JSON object keys)."""
    out: list = []
    for n in names:
        key, k = n, 1
        while key in out:
            k += 1
            key = f"{n} #{k}"
        out.append(key)
    return out


def _weights_record(scene, hm, plan, files) -> dict:
    names = [lp.name for lp in plan.layers]
    return {
        "scene": scene.name,
        "size": {"cols": hm.cols, "rows": hm.rows},
        "cell_size_m": {"x": hm.cell_x_m, "y": hm.cell_y_m},
        "extent_m": {"x": (hm.cols - 1) * hm.cell_x_m, "y": (hm.rows - 1) * hm.cell_y_m},
        "orientation": "north-up: row 0 (the top of each image) is the north edge, column 0 "
                       "the west edge; one pixel per heightmap sample",
        "encoding": f"16-bit grey PNG, weight = value / {WEIGHT_MAX}",
        "order": list(files),
        "layers": [{"name": lp.name, "file": f, "index": lp.index, "depth": lp.depth,
                    "parent": names[lp.parent] if lp.parent >= 0 else None}
                   for lp, f in zip(plan.layers, files)],
        "files": dict(zip(_unique_keys(names), files)),
        "note": "Each layer's visible weight: how much of it reaches the final colour (its "
                "own mask times its ancestors', times 1 minus that of every layer after it in "
                "this order, which is drawn over it). The weights of all layers sum to 1 at "
                f"each sample: the 16-bit values sum to exactly {WEIGHT_MAX}.",
    }


def export_maps(scene, out_dir, overwrite: bool = False, *, progress=None,
                overwrite_fix: str = OVERWRITE_FIX) -> MapsResult:
    """Write the maps of ``scene`` (module docstring) into ``out_dir`` (created, with its
    parents, if missing); returns what was written. Raises :class:`~.errors.RTCError` with
    one clear message (an existing file without ``overwrite``: :class:`OutputError` with
    ``overwrite_fix`` as its advice), before anything is written. ``progress(text)`` gets one
    line per step."""
    from . import terrain
    from .scene import validate_scene
    from .terrain_fields import compute_fields

    say = progress or (lambda text: None)
    out_dir = pathlib.Path(os.fspath(out_dir)).absolute()
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(out_dir, "is a file, not a folder", "choose a folder")
    validate_scene(scene)
    params = scene.terrain.erosion
    _refuse_existing([out_dir / n for n in map_file_names(params is not None)], overwrite,
                     overwrite_fix)
    sub = out_dir / WEIGHTS_DIR
    if sub.exists() and not sub.is_dir():
        raise OutputError(sub, "is a file, not a folder", "remove or rename it")
    seconds = {}
    t0 = time.monotonic()
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    seconds["terrain"] = time.monotonic() - t0
    eroded = params is not None and hm.deposition_m is not None
    names = map_file_names(eroded)
    layer_files = layer_file_names(lp.name for lp in plan.layers)
    _refuse_existing([out_dir / n for n in names + layer_files], overwrite, overwrite_fix)
    say(f"terrain {hm.cols}×{hm.rows} at {hm.cell_text}, {len(plan.layers)} layers "
        f"({seconds['terrain']:.1f} s)")

    maps = {"height": _finite(hm.heights, "height", out_dir)}
    for name in FIELD_MAPS + (("deposition",) if eroded else ()):
        t = time.monotonic()
        maps[name] = _finite(compute_fields(hm, (name,))[name], name, out_dir)
        seconds[name] = time.monotonic() - t
        say(f"computed {name} ({seconds[name]:.1f} s)")
    t = time.monotonic()
    maps["aspect"] = aspect_map(hm)
    seconds["aspect"] = time.monotonic() - t
    erosion = None
    if eroded:
        volumes = terrain.erosion_volumes(hm, params)
        if volumes is None:              # evicted from the cache meanwhile: erode once more
            volumes = terrain.erosion_volumes(terrain.load_terrain(scene), params)
        if volumes is None:
            raise RTCError(f"{out_dir}: the erosion's volumes are not available")
        erosion = _erosion_record(params, volumes)

    t = time.monotonic()
    weights = visible_layer_weights(plan, hm, terrain.fields_for(plan, hm))
    codes = np.empty(weights.shape, np.uint16)
    step = max(1, _QUANTISE_BLOCK // max(1, weights.shape[0] * hm.cols))
    for r in range(0, hm.rows, step):           # bounded float64 temporaries
        codes[:, r:r + step] = quantise_weights(weights[:, r:r + step])
    del weights
    seconds["weights"] = time.monotonic() - t
    say(f"weights of {len(plan.layers)} layers ({seconds['weights']:.1f} s)")

    jobs = [(HEIGHT_FILE, _exr_writer(maps["height"], "height", hm))]
    jobs += [(f"{f}.exr", _exr_writer(maps[f], f, hm)) for f in FIELD_MAPS]
    jobs.append((ASPECT_FILE, _exr_writer(maps["aspect"], "aspect", hm)))
    if eroded:
        jobs.append((DEPOSITION_FILE, _exr_writer(maps["deposition"], "deposition", hm)))
        jobs.append((EROSION_JSON, _json_writer(erosion)))
    jobs.append((WEIGHTS_JSON, _json_writer(_weights_record(scene, hm, plan, layer_files))))
    jobs += [(f, _png_writer(codes[lp.index])) for lp, f in zip(plan.layers, layer_files)]

    t = time.monotonic()
    files = _write_all(out_dir, jobs, overwrite, overwrite_fix)
    seconds["write"] = time.monotonic() - t
    for f in files:
        say(f"wrote {f}")
    return MapsResult(out_dir, tuple(files), hm.cols, hm.rows, hm.cell_xy_m,
                      tuple((lp.name, f) for lp, f in zip(plan.layers, layer_files)), eroded,
                      erosion, tuple(plan.warnings), seconds)


def _write_all(out_dir: pathlib.Path, jobs, overwrite: bool, fix: str) -> list:
    """Run each ``(relative name, write(tmp))`` into a temporary file beside its target, then
    rename them all into place; on any failure remove every temporary file and every folder
    made here."""
    created = _make_folders(out_dir)
    pending = []
    try:
        if any("/" in name for name, _ in jobs):
            created += _make_folders(out_dir / WEIGHTS_DIR)
        for name, write in jobs:
            p = PendingOutput(out_dir / name, overwrite, error=OutputError, overwrite_fix=fix)
            pending.append(p)
            try:
                write(p.tmp)
            except OSError as exc:
                raise OutputError(p.path, f"write failed: {exc.strerror or exc}; nothing was "
                                  "written", None) from exc
            except ValueError as exc:
                raise OutputError(p.path, str(exc)) from None
        done = []
        for p in pending:
            done.append(p.commit())
        return done
    except BaseException:
        for p in pending:
            p.discard()
        _remove_folders(created)
        raise
