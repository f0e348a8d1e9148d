"""Tests of terrain_model.generators (Terragen Classic's generators, numpy)."""

from __future__ import annotations

import ast
import functools

import numpy as np
import pytest

from rtc_terrain.terrain_model import generators as G
from rtc_terrain.terrain_model.errors import RTCError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.noise import snoise3
from rtc_terrain.terrain_model.scene import GENERATOR_KINDS, GeneratorSpec

KINDS = G.KINDS
#: The pure noise kinds (fBm-like fields that only depend on position and seed).
NOISE_KINDS = tuple(k for k in KINDS if k not in ("subdivide_displace", "stratovolcano"))
#: Kinds whose shape is set by their seed (the stratovolcano's cone is not).
SEEDED_SHAPE_KINDS = tuple(k for k in KINDS if k != "stratovolcano")


def gen(kind, w=65, h=65, seed=1, **kw):
    return G.generate(kind, w, h, seed, **kw)


def _lap(h):
    h = h.astype(np.float64)
    return h[1:-1, :-2] + h[1:-1, 2:] + h[:-2, 1:-1] + h[2:, 1:-1] - 4.0 * h[1:-1, 1:-1]


def _maxima_share(h):
    c = h[1:-1, 1:-1]
    m = (c > h[1:-1, :-2]) & (c > h[1:-1, 2:]) & (c > h[:-2, 1:-1]) & (c > h[2:, 1:-1])
    return float(m.mean())


def _heterogeneity(h, q=0.2):
    """mean |laplacian| on the highest q share of samples / on the lowest q."""
    lap = np.abs(_lap(h))
    c = h[1:-1, 1:-1]
    return float(lap[c >= np.quantile(c, 1 - q)].mean() / lap[c <= np.quantile(c, q)].mean())


# --------------------------------------------------------------------------
# API shape
# --------------------------------------------------------------------------

def test_kinds_match_scene():
    assert G.KINDS == GENERATOR_KINDS
    assert set(G.GENERATOR_PARAMS) == set(KINDS)


def test_param_table_is_consistent():
    for kind, table in G.GENERATOR_PARAMS.items():
        for name, entry in table.items():
            assert len(entry) == 4, (kind, name)
            default, lo, hi, doc = entry
            assert lo <= default <= hi, (kind, name)
            assert type(default) is type(lo) is type(hi), (kind, name)
            assert isinstance(doc, str) and doc, (kind, name)
        # The defaults are accepted explicitly.
        gen(kind, 9, 9, **G.param_defaults(kind))
    assert set(G.GENERATOR_PARAMS["perlin"]) == {"feature_size_m", "octaves", "roughness",
                                                 "lacunarity"}
    assert "sharpness" in G.GENERATOR_PARAMS["ridged_perlin"]
    assert "offset" in G.GENERATOR_PARAMS["multi_perlin"]
    assert {"offset", "gain"} <= set(G.GENERATOR_PARAMS["ridged_multi_perlin"])
    assert {"radius_m", "concavity", "crater_radius", "crater_depth", "gullies", "gully_depth",
            "irregularity", "flank_noise"} <= set(G.GENERATOR_PARAMS["stratovolcano"])
    assert G.GENERATOR_PARAMS["perlin"]["octaves"][0] == 6
    assert G.GENERATOR_PARAMS["subdivide_displace"]["roughness"][0] == 0.5
    assert G.GENERATOR_PARAMS["ridged_multi_perlin"]["gain"][0] == 2.0


@pytest.mark.parametrize("kind", KINDS)
def test_output_is_a_proper_heightmap(kind):
    hm = gen(kind, 37, 91, seed=5, relief_m=123.0, cell_size_m=2.5)
    assert isinstance(hm, Heightmap)
    assert hm.heights.dtype == np.float32
    assert hm.heights.flags.c_contiguous
    assert hm.heights.shape == (91, 37)
    assert (hm.width, hm.height) == (37, 91)
    assert hm.cell_size_m == 2.5
    assert hm.format == "generated"
    assert hm.nodata_mask is None
    for part in (kind, "37x91", "seed 5"):
        assert part in hm.source
    for name in G.GENERATOR_PARAMS[kind]:
        assert name in hm.source


def test_generators_do_not_import_bpy():
    tree = ast.parse(open(G.__file__, encoding="utf-8").read())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    assert names <= {"__future__", "math", "numbers", "numpy"}, names


# --------------------------------------------------------------------------
# Determinism
# --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_is_bit_identical(kind):
    a = gen(kind, 50, 41, seed=42).heights
    b = gen(kind, 50, 41, seed=42).heights
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("kind", SEEDED_SHAPE_KINDS)
def test_different_seed_differs(kind):
    a = gen(kind, 50, 41, seed=1).heights
    b = gen(kind, 50, 41, seed=2).heights
    assert not np.array_equal(a, b)
    # Not just slightly: the maps are essentially uncorrelated.
    r = np.corrcoef(a.ravel(), b.ravel())[0, 1]
    assert abs(r) < 0.9


