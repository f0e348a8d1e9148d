"""The hard-case matrix: numerically nasty inputs, each with its right answer.

Every case builds a scene and a heightmap from the model (no files unless the
case is about a loader). ``check(result)`` asserts the *right* answer on the
numpy reference, not only that nothing crashed; cases whose right answer is a
clear rejection give ``error`` (the exception type) and ``message`` (a
substring it must contain). The same cases run through the Cycles node groups
(tests/node_groups/test_hard_cases_cycles.py) and the RSL export (tests/rsl_export/test_hard_cases_rsl.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rtc_terrain.terrain_model import layers as L
from rtc_terrain.terrain_model import reference
from rtc_terrain.terrain_model.errors import HeightmapError, SceneValidationError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.scene import GeneratorSpec, Scene, TerrainSpec, validate_scene
from rtc_terrain.terrain_model.terrain import lighting_for, max_coordinate_m, plan_for

F32 = np.float32


@dataclass
class Evaluated:
    scene: Scene
    heightmap: Heightmap
    plan: object
    points: np.ndarray
    normals: np.ndarray
    result: reference.ReferenceResult


@dataclass
class Case:
    name: str
    make: Callable[[], tuple]
    """Returns (scene, heightmap, points, normals); points/normals None = the grid's."""
    check: Callable[[Evaluated], None] | None = None
    error: type | None = None
    message: str = ""
    cycles: bool = True
    """Also render through Cycles (False for rejections and huge inputs)."""
    notes: str = ""
    """The right answer in words (docs/hard-cases.md is made from these)."""
    centre: tuple | None = None
    """(layer index, its effective mask) where that is the crisp answer at the map's centre:
    the Cycles test renders unlit and compares the centre pixel with the reference."""
    lit_black: bool = False
    """The lit render is exactly black on the terrain (Cycles test)."""

    def __post_init__(self):
        if self.error is not None and not self.message:
            raise ValueError(f"hard case {self.name!r}: a rejection must name the message it "
                             "expects (a substring of the project's own error)")


def lay(name="L", colours=None, noise=None, bump=None, **cond):
    return L.Layer(name=name, colours=colours or [(0.8, 0.2, 0.1), (0.2, 0.7, 0.1), (0.1, 0.2, 0.9), (0.9, 0.9, 0.2)],
                   colour_noise=noise or L.NoiseParams(0.2, 0.7, 4, 0.5),
                   bump=bump or L.BumpParams(True, L.NoiseParams(0.5, 0.7, 3, 0.5), 0.2),
                   conditions=L.Conditions(**cond))


#: The default base layer's colours: greys, unlike every child's default reds/greens/blues,
#: so a render shows which layer is on top (tests/node_groups/test_hard_cases_cycles.py).
BASE_COLOURS = [(0.5, 0.5, 0.5), (0.3, 0.3, 0.3), (0.65, 0.65, 0.65), (0.4, 0.4, 0.4)]


def scene_of(*children, base=None):
    s = Scene(name="hard case", terrain=TerrainSpec(generator=GeneratorSpec(width=9, height=9)))
    s.root = base or lay("Base", colours=BASE_COLOURS)
    if children:
        s.root.children = list(children)
    s.image = dataclasses.replace(s.image, width=16, height=12, samples=1, denoise=False)
    s.camera = dataclasses.replace(s.camera, y_m=-6.0, height_above_terrain_m=4.0, pitch_deg=-30.0)
    return s


def hm(heights, cell=1.0, cell_y=None):
    return Heightmap(np.asarray(heights, F32), cell, "hard case", "generated", cell_size_y_m=cell_y)


def ramp(rows=9, cols=9, top=20.0):
    return np.tile(np.linspace(0, top, cols, dtype=F32), (rows, 1))


def bumpy(rows=17, cols=17, relief=30.0, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.random((rows, cols)) * relief).astype(F32)


def grid(scene, heightmap):
    return scene, heightmap, None, None


def finite(ev: Evaluated):
    r = ev.result
    for arr in (r.colours, r.masks, r.effective, r.unlit, r.lit, r.normals):
        assert np.all(np.isfinite(arr))
    assert np.all((r.masks >= 0) & (r.masks <= 1))
    assert np.all(r.lit >= 0)


def evaluate_case(case: Case) -> Evaluated:
    scene, heightmap, pts, nrm = case.make()
    validate_scene(scene)
    if pts is None:
        pts, nrm = reference.grid_points_normals(heightmap.heights, *heightmap.cell_xy_m)
    plan = plan_for(scene, heightmap)
    res = reference.evaluate(plan, pts, nrm, lighting_for(scene))
    return Evaluated(scene, heightmap, plan, pts, nrm, res)


