"""Operators that compile the scene: build the terrain and its material, render an
image, export RSL/RIB, and switch the coverage preview on and off.

Building goes through ``node_groups.build.build_scene`` — the same function the
command line (``rtc.py``) uses — so the sidebar and the CLI make the same
datablocks. Rendering writes atomically: Cycles renders into a temporary file
in the target folder, which is renamed over the target only when the render
succeeded (an existing file is replaced only with Overwrite).
"""

from __future__ import annotations

import pathlib

import bpy
from bpy.props import StringProperty

from ..terrain_model.errors import OutputError, RTCError
from .progress import progress
from .properties import _BLEND_RELATIVE
from .operators_terrain import absolute, model_scene, rtc_scene_poll, settings

#: The sidebar's words for "allow replacing the output".
OVERWRITE_FIX = "tick Overwrite to replace it"
#: Where ``//`` points while the .blend has never been saved (Blender itself would use
#: the temporary folder, which a user cannot find again): a folder in the home folder.
UNSAVED_FOLDER = "RTC Terrain"


def unsaved_folder() -> pathlib.Path:
    """The folder ``//`` means in an unsaved file: ``~/RTC Terrain`` (not created here)."""
    return pathlib.Path.home() / UNSAVED_FOLDER


def output_path(raw: str) -> tuple[pathlib.Path, str]:
    """The absolute path an output setting names, and a remark for the user ("" if none).

    ``//`` is the .blend's folder; in a file that was never saved it is
    :func:`unsaved_folder` (said in the remark, so the user finds the file)."""
    if raw.startswith("//") and not bpy.data.filepath:
        base = unsaved_folder()
        return (pathlib.Path(base, raw[2:].lstrip("/\\")),
                f" (the .blend is not saved yet, so // is {base})")
    return pathlib.Path(absolute(raw)), ""


def _scene_poll(cls, context, what):
    scene = getattr(context, "scene", None)
    if scene is None:
        cls.poll_message_set("No scene")
        return False
    if not len(scene.rtc.layers):
        cls.poll_message_set(f"The scene has no RTC settings yet: press New Scene before {what}")
        return False
    if context.mode != "OBJECT":
        cls.poll_message_set(f"Switch to Object Mode before {what}")
        return False
    return True


def build(context, *, samples=None, resolution=None):
    """Build the RTC scene (terrain, material, camera, sun, world, render settings).

    Returns the BuildResult; raises RTCError. Objects/meshes created by a
    failing build are removed again.
    """
    from ..node_groups.build import build_scene

    props = settings(context)
    spec = model_scene(props)
    from ..terrain_model.scene import validate_scene

    validate_scene(spec)
    with progress(context, "building the scene", 1):
        result = build_scene(spec, context.scene, samples=samples,
                             resolution=resolution)  # rolls back
    obj = _terrain_of(result)
    if obj is not None:
        props.terrain_object = obj
    from . import preview_overlay

    preview_overlay.on_terrain_rebuilt(context)
    return result


def _terrain_of(result):
    obj = getattr(result, "terrain_object", None)
    return obj if obj is not None else getattr(result, "terrain", None)


def _report_warnings(op, result):
    for w in getattr(result, "warnings", ()) or ():
        op.report({"WARNING"}, str(w))


class RTC_OT_build_terrain(bpy.types.Operator):
    """Build (or update in place) the terrain, its material, the camera, sun and world from the RTC settings"""

    bl_idname = "rtc.build_terrain"
    bl_label = "Build / Update Material"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _scene_poll(cls, context, "building")

    def execute(self, context):
        try:
            result = build(context)
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        _report_warnings(self, result)
        obj = _terrain_of(result)
        mat = getattr(result, "material", None)
        self.report({"INFO"}, f"Built {obj.name if obj else 'terrain'!r} with material "
                              f"{mat.name if mat else '-'!r}")
        plan = getattr(result, "plan", None)
        split = ""
        if plan is not None and settings(context).image.octaves == "near_far":
            from ..terrain_model.quality import octave_split_text

            split = octave_split_text(plan)
            self.report({"INFO"}, split)
        context.window_manager.rtc_octave_split = split
        return {"FINISHED"}


