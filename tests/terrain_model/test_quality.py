"""The auto-quality picker (terrain_model/quality.py).

* On the recorded front (``docs/benchmarks/front.json``): for every preset
  and a range of targets the pick's recorded (predicted) error is ≤ the
  target and no recorded combination that meets the target is cheaper —
  checked against an independent brute-force enumeration of the JSON; an
  unreachable target returns the most accurate combination, flagged.
* The same on a small hand-made front with a known answer.
* The footprint helpers: the footprint formula, the octaves kept, the ray
  march against the analytic distance on a flat map, capping the tree equals
  ``plan_for``'s caps, ``apply_pick``.
* One real render (``render`` mark, 64×40 px as the front): the picked
  settings for a loose target meet it against a higher-sample render.
"""

from __future__ import annotations

import copy
import importlib
import itertools
import json
import math
import pathlib
import sys

import numpy as np
import pytest

from rtc_terrain.terrain_model import quality as Q
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.layers import NoiseParams
from rtc_terrain.terrain_model.scene import Scene
from rtc_terrain.terrain_model.scene_io import load_scene
from rtc_terrain.terrain_model.terrain import load_terrain, plan_for

ROOT = pathlib.Path(__file__).resolve().parents[2]
TARGETS = (0.0005, 0.001, 0.002, 0.003, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1)


def _front():
    if not Q.FRONT_PATH.is_file():
        pytest.skip(f"{Q.FRONT_PATH} not written yet (run benchmarks/run_all.py)")
    return Q.load_front()


def _brute_force(front, preset):
    """(error, seconds, key) of every recorded combination, straight from the JSON."""
    d = front["presets"][preset]
    octaves = d.get("octaves") or [{"option": "full", "rmse": 0.0, "time_ratio": 1.0}]
    mesh = d.get("mesh") or [{"decimate": 1, "rmse": 0.0, "setup_seconds": 0.0}]
    out = []
    for s, o, m in itertools.product(d["samples"], octaves, mesh):
        out.append((s["rmse"] + o["rmse"] + m["rmse"],
                    s["seconds"] * o["time_ratio"] + m["setup_seconds"],
                    (s["samples"], s["adaptive"], s["denoise"], o["option"], m["decimate"])))
    return out


def _key(p):
    return (p.samples, p.adaptive, p.denoise, p.octaves, p.decimate)


# ---------------------------------------------------------------------------
# (a) the recorded front
# ---------------------------------------------------------------------------

def test_front_file_shape():
    front = _front()
    assert front["schema"] == 1 and front["presets"]
    w, h = front["resolution"]
    assert w > 0 and h > 0
    for name, d in front["presets"].items():
        assert d["samples"], name
        assert all(p["rmse"] >= 0 and p["seconds"] > 0 for p in d["samples"]), name
        assert any(p["pareto"] for p in d["samples"]), name


@pytest.mark.parametrize("target", TARGETS)
def test_pick_meets_target_and_is_cheapest_on_the_front(target):
    front = _front()
    for preset in front["presets"]:
        combos = _brute_force(front, preset)
        p = Q.pick(target, preset, front)
        ok = [c for c in combos if c[0] <= target]
        if not ok:
            assert not p.meets_target
            assert math.isclose(p.error, min(c[0] for c in combos), rel_tol=1e-12)
            continue
        assert p.meets_target
        assert p.error <= target, (preset, target, p)
        cheapest = min(c[1] for c in ok)
        assert math.isclose(p.seconds, cheapest, rel_tol=1e-12, abs_tol=1e-15), (preset, target, p)
        # and it is one of the recorded combinations, with its recorded numbers
        assert any(_key(p) == c[2] and math.isclose(p.error, c[0], rel_tol=1e-12) for c in ok)


def test_unreachable_target_returns_most_accurate():
    front = _front()
    preset = next(iter(front["presets"]))
    p = Q.pick(1e-9, preset, front)
    assert not p.meets_target
    assert math.isclose(p.error, min(c[0] for c in _brute_force(front, preset)), rel_tol=1e-12)


def test_looser_target_never_costs_more():
    front = _front()
    for preset in front["presets"]:
        secs = [Q.pick(t, preset, front).seconds for t in TARGETS
                if Q.pick(t, preset, front).meets_target]
        assert secs == sorted(secs, reverse=True), (preset, secs)


