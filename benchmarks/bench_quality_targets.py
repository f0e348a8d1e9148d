"""Issue 16's targets: ``--max-error E`` and ``--time-budget S`` against a measured front.

For every preset at each resolution (default 320×200 and 960×600), as ``rtc render``
builds it:

1. the probe (``node_groups.probe``) and its picks for each E and each S, each rendered
   as the CLI renders it (``render_to_file``, 8-bit PNG) and timed;
2. a measured front: unbiased renders along a sample ladder (1, 2, 3, 4, 6, 8, 11, 16,
   …) and OpenImageDenoise renders (albedo + normal, accurate prefilter) at 1, 2, 4, 8
   samples, each timed, until the ladder is below every E and past every S;
3. a reference: two renders of ``--reference`` samples each with other seeds, averaged;
   their own noise is *measured* from their difference and taken out of every error
   (``own = √(RMSE² − pair²/4)``), so the errors are against a converged render.

Verdicts: E is *met* when the pick's own error ≤ E, and *within 1.3×* when its time is
≤ 1.3 × the cheapest front setting whose error ≤ E; S *holds* when the pick's render
finished within 1.2 S, and is *within 1.3×* when its error ≤ 1.3 × the best front error
among settings that took ≤ S. Rows are written to ``--json`` as they come (a long run
keeps what it measured).

    .venv/bin/python benchmarks/bench_quality_targets.py [--presets …] [--res 320x200 960x600]
        [--errors 0.01 0.02 0.04] [--budgets 320x200=2,5 960x600=10,30]
        [--reference 320x200=256 960x600=32] [--json F] [--md docs/benchmarks/quality_targets.md]
    .venv/bin/python benchmarks/bench_quality_targets.py --md … --from-json F   # table only
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

PRESETS = ["default", "lake", "desert", "mountains", "mountains_ii", "antarctica", "ruapehu",
           "alpine_valley"]
LADDER = [1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45, 64, 90, 128]
DENOISED = [1, 2, 4, 8]


def _pairs(text_list, cast):
    out = {}
    for item in text_list:
        res, _, values = item.partition("=")
        out[res] = [cast(v) for v in values.split(",")] if "," in values else cast(values)
    return out


def _setup(scene, samples, seed, denoise=False):
    from rtc_terrain.node_groups.probe import apply_setting
    apply_setting(scene, samples, denoise)
    scene.cycles.seed = seed


def _render(scene, path):
    from rtc_terrain.node_groups.probe import read_png
    from rtc_terrain.node_groups.render_file import render_to_file
    t = time.monotonic()
    render_to_file(scene, path, overwrite=True, file_format="PNG")
    return time.monotonic() - t, read_png(path)


def measure(preset, res, errors, budgets, ref_samples, out, emit):
    from rtc_terrain.node_groups.build import build_scene
    from rtc_terrain.node_groups.probe import probe
    from rtc_terrain.node_groups.render_file import fresh_scene
    from rtc_terrain.terrain_model import scene_io
    from rtc_terrain.terrain_model.quality_probe import (QualityError, rmse, setting_for_budget,
                                                          setting_for_error)
    w, h = (int(v) for v in res.split("x"))
    spec = scene_io.load_scene(ROOT / "scenes" / f"{preset}.toml")
    scene = fresh_scene()
    build_scene(spec, scene, resolution=(w, h))
    cal = probe(scene, denoise=True)
    refs = []
    for seed in (1000, 2000):
        _setup(scene, ref_samples, seed)
        refs.append(_render(scene, out / "ref.png")[1].astype("float64"))
    pair = rmse(refs[0], refs[1])
    ref = (refs[0] + refs[1]) / 2.0

    def own(img):
        m = rmse(img, ref)
        return math.sqrt(max(m * m - pair * pair / 4.0, 0.0))

    front = []
    for n in DENOISED:
        _setup(scene, n, 7, denoise=True)
        secs, img = _render(scene, out / "f.png")
        front.append({"samples": n, "denoise": True, "seconds": secs, "error": own(img)})
    for n in LADDER:
        _setup(scene, n, 7)
        secs, img = _render(scene, out / "f.png")
        front.append({"samples": n, "denoise": False, "seconds": secs, "error": own(img)})
        if front[-1]["error"] <= 0.9 * min(errors) and secs >= max(budgets):
            break
    picks = []
    for kind, values in (("E", errors), ("S", budgets)):
        for v in values:
            try:
                pick = setting_for_error(cal, v) if kind == "E" else setting_for_budget(cal, v)
            except QualityError as err:
                picks.append({"kind": kind, "target": v, "refused": str(err)})
                continue
            _setup(scene, pick.samples, 7, pick.denoise)
            secs, img = _render(scene, out / "t.png")
            picks.append({"kind": kind, "target": v, "samples": pick.samples,
                          "denoise": pick.denoise, "seconds": secs, "error": own(img),
                          "pred_seconds": pick.seconds, "pred_error": pick.error})
    row = {"preset": preset, "res": res, "reference": f"2 × {ref_samples}",
           "reference_noise": pair / 2.0, "probe_s": cal.probe_s,
           "per_sample_ms": cal.per_sample_s * 1e3, "setup_s": cal.setup_s,
           "sigma1": cal.sigma1, "alpha": cal.alpha, "front": front, "picks": picks}
    emit(row)
    return row


def verdicts(row):
    """(pick, verdict text, ok target, ok 1.3×) for each pick of a row."""
    out = []
    for p in row["picks"]:
        if "refused" in p:
            fits = [f for f in row["front"] if p["kind"] == "S" and f["seconds"] <= p["target"]]
            fastest = min(f["seconds"] for f in row["front"])
            if p["kind"] == "S" and not fits:           # right to refuse: nothing fits
                out.append((p, f"refused, rightly (the fastest measured render took "
                               f"{fastest:.1f} s): " + p["refused"], None, None))
            else:
                out.append((p, "refused: " + p["refused"], False, False))
            continue
        if p["kind"] == "E":
            meeting = [f for f in row["front"] if f["error"] <= p["target"]]
            cheapest = min(meeting, key=lambda f: f["seconds"]) if meeting else None
            ok = p["error"] <= p["target"]
            ratio = p["seconds"] / cheapest["seconds"] if cheapest else math.inf
            near = ratio <= 1.3
            ref = (f"cheapest {cheapest['samples']} spp{' +denoise' if cheapest['denoise'] else ''}"
                   f" {cheapest['seconds']:.1f} s" if cheapest else "no front setting meets E")
            text = f"{'meets' if ok else 'MISSES'}; ×{ratio:.2f} of {ref}"
        else:
            within = [f for f in row["front"] if f["seconds"] <= p["target"]]
            best = min(within, key=lambda f: f["error"]) if within else None
            ok = p["seconds"] <= 1.2 * p["target"]
            ratio = p["error"] / best["error"] if best and best["error"] > 0 else (
                1.0 if best and p["error"] == 0 else math.inf)
            near = ratio <= 1.3
            ref = (f"best {best['samples']} spp{' +denoise' if best['denoise'] else ''} "
                   f"{best['error']:.4f}" if best else "no front setting fits S")
            text = f"{'holds' if ok else 'OVER'}; error ×{ratio:.2f} of {ref}"
        out.append((p, text, ok, near))
    return out


def table(rows, args_text):
    refs_text = ", ".join(sorted({f"{r['reference']} samples at {r['res']}" for r in rows}))
    lines = ["# `--max-error` and `--time-budget` against a measured front", "",
             f"Machine: {machine()}. Written by `benchmarks/bench_quality_targets.py"
             f"{' ' + args_text if args_text else ''}` (its own `--json` rows: "
             f"`--from-json` rewrites this table). Reference: two renders with other seeds "
             f"({refs_text}), averaged; their noise, measured from their difference, is taken "
             "out of every error in quadrature, so the errors are against a converged render "
             "(a 1024-sample reference at 960×600 would take 15–40 min a preset here). "
             "Front: unbiased renders along a sample ladder and OpenImageDenoise renders at "
             "1, 2, 4, 8 samples, each timed once.", "",
             "| preset | size | probe | target | samples | predicted | measured | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    tally = {"E": [0, 0, 0, 0], "S": [0, 0, 0, 0]}
    by_res = {}
    for row in rows:
        probe_text = (f"{row['probe_s']:.1f} s, {row['per_sample_ms']:.0f} ms/spp")
        for p, text, ok, near in verdicts(row):
            t = tally[p["kind"]]
            r = by_res.setdefault((row["res"], p["kind"]), [0, 0, 0])
            if ok is None:
                t[3] += 1                               # a right refusal: not a target
            else:
                t[0] += ok
                t[1] += ok and near
                t[2] += 1
                r[0] += ok
                r[1] += ok and near
                r[2] += 1
            label = f"{p['kind']} {p['target']:g}"
            if "refused" in p:
                lines.append(f"| {row['preset']} | {row['res']} | {probe_text} | {label} | – | – "
                             f"| – | {text} |")
                continue
            den = " +denoise" if p.get("denoise") else ""
            lines.append(f"| {row['preset']} | {row['res']} | {probe_text} | {label} | "
                         f"{p['samples']}{den} | {p['pred_error']:.4f}, {p['pred_seconds']:.1f} s | "
                         f"{p['error']:.4f}, {p['seconds']:.1f} s | {text} |")
    e, s = tally["E"], tally["S"]
    lines += ["", f"**Error targets met: {e[0]} of {e[2]}** ({100 * e[0] / max(e[2], 1):.0f} %; "
                  f"issue 16 asks ≥ 90 %); met *and* within 1.3× of the cheapest front setting: "
                  f"{e[1]} of {e[2]}.",
              f"**Budgets held (≤ 1.2 S): {s[0]} of {s[2]}**; held *and* error within 1.3× of "
              f"the best front setting at that time: {s[1]} of {s[2]}"
              + (f"; {s[3]} budgets below the fastest measured render were refused with "
                 f"the error line (not counted)." if s[3] else "."), ""]
    lines += [f"- {res}, {'error targets' if kind == 'E' else 'budgets'}: met/held {v[0]} of "
              f"{v[2]}, and within 1.3× {v[1]} of {v[2]}"
              for (res, kind), v in sorted(by_res.items())]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=PRESETS)
    ap.add_argument("--res", nargs="+", default=["320x200", "960x600"])
    ap.add_argument("--errors", nargs="+", type=float, default=[0.01, 0.02, 0.04])
    ap.add_argument("--budgets", nargs="+", default=["320x200=2,5", "960x600=10,30"],
                    help="RES=S1,S2 …: seconds per resolution")
    ap.add_argument("--reference", nargs="+", default=["320x200=256", "960x600=32"],
                    help="RES=N: samples of each of the two reference renders")
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--from-json", type=pathlib.Path)
    ap.add_argument("--md", type=pathlib.Path)
    args = ap.parse_args(argv)
    budgets = _pairs(args.budgets, float)
    refs = _pairs(args.reference, int)
    rows = []
    if args.from_json:
        rows = [json.loads(line) for line in args.from_json.read_text().splitlines() if line]
    else:
        load_package()
        sink = args.json.open("a", encoding="utf-8") if args.json else None

        def emit(row):
            if sink:
                sink.write(json.dumps(row) + "\n")
                sink.flush()
            print(f"{row['preset']} {row['res']}: probe {row['probe_s']:.1f} s; "
                  + "; ".join(t for _, t, _, _ in verdicts(row)), flush=True)

        with tempfile.TemporaryDirectory(prefix="rtc-bench-targets-") as folder:
            for res in args.res:
                b = budgets[res] if isinstance(budgets[res], list) else [budgets[res]]
                for preset in args.presets:
                    rows.append(measure(preset, res, args.errors, b, refs[res],
                                        pathlib.Path(folder), emit))
        if sink:
            sink.close()
    given = list(argv if argv is not None else sys.argv[1:])
    for flag in ("--json", "--from-json", "--md"):          # where rows go, not what was run
        while flag in given:
            i = given.index(flag)
            del given[i:i + 2]
    text = table(rows, " ".join(given))
    print(text)
    if args.md:
        args.md.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
