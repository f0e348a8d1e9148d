"""Every sidebar panel's draw (and the layer UIList) for each layer configuration.

Background bpy has no UI to draw into, so ``draw`` runs with a recording layout
checked against Blender's own API: each call must be a ``UILayout`` function
with valid keyword names, every ``prop`` must name a property that exists on
its data (a typo fails here), every ``operator`` a registered operator (and
the properties set on it must exist), every icon a real icon, every layout
attribute a real ``UILayout`` attribute."""

from __future__ import annotations

import pathlib
import types

import pytest

import bpy

from rtc_terrain.rtc_addon import convert, registration, ui_lists, ui_panels
from rtc_terrain.terrain_model import scene_io
from rtc_terrain.terrain_model.generators import GENERATOR_PARAMS, KINDS

ROOT = pathlib.Path(__file__).resolve().parents[2]

_FUNCS = bpy.types.UILayout.bl_rna.functions
_LAYOUT_ATTRS = set(bpy.types.UILayout.bl_rna.properties.keys())
_ICONS = set(_FUNCS["prop"].parameters["icon"].enum_items.keys())
_SUBLAYOUTS = {"row", "column", "box", "split", "grid_flow", "column_flow"}


class OperatorRecorder:
    def __init__(self, idname):
        module, name = idname.split(".")
        op = getattr(getattr(bpy.ops, module), name)
        object.__setattr__(self, "_rna", op.get_rna_type())
        object.__setattr__(self, "idname", idname)

    def __setattr__(self, key, value):
        assert key in self._rna.properties, f"{self.idname} has no property {key!r}"
        object.__setattr__(self, key, value)


class Recorder:
    """A stand-in for bpy.types.UILayout that checks and records every call."""

    def __init__(self, log):
        object.__setattr__(self, "log", log)

    def __setattr__(self, key, value):
        assert key in _LAYOUT_ATTRS, f"UILayout has no attribute {key!r}"
        object.__setattr__(self, key, value)

    def _check(self, name, kwargs):
        assert name in _FUNCS, f"UILayout has no function {name!r}"
        params = set(_FUNCS[name].parameters.keys())
        bad = set(kwargs) - params
        assert not bad, f"UILayout.{name}: unknown keywords {bad}"
        icon = kwargs.get("icon")
        if icon is not None:
            assert icon in _ICONS, f"unknown icon {icon!r}"

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)

        def call(*args, **kwargs):
            self._check(name, kwargs)
            self.log.append((name, args, kwargs))
            if name in _SUBLAYOUTS:
                return Recorder(self.log)
            return None
        return call

    def prop(self, data, prop, **kwargs):
        self._check("prop", kwargs)
        assert prop in data.bl_rna.properties, f"{data!r} has no property {prop!r}"
        assert hasattr(data, prop)
        self.log.append(("prop", (data, prop), kwargs))

    def operator(self, idname, **kwargs):
        self._check("operator", kwargs)
        rec = OperatorRecorder(idname)
        self.log.append(("operator", (idname,), kwargs))
        return rec

    def template_list(self, listtype_name, list_id, dataptr, propname, active_dataptr,
                      active_propname, **kwargs):
        self._check("template_list", kwargs)
        assert hasattr(bpy.types, listtype_name), f"no UIList {listtype_name!r}"
        assert propname in dataptr.bl_rna.properties
        assert active_propname in active_dataptr.bl_rna.properties
        self.log.append(("template_list", (listtype_name, propname), kwargs))


def props_drawn(log):
    return [(args[0], args[1]) for name, args, _ in log if name == "prop"]


def ops_drawn(log):
    return [args[0] for name, args, _ in log if name == "operator"]


def draw_all(context):
    """Draw every panel that polls true; {panel idname: log}."""
    out = {}
    for cls in ui_panels.classes:
        if hasattr(cls, "poll") and not cls.poll(context):
            continue
        log = []
        fake = types.SimpleNamespace(layout=Recorder(log), bl_label=cls.bl_label)
        if hasattr(cls, "draw_header"):
            cls.draw_header(fake, context)
        cls.draw(fake, context)
        out[cls.bl_idname] = log
    return out


TERRAIN_PANELS = ("RTC_PT_terrain", "RTC_PT_terrain_file", "RTC_PT_terrain_generator",
                  "RTC_PT_terrain_mesh", "RTC_PT_terrain_erosion")