# ---------------------------------------------------------------------------
# a hand-made front
# ---------------------------------------------------------------------------

SMALL = {"schema": 1, "resolution": [64, 40], "presets": {"p": {
    "samples": [
        {"samples": 1, "adaptive": False, "denoise": False, "rmse": 0.030, "seconds": 0.1, "pareto": True},
        {"samples": 4, "adaptive": False, "denoise": True, "rmse": 0.012, "seconds": 0.5, "pareto": True},
        {"samples": 16, "adaptive": False, "denoise": False, "rmse": 0.006, "seconds": 1.0, "pareto": True},
        {"samples": 64, "adaptive": True, "denoise": False, "rmse": 0.002, "seconds": 3.0, "pareto": True},
    ],
    "octaves": [
        {"option": "full", "max_colour_octaves": None, "max_bump_octaves": None, "rmse": 0.0, "time_ratio": 1.0},
        {"option": "k2", "max_colour_octaves": 2, "max_bump_octaves": 2, "rmse": 0.003, "time_ratio": 0.5},
    ],
    "mesh": [{"decimate": 1, "rmse": 0.0, "setup_seconds": 1.0},
             {"decimate": 2, "rmse": 0.004, "setup_seconds": 0.2}],
}}}


@pytest.mark.parametrize("target, expected", [
    (0.05, (1, False, False, "k2", 2)),      # 0.030+0.003+0.004, 0.05+0.2 s
    (0.0131, (16, False, False, "k2", 2)),   # 0.006+0.003+0.004, 0.5+0.2 s beats 4 spp (1.5 s)
    (0.0065, (16, False, False, "full", 1)),  # 0.006, 2.0 s vs 64 spp k2 (0.005) 2.5 s
    (0.002, (64, True, False, "full", 1)),
])
def test_small_front(target, expected):
    p = Q.pick(target, "p", SMALL)
    assert _key(p) == expected, p
    assert p.error <= target


def test_pick_rejects_bad_targets():
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            Q.pick(bad, "p", SMALL)
    with pytest.raises(KeyError):
        Q.pick(0.01, "nope", SMALL)


def test_load_front_checks_schema(tmp_path):
    p = tmp_path / "front.json"
    p.write_text(json.dumps({**SMALL, "schema": 2}))
    with pytest.raises(ValueError):
        Q.load_front(p)
    p.write_text(json.dumps(SMALL))
    assert Q.load_front(p)["presets"]["p"]["samples"][0]["samples"] == 1


# ---------------------------------------------------------------------------
# footprint and caps
# ---------------------------------------------------------------------------

def test_pixel_footprint_formula():
    assert math.isclose(Q.pixel_footprint_m(100.0, 90.0, 200), 100.0 * 2.0 / 200)
    assert math.isclose(Q.pixel_footprint_m(10.0, 60.0, 64), 10 * 2 * math.tan(math.pi / 6) / 64)


def test_kept_octaves():
    n = NoiseParams(frequency=0.1, amplitude=1.0, octaves=8, persistence=0.5)
    # wavelengths 10, 5, 2.5, 1.25, 0.625, ...: an octave is finer when 1/f < footprint
    assert Q.kept_octaves(n, 1.0) == 4
    assert Q.kept_octaves(n, 1.2) == 4           # 1/f ≈ 1.25 is not finer than 1.2
    assert Q.kept_octaves(n, 0.01) == 8
    assert Q.kept_octaves(n, 100.0) == 1         # at least one octave is kept
    assert Q.kept_octaves(n, 1.0, frequency_scale=2.0) == 3   # the bump's mimic
    assert Q.kept_octaves(NoiseParams(0.1, 1.0, 0, 0.5), 1.0) == 0


def _flat_scene(pitch=-20.0, height=10.0, fov=60.0, size=401, cell=1.0):
    s = Scene()
    s.camera.x_m, s.camera.y_m = 0.0, 0.0
    s.camera.height_above_terrain_m = height
    s.camera.pitch_deg = pitch
    s.camera.heading_deg = 30.0
    s.camera.fov_deg = fov
    s.image.width, s.image.height = 64, 40
    hm = Heightmap(np.zeros((size, size), np.float32), cell)
    return s, hm


