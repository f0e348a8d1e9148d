"""What is left between the renderers' masks at ``--match-cycles``, one cause at a time.

    .venv/bin/python benchmarks/bench_aqsis_residual.py                # about 12 min
    .venv/bin/python benchmarks/bench_aqsis_residual.py --presets antarctica mountains_ii lake

Per preset at 320×200, every layer's coverage IoU (mask > 0.5, ``bench_aqsis.iou``) of
Aqsis's mask AOVs against Cycles' at 128 spp, as a 2 × 2 of

* **the pixel filter**: ``--match-cycles`` with Aqsis's own (``--pixel-filter mitchell``:
  ``"mitchell" 2 2``) | as shipped, Cycles' (``--pixel-filter cycles``: 4× finer with a box,
  then Cycles' Blackman-Harris, ``rsl_export.pixel_filter``);
* **Cycles' mesh**: the preset's render subdivision (the bench's reference) | subdivision
  ``FINE_SUBDIVISION``, whose silhouettes lie nearer the B-spline surface that Aqsis dices
  (``use_limit_surface``: the facets are chords below a ridge);

and Cycles' own masks at the two subdivisions against each other. Writes
``docs/benchmarks/aqsis_residual.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import bench_aqsis as B  # noqa: E402  (loads the package and bpy)
from _common import ROOT, machine  # noqa: E402

from rtc_terrain.rsl_export import aqsis  # noqa: E402
from rtc_terrain.rsl_export.export import MATCHING_CYCLES  # noqa: E402
from rtc_terrain.rsl_export.pixel_filter import CYCLES_FILTER_WIDTH, SUPERSAMPLE  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

#: The two layers below IoU 0.98 at ``--match-cycles`` (docs/aqsis.md) and one that passes.
PRESETS = ("antarctica", "mountains_ii", "default")
FINE_SUBDIVISION = 4
CYCLES_SAMPLES = 128


def study(name: str, res, work: pathlib.Path) -> dict:
    scene = B._sized(load_scene(ROOT / "scenes" / f"{name}.toml"), *res, 16)
    cyc = {}
    coarse = int(scene.terrain.subdivision_render)
    for level in (coarse, FINE_SUBDIVISION):
        s = dataclasses.replace(scene, terrain=dataclasses.replace(
            scene.terrain, subdivision_render=level))
        d = work / f"cycles-sub{level}"
        d.mkdir(parents=True, exist_ok=True)
        _, masks, secs, _, plan = B.cycles_render(s, CYCLES_SAMPLES, d)
        cyc[level] = (masks, secs)
        print(f"{name}: Cycles {CYCLES_SAMPLES} spp, subdivision {level}: {secs:.1f} s",
              flush=True)
    own = {**MATCHING_CYCLES, "pixel_filter": "mitchell"}
    _, mitchell, mitchell_s, _, _ = B.aqsis_render(scene, work, **own)
    _, cycles, cycles_s, _, _ = B.aqsis_render(scene, work, **MATCHING_CYCLES)
    print(f"{name}: Aqsis --match-cycles --pixel-filter mitchell {mitchell_s:.1f} s, "
          f"--match-cycles {cycles_s:.1f} s", flush=True)
    terrain = cycles[0] > 0.5 if 0 in cycles else np.ones(res[::-1], bool)   # as bench_aqsis
    layers = {}
    for lp in plan.layers[1:]:
        row = {}
        for fname, am in (("mitchell", mitchell), ("cycles_filter", cycles)):
            for level in (coarse, FINE_SUBDIVISION):
                v, union = B.iou(am[lp.index], cyc[level][0][lp.index], terrain)
                row[f"{fname}_sub{level}"] = v
                row["pixels"] = max(row.get("pixels", 0), union)
        row["cycles_sub_vs_sub"], _ = B.iou(cyc[coarse][0][lp.index],
                                            cyc[FINE_SUBDIVISION][0][lp.index], terrain)
        if row["pixels"]:
            layers[lp.name] = row
    return {"preset": name, "subdivision": coarse, "layers": layers,
            "seconds": {"aqsis_mitchell": mitchell_s, "aqsis_cycles_filter": cycles_s,
                        "cycles_coarse": cyc[coarse][1],
                        "cycles_fine": cyc[FINE_SUBDIVISION][1]}}


def write(rows, res) -> pathlib.Path:
    f = lambda v: "–" if v is None else f"{v:.3f}"  # noqa: E731
    lines = ["# What is left of the masks' disagreement at `--match-cycles`", "",
             f"Generated {time.strftime('%Y-%m-%d')} by `benchmarks/bench_aqsis_residual.py` "
             f"on {machine()}, {res[0]}×{res[1]}. Coverage IoU (mask > 0.5) of each layer's "
             f"Aqsis AOV against Cycles' at {CYCLES_SAMPLES} spp: Aqsis at `--match-cycles` "
             "with its own Mitchell 2 × 2 (`--pixel-filter mitchell`) or, as shipped, Cycles' "
             f"filter ({SUPERSAMPLE}× the size with a box, then Cycles' Blackman-Harris "
             f"{CYCLES_FILTER_WIDTH:g} px); Cycles at the preset's subdivision or at "
             f"{FINE_SUBDIVISION}.", "",
             "| preset | layer (pixels) | Mitchell, Cycles' subdivision | Mitchell, "
             f"subdivision {FINE_SUBDIVISION} | Cycles' filter, Cycles' subdivision | "
             f"Cycles' filter, subdivision {FINE_SUBDIVISION} | Cycles' own, subdivision "
             f"against {FINE_SUBDIVISION} |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        c, fine = r["subdivision"], FINE_SUBDIVISION
        for lname, v in r["layers"].items():
            lines.append(f"| {r['preset']} (subdivision {c}) | {lname} ({v['pixels']}) | "
                         f"{f(v[f'mitchell_sub{c}'])} | {f(v[f'mitchell_sub{fine}'])} | "
                         f"{f(v[f'cycles_filter_sub{c}'])} | {f(v[f'cycles_filter_sub{fine}'])} | "
                         f"{f(v['cycles_sub_vs_sub'])} |")
    lines += ["", "Seconds (Aqsis's whole run, with the filtering; Cycles' render):", ""]
    for r in rows:
        s = r["seconds"]
        lines.append(f"- {r['preset']}: Aqsis {s['aqsis_mitchell']:.1f} with Mitchell, "
                     f"{s['aqsis_cycles_filter']:.1f} with Cycles' filter; Cycles "
                     f"{s['cycles_coarse']:.1f} at subdivision {r['subdivision']}, "
                     f"{s['cycles_fine']:.1f} at {FINE_SUBDIVISION}")
    out = ROOT / "docs" / "benchmarks" / "aqsis_residual.md"
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(
        {"machine": machine(), "size": f"{res[0]}x{res[1]}", "supersample": SUPERSAMPLE,
         "fine_subdivision": FINE_SUBDIVISION, "cycles_samples": CYCLES_SAMPLES,
         "presets": rows}, indent=1) + "\n")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(PRESETS))
    ap.add_argument("--res", default="320x200")
    args = ap.parse_args(argv)
    if aqsis.find_aqsis() is None:
        print(f"bench_aqsis_residual: Aqsis not found: {aqsis.HOW_TO_GET}", file=sys.stderr)
        return 2
    res = tuple(int(v) for v in args.res.split("x"))
    work = pathlib.Path(tempfile.mkdtemp(prefix="rtc-bench-residual-"))
    try:
        rows = [study(name, res, work / name) for name in args.presets]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"wrote {write(rows, res)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