@pytest.mark.parametrize("kind", KINDS)
def test_params_change_output(kind):
    a = gen(kind, 33, 33).heights
    b = gen(kind, 33, 33, roughness=0.8).heights
    assert not np.array_equal(a, b)


def test_known_values_pin_the_algorithm():
    """Guards against accidental changes of the noise, hashing or draw order."""
    hm = G.generate("perlin", 5, 4, 7, relief_m=1.0, feature_size_m=8.0, octaves=2)
    assert hm.heights.min() == 0.0 and hm.heights.max() == 1.0
    # Raw field equals a direct evaluation with snoise3 at world positions.
    p = G._resolve_params("perlin", {"feature_size_m": 8.0, "octaves": 2})
    raw, _, _ = G._noise_field("perlin", 5, 4, 7, p, 1.0)
    expect = np.zeros((4, 5), np.float64)
    xw = np.arange(5, dtype=np.float64)
    yw = np.arange(4, dtype=np.float64)
    for i in range(2):
        ox, oy, oz = G._octave_offsets(7, i)
        f = 2.0 ** i / 8.0
        xs = (xw * f + ox).astype(np.float32)
        ys = (yw * f + oy).astype(np.float32)
        pts = np.stack(np.broadcast_arrays(xs[None, :], ys[:, None], np.float32(oz)), -1)
        expect += 0.5 ** i * snoise3(pts).astype(np.float64)
    np.testing.assert_array_equal(raw, expect.astype(np.float32))


# Heights at (row, col) = (0, 3), (11, 17), (29, 39) of a 40x30 map, seed 7,
# relief 100 m, as float32 bit patterns (float.hex). Any change of the noise,
# the hashing, the seed offsets, the RNG draw order or the formulas shows here.
PINNED = {
    "subdivide_displace": ({}, ["0x1.0a5afa0000000p+6", "0x1.72c4ca0000000p+5",
                                "0x1.3b24aa0000000p+6"]),
    "perlin": ({"feature_size_m": 16.0}, ["0x1.478f520000000p+6", "0x1.c628260000000p+5",
                                          "0x1.237c1e0000000p+6"]),
    "ridged_perlin": ({"feature_size_m": 16.0, "sharpness": 2.5},
                      ["0x1.47d0460000000p+3", "0x1.391ea80000000p+6", "0x1.44842e0000000p+6"]),
    "multi_perlin": ({"feature_size_m": 16.0}, ["0x1.0696420000000p+6", "0x1.62e4880000000p+5",
                                                "0x1.f1c9e40000000p+5"]),
    "ridged_multi_perlin": ({"feature_size_m": 16.0},
                            ["0x1.29eada0000000p+4", "0x1.4eb7b80000000p+6",
                             "0x1.49c3180000000p+6"]),
    "stratovolcano": ({}, ["0x1.7f48380000000p+1", "0x1.aebaca0000000p+5",
                           "0x1.a06bae0000000p+0"]),
}


@pytest.mark.parametrize("kind", KINDS)
def test_pinned_values(kind):
    params, expect = PINNED[kind]
    h = G.generate(kind, 40, 30, 7, relief_m=100.0, **params).heights
    got = [float(v).hex() for v in h[[0, 11, 29], [3, 17, 39]]]
    assert got == expect


def test_pow01_is_accurate():
    x = np.concatenate([np.linspace(0.0, 1.0, 2001), [1e-300, 5e-324, 1e-10]])
    for s in (0.25, 0.5, 1.0, 1.5, 2.0, 2.37, 7.99, 8.0):
        got = G._pow01(x, s)
        want = x ** s
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)
    assert G._pow01(np.array([0.0]), 0.3)[0] == 0.0


# --------------------------------------------------------------------------
# Range
# --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("relief", [60.0, 1.0, 0.1, 8848.0])
def test_range_is_zero_to_relief_exactly(kind, relief):
    h = gen(kind, 40, 30, seed=3, relief_m=relief).heights
    assert np.all(np.isfinite(h))
    assert h.min() == 0.0
    assert h.max() == np.float32(relief)


@pytest.mark.parametrize("kind", KINDS)
def test_zero_relief_gives_zeros(kind):
    h = gen(kind, 20, 20, relief_m=0.0).heights
    assert h.dtype == np.float32 and not np.any(h)


def test_constant_raw_output_gives_flat_zeros():
    # offset 0, roughness 0: the second factor of the product is 0 everywhere.
    h = gen("multi_perlin", 20, 20, offset=0.0, roughness=0.0, octaves=3).heights
    assert np.all(np.isfinite(h)) and not np.any(h)
    # ridged multifractal with gain 0: octaves beyond the first vanish; offset
    # 0 leaves |n|², which is not constant.
    h = gen("ridged_multi_perlin", 20, 20, gain=0.0, offset=0.0).heights
    assert h.max() == 60.0


