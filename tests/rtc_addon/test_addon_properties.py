"""scene.rtc ⇄ model Scene: lossless round trips (presets, edited values, .blend files),
and the scene-file operators rtc.load_scene / rtc.save_scene."""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bpy

from rtc_terrain.rtc_addon import convert, properties
from rtc_terrain.terrain_model import scene_io
from rtc_terrain.terrain_model.generators import GENERATOR_PARAMS, KINDS
from rtc_terrain.terrain_model.layers import Conditions, Layer, NoiseParams, flatten
from rtc_terrain.terrain_model.scene import GeneratorSpec, Scene, TerrainSpec, validate_scene

ROOT = pathlib.Path(__file__).resolve().parents[2]
PRESETS = sorted((ROOT / "scenes").glob("*.toml"))


def model_of(props) -> Scene:
    scene = convert.props_to_scene(props)
    convert.strip_ui(scene.root)
    return scene


def assert_same_scene(a: Scene, b: Scene):
    a = dataclasses.replace(a, source_dir=None)
    b = dataclasses.replace(b, source_dir=None)
    for f in dataclasses.fields(Scene):
        assert getattr(a, f.name) == getattr(b, f.name), f.name
    assert a == b


def test_presets_exist():
    assert len(PRESETS) >= 6


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: p.stem)
def test_preset_round_trip(props, path):
    scene = scene_io.load_scene(path)
    convert.scene_to_props(scene, props)
    back = model_of(props)
    assert_same_scene(back, scene)
    # the layer list is the model's flatten form, depths included
    assert [(item.name, item.depth) for item in props.layers] == \
        [(layer.name, depth) for layer, depth in flatten(scene.root)]
    # and the scene file written from it is the preset's data
    assert scene_io.scene_to_dict(back) == scene_io.scene_to_dict(scene)


def test_default_scene_initialised_on_register(props):
    assert props.initialised
    assert [item.name for item in props.layers] == ["Base"]
    assert_same_scene(model_of(props), Scene())


def test_colour_properties_hold_srgb_directly(props):
    convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "ruapehu.toml"), props)
    item = props.layers[0]
    rna = item.bl_rna.properties["colour_1"]
    assert rna.subtype == "COLOR_GAMMA" and rna.array_length == 3
    assert rna.hard_min == 0.0 and rna.hard_max == 1.0
    # Base c1 = (65, 49, 41) in 8-bit sRGB
    assert tuple(round(v * 255) for v in item.colour_1) == (65, 49, 41)


def test_edited_values_read_back_as_typed(props):
    """A value changed in the UI is no longer the stored double: it reads back as the
    shortest decimal (13.38 stays 13.38, not 13.380000114…), colours snap to k/255."""
    props.layers.add().depth = 1
    item = props.layers[1]
    item.conditions.use_min_height = True
    item.conditions.min_height = 13.38
    item.conditions.crossover_slope = 7.3
    item.colour_2 = (65 / 255, 0.5, 1.0)
    item.ka = 0.1
    back = model_of(props).root.children[0]
    assert back.conditions.min_height == 13.38
    assert back.conditions.crossover_slope == 7.3
    assert back.colours[1] == (65 / 255, 0.5, 1.0)
    assert back.ka == 0.1
    assert scene_io.format_colour(back.colours[1]) == [65 / 255, 0.5, 1.0]
    item.colour_2 = (1.0, 128 / 255, 0.0)
    assert scene_io.format_colour(model_of(props).root.children[0].colours[1]) == "#ff8000"


def test_nice_float():
    assert convert.nice_float(np.float32(13.38)) == 13.38
    assert convert.nice_float(np.float32(1 / 3), exact=1 / 3) == 1 / 3
    assert convert.nice_float(np.float32(0.5), exact=0.7) == 0.5       # stale exact ignored
    assert convert.nice_float(np.float32(65 / 255), colour=True) == 65 / 255
    assert convert.nice_float(0.0) == 0.0


def test_optional_fields_map_to_switches(props):
    spec = TerrainSpec(path="dems/x.r16", format="raw16", generator=None, cell_size_m=10.0,
                       height_scale=0.5, elevation_range_m=(94.0, 195.0), raw_width=87,
                       byte_order="big", flip_ns=True, nodata="reject", subdivision_viewport=0,
                       subdivision_render=3, decimate=2)
    scene = Scene(terrain=spec)
    convert.scene_to_props(scene, props)
    t = props.terrain
    assert (t.path, t.format, t.use_generator, t.use_cell_size, t.use_elevation_range,
            t.raw_width) == ("dems/x.r16", "raw16", False, True, True, 87)
    assert model_of(props).terrain == spec
    t.use_cell_size = False
    t.use_elevation_range = False
    t.raw_width = 0
    t.format = "AUTO"
    t.path = ""
    t.use_generator = True
    back = model_of(props).terrain
    assert (back.cell_size_m, back.elevation_range_m, back.raw_width, back.format, back.path) == \
        (None, None, None, None, None)
    assert back.generator == GeneratorSpec()


