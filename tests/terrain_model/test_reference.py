"""The numpy reference: turbulence, smoothstep, masks, tree priority, preview."""

import numpy as np
import pytest

from rtc_terrain.terrain_model import layers as L
from rtc_terrain.terrain_model import plan as P
from rtc_terrain.terrain_model import preview, reference
from rtc_terrain.terrain_model.colour import smoothstep, srgb_to_linear

RNG = np.random.default_rng(42)
PTS = RNG.uniform(-200, 200, (5000, 3)).astype(np.float32)
UP = np.tile(np.array([0, 0, 1], np.float32), (5000, 1))


def tplan(f=0.2, a=0.7, n=4, p=0.5, offset=(0, 0, 0), **kw):
    return P.plan_turbulence(L.NoiseParams(f, a, n, p), np.array(offset, np.float32), **kw)


@pytest.mark.parametrize("p", [0.5, 0.9, 1.0, 1e-3])
def test_turbulence_bounds(p):
    tp = tplan(0.3, 0.7, 6, p, max_coordinate_m=300)
    t = reference.turbulence(PTS, tp)
    bound = 0.7 * (1 - p ** tp.octaves) / (1 - p) if p != 1.0 else 0.7 * tp.octaves
    assert t.dtype == np.float32 and np.all(np.isfinite(t))
    assert t.min() >= 0.0 and t.max() <= bound * (1 + 1e-6)
    assert t.max() > 0.2 * bound  # not degenerate


def test_turbulence_matches_the_formula_octave_by_octave():
    from rtc_terrain.terrain_model.noise import noise3
    tp = tplan(0.09, 0.7, 5, 0.5, offset=(10, -20, 30))
    expect = np.zeros(len(PTS))
    f, a = 0.09, 0.7
    for _ in range(5):
        expect += a * np.abs(2 * noise3((PTS.astype(np.float64) + (10, -20, 30)) * f) - 1)
        f, a = f / 0.5, a * 0.5
    np.testing.assert_allclose(reference.turbulence(PTS, tp), expect, atol=2e-5)


def test_turbulence_switched_off_cases_are_exact_zero():
    assert tplan(a=0.0) is None and tplan(n=0) is None
    np.testing.assert_array_equal(reference.turbulence(PTS, None), 0.0)


def test_extreme_persistence_caps_octaves_with_a_warning():
    tp = tplan(1.0, 0.7, 64, 1e-6, max_coordinate_m=1e4)
    assert tp.octaves == 1 and "dropped" in tp.warnings[0]
    tp = tplan(0.01, 0.7, 64, 0.5, max_coordinate_m=1e4)
    assert tp.octaves < 64 and np.all(np.isfinite(tp.frequencies))
    assert np.all(np.isfinite(reference.turbulence(PTS, tp)))


def test_smoothstep_zero_width_is_a_hard_step():
    x = np.array([-1, 0, 1e-7, 0.5, 1], np.float32)
    np.testing.assert_array_equal(smoothstep(0.5, 0.5, x), [0, 0, 0, 1, 1])
    s = smoothstep(0.0, 1.0, x)
    np.testing.assert_allclose(s, [0, 0, 3e-14, 0.5, 1], atol=1e-7)
    assert np.all(np.isfinite(smoothstep(np.float32(3), np.float32(3), x)))


def layer_with(**c):
    return L.Layer(name="X", conditions=L.Conditions(**c))


def test_masks_exactly_at_their_limits():
    lp = P.plan_layer(layer_with(use_min_height=True, min_height=10, crossover_height=4,
                                 use_max_slope=True, max_slope=30, crossover_slope=10),
                      1, 1, 0, 100.0, 1e3)
    h = np.array([9.999, 10, 12, 14, 20], np.float32)
    s = np.zeros(5, np.float32)
    m = reference.layer_mask(lp, np.zeros((5, 3), np.float32), h, s)
    np.testing.assert_allclose(m, [0, 0, 0.5, 1, 1], atol=1e-6)
    s2 = np.array([0, 20, 25, 30, 31], np.float32)
    m2 = reference.layer_mask(lp, np.zeros((5, 3), np.float32), np.full(5, 50, np.float32), s2)
    np.testing.assert_allclose(m2, [1, 1, 0.5, 0, 0], atol=1e-6)