def test_nearest_visible_distance_flat_map():
    s, hm = _flat_scene()
    # the nearest point is on the bottom edge, centre column: the ray leaves the camera
    # |pitch| + atan(tan(fov/2)·h/w) below the horizon
    t = math.tan(math.radians(30.0))
    below = math.radians(20.0) + math.atan(t * 40 / 64)
    expected = 10.0 / math.sin(below)
    got = Q.nearest_visible_distance(s, hm, grid=(65, 41))
    assert math.isclose(got, expected, rel_tol=1e-3), (got, expected)
    # a camera looking up over a flat map sees no terrain
    s.camera.pitch_deg = 45.0
    assert Q.nearest_visible_distance(s, hm, grid=(9, 5)) == math.inf


def test_camera_rays_match_the_heading():
    s, hm = _flat_scene(pitch=0.0)
    o, d = Q.camera_rays(s, hm, grid=(3, 3))
    centre = d[4]
    assert np.allclose(centre, [math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0],
                       atol=1e-12)
    assert math.isclose(o[2], 10.0)


def test_cap_root_equals_plan_caps():
    scene = load_scene(ROOT / "scenes" / "mountains.toml")
    hm = load_terrain(scene)
    for k in (1, 2, 3, 5):
        capped = copy.deepcopy(scene)
        capped.root = Q.cap_root(scene.root, k, k)
        a = plan_for(capped, hm)
        b = plan_for(scene, hm, max_colour_octaves=k, max_bump_octaves=k)
        for la, lb in zip(a.layers, b.layers):
            for ta, tb in zip(la.colour_turbulence, lb.colour_turbulence):
                assert (ta is None) == (tb is None)
                if ta is not None:
                    assert np.array_equal(ta.frequencies, tb.frequencies)
                    assert np.array_equal(ta.amplitudes, tb.amplitudes)
            assert (la.bump is None) == (lb.bump is None)
            if la.bump is not None:
                assert np.array_equal(la.bump.turbulence.frequencies,
                                      lb.bump.turbulence.frequencies)
    assert scene.root.colour_noise.octaves == 4      # the original tree is untouched


def test_footprint_capped_root_drops_only_fine_octaves():
    scene = load_scene(ROOT / "scenes" / "desert.toml")
    root = Q.footprint_capped_root(scene.root, 0.8)
    # colour f 0.1 (wavelengths 10 .. 0.625): 4 of 5 kept; bump f 0.1 × mimic
    assert root.colour_noise.octaves == 4
    expected_bump = Q.kept_octaves(scene.root.bump.noise, 0.8, scene.root.bump.mimic)
    assert root.bump.noise.octaves == expected_bump < scene.root.bump.noise.octaves
    assert Q.footprint_capped_root(scene.root, 1e-6).colour_noise.octaves == 5


def test_apply_pick():
    scene = load_scene(ROOT / "scenes" / "desert.toml")
    hm = load_terrain(scene)
    p = Q.QualityPick("desert", 16, True, True, "k2", 2, 2, 2, 0.01, 1.0)
    out = Q.apply_pick(scene, p)
    assert (out.image.samples, out.image.adaptive_threshold, out.image.denoise,
            out.terrain.decimate) == (16, Q.ADAPTIVE_THRESHOLD, True, 2)
    assert out.root.colour_noise.octaves == 2 and out.root.bump.noise.octaves == 2
    assert scene.root.colour_noise.octaves == 5 and scene.terrain.decimate == 1
    fp = Q.QualityPick("desert", 1, False, False, "footprint", None, None, 1, 0.01, 1.0)
    scene.image.width = 16
    out = Q.apply_pick(scene, fp)
    assert out.image.octaves == "footprint" and out.root == scene.root   # caps in the plan
    width = Q.footprint_for(scene, hm)["footprint_m"]
    plan = plan_for(out, hm)
    assert plan.layers[0].colour_turbulence[2].octaves == Q.kept_octaves(
        scene.root.colour_noise, width) < scene.root.colour_noise.octaves
    assert out.image.adaptive_threshold == 0.0


# ---------------------------------------------------------------------------
# (b) one real render
# ---------------------------------------------------------------------------

