"""Octaves against error against time (issue: what accuracy costs).

Per preset, the material is built for several octave settings of the same
plan and each is rendered side by side (``--repeats`` rounds, every variant
once a round; the re-sync after a material switch is not timed):

* ``full`` — the preset as it is;
* ``k<n>`` — colour *and* bump octaves capped at n (``plan_for(...,
  max_colour_octaves=n, max_bump_octaves=n)``), n = 1 .. the largest count;
* ``c<n>`` / ``b<n>`` — only the colour / only the bump octaves capped (for
  the cost of one more colour octave against one more bump octave);
* ``footprint`` (and ``footprint_colour`` / ``footprint_bump``: the same cap on
  the colour or on the bump octaves only) — every octave whose wavelength 1/f is finer than the pixel
  footprint at the nearest visible terrain dropped, per layer, for the whole
  scene (``terrain_model.quality``: nearest distance by a ray march over the
  height field, checked here against Blender's own ``scene.ray_cast``;
  footprint = distance × 2·tan(fov/2) / width).

Error: each variant's image against ``full`` at the same samples and seed
(the sampling noise is then largely common, so this is the bias the cap
adds), and, for scale, the noise floor: ``full`` against ``full`` with
another seed. Time: median render seconds and the ratio to ``full``.
Costs: least-squares slopes of time against the cap (seconds per added
colour octave, per added bump octave) and, over all variants, against the
number of colour and bump Noise Texture nodes in the graph (a colour octave
adds one node to each of up to three colour turbulences; a bump octave adds
one node that the Bump node evaluates three times, design-notes §2).

Renders use the preset's terrain with render subdivision capped at
``--subdivision-cap`` (0): each switch re-syncs the mesh (0.2 s at level 0,
1.5 s at level 1 for a 257² map here), and the shading cost per sample does
not depend on the level. The colour-only / bump-only sweeps run on
``--cost-presets`` (desert: one layer, so every node shows everywhere, and
mountains); the others get the joint caps and the footprint cap.

    .venv/bin/python benchmarks/bench_octaves.py [--quick] [--presets desert] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import _metrics as M  # noqa: E402
import _render as R  # noqa: E402
from _common import machine  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402

from rtc_terrain.terrain_model import quality as Q  # noqa: E402
from rtc_terrain.terrain_model.layers import iter_preorder  # noqa: E402
from rtc_terrain.terrain_model.terrain import plan_for  # noqa: E402


def noise_nodes(plan) -> dict:
    """Noise Texture nodes per kind in the plan's graph (colour, bump, crossover)."""
    c = b = x = 0
    for lp in plan.layers:
        c += sum(tp.octaves for tp in lp.colour_turbulence if tp is not None)
        b += lp.bump.turbulence.octaves if lp.bump is not None else 0
        x += lp.crossover.octaves if lp.crossover is not None else 0
    return {"colour": c, "bump": b, "crossover": x}


def signature(plan) -> tuple:
    return tuple((tuple(tp.octaves if tp else 0 for tp in lp.colour_turbulence),
                  lp.bump.turbulence.octaves if lp.bump else 0) for lp in plan.layers)


def bpy_nearest_distance(session, grid=(64, 40)) -> float:
    """The same rays as ``quality.camera_rays``, cast by Blender against the evaluated terrain."""
    dg = bpy.context.evaluated_depsgraph_get()
    o, dirs = Q.camera_rays(session.spec, session.heightmap, grid)
    origin = Vector(tuple(o))
    best = math.inf
    for d in dirs:
        hit, loc, *_ = session.scene.ray_cast(dg, origin, Vector(tuple(d)))
        if hit:
            best = min(best, (loc - origin).length)
    return best


def fit(xs, ys):
    """Least-squares slope and its standard error."""
    x = np.asarray(xs, float)
    y = np.asarray(ys, float)
    if x.size < 2 or np.ptp(x) == 0:
        return float("nan"), float("nan")
    A = np.stack([x, np.ones_like(x)], 1)
    coef, res, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = max(x.size - 2, 1)
    resid = y - A @ coef
    s2 = float(resid @ resid) / dof
    se = math.sqrt(s2 / float(((x - x.mean()) ** 2).sum()))
    return float(coef[0]), se