# --------------------------------------------------------------------------
# right answers
# --------------------------------------------------------------------------

def expect_mask(layer_index, value):
    def check(ev):
        finite(ev)
        np.testing.assert_array_equal(ev.result.effective[layer_index], value)
    return check


def expect_constant_colour(layer_index, rgb_linear):
    def check(ev):
        finite(ev)
        np.testing.assert_allclose(ev.result.colours[layer_index],
                                   np.broadcast_to(rgb_linear, ev.result.colours[layer_index].shape),
                                   atol=1e-7)
    return check


def srgb_lin(c):
    from rtc_terrain.terrain_model.colour import srgb_to_linear
    return srgb_to_linear(np.array(c, float)).astype(F32)


def _flat_ratio():
    s = scene_of(lay("Snow", height_unit="ratio", use_min_height=True, min_height=0.5, crossover_height=0.2))
    return grid(s, hm(np.zeros((9, 9))))


def _flat_metres():
    s = scene_of(lay("Rock", use_min_height=True, min_height=1.0, crossover_height=1.0,
                     use_min_slope=True, min_slope=0.0, crossover_slope=5.0))
    return grid(s, hm(np.full((9, 9), 123.0)))


def _spike():
    h = np.zeros((17, 17), F32)
    h[8, 8] = 1000.0
    s = scene_of(lay("Peak", height_unit="ratio", use_min_height=True, min_height=0.5))
    return grid(s, hm(h))


def _check_spike(ev):
    finite(ev)
    eff = ev.result.effective[1]
    assert eff[8, 8] == 1 and eff.sum() == 1  # only the tip is above half the range


def _tiny_2x2():
    return grid(scene_of(lay("A", use_max_slope=True, max_slope=30, crossover_slope=5)),
                hm([[0, 1], [1, 3]]))


def _full_16bit():
    h = (np.indices((9, 9)).sum(0) % 2 * 65535 / 256).astype(F32)  # checkerboard 0 / 255.996 m
    return grid(scene_of(lay("Top", height_unit="ratio", use_min_height=True, min_height=1.0)), hm(h))


def _negative():
    h = ramp() - 500.0  # −500 .. −480 m: below sea level
    return grid(scene_of(lay("Deep", use_min_height=True, min_height=10.0, crossover_height=0.0)), hm(h))


def _check_negative(ev):
    finite(ev)
    # heights are measured above the lowest point, so the layer covers the upper half exactly
    np.testing.assert_array_equal(ev.result.effective[1], (ev.points[..., 2] >= 10).astype(F32))


def _noise_case(**noise):
    def make():
        n = L.NoiseParams(**{**dict(frequency=0.3, amplitude=0.7, octaves=4, persistence=0.5), **noise})
        s = scene_of(lay("N", noise=n, bump=L.BumpParams(True, n, 0.3),
                         use_min_slope=True, min_slope=10, crossover_slope=5,
                         use_crossover_noise=True, crossover_noise=n))
        return grid(s, hm(bumpy()))
    return make


def _check_octaves(expected_max):
    def check(ev):
        finite(ev)
        for t in ev.plan.layers[1].colour_turbulence:
            assert t is None or (t.octaves <= expected_max and np.all(np.isfinite(t.frequencies)))
    return check


def _check_zero_noise(ev):
    finite(ev)
    lp = ev.plan.layers[1]
    assert lp.colour_turbulence == (None, None, None) and lp.bump is None and lp.crossover is None
    np.testing.assert_allclose(ev.result.colours[1], np.broadcast_to(lp.colours_linear[0], ev.result.colours[1].shape))


def _check_persistence_one(ev):
    finite(ev)
    t = ev.plan.layers[1].colour_turbulence[0]
    assert np.all(t.frequencies == t.frequencies[0]) and np.all(t.amplitudes == t.amplitudes[0])


def _zero_crossover():
    s = scene_of(lay("Band", use_min_height=True, min_height=5.0, use_max_height=True, max_height=15.0,
                     use_min_slope=True, min_slope=0.0))
    return grid(s, hm(ramp()))


def _check_zero_crossover(ev):
    finite(ev)
    z = ev.points[..., 2]
    np.testing.assert_array_equal(ev.result.effective[1], ((z >= 5) & (z < 15)).astype(F32))


