"""Clouds (issue 18) in the model, the RSL/RIB export and the farm (no Blender needed).

* ``[effects.clouds]``: validation names the field and value, the altitude is checked against
  the terrain's top, the section round-trips through the scene writer;
* the :class:`CloudPlan`: absent when off, coverage statistics (``coverage`` is the covered
  fraction; 0 and 1 exact at any softness), the transmittance formula at the sun ray's
  crossing, the wind, the plane covering the sun-shadow footprint;
* the hard-case matrix's cloud cases through the reference (tests/hard_cases.py);
* the export: the cloud files and requests only with clouds, the baked textures equal to the
  reference's alpha at their texel centres;
* ``rtc farm --frames``: every frame its own wind offset.

Cycles: tests/node_groups/test_clouds_cycles.py; Aqsis: tests/rsl_export/test_clouds_aqsis.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rsl_parser as rp
from hard_cases import CLOUD_CASES, evaluate_case
from rtc_terrain.rsl_export import EXPORT_FILES, export_scene
from rtc_terrain.rsl_export import effects as RE
from rtc_terrain.terrain_model.effects import (CLOUD_DETAIL, CLOUD_NOISE_QUANTILES, CLOUD_SLOT,
                                               CLOUD_OFFSET_DIVISOR, cloud_edges, plan_effects)
from rtc_terrain.terrain_model.errors import SceneValidationError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.noise import noise_texture_fac
from rtc_terrain.terrain_model.plan import layer_noise_offset
from rtc_terrain.terrain_model.scene import CameraSpec, ImageSpec, Scene, TerrainSpec, validate_scene
from rtc_terrain.terrain_model.scene_io import dumps_scene, loads_scene

_F32 = np.float32


def ramp_map(rows=33, cols=33, cell=4.0, relief=20.0) -> Heightmap:
    c = np.tile(np.arange(cols), (rows, 1))
    return Heightmap((relief * c / (cols - 1)).astype(np.float32), cell, "ramp", "generated")


def cloud_scene(**clouds) -> Scene:
    s = Scene(name="clouds", terrain=TerrainSpec(path="unused.r16"),
              camera=CameraSpec(x_m=0.0, y_m=-80.0, height_above_terrain_m=10.0, pitch_deg=5.0),
              image=ImageSpec(width=48, height=30, samples=4, denoise=False))
    c = s.effects.clouds
    c.enabled, c.altitude_m, c.feature_size_m = True, 60.0, 40.0
    for k, v in clouds.items():
        setattr(c, k, v)
    return s


# --------------------------------------------------------------------------
# The scene section
# --------------------------------------------------------------------------

@pytest.mark.parametrize("field,value,message", [
    ("enabled", 1, "effects.clouds.enabled: 1 must be true or false"),
    ("altitude_m", 0.0, "effects.clouds.altitude_m: 0.0 must be > 0"),
    ("altitude_m", math.inf, "effects.clouds.altitude_m: inf must be finite"),
    ("coverage", 1.5, "effects.clouds.coverage: 1.5 is outside 0..1"),
    ("density", -1.0, "effects.clouds.density: -1.0 must be ≥ 0"),
    ("softness", -0.1, "effects.clouds.softness: -0.1 is outside 0..1"),
    ("feature_size_m", 0.0, "effects.clouds.feature_size_m: 0.0 must be > 0"),
    ("seed", -3, "effects.clouds.seed: -3 is outside 0..2147483647"),
    ("seed", 1.5, "effects.clouds.seed: 1.5 must be an integer"),
    ("wind_offset_m", (1.0,), "effects.clouds.wind_offset_m: (1.0,) must be an (x, y) pair"),
    ("wind_offset_m", (1.0, math.nan), "effects.clouds.wind_offset_m[1]: nan must be finite"),
    ("wind_m_per_frame", "east", "effects.clouds.wind_m_per_frame: 'east' must be an (x, y)"),
    ("colour", (0.5, 1.2, 0.5), "effects.clouds.colour[1]: 1.2 is outside 0..1"),
])
def test_bad_cloud_fields_are_named_with_their_value(field, value, message):
    with pytest.raises(SceneValidationError) as exc:
        validate_scene(cloud_scene(**{field: value}))
    assert message in str(exc.value)


def test_bad_cloud_field_in_a_file_names_the_file_field_and_value():
    text = dumps_scene(cloud_scene()).replace("coverage = 0.5", "coverage = -2")
    with pytest.raises(SceneValidationError) as exc:
        loads_scene(text, "sky.toml")
    assert str(exc.value).startswith("sky.toml: effects.clouds.coverage: -2 is outside 0..1")


def test_a_layer_below_the_terrain_top_is_one_clear_error():
    hm = ramp_map()
    with pytest.raises(SceneValidationError) as exc:
        plan_effects(cloud_scene(altitude_m=15.0), hm)
    assert exc.value.field == "effects.clouds.altitude_m" and exc.value.value == 15.0
    assert "15.0 is below the terrain's top (20 m above its lowest point)" in str(exc.value)
    assert plan_effects(cloud_scene(altitude_m=20.0), hm).clouds is not None   # at the top: fine
    assert plan_effects(cloud_scene(altitude_m=15.0, enabled=False), hm).clouds is None


def test_clouds_are_off_by_default_and_round_trip_through_toml():
    s = Scene()
    assert s.effects.clouds.enabled is False
    assert plan_effects(s, ramp_map()).clouds is None and not plan_effects(s, ramp_map()).any
    s = cloud_scene(coverage=0.35, density=4.5, softness=0.2, feature_size_m=250.0, seed=7,
                    wind_offset_m=(12.5, -3.0), wind_m_per_frame=(0.5, 0.25),
                    colour=(0.9, 0.92, 0.95))
    text = dumps_scene(s)
    assert "[effects.clouds]" in text and "wind_m_per_frame = [0.5, 0.25]" in text
    back = loads_scene(text)
    assert back.effects.clouds == s.effects.clouds
    assert back.effects == s.effects


# --------------------------------------------------------------------------
# The plan: coverage, edges, transmittance
# --------------------------------------------------------------------------

def test_the_quantile_table_is_the_noises():
    """Re-measure N's percentiles (fewer points than the table's 8 × 400²)."""
    values = []
    g = np.arange(160, dtype=_F32) * _F32(0.377)
    x, y = np.meshgrid(g, g)
    for seed in range(4):
        o = layer_noise_offset(seed, CLOUD_SLOT) / _F32(CLOUD_OFFSET_DIVISOR)
        pts = np.stack([x + o[0], y + o[1], np.full_like(x, o[2])], -1)
        values.append(noise_texture_fac(pts, 1.0, CLOUD_DETAIL, 0.5, 2.0, True).ravel())
    v = np.concatenate(values)
    u = np.arange(1, 32) / 32
    np.testing.assert_allclose(np.quantile(v, u), CLOUD_NOISE_QUANTILES, atol=0.006)
    assert -0.05 < v.min() and v.max() < 1.05


@pytest.mark.parametrize("coverage", [0.1, 0.3, 0.5, 0.75, 0.9])
def test_coverage_is_the_covered_fraction(coverage):
    c = plan_effects(cloud_scene(coverage=coverage, feature_size_m=10.0, seed=3),
                     ramp_map()).clouds
    x, y = np.meshgrid(np.linspace(-600, 600, 300), np.linspace(-600, 600, 300))
    frac = float((c.alpha(x, y) >= 0.5).mean())
    assert abs(frac - coverage) < 0.03, (coverage, frac)


@pytest.mark.parametrize("softness", [0.0, 0.3, 1.0])
def test_coverage_0_and_1_are_exact_at_any_softness(softness):
    hm = ramp_map()
    x, y = np.meshgrid(np.linspace(-300, 300, 120), np.linspace(-300, 300, 120))
    clear = plan_effects(cloud_scene(coverage=0.0, softness=softness), hm).clouds
    overcast = plan_effects(cloud_scene(coverage=1.0, softness=softness), hm).clouds
    assert clear.alpha(x, y).max() == 0.0 and overcast.alpha(x, y).min() == 1.0


def test_softness_widens_the_edge_and_keeps_it_ordered():
    widths = []
    for s in (0.0, 0.1, 0.3, 0.6, 1.0):
        e0, e1 = cloud_edges(0.5, s)
        assert e1 - e0 >= 1e-4 * 0.999 and abs((e0 + e1) / 2 - 0.5) < 1e-3
        widths.append(e1 - e0)
    assert widths == sorted(widths)
    lo = [cloud_edges(c, 0.3)[0] for c in np.linspace(0, 1, 21)]
    assert lo == sorted(lo, reverse=True)                # more coverage, lower threshold


def test_alpha_is_the_smoothstep_of_cycles_noise_texture():
    c = plan_effects(cloud_scene(seed=11, wind_offset_m=(3.0, -7.0)), ramp_map()).clouds
    x = np.array([0.0, 13.0, -250.0, 4000.0])
    y = np.array([0.0, -2.5, 90.0, -1234.5])
    q = np.stack([(x.astype(_F32) + _F32(-3.0)) * c.scale, (y.astype(_F32) + _F32(7.0)) * c.scale,
                  np.zeros(4, _F32)], -1).astype(_F32) + c.offset
    n = noise_texture_fac(q.astype(_F32), scale=1.0, detail=4.0, roughness=0.5, lacunarity=2.0)
    t = np.clip((n - c.edge0) / (c.edge1 - c.edge0), 0, 1)
    np.testing.assert_allclose(c.alpha(x, y), t * t * (3 - 2 * t), atol=1e-6)


def test_the_wind_moves_the_pattern_with_it():
    hm = ramp_map()
    still = plan_effects(cloud_scene(), hm).clouds
    moved = plan_effects(cloud_scene(wind_offset_m=(64.0, -32.0)), hm).clouds
    x, y = np.meshgrid(np.linspace(-100, 100, 50), np.linspace(-100, 100, 50))
    np.testing.assert_allclose(moved.alpha(x + 64.0, y - 32.0), still.alpha(x, y), atol=2e-4)
    assert not np.allclose(moved.alpha(x, y), still.alpha(x, y), atol=0.05)


def test_transmittance_is_one_minus_opacity_where_the_sun_ray_crosses_the_layer():
    s = cloud_scene(density=1.5)
    s.sun.azimuth_deg, s.sun.elevation_deg = 120.0, 40.0
    c = plan_effects(s, ramp_map()).clouds
    rng = np.random.default_rng(1)
    p = np.stack([rng.uniform(-64, 64, 200), rng.uniform(-64, 64, 200), rng.uniform(0, 20, 200)], -1)
    az, el = math.radians(120.0), math.radians(40.0)
    d = np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
    k = (60.0 - p[:, 2]) / d[2]
    cx, cy = p[:, 0] + k * d[0], p[:, 1] + k * d[1]
    want = 1.0 - c.alpha(cx, cy) * (1.0 - math.exp(-1.5))
    np.testing.assert_allclose(c.transmittance(p), want, atol=1e-6)
    assert c.fade(cx, cy).min() == 1.0                  # the footprint is not faded
    above = p.copy()
    above[:, 2] = 61.0
    assert c.transmittance(above).min() == 1.0          # above the layer: full sun


def test_the_plane_covers_the_sun_footprint_and_the_view():
    s = cloud_scene()
    s.sun.elevation_deg = 20.0
    hm = ramp_map()
    c = plan_effects(s, hm).clouds
    ex, ey = hm.extent_m
    corners = np.array([[x, y, z] for x in (-ex / 2, ex / 2) for y in (-ey / 2, ey / 2)
                        for z in (0.0, hm.range_m)])
    cx, cy, hit = c.crossing(corners)
    x0, x1, y0, y1 = c.footprint
    assert hit.all() and (cx >= x0 - 1e-9).all() and (cx <= x1 + 1e-9).all()
    assert (cy >= y0 - 1e-9).all() and (cy <= y1 + 1e-9).all()
    assert c.fade_start_m >= max(abs(v) for v in c.footprint)
    # the camera (50 m below the layer) sees it down to 0.25° above the horizon
    h = c.altitude_m - c.camera[2]
    assert c.half_extent_m >= h / math.tan(math.radians(0.25))


def test_cloud_radiance_is_half_diffuse_half_translucent_plus_ambient():
    s = cloud_scene(colour=(1.0, 1.0, 1.0))
    s.sun.colour, s.sun.strength, s.sun.elevation_deg = (1.0, 1.0, 1.0), 4.0, 30.0
    s.ambient.colour, s.ambient.strength = (1.0, 1.0, 1.0), 0.25
    c = plan_effects(s, ramp_map()).clouds
    np.testing.assert_allclose(c.radiance, 0.5 * 4.0 * 0.5 / math.pi + 0.25, rtol=1e-9)
    np.testing.assert_allclose(c.ambient, 0.25)
    s.effects.sky.kind = "physical"
    fx = plan_effects(s, ramp_map())
    np.testing.assert_allclose(fx.clouds.ambient, 0.0)
    np.testing.assert_allclose(fx.clouds.radiance, 1.0 / math.pi + 0.5 * fx.sky.mean_radiance)


# --------------------------------------------------------------------------
# The hard cases
# --------------------------------------------------------------------------

@pytest.mark.parametrize("case", CLOUD_CASES, ids=lambda c: c.name)
def test_cloud_hard_case_reference(case):
    if case.error is not None:
        from hard_cases import cloud_plan

        ev = evaluate_case(case)
        with pytest.raises(case.error) as err:
            cloud_plan(ev)
        assert case.message in str(err.value)
        return
    case.check(evaluate_case(case))


# --------------------------------------------------------------------------
# The export
# --------------------------------------------------------------------------

def _export(tmp_path, scene, name="out"):
    files = export_scene(scene, tmp_path / name, heightmap=ramp_map(), noise="procedural")
    return files, rp.parse_rib_file(tmp_path / name / "terrain.rib")


def test_export_without_clouds_writes_no_cloud_file_or_request(tmp_path):
    """Clouds switched off (with other settings) export byte for byte as no clouds at all."""
    from rtc_terrain.terrain_model.scene import CloudsSpec

    files, doc = _export(tmp_path, cloud_scene(enabled=False, coverage=0.9, density=7.0), "off")
    assert [f.name for f in files] == list(EXPORT_FILES)
    plain = cloud_scene()
    plain.effects.clouds = CloudsSpec()
    plain_files, _ = _export(tmp_path, plain, "plain")
    for a, b in zip(files, plain_files):
        assert a.read_bytes() == b.read_bytes(), a.name
    text = (tmp_path / "off" / "terrain.rib").read_text()
    assert "rtc_clouds" not in text and '"rtc_sun"' not in text
    assert "view_map" not in (tmp_path / "off" / "rtc_sky.sl").read_text()


def test_export_with_clouds_writes_the_light_the_textures_and_the_requests(tmp_path):
    s = cloud_scene(wind_offset_m=(5.0, 2.0))
    files, doc = _export(tmp_path, s)
    names = [f.name for f in files]
    assert names == list(EXPORT_FILES[:-1]) + [RE.SUN_FILE, RE.CLOUD_SHADOW_TIFF,
                                                RE.CLOUD_VIEW_TIFF, "terrain.rib"]
    pic = doc.picture()
    suns = [r for r in pic.find("LightSource") if r.args[0] == "rtc_sun"]
    assert len(suns) == 1 and not [r for r in pic.find("LightSource")
                                   if r.args[0] in ("shadowdistant", "distantlight")]
    c = plan_effects(s, ramp_map()).clouds
    assert suns[0].param("altitude")[0] == pytest.approx(60.0)
    assert suns[0].param("opacity")[0] == pytest.approx(1 - math.exp(-s.effects.clouds.density))
    imager = pic.one("Imager")
    assert imager.param("view_map") == ["rtc_clouds_view.tex"] or \
        imager.param("view_map")[0] == "rtc_clouds_view.tex"
    np.testing.assert_allclose(imager.param("cloud"), c.radiance, rtol=1e-6)
    made = [r.args[1] for r in doc.find("MakeTexture")]
    assert {"rtc_clouds_shadow.tex", "rtc_clouds_view.tex"} <= set(made)
    sl = (tmp_path / "out" / RE.SUN_FILE).read_text()
    assert "light rtc_sun(" in sl and "solar(to - from, 0.0)" in sl


@pytest.mark.parametrize("which", [0, 1])
def test_baked_cloud_textures_hold_the_reference_alpha(tmp_path, which):
    import OpenImageIO as oiio  # noqa: N813

    s = cloud_scene(seed=5, softness=0.5)
    files, _ = _export(tmp_path, s)
    fx = plan_effects(s, ramp_map())
    tex = RE.cloud_textures(fx, s.image.width, s.image.height)[which]
    img = oiio.ImageBuf(str(tmp_path / "out" / tex.tiff)).get_pixels(oiio.FLOAT)[..., 0]
    assert img.shape == (tex.rows, tex.cols)
    xs, ys = tex.texel_xy()
    want = fx.clouds.alpha(xs[None, :], ys[:, None])
    np.testing.assert_allclose(img, want, atol=1.0 / 65535)
    # the shaders' texture coordinates put every texel centre at (j + ½)/cols, (i + ½)/rows
    st = tex.st(xs[None, :], ys[:, None])
    np.testing.assert_allclose(st[0][0], (np.arange(tex.cols) + 0.5) / tex.cols, atol=1e-9)
    np.testing.assert_allclose(st[1][:, 0], (np.arange(tex.rows) + 0.5) / tex.rows, atol=1e-9)


# --------------------------------------------------------------------------
# The farm: drifting clouds
# --------------------------------------------------------------------------

def _base(tmp_path, **clouds):
    from rtc_terrain.farm.jobs import load_base
    from rtc_terrain.terrain_model.scene_io import save_scene

    s = Scene(name="drift")
    s.image = dataclasses.replace(s.image, width=32, height=20, samples=1)
    c = s.effects.clouds
    c.enabled, c.altitude_m = True, 200.0
    for k, v in clouds.items():
        setattr(c, k, v)
    path = save_scene(s, tmp_path / "drift.toml")
    return load_base(path)


def _path(base):
    from rtc_terrain.farm.camera_path import camera_path_from_dict

    return camera_path_from_dict({"keys": [{"frame": 1, "x_m": -20.0, "y_m": -60.0},
                                           {"frame": 9, "x_m": 20.0, "y_m": -40.0}]})


def test_farm_frames_get_their_own_wind_offsets(tmp_path):
    from rtc_terrain.farm.jobs import effective_scene, plan_frames

    base = _base(tmp_path, wind_offset_m=(10.0, 0.0), wind_m_per_frame=(2.5, -1.0))
    job = plan_frames(base, tmp_path / "out", [1, 2, 9], _path(base))
    winds = [effective_scene(base, t.overrides).effects.clouds.wind_offset_m for t in job.tasks]
    assert winds == [(12.5, -1.0), (15.0, -2.0), (32.5, -9.0)]
    assert len({t.key for t in job.tasks}) == 3
    c1 = plan_effects(effective_scene(base, job.tasks[0].overrides), ramp_map()).clouds
    c2 = plan_effects(effective_scene(base, job.tasks[1].overrides), ramp_map()).clouds
    x, y = np.meshgrid(np.linspace(-300, 300, 40), np.linspace(-300, 300, 40))
    assert not np.allclose(c1.alpha(x, y), c2.alpha(x, y))          # the shadows drift


def test_farm_frames_without_wind_plan_as_before(tmp_path):
    from rtc_terrain.farm.jobs import plan_frames

    base = _base(tmp_path, wind_offset_m=(10.0, 0.0))
    job = plan_frames(base, tmp_path / "out", [1, 2], _path(base))
    for t in job.tasks:
        assert not [o for o in t.overrides if o[0].startswith("effects.")]


def test_the_volume_method_is_validated_planned_and_exported_as_the_plane(tmp_path):
    """``method = "volume"`` (Cycles): planned with its thickness (0 = feature size / 4);
    the RenderMan export draws the plane, byte for byte the plane scene's files."""
    from rtc_terrain.rsl_export import export_scene

    scene = cloud_scene()
    hm = ramp_map()
    scene.effects.clouds.method = "sphere"
    with pytest.raises(SceneValidationError, match="effects.clouds.method"):
        validate_scene(scene)
    scene.effects.clouds.method, scene.effects.clouds.thickness_m = "volume", -1.0
    with pytest.raises(SceneValidationError, match="effects.clouds.thickness_m"):
        validate_scene(scene)
    scene.effects.clouds.thickness_m = 0.0
    fx = plan_effects(scene, hm)
    assert fx.clouds.method == "volume"
    assert fx.clouds.thickness_m == scene.effects.clouds.feature_size_m / 4
    a = export_scene(scene, tmp_path / "volume", heightmap=hm, noise="procedural")
    scene.effects.clouds.method = "plane"
    b = export_scene(scene, tmp_path / "plane", heightmap=hm, noise="procedural")
    assert [p.name for p in a] == [p.name for p in b]
    for p, q in zip(a, b):
        assert p.read_bytes() == q.read_bytes(), p.name