def run_preset(preset, res, spp, repeats, subdivision_cap, sweeps=True, log=print):
    t_start = time.perf_counter()
    s = R.Session(preset, res, samples=spp, subdivision_cap=subdivision_cap)
    full = s.result.plan
    n_colour = max((tp.octaves for lp in full.layers for tp in lp.colour_turbulence
                    if tp is not None), default=0)
    n_bump = max((lp.bump.turbulence.octaves for lp in full.layers if lp.bump is not None),
                 default=0)
    n = max(n_colour, n_bump)
    variants = {"full": ({}, full)}
    seen = {signature(full): "full"}

    def add(key, kw, plan=None):
        plan = plan if plan is not None else s.plan(**kw)
        sig = (signature(plan), tuple(float(tp.bias) for lp in plan.layers
                                      for tp in lp.colour_turbulence if tp is not None))
        if sig in seen:
            return seen[sig]
        seen[sig] = key
        variants[key] = (kw, plan)
        return key

    joint = {k: add(f"k{k}", {"max_colour_octaves": k, "max_bump_octaves": k})
             for k in range(1, n + 1)}
    colour_only = ({k: add(f"c{k}", {"max_colour_octaves": k}) for k in range(1, n_colour + 1)}
                   if sweeps else {})
    bump_only = ({k: add(f"b{k}", {"max_bump_octaves": k}) for k in range(1, n_bump + 1)}
                 if sweeps else {})
    fp = Q.footprint_for(s.spec, s.heightmap, res[0])
    fp["bpy_distance_m"] = bpy_nearest_distance(s)
    fp_native = Q.pixel_footprint_m(fp["distance_m"], s.spec.camera.fov_deg, s.spec.image.width)
    def capped_plan(footprint_m):
        spec = dataclasses.replace(s.spec, root=Q.footprint_capped_root(s.spec.root, footprint_m))
        return plan_for(spec, s.heightmap)

    fp_plan = capped_plan(fp["footprint_m"])
    fp_key = add("footprint", {"footprint_m": fp["footprint_m"]}, fp_plan)
    # the same cap through the plan: each dropped colour octave keeps its mean
    fp_mean_key = add("footprint_mean", {"footprint_m": fp["footprint_m"]},
                      plan_for(s.spec, s.heightmap, octave_caps=Q.footprint_caps(fp["footprint_m"])))
    native_plan = capped_plan(fp_native)

    def half_capped(part):
        """The footprint cap on the colour octaves only, or on the bump octaves only."""
        root = s.spec.root.copy()
        capped = Q.footprint_capped_root(s.spec.root, fp["footprint_m"])
        for a, b in zip(iter_preorder(root), iter_preorder(capped)):
            if part == "colour":
                a.layer.colour_noise.octaves = b.layer.colour_noise.octaves
            else:
                a.layer.bump.noise.octaves = b.layer.bump.noise.octaves
        return plan_for(dataclasses.replace(s.spec, root=root), s.heightmap)

    fp_colour_key = add("footprint_colour", {}, half_capped("colour"))
    fp_bump_key = add("footprint_bump", {}, half_capped("bump"))
    for key, (kw, plan) in variants.items():
        if key != "full":
            s.add_material(key, plan)
    s.materials["full"] = s.materials["shipped"]

    keys = list(variants)
    times = {k: [] for k in keys}
    walls = {k: [] for k in keys}
    paths = {}
    for rep in range(repeats):
        for k in (keys if rep % 2 == 0 else keys[::-1]):
            s.use(k)
            paths[k], secs = s.render(f"oct_{k}")
            times[k].append(secs)
            walls[k].append(s.last["wall"])
    # noise floor: full with another seed
    s.use("full")
    s.set(seed=1)
    seed1, _ = s.render("oct_full_seed1")
    s.set(seed=0)
    ref = M.display(paths["full"])
    noise = M.compare(M.display(seed1), ref)
    t_full = R.median(times["full"])
    rows = {}
    for k in keys:
        kw, plan = variants[k]
        e = M.compare(M.display(paths[k]), ref)
        rows[k] = {"key": k, **{a: kw.get(a) for a in ("max_colour_octaves", "max_bump_octaves")},
                   "seconds": R.median(times[k]), "times": times[k],
                   "wall_seconds": R.median(walls[k]),
                   "time_ratio": R.median(times[k]) / t_full, **e,
                   "noise_nodes": noise_nodes(plan), "signature": signature(plan)}
    # costs: seconds per added octave along the colour-only and bump-only sweeps
    def sweep(mapping, top):
        ks = sorted(mapping)
        pts = [(k, rows[mapping[k]]["seconds"]) for k in ks]
        return pts

    c_pts = sweep(colour_only, n_colour)
    b_pts = sweep(bump_only, n_bump)
    c_slope, c_se = fit(*zip(*c_pts)) if len(c_pts) > 1 else (float("nan"),) * 2
    b_slope, b_se = fit(*zip(*b_pts)) if len(b_pts) > 1 else (float("nan"),) * 2
    # per Noise node, over every variant: t = t0 + a·colour nodes + b·bump nodes
    X = np.array([[rows[k]["noise_nodes"]["colour"], rows[k]["noise_nodes"]["bump"], 1.0]
                  for k in keys])
    Y = np.array([rows[k]["seconds"] for k in keys])
    per_node = {"colour_s": float("nan"), "bump_s": float("nan")}
    if len(keys) >= 4 and np.linalg.matrix_rank(X) == 3:
        coef, *_ = np.linalg.lstsq(X, Y, rcond=None)
        resid = Y - X @ coef
        cov = np.linalg.inv(X.T @ X) * float(resid @ resid) / max(len(keys) - 3, 1)
        per_node = {"colour_s": float(coef[0]), "bump_s": float(coef[1]),
                    "colour_se": float(math.sqrt(cov[0, 0])), "bump_se": float(math.sqrt(cov[1, 1])),
                    "intercept_s": float(coef[2])}
    per_colour_turbulences = max((sum(tp is not None for tp in lp.colour_turbulence)
                                  for lp in full.layers), default=0)
    out = {"preset": preset, "preset_sha256": s.preset_sha256, "resolution": list(res), "samples": spp,
           "subdivision_render": s.spec.terrain.subdivision_render,
           "octaves": {"colour": n_colour, "bump": n_bump},
           "colour_turbulences_per_layer": per_colour_turbulences,
           "layers": len(full.layers),
           "variants": rows, "joint": joint, "colour_only": colour_only, "bump_only": bump_only,
           "noise_floor": noise,
           "footprint": {**fp, "key": fp_key, "mean_key": fp_mean_key,
                         "colour_key": fp_colour_key,
                         "bump_key": fp_bump_key, "native_width_px": s.spec.image.width,
                         "native_footprint_m": fp_native,
                         "caps": [[sig[0], sig[1]] for sig in signature(fp_plan)],
                         "native_caps": [[sig[0], sig[1]] for sig in signature(native_plan)],
                         "full_caps": [[sig[0], sig[1]] for sig in signature(full)]},
           "cost": {"per_colour_octave_s": c_slope, "per_colour_octave_se": c_se,
                    "per_bump_octave_s": b_slope, "per_bump_octave_se": b_se,
                    "bump_vs_colour_per_octave": b_slope / c_slope if c_slope else float("nan"),
                    "per_node": per_node,
                    "bump_vs_colour_per_node": (per_node["bump_s"] / per_node["colour_s"]
                                                if per_node["colour_s"] else float("nan"))},
           "wall_seconds": time.perf_counter() - t_start}
    fr = rows[fp_key]
    fm = rows[fp_mean_key]
    log(f"{preset}: full {t_full:.2f} s; footprint {fp['footprint_m']:.3f} m at "
        f"{fp['distance_m']:.1f} m (bpy {fp['bpy_distance_m']:.1f} m) → {fp_key}: "
        f"×{fr['time_ratio']:.2f} time, RMSE {fr['rmse']:.4f}, with the means kept "
        f"{fp_mean_key}: ×{fm['time_ratio']:.2f}, RMSE {fm['rmse']:.4f} "
        f"(noise floor {noise['rmse']:.4f}); "
        f"per colour octave {c_slope * 1e3:.1f}±{c_se * 1e3:.1f} ms, per bump octave "
        f"{b_slope * 1e3:.1f}±{b_se * 1e3:.1f} ms; per node bump/colour "
        f"{out['cost']['bump_vs_colour_per_node']:.2f}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--presets", nargs="+")
    ap.add_argument("--res", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--spp", type=int)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--subdivision-cap", type=int, default=0)
    ap.add_argument("--cost-presets", nargs="*", default=None,
                    help="presets that also get the colour-only / bump-only sweeps "
                         "(default: desert and mountains)")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    presets = args.presets or (["desert"] if args.quick else list(R.PRESETS))
    res = tuple(args.res or ((32, 20) if args.quick else (64, 40)))
    spp = args.spp or (8 if args.quick else 32)
    print(f"machine: {machine()}; {res[0]}×{res[1]} px, {spp} spp, {args.repeats} repeats",
          flush=True)
    out = {"study": "octaves", "machine": machine(), "clock": R.CLOCK, "resolution": list(res), "samples": spp,
           "repeats": args.repeats, "subdivision_cap": args.subdivision_cap, "presets": {}}
    cost = args.cost_presets if args.cost_presets is not None else ["desert", "mountains"]
    for preset in presets:
        out["presets"][preset] = run_preset(preset, res, spp, args.repeats,
                                            args.subdivision_cap, sweeps=preset in cost,
                                            log=lambda m: print(m, flush=True))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