def _min_equals_max():
    s = scene_of(lay("Line", use_min_height=True, min_height=10, use_max_height=True, max_height=10,
                     crossover_height=2.0))
    return grid(s, hm(ramp()))


def _min_above_max():
    s = scene_of(lay("Bad", use_min_slope=True, min_slope=40, use_max_slope=True, max_slope=20))
    return grid(s, hm(ramp()))


def _explicit_normals(normals, heights):
    def make():
        s = scene_of(lay("Steep", use_min_slope=True, min_slope=90.0),
                     lay("Level", use_max_slope=True, max_slope=0.0))
        n = np.asarray(normals, F32)
        p = np.zeros(n.shape, F32)
        p[..., 2] = heights
        return s, hm(ramp()), p, n
    return make


def _check_slopes(ev):
    finite(ev)
    # [flat, vertical, vertical pointing down-x, 45°]
    np.testing.assert_array_equal(ev.result.effective[1], [0, 1, 1, 0])  # min slope 90: only vertical
    # max slope 0 with a zero-width band is 1 − (s ≥ 0): the upper edge is exclusive
    # (spec §4.3 with e1 = e0), so not even level ground qualifies
    np.testing.assert_array_equal(ev.result.effective[2], [0, 0, 0, 0])


def _cliff():
    h = np.zeros((9, 9), F32)
    h[:, 5:] = 1e6  # a 1000 km wall between two samples: practically vertical
    return grid(scene_of(lay("Cliff", use_min_slope=True, min_slope=89.9)), hm(h))


def _check_cliff(ev):
    finite(ev)
    s = reference.slope_degrees(ev.normals)
    assert s[:, 4:6].min() > 89.9 and s[:, 0].max() == 0
    assert np.all(ev.result.effective[1][:, 4:6] == 1)


def _non_square():
    # rising 1 m a row northwards; cells 0.5 m east-west × 2 m north-south (a geographic grid
    # far from the equator): the slope is atan(1/2) = 26.6°; square 0.5 m cells, or the
    # spacings swapped, would make it 63.4°
    h = np.tile(np.arange(9, 0, -1, dtype=F32)[:, None], (1, 9))
    return grid(scene_of(lay("Gentle", use_max_slope=True, max_slope=40)), hm(h, 0.5, 2.0))


def _check_non_square(ev):
    finite(ev)
    s = reference.slope_degrees(ev.normals)
    np.testing.assert_allclose(s, np.degrees(np.arctan(0.5)), atol=1e-3)
    ys = ev.points[:, 0, 1]
    np.testing.assert_allclose(ys, np.arange(8, -9, -2), atol=1e-6)      # 2 m rows
    np.testing.assert_allclose(ev.points[0, :, 0], np.arange(-2, 2.01, 0.5), atol=1e-6)
    assert np.all(ev.result.effective[1] == 1)


def _wide_terrain():
    # 100 km across: 101 samples at 1 km
    s = scene_of(lay("Far", noise=L.NoiseParams(0.05, 0.7, 16, 0.5), use_min_height=True, min_height=10,
                     crossover_height=50, use_crossover_noise=True,
                     crossover_noise=L.NoiseParams(0.01, 30, 8, 0.5)))
    return grid(s, hm(bumpy(101, 101, 500.0), cell=1000.0))


def _check_wide(ev):
    finite(ev)
    t = ev.plan.layers[1].colour_turbulence[0]
    assert t.octaves < 16 and any("dropped" in w for w in ev.plan.warnings)
    assert float(np.max(np.abs(ev.points))) * float(t.frequencies[-1]) <= 2 ** 17


def _huge_scale():
    return grid(scene_of(lay("H", height_unit="ratio", use_min_height=True, min_height=0.5, crossover_height=0.1)),
                hm(bumpy(17, 17, 1.0) * np.float32(1e7)))


def _tiny_cell():
    return grid(scene_of(lay("T", use_max_slope=True, max_slope=45, crossover_slope=10)),
                hm(bumpy(17, 17, 1e-3), cell=1e-3))


def _huge_noise():
    s = scene_of(lay("Wild", use_min_height=True, min_height=5, crossover_height=5, use_max_slope=True,
                     max_slope=40, crossover_slope=5, use_crossover_noise=True,
                     crossover_noise=L.NoiseParams(0.5, 1e3, 6, 0.9)))
    return grid(s, hm(bumpy()))


