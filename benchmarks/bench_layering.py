"""Effects on demand: how the layers are put together, and what pruning saves.

Per preset, three materials of the same plan, rendered side by side
(``--repeats`` rounds, every material once a round; re-syncs untimed):

``shipped``
    ``material.build_terrain_material``: only the modules the plan needs,
    layers mixed as Mix Shader closures (each layer its own BSDF and bump);
``mix_color``
    ``benchmark_variants.build_mix_color_material``: the same modules, one
    Diffuse BSDF whose colour and normal are Mix Color / Mix Vector layerings;
``mirror``
    ``benchmark_variants.build_mirror_material``: every module for every
    layer, switched-off features as zero amplitudes / neutral limits.

Printed per preset: median render seconds, the time ratios Mix Color /
Mix Shader and mirror / pruned, the max and RMS pixel differences of the
sRGB display images (0..1) against the shipped one, and the noise floor
(the shipped material against itself with another seed) that a difference
must exceed to mean anything. The flattened node counts (before Cycles'
constant folding) are listed too. In unlit mode (one Emission per layer, one
sample) Mix Color and Mix Shader layering compute the same thing, so their
difference there (linear pixels) is the float rounding of the two forms.

    .venv/bin/python benchmarks/bench_layering.py [--presets mountains] [--quick] [--json out.json]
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

import material_variants as V  # noqa: E402

LIT = ("shipped", "mix_color", "mirror")


def run_preset(preset, res, spp, repeats, subdivision_cap, log=print):
    t_start = time.perf_counter()
    s = R.Session(preset, res, samples=spp, subdivision_cap=subdivision_cap)
    s.add_material("mix_color", builder=V.build_mix_color_material)
    s.add_material("mirror", builder=V.build_mirror_material)
    for key, builder in (("shipped", None), ("mix_color", V.build_mix_color_material),
                         ("mirror", V.build_mirror_material)):
        s.add_material(f"{key}_unlit", builder=builder, shading="unlit")
    counts = {k: V.node_count(m) for k, m in s.materials.items()}
    times = {k: [] for k in LIT}
    walls = {k: [] for k in LIT}
    paths = {}
    for rep in range(repeats):
        for k in (LIT if rep % 2 == 0 else LIT[::-1]):
            s.use(k)
            paths[k], secs = s.render(f"layer_{k}")
            times[k].append(secs)
            walls[k].append(s.last["wall"])
    s.use("shipped")
    s.set(seed=1)
    seed1, _ = s.render("layer_shipped_seed1")
    s.set(samples=1, seed=0)
    unlit = {}
    for k in LIT:
        s.use(f"{k}_unlit")
        unlit[k], _ = s.render(f"layer_{k}_unlit")
    ref = M.display(paths["shipped"])
    diff = {k: M.compare(M.display(paths[k]), ref) for k in LIT}
    unlit_diff = {k: M.compare_files(unlit[k], unlit["shipped"], linear=True) for k in LIT}
    med = {k: R.median(times[k]) for k in LIT}
    out = {"preset": preset, "preset_sha256": s.preset_sha256, "resolution": list(res), "samples": spp,
           "subdivision_render": s.spec.terrain.subdivision_render,
           "layers": len(s.result.plan.layers),
           "seconds": med, "times": times, "wall_seconds": {k: R.median(walls[k]) for k in LIT},
           "mix_color_over_mix_shader": med["mix_color"] / med["shipped"],
           "mirror_over_pruned": med["mirror"] / med["shipped"],
           "diff": diff, "unlit_linear_diff": unlit_diff,
           "noise_floor": M.compare(M.display(seed1), ref), "node_counts": counts,
           "wall_seconds_total": time.perf_counter() - t_start}
    log(f"{preset} ({out['layers']} layers, {res[0]}×{res[1]} px, {spp} spp): "
        f"Mix Shader {med['shipped']:.3f} s, Mix Color {med['mix_color']:.3f} s "
        f"(×{out['mix_color_over_mix_shader']:.2f}, max diff {diff['mix_color']['max']:.4f}, "
        f"RMSE {diff['mix_color']['rmse']:.4f}); mirror {med['mirror']:.3f} s "
        f"(×{out['mirror_over_pruned']:.2f}, max diff {diff['mirror']['max']:.2g}); "
        f"noise floor max {out['noise_floor']['max']:.4f} RMSE {out['noise_floor']['rmse']:.4f}; "
        f"nodes {counts['shipped']} / {counts['mix_color']} / {counts['mirror']}; unlit Mix "
        f"Color vs Mix Shader max {unlit_diff['mix_color']['max']:.2g} (linear)")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--presets", nargs="+")
    ap.add_argument("--res", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--spp", type=int)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--subdivision-cap", type=int, default=0)
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)
    presets = args.presets or (["ruapehu", "mountains"] if args.quick else list(R.PRESETS))
    res = tuple(args.res or ((32, 20) if args.quick else (64, 40)))
    spp = args.spp or (8 if args.quick else 32)
    print(f"machine: {machine()}; clock: {R.CLOCK} seconds; {args.repeats} repeats", flush=True)
    out = {"study": "layering", "machine": machine(), "clock": R.CLOCK, "resolution": list(res),
           "samples": spp, "repeats": args.repeats, "subdivision_cap": args.subdivision_cap,
           "presets": {}}
    for preset in presets:
        out["presets"][preset] = run_preset(preset, res, spp, args.repeats, args.subdivision_cap,
                                            log=lambda m: print(m, flush=True))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
