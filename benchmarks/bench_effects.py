"""Effects on demand: what each effect costs in render time, and how the two haze methods differ.

One scene (default ``scenes/lake.toml``) is rendered in these variants, each
built from the scene with *all* its effects off plus one:

* ``none``           — no effects (the baseline);
* ``+sky``           — physical sky (lights the terrain; no ambient emission);
* ``+haze (volume)`` — the haze box with a Principled Volume (single scattering);
* ``+haze (depth)``  — the depth blend in the materials (and haze below the horizon);
* ``+water``         — the water plane (one glossy bounce);
* ``world volume``   — for the record: the haze as a *world* volume (with the
  depth variant's set-up otherwise) — Cycles' sun lamp is then blocked by the
  infinite haze, which the mean brightness shows.
* ``+clouds``        — the cloud layer (issue 18): the plane ``RTC Clouds`` with its
  transparent mix; the scene's own ``[effects.clouds]`` when it has one, else
  :data:`BENCH_CLOUDS` (altitude: the terrain's top + 110 m).

Clouds at equal noise: a transparent, stochastically sampled plane adds noise
(the sun's shadow rays and the camera rays see a mix of closures), so besides
the time at equal samples the clouds section measures each variant's noise
(RMSE of seed 0 against seed 1) and gives the time ratio at *equal noise*:
t_clouds/t_none × (noise_clouds/noise_none)² (noise ∝ 1/√samples). With
``--aqsis`` (Aqsis on PATH, RTC_AQSIS or /tmp/aqsis-prefix) it also times the
export and the Aqsis render with and without clouds and compares each with
Cycles (mean |sRGB difference|).

After one untimed warm-up render (the first render of a process loads
Cycles' kernels), renders are interleaved (one of each variant per round,
``--repeats`` rounds)
so that load from other processes on the shared cores hits all variants
alike; the table gives the median render time (``bpy.ops.render.render``,
scene sync and Cycles' kernel set-up included) and the ratio to the
baseline's median.

Haze accuracy: both methods are compared (RMSE of the 8-bit sRGB PNGs in 0..1,
OpenImageIO ``ImageBufAlgo.compare``) with a reference volume render at
``--ref-factor`` × the samples; the noise floor is the same method at another
seed; "terrain only" leaves out the sky pixels (where the baseline is
transparent). So "depth vs reference" is the blend's approximation error (no shadowed
air, no attenuated sunlight, isotropic average light) plus the reference's own
noise, and "volume vs reference" is the volume's sampling noise at equal samples.

Times are wall and CPU seconds (CPU: all threads of this process, far less
disturbed by other processes on shared cores than wall time).

Run: .venv/bin/python benchmarks/bench_effects.py [--scene scenes/lake.toml]
     [--res 200x125] [--samples 16] [--repeats 5] [--ref-factor 8] [--out DIR]
     [--only none,+clouds] [--aqsis]
"""

from __future__ import annotations

import argparse
import copy
import math
import pathlib
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

load_package()

import bpy  # noqa: E402
import OpenImageIO as oiio  # noqa: E402

from rtc_terrain.node_groups.build import build_scene  # noqa: E402
from rtc_terrain.terrain_model.scene_io import load_scene  # noqa: E402

VARIANTS = ("none", "+sky", "+haze (volume)", "+haze (depth)", "+water", "world volume",
            "+clouds", "+clouds (volume)")
#: The clouds of the ``+clouds`` variant when the scene has none (altitude: top + 110 m).
BENCH_CLOUDS = {"coverage": 0.5, "density": 3.0, "softness": 0.3, "feature_size_m": 150.0,
                "seed": 2}


def _variant(scene, name: str, density: float):
    s = copy.deepcopy(scene)
    e = s.effects
    e.sky.kind = "colour"
    e.haze.enabled = False
    e.water.enabled = False
    clouds_on = e.clouds.enabled
    e.clouds.enabled = False
    if name in ("+clouds", "+clouds (volume)"):
        e.clouds.enabled = True
        e.clouds.method = "volume" if name == "+clouds (volume)" else "plane"
        if not clouds_on:
            from rtc_terrain.terrain_model.terrain import load_terrain

            for k, v in BENCH_CLOUDS.items():
                setattr(e.clouds, k, v)
            e.clouds.altitude_m = float(load_terrain(s).range_m) + 110.0
    if name == "+sky":
        e.sky.kind = "physical"
    elif name in ("+haze (volume)", "+haze (depth)", "world volume"):
        e.haze.enabled = True
        e.haze.density = density
        e.haze.method = "volume" if name == "+haze (volume)" else "depth"
    elif name == "+water":
        e.water.enabled = True
    return s


