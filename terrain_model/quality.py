"""Auto quality: the cheapest measured settings that meet an error target (bpy-free).

Given a target error — the RMSE of the rendered image against a converged
render, in sRGB display units 0..1 (an 8-bit level is 1/255 ≈ 0.0039) — pick
the render samples (with adaptive sampling and the denoiser on or off), the
colour/bump octave caps and the terrain decimation from what the benchmark
suite measured (``benchmarks/run_all.py`` writes ``docs/benchmarks/front.json``).

The front holds, per preset, three measured sets at one reduced resolution:

``samples``
    every (samples, adaptive, denoise) configuration: its RMSE against a
    ≥ 1024-sample reference and its render seconds;
``octaves``
    octave options — ``full``, joint caps ``k`` (``plan_for(...,
    max_colour_octaves=k, max_bump_octaves=k)``) and ``footprint`` (octaves
    finer than the pixel footprint at the nearest visible terrain dropped,
    :func:`footprint_capped_root`): the RMSE against the full octaves at the
    same samples and seed (the bias the cap adds) and the render-time ratio;
``mesh`` (optional)
    decimation factors: the RMSE against the undecimated terrain at the same
    samples and seed, and the set-up seconds (import + scene synchronisation)
    relative to decimation 1.

A combination's error is bounded by the **sum** of its parts' RMSEs (RMSE is
a norm, so ‖a + b + c‖ ≤ ‖a‖ + ‖b‖ + ‖c‖ when the deviations add), its time
is ``samples seconds × octave time ratio + mesh set-up seconds``.
:func:`pick` returns the cheapest combination whose bound meets the target;
:func:`apply_pick` turns it into a scene (samples, adaptive threshold,
denoise, decimation, octave counts in the layer tree — the same plan that
``plan_for(..., max_colour_octaves=k, max_bump_octaves=k)`` gives).

The footprint helpers (:func:`nearest_visible_distance`,
:func:`pixel_footprint_m`, :func:`kept_octaves`) need only the scene and its
heightmap: a numpy ray march of the camera's rays over the bilinear height
field.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import pathlib
from dataclasses import asdict, dataclass, field

import numpy as np

from .dicing import camera_frame
from .heightmap import Heightmap
from .layers import Layer, NoiseParams, iter_preorder
from .plan import OctaveSplit, SplitLevel, octave_table

__all__ = ["FRONT_PATH", "QualityPick", "load_front", "front_is_current", "candidates", "pick", "apply_pick",
           "cap_root", "footprint_capped_root", "footprint_caps", "scene_octave_caps",
           "kept_octaves", "pixel_footprint_m",
           "nearest_visible_distance", "visible_distances", "camera_rays", "octave_split",
           "octave_split_text", "plan_noise_cost", "SPLIT_BAND", "footprint_for",
           "ADAPTIVE_THRESHOLD"]

#: Where the benchmark suite writes the measured front.
FRONT_PATH = pathlib.Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "front.json"
#: Adaptive sampling "on" in the front (Blender's default noise threshold).
ADAPTIVE_THRESHOLD = 0.01


# ---------------------------------------------------------------------------
# pixel footprint
# ---------------------------------------------------------------------------

def pixel_footprint_m(distance_m: float, fov_deg: float, width_px: int) -> float:
    """Width (metres) one pixel covers at ``distance_m``: d · 2·tan(fov/2) / width."""
    return float(distance_m) * 2.0 * math.tan(math.radians(fov_deg) / 2.0) / int(width_px)


def _height_above_min(hm: Heightmap, x: np.ndarray, y: np.ndarray):
    """Bilinear height above the lowest sample at map-centred (x, y); NaN off the map."""
    h = hm.heights
    rows, cols = h.shape
    c = x / hm.cell_x_m + (cols - 1) / 2.0
    r = (rows - 1) / 2.0 - y / hm.cell_y_m
    inside = (c >= 0) & (c <= cols - 1) & (r >= 0) & (r <= rows - 1)
    c = np.clip(c, 0, cols - 1)
    r = np.clip(r, 0, rows - 1)
    c0 = np.minimum(c.astype(int), cols - 2)
    r0 = np.minimum(r.astype(int), rows - 2)
    tc, tr = c - c0, r - r0
    q = h.astype(np.float64) - float(hm.min_m)
    top = q[r0, c0] * (1 - tc) + q[r0, c0 + 1] * tc
    bottom = q[r0 + 1, c0] * (1 - tc) + q[r0 + 1, c0 + 1] * tc
    z = top * (1 - tr) + bottom * tr
    return np.where(inside, z, np.nan)


def camera_rays(scene, heightmap: Heightmap, grid=(64, 40)):
    """Origin (3,) and unit directions (n, 3) of rays through a ``grid`` over the frame.

    The grid spans the whole frame, edges included (the nearest terrain is
    usually on the bottom edge); the aspect ratio is the scene's image. The
    camera is placed as ``scene_setup`` places it (terrain object at the origin,
    unit scale; horizontal FOV).
    """
    origin, rotation, t = camera_frame(scene, heightmap)
    aspect = scene.image.height / scene.image.width
    u = np.linspace(-1.0, 1.0, int(grid[0])) * t
    v = np.linspace(-1.0, 1.0, int(grid[1])) * t * aspect
    uu, vv = np.meshgrid(u, v)
    local = np.stack([uu.ravel(), vv.ravel(), -np.ones(uu.size)], axis=1)
    d = local @ rotation.T
    return origin, d / np.linalg.norm(d, axis=1, keepdims=True)


def nearest_visible_distance(scene, heightmap: Heightmap, grid=(64, 40)) -> float:
    """Distance (m) from the camera to the nearest terrain point its rays hit; ``inf`` when
    no ray hits the terrain (:func:`visible_distances`)."""
    return float(np.min(visible_distances(scene, heightmap, grid)))


def visible_distances(scene, heightmap: Heightmap, grid=(64, 40)) -> np.ndarray:
    """Distance (m) along each of :func:`camera_rays`' rays to the terrain, ``inf`` where a
    ray misses it: (grid[0]·grid[1],) float64, row-major over the frame.

    A ray march over the bilinear height field (step half a cell, then
    bisection to 1e-4 of a cell).
    """
    o, d = camera_rays(scene, heightmap, grid)
    ex, ey = heightmap.extent_m
    far = math.hypot(ex, ey) + heightmap.range_m + abs(o[2]) + math.hypot(o[0], o[1])
    step = 0.5 * min(heightmap.cell_xy_m)
    n = int(far / step) + 2
    hit_t = np.full(d.shape[0], np.inf)
    alive = np.ones(d.shape[0], bool)
    entered = np.zeros(d.shape[0], bool)
    for k in range(1, n + 1):
        idx = np.nonzero(alive)[0]
        if idx.size == 0:
            break
        tk = k * step
        p = o + tk * d[idx]
        h = _height_above_min(heightmap, p[:, 0], p[:, 1])
        on_map = ~np.isnan(h)
        below = on_map & (p[:, 2] <= np.nan_to_num(h, nan=-np.inf))
        if np.any(below):
            hit = idx[below]
            lo = np.full(hit.size, (k - 1) * step)
            hi = np.full(hit.size, tk)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                q = o + mid[:, None] * d[hit]
                hq = _height_above_min(heightmap, q[:, 0], q[:, 1])
                under = q[:, 2] <= np.nan_to_num(hq, nan=-np.inf)
                hi = np.where(under, mid, hi)
                lo = np.where(under, lo, mid)
                if float(np.max(hi - lo)) < 1e-4 * min(heightmap.cell_xy_m):
                    break
            hit_t[hit] = hi
            alive[hit] = False
        # the map is convex in (x, y): a ray that was over it and has left never returns
        left = entered[idx] & ~on_map
        alive[idx[left]] = False
        entered[idx[on_map]] = True
    return hit_t


def footprint_for(scene, heightmap: Heightmap, width_px: int | None = None,
                  grid=(64, 40)) -> dict:
    """Nearest visible distance and the pixel footprint there, at ``width_px`` (default: the scene's)."""
    width = int(width_px or scene.image.width)
    dist = nearest_visible_distance(scene, heightmap, grid)
    return {"distance_m": dist, "width_px": width,
            "footprint_m": pixel_footprint_m(dist, scene.camera.fov_deg, width)}


# ---------------------------------------------------------------------------
# octave caps
# ---------------------------------------------------------------------------

def kept_octaves(noise: NoiseParams, footprint_m: float, frequency_scale: float = 1.0) -> int:
    """Octaves of ``noise`` whose wavelength 1/f_i is not finer than ``footprint_m``.

    f_i as ``plan.octave_table`` computes them (float32, f_{i+1} = f_i / p). At
    least one octave is kept (dropping all would switch the feature off and
    move its mean, not just remove sub-pixel detail); 0 octaves stay 0.
    """
    n = int(noise.octaves)
    if n <= 0:
        return n
    f, _, _ = octave_table(NoiseParams(noise.frequency, 1.0, n, noise.persistence),
                           frequency_scale=frequency_scale, max_coordinate_m=1.0)
    if f.size == 0:
        return n
    coarse = int(np.count_nonzero(1.0 / f.astype(np.float64) >= float(footprint_m)))
    return max(1, min(n, coarse))


def footprint_caps(footprint_m: float):
    """``plan_scene(octave_caps=…)`` for the footprint cap: per layer (colour, bump) octaves
    not finer than ``footprint_m`` (:func:`kept_octaves`). Through the plan a dropped colour
    octave keeps its mean (``TurbulencePlan.bias``), so the cap removes only detail."""
    def caps(layer: Layer):
        return (kept_octaves(layer.colour_noise, footprint_m),
                kept_octaves(layer.bump.noise, footprint_m, layer.bump.mimic))
    return caps


def scene_octave_caps(scene, heightmap: Heightmap):
    """The ``plan_scene`` caps ``scene.image.octaves`` asks for: None ("full"), or
    :func:`footprint_caps` at the footprint of the scene's nearest visible terrain
    ("footprint", and the near part of "near_far")."""
    if getattr(scene.image, "octaves", "full") not in ("footprint", "near_far"):
        return None
    return footprint_caps(footprint_for(scene, heightmap)["footprint_m"])


# ---------------------------------------------------------------------------
# the near/far octave split
# ---------------------------------------------------------------------------

#: The far layers blend in over camera distances D .. SPLIT_BAND·D (smoothstep).
SPLIT_BAND = 1.25
#: A split is made only where the cost model predicts at least this share of the shading
#: saved against the near layers everywhere (the band evaluates both halves). The model ran
#: up to 5 % optimistic (benchmarks/bench_octave_split.py: Alpine valley predicted ×0.95,
#: measured ×1.00), so a smaller predicted saving is not taken.
SPLIT_MIN_SAVING = 0.08
#: A level is added to the split only while it saves at least this share of the shading.
SPLIT_STEP_SAVING = 0.02
#: At most this many split levels (each a Mix Shader per changed layer).
SPLIT_MAX_LEVELS = 4
#: Cost model: noise evaluations a shading point costs besides the layers' octaves (the
#: terrain inputs, the masks, the BSDFs and light sampling), in Noise-node evaluations.
SPLIT_BASE_COST = 8.0


def plan_noise_cost(layers) -> float:
    """Noise evaluations of a shading point through ``layers`` (LayerPlans): every colour and
    crossover octave once, every bump octave three times (the Bump node evaluates its height
    at the point and two offsets, design notes §2), plus :data:`SPLIT_BASE_COST`."""
    n = SPLIT_BASE_COST
    for lp in layers:
        n += sum(t.octaves for t in lp.colour_turbulence if t is not None)
        if lp.bump is not None:
            n += 3 * lp.bump.turbulence.octaves
        if lp.crossover is not None:
            n += lp.crossover.octaves
    return float(n)


def _wavelengths(layers) -> np.ndarray:
    out = []
    for lp in layers:
        ts = [t for t in lp.colour_turbulence if t is not None]
        if lp.bump is not None:
            ts.append(lp.bump.turbulence)
        for t in ts:
            f = np.asarray(t.frequencies, dtype=np.float64)
            out += list(1.0 / f[f > 0])
    return np.unique(np.asarray(out, dtype=np.float64))


def _octave_count(layers) -> int:
    return sum(sum(t.octaves for t in lp.colour_turbulence if t is not None)
               + (lp.bump.turbulence.octaves if lp.bump is not None else 0) for lp in layers)


def octave_split_text(plan) -> str:
    """One line on ``plan``'s near/far octave split (``image.octaves = "near_far"``)."""
    f = getattr(plan, "far", None)
    if f is None:
        return (f"no near/far octave split: none is predicted to save {SPLIT_MIN_SAVING:.0%} "
                "of the shading here, the footprint cap holds everywhere")
    n = _octave_count(plan.layers) - _octave_count(f.layers)
    at = ", ".join(f"{lv.start_m:.0f}" for lv in f.levels)
    steps = len(f.levels)
    return (f"near/far octave split at {at} m ({steps} step{'s' if steps != 1 else ''}, each "
            f"blended over ×{SPLIT_BAND:g} of its distance): beyond {f.levels[-1].end_m:.0f} m "
            f"{n} octave{'s' if n != 1 else ''} fewer over the layers (finer than "
            f"{f.far_footprint_m:.2f} m, a pixel there; means kept), predicted shading "
            f"×{f.predicted_ratio:.2f}")


def _split_cost(hit: np.ndarray, starts, costs) -> float:
    """Predicted noise evaluations over the rays ``hit`` (distances) for levels starting at
    ``starts`` (sorted) with ``costs`` = [near, level 1, …]: the band of a level pays for it
    and the stage before it."""
    per = np.full(hit.shape, costs[0], dtype=np.float64)
    for k, d in enumerate(starts, start=1):
        per = np.where(hit >= d, costs[k] + (hit < SPLIT_BAND * d) * costs[k - 1], per)
    return float(per.sum())


def octave_split(scene, heightmap: Heightmap, near, planner, grid=(64, 40),
                 min_saving: float = SPLIT_MIN_SAVING, max_levels: int = SPLIT_MAX_LEVELS,
                 force: bool = False):
    """The near/far split for ``near`` (a ScenePlan, the scene's footprint cap), or None
    where none is predicted to save ``min_saving`` (:data:`SPLIT_MIN_SAVING`) of the shading.

    ``planner(caps)`` compiles the scene with ``plan_scene(octave_caps=caps)``. Candidate
    split distances D are those beyond which one more of ``near``'s octaves is finer than a
    pixel (wavelength / footprint per metre of distance); a level at D has the layers of
    :func:`footprint_caps` at the footprint at D. The predicted cost counts, over the camera's
    rays (:func:`visible_distances`), each ray's noise evaluations (:func:`plan_noise_cost`)
    at the stage its distance falls in, both stages in a band D … ``SPLIT_BAND``·D. Levels
    are added greedily, the one that saves most first, while one saves at least
    :data:`SPLIT_STEP_SAVING` (at most ``max_levels``; bands never overlap). ``force``
    returns the split even where it is predicted not to pay (at least the best single level;
    for measuring what the chooser declines). Returns ``plan.OctaveSplit``.
    """
    t = visible_distances(scene, heightmap, grid)
    hit = t[np.isfinite(t)]
    if hit.size == 0:
        return None
    per_m = 2.0 * math.tan(math.radians(scene.camera.fov_deg) / 2.0) / int(scene.image.width)
    c_near = plan_noise_cost(near.layers)
    d0, d1 = float(hit.min()), float(hit.max())
    cands = {}
    for lam in _wavelengths(near.layers):
        start = float(lam / per_m) * (1.0 + 1e-6)      # octaves of this wavelength drop beyond
        if d0 < start < d1:
            far = planner(footprint_caps(start * per_m))
            cands[start] = (far, plan_noise_cost(far.layers))
    full_cost = hit.size * c_near
    chosen: list = []
    cost = full_cost
    while len(chosen) < max_levels:
        best = None
        for d in cands:
            if d in chosen:
                continue
            starts = sorted(chosen + [d])
            if any(b < SPLIT_BAND * a for a, b in zip(starts, starts[1:])):
                continue                                  # bands must not overlap
            costs = [c_near] + [cands[x][1] for x in starts]
            if any(b >= a for a, b in zip(costs, costs[1:])):
                continue                                  # each level must drop octaves
            trial = _split_cost(hit, starts, costs)
            if best is None or trial < best[0]:
                best = (trial, d)
        if best is None or (cost - best[0]) / full_cost < SPLIT_STEP_SAVING:
            break
        cost = best[0]
        chosen = sorted(chosen + [best[1]])
    ratio = cost / full_cost
    if force and not chosen and cands:             # the best single level, saving or not
        d = min(cands, key=lambda x: _split_cost(hit, [x], [c_near, cands[x][1]]))
        chosen = [d]
        ratio = _split_cost(hit, chosen, [c_near, cands[d][1]]) / full_cost
    if not chosen or (not force and ratio > 1.0 - min_saving):
        return None
    levels = tuple(SplitLevel(start_m=d, end_m=SPLIT_BAND * d, layers=cands[d][0].layers,
                              footprint_m=d * per_m) for d in chosen)
    return OctaveSplit(levels=levels, predicted_ratio=float(ratio))

def footprint_capped_root(root: Layer, footprint_m: float) -> Layer:
    """A copy of the tree with each layer's colour and bump octaves finer than the footprint
    dropped — *with* their means (the biased cap; :func:`footprint_caps` keeps them)."""
    out = root.copy()
    for entry in iter_preorder(out):
        layer = entry.layer
        layer.colour_noise.octaves = kept_octaves(layer.colour_noise, footprint_m)
        layer.bump.noise.octaves = kept_octaves(layer.bump.noise, footprint_m, layer.bump.mimic)
    return out


def cap_root(root: Layer, max_colour_octaves: int | None = None,
             max_bump_octaves: int | None = None) -> Layer:
    """A copy of the tree with octave counts capped (same plan as ``plan_for``'s caps)."""
    out = root.copy()
    for entry in iter_preorder(out):
        layer = entry.layer
        if max_colour_octaves is not None:
            layer.colour_noise.octaves = min(layer.colour_noise.octaves, int(max_colour_octaves))
        if max_bump_octaves is not None:
            layer.bump.noise.octaves = min(layer.bump.noise.octaves, int(max_bump_octaves))
    return out


# ---------------------------------------------------------------------------
# the front and the pick
# ---------------------------------------------------------------------------

def front_is_current(front: dict, preset: str, scene_path) -> bool:
    """Whether the preset file is the one the front was measured with (its SHA-256)."""
    sha = front["presets"][preset].get("preset_sha256")
    if sha is None:
        return True
    return hashlib.sha256(pathlib.Path(scene_path).read_bytes()).hexdigest() == sha


def load_front(path=None) -> dict:
    """The measured front (``docs/benchmarks/front.json`` by default)."""
    p = pathlib.Path(path) if path is not None else FRONT_PATH
    with open(p, encoding="utf-8") as fh:
        front = json.load(fh)
    if front.get("schema") != 1:
        raise ValueError(f"{p}: unknown front schema {front.get('schema')!r}")
    return front


@dataclass(frozen=True)
class QualityPick:
    """One combination of settings and what the front predicts for it."""

    preset: str
    samples: int
    adaptive: bool
    denoise: bool
    octaves: str
    """``"full"``, ``"k<n>"`` (joint cap n) or ``"footprint"``."""
    max_colour_octaves: int | None
    max_bump_octaves: int | None
    decimate: int
    error: float
    """Predicted RMSE bound (sum of the parts' measured RMSEs), sRGB 0..1."""
    seconds: float
    """Predicted render (+ mesh set-up) seconds at the front's resolution."""
    meets_target: bool = True
    parts: dict = field(default_factory=dict, compare=False)

    def as_dict(self) -> dict:
        return asdict(self)


def _preset(front: dict, preset: str | None) -> tuple[str, dict]:
    presets = front["presets"]
    if preset is None:
        preset = front.get("default_preset") or next(iter(presets))
    if preset not in presets:
        raise KeyError(f"no front for preset {preset!r} (have {sorted(presets)})")
    return preset, presets[preset]


def candidates(front: dict, preset: str | None = None) -> list[QualityPick]:
    """Every combination of the preset's measured samples × octave × mesh options."""
    preset, data = _preset(front, preset)
    octaves = data.get("octaves") or [{"option": "full", "max_colour_octaves": None,
                                        "max_bump_octaves": None, "rmse": 0.0,
                                        "time_ratio": 1.0}]
    mesh = data.get("mesh") or [{"decimate": 1, "rmse": 0.0, "setup_seconds": 0.0}]
    out = []
    for s in data["samples"]:
        for o in octaves:
            for m in mesh:
                err = float(s["rmse"]) + float(o["rmse"]) + float(m["rmse"])
                secs = float(s["seconds"]) * float(o["time_ratio"]) + float(m["setup_seconds"])
                out.append(QualityPick(
                    preset=preset, samples=int(s["samples"]), adaptive=bool(s["adaptive"]),
                    denoise=bool(s["denoise"]), octaves=str(o["option"]),
                    max_colour_octaves=o.get("max_colour_octaves"),
                    max_bump_octaves=o.get("max_bump_octaves"), decimate=int(m["decimate"]),
                    error=err, seconds=secs,
                    parts={"samples_rmse": float(s["rmse"]), "octaves_rmse": float(o["rmse"]),
                           "mesh_rmse": float(m["rmse"]), "samples_seconds": float(s["seconds"]),
                           "octave_time_ratio": float(o["time_ratio"]),
                           "mesh_setup_seconds": float(m["setup_seconds"])}))
    return out


def pick(target_rmse: float, preset: str | None = None, front: dict | None = None) -> QualityPick:
    """The cheapest combination whose predicted error is ≤ ``target_rmse``.

    Ties in time go to the smaller error. If nothing meets the target, the most
    accurate combination is returned with ``meets_target=False``.
    """
    if not (target_rmse > 0 and math.isfinite(target_rmse)):
        raise ValueError(f"target_rmse: {target_rmse!r} must be a finite number > 0")
    front = front if front is not None else load_front()
    cands = candidates(front, preset)
    ok = [c for c in cands if c.error <= target_rmse]
    if ok:
        return min(ok, key=lambda c: (c.seconds, c.error))
    best = min(cands, key=lambda c: (c.error, c.seconds))
    return QualityPick(**{**asdict(best), "meets_target": False})


def apply_pick(scene, choice: QualityPick, heightmap: Heightmap | None = None,
               width_px: int | None = None):
    """A copy of ``scene`` with the pick's samples, sampling, denoise, decimation and octaves.

    ``"footprint"`` sets ``image.octaves = "footprint"``: ``plan_for`` caps each layer at
    the footprint of the scene's own camera and width, keeping the dropped colour
    octaves' means (``heightmap`` and ``width_px`` are no longer needed and ignored).
    Fixed caps (``k<n>``) edit the octave counts as the front measured them.
    """
    out = copy.deepcopy(scene)
    out.image.samples = int(choice.samples)
    out.image.adaptive_threshold = ADAPTIVE_THRESHOLD if choice.adaptive else 0.0
    out.image.denoise = bool(choice.denoise)
    out.terrain.decimate = int(choice.decimate)
    if choice.octaves == "footprint":
        out.image.octaves = "footprint"      # plan_for caps each layer, keeping the means
    elif choice.max_colour_octaves is not None or choice.max_bump_octaves is not None:
        out.root = cap_root(out.root, choice.max_colour_octaves, choice.max_bump_octaves)
    return out