def _huge_crossover():
    return grid(scene_of(lay("Soft", use_min_height=True, min_height=0, crossover_height=1e9)), hm(bumpy()))


def _check_huge_crossover(ev):
    finite(ev)
    assert ev.result.effective[1].max() < 1e-8  # a 1e9 m band: practically 0 everywhere on 30 m


def _dark_layer():
    l = lay("Black")
    l.ka = 0.0
    l.kd = 0.0
    return grid(scene_of(l), hm(bumpy()))


def _check_dark(ev):
    finite(ev)
    assert np.all(ev.result.lit == 0)  # the child covers everywhere and reflects nothing


def _extreme_colours():
    c = [(0, 0, 0), (1, 1, 1), (1, 0, 0), (0, 0, 1)]
    return grid(scene_of(lay("Ext", colours=c, noise=L.NoiseParams(0.3, 5.0, 4, 0.5))), hm(bumpy()))


def _check_extreme(ev):
    finite(ev)
    c = ev.result.colours[1]
    assert c.min() >= 0 and c.max() <= 1


def _deep_tree():
    node = base = lay("Base")
    for i in range(20):
        child = lay(f"D{i}", use_min_height=True, min_height=float(i), crossover_height=0.5)
        node.children = [child]
        node = child
    s = scene_of(base=base)
    s.root = base
    return grid(s, hm(ramp(top=30.0)))


def _check_deep(ev):
    finite(ev)
    z = ev.points[..., 2]
    # the deepest layer needs all ancestors: h ≥ 19.5 (its own band ends at 19.5 m)
    deep = ev.result.effective[len(ev.plan.layers) - 1]
    assert len(ev.plan.layers) == 21
    assert np.all(deep[z >= 19.5] == 1) and np.all(deep[z <= 19] == 0)


def _many_layers():
    children = [lay(f"S{i}", colours=[(i / 63, 0.5, 0.5)] * 4, use_min_height=True, min_height=i * 0.3)
                for i in range(64)]
    return grid(scene_of(*children), hm(ramp(top=30.0)))


def _check_many(ev):
    finite(ev)
    z = ev.points[..., 2]
    # the last layer whose min height is below h wins: index floor(h / 0.3)
    winner = np.minimum(np.floor(z / np.float32(0.3) + 1e-4), 63).astype(int)
    expect = srgb_lin(np.stack([winner / 63, np.full_like(z, 0.5), np.full_like(z, 0.5)], -1))
    np.testing.assert_allclose(ev.result.unlit, expect, atol=1e-5)


def _huge_bump():
    return grid(scene_of(lay("Bumpy", bump=L.BumpParams(True, L.NoiseParams(0.5, 0.7, 4, 0.5), 1e3))), hm(bumpy()))


def _check_unit_normals(ev):
    finite(ev)
    np.testing.assert_allclose(np.linalg.norm(ev.result.normals, axis=-1), 1.0, atol=1e-5)


def _huge_mimic():
    b = L.BumpParams(True, L.NoiseParams(0.5, 0.7, 30, 0.5), 0.2, mimic=1e6)
    return grid(scene_of(lay("Mimic", bump=b)), hm(bumpy()))


def _check_mimic(ev):
    finite(ev)
    # mimic 1e6 puts even the first bump octave beyond what float32 resolves:
    # the bump is dropped (with a warning) and the normal is the terrain's own
    assert ev.plan.layers[1].bump is None and any("dropped" in w for w in ev.plan.warnings)
    np.testing.assert_array_equal(ev.result.normals[1], ev.normals)


def _ratio_full_range():
    return grid(scene_of(lay("All", height_unit="ratio", use_min_height=True, min_height=0.0,
                             use_max_height=True, max_height=1.0)), hm(bumpy()))


def _check_full_range(ev):
    finite(ev)
    z = ev.points[..., 2]
    # [0, 1) of the range: everything but the single highest sample (hard max edge)
    np.testing.assert_array_equal(ev.result.effective[1], (z < z.max()).astype(F32))


def _one_by_n():
    return grid(scene_of(), hm(np.zeros((1, 50))))


def _load_error(data: bytes, suffix: str, **options):
    def make():
        import tempfile, pathlib
        from rtc_terrain.terrain_model.heightmap_io import load_heightmap
        folder = pathlib.Path(tempfile.mkdtemp())
        p = folder / f"case{suffix}"
        p.write_bytes(data)
        return grid(scene_of(), load_heightmap(p, **options))
    return make


