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
from rtc_terrain.terrain_model.terrain import fields_for, lighting_for, max_coordinate_m, plan_for
from rtc_terrain.terrain_model.terrain_fields import sample_at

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
    res = reference.evaluate(plan, pts, nrm, lighting_for(scene),
                             fields=point_fields(plan, heightmap, pts))
    return Evaluated(scene, heightmap, plan, pts, nrm, res)


def point_fields(plan, heightmap, points):
    """The analysis fields the plan reads at ``points`` (the grid's: the fields themselves)."""
    fields = fields_for(plan, heightmap)
    if fields is None:
        return None
    pts = np.asarray(points)
    if pts.shape[:2] == heightmap.heights.shape:
        return fields
    return {n: sample_at(v, plan.field_grid, pts) for n, v in fields.items()}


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


def _cone(n=17, relief=8.0):
    yy, xx = np.mgrid[0:n, 0:n].astype(F32)
    r = np.hypot(xx - (n - 1) / 2, yy - (n - 1) / 2)
    return (relief * np.clip(1.0 - r / ((n - 1) / 2), 0.0, None)).astype(F32)


def _aspect_flat():
    s = scene_of(lay("Facing", use_aspect=True, min_aspect=0.0, max_aspect=360.0))
    return grid(s, hm(np.full((9, 9), 50.0)))


def _aspect_north():
    s = scene_of(lay("North", use_aspect=True, min_aspect=330.0, max_aspect=30.0,
                     crossover_aspect=10.0))
    return grid(s, hm(_cone()))


