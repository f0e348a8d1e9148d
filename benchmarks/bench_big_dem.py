"""Big DEMs: peak memory and time of ``rtc render`` against DEM size, full vs adaptive mesh,
the memory estimate against the measured peak, and the two surfaces against each other.

    .venv/bin/python benchmarks/bench_big_dem.py [--sizes 513 2049 8193] [--quick]
        [--json docs/benchmarks/big_dem.json] [--md docs/benchmarks/big_dem.md]

Each configuration renders the synthetic DEM of ``big_dem.py`` (1 m cells, relief N/4 m,
the default scene's layers, 320×180, 4 samples) in a fresh ``rtc.py render`` process,
run under ``/usr/bin/time`` for its peak resident memory (maxrss), with
``terrain.mesh`` forced to "full" (at the scene's subdivision level where it fits in
this machine's memory) or "adaptive". Ratios are measured side by side in this run:
estimate / measured peak for every configuration; on the 2049² map also the adaptive
picture against the full one (RMSE of the 8-bit sRGB images, and the screen-space
distance between the surface points the two show through each pixel, in pixels).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _common import load_package, machine  # noqa: E402

PY = sys.executable


def _scene(n: int, folder: pathlib.Path, mesh: str, level: int) -> pathlib.Path:
    toml = folder / f"big_{n}.toml"
    if not toml.exists():
        subprocess.run([PY, str(HERE / "big_dem.py"), str(n), str(folder)], check=True,
                       capture_output=True)
    text = toml.read_text(encoding="utf-8")
    text = text.replace("subdivision_render = 2", f"subdivision_render = {level}\nmesh = \"{mesh}\"")
    out = folder / f"big_{n}_{mesh}_L{level}.toml"
    out.write_text(text, encoding="utf-8")
    return out


def run_render(scene: pathlib.Path, out: pathlib.Path, env=None) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "RTC_MAXRSS_KB=%M", PY, str(ROOT / "rtc.py"),
                           "render", str(scene), "--out", str(out), "--overwrite"],
                          capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    m = re.search(r"RTC_MAXRSS_KB=(\d+)", proc.stderr)
    built = re.search(r"\((\d+\.\d+) s\)\n", proc.stdout)
    rendered = re.search(r"wrote .* \((\d+\.\d+) s render\)", proc.stdout)
    return {"rc": proc.returncode, "wall_s": wall, "peak_mb": int(m.group(1)) / 1024 if m else None,
            "build_s": float(built.group(1)) if built else None,
            "render_s": float(rendered.group(1)) if rendered else None,
            "error": [ln for ln in proc.stderr.splitlines() if ln.startswith("rtc: error")]}


def estimate_mb(scene_path: pathlib.Path, level: int, mesh: str) -> float:
    """``terrain_method``'s estimate (micropolygons of the view for the adaptive mesh)."""
    from rtc_terrain.terrain_model import dicing, memory, scene_io
    from rtc_terrain.terrain_model.terrain import load_terrain

    scene = scene_io.load_scene(scene_path)
    hm = load_terrain(scene)
    w, h = scene.image.width, scene.image.height
    mp = dicing.micropolygons(scene, hm, w, h) if mesh == "adaptive" else None
    return memory.estimate(hm.rows, hm.cols, level, w, h, mesh, mp).peak_bytes / 2**20


