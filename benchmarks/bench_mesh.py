"""Mesh resolution against height error against import + render time.

For each preset, every combination of decimation factor (``terrain.decimate``:
1, 2, 4, 8) and render subdivision level (0–3) is built from scratch
(``build_scene`` on factory settings: load or generate, decimate, plan,
material, mesh) and rendered twice with persistent data: the first render
("cold") includes Cycles' scene synchronisation — subdivision, BVH — the
second ("warm") only the sampling. ``--repeats`` rounds, every combination
once a round. Combinations above ``--max-faces`` render faces are skipped.

Errors, all in metres, all against the **full-resolution** heightmap:

``decimate_rms_m``
    ``terrain.decimate``'s own: the decimated grid re-interpolated
    bilinearly at every original sample it spans (0 for factor 1);
``vertices_rms_m``
    the evaluated (subdivided) mesh's vertices against the full-resolution
    heightmap sampled (bilinearly) at their x, y — what subdivision does to
    heights; the Catmull–Clark limit surface is a B-spline that does not pass
    through its control points, so this is > 0 even without decimation;
``samples_rms_m``
    the evaluated mesh, interpolated bilinearly on its own vertex grid, at
    every original sample position it spans — one measure for both
    decimation and subdivision (it equals ``decimate_rms_m`` at level 0);

and ``image_rmse``: the sRGB display image against the preset's own level
at factor 1 (same samples and seed), so the error a coarser mesh shows.

    .venv/bin/python benchmarks/bench_mesh.py [--quick] [--presets ruapehu] [--json out.json]
"""

from __future__ import annotations

import argparse
import copy
import json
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
from mathutils.bvhtree import BVHTree  # noqa: E402

from rtc_terrain.node_groups.build import load_scene_terrain  # noqa: E402