def _nan_filled():
    def make():
        import tempfile, pathlib
        from rtc_terrain.terrain_model.heightmap_io import load_heightmap, save_heightmap
        h = bumpy(9, 9, 10.0)
        h[3:5, 3:6] = np.nan
        folder = pathlib.Path(tempfile.mkdtemp())
        p = folder / "nan.exr"
        import OpenImageIO as oiio
        spec = oiio.ImageSpec(9, 9, 1, "float")
        out = oiio.ImageOutput.create(str(p))
        out.open(str(p), spec)
        out.write_image(h)
        out.close()
        m = load_heightmap(p, nodata="fill")
        return grid(scene_of(lay("Hole", use_min_height=True, min_height=2, crossover_height=2)), m)
    return make


def _check_nan_filled(ev):
    finite(ev)
    assert ev.heightmap.nodata_count == 6 and np.all(np.isfinite(ev.heightmap.heights))
    assert any("6" in n for n in ev.heightmap.notes)


def _hgt_nodata():
    import struct
    side = 1201
    v = np.full(side * side, 100, ">i2")
    v[5] = -32768
    return v.tobytes()


def _degenerate_faces():
    # neighbouring samples alternating by 1e4 m over 1 mm cells: near-vertical,
    # nearly degenerate (sliver) faces
    h = (np.indices((9, 9)).sum(0) % 2 * 1e4).astype(F32)
    return grid(scene_of(lay("Sliver", use_max_slope=True, max_slope=80)), hm(h, cell=1e-3))


def _check_degenerate(ev):
    finite(ev)
    np.testing.assert_allclose(np.linalg.norm(ev.normals, axis=-1), 1.0, atol=1e-5)


def _zero_amplitude_only():
    n = L.NoiseParams(0.3, 0.0, 4, 0.5)
    return grid(scene_of(lay("A0", noise=n, bump=L.BumpParams(True, n, 0.5),
                             use_min_height=True, min_height=5, use_crossover_noise=True, crossover_noise=n)),
                hm(ramp()))