#: A loose target: a few 8-bit levels of RMSE.
LOOSE_TARGET = 0.03
#: Samples of the comparison render (another seed than the picked render's).
CHECK_SPP = 256


@pytest.mark.render
def test_picked_samples_meet_a_loose_target(tmp_path):
    pytest.importorskip("bpy")
    pytest.importorskip("OpenImageIO")
    front = _front()
    preset = "desert" if "desert" in front["presets"] else next(iter(front["presets"]))
    path = ROOT / "scenes" / f"{preset}.toml"
    if not Q.front_is_current(front, preset, path):
        pytest.skip(f"{path.name} changed since front.json was measured: rerun "
                    "benchmarks/run_all.py")
    bench = str(ROOT / "benchmarks")
    if bench not in sys.path:
        sys.path.insert(0, bench)
    R = importlib.import_module("_render")
    M = importlib.import_module("_metrics")
    p = Q.pick(LOOSE_TARGET, preset, front)
    assert p.meets_target
    scene = load_scene(path)
    full = load_terrain(scene)
    picked = Q.apply_pick(scene, p, heightmap=full, width_px=front["resolution"][0])
    res = tuple(front["resolution"])
    s = R.Session(preset, res, spec=picked, samples=p.samples, workdir=tmp_path)
    s.set(samples=p.samples, adaptive=p.adaptive, denoise=p.denoise, seed=0)
    img, _ = s.render("picked")
    ref_session = R.Session(preset, res, spec=load_scene(path), samples=CHECK_SPP,
                            workdir=tmp_path)
    ref_session.set(samples=CHECK_SPP, adaptive=False, denoise=False, seed=4242)
    ref, _ = ref_session.render("check")
    rmse = M.compare(M.display(img), M.display(ref))["rmse"]
    # the check render has noise of its own: the front's error at CHECK_SPP (plain) bounds it
    own = min((q["rmse"] for q in front["presets"][preset]["samples"]
               if q["samples"] >= CHECK_SPP and not q["adaptive"] and not q["denoise"]),
              default=0.0)
    print(f"{preset}: pick {p.samples} spp adaptive={p.adaptive} denoise={p.denoise} "
          f"octaves={p.octaves} decimate={p.decimate}: predicted {p.error:.4f}, measured "
          f"{rmse:.4f} against {CHECK_SPP} spp (its own noise ≤ {own:.4f})")
    assert rmse <= LOOSE_TARGET + own, (rmse, p)


def test_a_capped_turbulence_keeps_its_mean():
    """Dropping octaves through the plan adds their mean: the average of T over the terrain
    stays that of the full octaves (within the sampling error), the cap removes detail only;
    dropped without the mean (``keep_mean=False``) T is darker by exactly that mean."""
    import numpy as np

    from rtc_terrain.terrain_model import reference as ref
    from rtc_terrain.terrain_model.plan import MEAN_ABS_NOISE, plan_turbulence

    noise = NoiseParams(0.2, 0.8, 8, 0.6)
    pts = np.random.default_rng(4).uniform(-300, 300, (200_000, 3)).astype(np.float32)
    full = plan_turbulence(noise, np.zeros(3))
    capped = plan_turbulence(noise, np.zeros(3), max_octaves=3)
    dropped = plan_turbulence(noise, np.zeros(3), max_octaves=3, keep_mean=False)
    assert capped.octaves == 3 and dropped.bias == 0
    np.testing.assert_allclose(float(capped.bias),
                               MEAN_ABS_NOISE * float(np.sum(full.amplitudes[3:])), rtol=1e-6)
    t_full, t_cap, t_drop = (ref.turbulence(pts, t).mean() for t in (full, capped, dropped))
    assert abs(t_cap - t_full) < 0.003 * t_full
    assert t_full - t_drop == pytest.approx(float(capped.bias), rel=0.02)


