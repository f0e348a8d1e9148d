"""The sidebar's Effects › Clouds sub-panel and the clouds' scene ⇄ properties round trip.

Drawn with the recording layout of tests/rtc_addon/test_addon_panels.py (every call checked
against Blender's own UILayout API), its labels within the default sidebar width."""

from __future__ import annotations

import importlib.util
import math
import pathlib

import pytest

import bpy

from rtc_terrain.rtc_addon import convert, ui_panels
from rtc_terrain.terrain_model.scene import CloudsSpec, Scene, validate_scene

_spec = importlib.util.spec_from_file_location(
    "_rtc_panel_recorder", pathlib.Path(__file__).with_name("test_addon_panels.py"))
_panels = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_panels)           # the recording UILayout and the label limits
CHECKBOX_CHARS, LABEL_CHARS = _panels.CHECKBOX_CHARS, _panels.LABEL_CHARS
draw_all, props_drawn = _panels.draw_all, _panels.props_drawn

FIELDS = ("altitude_m", "coverage", "density", "softness", "feature_size_m", "seed",
          "colour", "wind_offset_m", "wind_m_per_frame", "method", "thickness_m")


def _clouds_log(props):
    return draw_all(bpy.context)["RTC_PT_effects_clouds"]


def test_the_clouds_panel_is_a_sub_panel_of_effects(props):
    cls = ui_panels.RTC_PT_effects_clouds
    assert cls in ui_panels.classes and cls.is_registered
    assert cls.bl_parent_id == "RTC_PT_effects"
    assert ui_panels.classes.index(cls) > ui_panels.classes.index(ui_panels.RTC_PT_effects)


@pytest.mark.parametrize("enabled", [False, True])
def test_the_clouds_panel_draws_every_field(props, enabled):
    c = props.effects.clouds
    c.enabled = enabled
    log = _clouds_log(props)
    drawn = [name for data, name in props_drawn(log) if data == c]
    assert drawn[0] == "enabled"                     # the header's checkbox
    assert set(drawn[1:]) == set(FIELDS) and len(drawn) == len(FIELDS) + 1


def test_cloud_labels_fit_the_default_sidebar_width(props):
    long = []
    for name, args, kw in _clouds_log(props):
        if name != "prop":
            continue
        data, prop = args
        rna = data.bl_rna.properties[prop]
        text = kw.get("text", rna.name)
        limit = CHECKBOX_CHARS if rna.type == "BOOLEAN" else LABEL_CHARS
        if text and len(text) > limit:
            long.append(text)
    assert not long


def test_clouds_round_trip_through_the_properties(props):
    s = Scene()
    s.effects.clouds = CloudsSpec(enabled=True, altitude_m=812.5, coverage=0.35, density=4.25,
                                  softness=0.15, feature_size_m=333.3, seed=12345,
                                  wind_offset_m=(10.1, -3.3), wind_m_per_frame=(0.7, 0.05),
                                  colour=(0.9, 0.92, 0.95))
    convert.scene_to_props(s, props)
    c = props.effects.clouds
    assert c.enabled and c.seed == 12345 and math.isclose(c.altitude_m, 812.5)
    back = convert.props_to_scene(props)
    assert back.effects.clouds == s.effects.clouds
    validate_scene(back)


def test_edited_cloud_values_read_back_as_typed(props):
    convert.scene_to_props(Scene(), props)
    c = props.effects.clouds
    c.enabled = True
    c.coverage = 0.62
    c.wind_m_per_frame = (1.3, -0.4)
    back = convert.props_to_scene(props).effects.clouds
    assert back.enabled and back.coverage == 0.62 and back.wind_m_per_frame == (1.3, -0.4)
    assert back.altitude_m == CloudsSpec().altitude_m
