"""The sidebar: 3D View › N › "RTC".

Panels, top to bottom: Scene (file load/save), Terrain (import, generate,
mesh), Layers (the tree), Selected Layer with Colours, Bump and Conditions
sub-panels, Camera, Sun, Ambient, Effects, Render (image settings, Build,
Render, Export RSL/RIB, Export Maps). ``draw`` only reads data and uses module functions
(no panel methods), so a test can call it with a recording layout.
"""

from __future__ import annotations

import textwrap

import bpy

from ..terrain_model.generators import GENERATOR_PARAMS
from .ui_lists import has_children

CATEGORY = "RTC"
#: Characters a line and lines shown of the scene's notes.
NOTES_WIDTH = 40
NOTES_LINES = 12


def _props(context):
    scene = getattr(context, "scene", None)
    return getattr(scene, "rtc", None) if scene is not None else None


def _has_layers(context) -> bool:
    props = _props(context)
    return props is not None and len(props.layers) > 0


def _active_layer(context):
    props = _props(context)
    if props is None:
        return None
    i = props.active_layer_index
    return props.layers[i] if 0 <= i < len(props.layers) else None


def _split(layout):
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


def _noise(layout, noise, heading):
    col = layout.column(align=True, heading=heading)
    col.prop(noise, "frequency")
    col.prop(noise, "amplitude")
    col.prop(noise, "octaves")
    col.prop(noise, "persistence")
    return col


def _toggle_value(layout, data, use, value, heading, active=True):
    row = layout.row(align=True, heading=heading)
    row.prop(data, use, text="")
    sub = row.row(align=True)
    sub.active = bool(getattr(data, use)) and active
    sub.prop(data, value, text="")
    return row


class _RTCPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY


class _SceneSectionPanel(_RTCPanel):
    """A panel that shows only once the scene has its layer list."""

    @classmethod
    def poll(cls, context):
        return _has_layers(context)


class RTC_PT_scene(_RTCPanel, bpy.types.Panel):
    bl_label = "RTC Scene"
    bl_idname = "RTC_PT_scene"

    def draw(self, context):
        layout = self.layout
        props = _props(context)
        if props is None:
            layout.label(text="No scene", icon="ERROR")
            return
        if not len(props.layers):
            layout.label(text="No RTC settings in this scene yet", icon="INFO")
            layout.operator("rtc.new_scene", icon="ADD")
            layout.operator("rtc.load_scene", icon="FILE_FOLDER")
            return
        layout.prop(props, "name", text="Name")
        row = layout.row(align=True)
        row.operator("rtc.load_scene", text="Load", icon="FILE_FOLDER")
        row.operator("rtc.save_scene", text="Save", icon="FILE_TICK")
        row.operator("rtc.new_scene", text="", icon="FILE_NEW")
        # the three actions, reachable without scrolling (their settings: Render below)
        row = layout.row(align=True)
        row.scale_y = 1.3
        row.operator("rtc.build_terrain", text="Build", icon="MATERIAL")
        row.operator("rtc.render_image", text="Render", icon="RENDER_STILL")
        row.operator("rtc.export_rsl", text="Export", icon="EXPORT")


class RTC_PT_scene_notes(_RTCPanel, bpy.types.Panel):
    bl_label = "Notes"
    bl_idname = "RTC_PT_scene_notes"
    bl_parent_id = "RTC_PT_scene"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _has_layers(context) and bool(_props(context).notes.strip())

    def draw(self, context):
        col = self.layout.column(align=True)
        text = " ".join(_props(context).notes.split())
        for line in textwrap.wrap(text, NOTES_WIDTH)[:NOTES_LINES]:
            col.label(text=line)


class RTC_PT_presets(_RTCPanel, bpy.types.Panel):
    bl_label = "Presets"
    bl_idname = "RTC_PT_presets"
    bl_parent_id = "RTC_PT_scene"

    def draw(self, context):
        layout = self.layout
        wm = context.window_manager
        layout.template_icon_view(wm, "rtc_preset", show_labels=True, scale=6.0,
                                  scale_popup=5.0)
        layout.operator("rtc.load_preset", text="Load Preset", icon="IMPORT")


