"""Terrain import: RTC's mesh build against the bare floor (not a test).

    /opt/rtc-venv/bin/python benchmarks/bench_import.py [--sizes 1025 4097] [--repeats 3]
                                                        [--no-methods]

For each size it writes a 16-bit RAW heightmap (``.r16``, little-endian,
smooth numpy terrain) into a temporary folder, then runs every variant in a
fresh subprocess per repeat (so no variant inherits another's caches or heap)
and prints the medians side by side:

``floor``
    ``np.fromfile`` of the ``.r16`` plus ``foreach_set`` of the very arrays
    RTC writes (positions, corner vertices, face offsets, edges, corner
    edges, UVs — precomputed before the clock starts) into a fresh mesh.
    The least any importer that writes this mesh through bpy can cost.
``rtc``
    ``load_heightmap`` (format detection, checks, no-data scan, scaling) +
    ``build_terrain_object(method="vertices")`` (numpy arrays, mesh, UVs,
    object, Subdivision modifier) — what the add-on does.
``vertices+eval`` / ``displace+eval``
    the two mesh methods compared on equal terms: ``load_heightmap`` +
    ``build_terrain_object(method=…)`` + the depsgraph evaluation that gives
    the final geometry (for "displace" that is where the geometry-nodes Grid
    is made and displaced from the float image), subdivision off so only the
    grid counts. A render evaluates its own depsgraph again, so "displace"
    pays its evaluation once more per render; "vertices" only copies.

Columns: median seconds, ratio to the floor, and memory: ``peak+`` is the
growth of the process's peak RSS during the timed step (VmHWM reset through
``/proc/self/clear_refs`` just before it, so the floor's precomputed arrays,
already resident, do not count against it), ``maxrss`` the whole process's
peak (``resource.getrusage``).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _load_package():
    from _common import load_package

    load_package()


# ---------------------------------------------------------------------------
# memory helpers (Linux)
# ---------------------------------------------------------------------------

def _status_kb(field: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return -1


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


# ---------------------------------------------------------------------------
# the heightmap file
# ---------------------------------------------------------------------------

def write_r16(path: pathlib.Path, n: int, seed: int = 7) -> None:
    """A smooth-ish n×n terrain as little-endian uint16 (sum of a few sine waves + noise)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, n, dtype=np.float32)
    z = np.zeros((n, n), np.float32)
    for _ in range(6):
        fx, fy = rng.uniform(1, 12, 2)
        px, py = rng.uniform(0, 6.3, 2)
        z += (np.sin(fx * 6.283 * x + px)[None, :] * np.cos(fy * 6.283 * x + py)[:, None]
              / max(fx, fy)).astype(np.float32)
    z += rng.normal(0, 0.002, (n, n)).astype(np.float32)
    z -= z.min()
    z *= np.float32(65535.0 / z.max())
    np.round(z).astype("<u2").tofile(path)


# ---------------------------------------------------------------------------
# one variant in this (fresh) process
# ---------------------------------------------------------------------------

def run_variant(variant: str, path: str, n: int) -> dict:
    import resource

    import numpy as np

    import bpy

    _load_package()
    from rtc_terrain.node_groups import mesh as M
    from rtc_terrain.terrain_model.heightmap_io import load_heightmap

    bpy.ops.wm.read_factory_settings(use_empty=True)
    prepared = None
    if variant == "floor":
        codes = np.fromfile(path, dtype="<u2").reshape(n, n)
        prepared = M.grid_arrays(codes.astype(np.float32) / np.float32(256.0), 1.0)
        del codes
    import gc

    gc.collect()
    rss0 = _status_kb("VmRSS")
    reset = _reset_peak()
    c0 = time.process_time()
    t0 = time.perf_counter()
    if variant == "floor":
        heights = np.fromfile(path, dtype="<u2").reshape(n, n)
        me = bpy.data.meshes.new("floor")
        M.write_grid_mesh(me, heights, 1.0, arrays=prepared)
        count = len(me.vertices)
    elif variant == "rtc":
        hm = load_heightmap(path)
        obj = M.build_terrain_object(hm)
        count = len(obj.data.vertices)
    elif variant in ("vertices+eval", "displace+eval"):
        hm = load_heightmap(path)
        obj = M.build_terrain_object(hm, method=variant.split("+")[0], subdivision_viewport=0,
                                     subdivision_render=0)
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        count = len(obj.evaluated_get(dg).data.vertices)
    else:
        raise ValueError(variant)
    seconds = time.perf_counter() - t0
    cpu_seconds = time.process_time() - c0
    hwm = _status_kb("VmHWM")
    if count != n * n:
        raise RuntimeError(f"{variant}: {count} vertices, expected {n * n}")
    return {
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "peak_plus_mb": (hwm - rss0) / 1024.0 if reset else float("nan"),
        "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


# ---------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------

def _child(variant: str, path: pathlib.Path, n: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", variant, str(path), str(n)],
                         capture_output=True, text=True, check=False)
    for line in reversed(out.stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"{variant} {n}² failed:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1025, 4097])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-methods", action="store_true",
                    help="skip the vertices+eval / displace+eval comparison")
    ap.add_argument("--child", nargs=3, metavar=("VARIANT", "PATH", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        variant, path, n = args.child
        print(json.dumps(run_variant(variant, path, int(n))))
        return 0

    variants = ["floor", "rtc"] + ([] if args.no_methods else ["vertices+eval", "displace+eval"])
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"median of {args.repeats} fresh processes per variant")
    with tempfile.TemporaryDirectory(prefix="rtc_bench_import_") as tmp:
        for n in args.sizes:
            path = pathlib.Path(tmp) / f"terrain_{n}.r16"
            write_r16(path, n)
            results = {v: [] for v in variants}
            for _ in range(args.repeats):           # interleaved: drifting load hits all alike
                for v in variants:
                    results[v].append(_child(v, path, n))
            floor = statistics.median(r["seconds"] for r in results["floor"])
            print(f"\n{n}×{n} 16-bit RAW ({n * n / 1e6:.1f} M vertices, "
                  f"{(n - 1) ** 2 / 1e6:.1f} M quads)")
            print(f"  {'variant':<14} {'median s':>9} {'min s':>7} {'× floor':>8} "
                  f"{'peak+ MB':>9} {'maxrss MB':>10}")
            for v in variants:
                rs = results[v]
                med = statistics.median(r["seconds"] for r in rs)
                print(f"  {v:<14} {med:9.3f} {min(r['seconds'] for r in rs):7.3f} "
                      f"{med / floor:8.2f} "
                      f"{statistics.median(r['peak_plus_mb'] for r in rs):9.0f} "
                      f"{statistics.median(r['maxrss_mb'] for r in rs):10.0f}")
            path.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
