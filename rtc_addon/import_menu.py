"""File › Import › "Heightmap (RTC)" and drag-and-drop of heightmap files.

The menu entry runs ``rtc.import_heightmap`` (a file browser with the
loader's options). Where Blender has ``bpy.types.FileHandler`` (4.1+), a
file handler lets a heightmap be dropped onto the 3D viewport or the outliner:
Blender then invokes the same operator with the file path set, which shows the
options as a dialog.
"""

from __future__ import annotations

import bpy

from .operators_terrain import HEIGHTMAP_EXTENSIONS, RTC_OT_import_heightmap


def menu_func_import(self, context):
    self.layout.operator(RTC_OT_import_heightmap.bl_idname, text="Heightmap (RTC)")


def _poll_drop(context):
    try:
        from bpy_extras.io_utils import poll_file_object_drop
    except ImportError:      # before 4.2
        area = getattr(context, "area", None)
        return area is not None and area.type == "VIEW_3D"
    return poll_file_object_drop(context)


classes = ()
if hasattr(bpy.types, "FileHandler"):
    class RTC_FH_heightmap(bpy.types.FileHandler):
        bl_idname = "RTC_FH_heightmap"
        bl_label = "Heightmap (RTC)"
        bl_import_operator = RTC_OT_import_heightmap.bl_idname
        bl_file_extensions = HEIGHTMAP_EXTENSIONS

        @classmethod
        def poll_drop(cls, context):
            return _poll_drop(context)

    classes = (RTC_FH_heightmap,)

menus = ((bpy.types.TOPBAR_MT_file_import, menu_func_import),)