# --------------------------------------------------------------------------
# Sizes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("size", [(2, 2), (2, 3), (37, 91), (91, 37), (257, 129), (64, 64),
                                  (65, 65), (3, 200)])
def test_any_size(kind, size):
    w, h = size
    hm = gen(kind, w, h, seed=9)
    assert hm.heights.shape == (h, w)
    assert hm.heights.min() == 0.0 and hm.heights.max() == 60.0
    assert np.all(np.isfinite(hm.heights))


@pytest.mark.parametrize("kind", NOISE_KINDS)
def test_features_do_not_depend_on_map_size(kind):
    """Same seed and feature size: the overlap is the same terrain."""
    small = G.generate(kind, 40, 30, 11, feature_size_m=20.0)
    big = G.generate(kind, 91, 57, 11, feature_size_m=20.0)
    # Raw fields agree exactly on the overlap.
    p = G._resolve_params(kind, {"feature_size_m": 20.0})
    raw_s, _, _ = G._noise_field(kind, 40, 30, 11, p, 1.0)
    raw_b, _, _ = G._noise_field(kind, 91, 57, 11, p, 1.0)
    np.testing.assert_array_equal(raw_s, raw_b[:30, :40])
    # The final maps agree up to their per-map rescale (an affine map).
    a = small.heights.astype(np.float64).ravel()
    b = big.heights[:30, :40].astype(np.float64).ravel()
    scale, shift = np.polyfit(a, b, 1)
    assert scale > 0
    np.testing.assert_allclose(a * scale + shift, b, atol=1e-3 * 60.0)


def test_row_chunking_does_not_change_the_result(monkeypatch):
    a = gen("ridged_multi_perlin", 70, 50, seed=4).heights
    monkeypatch.setattr(G, "_CHUNK_SAMPLES", 70 * 7)  # chunks of 7 rows
    b = gen("ridged_multi_perlin", 70, 50, seed=4).heights
    assert a.tobytes() == b.tobytes()


def test_cell_size_scales_the_world():
    # Doubling the cell size with a doubled feature size gives the same map
    # (noise coordinates x·f are unchanged; octaves stay above 2 cells).
    a = G.generate("perlin", 60, 40, 2, cell_size_m=1.0, feature_size_m=30.0, octaves=4)
    b = G.generate("perlin", 60, 40, 2, cell_size_m=2.0, feature_size_m=60.0, octaves=4)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert b.cell_size_m == 2.0


def test_default_feature_size_is_a_quarter_of_the_width():
    a = G.generate("perlin", 80, 50, 2, cell_size_m=1.5)
    b = G.generate("perlin", 80, 50, 2, cell_size_m=1.5, feature_size_m=0.25 * 80 * 1.5)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert "feature_size_m=30" in a.source


def test_subpixel_octaves_are_left_out_and_noted():
    hm = G.generate("perlin", 64, 64, 1, feature_size_m=16.0, octaves=8)
    # wavelengths 16, 8, 4, 2 are kept; 1, 0.5, ... would alias.
    ref = G.generate("perlin", 64, 64, 1, feature_size_m=16.0, octaves=4)
    np.testing.assert_array_equal(hm.heights, ref.heights)
    assert hm.notes and "left out" in hm.notes[0]
    assert not ref.notes


def test_snoise3_grid_is_bit_identical_to_snoise3():
    for scale, x0, y0, z in [(0.013, 1234.5, 77.1, 3.25), (0.5, 0.0, 0.0, 0.0),
                             (1.7, -3.3, 4999.9, 4321.9), (3.0, 88000.0, -12.0, 0.5)]:
        xs = (np.arange(97) * scale + x0).astype(np.float32)
        ys = (np.arange(61) * scale + y0).astype(np.float32)
        zz = np.float32(z)
        a = G._snoise3_grid(xs, ys, zz)
        pts = np.stack(np.broadcast_arrays(xs[None, :], ys[:, None], zz), -1)
        b = snoise3(pts)
        assert a.dtype == np.float32 and a.shape == (61, 97)
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------
# Character of each kind
# --------------------------------------------------------------------------

SEEDS = range(1, 7)


@functools.lru_cache(maxsize=None)
def _char_map(kind, seed):
    """257² map, 64 m features, 6 octaves, relief 100 m (read-only)."""
    h = G.generate(kind, 257, 257, seed, relief_m=100.0, feature_size_m=64.0).heights
    h.setflags(write=False)
    return h


def _pair(kind_a, kind_b, seed):
    return _char_map(kind_a, seed), _char_map(kind_b, seed)


@pytest.mark.parametrize("seed", SEEDS)
def test_ridged_perlin_has_sharper_ridges_than_perlin(seed):
    p, r = _pair("perlin", "ridged_perlin", seed)
    # Creases: the mean |laplacian| (same relief) is much larger ...
    assert np.abs(_lap(r)).mean() > 1.6 * np.abs(_lap(p)).mean()
    # ... and the ridge lines break into many more local maxima.
    assert _maxima_share(r) > 1.4 * _maxima_share(p)