def _world_volume(density: float, albedo) -> None:
    """Replace the depth haze by a world volume (what the module docstring says it shows)."""
    for mat in bpy.data.materials:
        tree = mat.node_tree
        mix = tree.nodes.get("RTC Haze Mix") if tree else None
        if mix is None:
            continue
        src = mix.inputs[1].links[0].from_socket
        out = mix.outputs[0].links[0].to_socket
        tree.links.new(src, out)
    wt = bpy.context.scene.world.node_tree
    vol = wt.nodes.new("ShaderNodeVolumePrincipled")
    vol.name = "Bench World Volume"
    vol.inputs["Density"].default_value = density
    vol.inputs["Color"].default_value = (*[float(v) for v in albedo], 1.0)
    wt.links.new(vol.outputs[0], wt.nodes["RTC World Output"].inputs["Volume"])


def _build(scene, name, density, res, samples, seed, denoise):
    s = _variant(scene, name, density)
    s.image.seed = seed
    s.image.denoise = denoise
    s.image.adaptive_threshold = 0.0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = build_scene(s, resolution=res, samples=samples)
    if name == "world volume":
        _world_volume(density, result.effects.haze.albedo)
    return result


def _render(path: pathlib.Path) -> tuple[float, float]:
    """(wall, CPU) seconds of one render; CPU time (all of this process's threads) is far
    less sensitive than wall time to other processes on shared cores."""
    sc = bpy.context.scene
    sc.render.filepath = str(path)
    t, c = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t, time.process_time() - c


def _terrain_mask(out: pathlib.Path) -> pathlib.Path:
    """A 0/1 RGB image: 1 where the baseline (no effects) shows terrain, 0 for the sky."""
    sc = bpy.context.scene
    sc.render.film_transparent = True
    sc.render.image_settings.color_mode = "RGBA"
    sc.cycles.samples = 1
    _render(out / "alpha.png")
    rgba = oiio.ImageBuf(str(out / "alpha.png")).get_pixels(oiio.FLOAT)
    solid = (rgba[..., 3:4] > 0.5).astype("float32").repeat(3, axis=-1)
    mask = oiio.ImageBuf(oiio.ImageSpec(solid.shape[1], solid.shape[0], 3, oiio.FLOAT))
    mask.set_pixels(mask.roi, solid)
    mask.write(str(out / "terrain_mask.exr"))
    return out / "terrain_mask.exr"


def _rmse_masked(a: pathlib.Path, b: pathlib.Path, mask: pathlib.Path) -> float:
    """RMSE over the mask's pixels only (compare() of the masked images, rescaled)."""
    m = oiio.ImageBuf(str(mask))
    am = oiio.ImageBufAlgo.mul(oiio.ImageBufAlgo.channels(oiio.ImageBuf(str(a)), (0, 1, 2)), m)
    bm = oiio.ImageBufAlgo.mul(oiio.ImageBufAlgo.channels(oiio.ImageBuf(str(b)), (0, 1, 2)), m)
    r = oiio.ImageBufAlgo.compare(am, bm, 1.0, 1.0)
    frac = oiio.ImageBufAlgo.computePixelStats(m).avg[0]
    return float(r.rms_error) / math.sqrt(max(frac, 1e-9))


def _rmse(a: pathlib.Path, b: pathlib.Path) -> float:
    r = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(a)), oiio.ImageBuf(str(b)), 1.0, 1.0)
    return float(r.rms_error)