def test_zero_crossover_masks_are_hard_steps_including_equality():
    lp = P.plan_layer(layer_with(use_min_height=True, min_height=10, use_max_height=True,
                                 max_height=20), 1, 1, 0, 100.0, 1e3)
    assert all(t.hard for t in lp.mask_terms)
    h = np.array([9.99, 10, 15, 19.99, 20], np.float32)
    m = reference.layer_mask(lp, np.zeros((5, 3), np.float32), h, np.zeros(5, np.float32))
    np.testing.assert_array_equal(m, [0, 1, 1, 1, 0])


def test_ratio_heights_on_a_flat_map_do_not_divide_by_zero():
    lp = P.plan_layer(layer_with(height_unit="ratio", use_min_height=True, min_height=0.5,
                                 crossover_height=0.2), 1, 1, 0, 0.0, 1e3)
    m = reference.layer_mask(lp, np.zeros((3, 3), np.float32), np.zeros(3, np.float32),
                             np.zeros(3, np.float32))
    assert np.all(np.isfinite(m)) and np.all(m == 1.0)  # min 0 m, hard step, h = 0 ≥ 0


def test_slope_of_exactly_0_and_90_degrees():
    n = np.array([[0, 0, 1], [1, 0, 0], [0, 0, -1], [0, 1, 1e-9]], np.float32)
    np.testing.assert_allclose(reference.slope_degrees(n), [0, 90, 0, 90], atol=1e-5)


def test_crossover_noise_moves_the_edge_in_metres_and_degrees():
    lay = layer_with(use_min_height=True, min_height=10, crossover_height=1,
                     use_crossover_noise=True,
                     crossover_noise=L.NoiseParams(0.05, 5.0, 3, 0.5))
    lp = P.plan_layer(lay, 1, 1, 0, 100.0, 1e3)
    rn = reference.turbulence(PTS, lp.crossover)
    h = np.full(len(PTS), 12.0, np.float32)
    m = reference.layer_mask(lp, PTS, h, np.zeros(len(PTS), np.float32))
    # where the noise lifts the band above 12 m the layer disappears
    assert np.all(m[rn > 2.0] == 0) and np.all(m[rn < 1.0] == 1)


def colour_layer(name, rgb, **cond):
    return L.Layer(name=name, colours=[rgb] * 4, conditions=L.Conditions(**cond))


def evaluate_tree(root, pts, normals):
    plan = P.plan_scene(root, 100.0, 1e3)
    return plan, reference.evaluate(plan, pts, normals)


def test_tree_priority_later_sibling_child_and_ancestor_limits():
    base = colour_layer("base", (0, 0, 0))
    a = colour_layer("A", (1, 0, 0))
    b = colour_layer("B", (0, 1, 0), use_min_height=True, min_height=50)
    child = colour_layer("A child", (0, 0, 1))          # no own limits
    a_limited = colour_layer("A", (1, 0, 0), use_max_height=True, max_height=30)
    a_limited.children = [child]
    base.children = [a_limited, b]
    pts = np.array([[0, 0, 10], [0, 0, 40], [0, 0, 60]], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (3, 1))
    plan, res = evaluate_tree(base, pts, nrm)
    lin = lambda c: srgb_to_linear(np.array(c, float))
    # h=10: A allowed, its child wins over it; h=40: nothing but base; h=60: B
    np.testing.assert_allclose(res.unlit[0], lin((0, 0, 1)), atol=1e-6)
    np.testing.assert_allclose(res.unlit[1], lin((0, 0, 0)), atol=1e-6)
    np.testing.assert_allclose(res.unlit[2], lin((0, 1, 0)), atol=1e-6)
    # later sibling wins where both show
    base2 = colour_layer("base", (0, 0, 0))
    base2.children = [colour_layer("A", (1, 0, 0)), colour_layer("B", (0, 1, 0))]
    _, res2 = evaluate_tree(base2, pts, nrm)
    np.testing.assert_allclose(res2.unlit, np.tile(lin((0, 1, 0)), (3, 1)), atol=1e-6)
    # the child's effective mask is its ancestors' too
    assert res.effective[2].tolist() == [1, 0, 0]


def test_disabled_layer_hides_its_subtree():
    base = colour_layer("base", (0, 0, 0))
    a = colour_layer("A", (1, 0, 0))
    a.enabled = False
    a.children = [colour_layer("A1", (0, 0, 1))]
    base.children = [a]
    plan = P.plan_scene(base, 10.0)
    assert [lp.name for lp in plan.layers] == ["base"]