CASES = [
    Case("flat map, ratio limits", _flat_ratio, expect_mask(1, 1.0), centre=(1, 1.0),
         notes="zero height range: ratio limits sit at 0 m as hard steps; h = 0 ≥ 0 → full cover"),
    Case("flat map, metre limits", _flat_metres, expect_mask(1, 0.0), centre=(1, 0.0),
         notes="h = 0 everywhere, below min height 1 m → absent; slope 0 meets min slope 0"),
    Case("single spike", _spike, _check_spike,
         notes="one 1000 m sample on a flat 17×17 map, ratio min height 0.5: only the tip is covered"),
    Case("2x2 map", _tiny_2x2, finite,
         notes="the smallest map accepted: everything finite, masks in [0, 1]"),
    Case("1xN map", _one_by_n, error=HeightmapError, message="a 50×1 map is too small", cycles=False,
         notes="rejected: a terrain needs at least 2×2 samples"),
    Case("full 16-bit range checkerboard", _full_16bit, finite,
         notes="samples alternate 0 m and 255.996 m (16-bit 0 / 65535): finite, masks in [0, 1]"),
    Case("float map with NaN, filled", _nan_filled(), _check_nan_filled,
         notes="a float EXR with 6 NaN samples, nodata='fill': every height finite, the 6 reported"),
    Case("SRTM no-data rejected", _load_error(_hgt_nodata(), ".hgt", nodata="reject"),
         error=HeightmapError, message="no-data", cycles=False,
         notes="rejected: an .hgt with a −32768 void and nodata='reject' (HeightmapError)"),
    Case("negative heights", _negative, _check_negative,
         notes="a ramp from −500 to −480 m: heights count from the lowest sample, so a hard min "
               "height of 10 m covers exactly z ≥ 10"),
    Case("persistence 1", _noise_case(persistence=1.0), _check_persistence_one,
         notes="every octave keeps the first one's frequency and amplitude"),
    Case("persistence 1e-6", _noise_case(persistence=1e-6, octaves=64), _check_octaves(2),
         notes="64 octaves asked for; frequencies explode and amplitudes vanish: ≤ 2 kept, all finite"),
    Case("octaves 0", _noise_case(octaves=0), _check_zero_noise,
         notes="no turbulence: none in the plan (colour, bump, crossover); colour = the first colour"),
    Case("octaves 64", _noise_case(octaves=64), _check_octaves(63),
         notes="octaves that float32 cannot resolve are dropped (≤ 63 kept), frequencies finite"),
    Case("amplitude 0", _zero_amplitude_only, _check_zero_noise, centre=(1, 1.0),
         notes="zero amplitude: as octaves 0 — nothing built, colour = the first colour"),
    Case("zero-width crossovers", _zero_crossover, _check_zero_crossover, centre=(1, 1.0),
         notes="band 5–15 m without crossovers: exact hard steps 5 ≤ z < 15, never NaN"),
    Case("min height = max height", _min_equals_max, expect_mask(1, 0.0), centre=(1, 0.0),
         notes="an empty band (10 – 10 m, crossover 2 m): mask 0 everywhere"),
    Case("min slope > max slope", _min_above_max, error=SceneValidationError,
         message="min_slope: 40 is above max_slope 20", cycles=False,
         notes="rejected by scene validation, naming both fields"),
    Case("slopes of exactly 0 and 90 degrees",
         _explicit_normals([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0.70710678, 0, 0.70710678]], [1, 1, 1, 1]),
         _check_slopes, cycles=False,
         notes="explicit normals: min slope 90° → only the vertical ones; max slope 0° with a "
               "zero band → none (the upper edge is exclusive)"),
    Case("vertical cliff", _cliff, _check_cliff,
         notes="a 1e6 m wall between two samples: slope > 89.9° at the wall, 0 elsewhere; "
               "min slope 89.9° covers the wall"),
    Case("degenerate sliver faces", _degenerate_faces, _check_degenerate,
         notes="a 1e4 m zigzag over 1 mm cells: unit normals, everything finite"),
    Case("non-square cells", _non_square, _check_non_square, centre=(1, 1.0),
         notes="0.5 m × 2 m cells, heights rising 1 m a row northwards: slope atan(½) = 26.6° "
               "everywhere (not 63.4°), so max slope 40° covers the whole map"),
    Case("terrain 100 km across", _wide_terrain, _check_wide,
         notes="101×101 samples at 1 km, 16 octaves: octaves float32 cannot resolve at 50 km "
               "are dropped with a warning; max |P|·f_last ≤ 2^17"),
    Case("huge height scale (1e7 m)", _huge_scale, finite,
         notes="10 000 km of relief with a ratio band: finite, masks in [0, 1]"),
    Case("tiny cell size (1 mm)", _tiny_cell, finite,
         notes="1 mm cells with 1 mm relief: finite, masks in [0, 1]"),
    Case("huge crossover noise", _huge_noise, finite,
         notes="crossover noise of amplitude 1000 (m and °): finite, masks in [0, 1]"),
    Case("huge crossover width", _huge_crossover, _check_huge_crossover, centre=(1, 0.0),
         notes="a 1e9 m soft band on 30 m of relief: effective mask < 1e-8 everywhere"),
    Case("Ka = Kd = 0", _dark_layer, _check_dark, lit_black=True,
         notes="a child that covers everything and reflects nothing: lit colour exactly 0"),
    Case("extreme colours and amplitude", _extreme_colours, _check_extreme,
         notes="black, white, red, blue mixed with amplitude 5: colours stay in [0, 1]"),
    Case("tree 20 deep", _deep_tree, _check_deep,
         notes="21 nested layers 1 m apart: the deepest needs every ancestor → covers z ≥ 19.5, "
               "nothing at z ≤ 19"),
    Case("64 sibling layers", _many_layers, _check_many,
         notes="64 siblings with min heights 0.3 m apart: the last one below h wins, "
               "colour index floor(h / 0.3)"),
    Case("huge bump size", _huge_bump, _check_unit_normals,
         notes="bump size 1000 m: bumped normals still unit length"),
    Case("huge mimic", _huge_mimic, _check_mimic,
         notes="mimic 1e6: even the first bump octave is beyond float32 → the bump is dropped "
               "with a warning, normals are the terrain's"),
    Case("ratio 0..1 full range", _ratio_full_range, _check_full_range, centre=(1, 1.0),
         notes="ratio band [0, 1): everything but the single highest sample (hard max edge)"),
    Case("empty RAW file", _load_error(b"", ".r16"), error=HeightmapError, message="empty", cycles=False,
         notes="rejected: a 0-byte RAW (HeightmapError: empty)"),
    Case("1x1 RAW", _load_error(b"\x07", ".raw"), error=HeightmapError,
         message="a 1×1 map is too small: a heightmap needs at least 2×2 samples", cycles=False,
         notes="rejected: a 1-byte RAW is not a terrain (HeightmapError)"),
]
