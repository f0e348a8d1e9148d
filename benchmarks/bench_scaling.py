"""Scaling: import and node-build time and peak memory, as ratios to bare floors.

Terrain size (257², 1025², 2049², 4097² 16-bit RAW): ``bench_import.py``'s
variants, each in a fresh process per repeat, interleaved —

``floor``  ``np.fromfile`` + ``foreach_set`` of precomputed arrays (the least any
           importer writing this mesh through bpy can cost);
``rtc``    ``load_heightmap`` + ``build_terrain_object`` (what the add-on does);

plus ``material`` — the terrain material (``build_terrain_material``) of a
plan with 1 .. 32 layers, in a fresh process per repeat, against its own
floor ``node floor``: the same number of nodes and links made with bare
``nodes.new`` / ``links.new`` calls in one node tree (what any builder of
this graph through bpy pays), both measured side by side in one run. The
builder (re)builds each shared group (Turbulence n, Four Colour, Bump,
Resolve …) once per build, however many group nodes use it
(``datablocks.GroupRegistry``); ``group_builds`` in the JSON counts those
(re)builds and equals ``groups``. The layers are synthetic: a base and
children (every fourth a grandchild), each with four-colour noise (4
octaves), bump (4 octaves) and a height band with crossover noise.

Memory: ``peak+`` is the growth of the process's peak RSS during the timed
step (``/proc/self/clear_refs`` resets VmHWM just before it), ``maxrss`` the
whole process's peak.

    .venv/bin/python benchmarks/bench_scaling.py [--quick] [--sizes 257 1025] [--layers 1 8]
        [--json out.json]

``--sizes`` with no sizes skips the import part (``--layers`` likewise the
material part), e.g. only the node build for 1, 8 and 32 layers::

    .venv/bin/python benchmarks/bench_scaling.py --sizes --layers 1 8 32
"""

from __future__ import annotations

import argparse
import gc
import json
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import bench_import as BI  # noqa: E402
from _common import load_package, machine  # noqa: E402


def synthetic_root(n_layers: int):
    from rtc_terrain.terrain_model.layers import BumpParams, Conditions, Layer, NoiseParams

    def layer(i):
        g = (i * 37) % 200 / 255.0
        return Layer(
            name=f"L{i}", noise_seed=i,
            colours=[(0.2 + g / 2, 0.3, 0.2), (0.4, 0.3 + g / 3, 0.25), (0.5, 0.5, 0.4 + g / 4),
                     (0.3, 0.2, 0.1 + g / 5)],
            colour_noise=NoiseParams(0.1 + 0.01 * i, 0.8, 4, 0.5),
            bump=BumpParams(True, NoiseParams(0.3 + 0.02 * i, 0.6, 4, 0.5), 0.2),
            conditions=Conditions(use_min_height=True, min_height=float(i), crossover_height=2.0,
                                  use_crossover_noise=True,
                                  crossover_noise=NoiseParams(0.5, 1.0, 3, 0.5)))

    root = layer(0)
    root.conditions = Conditions()
    last = root
    for i in range(1, n_layers):
        child = layer(i)
        (last if i % 4 == 0 else root).children.append(child)
        last = child
    return root


def _created(material):
    """Nodes and links the builder wrote: the material's plus each distinct group's once."""
    seen, nodes, links = set(), 0, 0
    stack = [material.node_tree]
    while stack:
        tree = stack.pop()
        nodes += len(tree.nodes)
        links += len(tree.links)
        for n in tree.nodes:
            g = getattr(n, "node_tree", None)
            if n.bl_idname == "ShaderNodeGroup" and g is not None and g.name not in seen:
                seen.add(g.name)
                stack.append(g)
    return nodes, links, len(seen)


def run_material(variant: str, n_layers: int) -> dict:
    """One measurement in this (fresh) process: 'material' or 'node floor'."""
    import bpy

    load_package()
    from rtc_terrain.node_groups.datablocks import GroupRegistry
    from rtc_terrain.node_groups.material import build_terrain_material
    from rtc_terrain.terrain_model.plan import plan_scene

    bpy.ops.wm.read_factory_settings(use_empty=True)
    plan = plan_scene(synthetic_root(n_layers), 60.0, 500.0)
    # the counts the floor must match come from a throw-away build
    mat = build_terrain_material(plan, name="RTC count")
    nodes, links, groups = _created(mat)
    bpy.data.materials.remove(mat)
    for g in list(bpy.data.node_groups):
        bpy.data.node_groups.remove(g)
    gc.collect()
    rss0 = BI._status_kb("VmRSS")
    reset = BI._reset_peak()
    registry = GroupRegistry()
    c0, t0 = time.process_time(), time.perf_counter()
    if variant == "material":
        build_terrain_material(plan, name="RTC Terrain", groups=registry)
    elif variant == "node floor":
        m = bpy.data.materials.new("floor")
        tree = m.node_tree
        made = [tree.nodes.new("ShaderNodeMath") for _ in range(nodes)]
        for k in range(links):
            a, b = made[k % nodes], made[(k + 1) % nodes]
            tree.links.new(a.outputs[0], b.inputs[k % 2])
    else:
        raise ValueError(variant)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    hwm = BI._status_kb("VmHWM")
    return {"seconds": cpu, "wall_seconds": wall, "nodes": nodes, "links": links,
            "groups": groups, "group_builds": sum(registry.builds.values()),
            "peak_plus_mb": (hwm - rss0) / 1024.0 if reset else float("nan"),
            "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def _child(args: list) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *map(str, args)],
                         capture_output=True, text=True, check=False)
    for line in reversed(out.stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"{args} failed:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}")


