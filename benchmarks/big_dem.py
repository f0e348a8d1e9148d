"""A big synthetic DEM and a scene for it: ``python benchmarks/big_dem.py N DIR [--relief M]``.

Writes ``DIR/big_N.r16`` (N×N 16-bit little-endian, 1 m cells) and
``DIR/big_N.toml`` (the default scene's layers on it, the camera 0.4·N m south
of the centre, 80 m up, looking north-north-east; 320×180). The heights: a sum of smooth value-noise
octaves (bilinear zoom of seeded random grids, periods N/2 … 32 samples) with
``--relief`` metres between the lowest and the highest sample. Built block by
block, so 16385² needs about 1.5 GB, not several copies of the map.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _octave(n: int, period: int, rows: slice, rng) -> np.ndarray:
    g = n // period + 2
    grid = rng.standard_normal((g, g)).astype(np.float32)
    r = np.arange(rows.start, rows.stop, dtype=np.float64) / period
    c = np.arange(n, dtype=np.float64) / period
    r0, c0 = np.floor(r).astype(int), np.floor(c).astype(int)
    fr, fc = (r - r0).astype(np.float32)[:, None], (c - c0).astype(np.float32)[None, :]
    fr, fc = fr * fr * (3 - 2 * fr), fc * fc * (3 - 2 * fc)
    a, b = grid[r0][:, c0], grid[r0][:, c0 + 1]
    cc, d = grid[r0 + 1][:, c0], grid[r0 + 1][:, c0 + 1]
    return (a + (b - a) * fc) * (1 - fr) + (cc + (d - cc) * fc) * fr


def heights(n: int, seed: int = 7, block: int = 1024) -> np.ndarray:
    """float32 (n, n) unit-free heights (not normalised)."""
    out = np.empty((n, n), np.float32)
    periods = []
    p = n // 2
    while p >= 32:
        periods.append(p)
        p //= 2
    for r in range(0, n, block):
        rows = slice(r, min(n, r + block))
        acc = np.zeros((rows.stop - rows.start, n), np.float32)
        for k, period in enumerate(periods):
            rng = np.random.default_rng(seed * 1000 + k)       # the same grid for every block
            acc += _octave(n, period, rows, rng) * np.float32(0.55 ** k)
        out[rows] = acc
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int)
    ap.add_argument("dir", type=pathlib.Path)
    ap.add_argument("--relief", type=float, default=None,
                    help="metres (default N/4, at most 4000)")
    a = ap.parse_args(argv)
    a.dir.mkdir(parents=True, exist_ok=True)
    if a.relief is None:
        a.relief = min(4000.0, a.n / 4)
    h = heights(a.n)
    lo, hi = float(h.min()), float(h.max())
    codes = np.empty(h.shape, "<u2")
    for r in range(0, a.n, 1024):
        codes[r:r + 1024] = np.round((h[r:r + 1024] - lo) / (hi - lo) * 65535)
    del h
    raw = a.dir / f"big_{a.n}.r16"
    codes.tofile(raw)
    default = (ROOT / "scenes" / "default.toml").read_text(encoding="utf-8")
    layers = default[default.index("[[layers]]"):]
    scene = f"""schema_version = 1
name = "big {a.n}"

[terrain]
path = "{raw.name}"
cell_size_m = 1.0
elevation_range_m = [0.0, {a.relief}]
subdivision_viewport = 0
subdivision_render = 2

[camera]
x_m = 0.0
y_m = {-0.4 * a.n:.1f}
height_above_terrain_m = 80.0
heading_deg = 20.0
pitch_deg = -10.0
fov_deg = 60.0

[sun]
azimuth_deg = 115.0
elevation_deg = 30.0
strength = 4.5

[image]
width = 320
height = 180
samples = 4
denoise = false

{layers}"""
    (a.dir / f"big_{a.n}.toml").write_text(scene, encoding="utf-8")
    print(raw, a.dir / f"big_{a.n}.toml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
