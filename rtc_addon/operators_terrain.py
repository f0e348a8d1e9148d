"""Operators for the scene file and the terrain: new/load/save scene, import a
heightmap, generate one.

Read → check → create (glTF's pipeline): a heightmap is loaded and validated
by the model first (``terrain_model.terrain.load_terrain``); only then is the
mesh built (``node_groups.mesh.build_terrain_object``) and ``scene.rtc``
changed. A model error (:class:`RTCError`) is reported with
``self.report({'ERROR'}, ...)`` and the operator returns ``{'CANCELLED'}``
leaving the file as it was — objects or meshes created before a failure are
removed again.
"""

from __future__ import annotations

import functools
import os
import pathlib
import random
import textwrap

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, IntProperty, StringProperty)
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..terrain_model.errors import RTCError
from ..terrain_model.heightmap_io import FORMATS, detect_format, file_metadata
from ..terrain_model.scene import Scene, TerrainSpec
from . import convert
from .progress import progress

#: Name of the terrain object (and mesh) the add-on builds.
TERRAIN_NAME = "RTC Terrain"

HEIGHTMAP_GLOB = "*.raw;*.r8;*.r16;*.hgt;*.ter;*.png;*.tif;*.tiff;*.exr"
HEIGHTMAP_EXTENSIONS = ".raw;.r8;.r16;.hgt;.ter;.png;.tif;.tiff;.exr"


# --------------------------------------------------------------------------
# Shared helpers
# --------------------------------------------------------------------------


def settings(context):
    """``scene.rtc``, filled with the model's default scene the first time."""
    props = context.scene.rtc
    convert.ensure_initialised(props)
    return props


def scene_poll(cls, context, what: str | None = None) -> bool:
    """An operator's poll: a scene, and (``what`` given) Object Mode "to <what>"."""
    if getattr(context, "scene", None) is None:
        cls.poll_message_set("No scene")
        return False
    if what is not None and context.mode != "OBJECT":
        cls.poll_message_set(f"Switch to Object Mode to {what}")
        return False
    return True


def rtc_scene_poll(cls, context) -> bool:
    """An operator's poll: the scene has its RTC settings."""
    scene = getattr(context, "scene", None)
    if scene is None or not len(scene.rtc.layers):
        cls.poll_message_set("The scene has no RTC settings yet: press New Scene first")
        return False
    return True


def absolute(path: str, base: str | None = None) -> str:
    """A usable filesystem path: Blender's ``//`` (relative to the .blend) or
    relative to ``base`` (the scene file's folder)."""
    if not path:
        return path
    if path.startswith("//"):
        return os.path.normpath(bpy.path.abspath(path))
    p = pathlib.Path(path)
    if not p.is_absolute() and base:
        p = pathlib.Path(base) / p
    return os.path.normpath(str(p))


def model_scene(props) -> Scene:
    """The model scene ``props`` holds, with a ``//`` terrain path made absolute."""
    scene = convert.props_to_scene(props)
    convert.strip_ui(scene.root)
    path = scene.terrain.path
    if path and path.startswith("//"):
        scene.terrain.path = absolute(path)
    return scene


def build_mesh(context, heightmap, props, decimation=(1, 0.0)) -> tuple:
    """Build (or refill) the terrain object for ``heightmap`` and select it: the full mesh, or
    the adaptive one when Terrain › Mesh says so (Auto: when the full one would not fit in
    memory). Returns (object, notes for the user); raises RTCError (``MemoryBudgetError`` in
    the panel's words) before building."""
    from ..node_groups.build import terrain_method
    from ..node_groups.mesh import assign_material, build_terrain_object
    from ..node_groups.rollback import rollback_on_error

    spec = model_scene(props)
    method, _est, notes = terrain_method(heightmap, spec.terrain, spec.image.width,
                                         spec.image.height, words="panel", scene=spec)
    t = props.terrain
    with rollback_on_error():
        obj = build_terrain_object(heightmap, name=TERRAIN_NAME, collection=context.scene.collection,
                                   subdivision_viewport=t.subdivision_viewport,
                                   subdivision_render=t.subdivision_render, decimation=decimation,
                                   method=method)
        if len(obj.data.materials) and obj.data.materials[0] is not None:
            assign_material(obj, obj.data.materials[0])      # (re)attach or drop displacement
    props.terrain_object = obj
    _select_only(context, obj)
    from . import preview_overlay

    preview_overlay.on_terrain_rebuilt(context)
    return obj, notes


