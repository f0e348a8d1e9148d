"""The add-on registered once per test module, and a scene with initialised RTC settings."""

import pytest


@pytest.fixture(scope="module")
def addon():
    import bpy
    import rtc_terrain

    bpy.ops.wm.read_factory_settings(use_empty=True)
    rtc_terrain.register()
    yield
    rtc_terrain.unregister()


@pytest.fixture
def props(addon):
    """The context scene's RTC settings, initialised (one base layer, default values)."""
    import bpy
    from rtc_terrain.rtc_addon import convert

    bpy.ops.wm.read_factory_settings(use_empty=True)
    p = bpy.context.scene.rtc
    convert.ensure_initialised(p)
    return p