def terrain_log(logs):
    """The Terrain panel and its sub-panels, drawn one after the other."""
    return [entry for name in TERRAIN_PANELS for entry in logs[name]]


def draw_list(context, props, filter_name=""):
    """filter_items + draw_item of the layer UIList for the visible items; their logs."""
    ul = ui_lists.RTC_UL_layers
    fake = types.SimpleNamespace(filter_name=filter_name, layout_type="DEFAULT",
                                 bitflag_filter_item=1 << 30)
    flags, order = ul.filter_items(fake, context, props, "layers")
    assert order == [] and len(flags) == len(props.layers)
    logs = {}
    for i, item in enumerate(props.layers):
        if not flags[i]:
            continue
        log = []
        ul.draw_item(fake, context, Recorder(log), props, item, 0, props,
                     "active_layer_index", i)
        logs[item.name] = log
    return logs


@pytest.fixture
def props(addon):
    """Here: the settings of scenes/default.toml (the panels show a full tree)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    p = bpy.context.scene.rtc
    convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "default.toml"), p)
    return p


def select(props, name):
    props.active_layer_index = [item.name for item in props.layers].index(name)


# --------------------------------------------------------------------------


def test_panel_conventions(addon):
    ids = [cls.bl_idname for cls in ui_panels.classes]
    assert len(set(ids)) == len(ids)
    for cls in ui_panels.classes:
        assert cls.__name__.startswith("RTC_PT_") and cls.bl_idname == cls.__name__
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ("VIEW_3D", "UI", "RTC")
        assert cls.is_registered
    for cls in registration.classes:
        name = cls.__name__
        if issubclass(cls, bpy.types.Operator):
            assert name.startswith("RTC_OT_")
            module, op = cls.bl_idname.split(".")
            assert module == "rtc" and op == name[len("RTC_OT_"):]
            assert hasattr(cls, "poll"), name
        elif issubclass(cls, bpy.types.UIList):
            assert name.startswith("RTC_UL_")


def test_root_selected(props):
    props.active_layer_index = 0
    logs = draw_all(bpy.context)
    assert set(logs) == {cls.bl_idname for cls in ui_panels.classes}
    cond = logs["RTC_PT_layer_conditions"]
    assert not props_drawn(cond)                      # the base layer has no conditions
    assert any(name == "label" and "covers everywhere" in kw.get("text", "")
               for name, _, kw in cond)
    layers = logs["RTC_PT_layers"]
    assert ops_drawn(layers)[:7] == ["rtc.add_child_layer", "rtc.add_sibling_layer",
                                     "rtc.remove_layer", "rtc.move_layer_up",
                                     "rtc.move_layer_down", "rtc.indent_layer",
                                     "rtc.outdent_layer"]
    assert ("template_list", ("RTC_UL_layers", "layers"), {"rows": 6}) in layers
    render = ops_drawn(logs["RTC_PT_render"])
    assert render == ["rtc.predict_quality", "rtc.build_terrain", "rtc.render_image",
                      "rtc.export_match_cycles", "rtc.export_rsl", "rtc.export_maps"]
    # Build, Render and Export at the top of the tab, without scrolling
    assert ops_drawn(logs["RTC_PT_scene"])[-3:] == [render[1], render[2], render[4]]
    terrain = ops_drawn(logs["RTC_PT_terrain"])
    assert terrain == ["rtc.import_heightmap", "rtc.generate_terrain"]
    drawn = {p for _, p in props_drawn(terrain_log(logs))}
    assert {"kind", "seed", "height_scale", "cell_size_m", "flip_ns", "subdivision_viewport",
            "subdivision_render"} <= drawn


def test_child_selected(props):
    select(props, "Lichen")
    logs = draw_all(bpy.context)
    cond = {p for _, p in props_drawn(logs["RTC_PT_layer_conditions"])}
    assert {"height_unit", "use_min_height", "min_height", "use_max_height", "max_height",
            "crossover_height", "use_min_slope", "min_slope", "use_max_slope", "max_slope",
            "crossover_slope", "use_crossover_noise", "frequency", "amplitude", "octaves",
            "persistence"} <= cond
    colours = {p for _, p in props_drawn(logs["RTC_PT_layer_colours"])}
    assert {"colour_1", "colour_2", "colour_3", "colour_4", "frequency"} <= colours
    bump = props_drawn(logs["RTC_PT_layer_bump"])
    assert ("enabled" in {p for _, p in bump}) and {"size_m", "bumpiness", "mimic"} <= {
        p for _, p in bump}
    layer = {p for _, p in props_drawn(logs["RTC_PT_layer"])}
    assert {"name", "enabled", "noise_seed", "ka", "kd"} <= layer
    rows = draw_list(bpy.context, props)
    assert list(rows) == ["Soil", "Grass", "Rock", "Lichen", "Snow"]
    # Lichen is indented twice (depth 2) and has no disclosure triangle
    blanks = [kw for name, _, kw in rows["Lichen"] if name == "label" and kw.get("icon") == "BLANK1"]
    assert len(blanks) == 3                               # 2 levels + the empty triangle slot
    rock = [kw for name, args, kw in rows["Rock"] if name == "prop" and args[1] == "expanded"]
    assert rock and rock[0]["icon"] == "DISCLOSURE_TRI_DOWN"
    assert any(name == "prop" and args[1] == "name" for name, args, _ in rows["Lichen"])
    assert any(name == "prop" and args[1] == "enabled" for name, args, _ in rows["Lichen"])


def test_layer_with_all_conditions_on(props):
    select(props, "Snow")
    c = props.layers[props.active_layer_index].conditions
    c.use_min_height = c.use_max_height = c.use_min_slope = c.use_max_slope = True
    c.use_crossover_noise = True
    c.min_height, c.max_height = 0.2, 0.9
    c.height_unit = "metres"
    logs = draw_all(bpy.context)
    cond = logs["RTC_PT_layer_conditions"]
    labels = [kw.get("heading", "") for name, _, kw in cond if name == "row"]
    texts = [kw.get("text", "") for name, _, kw in cond if name == "label"]
    assert "Min Height" in labels and "Max Slope" in labels
    assert texts == ["Height, metres", "Slope, degrees"]       # the unit on its own line
    c.height_unit = "ratio"
    logs = draw_all(bpy.context)
    assert [kw.get("text", "") for name, _, kw in logs["RTC_PT_layer_conditions"]
            if name == "label"][0] == "Height, ratio of the relief"


#: Characters a property label in a split layout shows at the default sidebar width and UI
#: scale 1.0 (the left 40 %; a checkbox's text has the right 60 %), as the real Blender 4.3
#: shows them (docs/screenshots/)
LABEL_CHARS = 16
CHECKBOX_CHARS = 24


def test_no_split_label_is_cut_at_the_default_sidebar_width(props):
    """Row headings and prop texts of split layouts stay within what the default sidebar
    shows (a heuristic in characters; the screenshots are the judge)."""
    select(props, "Snow")
    c = props.layers[props.active_layer_index].conditions
    c.use_min_height = c.use_max_height = c.use_min_slope = c.use_max_slope = True
    long = []
    for unit in ("metres", "ratio", "above_water"):
        c.height_unit = unit
        for panel, log in draw_all(bpy.context).items():
            for name, args, kw in log:
                if name == "row":
                    text = kw.get("heading")
                elif name == "prop":
                    data, prop = args
                    rna = data.bl_rna.properties[prop]
                    text = kw.get("text", rna.name)
                else:
                    continue
                limit = CHECKBOX_CHARS if name == "prop" and rna.type == "BOOLEAN" \
                    else LABEL_CHARS
                if text and len(text) > limit:
                    long.append((panel, text))
    assert not long, sorted(set(long))


def test_collapsed_parent_hides_its_children(props):
    select(props, "Rock")
    props.layers[props.active_layer_index].expanded = False
    rows = draw_list(bpy.context, props)
    assert list(rows) == ["Soil", "Grass", "Rock", "Snow"]
    rock = [kw for name, args, kw in rows["Rock"] if name == "prop" and args[1] == "expanded"]
    assert rock[0]["icon"] == "DISCLOSURE_TRI_RIGHT"
    # the base collapsed hides everything else
    props.layers[0].expanded = False
    assert list(draw_list(bpy.context, props)) == ["Soil"]
    # a typed name filter shows matches regardless of collapse
    assert list(draw_list(bpy.context, props, filter_name="lich")) == ["Lichen"]
    draw_all(bpy.context)


def test_disabled_layer_row_is_inactive(props):
    select(props, "Rock")
    props.layers[props.active_layer_index].enabled = False
    assert not ui_lists.enabled_in_tree(props.layers, 3)          # Lichen under Rock
    assert ui_lists.enabled_in_tree(props.layers, 4)              # Snow
    draw_list(bpy.context, props)


@pytest.mark.parametrize("kind", KINDS)
def test_terrain_panel_draws_every_generator_kind(props, kind):
    props.terrain.generator.kind = kind
    log = terrain_log(draw_all(bpy.context))
    drawn = {p for _, p in props_drawn(log)}
    assert set(GENERATOR_PARAMS[kind]) <= drawn


def test_terrain_panel_with_a_file(props):
    bpy.ops.rtc.load_scene(filepath=str(ROOT / "scenes" / "mountains_ii.toml"))
    log = terrain_log(draw_all(bpy.context))
    drawn = {p for _, p in props_drawn(log)}
    assert {"path", "format", "raw_width", "byte_order", "nodata", "use_elevation_range",
            "elevation_range_m"} <= drawn


def test_preview_on_and_uninitialised_scene(props):
    props.coverage_preview = True
    logs = draw_all(bpy.context)
    kw = [kw for name, args, kw in logs["RTC_PT_layers"]
          if name == "operator" and args[0] == "rtc.toggle_coverage_preview"]
    assert kw[0]["depress"] is True and kw[0]["text"] == "Hide Coverage"
    props.coverage_preview = False
    props.layers.clear()
    logs = draw_all(bpy.context)
    assert set(logs) == {"RTC_PT_scene", "RTC_PT_presets"}     # a newcomer can pick a look
    assert ops_drawn(logs["RTC_PT_scene"]) == ["rtc.new_scene", "rtc.load_scene"]


def test_import_operator_draw(props):
    """The import options drawn in the file browser exist on the operator."""
    from rtc_terrain.rtc_addon.operators_terrain import RTC_OT_import_heightmap

    rna = bpy.ops.rtc.import_heightmap.get_rna_type()
    values = {}
    for p in rna.properties:
        if p.identifier in ("rna_type", "files"):
            continue
        values[p.identifier] = (tuple(p.default_array) if getattr(p, "is_array", False)
                                else getattr(p, "default", None))
    log = []
    fake = types.SimpleNamespace(layout=Recorder(log), bl_rna=rna, **values)
    RTC_OT_import_heightmap.draw(fake, bpy.context)
    drawn = {p for _, p in props_drawn(log)}
    assert {"format", "bits", "width", "byte_order", "flip_ns", "height_scale", "use_cell_size",
            "cell_size_m", "use_elevation_range", "elevation_range_m", "nodata",
            "decimate"} <= drawn
    assert not [kw for name, _, kw in log if name == "label"]      # no file: nothing to say
    # a chosen DEM with a sidecar: the dialog says what the file sets
    values["filepath"] = str(ROOT / "scenes" / "dems" / "maunga_whau_nz.r16")
    log = []
    RTC_OT_import_heightmap.draw(types.SimpleNamespace(layout=Recorder(log), bl_rna=rna,
                                                       **values), bpy.context)
    text = " ".join(kw.get("text", "") for name, _, kw in log if name == "label")
    assert text.startswith("From the file") and "87 × 61 samples" in text


def test_render_panel_shows_the_octave_split(props):
    """Render › Octaves › Near/Far: the last build's split line is drawn under it (wrapped);
    not with another octave mode."""
    wm = bpy.context.window_manager
    text = ("near/far octave split at 433 m (blended to 541 m): beyond it 33 octaves fewer "
            "over the layers")
    wm.rtc_octave_split = text
    try:
        props.image.octaves = "near_far"
        labels = [kw.get("text", "") for name, _, kw in draw_all(bpy.context)["RTC_PT_render"]
                  if name == "label"]
        assert " ".join(lb for lb in labels if lb).find("split at 433 m") >= 0
        props.image.octaves = "footprint"
        labels = [kw.get("text", "") for name, _, kw in draw_all(bpy.context)["RTC_PT_render"]
                  if name == "label"]
        assert not any("433 m" in lb for lb in labels)
    finally:
        wm.rtc_octave_split = ""
        props.image.octaves = "full"
