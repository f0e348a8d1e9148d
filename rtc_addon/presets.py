"""The preset gallery: the shipped scenes (``scenes/*.toml``) picked by picture.

Thumbnails are rendered once and shipped (``scenes/thumbnails/NAME.png``,
``tools/make_thumbnails.py``) and shown through ``bpy.utils.previews`` in a
``template_icon_view`` of ``WindowManager.rtc_preset`` (window-manager data: not
saved in the .blend, not undone). Load Preset puts the chosen scene into the RTC
settings and builds it, so the viewport shows the look at once.
"""

from __future__ import annotations

import pathlib

import bpy
import bpy.utils.previews
from bpy.props import EnumProperty, StringProperty

from ..terrain_model.errors import RTCError

SCENES_DIR = pathlib.Path(__file__).resolve().parents[1] / "scenes"
THUMBNAILS_DIR = SCENES_DIR / "thumbnails"

_state: dict = {"previews": None, "items": []}


def preset_files() -> list:
    """The shipped scene files, the default first, then by name."""
    files = sorted(SCENES_DIR.glob("*.toml"))
    return sorted(files, key=lambda p: (p.stem != "default", p.stem))


def _title(path: pathlib.Path) -> str:
    from ..terrain_model.scene_io import load_scene

    try:
        name = load_scene(path).name
    except RTCError:
        name = None
    return name if isinstance(name, str) and name else path.stem.replace("_", " ").title()


def preset_items(_self=None, _context=None) -> list:
    """EnumProperty items (id, title, description, icon id, number), one per preset; the
    list is kept (Blender keeps only pointers to its strings)."""
    if _state["items"]:
        return _state["items"]
    pcoll = _state["previews"]
    items = []
    for i, path in enumerate(preset_files()):
        icon = 0
        thumb = THUMBNAILS_DIR / f"{path.stem}.png"
        if pcoll is not None and thumb.is_file():
            icon = (pcoll.get(path.stem) or pcoll.load(path.stem, str(thumb), "IMAGE")).icon_id
        items.append((path.stem, _title(path), f"Load the preset {path.name}", icon, i))
    _state["items"] = items
    return items


def preset_path(stem: str) -> pathlib.Path:
    return SCENES_DIR / f"{stem}.toml"


class RTC_OT_load_preset(bpy.types.Operator):
    """Load the chosen preset into the RTC settings and build it (terrain, material, camera)"""

    bl_idname = "rtc.load_preset"
    bl_label = "Load Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: StringProperty(name="Preset", description="Its name in scenes/ (default: the "
                           "gallery's choice)", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        from .operators_terrain import scene_poll

        return scene_poll(cls, context, "load a preset")

    def execute(self, context):
        from .operators_render import build
        from .operators_terrain import load_scene_file

        stem = self.preset or context.window_manager.rtc_preset
        path = preset_path(stem)
        try:
            scene = load_scene_file(context, path)
            build(context)
        except RTCError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Loaded and built the preset {scene.name!r}")
        return {"FINISHED"}


classes = (RTC_OT_load_preset,)


def register():
    _state["previews"] = bpy.utils.previews.new()
    _state["items"] = []
    bpy.types.WindowManager.rtc_preset = EnumProperty(
        name="Preset", description="A shipped RTC scene: pick it by its picture, then Load",
        items=preset_items)


def unregister():
    del bpy.types.WindowManager.rtc_preset
    if _state["previews"] is not None:
        bpy.utils.previews.remove(_state["previews"])
    _state["previews"] = None
    _state["items"] = []