def test_ridged_perlin_sharpness_narrows_ridges():
    soft = G.generate("ridged_perlin", 129, 129, 3, feature_size_m=64.0, sharpness=1.0).heights
    sharp = G.generate("ridged_perlin", 129, 129, 3, feature_size_m=64.0, sharpness=4.0).heights
    # Narrow ridges: most of the map lies low, far below the mean-centred fBm.
    assert np.median(sharp) / sharp.max() < np.median(soft) / soft.max()


@pytest.mark.parametrize("seed", SEEDS)
def test_multi_perlin_is_heterogeneous(seed):
    # Multiplicative cascade: rough peaks, smooth lowlands; fBm is the same
    # everywhere.
    p, m = _pair("perlin", "multi_perlin", seed)
    assert _heterogeneity(p) < 1.15
    assert _heterogeneity(m) > 1.6
    assert _heterogeneity(m) > _heterogeneity(p) + 0.6


@pytest.mark.parametrize("seed", SEEDS)
def test_ridged_multi_perlin_has_smoother_valleys_than_ridged_perlin(seed):
    r, rm = _pair("ridged_perlin", "ridged_multi_perlin", seed)
    # Weighting by the previous octave's ridge damps detail in the valleys.
    assert _heterogeneity(rm, 0.1) > _heterogeneity(r, 0.1) + 0.1


@pytest.mark.parametrize("kind", NOISE_KINDS)
def test_more_octaves_add_detail(kind):
    one = G.generate(kind, 129, 129, 2, feature_size_m=64.0, octaves=1).heights
    six = G.generate(kind, 129, 129, 2, feature_size_m=64.0, octaves=6).heights
    assert np.abs(_lap(six)).mean() > 2.0 * np.abs(_lap(one)).mean()


@pytest.mark.parametrize("seed", SEEDS)
def test_subdivide_displace_roughness(seed):
    smooth = G.generate("subdivide_displace", 129, 129, seed, roughness=0.3).heights
    rough = G.generate("subdivide_displace", 129, 129, seed, roughness=0.7).heights
    d_s = np.abs(np.diff(smooth.astype(np.float64), axis=1)).mean()
    d_r = np.abs(np.diff(rough.astype(np.float64), axis=1)).mean()
    assert d_r > 3.0 * d_s


def test_subdivide_displace_is_continuous():
    # Midpoint displacement: neighbours differ by far less than the relief.
    h = G.generate("subdivide_displace", 257, 257, 1, relief_m=100.0).heights
    assert np.abs(np.diff(h.astype(np.float64), axis=0)).max() < 20.0
    assert np.abs(np.diff(h.astype(np.float64), axis=0)).mean() < 2.0


@pytest.mark.parametrize("size", [(37, 91), (91, 37), (2, 2), (3, 2), (17, 3), (100, 65)])
def test_subdivide_displace_is_a_crop_of_the_full_grid(size):
    # The map is cut from the (N+1)² grid (N = 128 for 91, ...): computing
    # only the part the map depends on changes nothing, bit for bit.
    w, h = size
    n = 1
    while n < max(w, h) - 1:
        n *= 2
    part = G._diamond_square(w, h, 6, 0.5)
    full = G._diamond_square(n + 1, n + 1, 6, 0.5)
    assert part.shape == (h, w)
    np.testing.assert_array_equal(part, full[:h, :w])


def _diamond_square_reference(size, seed, roughness):
    """Point-by-point diamond-square on the full (size)² grid, float32."""
    f32 = np.float32
    n = size - 1
    g = np.zeros((size, size), f32)

    def disp(r, c):
        return G._uniform_at(np.int64(r), np.int64(c), np.int64(seed)).item()

    for r in (0, n):
        for c in (0, n):
            g[r, c] = f32(disp(r, c))
    amp = f32(1.0)
    s = n
    while s > 1:
        h = s // 2
        for r in range(h, n, s):
            for c in range(h, n, s):
                t = g[r - h, c - h] + g[r - h, c + h] + g[r + h, c - h] + g[r + h, c + h]
                g[r, c] = t * f32(0.25) + amp * f32(disp(r, c))
        for r in range(0, n + 1, h):
            for c in range((r + h) % s, n + 1, s):
                if r % s == 0:   # even row, odd column: left, right, up, down
                    pairs = [(r, c - h), (r, c + h), (r - h, c), (r + h, c)]
                else:            # odd row, even column: up, down, left, right
                    pairs = [(r - h, c), (r + h, c), (r, c - h), (r, c + h)]
                t = f32(0.0)
                k = f32(0.0)
                first = True
                for rr, cc in pairs:
                    if 0 <= rr <= n and 0 <= cc <= n:
                        t = g[rr, cc] if first else t + g[rr, cc]
                        first = False
                        k += f32(1.0)
                g[r, c] = t / k + amp * f32(disp(r, c))
        amp = f32(amp * f32(roughness))
        s = h
    return g