def _make_folder(path: pathlib.Path) -> None:
    """The output's folder exists afterwards (``path`` itself must not be a folder)."""
    if path.is_dir():
        raise OutputError(path, "is a folder", "choose a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(path, f"cannot create its folder: {exc.strerror or exc}") from None


def render_to_file(context, path: pathlib.Path, overwrite: bool) -> pathlib.Path:
    """Render the context scene with Cycles into ``path`` atomically (as ``rtc render`` does:
    ``node_groups.render_file``), in the format its extension names; creates its folder."""
    from ..node_groups.render_file import image_format_for
    from ..node_groups.render_file import render_to_file as render_scene_to_file

    fmt = image_format_for(path)
    _make_folder(path)
    return render_scene_to_file(context.scene, path, overwrite=overwrite, file_format=fmt,
                                overwrite_fix=OVERWRITE_FIX)


class RTC_OT_render_image(bpy.types.Operator):
    """Build the scene and render it with Cycles into the output file"""

    bl_idname = "rtc.render_image"
    bl_label = "Render Image"
    bl_options = {"REGISTER", "UNDO"}     # it builds the scene first

    filepath: StringProperty(name="Output", subtype="FILE_PATH",
                             options={"SKIP_SAVE"} | _BLEND_RELATIVE,
                             description="Image file (default: the RTC output setting)")

    @classmethod
    def poll(cls, context):
        if not _scene_poll(cls, context, "rendering"):
            return False
        if not (context.scene.rtc.render_filepath or "").strip():
            cls.poll_message_set("Set an output file first")
            return False
        return True

    def execute(self, context):
        props = context.scene.rtc
        path, remark = output_path(self.filepath or props.render_filepath)
        try:
            self._build(context)
            render_to_file(context, path, props.render_overwrite)
        except (RTCError, OSError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Rendered {path}{remark}")
        return {"FINISHED"}

    def _build(self, context) -> None:
        """Build the scene, report its warnings, apply a quality target (both paths)."""
        _report_warnings(self, build(context))
        apply_quality_target(self, context)

    # In the interface: Blender's own render job (the render window's progress, Esc cancels),
    # into the same atomic target; the image moves into place when the job has written it.

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        from ..node_groups.render_file import RenderTarget, image_format_for, render_failure

        props = context.scene.rtc
        path, self._remark = output_path(self.filepath or props.render_filepath)
        try:
            self._build(context)
            _make_folder(path)
            self._target = RenderTarget(context.scene, path, overwrite=props.render_overwrite,
                                        file_format=image_format_for(path),
                                        overwrite_fix=OVERWRITE_FIX)
        except (RTCError, OSError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._events = []
        self._handlers = ((bpy.app.handlers.render_complete, self._on_complete),
                          (bpy.app.handlers.render_cancel, self._on_cancel))
        for handlers, func in self._handlers:
            handlers.append(func)
        try:
            bpy.ops.render.render("INVOKE_DEFAULT", write_still=True)
        except RuntimeError as exc:
            self._stop(context)
            self._target.cancel()
            self.report({"ERROR"}, str(render_failure(path, exc)))
            return {"CANCELLED"}
        self._ticks = self._idle = 0
        self._timer = context.window_manager.event_timer_add(0.2, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _on_complete(self, *_args):
        self._events.append("complete")

    def _on_cancel(self, *_args):
        self._events.append("cancel")

    def _stop(self, context):
        for handlers, func in getattr(self, "_handlers", ()):
            if func in handlers:
                handlers.remove(func)
        timer = getattr(self, "_timer", None)
        if timer is not None:
            context.window_manager.event_timer_remove(timer)
            self._timer = None

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        self._ticks += 1
        running = bpy.app.is_job_running("RENDER")
        cancelled = "cancel" in self._events
        if cancelled and running and self._ticks < 50:
            return {"PASS_THROUGH"}                 # Esc: the job is winding down
        if cancelled or not (running or self._events or self._target.written()):
            self._stop(context)
            self._target.cancel()
            self.report({"WARNING"}, "Render cancelled: nothing was written")
            return {"CANCELLED"}
        if running:
            return {"PASS_THROUGH"}                 # still rendering
        self._idle += 1
        if not self._target.written() and self._idle < 25:
            return {"PASS_THROUGH"}                 # writing the image (finish() says if not)
        self._stop(context)
        try:
            path = self._target.finish()
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Rendered {path}{self._remark}")
        return {"FINISHED"}

    def cancel(self, context):
        self._stop(context)
        target = getattr(self, "_target", None)
        if target is not None:
            target.cancel()


def _image_target(im) -> tuple:
    """(target error, time budget) of Render's settings: a named Quality's error, else the
    Target Error / Time Budget fields."""
    from ..terrain_model.scene import QUALITY_LEVELS

    if im.quality in QUALITY_LEVELS:
        return QUALITY_LEVELS[im.quality], 0.0
    return float(im.max_error), float(im.time_budget_s)


def apply_quality_target(op, context) -> None:
    """Render › Target Error / Time Budget: probe the built scene and set its samples
    (reported, and shown in the panel); nothing without a target. Raises RTCError."""
    from ..node_groups.probe import choose_samples

    im = context.scene.rtc.image
    error, budget = _image_target(im)
    with progress(context, "probing the scene for its quality", 1):
        choice = choose_samples(context.scene, error, budget,
                                error_option="Target Error" if im.quality == "custom"
                                else f"Quality {im.quality.title()}",
                                budget_option="Time Budget", engine=im.engine)
    if choice is not None:
        context.window_manager.rtc_quality_prediction = choice.short()
        op.report({"INFO"}, f"Quality: {choice.describe()}")


class RTC_OT_predict_quality(bpy.types.Operator):
    """Build the scene and probe it: the samples Target Error or Time Budget would choose,
    with the predicted time and error (a few short renders)"""

    bl_idname = "rtc.predict_quality"
    bl_label = "Predict"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if not _scene_poll(cls, context, "predicting"):
            return False
        if not any(v > 0 for v in _image_target(context.scene.rtc.image)):
            cls.poll_message_set("Choose a Quality, or set a Target Error or a Time Budget")
            return False
        return True

    def execute(self, context):
        try:
            build(context)
            apply_quality_target(self, context)
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


class RTC_OT_export_match_cycles(bpy.types.Operator):
    """Set Shading Rate, Interpolation, Noise Texels, Pixel Samples and Pixel Filter to where
    Aqsis's layer edges agree closest with Cycles' (about 3-7x Aqsis's time)"""

    bl_idname = "rtc.export_match_cycles"
    bl_label = "Match Cycles"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return rtc_scene_poll(cls, context)

    def execute(self, context):
        from ..rsl_export.export import MATCHING_CYCLES

        props = context.scene.rtc
        for key, value in MATCHING_CYCLES.items():
            setattr(props, f"export_{key}", value)
        return {"FINISHED"}


class RTC_OT_export_rsl(bpy.types.Operator):
    """Export the scene as RenderMan shading-language modules and a RIB scene (for Aqsis)"""

    bl_idname = "rtc.export_rsl"
    bl_label = "Export RSL/RIB"
    bl_options = {"REGISTER"}

    directory: StringProperty(name="Folder", subtype="DIR_PATH",
                              options={"SKIP_SAVE"} | _BLEND_RELATIVE,
                              description="Export folder (default: the RTC export setting)")

    @classmethod
    def poll(cls, context):
        if not rtc_scene_poll(cls, context):
            return False
        if not (context.scene.rtc.export_dir or "").strip():
            cls.poll_message_set("Set an export folder first")
            return False
        return True

    def execute(self, context):
        try:
            from .renderman import export_renderman
        except ImportError as err:
            self.report({"ERROR"}, f"The RSL exporter is not available: {err}")
            return {"CANCELLED"}
        props = context.scene.rtc
        out, remark = output_path(self.directory or props.export_dir)
        try:
            with progress(context, "exporting RSL/RIB" + (" and rendering with Aqsis"
                                                          if props.export_render else ""), 1):
                result = export_renderman(model_scene(props), out,
                                          overwrite=props.export_overwrite,
                                          render=props.export_render, noise=props.export_noise,
                                          shading_rate=props.export_shading_rate,
                                          shading_interpolation=props.export_shading_interpolation,
                                          noise_resolution=props.export_noise_resolution or None,
                                          pixel_samples=props.export_pixel_samples or None,
                                          pixel_filter=props.export_pixel_filter)
        except (RTCError, OSError) as err:
            panel = getattr(err, "panel_message", None)
            self.report({"ERROR"}, panel() if panel is not None else str(err))
            return {"CANCELLED"}
        if result.image is not None:
            self.report({"INFO"}, f"Exported {len(result.files)} files into {out} and rendered "
                                  f"{result.image.name} with Aqsis ({result.render_seconds:.1f} s)"
                                  f"{remark}")
        else:
            self.report({"INFO"}, f"Exported {len(result.files)} files into {out}{remark}")
        return {"FINISHED"}


class RTC_OT_toggle_coverage_preview(bpy.types.Operator):
    """Show where the selected layer covers the terrain: red where fully, orange in its crossover band"""

    bl_idname = "rtc.toggle_coverage_preview"
    bl_label = "Coverage Preview"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        scene = getattr(context, "scene", None)
        if scene is None:
            cls.poll_message_set("No scene")
            return False
        if scene.rtc.coverage_preview:
            return True
        if not len(scene.rtc.layers):
            cls.poll_message_set("The scene has no RTC settings yet: press New Scene first")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode for the coverage preview")
            return False
        from .preview_overlay import terrain_object

        if terrain_object(context) is None:
            cls.poll_message_set("No terrain object: build, generate or import a terrain first")
            return False
        return True

    def execute(self, context):
        from . import preview_overlay

        try:
            if context.scene.rtc.coverage_preview:
                preview_overlay.disable(context)
            else:
                preview_overlay.enable(context)
        except (preview_overlay.PreviewError, RTCError, ValueError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (
    RTC_OT_build_terrain,
    RTC_OT_render_image,
    RTC_OT_predict_quality,
    RTC_OT_export_match_cycles,
    RTC_OT_export_rsl,
    RTC_OT_toggle_coverage_preview,
)

__all__ = ["classes", "build", "render_to_file"]
