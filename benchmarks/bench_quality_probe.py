"""Does the probe's prediction hold? ``rtc render --max-error E`` / ``--time-budget S``.

For each preset and resolution: build it as ``rtc render`` does, probe it
(``node_groups.probe``), render a reference at ``--reference`` samples with another
seed, then for each target E the samples the probe picks, and for each budget S
the samples it picks; each render as the CLI makes it (``render_to_file``, 8-bit
PNG). Measured error = RMSE against the reference with the reference's own
predicted noise taken out (``√(m² − σ₁²/N_ref − q²)``); meets E when that is ≤ E.
A budget holds when the render's wall time is ≤ 1.2 S.

    .venv/bin/python benchmarks/bench_quality_probe.py [--presets default lake]
        [--res 160x100 320x200] [--errors 0.01 0.02 0.04] [--budgets 2 5]
        [--reference 512] [--md docs/benchmarks/quality_probe.md]
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

load_package()

from rtc_terrain.node_groups.build import build_scene  # noqa: E402
from rtc_terrain.node_groups.probe import probe, read_png, unbiased_settings  # noqa: E402
from rtc_terrain.node_groups.render_file import fresh_scene, render_to_file  # noqa: E402
from rtc_terrain.terrain_model import scene_io  # noqa: E402
from rtc_terrain.terrain_model.quality_probe import (QUANTISATION_RMSE, QualityError,  # noqa: E402
                                                      rmse, samples_for_budget,
                                                      samples_for_error)


def _render(scene, samples, seed, path):
    unbiased_settings(scene, samples)
    scene.cycles.seed = seed
    t = time.monotonic()
    render_to_file(scene, path, overwrite=True, file_format="PNG")
    return time.monotonic() - t, read_png(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["default", "lake", "ruapehu"])
    ap.add_argument("--res", nargs="+", default=["160x100", "320x200"])
    ap.add_argument("--errors", nargs="+", type=float, default=[0.01, 0.02, 0.04])
    ap.add_argument("--budgets", nargs="+", type=float, default=[2.0, 5.0])
    ap.add_argument("--reference", type=int, default=512)
    ap.add_argument("--md", type=pathlib.Path)
    args = ap.parse_args(argv)
    rows, counts = [], {"E": [0, 0], "S": [0, 0]}
    with tempfile.TemporaryDirectory(prefix="rtc-bench-quality-") as folder:
        out = pathlib.Path(folder)
        for preset in args.presets:
            for res in args.res:
                w, h = (int(v) for v in res.split("x"))
                spec = scene_io.load_scene(ROOT / "scenes" / f"{preset}.toml")
                scene = fresh_scene()
                build_scene(spec, scene, resolution=(w, h))
                cal = probe(scene)
                _, ref = _render(scene, args.reference, 1000, out / "ref.png")
                ref_noise = cal.sigma1 ** 2 / args.reference + QUANTISATION_RMSE ** 2
                targets = [(f"E {e:g}", lambda c, e=e: samples_for_error(c, e),
                            lambda own, secs, e=e: own <= e, "meets", "MISSES")
                           for e in args.errors]
                targets += [(f"S {b:g}", lambda c, b=b: samples_for_budget(c, b),
                             lambda own, secs, b=b: secs <= 1.2 * b, "holds", "OVER")
                            for b in args.budgets]
                for label, choose, good, yes, no in targets:
                    try:
                        n = choose(cal)
                    except QualityError as err:
                        rows.append((preset, res, label, "–", "–", "–", "–", str(err)))
                        continue
                    secs, img = _render(scene, n, 7, out / "t.png")
                    m = rmse(img, ref)
                    own = math.sqrt(max(m * m - ref_noise, 0.0))
                    ok = good(own, secs)
                    counts[label[0]][0] += ok
                    counts[label[0]][1] += 1
                    rows.append((preset, res, label, n, f"{cal.error(n):.4f}", f"{own:.4f}",
                                 f"{secs:.1f} (pred. {cal.seconds(n):.1f})", yes if ok else no))
                print(f"{preset} {res}: probe {cal.probe_s:.1f} s, σ₁ {cal.sigma1:.4f}, "
                      f"{cal.per_sample_s * 1e3:.1f} ms a sample", flush=True)
    lines = ["# Quality from a probe: predicted against measured", "",
             f"Machine: {machine()}. Written by `benchmarks/bench_quality_probe.py` (reference "
             f"{args.reference} samples, another seed; its own noise taken out).", "",
             "| preset | size | target | samples | predicted error | measured error | "
             "seconds | verdict |", "|---|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    lines += ["", f"Error targets met: {counts['E'][0]} of {counts['E'][1]}; budgets held "
                  f"(≤ 1.2 S): {counts['S'][0]} of {counts['S'][1]}."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        args.md.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