def _select_only(context, obj) -> None:
    """Like an importer: the new terrain is the one selected and active object."""
    view_layer = getattr(context, "view_layer", None)
    if view_layer is None:
        return
    try:
        for other in list(view_layer.objects.selected):
            other.select_set(False, view_layer=view_layer)
        obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = obj
    except RuntimeError:        # not in this view layer (an excluded collection)
        pass


def frame_camera_on(context, props, heightmap, terrain_object) -> None:
    """Frame Terrain: put the scene camera (``props.camera`` and the RTC camera object) where
    it shows the whole ``heightmap`` from a pleasant oblique angle, and let the 3D views see
    all of it (clip end beyond its far side)."""
    from ..node_groups.scene_setup import setup_camera
    from ..terrain_model.framing import frame_camera

    spec = model_scene(props)
    aspect = max(int(props.image.width), 1) / max(int(props.image.height), 1)
    spec.camera = frame_camera(heightmap, spec.camera, aspect=aspect)
    convert.camera_to_props(spec.camera, props.camera)
    props.camera_source = "AUTO"
    setup_camera(spec, heightmap, context.scene, terrain_object=terrain_object)
    fit_viewports(context, heightmap, terrain_object)


def fit_viewports(context, heightmap, terrain_object=None) -> None:
    """Every 3D view's clip end reaches past the whole terrain (a 2 km DEM is otherwise cut
    off by the default 1 km; its clip start grows in proportion, so depth stays precise),
    and, given the terrain object, each view (not looking through a camera) frames it."""
    ex, ey = heightmap.extent_m
    far = 4.0 * max(ex, ey, heightmap.range_m, 1.0)
    for win in getattr(context.window_manager, "windows", ()):
        if win.screen is None:
            continue
        for area in win.screen.areas:
            space = area.spaces.active
            if area.type != "VIEW_3D" or space is None:
                continue
            if space.clip_end < far:
                space.clip_start = max(space.clip_start, far * 1e-5)
                space.clip_end = far
            region = next((r for r in area.regions if r.type == "WINDOW"), None)
            if (terrain_object is None or region is None or space.region_3d is None
                    or space.region_3d.view_perspective == "CAMERA"):
                continue
            if not terrain_object.select_get():
                continue
            with context.temp_override(window=win, area=area, region=region):
                bpy.ops.view3d.view_selected(use_all_regions=False)


def frame_after_new_terrain(context, props, heightmap, obj, *, imported: bool) -> list:
    """Frame the camera on a new terrain unless it was set on purpose; notes for the user.

    ``camera_source``: "AUTO" (framed before) → framed; "FILE" (from a scene file) → kept
    for a regenerated terrain, framed for an imported heightmap (the file's camera was for
    its own terrain); "USER" (edited by hand) → kept."""
    source = props.camera_source
    if source == "AUTO" or (imported and source == "FILE"):
        frame_camera_on(context, props, heightmap, obj)
        return ["Camera framed on the terrain (Camera › Frame Terrain does it again)"]
    fit_viewports(context, heightmap, obj)
    return []


def _decimate_rms(heightmap) -> tuple:
    """(factor, RMS height error in metres) of the decimation ``heightmap`` went through."""
    d = heightmap.decimation
    return (1, 0.0) if d is None else (d.factor, d.rms_m)


# --------------------------------------------------------------------------
# Scene files
# --------------------------------------------------------------------------


