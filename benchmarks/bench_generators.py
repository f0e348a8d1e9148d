"""Time each generator: ``python benchmarks/bench_generators.py [size ...]``.

Prints seconds and million samples a second per kind (default size 1025²,
6 octaves, the other parameters at their defaults). Also times ``snoise3``
over the same number of points, for comparison with the grid evaluator the
generators use.
"""

from __future__ import annotations

import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _load():
    from _common import load_package

    load_package()
    from rtc_terrain.terrain_model import generators, noise
    return generators, noise


def main(argv):
    import numpy as np

    G, noise = _load()
    sizes = [int(a) for a in argv] or [1025]
    for n in sizes:
        print(f"{n}x{n} ({n * n / 1e6:.2f} M samples)")
        for kind in G.KINDS:
            best = float("inf")
            for _ in range(2):
                t = time.perf_counter()
                G.generate(kind, n, n, 1)
                best = min(best, time.perf_counter() - t)
            print(f"  {kind:22s} {best:7.3f} s  {n * n / best / 1e6:6.2f} M samples/s")
        pts = np.random.default_rng(0).random((n * n, 3), dtype=np.float32) * 100
        t = time.perf_counter()
        noise.snoise3(pts)
        dt = time.perf_counter() - t
        print(f"  {'snoise3, 1 octave':22s} {dt:7.3f} s  (point-wise, for comparison)")


if __name__ == "__main__":
    main(sys.argv[1:])