@pytest.mark.parametrize("size, roughness", [(2, 0.5), (3, 0.5), (5, 0.3), (17, 0.5), (33, 0.9)])
def test_subdivide_displace_matches_a_point_by_point_reference(size, roughness):
    got = G._diamond_square(size, size, 3, roughness)
    want = _diamond_square_reference(size, 3, roughness)
    np.testing.assert_array_equal(got, want)


def test_subdivide_displace_of_a_long_thin_map_is_cheap():
    hm = G.generate("subdivide_displace", 16385, 2, 1)
    assert hm.heights.shape == (2, 16385)
    assert hm.max_m == 60.0


# --------------------------------------------------------------------------
# The stratovolcano
# --------------------------------------------------------------------------

VOLCANO_SIZE = 257          # 1 m cells: centre (128, 128), auto radius 0.45 × 256 m


@functools.lru_cache(maxsize=None)
def _volcano(seed=1, **params):
    h = G.generate("stratovolcano", VOLCANO_SIZE, VOLCANO_SIZE, seed, relief_m=100.0,
                   **params).heights
    h.setflags(write=False)
    return h


def _radius(**params):
    return params.get("radius_m") or 0.45 * (VOLCANO_SIZE - 1)


def _ring(h, r, n=1440):
    """Bilinear heights on the circle of radius r (cells) about the centre, by azimuth."""
    c = (VOLCANO_SIZE - 1) / 2
    t = np.arange(n) * (2 * np.pi / n)
    y, x = c + r * np.sin(t), c + r * np.cos(t)
    r0, c0 = np.floor(y).astype(int), np.floor(x).astype(int)
    fy, fx = y - r0, x - c0
    h = h.astype(np.float64)
    return ((1 - fy) * ((1 - fx) * h[r0, c0] + fx * h[r0, c0 + 1])
            + fy * ((1 - fx) * h[r0 + 1, c0] + fx * h[r0 + 1, c0 + 1]))


def _annulus_mean(h, rho_lo, rho_hi, radius):
    c = (VOLCANO_SIZE - 1) / 2
    yy, xx = np.mgrid[:VOLCANO_SIZE, :VOLCANO_SIZE]
    rho = np.hypot(yy - c, xx - c) / radius
    return float(h[(rho >= rho_lo) & (rho < rho_hi)].mean())


def test_stratovolcano_summit_crater_is_lower_than_its_rim():
    for params in ({}, {"crater_radius": 0.2, "crater_depth": 0.2}, {"irregularity": 0.0}):
        h = _volcano(**params)
        rc = G.GENERATOR_PARAMS["stratovolcano"]["crater_radius"][0]
        rc = params.get("crater_radius", rc) * _radius(**params)
        centre = float(h[128, 128])
        rim = _ring(h, rc)
        # The rim is the top of the map; the crater's floor lies well below all of it.
        assert h.max() - rim.max() < 3.0, params
        depth = params.get("crater_depth", G.GENERATOR_PARAMS["stratovolcano"]["crater_depth"][0])
        assert centre < np.percentile(rim, 5) - 0.5 * depth * 100.0, params
        # ... and the floor is flat-ish: the inner third of the crater is within 1 m... of it.
        assert np.ptp(_ring(h, rc / 3)) < 0.3 * depth * 100.0 + 1.0, params
    # No crater: the summit is the top.
    flat = _volcano(crater_radius=0.0)
    assert float(flat[128, 128]) > np.percentile(flat, 99.9) - 1.0


@pytest.mark.parametrize("concavity", [1.5, 2.2, 3.5])
def test_stratovolcano_flanks_steepen_towards_the_top(concavity):
    h = _volcano(concavity=concavity)
    radius = _radius()
    bands = [(0.85, 0.95), (0.65, 0.75), (0.45, 0.55), (0.25, 0.35), (0.12, 0.18)]
    means = [_annulus_mean(h, lo, hi, radius) for lo, hi in bands]
    mids = [(lo + hi) / 2 for lo, hi in bands]
    slopes = [(means[i + 1] - means[i]) / ((mids[i] - mids[i + 1]) * radius)
              for i in range(len(bands) - 1)]
    assert all(s > 0 for s in slopes), slopes          # it rises towards the centre ...
    assert all(b > a for a, b in zip(slopes, slopes[1:])), slopes     # ... ever steeper
    assert slopes[-1] > 2.0 * slopes[0], slopes
    # The plain around the foot is (nearly) flat.
    assert _annulus_mean(h, 1.15, 1.2, radius) < 0.1 * h.max()


def test_stratovolcano_concavity_one_is_a_straight_cone():
    h = _volcano(concavity=1.0, gullies=0, flank_noise=0.0, irregularity=0.0)
    radius = _radius()
    means = [_annulus_mean(h, r - 0.02, r + 0.02, radius) for r in (0.3, 0.5, 0.7, 0.9)]
    steps = np.diff(means)
    np.testing.assert_allclose(steps, steps.mean(), rtol=0.03)