def test_generator_params_are_typed_properties(props):
    gen = props.terrain.generator
    for kind in KINDS:
        group = getattr(gen, properties.params_attr(kind))
        for name, (default, lo, hi, _doc) in GENERATOR_PARAMS[kind].items():
            rna = group.bl_rna.properties[name]
            assert rna.type == ("INT" if isinstance(default, int) else "FLOAT"), (kind, name)
            assert rna.hard_min == pytest.approx(lo) and rna.hard_max == pytest.approx(hi)
            assert getattr(group, name) == pytest.approx(default)


def test_generator_params_round_trip_only_the_keys_set(props):
    spec = GeneratorSpec(kind="perlin", width=65, height=33, seed=9, relief_m=12.5,
                         params={"feature_size_m": 90.0, "octaves": 5})
    convert.scene_to_props(Scene(terrain=TerrainSpec(generator=spec)), props)
    assert model_of(props).terrain.generator == spec
    gen = props.terrain.generator
    gen.params_perlin.roughness = 0.45          # the user edits one: now it is set
    assert model_of(props).terrain.generator.params == {"feature_size_m": 90.0, "octaves": 5,
                                                        "roughness": 0.45}
    bpy.ops.rtc.reset_generator_params()
    assert model_of(props).terrain.generator.params == {}
    gen.kind = "subdivide_displace"
    gen.params_subdivide_displace.roughness = 0.6
    assert model_of(props).terrain.generator.params == {"roughness": 0.6}


def test_unknown_generator_params_survive(props):
    spec = GeneratorSpec(kind="perlin", params={"octaves": 6.0, "future_knob": [1, 2]})
    convert.scene_to_props(Scene(terrain=TerrainSpec(generator=spec)), props)
    back = model_of(props).terrain.generator.params
    assert back == {"octaves": 6.0, "future_knob": [1, 2]}
    assert isinstance(back["octaves"], float)


_finite = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
_unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)
_deg = st.floats(min_value=0.0, max_value=90.0, allow_nan=False)
_pos = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)


@st.composite
def _layers(draw):
    def noise():
        return NoiseParams(draw(_pos), draw(st.floats(0.0, 10.0)), draw(st.integers(0, 64)),
                           draw(st.floats(1e-3, 1.0)))

    def layer(i):
        c = Conditions(height_unit=draw(st.sampled_from(["metres", "ratio"])),
                       use_min_height=i > 0 and draw(st.booleans()), min_height=draw(_finite),
                       max_height=draw(_finite), crossover_height=draw(_pos),
                       min_slope=draw(_deg), max_slope=draw(_deg), crossover_slope=draw(_deg),
                       use_crossover_noise=draw(st.booleans()), crossover_noise=noise())
        return Layer(name=f"L{i}", enabled=draw(st.booleans()),
                     colours=[tuple(draw(_unit) for _ in range(3)) for _ in range(4)],
                     colour_noise=noise(), conditions=c, ka=draw(_pos), kd=draw(_pos),
                     noise_seed=draw(st.integers(0, 2**31 - 1)))

    root = layer(0)
    root.enabled = True
    n = draw(st.integers(0, 4))
    for i in range(1, n + 1):
        parent = root
        while parent.children and draw(st.booleans()):
            parent = parent.children[-1]
        parent.children.append(layer(i))
    return root


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(root=_layers(), cam=st.tuples(_finite, _finite, st.floats(-90.0, 90.0), st.floats(1.0, 170.0)))
def test_arbitrary_doubles_round_trip(props, root, cam):
    """Any double (not only short decimals) comes back bit for bit."""
    scene = Scene(root=root)
    scene.camera.x_m, scene.camera.y_m, scene.camera.pitch_deg, scene.camera.fov_deg = cam
    convert.scene_to_props(scene, props)
    assert_same_scene(model_of(props), scene)


def test_blend_save_and_reopen(props, tmp_path):
    scene = scene_io.load_scene(ROOT / "scenes" / "mountains.toml")
    convert.scene_to_props(scene, props)
    props.layers[2].expanded = False
    props.active_layer_index = 2
    blend = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert len(bpy.context.scene.rtc.layers) == 1          # really gone
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    reopened = bpy.context.scene.rtc
    assert_same_scene(model_of(reopened), scene)
    assert reopened.source_dir == scene.source_dir
    assert reopened.active_layer_index == 2
    assert reopened.layers[2].expanded is False


# --------------------------------------------------------------------------
# rtc.load_scene / rtc.save_scene
# --------------------------------------------------------------------------


def test_load_scene_operator(props):
    path = ROOT / "scenes" / "default.toml"
    assert bpy.ops.rtc.load_scene(filepath=str(path)) == {"FINISHED"}
    assert_same_scene(model_of(props), scene_io.load_scene(path))
    assert props.source_dir == str(path.parent)