def _check_aspect_north(ev):
    finite(ev)
    m = ev.result.effective[1]
    n = m.shape[0]
    c = (n - 1) // 2
    assert m[c // 2, c] == 1.0            # north flank (row 0 = north) faces north
    assert m[c + c // 2, c] == 0.0        # south flank
    assert m[c, c // 2] == 0.0 and m[c, c + c // 2] == 0.0   # west and east flanks
    assert 0 < m.mean() < 0.5


def _exposure_spike():
    h = np.zeros((17, 17), F32)
    h[8, 8] = 1000.0
    s = scene_of(lay("Sheltered", use_max_exposure=True, max_exposure=0.9,
                     crossover_exposure=0.05))
    return grid(s, hm(h))


def _check_exposure_spike(ev):
    finite(ev)
    m = ev.result.effective[1]
    assert m[8, 8] == 0.0                  # the tip sees the whole sky
    assert m[8, 9] == 1.0 and m[7, 8] == 1.0   # its foot is hidden by it
    assert m[0, 0] == 0.0                  # far away the sky is almost open


def _fields_2x2():
    s = scene_of(lay("All", use_min_flow=True, min_flow=0.0, crossover_flow=1.0,
                     use_max_curvature=True, max_curvature=1.0, crossover_curvature=0.5,
                     use_min_exposure=True, min_exposure=0.0, crossover_exposure=0.1,
                     use_max_deposition=True, max_deposition=1.0,
                     use_aspect=True, min_aspect=0.0, max_aspect=180.0, crossover_aspect=20.0,
                     use_crossover_noise=True))
    return grid(s, hm([[0, 1], [1, 3]]))


def _huge_field_crossover():
    s = scene_of(lay("Wide", use_min_flow=True, min_flow=1.0, crossover_flow=1e9,
                     use_min_curvature=True, min_curvature=-1e9, crossover_curvature=1e9,
                     use_crossover_noise=True,
                     crossover_noise=L.NoiseParams(0.5, 1000.0, 3, 0.5)))
    return grid(s, hm(bumpy()))


def _check_huge_field_crossover(ev):
    finite(ev)
    assert float(ev.result.effective[1].max()) < 1e-6


def _deposition_not_eroded():
    s = scene_of(lay("Deposit", use_min_deposition=True, min_deposition=0.0))
    return grid(s, hm(bumpy()))


def _check_deposition_not_eroded(ev):
    expect_mask(1, 1.0)(ev)                # deposition 0 everywhere, a hard 0 ≥ 0 step
    assert any("not eroded" in w for w in ev.plan.warnings), ev.plan.warnings


def _cliff_curvature():
    h = np.zeros((9, 9), F32)
    h[:, 5:] = 1e6
    s = scene_of(lay("Convex", use_min_curvature=True, min_curvature=0.0, crossover_curvature=1.0,
                     use_max_flow=True, max_flow=1.0, crossover_flow=0.5))
    return grid(s, hm(h))


def _eroded(h, cell=1.0, **params):
    from rtc_terrain.terrain_model.erosion import ErosionParams
    from rtc_terrain.terrain_model.terrain import eroded

    return eroded(hm(h, cell), ErosionParams(**params))


def _eroded_spike():
    h = np.zeros((17, 17), F32)
    h[8, 8] = 1000.0
    s = scene_of(lay("Talus", use_min_deposition=True, min_deposition=1.0,
                     crossover_deposition=1.0))
    return grid(s, _eroded(h, iterations=20, thermal_iterations=200, talus_deg=35.0))


def _check_eroded_spike(ev):
    finite(ev)
    dep = ev.heightmap.deposition_m
    assert dep is not None and float(dep.max()) > 1.0     # the spike's material came down
    m = ev.result.effective[1]
    assert m[8, 8] == 0.0 and m[7, 8] == 1.0          # the tip lost, its foot gained
    assert dep[7, 8] > dep[0, 0] and float(m.mean()) < 1.0


def _eroded_cliff_huge_rain():
    h = np.zeros((9, 9), F32)
    h[:, 5:] = 1e6
    s = scene_of(lay("Wet", use_min_flow=True, min_flow=0.5, crossover_flow=0.5,
                     use_min_deposition=True, min_deposition=0.0, crossover_deposition=1.0,
                     use_crossover_noise=True))
    return grid(s, _eroded(h, iterations=20, rain=1000.0, thermal_iterations=5, edges="open"))


def _eroded_2x2_zero_steps():
    s = scene_of(lay("Any", use_max_deposition=True, max_deposition=0.5,
                     use_min_exposure=True, min_exposure=0.0))
    return grid(s, _eroded(np.array([[0, 1], [1, 3]], F32), iterations=0, thermal_iterations=0))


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
    Case("aspect on a flat map", _aspect_flat, expect_mask(1, 0.0), centre=(1, 0.0),
         notes="flat ground faces nowhere: even the whole compass (0–360°) covers nothing"),
    Case("aspect sector across north", _aspect_north, _check_aspect_north,
         notes="a cone, sector 330° → 30° (wraps through 0): the north flank is covered, the "
               "south, east and west flanks are not"),
    Case("exposure next to a single spike", _exposure_spike, _check_exposure_spike,
         notes="a 1000 m spike on a flat map, max exposure 0.9: its foot is hidden by it "
               "(covered), its tip and the far corners see the open sky (not covered)"),
    Case("every analysis limit on a 2x2 map", _fields_2x2, finite,
         notes="flow, curvature, exposure, deposition and aspect limits with crossover noise on "
               "the smallest map: finite, masks in [0, 1]"),
    Case("huge analysis crossovers and noise", _huge_field_crossover,
         _check_huge_field_crossover,
         notes="crossover 1e9 on flow and curvature with noise amplitude 1000: finite, the "
               "mask < 1e-6 everywhere"),
    Case("deposition limit, not eroded", _deposition_not_eroded, _check_deposition_not_eroded,
         centre=(1, 1.0),
         notes="no [terrain.erosion]: deposition is 0 everywhere (min 0 covers all) and the "
               "plan warns that the terrain is not eroded"),
    Case("curvature of a vertical cliff", _cliff_curvature, finite,
         notes="a 1e6 m wall between two samples: curvature ±1e6/m and flow finite, masks in "
               "[0, 1]"),
    Case("eroded single spike, deposition limit", _eroded_spike, _check_eroded_spike,
         notes="a 1000 m spike eroded (thermal, 35° talus): its material lies around its foot, "
               "most next to it; a min deposition of 1 m covers the foot, not the tip"),
    Case("eroded vertical cliff in huge rain", _eroded_cliff_huge_rain, finite,
         notes="a 1e6 m wall, 1000 m of rain a step, open edges: heights, flow and deposition "
               "finite, masks in [0, 1]"),
    Case("eroded 2x2 map, zero steps", _eroded_2x2_zero_steps, expect_mask(1, 1.0),
         notes="no erosion step on the smallest map: deposition 0 everywhere, so max "
               "deposition 0.5 m (and min exposure 0) covers all"),
    Case("empty RAW file", _load_error(b"", ".r16"), error=HeightmapError, message="empty", cycles=False,
         notes="rejected: a 0-byte RAW (HeightmapError: empty)"),
    Case("1x1 RAW", _load_error(b"\x07", ".raw"), error=HeightmapError,
         message="a 1×1 map is too small: a heightmap needs at least 2×2 samples", cycles=False,
         notes="rejected: a 1-byte RAW is not a terrain (HeightmapError)"),
]


# --------------------------------------------------------------------------
# Clouds (issue 18): the cloud layer's nasty inputs. Not in CASES (their scenes have an effect,
# which the generic back-end tests above do not expect); run by tests/terrain_model/
# test_clouds.py (reference), tests/node_groups/test_clouds_cycles.py (Cycles) and
# tests/rsl_export/test_clouds_aqsis.py (RSL + Aqsis); docs/hard-cases.md lists them too.
# --------------------------------------------------------------------------

#: The cloud cases' terrain: the 9×9 ramp (0 … 20 m) at 1 m.
CLOUD_TOP_M = 20.0


def cloud_scene(camera=None, sun=None, **clouds):
    """A hard-case scene with clouds at 30 m (feature size 6 m) over the 20 m ramp; the camera
    looks slightly up, so the picture holds terrain and sky."""
    s = scene_of(lay("A", use_min_height=True, min_height=8.0, crossover_height=4.0))
    s.camera = dataclasses.replace(s.camera, **{"y_m": -8.0, "height_above_terrain_m": 4.0,
                                                "pitch_deg": 5.0, **(camera or {})})
    if sun:
        s.sun = dataclasses.replace(s.sun, **sun)
    c = s.effects.clouds
    c.enabled, c.altitude_m, c.feature_size_m, c.coverage = True, 30.0, 6.0, 0.5
    for k, v in clouds.items():
        setattr(c, k, v)
    return s


def _cloud_case(camera=None, sun=None, **clouds):
    def make():
        return grid(cloud_scene(camera, sun, **clouds), hm(ramp(top=CLOUD_TOP_M)))
    return make


def _camera_in_layer():
    from rtc_terrain.terrain_model.heightmap import terrain_height_at

    heights = hm(ramp(top=CLOUD_TOP_M))
    s = cloud_scene()
    ground = terrain_height_at(heights, s.camera.x_m, s.camera.y_m)
    s.camera.height_above_terrain_m = s.effects.clouds.altitude_m - ground
    return grid(s, heights)


def cloud_plan(ev: Evaluated):
    from rtc_terrain.terrain_model.effects import plan_effects

    return plan_effects(ev.scene, ev.heightmap).clouds


def _cloud_values(ev: Evaluated):
    """(plan, alpha and opacity over the footprint, transmittance on the map's grid)."""
    c = cloud_plan(ev)
    x0, x1, y0, y1 = c.footprint
    x, y = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(y0, y1, 41))
    a, o = c.alpha(x, y), c.opacity(x, y)
    t = c.transmittance(ev.points.reshape(-1, 3))
    for what, v in (("alpha", a), ("opacity", o), ("transmittance", t)):
        assert np.all(np.isfinite(v)), what
        assert v.min() >= 0 and v.max() <= 1, (what, v.min(), v.max())
    for what, v in (("radiance", c.radiance), ("half extent", c.half_extent_m),
                    ("footprint", c.footprint), ("camera", c.camera)):
        assert np.all(np.isfinite(np.asarray(v, np.float64))), what
    return c, a, o, t


def _check_clouds_finite(ev):
    _cloud_values(ev)


def _check_coverage_0(ev):
    c, a, o, t = _cloud_values(ev)
    assert a.max() == 0 and o.max() == 0 and t.min() == 1


def _check_coverage_1(ev):
    c, a, o, t = _cloud_values(ev)
    assert a.min() == 1
    np.testing.assert_allclose(t, np.exp(-c.density), rtol=1e-6)


def _check_density_0(ev):
    c, a, o, t = _cloud_values(ev)
    assert c.opacity_max == 0 and o.max() == 0 and t.min() == 1 and a.max() > 0


def _check_density_huge(ev):
    c, a, o, t = _cloud_values(ev)
    assert c.opacity_max == 1.0
    x, y, _ = c.crossing(ev.points.reshape(-1, 3))
    np.testing.assert_allclose(t, 1.0 - c.alpha(x, y), atol=1e-6)


def _check_no_sun(ev):
    c, a, o, t = _cloud_values(ev)
    assert t.min() == 1 and a.max() > 0


def _check_low_sun(ev):
    c, a, o, t = _cloud_values(ev)
    x0, x1, y0, y1 = c.footprint
    reach = max(abs(v) for v in c.footprint)
    assert reach <= 30.0 * 30.0 + 8.0 and c.fade_start_m >= reach


def _check_inside(ev):
    c, a, o, t = _cloud_values(ev)
    assert c.camera[2] == c.altitude_m and c.half_extent_m >= 1e5


def _check_tiny_features(ev):
    c, a, o, t = _cloud_values(ev)
    assert 0.25 < float(a.mean()) < 0.75        # coverage 0.5 of a pattern below any sample


def _check_huge_features(ev):
    c, a, o, t = _cloud_values(ev)
    assert float(a.max() - a.min()) < 1e-3      # one feature spans the whole footprint


CLOUD_CASES = [
    Case("clouds: coverage 0", _cloud_case(coverage=0.0), _check_coverage_0,
         notes="alpha ≡ 0 (the threshold sits above N's bound): no cloud, transmittance ≡ 1"),
    Case("clouds: coverage 1", _cloud_case(coverage=1.0, density=2.0), _check_coverage_1,
         notes="alpha ≡ 1 at every softness: overcast, the sun dimmed to exp(−density) everywhere"),
    Case("clouds: density 0", _cloud_case(density=0.0), _check_density_0,
         notes="opacity 1 − exp(0) = 0: clouds invisible, transmittance ≡ 1, never 0/0"),
    Case("clouds: density 1e6", _cloud_case(density=1e6), _check_density_huge,
         notes="opacity exactly 1 (exp underflows to 0, no overflow): transmittance = 1 − alpha"),
    Case("clouds: camera inside the layer", _camera_in_layer, _check_inside,
         notes="the camera at the layer's altitude sees it edge-on (nothing nearer than the clip "
               "distance): the plane spans the 100 km cap, all finite"),
    Case("clouds: camera above the layer",
         _cloud_case(camera={"height_above_terrain_m": 60.0, "pitch_deg": -35.0}),
         _check_clouds_finite,
         notes="looking down through the clouds onto the terrain: finite, the clouds in front"),
    Case("clouds: tiny features (1 mm)", _cloud_case(feature_size_m=1e-3), _check_tiny_features,
         notes="1 mm clouds over 8 m: noise inputs beyond 10⁵ wrap as in Cycles; finite, the "
               "mean coverage stays near 0.5"),
    Case("clouds: huge features (1e7 m)", _cloud_case(feature_size_m=1e7), _check_huge_features,
         notes="10 000 km clouds: alpha constant over the footprint (spread < 1e-3), finite"),
    Case("clouds: sun below the horizon", _cloud_case(sun={"elevation_deg": -10.0}),
         _check_no_sun, notes="no sunlight, so no cloud shadow (transmittance ≡ 1); the clouds "
                              "are lit by the ambient light only"),
    Case("clouds: sun 1° above the horizon", _cloud_case(sun={"elevation_deg": 1.0}),
         _check_low_sun, notes="sun-ray offsets capped at 30 × the climb: footprint and plane stay "
                               "bounded; farther shadows fade out with the layer's edge, alike "
                               "in every back end"),
    Case("clouds: layer at the terrain's top", _cloud_case(altitude_m=CLOUD_TOP_M),
         _check_clouds_finite, notes="altitude = the top (20 m) is allowed: the peak touches "
                                     "the layer; finite"),
    Case("clouds: layer below the terrain's top", _cloud_case(altitude_m=12.5),
         error=SceneValidationError, message="effects.clouds.altitude_m: 12.5 is below the "
                                             "terrain's top (20 m", cycles=False,
         notes="rejected when the terrain is known (plan, build, export), naming the field, the "
               "value and the top"),
]
