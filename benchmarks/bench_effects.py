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

VARIANTS = ("none", "+sky", "+haze (volume)", "+haze (depth)", "+water", "world volume")


def _variant(scene, name: str, density: float):
    s = copy.deepcopy(scene)
    e = s.effects
    e.sky.kind = "colour"
    e.haze.enabled = False
    e.water.enabled = False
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
    args = ap.parse_args(argv)
    res = tuple(int(v) for v in args.res.lower().split("x"))
    scene = load_scene(args.scene)
    density = args.density if args.density is not None else scene.effects.haze.density
    out = pathlib.Path(args.out) if args.out else pathlib.Path(tempfile.mkdtemp(prefix="bench_fx_"))
    out.mkdir(parents=True, exist_ok=True)

    print(f"# bench_effects: {pathlib.Path(args.scene).name}, {res[0]}x{res[1]} px, "
          f"{args.samples} samples, denoise {'on' if args.denoise else 'off'}, haze density "
          f"{density:g}/m, {args.repeats} interleaved rounds")
    print(f"# {machine()}; Blender {bpy.app.version_string}")
    wall = {v: [] for v in VARIANTS}
    cpu = {v: [] for v in VARIANTS}
    _build(scene, "none", density, res, args.samples, 0, args.denoise)
    _render(out / "warm_up.png")         # untimed: the first render loads Cycles' kernels
    mask = _terrain_mask(out)
    for k in range(args.repeats):
        for v in VARIANTS:
            _build(scene, v, density, res, args.samples, 0, args.denoise)
            w, c = _render(out / f"{_slug(v)}.png")
            wall[v].append(w)
            cpu[v].append(c)
        print(f"# round {k + 1}: " + ", ".join(f"{v} {wall[v][-1]:.2f} s ({cpu[v][-1]:.2f} s CPU)"
                                               for v in VARIANTS), flush=True)
    base_w = statistics.median(wall["none"])
    base_c = statistics.median(cpu["none"])
    print()
    print("| variant | median wall (s) | ratio | median CPU (s) | ratio | wall runs (s) "
          "| mean brightness |")
    print("|---|---|---|---|---|---|---|")
    for v in VARIANTS:
        mw, mc = statistics.median(wall[v]), statistics.median(cpu[v])
        runs = " ".join(f"{t:.2f}" for t in wall[v])
        print(f"| {v} | {mw:.2f} | {mw / base_w:.2f} | {mc:.2f} | {mc / base_c:.2f} | {runs} "
              f"| {_mean(out / f'{_slug(v)}.png'):.3f} |")
    print("\n(ratios to 'none'; mean brightness: sRGB 0..1 of the last render)")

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
            "+haze (depth)": "haze_depth", "+water": "water", "world volume": "world_volume"}[v]


if __name__ == "__main__":
    sys.exit(main())
