"""RenderMan against Cycles, and what accuracy costs in Aqsis (issue: the RenderMan path).

    .venv/bin/python benchmarks/bench_aqsis.py                 # everything, about 45 min
    .venv/bin/python benchmarks/bench_aqsis.py --presets default lake --front-presets
    .venv/bin/python benchmarks/bench_aqsis.py --presets --front-presets default  # front only

1. **Agreement.** Every preset at the same size: ``rtc render``'s Cycles set-up (16 and
   128 spp, no denoising, Shader AOVs of every layer's effective mask) against
   ``export_renderman(..., render=True)`` in the real Aqsis (baked noise, Cycles' sky,
   shadow map, AOVs). Mean |sRGB difference| over all pixels and over terrain pixels;
   per-layer coverage IoU (mask > 0.5) between the AOVs; side-by-side PNGs.
2. **Front.** ShadingRate × PixelSamples against a finer Aqsis render (ShadingRate 0.03,
   PixelSamples 16×16) beside Cycles' samples against 1024 spp, both at the same size in
   the same run: RMSE of the 8-bit sRGB image (OpenImageIO) and time.

Writes ``docs/benchmarks/aqsis.json``, ``docs/benchmarks/aqsis.md``,
``docs/benchmarks/aqsis_front.png`` and ``docs/renders/aqsis/<preset>.png``
(Cycles | Aqsis | 4×|difference|); a study not rerun keeps its rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import pathlib
import re
import shutil
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

load_package()

import OpenImageIO as oiio  # noqa: E402,N813

import bpy  # noqa: E402

from rtc_terrain.node_groups.build import build_scene  # noqa: E402
from rtc_terrain.node_groups.material import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.rsl_export import aqsis  # noqa: E402
from rtc_terrain.rsl_export.export import MATCHING_CYCLES, aov_names  # noqa: E402
from rtc_terrain.rsl_export.pixel_filter import DEFAULT_PIXEL_FILTER  # noqa: E402
from rtc_terrain.rsl_export.rib_writer import IMAGE_FILE, RIB_FILE  # noqa: E402
from rtc_terrain.rtc_addon.renderman import export_renderman  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

DOCS = ROOT / "docs"
PRESETS = sorted(p.stem for p in (ROOT / "scenes").glob("*.toml"))
FRONT_PRESETS = ("default", "antarctica")
SHADING_RATES = (4.0, 1.0, 0.25, 0.05)
PIXEL_SAMPLES = (1, 2, 4, 12)
#: The front's Aqsis reference: finer than every point of it, ``--match-cycles`` included.
REFERENCE = (0.03, 16)
#: Cycles' samples front beside it, at the same size in the same run, against 1024 spp.
CYCLES_SAMPLES = (1, 4, 16, 64, 256)
CYCLES_REFERENCE = 1024


def _read(path) -> np.ndarray:
    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error:
        raise OSError(f"cannot read {path}: {buf.geterror()}")
    return np.asarray(px, dtype=np.float64)


def _srgb(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _quantise(img: np.ndarray) -> np.ndarray:
    return np.round(np.clip(img, 0, 1) * 255) / 255


def _write_png(path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = oiio.ImageBuf(oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(rgb, dtype=np.float32))
    buf.write(str(path))


def _sized(scene, w, h, samples):
    return dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=w, height=h,
                                                                samples=samples, denoise=False))


def cycles_render(scene, samples: int, work: pathlib.Path, material=build_terrain_material):
    """sRGB image (H, W, 3), alpha-free, and {layer index: effective mask} from Cycles AOVs
    (``material``: the terrain material's builder)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    builder = functools.partial(material, aov_outputs=True)
    t0 = time.perf_counter()
    result = build_scene(scene, sc, samples=samples, material_builder=builder)
    declare_aovs(sc.view_layers[0], result.material)
    sc.cycles.use_denoising = False
    fmt = sc.render.image_settings
    if hasattr(fmt, "media_type"):                  # Blender 5.0
        fmt.media_type = "MULTI_LAYER_IMAGE"
    else:
        fmt.file_format = "OPEN_EXR_MULTILAYER"
    fmt.color_depth = "32"
    path = work / "cycles.exr"
    sc.render.filepath = str(path)
    sc.render.use_file_extension = False
    t1 = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=sc.name)
    seconds = time.perf_counter() - t1
    sys.path.insert(0, str(ROOT / "tests"))
    from cycles_probe import read_exr_passes

    passes = read_exr_passes(path)
    image = _quantise(_srgb(passes["Combined"][..., :3].astype(np.float64)))
    masks = {lp.index: passes[f"rtc_eff_{lp.index}"][..., 0].astype(np.float64)
             for lp in result.plan.layers if f"rtc_eff_{lp.index}" in passes}
    return image, masks, seconds, t1 - t0, result.plan