class RTC_PT_terrain(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Terrain"
    bl_idname = "RTC_PT_terrain"

    def draw(self, context):
        layout = self.layout
        props = _props(context)
        row = layout.row(align=True)
        row.operator("rtc.import_heightmap", text="Import…", icon="IMPORT")
        row.operator("rtc.generate_terrain", text="Generate", icon="PLAY")
        _split(layout).prop(props, "terrain_object", text="Object")


class _TerrainSubPanel(_SceneSectionPanel):
    bl_parent_id = "RTC_PT_terrain"


class RTC_PT_terrain_file(_TerrainSubPanel, bpy.types.Panel):
    bl_label = "Heightmap File"
    bl_idname = "RTC_PT_terrain_file"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = _split(self.layout)
        t = _props(context).terrain
        layout.prop(t, "path", text="File")
        if t.path:
            sub = layout.column(align=True)
            sub.prop(t, "format")
            sub.prop(t, "raw_width")
            sub.prop(t, "byte_order")
            sub.prop(t, "nodata")
            _toggle_value(sub, t, "use_elevation_range", "elevation_range_m", "Elevation")


class RTC_PT_terrain_generator(_TerrainSubPanel, bpy.types.Panel):
    bl_label = "Generator"
    bl_idname = "RTC_PT_terrain_generator"

    def draw(self, context):
        layout = _split(self.layout)
        t = _props(context).terrain
        g = t.generator
        col = layout.column()
        col.active = not t.path
        col.prop(g, "kind")
        sub = col.column(align=True)
        sub.prop(g, "width")
        sub.prop(g, "height")
        row = col.row(align=True)
        row.prop(g, "seed")
        op = row.operator("rtc.generate_terrain", text="", icon="FILE_REFRESH")
        op.new_seed = True
        col.prop(g, "relief_m")
        params = g.active_params
        sub = col.column(align=True)
        for name in GENERATOR_PARAMS[g.kind]:
            sub.prop(params, name)
        row = col.row(align=True)
        row.operator("rtc.generate_terrain", text="Generate", icon="PLAY")
        row.operator("rtc.reset_generator_params", text="", icon="LOOP_BACK")


class RTC_PT_terrain_mesh(_TerrainSubPanel, bpy.types.Panel):
    bl_label = "Scale and Mesh"
    bl_idname = "RTC_PT_terrain_mesh"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = _split(self.layout)
        t = _props(context).terrain
        col = layout.column()
        col.prop(t, "height_scale")
        _toggle_value(col, t, "use_cell_size", "cell_size_m", "Cell Size")
        if t.use_cell_size:
            _toggle_value(col, t, "use_cell_size_y", "cell_size_y_m", "N-S Cell")
        col.prop(t, "flip_ns")
        sub = col.column(align=True)
        sub.prop(t, "subdivision_viewport", text="Subdivision")
        sub.prop(t, "subdivision_render", text="Render")
        col.prop(t, "decimate")
        col.prop(t, "mesh")


class RTC_PT_terrain_erosion(_TerrainSubPanel, bpy.types.Panel):
    bl_label = "Erosion"
    bl_idname = "RTC_PT_terrain_erosion"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(_props(context).terrain, "use_erosion", text="")

    def draw(self, context):
        layout = _split(self.layout)
        t = _props(context).terrain
        e = t.erosion
        layout.active = t.use_erosion
        col = layout.column(align=True)
        for name in ("iterations", "rain", "evaporation", "capacity", "erosion_rate",
                     "deposition_rate"):
            col.prop(e, name)
        col = layout.column(align=True)
        for name in ("thermal_iterations", "talus_deg", "thermal_rate"):
            col.prop(e, name)
        col = layout.column(align=True)
        for name in ("edges", "seed", "rain_jitter", "min_slope", "time_step", "gravity"):
            col.prop(e, name)
        layout.operator("rtc.generate_terrain" if not t.path else "rtc.build_terrain",
                        text="Apply", icon="FILE_REFRESH")


class RTC_PT_layers(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Layers"
    bl_idname = "RTC_PT_layers"


    def draw(self, context):
        layout = self.layout
        props = _props(context)
        row = layout.row()
        row.template_list("RTC_UL_layers", "", props, "layers", props, "active_layer_index",
                          rows=6)
        col = row.column(align=True)
        col.operator("rtc.add_child_layer", text="", icon="ADD")
        col.operator("rtc.add_sibling_layer", text="", icon="DUPLICATE")
        col.operator("rtc.remove_layer", text="", icon="REMOVE")
        col.separator()
        col.operator("rtc.move_layer_up", text="", icon="TRIA_UP")
        col.operator("rtc.move_layer_down", text="", icon="TRIA_DOWN")
        col.separator()
        col.operator("rtc.indent_layer", text="", icon="FORWARD")
        col.operator("rtc.outdent_layer", text="", icon="BACK")
        layout.operator("rtc.toggle_coverage_preview",
                        text="Hide Coverage" if props.coverage_preview else "Show Coverage",
                        icon="HIDE_OFF" if props.coverage_preview else "HIDE_ON",
                        depress=bool(props.coverage_preview))


class RTC_PT_layer(_RTCPanel, bpy.types.Panel):
    bl_label = "Selected Layer"
    bl_idname = "RTC_PT_layer"

    @classmethod
    def poll(cls, context):
        return _active_layer(context) is not None

    def draw(self, context):
        layout = _split(self.layout)
        props = _props(context)
        item = _active_layer(context)
        col = layout.column()
        col.prop(item, "name")
        col.prop(item, "enabled")
        col.prop(item, "noise_seed")
        sub = col.column(align=True)
        sub.prop(item, "ka")
        sub.prop(item, "kd")
        i = props.active_layer_index
        if i == 0:
            col.label(text="Base layer: covers everywhere", icon="INFO")
        elif has_children(props.layers, i):
            col.label(text="Its children show only where it does", icon="INFO")


class _LayerSubPanel(_RTCPanel):
    bl_parent_id = "RTC_PT_layer"

    @classmethod
    def poll(cls, context):
        return _active_layer(context) is not None


class RTC_PT_layer_colours(_LayerSubPanel, bpy.types.Panel):
    bl_label = "Colours"
    bl_idname = "RTC_PT_layer_colours"

    def draw(self, context):
        layout = _split(self.layout)
        item = _active_layer(context)
        col = layout.column(align=True)
        for k in range(1, 5):
            col.prop(item, f"colour_{k}")
        _noise(layout, item.colour_noise, "Colour Noise")


class RTC_PT_layer_bump(_LayerSubPanel, bpy.types.Panel):
    bl_label = "Bump"
    bl_idname = "RTC_PT_layer_bump"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        item = _active_layer(context)
        self.layout.prop(item.bump, "enabled", text="")

    def draw(self, context):
        layout = _split(self.layout)
        b = _active_layer(context).bump
        layout.active = b.enabled
        col = layout.column(align=True)
        col.prop(b, "size_m")
        col.prop(b, "bumpiness")
        col.prop(b, "mimic")
        _noise(layout, b.noise, "Bump Noise")


class RTC_PT_layer_conditions(_LayerSubPanel, bpy.types.Panel):
    bl_label = "Conditions"
    bl_idname = "RTC_PT_layer_conditions"

    def draw(self, context):
        layout = self.layout
        props = _props(context)
        if props.active_layer_index == 0:
            layout.label(text="The base layer covers everywhere", icon="INFO")
            return
        c = _active_layer(context).conditions
        row = layout.row(align=True)
        row.prop(c, "height_unit", expand=True)
        layout = _split(layout)
        # the unit on a line of its own: labels stay short enough for the sidebar's width
        unit = {"ratio": "ratio of the relief", "above_water": "metres above the water"}.get(
            c.height_unit, "metres")
        layout.label(text=f"Height, {unit}")
        col = layout.column(align=True)
        _toggle_value(col, c, "use_min_height", "min_height", "Min Height")
        _toggle_value(col, c, "use_max_height", "max_height", "Max Height")
        sub = col.row(align=True)
        sub.active = c.use_min_height or c.use_max_height
        sub.prop(c, "crossover_height", text="Crossover")
        layout.label(text="Slope, degrees")
        col = layout.column(align=True)
        _toggle_value(col, c, "use_min_slope", "min_slope", "Min Slope")
        _toggle_value(col, c, "use_max_slope", "max_slope", "Max Slope")
        sub = col.row(align=True)
        sub.active = c.use_min_slope or c.use_max_slope
        sub.prop(c, "crossover_slope", text="Crossover")
        layout.prop(c, "use_crossover_noise")
        col = _noise(layout, c.crossover_noise, "Crossover Noise")
        col.active = c.use_crossover_noise
        layout.operator("rtc.toggle_coverage_preview",
                        text="Hide Coverage" if props.coverage_preview else "Show Coverage",
                        icon="HIDE_OFF" if props.coverage_preview else "HIDE_ON",
                        depress=bool(props.coverage_preview))


class RTC_PT_layer_analysis(_RTCPanel, bpy.types.Panel):
    """Conditions by the terrain's analysis fields (``terrain_fields``) and aspect."""

    bl_label = "Terrain Analysis"
    bl_idname = "RTC_PT_layer_analysis"
    bl_parent_id = "RTC_PT_layer_conditions"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _active_layer(context) is not None

    def draw(self, context):
        from .properties import FIELD_LIMITS

        if _props(context).active_layer_index == 0:
            self.layout.label(text="The base layer covers everywhere", icon="INFO")
            return
        c = _active_layer(context).conditions
        layout = _split(self.layout)
        for q, (label, unit, *_rest) in FIELD_LIMITS.items():
            layout.label(text=f"{label}, {unit}")
            col = layout.column(align=True)
            _toggle_value(col, c, f"use_min_{q}", f"min_{q}", "Min")
            _toggle_value(col, c, f"use_max_{q}", f"max_{q}", "Max")
            sub = col.row(align=True)
            sub.active = getattr(c, f"use_min_{q}") or getattr(c, f"use_max_{q}")
            sub.prop(c, f"crossover_{q}", text="Crossover")
        layout.label(text="Aspect, compass degrees")
        col = layout.column(align=True)
        col.prop(c, "use_aspect", text="Facing")
        sub = col.column(align=True)
        sub.active = c.use_aspect
        sub.prop(c, "min_aspect")
        sub.prop(c, "max_aspect")
        sub.prop(c, "crossover_aspect", text="Crossover")


class RTC_PT_camera(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Camera"
    bl_idname = "RTC_PT_camera"
    bl_options = {"DEFAULT_CLOSED"}


    def draw(self, context):
        layout = _split(self.layout)
        cam = _props(context).camera
        col = layout.column(align=True)
        col.prop(cam, "x_m")
        col.prop(cam, "y_m")
        col.prop(cam, "height_above_terrain_m")
        col = layout.column(align=True)
        col.prop(cam, "heading_deg")
        col.prop(cam, "pitch_deg")
        col.prop(cam, "fov_deg")
        layout.operator("rtc.frame_terrain", icon="VIEW_CAMERA")


class RTC_PT_sun(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Sun"
    bl_idname = "RTC_PT_sun"
    bl_options = {"DEFAULT_CLOSED"}


    def draw(self, context):
        layout = _split(self.layout)
        sun = _props(context).sun
        col = layout.column(align=True)
        col.prop(sun, "azimuth_deg")
        col.prop(sun, "elevation_deg")
        col = layout.column(align=True)
        col.prop(sun, "strength")
        col.prop(sun, "angle_deg")
        layout.prop(sun, "colour")


class RTC_PT_ambient(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Ambient"
    bl_idname = "RTC_PT_ambient"
    bl_options = {"DEFAULT_CLOSED"}


    def draw(self, context):
        layout = _split(self.layout)
        amb = _props(context).ambient
        layout.prop(amb, "colour")
        layout.prop(amb, "strength")


class RTC_PT_effects(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Effects"
    bl_idname = "RTC_PT_effects"
    bl_options = {"DEFAULT_CLOSED"}


    def draw(self, context):
        layout = _split(self.layout)
        e = _props(context).effects
        layout.prop(e.sky, "kind")
        sub = layout.column()
        sub.active = e.sky.kind == "physical"
        sub.prop(e.sky, "strength", text="Sky Strength")
        col = layout.column(heading="Haze")
        col.prop(e.haze, "enabled", text="")
        sub = col.column()
        sub.active = e.haze.enabled
        sub.prop(e.haze, "method")
        sub.prop(e.haze, "density")
        sub.prop(e.haze, "colour")
        col = layout.column(heading="Water")
        col.prop(e.water, "enabled", text="")
        sub = col.column()
        sub.active = e.water.enabled
        sub.prop(e.water, "level")
        sub.prop(e.water, "level_unit")
        sub.prop(e.water, "colour")
        sub.prop(e.water, "roughness")
        sub.prop(e.water, "wave_size_m")
        sub.prop(e.water, "wave_frequency")


class RTC_PT_effects_clouds(_SceneSectionPanel, bpy.types.Panel):
    """Effects › Clouds: ``[effects.clouds]`` (docs/effects.md "Clouds")."""

    bl_label = "Clouds"
    bl_idname = "RTC_PT_effects_clouds"
    bl_parent_id = "RTC_PT_effects"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(_props(context).effects.clouds, "enabled", text="")

    def draw(self, context):
        layout = _split(self.layout)
        c = _props(context).effects.clouds
        layout.active = c.enabled
        col = layout.column(align=True)
        col.prop(c, "altitude_m")
        col.prop(c, "coverage")
        col.prop(c, "density")
        col.prop(c, "softness")
        col = layout.column(align=True)
        col.prop(c, "feature_size_m")
        col.prop(c, "seed")
        layout.prop(c, "colour")
        col = layout.column(align=True)
        col.prop(c, "wind_offset_m")
        col.prop(c, "wind_m_per_frame")
        col = layout.column(align=True)
        col.prop(c, "method")
        sub = col.row()
        sub.active = c.method == "volume"
        sub.prop(c, "thickness_m")


class RTC_PT_render(_SceneSectionPanel, bpy.types.Panel):
    bl_label = "Render"
    bl_idname = "RTC_PT_render"


    def draw(self, context):
        layout = _split(self.layout)
        props = _props(context)
        im = props.image
        col = layout.column(align=True)
        col.prop(im, "width", text="Resolution X")
        col.prop(im, "height", text="Y")
        col = layout.column(align=True)
        targeted = im.quality != "custom" or im.max_error > 0 or im.time_budget_s > 0
        sub = col.column(align=True)
        sub.active = not targeted                 # a target chooses the samples itself
        sub.prop(im, "samples")
        sub.prop(im, "adaptive_threshold")
        col.prop(im, "seed")
        layout.prop(im, "denoise")                # with a target: the denoiser may be chosen
        layout.prop(im, "engine")
        layout.prop(im, "octaves")
        split = context.window_manager.rtc_octave_split
        if im.octaves == "near_far" and split:
            for line in textwrap.wrap(split, 40)[:4]:
                layout.label(text=line)
        layout.prop(im, "quality")
        col = layout.column(align=True)
        col.active = im.quality == "custom"
        col.prop(im, "max_error")
        col.prop(im, "time_budget_s")
        row = layout.row(align=True)
        row.operator("rtc.predict_quality", icon="TIME")
        text = context.window_manager.rtc_quality_prediction
        if text:
            for line in textwrap.wrap(text, 40)[:4]:
                layout.label(text=line)

        layout.operator("rtc.build_terrain", text="Build / Update Material", icon="MATERIAL")

        box = layout.box()
        box.prop(props, "render_filepath")
        box.prop(props, "render_overwrite")
        box.operator("rtc.render_image", text="Render", icon="RENDER_STILL")

        box = layout.box()
        box.prop(props, "export_dir")
        box.prop(props, "export_overwrite")
        box.prop(props, "export_render")
        box.prop(props, "export_noise")
        box.prop(props, "export_shading_rate")
        box.prop(props, "export_shading_interpolation")
        box.prop(props, "export_noise_resolution")
        box.prop(props, "export_pixel_samples")
        box.prop(props, "export_pixel_filter")
        box.operator("rtc.export_match_cycles", icon="SHADING_RENDERED")
        box.operator("rtc.export_rsl", text="Export and Render" if props.export_render
                     else "Export RSL/RIB", icon="EXPORT")

        box = layout.box()
        box.prop(props, "maps_dir")
        box.prop(props, "maps_overwrite")
        box.operator("rtc.export_maps", text="Export Maps", icon="IMAGE_DATA")


classes = (
    RTC_PT_scene,
    RTC_PT_scene_notes,
    RTC_PT_presets,
    RTC_PT_terrain,
    RTC_PT_terrain_file,
    RTC_PT_terrain_generator,
    RTC_PT_terrain_mesh,
    RTC_PT_terrain_erosion,
    RTC_PT_layers,
    RTC_PT_layer,
    RTC_PT_layer_colours,
    RTC_PT_layer_bump,
    RTC_PT_layer_conditions,
    RTC_PT_layer_analysis,
    RTC_PT_camera,
    RTC_PT_sun,
    RTC_PT_ambient,
    RTC_PT_effects,
    RTC_PT_effects_clouds,
    RTC_PT_render,
)
