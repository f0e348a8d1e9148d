"""Samples against error against time, per preset (issue: what accuracy costs).

For each preset: build it once at a reduced resolution, render a reference
(``--ref-spp`` samples, ≥ 1024 by default, adaptive sampling and denoiser off,
**a different seed** so its samples are not the sweep's own), then every
configuration samples × adaptive sampling (off / on, threshold 0.01) ×
denoiser (off / on, OpenImageDenoise, albedo + normal) — ``--repeats`` rounds,
each round rendering every configuration once, side by side. Reported per
configuration: median render seconds (the render alone; the scene is synced
once, ``_render.Session``), and the error of its image against the reference
(``_metrics``: RMSE / max / PSNR of the sRGB display image, OpenImageIO).
Points no other point beats in both time and error form the Pareto front.

``--emission-preset P`` also renders preset P with the shipped material's
emission sampling (``AUTO``) against the benchmark's ``NONE``: the re-sync
seconds and the per-render seconds and errors of both.

    .venv/bin/python benchmarks/bench_samples.py [--quick] [--presets ruapehu desert]
        [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import _metrics as M  # noqa: E402
import _render as R  # noqa: E402
from _common import machine  # noqa: E402

REF_SEED = 4242


def config_name(spp, adaptive, denoise) -> str:
    return f"s{spp}_a{int(adaptive)}_d{int(denoise)}"


def pareto(points, x="seconds", y="rmse"):
    """Flag each point ``pareto`` when no other is at least as good in both and better in one."""
    for p in points:
        p["pareto"] = not any((q[x] <= p[x] and q[y] <= p[y]) and (q[x] < p[x] or q[y] < p[y])
                              for q in points if q is not p)
    return points


def run_preset(preset, res, spp_list, ref_spp, repeats, emission_sampling, log=print):
    t_start = time.perf_counter()
    s = R.Session(preset, res, emission_sampling=emission_sampling, samples=1)
    sync_s = s.warm_up()
    sync_wall = s.last["wall"]
    s.set(samples=ref_spp, adaptive=False, denoise=False, seed=REF_SEED)
    ref_path, ref_s = s.render("reference")
    ref = M.display(ref_path)
    configs = [(spp, a, d) for spp in spp_list for a in (False, True) for d in (False, True)]
    times = {c: [] for c in configs}
    walls = {c: [] for c in configs}
    errors = {c: [] for c in configs}
    for rep in range(repeats):
        order = configs if rep % 2 == 0 else configs[::-1]   # no config always first or last
        for c in order:
            spp, a, d = c
            s.set(samples=spp, adaptive=a, denoise=d, seed=0)
            path, secs = s.render(config_name(*c))
            times[c].append(secs)
            walls[c].append(s.last["wall"])
            errors[c].append(M.compare(M.display(path), ref))
    points = []
    for c in configs:
        spp, a, d = c
        e = errors[c]
        points.append({"samples": spp, "adaptive": a, "denoise": d,
                       "seconds": R.median(times[c]), "times": times[c],
                       "wall_seconds": R.median(walls[c]),
                       "rmse": R.median([x["rmse"] for x in e]),
                       "max": R.median([x["max"] for x in e]),
                       "psnr": R.median([x["psnr"] for x in e]),
                       "deterministic": len({round(x["rmse"], 12) for x in e}) == 1})
    pareto(points)
    out = {"preset": preset, "preset_sha256": s.preset_sha256, "resolution": list(res), "reference": {
        "samples": ref_spp, "seed": REF_SEED, "seconds": ref_s,
        "mean_level": M.mean_level(ref)}, "sync_seconds": sync_s, "sync_wall_seconds": sync_wall,
        "build_seconds": s.build_s, "layers": len(s.result.plan.layers),
        "terrain": [s.heightmap.cols, s.heightmap.rows],
        "subdivision_render": s.spec.terrain.subdivision_render,
        "points": points, "wall_seconds": time.perf_counter() - t_start}
    front = sorted((p for p in points if p["pareto"]), key=lambda p: p["seconds"])
    log(f"{preset}: reference {ref_spp} spp {ref_s:.1f} s, sync {sync_s:.1f} s; front: "
        + ", ".join(f"{config_name(p['samples'], p['adaptive'], p['denoise'])} "
                    f"{p['seconds']:.2f}s/{p['rmse']:.4f}" for p in front))
    return out, s, ref


def emission_study(s, ref, spp_list, repeats, log=print):
    """AUTO (shipped) vs NONE emission sampling on one session."""
    out = {"preset": s.preset}
    mat = s.materials["shipped"]
    for mode in ("AUTO", "NONE"):
        mat.cycles.emission_sampling = mode
        s.dirty = True
        s.warm_up()
        sync = s.last["wall"]
        rows = []
        times = {spp: [] for spp in spp_list}
        walls = {}
        err = {}
        for _ in range(repeats):
            for spp in spp_list:
                s.set(samples=spp, adaptive=False, denoise=False, seed=0)
                path, secs = s.render(f"emission_{mode}_{spp}")
                times[spp].append(secs)
                walls.setdefault(spp, []).append(s.last["wall"])
                err[spp] = M.compare(M.display(path), ref)
        for spp in spp_list:
            rows.append({"samples": spp, "seconds": R.median(times[spp]), "times": times[spp],
                         "wall_seconds": R.median(walls[spp]),
                         **err[spp]})
        out[mode] = {"sync_seconds": sync, "points": rows}
        log(f"emission sampling {mode}: re-sync {sync:.1f} s; "
            + ", ".join(f"{r['samples']} spp {r['seconds']:.2f}s/{r['rmse']:.4f}" for r in rows))
    mat.cycles.emission_sampling = s.emission_sampling
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--presets", nargs="+")
    ap.add_argument("--res", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--spp", type=int, nargs="+")
    ap.add_argument("--ref-spp", type=int)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--emission-sampling", default="NONE", choices=("NONE", "AUTO"))
    ap.add_argument("--emission-preset", default=None,
                    help="also compare AUTO vs NONE emission sampling on this preset")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    presets = args.presets or (["ruapehu", "desert"] if args.quick else list(R.PRESETS))
    res = tuple(args.res or ((32, 20) if args.quick else (64, 40)))
    spp_list = args.spp or ([1, 4, 16] if args.quick else [1, 4, 16, 64, 256])
    ref_spp = args.ref_spp or (256 if args.quick else 1024)
    emission_preset = args.emission_preset
    print(f"machine: {machine()}; {res[0]}×{res[1]} px, spp {spp_list}, reference {ref_spp} spp, "
          f"{args.repeats} repeats", flush=True)
    out = {"study": "samples", "machine": machine(), "clock": R.CLOCK, "resolution": list(res), "spp": spp_list,
           "repeats": args.repeats, "adaptive_threshold": R.ADAPTIVE_THRESHOLD,
           "emission_sampling": args.emission_sampling, "presets": {}}
    for preset in presets:
        result, session, ref = run_preset(preset, res, spp_list, ref_spp, args.repeats,
                                          args.emission_sampling,
                                          log=lambda m: print(m, flush=True))
        out["presets"][preset] = result
        if preset == emission_preset:
            out["emission_sampling_study"] = emission_study(
                session, ref, [16, 64] if not args.quick else [4], args.repeats,
                log=lambda m: print(m, flush=True))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