def test_image_octaves_footprint_caps_each_layer_through_plan_for():
    from rtc_terrain.terrain_model import terrain
    from rtc_terrain.terrain_model.errors import SceneValidationError
    from rtc_terrain.terrain_model.scene import validate_scene
    from rtc_terrain.terrain_model.scene_io import dumps_scene, load_scene, loads_scene

    scene = load_scene(ROOT / "scenes" / "mountains_ii.toml")
    scene.image.width = 64                      # coarse pixels: some octaves are sub-pixel
    hm = terrain.load_terrain(scene)
    full = terrain.plan_for(scene, hm)
    scene.image.octaves = "footprint"
    assert loads_scene(dumps_scene(scene)).image.octaves == "footprint"
    capped = terrain.plan_for(scene, hm)
    pairs = [(t, u) for a, b in zip(full.layers, capped.layers)
             for t, u in zip(a.colour_turbulence, b.colour_turbulence) if t is not None]
    fewer = [(t, u) for t, u in pairs if u.octaves < t.octaves]
    assert fewer, "the footprint cap dropped nothing on Mountains II"
    assert all(u.bias > 0 for _, u in fewer)
    assert all(u.bias == 0 for t, u in pairs if u.octaves == t.octaves)
    scene.image.octaves = "half"
    with pytest.raises(SceneValidationError, match="image.octaves"):
        validate_scene(scene)


def test_named_quality_levels_are_target_errors():
    from rtc_terrain.terrain_model.errors import SceneValidationError
    from rtc_terrain.terrain_model.scene import QUALITY_LEVELS, ImageSpec, validate_scene
    from rtc_terrain.terrain_model.scene_io import dumps_scene, load_scene, loads_scene

    assert QUALITY_LEVELS == {"draft": 0.04, "preview": 0.02, "final": 0.01}
    assert ImageSpec(quality="final").target() == (0.01, 0.0)
    assert ImageSpec(max_error=0.03).target() == (0.03, 0.0)
    assert ImageSpec(time_budget_s=5.0).target() == (0.0, 5.0)
    scene = load_scene(ROOT / "scenes" / "desert.toml")
    scene.image.quality = "preview"
    assert loads_scene(dumps_scene(scene)).image.target() == (0.02, 0.0)
    scene.image.quality = "best"
    with pytest.raises(SceneValidationError, match="image.quality"):
        validate_scene(scene)
    scene.image.quality, scene.image.time_budget_s = "draft", 3.0
    with pytest.raises(SceneValidationError, match="choose one"):
        validate_scene(scene)


def test_image_engine_round_trips_and_is_checked():
    from rtc_terrain.terrain_model.errors import SceneValidationError
    from rtc_terrain.terrain_model.scene import ENGINES, validate_scene
    from rtc_terrain.terrain_model.scene_io import dumps_scene, load_scene, loads_scene

    scene = load_scene(ROOT / "scenes" / "default.toml")
    assert scene.image.engine == "cycles" and ENGINES == ("cycles", "eevee", "auto")
    for engine in ENGINES:
        scene.image.engine = engine
        assert loads_scene(dumps_scene(scene)).image.engine == engine
    scene.image.engine = "workbench"
    with pytest.raises(SceneValidationError, match="image.engine: 'workbench'"):
        validate_scene(scene)


# ---------------------------------------------------------------------------
# the near/far octave split
# ---------------------------------------------------------------------------

def _with_octaves(scene, mode, width=320, height=200):
    import dataclasses
    return dataclasses.replace(scene, image=dataclasses.replace(scene.image, octaves=mode,
                                                                width=width, height=height))