def _mean(path: pathlib.Path) -> float:
    stats = oiio.ImageBufAlgo.computePixelStats(oiio.ImageBuf(str(path)))
    return float(sum(stats.avg[:3]) / 3.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "lake.toml"))
    ap.add_argument("--res", default="200x125")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ref-factor", type=int, default=8)
    ap.add_argument("--density", type=float, default=None,
                    help="haze density (default: the scene's)")
    ap.add_argument("--denoise", action="store_true", help="denoise (default off: raw cost)")
    ap.add_argument("--out", default=None, help="keep the renders here")
    ap.add_argument("--only", default=None,
                    help="comma-separated variants to time (default all), e.g. none,+clouds")
    ap.add_argument("--aqsis", action="store_true",
                    help="clouds: also time the RSL export + Aqsis render, compare with Cycles")
    args = ap.parse_args(argv)
    variants = tuple(v for v in VARIANTS if args.only is None or v in args.only.split(","))
    res = tuple(int(v) for v in args.res.lower().split("x"))
    scene = load_scene(args.scene)
    density = args.density if args.density is not None else scene.effects.haze.density
    out = pathlib.Path(args.out) if args.out else pathlib.Path(tempfile.mkdtemp(prefix="bench_fx_"))
    out.mkdir(parents=True, exist_ok=True)

    print(f"# bench_effects: {pathlib.Path(args.scene).name}, {res[0]}x{res[1]} px, "
          f"{args.samples} samples, denoise {'on' if args.denoise else 'off'}, haze density "
          f"{density:g}/m, {args.repeats} interleaved rounds")
    print(f"# {machine()}; Blender {bpy.app.version_string}")
    wall = {v: [] for v in variants}
    cpu = {v: [] for v in variants}
    _build(scene, "none", density, res, args.samples, 0, args.denoise)
    _render(out / "warm_up.png")         # untimed: the first render loads Cycles' kernels
    mask = _terrain_mask(out)
    for k in range(args.repeats):
        for v in variants:
            _build(scene, v, density, res, args.samples, 0, args.denoise)
            w, c = _render(out / f"{_slug(v)}.png")
            wall[v].append(w)
            cpu[v].append(c)
        print(f"# round {k + 1}: " + ", ".join(f"{v} {wall[v][-1]:.2f} s ({cpu[v][-1]:.2f} s CPU)"
                                               for v in variants), flush=True)
    base_w = statistics.median(wall["none"])
    base_c = statistics.median(cpu["none"])
    print()
    print("| variant | median wall (s) | ratio | median CPU (s) | ratio | wall runs (s) "
          "| mean brightness |")
    print("|---|---|---|---|---|---|---|")
    for v in variants:
        mw, mc = statistics.median(wall[v]), statistics.median(cpu[v])
        runs = " ".join(f"{t:.2f}" for t in wall[v])
        print(f"| {v} | {mw:.2f} | {mw / base_w:.2f} | {mc:.2f} | {mc / base_c:.2f} | {runs} "
              f"| {_mean(out / f'{_slug(v)}.png'):.3f} |")
    print("\n(ratios to 'none'; mean brightness: sRGB 0..1 of the last render)")

    if "+clouds" in variants and "none" in variants:
        _clouds_section(scene, density, res, args, out, wall, cpu)
    if "+haze (volume)" not in variants or "+haze (depth)" not in variants:
        print(f"\nrenders in {out}")
        return 0

    # accuracy of the haze methods
    _build(scene, "+haze (volume)", density, res, args.samples * args.ref_factor, 7, False)
    t_ref = _render(out / "volume_reference.png")[0]
    for v, seed in (("+haze (volume)", 1), ("+haze (depth)", 1)):
        _build(scene, v, density, res, args.samples, seed, args.denoise)
        _render(out / f"{_slug(v)}_seed1.png")
    ref = out / "volume_reference.png"
    vol, dep = out / "haze_volume.png", out / "haze_depth.png"
    print(f"\nHaze accuracy (RMSE of sRGB in 0..1; reference: volume, "
          f"{args.samples * args.ref_factor} samples, {t_ref:.1f} s):")
    print("| comparison | RMSE, whole image | RMSE, terrain only |")
    print("|---|---|---|")
    pairs = [("depth vs reference", dep, ref),
             ("volume vs reference", vol, ref),
             ("depth vs volume (same samples)", dep, vol),
             ("volume seed 0 vs seed 1 (noise)", vol, out / "haze_volume_seed1.png"),
             ("depth seed 0 vs seed 1 (noise)", dep, out / "haze_depth_seed1.png"),
             ("no haze vs reference (the haze itself)", out / "none.png", ref)]
    for label, a, b in pairs:
        print(f"| {label} | {_rmse(a, b):.4f} | {_rmse_masked(a, b, mask):.4f} |")
    print(f"\nrenders in {out}")
    return 0


def _slug(v: str) -> str:
    return {"none": "none", "+sky": "sky", "+haze (volume)": "haze_volume",
            "+haze (depth)": "haze_depth", "+water": "water", "world volume": "world_volume",
            "+clouds": "clouds", "+clouds (volume)": "clouds_volume"}[v]


