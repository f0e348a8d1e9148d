"""Model-core benchmark (issue: model core). Prints ratios measured side by side.

1. Loading a 4097² 16-bit RAW vs the floor ``np.fromfile`` + one vectorised scale.
2. Reference noise throughput (evaluations/s).
3. The Ruapehu preset's full evaluation (masks, colours, bump, lighting) on 1025².
4. One layer's coverage-mask update on 1025²: cold (crossover noise evaluated)
   and warm (a condition changed, noise cached), as the live preview does.

Run: .venv/bin/python benchmarks/bench_model.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine, median_time  # noqa: E402

load_package()
from rtc_terrain.terrain_model import noise, reference, scene_io, terrain  # noqa: E402
from rtc_terrain.terrain_model.preview import CoverageCache  # noqa: E402


def resample(heights: np.ndarray, size: int) -> np.ndarray:
    """Bilinear resampling of a map to size × size (same extent)."""
    rows, cols = heights.shape
    r = np.linspace(0, rows - 1, size)
    c = np.linspace(0, cols - 1, size)
    r0 = np.minimum(r.astype(int), rows - 2)
    c0 = np.minimum(c.astype(int), cols - 2)
    tr = (r - r0)[:, None]
    tc = (c - c0)[None, :]
    h = heights.astype(np.float64)
    top = h[np.ix_(r0, c0)] * (1 - tc) + h[np.ix_(r0, c0 + 1)] * tc
    bot = h[np.ix_(r0 + 1, c0)] * (1 - tc) + h[np.ix_(r0 + 1, c0 + 1)] * tc
    return (top * (1 - tr) + bot * tr).astype(np.float32)


def bench_load(size: int, repeats: int):
    from rtc_terrain.terrain_model.heightmap_io import load_heightmap

    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / f"map{size}.r16"
        rng = np.random.default_rng(1)
        rng.integers(0, 65535, size * size, dtype=np.uint16).astype("<u2").tofile(path)

        def floor():
            v = np.fromfile(path, dtype="<u2")
            return (v.astype(np.float32) * np.float32(1 / 256)).reshape(size, size)

        def ours():
            return load_heightmap(path, format="raw16")

        floor()
        ours()
        t_floor = median_time(floor, repeats)
        t_ours = median_time(ours, repeats)
    print(f"load {size}² raw16: ours {t_ours * 1e3:8.1f} ms | floor np.fromfile+scale "
          f"{t_floor * 1e3:8.1f} ms | ratio {t_ours / t_floor:5.2f}× (target ≤ 2×)")


def bench_noise(repeats: int):
    p = np.random.default_rng(0).uniform(-500, 500, (1 << 20, 3)).astype(np.float32)
    noise.snoise3(p[:100000])
    t = median_time(lambda: noise.snoise3(p), repeats)
    print(f"snoise3: {p.shape[0] / t / 1e6:6.2f} M evaluations/s (1 M points, {t * 1e3:.0f} ms)")
    return p.shape[0] / t


def ruapehu_grid(size: int):
    scene = scene_io.load_scene(ROOT / "scenes" / "ruapehu.toml")
    hm = terrain.load_terrain(scene)
    rows, cols = hm.heights.shape
    big = resample(hm.heights, size)
    cell = hm.cell_size_m * (max(rows, cols) - 1) / (size - 1)
    pts, nrm = reference.grid_points_normals(big, cell)
    plan = terrain.plan_scene(scene.root, float(big.max() - big.min()),
                              float(np.abs(pts).max()))
    return scene, plan, pts, nrm


def bench_ruapehu(size: int, repeats: int):
    scene, plan, pts, nrm = ruapehu_grid(size)
    light = terrain.lighting_for(scene)
    t_full = median_time(lambda: reference.evaluate(plan, pts, nrm, light), max(1, repeats - 2))
    t_vis = median_time(lambda: reference.evaluate(plan, pts, nrm, light, only_visible=True), repeats)
    print(f"Ruapehu full evaluation on {size}²: {t_vis:6.2f} s (only visible layers, "
          f"as Cycles skips zero-weight closures) | {t_full:6.2f} s every layer everywhere "
          f"(target < 15 s)")


def bench_mask_update(size: int, repeats: int):
    scene, plan, pts, nrm = ruapehu_grid(size)
    snow = len(plan.layers) - 1
    cold = median_time(lambda: CoverageCache(pts, nrm).effective_mask(plan, snow), repeats)
    cache = CoverageCache(pts, nrm)
    cache.effective_mask(plan, snow)
    # a user drags the snow line: the plan changes, the crossover noise does not
    layer = scene.root.children[-1]
    plans = []
    for v in (15.0, 16.0, 17.0, 18.0, 19.0):
        changed = dataclasses.replace(layer.conditions, min_height=v)
        root = scene.root.copy()
        root.children[-1].conditions = changed
        plans.append(terrain.plan_scene(root, plan.height_range_m, plan.max_coordinate_m))
    times = []
    for p in plans:
        t = time.perf_counter()
        cache.effective_mask(p, snow)
        times.append(time.perf_counter() - t)
    warm = float(np.median(times))
    print(f"mask update on {size}² (snow layer): warm {warm * 1e3:6.1f} ms (condition changed) | "
          f"cold {cold * 1e3:6.1f} ms (crossover noise evaluated) (target ≤ 150 ms)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    repeats = 3
    bench_load(1025 if args.quick else 4097, repeats)
    bench_noise(repeats)
    bench_mask_update(257 if args.quick else 1025, repeats)
    bench_ruapehu(257 if args.quick else 1025, repeats)


if __name__ == "__main__":
    main()