def test_near_far_split_where_it_pays():
    """The vista (a low camera over 4 km, eight octaves a layer): a split beyond the nearest
    terrain, far layers with fewer octaves (their means kept), masks untouched, predicted
    cheaper than the footprint cap by at least SPLIT_MIN_SAVING."""
    from rtc_terrain.terrain_model import terrain
    from rtc_terrain.terrain_model.scene_io import load_scene

    scene = _with_octaves(load_scene(ROOT / "benchmarks" / "scenes" / "vista.toml"), "near_far")
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    near = terrain.plan_for(_with_octaves(scene, "footprint"), hm)
    def sig(layers):
        return [[None if t is None else (t.frequencies.tolist(), float(t.bias))
                 for t in (*lp.colour_turbulence, lp.bump and lp.bump.turbulence)]
                for lp in layers]
    assert near.far is None and sig(plan.layers) == sig(near.layers)   # near: footprint cap
    f = plan.far
    assert f is not None
    dist = Q.visible_distances(scene, hm)
    dist = dist[np.isfinite(dist)]
    assert dist.min() < f.start_m < dist.max()
    assert f.end_m == pytest.approx(Q.SPLIT_BAND * f.start_m)
    assert f.predicted_ratio <= 1 - Q.SPLIT_MIN_SAVING
    assert Q.plan_noise_cost(f.layers) < Q.plan_noise_cost(plan.layers)
    for lv in f.levels:
        assert lv.end_m == pytest.approx(Q.SPLIT_BAND * lv.start_m)
        assert lv.footprint_m == pytest.approx(Q.pixel_footprint_m(
            lv.start_m, scene.camera.fov_deg, scene.image.width))
    assert 1 <= len(f.levels) <= Q.SPLIT_MAX_LEVELS
    assert all(b.start_m >= a.end_m for a, b in zip(f.levels, f.levels[1:]))   # bands apart
    costs = [Q.plan_noise_cost(plan.layers)] + [Q.plan_noise_cost(lv.layers) for lv in f.levels]
    assert all(b < a for a, b in zip(costs, costs[1:]))         # each level drops octaves
    for a, b in zip(plan.layers, f.layers):
        assert (a.mask_terms, a.crossover is None) == (b.mask_terms, b.crossover is None)
        for t, u in zip(a.colour_turbulence, b.colour_turbulence):
            if t is not None and u.octaves < t.octaves:
                assert u.bias > t.bias                   # the dropped octaves' mean stays
                assert 1.0 / float(u.frequencies[-1]) >= f.far_footprint_m > 1.0 / float(
                    t.frequencies[u.octaves])
    assert any(f.differs(i, lp) for i, lp in enumerate(plan.layers))
    text = Q.octave_split_text(plan)
    assert text.startswith(f"near/far octave split at {f.start_m:.0f}")
    assert f"×{f.predicted_ratio:.2f}" in text and f"beyond {f.levels[-1].end_m:.0f} m" in text


def test_near_far_declines_where_it_does_not_pay():
    """The default preset at 320×200: its octaves are coarse, a split would save little
    (predicted above 1 − SPLIT_MIN_SAVING) — no split, the footprint cap, and the line says so."""
    import dataclasses

    from rtc_terrain.terrain_model import terrain
    from rtc_terrain.terrain_model.scene_io import load_scene

    scene = _with_octaves(load_scene(ROOT / "scenes" / "default.toml"), "near_far")
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    assert plan.far is None
    assert "no near/far octave split" in Q.octave_split_text(plan)
    planner = terrain.octave_planner(scene, hm)
    forced = Q.octave_split(scene, hm, plan, planner, force=True)
    assert forced is not None and forced.predicted_ratio > 1 - Q.SPLIT_MIN_SAVING
    # a camera that sees no terrain: nothing to split
    sky = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, pitch_deg=60.0))
    assert Q.octave_split(sky, hm, plan, planner, force=True) is None


def test_plan_noise_cost_counts_bump_octaves_three_times():
    from rtc_terrain.terrain_model.layers import BumpParams, Layer, NoiseParams
    from rtc_terrain.terrain_model.plan import plan_scene

    root = Layer("r", colours=[(0.1, 0.1, 0.1), (0.9, 0.8, 0.7), (0.2, 0.3, 0.1), (0.7, 0.9, 0.3)],
                 colour_noise=NoiseParams(0.1, 1.0, 4, 0.5),
                 bump=BumpParams(True, NoiseParams(0.3, 0.5, 5, 0.5), 0.2))
    plan = plan_scene(root, 10.0)
    lp = plan.layers[0]
    colour = sum(t.octaves for t in lp.colour_turbulence if t is not None)
    assert colour >= 4 and lp.bump.turbulence.octaves == 5
    assert Q.plan_noise_cost(plan.layers) == Q.SPLIT_BASE_COST + colour + 15


def test_near_far_is_a_scene_setting():
    from rtc_terrain.terrain_model.scene import validate_scene
    from rtc_terrain.terrain_model.scene_io import dumps_scene, load_scene, loads_scene

    scene = load_scene(ROOT / "scenes" / "default.toml")
    scene.image.octaves = "near_far"
    validate_scene(scene)
    assert loads_scene(dumps_scene(scene)).image.octaves == "near_far"