def aqsis_render(scene, work: pathlib.Path, shading_rate: float = 1.0,
                 shading_interpolation: str = "smooth", noise_resolution: int | None = None,
                 pixel_samples: int | None = None, pixel_filter: str = DEFAULT_PIXEL_FILTER):
    """What ``export_renderman(..., render=True)`` renders (Cycles' sky baked for a physical
    sky, baked noise), exported once with AOVs: sRGB image, {layer index: mask}, render
    seconds (with Cycles' pixel filter: Aqsis's and the filtering), export seconds and the
    export folder."""
    from rtc_terrain.node_groups.world_bake import bake_world_latlong
    from rtc_terrain.rsl_export.export import export_scene
    from rtc_terrain.terrain_model.effects import plan_effects
    from rtc_terrain.terrain_model.terrain import load_terrain, plan_for

    out = work / (f"rsl-sr{shading_rate:g}-{shading_interpolation}-{noise_resolution or 'auto'}"
                  f"-ps{pixel_samples or 'auto'}-{pixel_filter}")
    t0 = time.perf_counter()
    hm = load_terrain(scene)
    fx = plan_effects(scene, hm)
    sky = bake_world_latlong(scene, fx) if fx.sky is not None else None
    files = export_scene(scene, out, heightmap=hm, sky_image=sky, aovs=True,
                         shading_rate=shading_rate, shading_interpolation=shading_interpolation,
                         noise_resolution=noise_resolution, pixel_samples=pixel_samples,
                         pixel_filter=pixel_filter)
    export_s = time.perf_counter() - t0
    tools = aqsis.find_aqsis()
    aqsis.compile_shaders(tools, out, [f.name for f in files])
    plan = plan_for(scene, hm)
    aovs = aov_names(plan)
    outputs = [IMAGE_FILE] + [n + ".exr" for n in aovs]
    rendered = aqsis.render_export(tools, out, RIB_FILE, outputs,
                                   (scene.image.width, scene.image.height),
                                   pixel_filter=pixel_filter)
    image = _read(out / IMAGE_FILE)[..., :3]
    masks = {lp.index: _read(out / f"{name}.exr")[..., 0] for lp, name in zip(plan.layers, aovs)}
    return image, masks, rendered.seconds, export_s, out


def iou(a: np.ndarray, b: np.ndarray, where: np.ndarray):
    """Binary IoU of mask > 0.5 over ``where``, and the pixel count of the union."""
    A = (a > 0.5) & where
    B = (b > 0.5) & where
    union = int((A | B).sum())
    return (int((A & B).sum()) / union) if union else None, union


def soft_iou(a: np.ndarray, b: np.ndarray, where: np.ndarray):
    """Σ min / Σ max of the masks over ``where``: IoU of the coverage itself, which does not
    flip boundary pixels (a pixel half covered is 0.5 in both) at a threshold."""
    a, b = np.clip(a[where], 0, 1), np.clip(b[where], 0, 1)
    den = float(np.maximum(a, b).sum())
    return float(np.minimum(a, b).sum()) / den if den > 0 else None