def test_stratovolcano_has_gullies_at_mid_radius():
    radius = _radius()
    with_g = _ring(_volcano(), 0.5 * radius)
    none = _ring(_volcano(gullies=0), 0.5 * radius)
    regular = _ring(_volcano(irregularity=0.0, flank_noise=0.0), 0.5 * radius)
    k = G.GENERATOR_PARAMS["stratovolcano"]["gullies"][0]

    def band(ring):                   # azimuthal variation at about the gullies' spacing
        sp = np.abs(np.fft.rfft(ring - ring.mean()))
        return float(np.sqrt(np.sum(sp[k // 2:2 * k] ** 2)))

    # Gullies add azimuthal variation far beyond the flank noise's.
    assert band(with_g) > 3.0 * band(none), (band(with_g), band(none))
    # Regular gullies: the profile's strongest azimuthal frequency is the gully count.
    spectrum = np.abs(np.fft.rfft(regular - regular.mean()))
    assert int(np.argmax(spectrum[1:]) + 1) == k
    # Depth: the cut is a few per cent of the cone's height (here up to ~2.5 m).
    assert 0.5 < np.ptp(regular) < 5.0
    # Broken by noise: the default profile is far less purely periodic.
    s_def = np.abs(np.fft.rfft(with_g - with_g.mean()))
    purity = lambda sp: sp[k] ** 2 / np.sum(sp[1:] ** 2)          # noqa: E731
    assert purity(s_def) < 0.6 * purity(spectrum), (purity(s_def), purity(spectrum))
    # And other counts are honoured.
    ring = _ring(_volcano(gullies=9, irregularity=0.0, flank_noise=0.0), 0.5 * radius)
    assert int(np.argmax(np.abs(np.fft.rfft(ring - ring.mean()))[1:]) + 1) == 9


def test_stratovolcano_gullies_fade_at_the_rim_and_the_foot():
    radius = _radius()
    h = _volcano(irregularity=0.0, flank_noise=0.0)
    mid = np.ptp(_ring(h, 0.5 * radius))
    assert np.ptp(_ring(h, 0.97 * radius)) < 0.2 * mid
    assert np.ptp(_ring(h, 0.12 * radius)) < 0.3 * mid


def test_stratovolcano_seed_changes_details_not_the_cone():
    a, b = _volcano(seed=1), _volcano(seed=2)
    assert not np.array_equal(a, b)
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.95
    assert a.tobytes() == G.generate("stratovolcano", VOLCANO_SIZE, VOLCANO_SIZE, 1,
                                     relief_m=100.0).heights.tobytes()


def test_stratovolcano_relief_and_radius():
    hm = G.generate("stratovolcano", 129, 97, 4, relief_m=1234.5, cell_size_m=20.0)
    assert hm.heights.min() == 0.0 and hm.heights.max() == np.float32(1234.5)
    assert "radius_m=864" in hm.source               # 0.45 × the shorter side, 96 × 20 m
    assert "feature_size_m=259.2" in hm.source       # 0.3 × the radius
    small = G.generate("stratovolcano", 129, 129, 4, radius_m=30.0).heights
    # Outside the 30 m cone only the flank noise is left (a few per cent of the relief).
    assert small[:20, :20].max() < 0.3 * small.max()


_VOLCANO_EDGES = [(name, value) for name, (_d, lo, hi, _doc)
                  in G.GENERATOR_PARAMS["stratovolcano"].items() for value in (lo, hi)]


@pytest.mark.parametrize("name, value", _VOLCANO_EDGES, ids=lambda v: str(v))
@pytest.mark.parametrize("size", [(2, 2), (3, 200), (65, 65)])
def test_stratovolcano_is_finite_at_every_parameter_edge(name, value, size):
    w, h = size
    if name == "feature_size_m" and 0 < value < 1e3:
        value = 0.0
    hm = G.generate("stratovolcano", w, h, 3, relief_m=50.0, **{name: value})
    assert np.all(np.isfinite(hm.heights))
    if size == (2, 2) and ((name == "flank_noise" and value == 0.0)
                           or (name == "feature_size_m" and value == 1e6)):
        # Four samples at the same distance, all beyond the 0.45 m cone, and no flank
        # noise (or noise of 1000 km waves, equal in float32 a metre apart): flat, so zeros.
        assert not np.any(hm.heights)
        return
    assert hm.heights.min() == 0.0 and hm.heights.max() == 50.0


def test_stratovolcano_extreme_combinations_are_finite():
    table = G.GENERATOR_PARAMS["stratovolcano"]
    for pick in (1, 2):           # all minima, then all maxima
        params = {n: e[pick] for n, e in table.items()}
        params["feature_size_m"] = 0.0 if pick == 1 else 1e6
        for size, cell in (((129, 129), 1.0), ((257, 9), 1e5), ((9, 9), 1e-3)):
            h = G.generate("stratovolcano", *size, 5, relief_m=10.0, cell_size_m=cell,
                           **params).heights
            assert np.all(np.isfinite(h)) and h.max() == 10.0, (params, size, cell)
    tiny = G.generate("stratovolcano", 65, 65, 1, radius_m=1e-300).heights
    assert np.all(np.isfinite(tiny))


@pytest.mark.parametrize("params, parts", [
    ({"gullies": -1}, ["generators.stratovolcano.gullies", "-1", "0..256"]),
    ({"gullies": 2.5}, ["generators.stratovolcano.gullies", "2.5", "integer"]),
    ({"gullies": 300}, ["gullies", "300", "0..256"]),
    ({"concavity": 0.5}, ["generators.stratovolcano.concavity", "0.5", "1..6"]),
    ({"crater_radius": 0.6}, ["generators.stratovolcano.crater_radius", "0.6", "0..0.5"]),
    ({"crater_depth": -0.1}, ["generators.stratovolcano.crater_depth", "-0.1", "0..1"]),
    ({"gully_depth": float("nan")}, ["generators.stratovolcano.gully_depth", "nan", "finite"]),
    ({"irregularity": 2.0}, ["generators.stratovolcano.irregularity", "2", "0..1"]),
    ({"flank_noise": "some"}, ["generators.stratovolcano.flank_noise", "'some'",
                               "not a number"]),
    ({"radius_m": -5.0}, ["generators.stratovolcano.radius_m", "-5", "0..1e+06"]),
    ({"radius_m": float("inf")}, ["generators.stratovolcano.radius_m", "inf"]),
    ({"octaves": 0}, ["generators.stratovolcano.octaves", "0", "1..16"]),
    ({"sharpness": 2.0}, ["generators.stratovolcano", "'sharpness'", "radius_m"]),
    ({"feature_size_m": 0.01}, ["generators.stratovolcano.feature_size_m", "too small"]),
])
def test_stratovolcano_bad_params_name_the_field(params, parts):
    with pytest.raises(G.GeneratorError) as info:
        G.generate("stratovolcano", 4000, 9, 1, **params)
    msg = str(info.value)
    for part in parts:
        assert part in msg, (part, msg)


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("call, parts", [
    (lambda: G.generate("fractal", 9, 9, 1), ["generators.kind", "'fractal'", "perlin",
                                               "ridged_multi_perlin"]),
    (lambda: G.generate("perlin", 9, 9, 1, octaves=0),
     ["generators.perlin.octaves", "0 is outside 1..16"]),
    (lambda: G.generate("perlin", 9, 9, 1, octaves=17), ["octaves", "17", "1..16"]),
    (lambda: G.generate("perlin", 9, 9, 1, octaves=2.5), ["octaves", "2.5", "integer"]),
    (lambda: G.generate("perlin", 9, 9, 1, roughness=float("nan")),
     ["generators.perlin.roughness", "nan", "finite", "0..1"]),
    (lambda: G.generate("perlin", 9, 9, 1, roughness=float("inf")), ["roughness", "inf"]),
    (lambda: G.generate("perlin", 9, 9, 1, roughness=1.5), ["roughness", "1.5", "0..1"]),
    (lambda: G.generate("perlin", 9, 9, 1, lacunarity=0.5), ["lacunarity", "0.5", "1..8"]),
    (lambda: G.generate("perlin", 9, 9, 1, roughness="high"), ["roughness", "'high'",
                                                                 "not a number"]),
    (lambda: G.generate("perlin", 9, 9, 1, octaves=True), ["octaves", "True"]),
    (lambda: G.generate("perlin", 9, 9, 1, feature_size_m=-1.0),
     ["feature_size_m", "-1", "0..1e+06"]),
    (lambda: G.generate("perlin", 9, 9, 1, sharpness=2.0),
     ["generators.perlin", "'sharpness'", "feature_size_m, octaves, roughness, lacunarity"]),
    (lambda: G.generate("subdivide_displace", 9, 9, 1, octaves=3), ["'octaves'", "roughness"]),
    (lambda: G.generate("ridged_perlin", 9, 9, 1, sharpness=0.0), ["sharpness", "0.25..8"]),
    (lambda: G.generate("multi_perlin", 9, 9, 1, offset=3.0), ["offset", "3", "0..2"]),
    (lambda: G.generate("ridged_multi_perlin", 9, 9, 1, gain=-1.0), ["gain", "-1", "0..8"]),
    (lambda: G.generate("subdivide_displace", 9, 9, 1, roughness=1.01),
     ["generators.subdivide_displace.roughness", "1.01", "0..1"]),
    (lambda: G.generate("perlin", 1, 9, 1), ["generators.perlin.width", "1", "2..16385"]),
    (lambda: G.generate("perlin", 9, 0, 1), ["height", "0", "2..16385"]),
    (lambda: G.generate("perlin", 9, 16386, 1), ["height", "16386"]),
    (lambda: G.generate("perlin", 9.5, 9, 1), ["width", "9.5", "integer"]),
    (lambda: G.generate("perlin", 9, 9, -1), ["seed", "-1", "0..2147483647"]),
    (lambda: G.generate("perlin", 9, 9, 1, relief_m=-5.0), ["relief_m", "-5"]),
    (lambda: G.generate("perlin", 9, 9, 1, relief_m=float("nan")), ["relief_m", "nan"]),
    (lambda: G.generate("perlin", 9, 9, 1, cell_size_m=0.0), ["cell_size_m", "0", "> 0"]),
    (lambda: G.generate("perlin", 9, 9, 1, cell_size_m=float("inf")), ["cell_size_m", "inf"]),
    (lambda: G.generate("perlin", 4000, 9, 1, feature_size_m=0.01),
     ["generators.perlin.feature_size_m", "0.01", "too small", "at least"]),
])
def test_invalid_arguments_are_rejected_with_a_useful_message(call, parts):
    with pytest.raises(ValueError) as info:
        call()
    assert isinstance(info.value, RTCError)
    msg = str(info.value)
    for part in parts:
        assert part in msg, (part, msg)


def test_integral_floats_and_numpy_scalars_are_accepted():
    a = G.generate("perlin", 20, 10, 3, octaves=4).heights
    b = G.generate("perlin", np.int64(20), 10.0, np.int32(3), octaves=4.0,
                   roughness=np.float32(0.5)).heights
    np.testing.assert_array_equal(a, b)


def test_feature_size_none_means_auto():
    a = G.generate("perlin", 20, 10, 3, feature_size_m=None).heights
    b = G.generate("perlin", 20, 10, 3).heights
    np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------
# Spec and I/O
# --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_generate_from_spec_equals_generate(kind):
    params = {"roughness": 0.6}
    if kind != "subdivide_displace":
        params["octaves"] = 4
    spec = GeneratorSpec(kind=kind, width=33, height=21, seed=8, relief_m=42.0, params=params)
    a = G.generate_from_spec(spec, cell_size_m=2.0)
    b = G.generate(kind, 33, 21, 8, relief_m=42.0, cell_size_m=2.0, **params)
    assert a.heights.tobytes() == b.heights.tobytes()
    assert a.source == b.source and a.cell_size_m == b.cell_size_m == 2.0


def test_generate_from_default_spec():
    hm = G.generate_from_spec(GeneratorSpec())
    assert hm.heights.shape == (257, 257)
    assert hm.max_m == 60.0 and hm.min_m == 0.0


def test_generate_from_spec_rejects_bad_params():
    with pytest.raises(ValueError, match="unknown parameter"):
        G.generate_from_spec(GeneratorSpec(kind="perlin", params={"octave": 3}))


def _heightmap_io():
    from rtc_terrain.terrain_model import heightmap_io

    return heightmap_io


RELIEF = 60.0


@pytest.mark.parametrize("name, save_kw, load_kw, tol", [
    # 8-bit RAW with the thesis's scaleY chosen so that 0..relief fills 0..255.
    ("t.raw", {"format": "raw8", "height_scale": RELIEF / 255},
     {"format": "raw8", "width": 65, "height_scale": RELIEF / 255}, RELIEF / 255 / 2),
    ("t.r16", {"height_scale": RELIEF * 256 / 65535},
     {"width": 65, "height_scale": RELIEF * 256 / 65535}, RELIEF / 65535 / 2),
    ("t.ter", {}, {}, RELIEF / 32768),
    ("t.png", {}, {}, 1 / 256 / 2),
    ("t.tif", {"bits": 32}, {}, 0.0),
])
def test_round_trip_through_the_writers(tmp_path, name, save_kw, load_kw, tol):
    io = _heightmap_io()
    hm = G.generate("ridged_multi_perlin", 65, 33, 5, relief_m=RELIEF, cell_size_m=10.0)
    path = tmp_path / name
    try:
        io.save_heightmap(hm, path, overwrite=False, **save_kw)
    except Exception as exc:  # a writer that is not there yet (e.g. no OpenImageIO)
        if type(exc).__name__ in ("ImportError", "ModuleNotFoundError", "NotImplementedError"):
            pytest.skip(f"heightmap_io cannot write {name}: {exc}")
        raise
    back = io.load_heightmap(path, **load_kw)
    assert back.heights.shape == hm.heights.shape == (33, 65)
    err = float(np.abs(back.heights.astype(np.float64) - hm.heights).max())
    assert err <= tol * (1 + 1e-4) + 1e-5, err
    # Saving again without overwrite must refuse rather than clobber.
    with pytest.raises(Exception):
        io.save_heightmap(hm, path, overwrite=False, **save_kw)


def test_generate_from_spec_rejects_non_string_param_names():
    with pytest.raises(ValueError, match="parameter names must be strings"):
        G.generate_from_spec(GeneratorSpec(kind="perlin", params={3: 1.0}))
