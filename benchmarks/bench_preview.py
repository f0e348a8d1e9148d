"""Live coverage preview (spec §4.5): update time when a condition changes.

Builds a terrain object of N² vertices (default 1025²) from a generated
heightmap, loads the default scene (Rock › Lichen, Snow with crossover
noise), switches the preview on and then changes one condition at a time
through the property (so the ``update=`` callback does the work, exactly as
dragging a slider in the sidebar does). Reported:

* cold: switching the preview on (points/normals/slopes from the mesh, the
  crossover turbulence, the first mask, the colour attribute);
* warm condition change, split into the mask (smoothsteps and products;
  noise and ancestors' masks cached) and the colour write (``foreach_set``);
* a change of the selected layer.

Target: a warm update ≤ 100 ms at 1025².

Run: .venv/bin/python benchmarks/bench_preview.py [--size 1025] [--repeats 15]
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time


sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

pkg = load_package()

import bpy  # noqa: E402

from rtc_terrain.node_groups.mesh import build_terrain_object  # noqa: E402
from rtc_terrain.rtc_addon import convert, preview_overlay  # noqa: E402
from rtc_terrain.terrain_model import scene_io  # noqa: E402
from rtc_terrain.terrain_model.generators import generate  # noqa: E402


def _ms(values):
    return f"median {statistics.median(values) * 1e3:6.1f} ms, max {max(values) * 1e3:6.1f} ms"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1025)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args(argv)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    pkg.register()
    try:
        ctx = bpy.context
        props = ctx.scene.rtc
        convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "default.toml"), props)
        t = time.perf_counter()
        hm = generate("ridged_multi_perlin", args.size, args.size, 5, relief_m=45.0,
                      cell_size_m=2.0, feature_size_m=160.0 * args.size / 129, octaves=6)
        obj = build_terrain_object(hm, name="RTC Terrain", subdivision_viewport=0,
                                   subdivision_render=0)
        props.terrain_object = obj
        print(f"# {machine()}")
        print(f"terrain {args.size}² ({args.size ** 2} vertices) generated and built in "
              f"{time.perf_counter() - t:.2f} s")

        names = [item.name for item in props.layers]
        rock = names.index("Rock")
        lichen = names.index("Lichen")
        snow = names.index("Snow")

        props.active_layer_index = snow
        t = time.perf_counter()
        bpy.ops.rtc.toggle_coverage_preview()
        cold = time.perf_counter() - t
        assert obj.data.color_attributes.get(preview_overlay.ATTRIBUTE) is not None
        print(f"preview on (cold: cache, crossover noise, first mask): {cold * 1e3:.0f} ms")

        # The first selection of each other layer: its crossover noise is new (computed on
        # its crossover bands only, preview_overlay._crossover_where_needed)
        first = []
        for i, name in enumerate(names):
            if i == snow:
                continue
            t = time.perf_counter()
            props.active_layer_index = i
            first.append(time.perf_counter() - t)
        print(f"first selection of a layer ({len(first)} layers): {_ms(first)}")
        props.active_layer_index = snow

        # Warm: a condition of the selected layer changes (Snow: min height with crossover noise)
        cond = props.layers[snow].conditions
        base = cond.min_height
        full = []
        for k in range(args.repeats):
            t = time.perf_counter()
            cond.min_height = base + 0.01 * (k + 1)        # update= callback refreshes the preview
            full.append(time.perf_counter() - t)
        print(f"condition change, Snow (min height, crossover noise): {_ms(full)}")

        # Split the work of one update
        mask_t, write_t = [], []
        entry = preview_overlay._terrain_cache(obj)
        for k in range(args.repeats):
            cond.max_slope = 40.0 + 0.1 * k
            entry["masks"].clear()
            entry["terms"].clear()
            t = time.perf_counter()
            eff = preview_overlay.effective_mask(ctx, entry)
            t1 = time.perf_counter()
            preview_overlay.write_colours(obj, eff, entry)
            t2 = time.perf_counter()
            mask_t.append(t1 - t)
            write_t.append(t2 - t1)
        print(f"  of which mask (all masks recomputed): {_ms(mask_t)}")
        print(f"  of which colour write (foreach_set):  {_ms(write_t)}")

        # A child layer: Lichen under Rock (ancestor mask cached)
        props.active_layer_index = lichen
        cond = props.layers[lichen].conditions
        child = []
        for k in range(args.repeats):
            t = time.perf_counter()
            cond.max_height = 0.30 + 0.005 * k
            child.append(time.perf_counter() - t)
        print(f"condition change, Lichen (child of Rock): {_ms(child)}")

        sel = []
        for k in range(args.repeats):
            t = time.perf_counter()
            props.active_layer_index = rock if k % 2 else snow
            sel.append(time.perf_counter() - t)
        print(f"selection change (masks cached): {_ms(sel)}")

        verdict = "meets" if statistics.median(full) <= 0.1 else "MISSES"
        print(f"target ≤ 100 ms per condition change: {verdict} it "
              f"(median {statistics.median(full) * 1e3:.1f} ms)")
        verdict = "meets" if max(first) <= 0.15 else "MISSES"
        print(f"target ≤ 150 ms for the first selection of a layer: {verdict} it "
              f"(max {max(first) * 1e3:.1f} ms)")
        bpy.ops.rtc.toggle_coverage_preview()
        assert obj.data.color_attributes.get(preview_overlay.ATTRIBUTE) is None
    finally:
        pkg.unregister()


if __name__ == "__main__":
    main()
