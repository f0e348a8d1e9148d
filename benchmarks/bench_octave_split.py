"""The near/far octave split: what it saves, measured side by side (issue: quality a user can choose).

    .venv/bin/python benchmarks/bench_octave_split.py                  # every preset + vista, ~15 min
    .venv/bin/python benchmarks/bench_octave_split.py --scenes vista default --repeats 2

Every preset and the study scene ``benchmarks/scenes/vista.toml`` (a low camera over 4 km
of hills, eight octaves a layer) at the scene's camera and 320×200 px, 16 spp, seed 0, in
one Cycles session each (``_render.Session``: CPU seconds of the render alone, persistent
data, an untimed warm-up after each material switch). Materials, rendered in turn
``--repeats`` times (the fastest of each kept):

* ``full`` — every octave;
* ``footprint`` — the whole-scene cap at the nearest visible terrain (``image.octaves =
  "footprint"``);
* ``near_far`` — what ``image.octaves = "near_far"`` builds: the split where the cost model
  (``quality.octave_split``) predicts it saves ``SPLIT_MIN_SAVING`` of the shading, else the
  footprint cap;
* ``forced`` — the cost model's best split even where it predicts no saving, to measure what
  a split does where the chooser declines it.

Errors: RMSE of the sRGB image against ``full`` at the same seed (the cap's bias: the
sampling noise is common), beside the noise floor (``full`` with another seed). Writes
``docs/benchmarks/octave_split.md`` and ``.json``.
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
from _common import ROOT, machine  # noqa: E402

from rtc_terrain.terrain_model import quality as Q  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402
from rtc_terrain.terrain_model.terrain import octave_planner, plan_for  # noqa: E402

DOCS = ROOT / "docs" / "benchmarks"
STUDY = ROOT / "benchmarks" / "scenes"
SCENES = tuple(R.PRESETS) + ("vista",)


def scene_path(name: str) -> pathlib.Path:
    study = STUDY / f"{name}.toml"
    return study if study.is_file() else R.preset_path(name)


def plans(spec, hm):
    """{key: ScenePlan} for full / footprint / near_far / forced (None where one is the same)."""
    def with_mode(mode):
        return dataclasses.replace(spec, image=dataclasses.replace(spec.image, octaves=mode))
    full = plan_for(with_mode("full"), hm)
    footprint = plan_for(with_mode("footprint"), hm)
    near_far = plan_for(with_mode("near_far"), hm)
    split = Q.octave_split(spec, hm, footprint, octave_planner(spec, hm), force=True)
    forced = dataclasses.replace(footprint, far=split) if split is not None else None
    return {"full": full, "footprint": footprint, "near_far": near_far, "forced": forced}


def run_scene(name, res, spp, repeats, log=print):
    spec = load_scene(scene_path(name))
    spec = dataclasses.replace(spec, image=dataclasses.replace(
        spec.image, width=res[0], height=res[1], samples=spp, octaves="full"))
    s = R.Session(name, res, spec=spec, samples=spp)
    ps = plans(spec, s.heightmap)
    for key, plan in ps.items():
        if plan is not None and key != "full":
            s.add_material(key, plan)
    s.materials["full"] = s.result.material
    keys = [k for k, p in ps.items() if p is not None]
    times = {k: math.inf for k in keys}
    paths = {}
    for _ in range(repeats):
        for k in keys:
            s.use(k)
            s.set(seed=0)
            paths[k], sec = s.render(k)
            times[k] = min(times[k], sec)
    s.use("full")
    s.set(seed=1)
    floor_path, _ = s.render("full_seed1")
    s.set(seed=0)
    err = {k: M.compare_files(paths[k], paths["full"])["rmse"] for k in keys}
    floor = M.compare_files(floor_path, paths["full"])["rmse"]

    def split_info(plan):
        if plan is None or plan.far is None:
            return None
        f = plan.far
        return {"start_m": f.start_m, "end_m": f.end_m, "far_footprint_m": f.far_footprint_m,
                "levels_m": [lv.start_m for lv in f.levels],
                "predicted_ratio": f.predicted_ratio,
                "noise_cost_near": Q.plan_noise_cost(plan.layers),
                "noise_cost_far": Q.plan_noise_cost(f.layers)}
    hit = Q.visible_distances(spec, s.heightmap)
    hit = hit[np.isfinite(hit)]
    row = {"scene": name, "size": f"{res[0]}x{res[1]}", "samples": spp,
           "seconds": times, "rmse_vs_full": err, "noise_floor": floor,
           "noise_cost": {k: Q.plan_noise_cost(p.layers) for k, p in ps.items() if p is not None},
           "split": split_info(ps["near_far"]), "forced_split": split_info(ps["forced"]),
           "distance_m": {"min": float(hit.min()), "median": float(np.median(hit)),
                          "max": float(hit.max())} if len(hit) else None}
    fs = row["forced_split"]
    log(f"{name}: full {times['full']:.2f} s; footprint ×{times['footprint'] / times['full']:.2f}"
        f" (RMSE {err['footprint']:.4f}); near_far "
        + (f"split at {row['split']['start_m']:.0f} m ×{times['near_far'] / times['full']:.2f}"
           f" (predicted ×{row['split']['predicted_ratio']:.2f} of footprint, RMSE "
           f"{err['near_far']:.4f})" if row["split"] else "declined (footprint cap)")
        + ("" if fs is None else f"; forced split at {fs['start_m']:.0f} m "
           f"×{times['forced'] / times['full']:.2f} (predicted ×{fs['predicted_ratio']:.2f}, "
           f"RMSE {err['forced']:.4f})") + f"; noise floor {floor:.4f}", flush=True)
    return row


def write_report(rows, res, spp, repeats, wall_s):
    lines = ["# The near/far octave split", "",
             f"Machine: {machine()}. Written by `benchmarks/bench_octave_split.py` ({res[0]}×{res[1]}"
             f" px, {spp} spp, fastest of {repeats} renders per material in one session, CPU "
             f"seconds of the render; {wall_s / 60:.0f} min). Time ratios are against `full` "
             "in the same session; RMSE of the sRGB image against `full` at the same seed "
             "(the noise floor: `full` with another seed). `near_far` is what the chooser "
             f"builds (the footprint cap where it predicts no saving ≥ {Q.SPLIT_MIN_SAVING:.0%}); `forced` is its "
             "best split anyway. Predicted: the cost model's shading against the footprint "
             "cap everywhere (noise evaluations per shading point).", "",
             "| scene | distances m (min / median / max) | footprint: time, RMSE | near_far | "
             "near_far: time, RMSE | forced split: at, predicted, time, RMSE | noise floor |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        t, e, full = r["seconds"], r["rmse_vs_full"], r["seconds"]["full"]
        d = r["distance_m"]
        ds = "–" if d is None else f"{d['min']:.0f} / {d['median']:.0f} / {d['max']:.0f}"
        sp = r["split"]
        nf = ("declined" if sp is None else
              f"split at {', '.join(f'{d:.0f}' for d in sp.get('levels_m', [sp['start_m']]))} m, "
              f"predicted "
              f"×{sp['predicted_ratio']:.2f}")
        fs = r["forced_split"]
        forced = ("no candidate" if fs is None else
                  f"{fs['start_m']:.0f} m, ×{fs['predicted_ratio']:.2f}, "
                  f"×{t['forced'] / full:.2f}, {e['forced']:.4f}")
        lines.append(f"| {r['scene']} | {ds} | ×{t['footprint'] / full:.2f}, {e['footprint']:.4f} | "
                     f"{nf} | ×{t['near_far'] / full:.2f}, {e['near_far']:.4f} | {forced} | "
                     f"{r['noise_floor']:.4f} |")
    DOCS.mkdir(parents=True, exist_ok=True)
    (DOCS / "octave_split.md").write_text("\n".join(lines) + "\n")
    (DOCS / "octave_split.json").write_text(json.dumps(
        {"machine": machine(), "rows": rows}, indent=1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--res", default="320x200")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)
    res = tuple(int(v) for v in args.res.split("x"))
    t0 = time.perf_counter()
    rows = [run_scene(n, res, args.samples, args.repeats) for n in args.scenes]
    if not args.no_write:
        write_report(rows, res, args.samples, args.repeats, time.perf_counter() - t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