def agreement(presets, res, work_root):
    w, h = res
    rows = []
    for name in presets:
        scene = load_scene(ROOT / "scenes" / f"{name}.toml")
        work = work_root / name
        work.mkdir(parents=True, exist_ok=True)
        s16 = _sized(scene, w, h, 16)
        c16, cmask, c16_s, _, plan = cycles_render(s16, 16, work)
        c128, cmask128, c128_s, _, _ = cycles_render(s16, 128, work)
        a, amask, a_s, export_s, _ = aqsis_render(s16, work)
        a4, amask4, a4_s, _, _ = aqsis_render(s16, work, shading_rate=0.25)
        am, amaskm, am_s, _, _ = aqsis_render(s16, work, **MATCHING_CYCLES)
        terrain = amask[0] > 0.5 if 0 in amask else np.ones(a.shape[:2], bool)
        d16 = np.abs(a - c16).mean(axis=2)
        d128 = np.abs(a - c128).mean(axis=2)
        ious = {}
        for lp in plan.layers[1:]:
            if lp.index in cmask and lp.index in amask:
                value, union = iou(amask[lp.index], cmask128[lp.index], terrain)
                value16, _ = iou(amask[lp.index], cmask[lp.index], terrain)
                cyc, _ = iou(cmask[lp.index], cmask128[lp.index], terrain)
                v4, _ = iou(amask4[lp.index], cmask128[lp.index], terrain)
                vm, _ = iou(amaskm[lp.index], cmask128[lp.index], terrain)
                ious[lp.name] = {"iou": value, "pixels": union, "iou_16spp": value16,
                                 "soft_iou": soft_iou(amask[lp.index], cmask128[lp.index], terrain),
                                 "cycles_16_vs_128_iou": cyc, "iou_sr025": v4, "iou_matched": vm}
        side = np.concatenate([c16, a, np.clip(d16[..., None].repeat(3, 2) * 4, 0, 1)], axis=1)
        _write_png(DOCS / "renders" / "aqsis" / f"{name}.png", side)
        row = {"preset": name, "size": f"{w}x{h}", "mean_abs_all_16spp": float(d16.mean()),
               "mean_abs_all_128spp": float(d128.mean()),
               "mean_abs_terrain_128spp": float(d128[terrain].mean()) if terrain.any() else None,
               "cycles_16spp_vs_128spp": float(np.abs(c16 - c128).mean()),
               "mean_abs_all_128spp_sr025": float(np.abs(a4 - c128).mean(axis=2).mean()),
               "mean_abs_all_128spp_matched": float(np.abs(am - c128).mean(axis=2).mean()),
               "iou": ious, "aqsis_s": a_s, "aqsis_sr025_s": a4_s, "aqsis_matched_s": am_s,
               "export_s": export_s,
               "cycles_16spp_s": c16_s,
               "cycles_128spp_s": c128_s}
        rows.append(row)
        worst = min([v["iou"] for v in ious.values() if v["iou"] is not None] or [1.0])
        soft = min([v["soft_iou"] for v in ious.values()                # layers in view only
                    if v["iou"] is not None and v["soft_iou"] is not None] or [1.0])
        print(f"{name}: mean|d| all {row['mean_abs_all_16spp']:.4f} (vs 128 spp "
              f"{row['mean_abs_all_128spp']:.4f}), min IoU {worst:.3f} (soft {soft:.3f}), "
              f"aqsis {a_s:.1f} s, "
              f"cycles 16 spp {c16_s:.1f} s", flush=True)
    return rows


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMSE of two (H, W, 3) images in 0..1 (OpenImageIO's ``ImageBufAlgo.compare``)."""
    bufs = []
    for img in (a, b):
        buf = oiio.ImageBuf(oiio.ImageSpec(img.shape[1], img.shape[0], 3, oiio.FLOAT))
        buf.set_pixels(oiio.ROI(), np.ascontiguousarray(img, dtype=np.float32))
        bufs.append(buf)
    return float(oiio.ImageBufAlgo.compare(bufs[0], bufs[1], 1.0, 1.0).rms_error)


def front(presets, res, work_root):
    """What accuracy costs in both renderers, side by side in one run at the same size: Aqsis
    at ShadingRate × PixelSamples against Aqsis at :data:`REFERENCE`, Cycles at
    :data:`CYCLES_SAMPLES` against Cycles at :data:`CYCLES_REFERENCE` spp (RMSE of the 8-bit
    sRGB image, OpenImageIO; Aqsis: the whole ``aqsis`` run, shadow pass included; Cycles:
    ``bpy.ops.render.render``). Also each Aqsis image against Cycles' reference, which is
    where refining Aqsis stops bringing it nearer to Cycles."""
    w, h = res
    tools = aqsis.find_aqsis()
    out_rows = []
    for name in presets:
        scene = _sized(load_scene(ROOT / "scenes" / f"{name}.toml"), w, h, 16)
        work = work_root / f"front-{name}"
        r = export_renderman(scene, work, render=False)
        for f in r.files:
            if f.suffix == ".sl":
                aqsis.compile_shader(tools, f)
        rib = (work / RIB_FILE).read_text()
        head, picture = rib.split("# Frame 2: the picture\n", 1)

        def run(rate, ps):
            text = re.sub(r"PixelSamples \d+ \d+", f"PixelSamples {ps} {ps}", picture, count=1)
            text = re.sub(r"ShadingRate [0-9.]+", f"ShadingRate {rate}", text, count=1)
            text = text.replace(f'Display "{IMAGE_FILE}"', f'Display "sr{rate}_ps{ps}.tiff"')
            rib_name = f"sr{rate}_ps{ps}.rib"
            (work / rib_name).write_text(head + text)
            res_ = aqsis.render_rib(tools, work, rib_name, [f"sr{rate}_ps{ps}.tiff"])
            return _read(work / f"sr{rate}_ps{ps}.tiff")[..., :3], res_.seconds

        cyc_ref, _, cyc_ref_s = cycles_render(scene, CYCLES_REFERENCE, work)[:3]
        ref, ref_s = run(*REFERENCE)
        for rate in SHADING_RATES:
            for ps in PIXEL_SAMPLES:
                img, sec = run(rate, ps)
                row = {"preset": name, "renderer": "aqsis", "shading_rate": rate,
                       "pixel_samples": ps, "rmse": rmse(img, ref),
                       "rmse_vs_cycles": rmse(img, cyc_ref), "seconds": sec,
                       "reference_seconds": ref_s, "time_ratio": sec / ref_s}
                out_rows.append(row)
                print(f"front {name}: ShadingRate {rate} PixelSamples {ps}x{ps}: RMSE "
                      f"{row['rmse']:.4f} (against Cycles {row['rmse_vs_cycles']:.4f}), "
                      f"{sec:.2f} s ({sec / ref_s:.2f}x the reference)", flush=True)
        for spp in CYCLES_SAMPLES:
            img, _, sec = cycles_render(scene, spp, work)[:3]
            row = {"preset": name, "renderer": "cycles", "samples": spp,
                   "rmse": rmse(img, cyc_ref), "seconds": sec,
                   "reference_seconds": cyc_ref_s, "time_ratio": sec / cyc_ref_s}
            out_rows.append(row)
            print(f"front {name}: Cycles {spp} spp: RMSE {row['rmse']:.4f}, {sec:.2f} s "
                  f"({sec / cyc_ref_s:.2f}x the reference)", flush=True)
    return out_rows


def _front_plot(fr, path) -> None:
    """RMSE against seconds, both renderers, one panel a preset (matplotlib, if present)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker
    except ImportError:
        return
    presets = list(dict.fromkeys(r["preset"] for r in fr))
    fig, axes = plt.subplots(1, len(presets), figsize=(6 * len(presets), 4.5), squeeze=False)
    for ax, name in zip(axes[0], presets):
        rows = [r for r in fr if r["preset"] == name]
        for ps in PIXEL_SAMPLES:
            pts = [r for r in rows if r.get("renderer") == "aqsis" and r["pixel_samples"] == ps]
            rates = ", ".join(f"{r['shading_rate']:g}" for r in pts)
            ax.plot([r["seconds"] for r in pts], [r["rmse"] for r in pts], "o-",
                    label=f"Aqsis {ps}x{ps} (ShadingRate {rates})")
        cyc = [r for r in rows if r.get("renderer") == "cycles"]
        ax.plot([r["seconds"] for r in cyc], [r["rmse"] for r in cyc], "s--k",
                label="Cycles " + ", ".join(str(r["samples"]) for r in cyc) + " spp")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):          # 1, 2, 5 a decade, as plain numbers
            axis.set_major_locator(matplotlib.ticker.LogLocator(10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("seconds")
        ax.set_ylabel("RMSE against the renderer's own reference")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(agree, fr, res):
    lines = ["# RenderMan (Aqsis 1.8.4) against Cycles", "",
             f"Machine: {machine()}. Written by `benchmarks/bench_aqsis.py` "
             f"({res[0]}x{res[1]} px; rerun it to reproduce).", "",
             "## Agreement", "",
             "Same scene, same size. Cycles: the `rtc render` set-up at 16 spp (and 128 spp, to "
             "separate Cycles' own sampling noise), no denoising. Aqsis: `rtc export-rsl "
             "--render` (baked noise, Cycles' sky, sun shadow map), PixelSamples 4x4. Mean "
             "|sRGB difference| per channel, 0..1. Coverage: each layer's effective mask, Aqsis "
             "`out_eff_*` AOVs against Cycles' `rtc_eff_*` AOVs at 128 spp, over terrain pixels: "
             "IoU of mask > 0.5, and soft IoU = Σ min / Σ max of the coverage (a boundary pixel "
             "counts by how much of it is covered instead of flipping at 0.5). For scale: the "
             "IoU of Cycles' own 16-spp masks against its 128-spp masks. ShadingRate 0.25: "
             "the same export with `--shading-rate 0.25` (the default is 1). Matched: "
             "`--match-cycles` ("
             + ", ".join(f"{k} {v}" for k, v in MATCHING_CYCLES.items()) + ").",
             "",
             "| preset | mean abs, all px (16 spp) | all px (128 spp) | terrain px (128 spp) | "
             "Cycles 16 vs 128 spp | min layer IoU | min soft IoU | Cycles 16 vs 128 min IoU | "
             "Aqsis s | ShadingRate 0.25: all px (128 spp), min layer IoU, Aqsis s | "
             "matched: all px (128 spp), min layer IoU, Aqsis s | Cycles 16 spp s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in agree:
        def worst(key):
            vals = [v[key] for v in r["iou"].values()      # layers in view only
                    if v.get("iou") is not None and v.get(key) is not None]
            return f"{min(vals):.3f}" if vals else "–"
        terr = r["mean_abs_terrain_128spp"]
        lines.append(f"| {r['preset']} | {r['mean_abs_all_16spp']:.4f} | "
                     f"{r['mean_abs_all_128spp']:.4f} | "
                     f"{terr:.4f} | {r['cycles_16spp_vs_128spp']:.4f} | {worst('iou')} | "
                     f"{worst('soft_iou')} | {worst('cycles_16_vs_128_iou')} | "
                     f"{r['aqsis_s']:.1f} | {r['mean_abs_all_128spp_sr025']:.4f}, "
                     f"{worst('iou_sr025')}, {r['aqsis_sr025_s']:.1f} | "
                     + (f"{r['mean_abs_all_128spp_matched']:.4f}, {worst('iou_matched')}, "
                        f"{r['aqsis_matched_s']:.1f} | " if "aqsis_matched_s" in r else "– | ")
                     + f"{r['cycles_16spp_s']:.1f} |")
    lines += ["", "Per-layer IoU:", ""]
    for r in agree:
        parts = [f"{k} {v['iou']:.3f} / soft {v['soft_iou']:.3f} / ShadingRate 0.25 "
                 f"{v['iou_sr025']:.3f}"
                 + (f" / matched {v['iou_matched']:.3f}" if "iou_matched" in v else "")
                 + f" ({v['pixels']} px)"
                 for k, v in r["iou"].items() if v["iou"] is not None]
        lines.append(f"- {r['preset']}: " + (", ".join(parts) or "no limited layer in view"))
    aq = [r for r in fr if r.get("renderer", "aqsis") == "aqsis"]
    cy = [r for r in fr if r.get("renderer") == "cycles"]
    lines += ["", "## What accuracy costs: ShadingRate x PixelSamples beside Cycles' samples", "",
              f"Both renderers at {res[0]}x{res[1]} px, side by side in one run. RMSE of the "
              "8-bit sRGB image (OpenImageIO `compare`) against each renderer's own reference: "
              f"Aqsis at ShadingRate {REFERENCE[0]:g} with PixelSamples "
              f"{REFERENCE[1]}x{REFERENCE[1]}, Cycles at {CYCLES_REFERENCE} spp (no "
              "denoising); time as a ratio to that reference. Aqsis's seconds are the whole "
              "`aqsis` run (the sun's shadow-map pass included), Cycles' the render. "
              "\"Against Cycles\": the Aqsis image against Cycles' reference, the agreement "
              "that refining Aqsis can reach. `--match-cycles` is ShadingRate "
              f"{MATCHING_CYCLES['shading_rate']:g} with {MATCHING_CYCLES['pixel_samples']}x"
              f"{MATCHING_CYCLES['pixel_samples']} and Cycles' pixel filter (the front's "
              "points all have Aqsis's Mitchell 2x2); the export's default is ShadingRate 1 "
              "with PixelSamples ceil(sqrt(samples)).", "",
              "![front](aqsis_front.png)", "",
              "| preset | ShadingRate | PixelSamples | RMSE | against Cycles | seconds | "
              "x reference time |",
              "|---|---|---|---|---|---|---|"]
    for r in aq:
        vs = r.get("rmse_vs_cycles")
        lines.append(f"| {r['preset']} | {r['shading_rate']:g} | {r['pixel_samples']}x"
                     f"{r['pixel_samples']} | {r['rmse']:.4f} | "
                     + (f"{vs:.4f}" if vs is not None else "–")
                     + f" | {r['seconds']:.2f} | {r['time_ratio']:.2f} |")
    if cy:
        lines += ["", f"Cycles, same scenes and size, against {CYCLES_REFERENCE} spp:", "",
                  "| preset | samples | RMSE | seconds | x reference time |",
                  "|---|---|---|---|---|"]
        for r in cy:
            lines.append(f"| {r['preset']} | {r['samples']} | {r['rmse']:.4f} | "
                         f"{r['seconds']:.2f} | {r['time_ratio']:.3f} |")
        _front_plot(fr, DOCS / "benchmarks" / "aqsis_front.png")
    (DOCS / "benchmarks").mkdir(parents=True, exist_ok=True)
    (DOCS / "benchmarks" / "aqsis.md").write_text("\n".join(lines) + "\n")
    (DOCS / "benchmarks" / "aqsis.json").write_text(json.dumps(
        {"machine": machine(), "agreement": agree, "front": fr}, indent=1))


def _merge(before: list, now: list, key: str) -> list:
    """The rows of ``before`` with those whose ``key`` was rerun replaced by ``now``'s, in
    ``before``'s order (new keys at the end)."""
    order = list(dict.fromkeys([r[key] for r in before] + [r[key] for r in now]))
    rows = {k: [r for r in now if r[key] == k] or [r for r in before if r[key] == k]
            for k in order}
    return [r for k in order for r in rows[k]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=PRESETS)
    ap.add_argument("--front-presets", nargs="*", default=list(FRONT_PRESETS))
    ap.add_argument("--res", default="320x200")
    args = ap.parse_args(argv)
    if aqsis.find_aqsis() is None:
        print(f"bench_aqsis: Aqsis not found: {aqsis.HOW_TO_GET}", file=sys.stderr)
        return 2
    res = tuple(int(v) for v in args.res.split("x"))
    work = pathlib.Path(tempfile.mkdtemp(prefix="rtc-bench-aqsis-"))
    try:
        agree = agreement(args.presets, res, work)
        fr = front(args.front_presets, res, work)
        old = DOCS / "benchmarks" / "aqsis.json"
        if old.is_file():                  # keep the part of the study not rerun this time
            before = json.loads(old.read_text())
            agree = _merge(before.get("agreement", []), agree, "preset")
            fr = _merge(before.get("front", []), fr, "preset")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write_report(agree, fr, res)
    print(f"wrote {DOCS / 'benchmarks' / 'aqsis.md'}")
    import report                      # the benchmark report's section 7 from aqsis.json
    if report.refresh_renderman(DOCS / "benchmarks"):
        print(f"wrote section 7 of {DOCS / 'benchmarks' / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