def _clouds_section(scene, density, res, args, out, wall, cpu) -> None:
    """Clouds: noise (seed 0 vs seed 1) and the time ratio at equal noise; with --aqsis the
    export + Aqsis cost and the Cycles–Aqsis difference with and without clouds."""
    noise = {}
    for v in ("none", "+clouds"):
        _build(scene, v, density, res, args.samples, 1, args.denoise)
        _render(out / f"{_slug(v)}_seed1.png")
        noise[v] = _rmse(out / f"{_slug(v)}.png", out / f"{_slug(v)}_seed1.png")
    tw = statistics.median(wall["+clouds"]) / statistics.median(wall["none"])
    tc = statistics.median(cpu["+clouds"]) / statistics.median(cpu["none"])
    k = (noise["+clouds"] / max(noise["none"], 1e-9)) ** 2
    c = _variant(scene, "+clouds", density).effects.clouds
    print(f"\nClouds ({args.samples} samples; altitude {c.altitude_m:g} m, coverage "
          f"{c.coverage:g}, density {c.density:g}, feature size {c.feature_size_m:g} m):")
    print("| quantity | none | +clouds | ratio |")
    print("|---|---|---|---|")
    print(f"| noise (RMSE seed 0 vs 1) | {noise['none']:.4f} | {noise['+clouds']:.4f} "
          f"| {noise['+clouds'] / max(noise['none'], 1e-9):.2f} |")
    print(f"| time at equal samples (wall / CPU) | 1 | {tw:.2f} / {tc:.2f} | |")
    print(f"| time at equal noise (wall / CPU, × (noise ratio)²) | 1 | {tw * k:.2f} / "
          f"{tc * k:.2f} | |")
    if "+clouds (volume)" in wall:
        _clouds_methods(scene, density, res, args, out, wall, cpu)
    if args.aqsis:
        _clouds_aqsis(scene, density, res, args, out)


def _clouds_methods(scene, density, res, args, out, wall, cpu) -> None:
    """The cheap plane against the volume, as for haze: time at equal samples, and each
    method's RMSE against a volume render at ``ref_factor`` × the samples (the reference)."""
    _build(scene, "+clouds (volume)", density, res, args.samples * args.ref_factor, 7, False)
    ref = out / "clouds_volume_ref.png"
    _render(ref)
    tv = statistics.median(wall["+clouds (volume)"]) / statistics.median(wall["+clouds"])
    print(f"\nClouds, plane against volume ({args.samples} samples; reference: the volume at "
          f"{args.samples * args.ref_factor} samples, another seed):")
    print("| method | time (wall, × the plane) | RMSE against the volume reference |")
    print("|---|---|---|")
    for v, t in (("+clouds", 1.0), ("+clouds (volume)", tv)):
        print(f"| {v} | {t:.2f} | {_rmse(out / f'{_slug(v)}.png', ref):.4f} |")


def _clouds_aqsis(scene, density, res, args, out) -> None:
    import dataclasses

    import numpy as np

    from rtc_terrain.rsl_export import aqsis
    from rtc_terrain.rsl_export.rib_writer import IMAGE_FILE, RIB_FILE
    from rtc_terrain.rtc_addon.renderman import export_renderman

    tools = aqsis.find_aqsis()
    if tools is None:
        print(f"\n(--aqsis: Aqsis not found: {aqsis.HOW_TO_GET})")
        return
    print("\nClouds in Aqsis (same size; Cycles at the samples above, both 8-bit sRGB):")
    print("| variant | export (s) | aqsis (s) | mean \\|sRGB diff\\| vs Cycles |")
    print("|---|---|---|---|")
    for v in ("none", "+clouds"):
        s = _variant(scene, v, density)
        s.image = dataclasses.replace(s.image, width=res[0], height=res[1],
                                      samples=args.samples)
        folder = out / f"aqsis_{_slug(v)}"
        t = time.perf_counter()
        res_rm = export_renderman(s, folder, overwrite=True)    # Cycles' sky baked, as the CLI
        t_export = time.perf_counter() - t
        for f in res_rm.files:
            if f.suffix == ".sl":
                aqsis.compile_shader(tools, f)
        r = aqsis.render_rib(tools, folder, RIB_FILE, [IMAGE_FILE])
        a = oiio.ImageBuf(str(folder / IMAGE_FILE)).get_pixels(oiio.FLOAT)[..., :3]
        b = oiio.ImageBuf(str(out / f"{_slug(v)}.png")).get_pixels(oiio.FLOAT)[..., :3]
        print(f"| {v} | {t_export:.2f} | {r.seconds:.2f} | {float(np.abs(a - b).mean()):.4f} |")


if __name__ == "__main__":
    sys.exit(main())