def compare_surfaces(n: int, folder: pathlib.Path, level: int) -> dict:
    """Adaptive vs full on one map: image RMSE (8-bit sRGB, 16 samples, the same seed) and the
    on-screen distance of the surface points (position AOV) through each pixel."""
    code = f"""
import sys, json, dataclasses
sys.path.insert(0, {str(ROOT)!r}); import rtc; rtc.load_package()
sys.path.insert(0, {str(ROOT / 'tests')!r})
import numpy as np, bpy, cycles_probe as cp
from rtc_terrain.terrain_model import scene_io
from rtc_terrain.node_groups import build as B
from rtc_terrain.node_groups.material import build_terrain_material, declare_aovs
from rtc_terrain.node_groups.mesh import assign_material
from rtc_terrain.node_groups.render_file import fresh_scene
spec = scene_io.load_scene({str(folder / f'big_{n}.toml')!r})
spec.terrain = dataclasses.replace(spec.terrain, subdivision_render={level})
spec.image = dataclasses.replace(spec.image, samples=16)
out = {{}}
for method in ("vertices", "adaptive"):
    sc = fresh_scene()
    res = B.build_scene(spec, sc, method=method)
    sc.render.filepath = {str(folder)!r} + f"/cmp_{{method}}.png"
    bpy.ops.render.render(write_still=True)
    mat = build_terrain_material(res.plan, name=B.MATERIAL_NAME, shading="unlit", aov_outputs=True)
    assign_material(res.terrain, mat)
    declare_aovs(sc.view_layers[0], mat)
    cp.configure_exact_render(sc)
    sc.render.resolution_x, sc.render.resolution_y = spec.image.width, spec.image.height
    p = cp.render_passes(sc, {str(folder)!r} + f"/aov_{{method}}")
    cam = sc.camera
    out[method] = (p["rtc_pos"][..., :3].astype(np.float64), p["Combined"][..., 3] > 0.999,
                   p["rtc_nrm"][..., :3].astype(np.float64), np.array(res.terrain.matrix_world), np.array(cam.matrix_world.translation),
                   float(cam.data.angle), spec.image.width)
(pf, hf, nf, Mf, eye, fov, w), (pa, ha, _, _, _, _, _) = out["vertices"], out["adaptive"]
both = hf & ha
to_world = lambda p: p @ Mf[:3, :3].T + Mf[:3, 3]
wf, wa = to_world(pf[both]), to_world(pa[both])
n = nf[both] @ Mf[:3, :3].T
n /= np.linalg.norm(n, axis=1)[:, None]
ray = wf - eye
dist = np.linalg.norm(ray, axis=1)
ray /= dist[:, None]
# the two surfaces, locally parallel, are hit along the same ray Δt apart; their vertical
# separation is Δt·(r·n)/n_z, which moves a surface point on screen by that × |ẑ ⟂ r|
dt = ((wa - wf) * ray).sum(1)
vertical = np.abs(dt * (ray * n).sum(1)) / np.maximum(np.abs(n[:, 2]), 0.1)
px = vertical * np.sqrt(np.maximum(0.0, 1 - ray[:, 2] ** 2)) / (dist * 2 * np.tan(fov / 2) / w)
import OpenImageIO as oiio
a = oiio.ImageBuf({str(folder)!r} + "/cmp_vertices.png").get_pixels(oiio.FLOAT)
b = oiio.ImageBuf({str(folder)!r} + "/cmp_adaptive.png").get_pixels(oiio.FLOAT)
print("RESULT " + json.dumps({{"rmse": float(np.sqrt(((a - b) ** 2).mean())),
    "silhouette_mismatch": float((hf != ha).mean()),
    "screen_px_median": float(np.median(px)), "screen_px_p95": float(np.percentile(px, 95)),
    "screen_px_max": float(px.max())}}))
"""
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True)
    m = re.search(r"^RESULT (.*)$", proc.stdout, re.M)
    if not m:
        raise RuntimeError(proc.stdout[-2000:] + proc.stderr[-2000:])
    return json.loads(m.group(1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[513, 1025, 2049, 4097, 8193])
    ap.add_argument("--quick", action="store_true", help="513 and 1025 only")
    ap.add_argument("--compare", type=int, default=2049, help="map size of the surface comparison")
    ap.add_argument("--meshes", nargs="*", default=["full", "adaptive"],
                    help="which meshes to run (default both)")
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--md", type=pathlib.Path)
    a = ap.parse_args(argv)
    load_package()
    from rtc_terrain.terrain_model import memory

    sizes = [513, 1025] if a.quick else a.sizes
    budget = memory.budget()
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtc-big-") as tmp:
        folder = pathlib.Path(tmp)
        for n in sizes:
            for mesh, level in (("full", 2), ("full", 1), ("full", 0), ("adaptive", 2)):
                if mesh not in a.meshes:
                    continue
                if mesh == "full":
                    est = memory.estimate(n, n, level, 320, 180, "full").peak_bytes / 2**20
                    full_est = memory.estimate(n, n, level, 320, 180, "full")
                    if full_est.growth_bytes(0) > (budget.growth_bytes or 1 << 62):
                        print(f"{n}² {mesh} L{level}: estimated {est:.0f} MB, more than this "
                              "machine allows: not run (the guard refuses it)", flush=True)
                        rows.append({"n": n, "mesh": mesh, "level": level, "estimate_mb": est,
                                     "skipped": "would not fit"})
                        continue
                scene = _scene(n, folder, mesh, level)
                if mesh == "adaptive":
                    est = estimate_mb(scene, level, mesh)
                r = run_render(scene, folder / "o.png")
                r.update({"n": n, "mesh": mesh, "level": level, "estimate_mb": est,
                          "estimate_ratio": est / r["peak_mb"] if r["peak_mb"] else None})
                rows.append(r)
                print(f"{n}² {mesh} L{level}: peak {r['peak_mb']:.0f} MB (estimate {est:.0f} MB, "
                      f"×{r['estimate_ratio']:.2f}), build {r['build_s']} s, render "
                      f"{r['render_s']} s, rc {r['rc']} {r['error']}", flush=True)
        cmp = None
        if a.compare and a.compare in sizes:
            level = 1
            cmp = compare_surfaces(a.compare, folder, level)
            cmp.update({"n": a.compare, "full_level": level})
            print(f"{a.compare}² adaptive vs full L{level}: image RMSE {cmp['rmse'] * 255:.2f}/255, "
                  f"surface on screen median {cmp['screen_px_median']:.3f} px, 95 % "
                  f"{cmp['screen_px_p95']:.3f} px, silhouette mismatch "
                  f"{cmp['silhouette_mismatch']:.4f}", flush=True)
    if a.json and a.json.exists() and (set(a.meshes) != {"full", "adaptive"} or not cmp):
        # a partial rerun (--meshes, --compare 0): keep the rows and the comparison not redone
        old = json.loads(a.json.read_text(encoding="utf-8"))
        redone = {(r["n"], r["mesh"]) for r in rows}
        kept = [r for r in old["runs"] if (r["n"], r["mesh"]) not in redone]
        rows = sorted(kept + rows, key=lambda r: (r["n"], r["mesh"] != "full", -r["level"]))
        cmp = cmp or old.get("surface")
    result = {"machine": machine(), "budget_mb": (budget.growth_bytes or 0) / 2**20, "runs": rows,
              "surface": cmp}
    if a.json:
        a.json.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    if a.md:
        a.md.write_text(markdown(result), encoding="utf-8")
    return 0


def markdown(r: dict) -> str:
    lines = ["# Big DEMs: memory and time against DEM size", "",
             "`benchmarks/bench_big_dem.py` (fresh `rtc render` process per row, peak RSS from "
             "`/usr/bin/time`; synthetic 1 m DEM, relief N/4 m, default layers, 320×180, 4 spp). "
             f"Machine: {r['machine']}.", "",
             "| DEM | mesh | levels | peak RSS | estimate | estimate / peak | build | render |",
             "|---|---|---|---|---|---|---|---|"]
    for x in r["runs"]:
        if x.get("skipped"):
            lines.append(f"| {x['n']}² | {x['mesh']} | {x['level']} | not run: the estimate "
                         f"({x['estimate_mb']:.0f} MB) does not fit | | | | |")
            continue
        lines.append(f"| {x['n']}² | {x['mesh']} | {x['level'] if x['mesh'] == 'full' else '~1 px'}"
                     f" | {x['peak_mb']:.0f} MB | {x['estimate_mb']:.0f} MB | "
                     f"×{x['estimate_ratio']:.2f} | {x['build_s']} s | {x['render_s']} s |")
    s = r.get("surface")
    if s:
        lines += ["", f"Adaptive against the full mesh (subdivision {s['full_level']}) on the "
                  f"{s['n']}² map, 16 spp, same seed: image RMSE {s['rmse'] * 255:.2f}/255 "
                  f"(8-bit sRGB); the surface points seen through each pixel lie "
                  f"{s['screen_px_median']:.3f} px apart on screen (median; 95th percentile "
                  f"{s['screen_px_p95']:.3f} px, max {s['screen_px_max']:.2f} px); silhouette "
                  f"pixels that differ: {s['silhouette_mismatch'] * 100:.2f} %."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