def _med(rows, key):
    v = sorted(r[key] for r in rows)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sizes", type=int, nargs="*", help="terrain sizes (none: skip imports)")
    ap.add_argument("--layers", type=int, nargs="*", help="layer counts (none: skip materials)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=pathlib.Path)
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, *rest = args.child
        if kind == "import":
            variant, path, n = rest
            print(json.dumps(BI.run_variant(variant, path, int(n))))
        else:
            variant, n_layers = rest
            print(json.dumps(run_material(variant.replace("_", " "), int(n_layers))))
        return 0
    sizes = args.sizes if args.sizes is not None else (
        [257, 1025] if args.quick else [257, 1025, 2049, 4097])
    layer_counts = args.layers if args.layers is not None else (
        [1, 8] if args.quick else [1, 2, 4, 8, 16, 32])
    print(f"machine: {machine()}; median of {args.repeats} fresh processes per variant", flush=True)
    out = {"study": "scaling", "machine": machine(), "clock": "cpu", "repeats": args.repeats,
           "sizes": {}, "layers": {}}
    with tempfile.TemporaryDirectory(prefix="rtc_bench_scaling_") as tmp:
        for n in sizes:
            path = pathlib.Path(tmp) / f"terrain_{n}.r16"
            BI.write_r16(path, n)
            res = {v: [] for v in ("floor", "rtc")}
            for _ in range(args.repeats):
                for v in res:
                    res[v].append(_child(["import", v, path, n]))
            path.unlink()
            row = {v: {"seconds": _med(rs, "cpu_seconds"), "wall_seconds": _med(rs, "seconds"),
                       "peak_plus_mb": _med(rs, "peak_plus_mb"),
                       "maxrss_mb": _med(rs, "maxrss_mb"), "times": [r["cpu_seconds"] for r in rs]}
                   for v, rs in res.items()}
            row["time_ratio"] = row["rtc"]["seconds"] / row["floor"]["seconds"]
            row["peak_ratio"] = row["rtc"]["peak_plus_mb"] / max(row["floor"]["peak_plus_mb"], 1e-9)
            out["sizes"][str(n)] = row
            print(f"{n}²: floor {row['floor']['seconds']:.3f} s, rtc {row['rtc']['seconds']:.3f} s "
                  f"(×{row['time_ratio']:.2f}); peak+ {row['floor']['peak_plus_mb']:.0f} / "
                  f"{row['rtc']['peak_plus_mb']:.0f} MB (×{row['peak_ratio']:.2f})", flush=True)
            if args.json:
                args.json.parent.mkdir(parents=True, exist_ok=True)
                args.json.write_text(json.dumps(out, indent=1))
    for n_layers in layer_counts:
        res = {v: [] for v in ("node_floor", "material")}
        for _ in range(args.repeats):
            for v in res:
                res[v].append(_child(["material", v, n_layers]))
        row = {v: {"seconds": _med(rs, "seconds"), "wall_seconds": _med(rs, "wall_seconds"),
                   "peak_plus_mb": _med(rs, "peak_plus_mb"), "maxrss_mb": _med(rs, "maxrss_mb"),
                   "times": [r["seconds"] for r in rs]} for v, rs in res.items()}
        first = res["material"][0]
        row.update({"nodes": first["nodes"], "links": first["links"], "groups": first["groups"],
                    "group_builds": first["group_builds"],
                    "time_ratio": row["material"]["seconds"] / row["node_floor"]["seconds"]})
        out["layers"][str(n_layers)] = row
        print(f"{n_layers} layers ({first['nodes']} nodes, {first['links']} links, "
              f"{first['groups']} groups, {first['group_builds']} group builds): "
              f"material {row['material']['seconds'] * 1e3:.1f} ms, "
              f"node floor {row['node_floor']['seconds'] * 1e3:.1f} ms (×{row['time_ratio']:.2f}); "
              f"peak+ {row['material']['peak_plus_mb']:.1f} MB", flush=True)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
