"""Erosion and terrain-analysis benchmark: ``python benchmarks/bench_erosion.py [--quick]``.

1. Time per hydraulic (virtual-pipe) step at 257², 513², 1025² (target: ≤ 60 ms a step
   at 1025² on the 2-core box), and per thermal step.
2. The analysis fields at 1025² on the eroded map (target: flow accumulation ≤ 3 s).
3. What erosion accuracy costs: RMS height change (metres) between N and N + 100
   hydraulic steps for N = 100, 200, 400 (default parameters, thermal off, 513²),
   with the time N + 100 steps take.

Maps: ``multi_perlin`` noise, 1 m cells, relief = size/8 m (slopes alike at every size).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import load_package, machine, median_time  # noqa: E402

load_package()
from rtc_terrain.terrain_model import analysis, erosion, generators  # noqa: E402

STEP_TARGET_S = 0.060
FLOW_TARGET_S = 3.0


def terrain(n: int):
    return generators.generate("multi_perlin", n, n, 5, relief_m=n / 8.0, cell_size_m=1.0)


def step_time(hm, params, count: int, repeats: int) -> float:
    """Seconds per step: (count steps − 0 steps) / count, median of ``repeats``."""
    base = median_time(lambda: erosion.erode(hm, dataclasses.replace(
        params, iterations=0, thermal_iterations=0)), repeats)
    full = median_time(lambda: erosion.erode(hm, params), repeats)
    n = params.iterations or params.thermal_iterations
    return max(full - base, 0.0) / n


def bench_steps(sizes, repeats):
    print("1. time per step (closed edges; open edges add the border sums)")
    per_step = {}
    for n in sizes:
        hm = terrain(n)
        count = max(10, min(100, int(4e6 / (n * n))))
        hyd = step_time(hm, erosion.ErosionParams(iterations=count, thermal_iterations=0), count,
                        repeats)
        opn = step_time(hm, erosion.ErosionParams(iterations=count, thermal_iterations=0,
                                                  edges="open"), count, repeats)
        # talus 5°: every step has work to do (no early stop)
        thm = step_time(hm, erosion.ErosionParams(iterations=0, thermal_iterations=count,
                                                  talus_deg=5.0), count, repeats)
        per_step[n] = hyd
        print(f"   {n:5d}²  hydraulic {hyd * 1e3:7.2f} ms/step (open {opn * 1e3:6.2f})  "
              f"thermal {thm * 1e3:7.2f} ms/step  ({count} steps timed, "
              f"{n * n / hyd / 1e6:5.1f} M cells/s)")
    if 1025 in per_step:
        t = per_step[1025]
        print(f"   target ≤ {STEP_TARGET_S * 1e3:.0f} ms/step at 1025²: "
              f"{'met' if t <= STEP_TARGET_S else 'MISSED'} ({t * 1e3:.1f} ms)")


def bench_analysis(n, repeats):
    print(f"2. analysis fields at {n}² (on the map after 100 hydraulic steps)")
    hm = erosion.erode(terrain(n), erosion.ErosionParams(iterations=100)).heightmap
    h, cell = hm.heights, hm.cell_xy_m
    area = analysis.flow_accumulation(h, cell)
    rcv = analysis.flow_receivers(h, cell)
    sinks = int(np.count_nonzero(rcv == np.arange(rcv.size)))
    times = {}
    for name, fn in (("flow_accumulation", lambda: analysis.flow_accumulation(h, cell)),
                     ("flow_log", lambda: analysis.flow_log(area, cell)),
                     ("curvature", lambda: analysis.curvature(h, cell)),
                     ("aspect", lambda: analysis.aspect(h, cell)),
                     ("exposure (16 dirs)", lambda: analysis.exposure(h, cell, 16)),
                     ("exposure (16, ≤ 50 m)", lambda: analysis.exposure(h, cell, 16, 50.0))):
        times[name] = median_time(fn, repeats)
        print(f"   {name:22s} {times[name]:7.3f} s")
    flat = np.zeros((n, n), np.float32)
    t_flat = median_time(lambda: analysis.flow_accumulation(flat, 1.0), 1)
    print(f"   {'flow on a flat map':22s} {t_flat:7.3f} s  (every cell routed over the flat)")
    drained = float(area.ravel()[rcv == np.arange(rcv.size)].sum())
    print(f"   ({sinks} sinks; their areas sum to {drained:.0f} m² of {n * n} m²)")
    worst = max(times["flow_accumulation"], t_flat)
    print(f"   target flow accumulation ≤ {FLOW_TARGET_S:.0f} s at {n}²: "
          f"{'met' if worst <= FLOW_TARGET_S else 'MISSED'} ({worst:.2f} s)")


def bench_convergence(n, starts=(100, 200, 400), extra=100):
    print(f"3. what accuracy costs at {n}²: RMS change from N to N+{extra} hydraulic steps "
          "(defaults, thermal off)")
    hm = terrain(n)
    p = erosion.ErosionParams(thermal_iterations=0)
    results = {}
    for k in sorted({s for s in starts} | {s + extra for s in starts}):
        t = time.perf_counter()
        results[k] = (erosion.erode(hm, dataclasses.replace(p, iterations=k)).heightmap.heights
                      .astype(np.float64), time.perf_counter() - t)
    h0 = hm.heights.astype(np.float64)
    for s in starts:
        a, _ = results[s]
        b, tb = results[s + extra]
        rms = float(np.sqrt(np.mean((b - a) ** 2)))
        total = float(np.sqrt(np.mean((b - h0) ** 2)))
        print(f"   N = {s:4d}: RMS(h[N+{extra}] − h[N]) = {rms:.4f} m   "
              f"(RMS change from the input {total:.4f} m; {s + extra} steps take {tb:.2f} s)")


def bench_picture(starts=(100, 200, 400), extra=100):
    """The picture, not only the heights: the Alpine valley preset's layers, lit, top-down
    (``terrain_model.preview.reference_render``, 8-bit sRGB) after N and N + 100 steps."""
    from rtc_terrain.terrain_model import preview, reference, terrain
    from rtc_terrain.terrain_model.scene_io import load_scene

    scene = load_scene(pathlib.Path(__file__).resolve().parents[1] / "scenes" / "alpine_valley.toml")
    print(f"4. what accuracy costs in the picture: Alpine valley ({scene.terrain.generator.width}², "
          f"its erosion settings), RMSE of the reference's lit top-down render from N to "
          f"N+{extra} hydraulic steps (8-bit sRGB, 0..1)")
    base = scene.terrain.erosion
    images = {}
    for k in sorted({s for s in starts} | {s + extra for s in starts}):
        scene.terrain.erosion = dataclasses.replace(base, iterations=k)
        hm = terrain.load_terrain(scene)
        plan = terrain.plan_for(scene, hm)
        pts, nrm = reference.grid_points_normals(hm.heights, *hm.cell_xy_m)
        images[k] = preview.reference_render(plan, pts, nrm, terrain.lighting_for(scene),
                                             fields=terrain.fields_for(plan, hm)) / 255.0
    for s in starts:
        rmse = float(np.sqrt(np.mean((images[s + extra] - images[s]) ** 2)))
        changed = float(np.mean(np.abs(images[s + extra] - images[s]).max(axis=-1) > 8 / 255))
        print(f"   N = {s:4d}: RMSE(picture[N+{extra}] − picture[N]) = {rmse:.4f}   "
              f"({changed:.1%} of the pixels change by more than 8 levels)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="257² and 513² only, 1 repeat")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    sizes = (257, 513) if args.quick else (257, 513, 1025)
    repeats = 1 if args.quick else 3
    bench_steps(sizes, repeats)
    bench_analysis(sizes[-1], repeats)
    bench_convergence(257 if args.quick else 513)
    bench_picture()


if __name__ == "__main__":
    main()