class RTC_OT_new_scene(bpy.types.Operator):
    """Replace the RTC settings by the default scene (generated terrain, one base layer)"""

    bl_idname = "rtc.new_scene"
    bl_label = "New RTC Scene"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_poll(cls, context)

    def invoke(self, context, event):
        if len(context.scene.rtc.layers) > 1:
            return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def execute(self, context):
        convert.scene_to_props(Scene(), context.scene.rtc)
        context.scene.rtc.camera_source = "AUTO"
        from . import preview_overlay

        preview_overlay.on_settings_changed(context)
        return {"FINISHED"}


def load_scene_file(context, path) -> Scene:
    """Read a scene file into the context scene's RTC settings (its camera counts as set on
    purpose); returns the model scene. Raises RTCError."""
    from ..terrain_model.scene_io import load_scene

    scene = load_scene(path)
    convert.scene_to_props(scene, context.scene.rtc)
    context.scene.rtc.camera_source = "FILE"
    from . import preview_overlay

    preview_overlay.on_settings_changed(context)
    return scene


class RTC_OT_load_scene(bpy.types.Operator, ImportHelper):
    """Load an RTC scene file (.toml) into the RTC settings"""

    bl_idname = "rtc.load_scene"
    bl_label = "Load RTC Scene"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".toml"
    filter_glob: StringProperty(default="*.toml", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return scene_poll(cls, context)

    def execute(self, context):
        try:
            scene = load_scene_file(context, self.filepath)
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Loaded {scene.name!r} from {self.filepath}")
        return {"FINISHED"}


def relocate_terrain_path(scene: Scene, new_dir: str) -> None:
    """Make a relative terrain path relative to ``new_dir`` (where the file is saved)."""
    path = scene.terrain.path
    if not path:
        return
    full = absolute(path, scene.source_dir)
    if not os.path.isabs(full):
        return
    try:
        scene.terrain.path = pathlib.Path(os.path.relpath(full, new_dir)).as_posix()
    except ValueError:      # another drive (Windows)
        scene.terrain.path = full


class RTC_OT_save_scene(bpy.types.Operator, ExportHelper):
    """Save the RTC settings as a scene file (.toml); an existing file is replaced only with Overwrite"""

    bl_idname = "rtc.save_scene"
    bl_label = "Save RTC Scene"
    bl_options = {"REGISTER"}

    filename_ext = ".toml"
    filter_glob: StringProperty(default="*.toml", options={"HIDDEN"})
    overwrite: BoolProperty(name="Overwrite", description="Replace an existing file",
                            default=False, options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return rtc_scene_poll(cls, context)

    def invoke(self, context, event):
        if not self.filepath:
            name = bpy.path.clean_name(context.scene.rtc.name or "scene") or "scene"
            self.filepath = name + self.filename_ext
        return super().invoke(context, event)

    def execute(self, context):
        from ..terrain_model.scene_io import save_scene

        path = pathlib.Path(absolute(self.filepath))
        if path.suffix.lower() != ".toml":
            path = path.with_suffix(".toml")
        if path.exists() and not self.overwrite:
            self.report({"ERROR"}, f"{path}: already exists (tick Overwrite to replace it)")
            return {"CANCELLED"}
        try:
            scene = model_scene(context.scene.rtc)
            relocate_terrain_path(scene, str(path.parent))
            save_scene(scene, path, overwrite=self.overwrite)
        except (RTCError, OSError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Saved {path}")
        return {"FINISHED"}


# --------------------------------------------------------------------------
# Heightmaps
# --------------------------------------------------------------------------


_FORMAT_ITEMS = [("AUTO", "Auto", "From the file extension")] + [
    (f, label, "") for f, label in zip(FORMATS, ("RAW 8-bit", "RAW 16-bit", "SRTM .hgt",
                                                 "Terragen .ter", "Image (PNG/TIFF/EXR)"))]


#: The import dialog's label of each loader option a HeightmapError can name (``field``).
IMPORT_FIELDS = {"width": "Width", "bits": "Bits", "byte_order": "Byte Order",
                 "cell_size_m": "Cell Size", "cell_size_y_m": "N-S Cell",
                 "elevation_range_m": "Elevation Range", "height_scale": "Height Scale",
                 "nodata": "No-Data", "format": "Format"}


def import_message(err: RTCError) -> str:
    """An import error in the dialog's words: a loader option it names becomes the dialog's
    field, with the values that would do ("set Width to 87 or 61")."""
    field = getattr(err, "field", None)
    if field not in IMPORT_FIELDS:
        return str(err)
    label = IMPORT_FIELDS[field]
    choices = " or ".join(f"{c:g}" if isinstance(c, float) else str(c)
                          for c in getattr(err, "choices", ()))
    fix = f"set {label} to {choices}" if choices else f"change {label}"
    return f"{err.path}: {err.reason} ({fix} in the import options)"


def _metadata_line(path: str) -> str:
    """:func:`file_metadata` for the dialog, which redraws on every mouse move: read once
    per file and modification time."""
    try:
        stamp = os.stat(path).st_mtime_ns if path else None
    except OSError:
        return ""
    return _metadata_cached(path, stamp) if stamp is not None else ""


@functools.lru_cache(maxsize=16)
def _metadata_cached(path: str, _stamp: int) -> str:
    return file_metadata(path)


def _chosen_path(op) -> str:
    """The file the import operator (or its file browser) has chosen, or ""."""
    files, folder = getattr(op, "files", None), getattr(op, "directory", "")
    if files and folder and files[0].name:
        return os.path.join(folder, files[0].name)
    return op.filepath


class RTC_OT_import_heightmap(bpy.types.Operator, ImportHelper):
    """Import a heightmap (RAW, SRTM .hgt, Terragen .ter, PNG/TIFF/EXR) as the RTC terrain"""

    bl_idname = "rtc.import_heightmap"
    bl_label = "Import Heightmap (RTC)"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filter_glob: StringProperty(default=HEIGHTMAP_GLOB, options={"HIDDEN"})
    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE", "HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement,
                              options={"SKIP_SAVE", "HIDDEN"})

    format: EnumProperty(name="Format", items=_FORMAT_ITEMS, default="AUTO")
    bits: EnumProperty(name="Bits", description="Sample size of a .raw file",
                       items=[("AUTO", "Auto", "8-bit for .raw/.r8, 16-bit for .r16"),
                              ("8", "8-bit", ""), ("16", "16-bit", "")], default="AUTO")
    width: IntProperty(name="Width", description="Samples a row of a RAW file (0 = from its "
                       "sidecar .json/.hdr, else square)", default=0, min=0, max=1 << 20)
    byte_order: EnumProperty(name="Byte Order", description="16-bit RAW only",
                             items=[("AUTO", "Auto", "From the file's sidecar (ENVI .hdr), "
                                     "else little-endian"),
                                    ("little", "Little-Endian", ""), ("big", "Big-Endian", "")],
                             default="AUTO")
    flip_ns: BoolProperty(name="Flip N/S",
                          description="Swap north and south (Terragen's RAW orientation)",
                          default=False)
    height_scale: FloatProperty(name="Height Scale", description="metres = native × scale",
                                default=1.0, min=1e-9, soft_max=100.0, precision=4)
    use_cell_size: BoolProperty(name="Set Cell Size",
                                description="Set the horizontal spacing (else the file's own: "
                                "SRTM and GeoTIFF from their geography, 1 m for RAW)",
                                default=False)
    cell_size_m: FloatProperty(name="Cell Size", description="East-west spacing (and north-south "
                               "unless N-S Cell is set), metres",
                               default=1.0, min=1e-9, soft_max=100.0, precision=3)
    use_cell_size_y: BoolProperty(name="N-S Cell", description="Set a different north-south "
                                  "spacing (non-square cells)", default=False)
    cell_size_y_m: FloatProperty(name="N-S Cell", description="North-south spacing, metres",
                                 default=1.0, min=1e-9, soft_max=100.0, precision=3)
    use_elevation_range: BoolProperty(name="Elevation Range",
                                      description="Map the integer range linearly to lo..hi metres",
                                      default=False)
    elevation_range_m: FloatVectorProperty(name="Range", size=2, default=(0.0, 100.0), precision=3)
    nodata: EnumProperty(name="No-Data",
                         items=[("fill", "Fill", "Fill no-data samples from their neighbours"),
                                ("reject", "Reject", "Refuse a map with no-data samples")],
                         default="fill")
    decimate: IntProperty(name="Decimate", description="Keep every n-th sample (1 = all)",
                          default=1, min=1, max=1024, soft_max=16)

    @classmethod
    def poll(cls, context):
        return scene_poll(cls, context, "import a terrain")

    def invoke(self, context, event):
        if self.properties.is_property_set("filepath") and self.filepath:
            if hasattr(self, "invoke_popup"):           # drag and drop (4.2+)
                return self.invoke_popup(context)
            return context.window_manager.invoke_props_dialog(self)
        return super().invoke(context, event)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        meta = _metadata_line(_chosen_path(self))
        if meta:                         # what the file's own metadata sets (options left unset)
            box = layout.box()
            box.label(text="From the file", icon="INFO")
            for line in textwrap.wrap(meta, 36)[:4]:
                box.label(text=line)
        layout.prop(self, "format")
        col = layout.column(heading="RAW")
        col.prop(self, "bits")
        col.prop(self, "width")
        col.prop(self, "byte_order")
        layout.prop(self, "flip_ns")
        layout.prop(self, "height_scale")
        row = layout.row(heading="Cell Size")
        row.prop(self, "use_cell_size", text="")
        sub = row.row()
        sub.active = self.use_cell_size
        sub.prop(self, "cell_size_m", text="")
        if self.use_cell_size:
            row = layout.row(heading="N-S Cell")
            row.prop(self, "use_cell_size_y", text="")
            sub = row.row()
            sub.active = self.use_cell_size_y
            sub.prop(self, "cell_size_y_m", text="")
        row = layout.row(heading="Elevation Range")
        row.prop(self, "use_elevation_range", text="")
        sub = row.row()
        sub.active = self.use_elevation_range
        sub.prop(self, "elevation_range_m", text="")
        layout.prop(self, "nodata")
        layout.prop(self, "decimate")

    def _path(self) -> str:
        return _chosen_path(self)

    def terrain_spec(self, props) -> TerrainSpec:
        path = absolute(self._path())
        fmt = None if self.format == "AUTO" else self.format
        if fmt is None and self.bits != "AUTO":
            fmt = detect_format(path, bits=int(self.bits))
            if fmt == detect_format(path):
                fmt = None
        t = props.terrain
        return TerrainSpec(
            path=path, format=fmt, generator=None,
            cell_size_m=float(self.cell_size_m) if self.use_cell_size else None,
            cell_size_y_m=(float(self.cell_size_y_m)
                           if self.use_cell_size and self.use_cell_size_y else None),
            height_scale=float(self.height_scale),
            elevation_range_m=(tuple(float(v) for v in self.elevation_range_m)
                               if self.use_elevation_range else None),
            raw_width=int(self.width) if self.width > 0 else None,
            byte_order=None if self.byte_order == "AUTO" else self.byte_order,
            flip_ns=bool(self.flip_ns), nodata=self.nodata,
            subdivision_viewport=int(t.subdivision_viewport),
            subdivision_render=int(t.subdivision_render), decimate=int(self.decimate),
            erosion=convert.erosion_spec(t))                         # the panel's, kept

    def execute(self, context):
        from ..terrain_model.terrain import load_terrain

        props = settings(context)
        if not self._path():
            self.report({"ERROR"}, "No heightmap file chosen")
            return {"CANCELLED"}
        with progress(context, f"importing {os.path.basename(self._path())}", 3) as step:
            try:
                spec = self.terrain_spec(props)
                step(0, "reading the file")
                heightmap = load_terrain(Scene(terrain=spec))
                step(1, "building the mesh")
                obj, notes = build_mesh(context, heightmap, props, _decimate_rms(heightmap))
            except RTCError as err:
                self.report({"ERROR"}, import_message(err))
                return {"CANCELLED"}
            store_terrain_spec(props, spec)
            step(2, "framing the camera")
            notes += frame_after_new_terrain(context, props, heightmap, obj, imported=True)
        for note in heightmap.notes + notes:
            self.report({"INFO"}, note)
        self.report({"INFO"}, f"Imported {heightmap.cols}×{heightmap.rows} samples from "
                              f"{spec.path} as {obj.name!r}")
        return {"FINISHED"}


def store_terrain_spec(props, spec: TerrainSpec) -> None:
    """Put an imported terrain section into ``props.terrain`` (the generator's settings stay)."""
    convert.terrain_to_props(spec, props.terrain, keep_generator=True)
    props.source_dir = ""


class RTC_OT_generate_terrain(bpy.types.Operator):
    """Generate a heightmap with the chosen generator and build it as the RTC terrain"""

    bl_idname = "rtc.generate_terrain"
    bl_label = "Generate Terrain"
    bl_options = {"REGISTER", "UNDO"}

    new_seed: BoolProperty(name="New Seed", description="Pick a random seed first",
                           default=False, options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return scene_poll(cls, context, "generate a terrain")

    def execute(self, context):
        from ..terrain_model.terrain import load_terrain

        props = settings(context)
        t = props.terrain
        if self.new_seed:
            t.generator.seed = random.randrange(0, 2**31 - 1)
        with progress(context, f"generating {t.generator.kind}", 2) as step:
            try:
                scene = model_scene(props)
                scene.terrain.path = None
                scene.terrain.format = None
                scene.terrain.generator = convert.generator_spec(t.generator)
                heightmap = load_terrain(scene)
                step(1, "building the mesh")
                obj, notes = build_mesh(context, heightmap, props, _decimate_rms(heightmap))
            except RTCError as err:
                self.report({"ERROR"}, str(err))
                return {"CANCELLED"}
            notes += frame_after_new_terrain(context, props, heightmap, obj, imported=False)
        t.path = ""
        t.format = "AUTO"
        t.use_generator = True
        for note in heightmap.notes + notes:
            self.report({"INFO"}, note)
        self.report({"INFO"}, f"Generated {heightmap.cols}×{heightmap.rows} samples "
                              f"({t.generator.kind}, seed {t.generator.seed}) as {obj.name!r}")
        return {"FINISHED"}


class RTC_OT_reset_generator_params(bpy.types.Operator):
    """Reset the generator's parameters to their defaults"""

    bl_idname = "rtc.reset_generator_params"
    bl_label = "Reset Generator Parameters"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return scene_poll(cls, context)

    def execute(self, context):
        convert.reset_generator_params(context.scene.rtc.terrain.generator)
        return {"FINISHED"}


class RTC_OT_frame_terrain(bpy.types.Operator):
    """Move the camera so that the whole terrain is in view, from the south-south-west looking
    28° down (the field of view is kept)"""

    bl_idname = "rtc.frame_terrain"
    bl_label = "Frame Terrain"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return rtc_scene_poll(cls, context)

    def execute(self, context):
        from ..terrain_model.terrain import load_terrain

        props = settings(context)
        try:
            heightmap = load_terrain(model_scene(props))
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        frame_camera_on(context, props, heightmap, props.terrain_object)
        cam = props.camera
        self.report({"INFO"}, f"Camera at ({cam.x_m:.0f}, {cam.y_m:.0f}) m, "
                              f"{cam.height_above_terrain_m:.0f} m above the ground, looking "
                              f"{cam.pitch_deg:.0f}° down")
        return {"FINISHED"}


classes = (
    RTC_OT_new_scene,
    RTC_OT_load_scene,
    RTC_OT_save_scene,
    RTC_OT_import_heightmap,
    RTC_OT_generate_terrain,
    RTC_OT_reset_generator_params,
    RTC_OT_frame_terrain,
)