def test_plan_builds_only_what_is_needed():
    one = L.Layer(name="flat", colours=[(0.2, 0.3, 0.4)] * 4, bump=L.BumpParams(enabled=False))
    lp = P.plan_layer(one, 0, 0, -1, 10, 1e3, is_root=True)
    assert lp.constant_colour and lp.bump is None and lp.mask_terms == () and lp.crossover is None
    two = L.Layer(colours=[(0, 0, 0), (0, 0, 0), (1, 1, 1), (1, 1, 1)])
    lp2 = P.plan_layer(two, 1, 1, 0, 10, 1e3)
    t1, t2, t3 = lp2.colour_turbulence
    assert t1 is None and t2 is None and t3 is not None
    lp3 = P.plan_layer(layer_with(use_crossover_noise=True), 1, 1, 0, 10, 1e3)
    assert lp3.crossover is None and lp3.mask_terms == ()  # noise without limits: nothing
    colours = reference.layer_colour(lp2, PTS)
    assert np.all((colours >= 0) & (colours <= 1))


def test_layer_offsets_are_fixed_and_distinct():
    offs = [P.layer_noise_offset(7, s) for s in range(5)]
    assert len({tuple(o) for o in offs}) == 5
    np.testing.assert_array_equal(P.layer_noise_offset(7, 2), offs[2])
    assert all(np.all(np.abs(o) <= 500) for o in offs)


def test_bump_normal_tilts_against_the_gradient_and_stays_unit():
    lay = L.Layer(bump=L.BumpParams(True, L.NoiseParams(0.3, 0.7, 3, 0.5), 0.5))
    lp = P.plan_layer(lay, 0, 0, -1, 10, 1e3, is_root=True)
    n = reference.bump_normal(lp, PTS[:500], UP[:500])
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    assert np.mean(np.abs(n[:, :2])) > 1e-3
    flat = P.plan_layer(L.Layer(bump=L.BumpParams(enabled=False)), 0, 0, -1, 10, 1e3, is_root=True)
    np.testing.assert_array_equal(reference.bump_normal(flat, PTS[:5], UP[:5]), UP[:5])


def test_coverage_preview_colours_full_and_band():
    heights = np.tile(np.linspace(0, 40, 41, dtype=np.float32), (5, 1))
    pts, nrm = reference.grid_points_normals(heights, 1.0)
    base = L.Layer(name="base")
    base.children = [layer_with(use_min_height=True, min_height=10, crossover_height=10)]
    plan = P.plan_scene(base, 40.0)
    img = preview.coverage_preview(plan, 1, pts, nrm, (0, 0, 1))
    assert img.shape == (5, 41, 3) and img.dtype == np.uint8
    row = img[2]
    assert np.all(row[:10, 0] == row[:10, 1])               # below: plain grey
    assert np.all(row[21:, 0] > row[21:, 1] + 60)           # full: red
    band = row[11:20]
    assert np.all(band[:, 1] > row[25, 1] + 20)             # band: orange (more green than red)


def test_only_visible_evaluation_gives_the_same_resolved_colours():
    base = L.Layer(name="base", colours=[(0.2, 0.1, 0), (0.3, 0.3, 0.1), (0.1, 0.2, 0.1), (0.4, 0.3, 0.2)])
    base.children = [L.Layer(name="hi", colours=[(1, 1, 1), (0.9, 0.9, 0.9), (1, 1, 1), (0.8, 0.8, 0.8)],
                             conditions=L.Conditions(use_min_height=True, min_height=0, crossover_height=50))]
    plan = P.plan_scene(base, 200.0, 1e3)
    pts = PTS[:2000].copy()
    pts[:, 2] = np.abs(pts[:, 2])
    light = reference.LightingSetup(np.array([0.3, 0.2, 0.93], np.float32),
                                    np.array([4, 4, 4], np.float32), np.array([0.2, 0.2, 0.3], np.float32))
    full = reference.evaluate(plan, pts, UP[:2000], light)
    lazy = reference.evaluate(plan, pts, UP[:2000], light, only_visible=True)
    np.testing.assert_allclose(lazy.unlit, full.unlit, atol=1e-6)
    np.testing.assert_allclose(lazy.lit, full.lit, atol=1e-6)
    hidden = reference.visible_weights(plan, full.effective)[0] == 0
    assert hidden.any() and np.all(lazy.colours[0][hidden] == 0)
