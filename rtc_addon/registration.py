"""Register and unregister everything the add-on adds to Blender.

Order: property groups (dependencies first), operators, the UIList, panels,
the file handler — one ``classes`` tuple registered by
``bpy.utils.register_classes_factory`` (unregistered in reverse); then
``bpy.types.Scene.rtc`` and the properties' coverage-preview callback, the
File › Import menu entry, the load handler and a keymap entry (Shift+Alt+C
in the 3D View: coverage preview), each removed again in
:func:`unregister`. The keymap is guarded: ``keyconfigs.addon`` is
None in some background sessions. Existing scenes get the model's default
RTC scene when their settings were never initialised.
"""

from __future__ import annotations

import bpy

from . import (import_menu, operators_render, operators_terrain, operators_tree, presets,
               preview_overlay, properties, ui_lists, ui_panels)
from . import operators_maps

classes = (
    *properties.classes,
    *operators_tree.classes,
    *operators_terrain.classes,
    *operators_render.classes,
    *operators_maps.classes,
    *presets.classes,
    *ui_lists.classes,
    *ui_panels.classes,
    *import_menu.classes,
)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)

_keymaps: list = []


def _register_keymaps():
    wm = bpy.context.window_manager
    kc = wm.keyconfigs.addon if wm is not None else None
    if kc is None:
        return
    km = kc.keymaps.new(name="3D View", space_type="VIEW_3D")
    kmi = km.keymap_items.new(operators_render.RTC_OT_toggle_coverage_preview.bl_idname,
                              type="C", value="PRESS", shift=True, alt=True)
    _keymaps.append((km, kmi))


def _unregister_keymaps():
    for km, kmi in _keymaps:
        try:
            km.keymap_items.remove(kmi)
        except (ReferenceError, RuntimeError):
            pass
    _keymaps.clear()


def _initialise_scenes():
    """Give scenes that never had RTC settings the default scene (if data is writable)."""
    from .convert import ensure_initialised

    try:
        scenes = list(bpy.data.scenes)
    except AttributeError:     # restricted data while Blender starts up
        return None
    for scene in scenes:
        try:
            ensure_initialised(scene.rtc)
        except (AttributeError, RuntimeError):
            return None
    return None


@bpy.app.handlers.persistent
def _load_post(*_args):
    _initialise_scenes()


def register():
    _register_classes()
    properties.register_scene_property()
    presets.register()
    bpy.types.WindowManager.rtc_quality_prediction = bpy.props.StringProperty(
        name="Quality Prediction", description="What the last probe predicted", default="")
    bpy.types.WindowManager.rtc_octave_split = bpy.props.StringProperty(
        name="Octave Split", description="The last build's near/far octave split", default="")
    properties.set_settings_changed_callback(preview_overlay.on_settings_changed)
    for menu, func in import_menu.menus:
        menu.append(func)
    for handler_list, func in preview_overlay.handlers:
        handler_list.append(func)
    bpy.app.handlers.load_post.append(_load_post)
    _register_keymaps()
    _initialise_scenes()
    if not bpy.app.timers.is_registered(_initialise_scenes):
        bpy.app.timers.register(_initialise_scenes, first_interval=0.0)


def unregister():
    if bpy.app.timers.is_registered(_initialise_scenes):
        bpy.app.timers.unregister(_initialise_scenes)
    _unregister_keymaps()
    for handler_list, func in ((bpy.app.handlers.load_post, _load_post),
                               *preview_overlay.handlers):
        while func in handler_list:
            handler_list.remove(func)
    for menu, func in import_menu.menus:
        try:
            menu.remove(func)
        except ValueError:
            pass
    properties.set_settings_changed_callback(None)
    presets.unregister()
    del bpy.types.WindowManager.rtc_quality_prediction
    del bpy.types.WindowManager.rtc_octave_split
    properties.unregister_scene_property()
    _unregister_classes()
    preview_overlay.clear_cache()