def test_load_scene_bad_file_is_reported(props, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("schema_version = 1\n[[layers]]\nname = 'x'\ncolours = 3\n")
    before = model_of(props)
    with pytest.raises(RuntimeError, match="colours"):
        bpy.ops.rtc.load_scene(filepath=str(bad))
    assert_same_scene(model_of(props), before)


def test_save_scene_refuses_overwrite_unless_asked(props, tmp_path):
    convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "mountains_ii.toml"), props)
    out = tmp_path / "sub" / "scene.toml"
    out.parent.mkdir()
    assert bpy.ops.rtc.save_scene(filepath=str(out)) == {"FINISHED"}
    first = out.read_text()
    props.camera.heading_deg = 12.5
    with pytest.raises(RuntimeError, match="already exists"):
        bpy.ops.rtc.save_scene(filepath=str(out))
    assert out.read_text() == first
    assert bpy.ops.rtc.save_scene(filepath=str(out), overwrite=True) == {"FINISHED"}
    saved = scene_io.load_scene(out)
    assert saved.camera.heading_deg == 12.5
    # the relative DEM path was rewritten relative to the new folder, and still loads
    from rtc_terrain.terrain_model.terrain import load_terrain, resolve_path

    assert resolve_path(saved.terrain, saved.source_dir).resolve() == \
        (ROOT / "scenes" / "dems" / "jacksboro_fault_tn.r16").resolve()
    assert load_terrain(saved).rows == 344
    expected = dataclasses.replace(model_of(props), terrain=saved.terrain)
    assert_same_scene(saved, expected)


def test_save_scene_rejects_an_invalid_scene(props, tmp_path):
    item = props.layers.add()
    item.depth, item.name = 1, "Rock"
    c = props.layers[1].conditions
    c.use_min_slope = c.use_max_slope = True
    c.min_slope, c.max_slope = 40.0, 20.0
    with pytest.raises(RuntimeError, match="min_slope"):
        bpy.ops.rtc.save_scene(filepath=str(tmp_path / "x.toml"))
    assert not (tmp_path / "x.toml").exists()
    with pytest.raises(Exception):
        validate_scene(model_of(props))


def test_new_scene_operator(props):
    convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "mountains.toml"), props)
    assert bpy.ops.rtc.new_scene() == {"FINISHED"}
    assert_same_scene(model_of(props), Scene())


def test_erosion_round_trips_exactly_and_switches_off(props):
    from rtc_terrain.terrain_model.erosion import ErosionParams

    params = ErosionParams(iterations=321, rain=0.0123456789, talus_deg=33.3, edges="open",
                           seed=7, rain_jitter=0.25)
    scene = Scene(terrain=TerrainSpec(erosion=params))
    convert.scene_to_props(scene, props)
    assert props.terrain.use_erosion and props.terrain.erosion.edges == "open"
    assert model_of(props).terrain.erosion == params                  # doubles exactly
    props.terrain.use_erosion = False
    assert model_of(props).terrain.erosion is None


def test_every_model_field_has_a_property():
    """A model field added later without a property fails here, not silently on save."""
    checks = [(properties.RTC_CameraSettings, "CameraSpec"), (properties.RTC_SunSettings, "SunSpec"),
              (properties.RTC_ErosionSettings, "ErosionParams"),
              (properties.RTC_AmbientSettings, "AmbientSpec"),
              (properties.RTC_ImageSettings, "ImageSpec"),
              (properties.RTC_TerrainSettings, "TerrainSpec"),
              (properties.RTC_ConditionSettings, "Conditions"),
              (properties.RTC_BumpSettings, "BumpParams"),
              (properties.RTC_NoiseSettings, "NoiseParams")]
    from rtc_terrain.terrain_model import erosion, layers, scene as scene_mod

    for cls, name in checks:
        dc = getattr(scene_mod, name, None) or getattr(layers, name, None) or getattr(erosion, name)
        have = set(cls.bl_rna.properties.keys())
        for f in dataclasses.fields(dc):
            if f.name == "generator":
                assert "use_generator" in have
                continue
            assert f.name in have, (cls.__name__, f.name)
    item_props = set(properties.RTC_LayerItem.bl_rna.properties.keys())
    for f in dataclasses.fields(Layer):
        if f.name == "colours":
            assert set(properties.COLOUR_PROPS) <= item_props
        elif f.name != "children":
            assert f.name in item_props, f.name


def test_render_quality_draft_preview_final_are_target_errors(props):
    """Render › Quality: a named target error for Predict and Render (the Target Error and
    Time Budget fields then step aside); round trip through a scene file."""
    from rtc_terrain.rtc_addon import operators_render

    im = props.image
    assert operators_render._image_target(im) == (0.0, 0.0)
    assert not bpy.ops.rtc.predict_quality.poll()
    for name, error in (("draft", 0.04), ("preview", 0.02), ("final", 0.01)):
        im.quality = name
        assert operators_render._image_target(im) == (error, 0.0)
    assert convert.props_to_scene(props).image.quality == "final"
    im.quality, im.max_error = "custom", 0.03
    assert operators_render._image_target(im) == pytest.approx((0.03, 0.0))