def bilinear(h: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    rows, cols = h.shape
    col = np.clip(col, 0, cols - 1)
    row = np.clip(row, 0, rows - 1)
    c0 = np.minimum(col.astype(int), cols - 2)
    r0 = np.minimum(row.astype(int), rows - 2)
    tc, tr = col - c0, row - r0
    top = h[r0, c0] * (1 - tc) + h[r0, c0 + 1] * tc
    bottom = h[r0 + 1, c0] * (1 - tc) + h[r0 + 1, c0 + 1] * tc
    return top * (1 - tr) + bottom * tr


def height_errors(obj, full, small, factor: int, level: int) -> dict:
    """The evaluated terrain's heights against the full-resolution map (see the docstring)."""
    dg = bpy.context.evaluated_depsgraph_get()
    me = obj.evaluated_get(dg).data
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    hf = full.heights.astype(np.float64)
    rows, cols = hf.shape
    cell = float(full.cell_size_m)
    # the decimated map is centred on its own (possibly shorter) extent
    dx = ((small.cols - 1) * factor / 2.0 - (cols - 1) / 2.0) * cell
    dy = ((rows - 1) / 2.0 - (small.rows - 1) * factor / 2.0) * cell
    x = co[:, 0] + dx
    y = co[:, 1] + dy
    z = co[:, 2] + float(small.min_m)
    col = x / cell + (cols - 1) / 2.0
    row = (rows - 1) / 2.0 - y / cell
    vertices_rms = float(np.sqrt(np.mean((z - bilinear(hf, col, row)) ** 2)))
    # the evaluated surface at every original sample it spans: vertical rays (BVH of the
    # evaluated mesh, object space = the decimated map's own frame)
    tree = BVHTree.FromObject(obj, dg)
    span_r = (small.rows - 1) * factor
    span_c = (small.cols - 1) * factor
    top = float(co[:, 2].max()) + 10.0
    err = []
    for r in range(span_r + 1):
        yl = ((rows - 1) / 2.0 - r) * cell - dy
        for c in range(span_c + 1):
            xl = (c - (cols - 1) / 2.0) * cell - dx
            hit, *_ = tree.ray_cast(Vector((xl, yl, top)), Vector((0.0, 0.0, -1.0)))
            if hit is not None:
                err.append(hit[2] + float(small.min_m) - hf[r, c])
    samples_rms = float(np.sqrt(np.mean(np.square(err)))) if err else float("nan")
    return {"vertices_rms_m": vertices_rms, "samples_rms_m": samples_rms,
            "vertices": int(len(co)), "samples_hit": len(err)}


def run_preset(preset, res, spp, repeats, factors, levels, max_faces, log=print):
    t_start = time.perf_counter()
    base = R.load_preset(preset)
    own_level = base.terrain.subdivision_render
    full, _ = load_scene_terrain(base)
    combos = []
    levels = sorted(set(levels) | {own_level})
    for d in factors:
        rows_d = len(range(0, full.rows, d))
        cols_d = len(range(0, full.cols, d))
        for lev in levels:
            faces = (rows_d - 1) * (cols_d - 1) * 4 ** lev
            if faces <= max_faces or (d == 1 and lev == own_level):
                combos.append((d, lev, faces))
    baseline = (1, own_level)
    rec = {(d, lev): {"decimate": d, "level": lev, "faces": faces, "import": [], "cold": [],
                      "warm": [], "import_wall": [], "cold_wall": []}
           for d, lev, faces in combos}
    images = {}
    for rep in range(repeats):
        for d, lev, _ in (combos if rep % 2 == 0 else combos[::-1]):
            spec = copy.deepcopy(base)
            spec.terrain.decimate = d
            spec.terrain.subdivision_render = lev
            spec.terrain.subdivision_viewport = lev
            s = R.Session(preset, res, spec=spec, samples=spp)
            r = rec[(d, lev)]
            r["import"].append(s.build_s)
            r["import_wall"].append(s.build_wall)
            path = s.workdir / f"{preset}_mesh_d{d}_s{lev}.exr"
            r["cold"].append(s._render(path))
            r["cold_wall"].append(s.last["wall"])
            r["warm"].append(s._render(path))
            if rep == 0:
                images[(d, lev)] = M.display(path)
                r.update(height_errors(s.terrain, full, s.heightmap, d, lev))
                r["decimate_rms_m"] = float(s.result.decimation_rms_m)
                r["grid"] = [s.heightmap.cols, s.heightmap.rows]
    ref = images[baseline]
    rows = []
    for (d, lev), r in rec.items():
        r["import_seconds"] = R.median(r["import"])
        r["cold_seconds"] = R.median(r["cold"])
        r["warm_seconds"] = R.median(r["warm"])
        r["total_seconds"] = r["import_seconds"] + r["cold_seconds"]
        r["setup_seconds"] = r["import_seconds"] + r["cold_seconds"] - r["warm_seconds"]
        r["wall_total_seconds"] = R.median(r["import_wall"]) + R.median(r["cold_wall"])
        e = M.compare(images[(d, lev)], ref)
        r["image_rmse"], r["image_max"] = e["rmse"], e["max"]
        rows.append(r)
    out = {"preset": preset, "preset_sha256": R.preset_sha256(preset), "resolution": list(res),
           "samples": spp,
           "full_grid": [full.cols, full.rows], "cell_size_m": full.cell_size_m,
           "height_range_m": full.range_m, "own_level": own_level, "rows": rows,
           "wall_seconds": time.perf_counter() - t_start}
    b = rec[baseline]
    log(f"{preset}: full {full.cols}×{full.rows}, level {own_level}: import+render "
        f"{b['total_seconds']:.2f} s; " + "; ".join(
            f"d{r['decimate']} s{r['level']}: {r['total_seconds'] / b['total_seconds']:.2f}×, "
            f"{r['samples_rms_m']:.3f} m" for r in rows))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--presets", nargs="+")
    ap.add_argument("--res", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--spp", type=int)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--factors", type=int, nargs="+")
    ap.add_argument("--levels", type=int, nargs="+")
    ap.add_argument("--max-faces", type=float, default=1.1e6)
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    presets = args.presets or (["ruapehu"] if args.quick else ["ruapehu", "mountains"])
    res = tuple(args.res or ((32, 20) if args.quick else (64, 40)))
    spp = args.spp or (4 if args.quick else 16)
    factors = args.factors or ([1, 4] if args.quick else [1, 2, 4, 8])
    levels = args.levels or ([0, 2] if args.quick else [0, 1, 2, 3])
    print(f"machine: {machine()}; clock: {R.CLOCK} seconds; {args.repeats} repeats", flush=True)
    out = {"study": "mesh", "machine": machine(), "clock": R.CLOCK, "resolution": list(res),
           "samples": spp, "repeats": args.repeats, "max_faces": args.max_faces, "presets": {}}
    for preset in presets:
        out["presets"][preset] = run_preset(preset, res, spp, args.repeats, factors, levels,
                                            args.max_faces, log=lambda m: print(m, flush=True))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
