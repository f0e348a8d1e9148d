"""The sidebar's *Export Maps*: the terrain's maps for other tools (``terrain_model.maps``).

The same function as ``rtc export-maps`` (the sidebar's settings become a model scene
with ``convert``, via ``operators_terrain.model_scene``): height, flow, curvature,
aspect, exposure (and deposition when eroded) as float EXRs, each layer's visible
weight as a 16-bit PNG, ``weights.json`` — atomically; an existing file is replaced
only with *Overwrite*. A ``//`` folder in a file never saved goes to ``~/RTC Terrain``
(``operators_render.output_path``; the report says so).
"""

from __future__ import annotations

import bpy
from bpy.props import StringProperty

from ..terrain_model.errors import RTCError
from .operators_render import OVERWRITE_FIX, output_path
from .operators_terrain import model_scene, rtc_scene_poll
from .progress import progress
from .properties import _BLEND_RELATIVE

#: Progress steps of one export (terrain, fields, aspect, weights, writing).
_STEPS = 8


class RTC_OT_export_maps(bpy.types.Operator):
    """Export the terrain's maps for other tools: height (metres), flow, curvature, aspect, exposure (and deposition when eroded) as float EXRs, and each layer's weight as a 16-bit PNG splat map"""

    bl_idname = "rtc.export_maps"
    bl_label = "Export Maps"
    bl_options = {"REGISTER"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH",
                              options={"SKIP_SAVE"} | _BLEND_RELATIVE,
                              description="Maps folder (default: the RTC maps setting)")

    @classmethod
    def poll(cls, context):
        if not rtc_scene_poll(cls, context):
            return False
        if not (context.scene.rtc.maps_dir or "").strip():
            cls.poll_message_set("Set a maps folder first")
            return False
        return True

    def execute(self, context):
        from ..terrain_model.maps import export_maps

        props = context.scene.rtc
        out, remark = output_path(self.directory or props.maps_dir)
        try:
            with progress(context, "exporting maps", _STEPS) as step:
                count = [0]

                def say(text):
                    count[0] += 1
                    step(min(count[0], _STEPS), text)

                result = export_maps(model_scene(props), out, overwrite=props.maps_overwrite,
                                     progress=say, overwrite_fix=OVERWRITE_FIX)
        except (RTCError, OSError, ValueError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        for w in result.warnings:
            self.report({"WARNING"}, str(w))
        self.report({"INFO"}, f"Exported {len(result.files)} map files "
                              f"({len(result.layers)} layer weights) into {out}{remark}")
        return {"FINISHED"}


classes = (RTC_OT_export_maps,)

__all__ = ["classes", "RTC_OT_export_maps"]
