"""Every rtc.* operator driven through bpy.ops with real data: the layer tree
(against the model's own tree operations), heightmap import (good and bad
files), generate, build/rebuild, the coverage preview, RSL export and render."""

from __future__ import annotations

import json
import pathlib
import random
import re

import numpy as np
import pytest

import bpy

from rtc_terrain.rtc_addon import convert, operators_terrain, preview_overlay
from rtc_terrain.terrain_model import layers as tree
from rtc_terrain.terrain_model import scene_io
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.heightmap_io import load_heightmap, save_heightmap
from rtc_terrain.terrain_model.layers import Layer, flatten
from rtc_terrain.terrain_model.plan import plan_scene
from rtc_terrain.terrain_model.preview import effective_mask_of
from rtc_terrain.terrain_model.reference import grid_points_normals

ROOT = pathlib.Path(__file__).resolve().parents[2]


def listing(props):
    return [(item.name, item.depth) for item in props.layers]


def model_listing(root):
    return [(layer.name, depth) for layer, depth in flatten(root)]


def select(props, name):
    props.active_layer_index = [item.name for item in props.layers].index(name)


def small_generator(props, size=17, kind="perlin"):
    g = props.terrain.generator
    g.kind = kind
    g.width = g.height = size
    g.relief_m = 20.0
    props.terrain.subdivision_viewport = 0
    props.terrain.subdivision_render = 0
    props.image.width, props.image.height, props.image.samples = 32, 24, 2
    props.image.denoise = False


def datablock_counts():
    out = {}
    for name in dir(bpy.data):
        coll = getattr(bpy.data, name, None)
        if isinstance(coll, bpy.types.bpy_prop_collection) and name not in ("window_managers",):
            try:
                out[name] = len(coll)
            except TypeError:
                pass
    return out


# --------------------------------------------------------------------------
# The layer tree
# --------------------------------------------------------------------------


def test_tree_operators_build_the_expected_list(props):
    assert listing(props) == [("Base", 0)]
    assert bpy.ops.rtc.add_child_layer(name="A") == {"FINISHED"}
    assert listing(props) == [("Base", 0), ("A", 1)] and props.active_layer_index == 1
    bpy.ops.rtc.add_sibling_layer(name="B")
    bpy.ops.rtc.add_child_layer(name="B1")
    assert listing(props) == [("Base", 0), ("A", 1), ("B", 1), ("B1", 2)]
    assert props.layers[props.active_layer_index].name == "B1"

    select(props, "A")
    bpy.ops.rtc.move_layer_down()
    assert listing(props) == [("Base", 0), ("B", 1), ("B1", 2), ("A", 1)]
    assert props.layers[props.active_layer_index].name == "A"
    bpy.ops.rtc.move_layer_up()
    assert listing(props) == [("Base", 0), ("A", 1), ("B", 1), ("B1", 2)]

    select(props, "B")
    bpy.ops.rtc.indent_layer()
    assert listing(props) == [("Base", 0), ("A", 1), ("B", 2), ("B1", 3)]
    assert props.layers[props.active_layer_index].name == "B"
    bpy.ops.rtc.outdent_layer()
    assert listing(props) == [("Base", 0), ("A", 1), ("B", 1), ("B1", 2)]

    select(props, "B")
    bpy.ops.rtc.remove_layer(keep_children=True)
    assert listing(props) == [("Base", 0), ("A", 1), ("B1", 1)]
    assert props.layers[props.active_layer_index].name == "B1"
    bpy.ops.rtc.remove_layer()
    assert listing(props) == [("Base", 0), ("A", 1)]
    assert props.layers[props.active_layer_index].name == "A"


def test_new_layers_get_unique_names_and_noise_seeds(props):
    for _ in range(3):
        props.active_layer_index = 0
        bpy.ops.rtc.add_child_layer()
    names = [item.name for item in props.layers]
    assert names == ["Base", "Layer", "Layer 1", "Layer 2"]
    seeds = [item.noise_seed for item in props.layers]
    assert len(set(seeds)) == len(seeds)


@pytest.mark.parametrize("op, message", [
    ("remove_layer", "The base layer cannot be removed"),
    ("move_layer_up", "The base layer cannot be moved"),
    ("move_layer_down", "The base layer cannot be moved"),
    ("indent_layer", "The base layer cannot be indented"),
    ("outdent_layer", "The base layer cannot be outdented"),
    ("add_sibling_layer", "The base layer cannot have siblings"),
])
def test_poll_refuses_on_the_base_layer_and_says_why(props, op, message):
    bpy.ops.rtc.add_child_layer(name="A")
    props.active_layer_index = 0
    operator = getattr(bpy.ops.rtc, op)
    assert not operator.poll()
    with pytest.raises(RuntimeError, match=message):
        operator()
    assert listing(props) == [("Base", 0), ("A", 1)]


def test_poll_messages_for_siblings_and_selection(props):
    bpy.ops.rtc.add_child_layer(name="A")
    with pytest.raises(RuntimeError, match="already the first of its siblings"):
        bpy.ops.rtc.move_layer_up()
    with pytest.raises(RuntimeError, match="already the last of its siblings"):
        bpy.ops.rtc.move_layer_down()
    with pytest.raises(RuntimeError, match="needs a sibling above"):
        bpy.ops.rtc.indent_layer()
    with pytest.raises(RuntimeError, match="already a child of the base layer"):
        bpy.ops.rtc.outdent_layer()
    props.active_layer_index = 7
    with pytest.raises(RuntimeError, match="No layer selected"):
        bpy.ops.rtc.add_child_layer()
    props.layers.clear()
    with pytest.raises(RuntimeError, match="no layers yet"):
        bpy.ops.rtc.add_child_layer()


_OPS = {
    "add_child_layer": lambda root, path, name: tree.add_child(root, path, Layer(name=name)),
    "add_sibling_layer": lambda root, path, name: tree.add_sibling(root, path, Layer(name=name)),
    "remove_layer": lambda root, path, keep: tree.remove(root, path, keep_children=keep),
    "move_layer_up": lambda root, path, _: tree.move_up(root, path),
    "move_layer_down": lambda root, path, _: tree.move_down(root, path),
    "indent_layer": lambda root, path, _: tree.indent(root, path),
    "outdent_layer": lambda root, path, _: tree.outdent(root, path),
}


def test_random_operator_sequences_match_the_model(props):
    """Same semantics as the model's tree ops; poll refuses exactly what the model
    refuses (ValueError) or would do nothing about."""
    rng = random.Random(1234)
    root = Layer(name="Base")
    selected = ()
    counter = 0
    for step in range(160):
        op = rng.choice(list(_OPS))
        if len(props.layers) > 1 and rng.random() < 0.5:
            props.active_layer_index = rng.randrange(len(props.layers))
        selected = tree.path_of_index(root, props.active_layer_index)
        counter += 1
        arg = f"L{counter}" if op.startswith("add") else rng.random() < 0.5
        try:
            expected_root, expected_path = _OPS[op](root, selected, arg)
            model_refuses = model_listing(expected_root) == model_listing(root)
        except ValueError:
            model_refuses = True
        operator = getattr(bpy.ops.rtc, op)
        assert operator.poll() == (not model_refuses), (step, op, listing(props), selected)
        if model_refuses:
            continue
        kwargs = {"name": arg} if op.startswith("add") else (
            {"keep_children": arg} if op == "remove_layer" else {})
        assert operator(**kwargs) == {"FINISHED"}
        root = expected_root
        assert listing(props) == model_listing(root), (step, op)
        assert props.active_layer_index == convert.index_of_path(root, expected_path)
        assert convert.path_of(props, props.active_layer_index) == expected_path


def test_tree_ops_keep_layer_settings_and_collapse_state(props):
    convert.scene_to_props(scene_io.load_scene(ROOT / "scenes" / "default.toml"), props)
    before = {item.name: convert.item_to_layer(item) for item in props.layers}
    select(props, "Rock")
    props.layers[props.active_layer_index].expanded = False
    bpy.ops.rtc.move_layer_down()        # Rock (with Lichen) below Snow
    assert listing(props) == [("Soil", 0), ("Grass", 1), ("Snow", 1), ("Rock", 1), ("Lichen", 2)]
    after = {item.name: convert.item_to_layer(item) for item in props.layers}
    assert after == before
    assert props.layers[3].expanded is False
    # adding a child to a collapsed layer expands it, so the new layer is visible
    bpy.ops.rtc.add_child_layer(name="Moss")
    assert props.layers[3].expanded is True
    assert props.layers[props.active_layer_index].name == "Moss"


def test_undo_needs_a_window_undo_stack():
    """The bpy module runs without an undo stack (``ed.undo`` cannot poll): undo of the
    tree operators is tested in the real Blender (tests/rtc_addon/test_addon_install.py)."""
    assert not bpy.ops.ed.undo.poll()
    for cls in (bpy.types.RTC_OT_add_child_layer, bpy.types.RTC_OT_remove_layer,
                bpy.types.RTC_OT_indent_layer, bpy.types.RTC_OT_import_heightmap,
                bpy.types.RTC_OT_build_terrain, bpy.types.RTC_OT_load_scene):
        assert {"REGISTER", "UNDO"} <= set(cls.bl_options), cls


# --------------------------------------------------------------------------
# Import, generate, build
# --------------------------------------------------------------------------


def write_r16(path, rows=17, cols=17):
    y, x = np.mgrid[0:rows, 0:cols]
    heights = (x * 3.0 + y * 1.0 + 10.0).astype(np.float32)       # metres, north-up
    save_heightmap(Heightmap(heights), path)
    return heights


def test_import_heightmap_r16(props, tmp_path):
    path = tmp_path / "ramp.r16"
    write_r16(path)
    objects = len(bpy.data.objects)
    assert bpy.ops.rtc.import_heightmap(filepath=str(path), flip_ns=True, height_scale=2.0,
                                        use_cell_size=True, cell_size_m=5.0) == {"FINISHED"}
    obj = bpy.data.objects[operators_terrain.TERRAIN_NAME]
    assert len(bpy.data.objects) == objects + 2                 # the terrain and its camera
    assert bpy.context.scene.camera.name == "RTC Camera"        # framed on the new terrain
    assert props.terrain_object == obj
    assert (obj["rtc_rows"], obj["rtc_cols"], obj["rtc_cell_size_m"]) == (17, 17, 5.0)
    expected = load_heightmap(path, flip_ns=True, height_scale=2.0, cell_size_m=5.0)
    co = np.empty(17 * 17 * 3, np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    np.testing.assert_allclose(co.reshape(17, 17, 3)[:, :, 2],
                               expected.heights - expected.heights.min(), atol=1e-5)
    t = props.terrain
    assert (t.path, t.use_generator, t.flip_ns, t.height_scale, t.use_cell_size,
            t.cell_size_m, t.format) == (str(path), False, True, 2.0, True, 5.0, "AUTO")
    spec = convert.props_to_scene(props).terrain
    assert spec.path == str(path) and spec.generator is None and spec.cell_size_m == 5.0


def test_import_raw_bits_and_width_options(props, tmp_path):
    heights = np.arange(6 * 4, dtype=np.uint16).reshape(4, 6) * 256
    path = tmp_path / "wide.raw"
    heights.astype("<u2").tofile(path)
    assert bpy.ops.rtc.import_heightmap(filepath=str(path), bits="16", width=6) == {"FINISHED"}
    obj = props.terrain_object
    assert (obj["rtc_rows"], obj["rtc_cols"]) == (4, 6)
    assert obj["rtc_range_m"] == pytest.approx(23.0)
    assert props.terrain.format == "raw16" and props.terrain.raw_width == 6


def test_import_keeps_generator_settings(props, tmp_path):
    props.terrain.generator.seed = 77
    path = tmp_path / "ramp.r16"
    write_r16(path)
    bpy.ops.rtc.import_heightmap(filepath=str(path))
    assert props.terrain.generator.seed == 77 and not props.terrain.use_generator


@pytest.mark.parametrize("content, name, message", [
    (b"\x00" * 7, "odd.r16", "odd.r16"),
    (b"not a png at all", "fake.png", "fake.png"),
    (b"\x00\x01" * 8, "x.xyz", "unknown heightmap extension"),
])
def test_import_bad_file_is_cancelled_cleanly(props, tmp_path, content, name, message):
    good = tmp_path / "good.r16"
    write_r16(good)
    bpy.ops.rtc.import_heightmap(filepath=str(good))
    terrain_before = convert.props_to_scene(props).terrain
    bad = tmp_path / name
    bad.write_bytes(content)
    counts = datablock_counts()
    with pytest.raises(RuntimeError) as err:
        bpy.ops.rtc.import_heightmap(filepath=str(bad))
    assert message in str(err.value)
    assert "Traceback" not in str(err.value)
    assert datablock_counts() == counts
    assert convert.props_to_scene(props).terrain == terrain_before


def test_import_that_would_not_fit_is_an_error_in_the_panels_words(props, tmp_path,
                                                                    monkeypatch):
    """Terrain › Mesh = Full on a map whose subdivided mesh would not fit: refused before
    anything is built, naming the estimate, the memory and the panel fields to change; Auto
    imports the same map as an adaptive terrain and says so."""
    path = tmp_path / "ramp.r16"
    y, x = np.mgrid[0:257, 0:257]
    save_heightmap(Heightmap((x * 0.3 + y * 0.2 + 10.0).astype(np.float32)), path)
    props.terrain.subdivision_render = 4
    props.terrain.mesh = "full"
    props.image.width, props.image.height = 64, 36
    # the full mesh needs about 4.3 GB; the adaptive one 0.4 GB (Blender 5.0) or 1.3 GB (4.2)
    monkeypatch.setenv("RTC_MEMORY_AVAILABLE_MB", "2400")
    counts = datablock_counts()
    with pytest.raises(RuntimeError) as ei:
        bpy.ops.rtc.import_heightmap(filepath=str(path))
    msg = str(ei.value)
    assert "Terrain › Mesh: the build would need about" in msg and "2.3 GB available" in msg
    assert "lower Terrain › Render Subdivision or set Terrain › Mesh to Adaptive" in msg
    assert "terrain.subdivision_render" not in msg                 # not the scene file's words
    assert datablock_counts() == counts and props.terrain.path == ""
    props.terrain.mesh = "auto"
    monkeypatch.setenv("RTC_CACHE", str(tmp_path / "cache"))
    assert bpy.ops.rtc.import_heightmap(filepath=str(path)) == {"FINISHED"}
    obj = props.terrain_object
    assert obj["rtc_method"] == "adaptive" and obj["rtc_rows"] == 257
    assert len(obj.data.vertices) == 257 * 257                      # k = 1: 256 quads a side


def test_import_failing_while_building_leaves_nothing(props, tmp_path):
    """The name is taken by a non-mesh object: the model refuses; nothing half-built remains."""
    cam = bpy.data.objects.new(operators_terrain.TERRAIN_NAME, bpy.data.cameras.new("c"))
    bpy.context.scene.collection.objects.link(cam)
    path = tmp_path / "ramp.r16"
    write_r16(path)
    counts = datablock_counts()
    with pytest.raises(RuntimeError, match="not a mesh"):
        bpy.ops.rtc.import_heightmap(filepath=str(path))
    assert datablock_counts() == counts
    assert props.terrain.path == ""


def test_file_handler_and_import_menu(addon):
    from rtc_terrain.rtc_addon import import_menu

    if hasattr(bpy.types, "FileHandler"):
        fh = bpy.types.RTC_FH_heightmap
        assert fh.bl_import_operator == "rtc.import_heightmap"
        exts = set(fh.bl_file_extensions.split(";"))
        assert exts == {".raw", ".r8", ".r16", ".hgt", ".ter", ".png", ".tif", ".tiff", ".exr"}
    draw_funcs = bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
    assert import_menu.menu_func_import in draw_funcs
    glob = bpy.ops.rtc.import_heightmap.get_rna_type().properties["filter_glob"].default
    assert glob == "*.raw;*.r8;*.r16;*.hgt;*.ter;*.png;*.tif;*.tiff;*.exr"


def test_generate_terrain(props):
    small_generator(props, 17)
    assert bpy.ops.rtc.generate_terrain() == {"FINISHED"}
    obj = props.terrain_object
    assert obj is not None and len(obj.data.vertices) == 17 * 17
    assert obj["rtc_range_m"] == pytest.approx(20.0, rel=1e-5)
    seed = props.terrain.generator.seed
    bpy.ops.rtc.generate_terrain(new_seed=True)
    assert props.terrain.generator.seed != seed
    assert sorted(o.name for o in bpy.data.objects) == ["RTC Camera", operators_terrain.TERRAIN_NAME]


def _camera(props):
    c = props.camera
    return (c.x_m, c.y_m, c.height_above_terrain_m, c.heading_deg, c.pitch_deg)


def test_the_camera_finds_a_new_terrain_unless_it_was_set_on_purpose(props, tmp_path):
    """Import/generate frame the camera (the whole terrain in view); a scene file's camera
    is kept for a regenerated terrain but not for another heightmap; one edited by hand is
    always kept; Frame Terrain frames it again."""
    from rtc_terrain.terrain_model.dicing import camera_frame
    from rtc_terrain.terrain_model.terrain import load_terrain

    bpy.ops.rtc.load_scene(filepath=str(ROOT / "scenes" / "default.toml"))
    assert props.camera_source == "FILE"
    from_file = _camera(props)
    bpy.ops.rtc.generate_terrain()
    assert _camera(props) == from_file                         # the preset's own view

    path = tmp_path / "ramp.r16"
    write_r16(path, rows=61, cols=41)
    assert bpy.ops.rtc.import_heightmap(filepath=str(path), width=41, use_cell_size=True,
                                        cell_size_m=10.0) == {"FINISHED"}
    assert props.camera_source == "AUTO" and _camera(props) != from_file
    scene = convert.props_to_scene(props)
    hm = load_terrain(scene)
    eye, rot, tan_h = camera_frame(scene, hm)
    corners = np.array([[sx * 200, sy * 300, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
    local = (corners - eye) @ rot
    assert np.all(-local[:, 2] > 0) and np.all(np.abs(local[:, 0] / -local[:, 2]) <= tan_h)
    cam_obj = bpy.context.scene.camera
    np.testing.assert_allclose(cam_obj.matrix_world.translation, eye, atol=1e-3)
    assert all(space.clip_end >= 4 * 600 for win in bpy.context.window_manager.windows
               for area in win.screen.areas for space in area.spaces
               if space.type == "VIEW_3D")
    assert bpy.context.window_manager.windows

    props.camera.height_above_terrain_m = 123.0                # by hand
    assert props.camera_source == "USER"
    assert bpy.ops.rtc.import_heightmap(filepath=str(path), width=41, use_cell_size=True,
                                        cell_size_m=5.0) == {"FINISHED"}
    assert props.camera.height_above_terrain_m == 123.0
    assert bpy.ops.rtc.frame_terrain() == {"FINISHED"}
    assert props.camera_source == "AUTO" and props.camera.height_above_terrain_m != 123.0


def test_generate_decimated_terrain_records_the_exact_factor_and_rms(props):
    from rtc_terrain.terrain_model.terrain import decimate, load_terrain

    small_generator(props, 33)
    props.terrain.decimate = 4
    assert bpy.ops.rtc.generate_terrain() == {"FINISHED"}
    obj = props.terrain_object
    assert len(obj.data.vertices) == 9 * 9
    scene = operators_terrain.model_scene(props)
    scene.terrain.path = None
    scene.terrain.decimate = 1
    _, rms = decimate(load_terrain(scene), 4)
    assert rms > 0
    # the full double, not the 4 digits of the note
    assert obj["rtc_decimate"] == 4 and obj["rtc_decimate_rms_m"] == rms
    props.terrain.decimate = 1
    bpy.ops.rtc.generate_terrain()
    assert obj["rtc_decimate"] == 1 and obj["rtc_decimate_rms_m"] == 0.0


def test_generator_error_is_reported(props):
    small_generator(props, 17)
    props.terrain.generator.params_perlin.feature_size_m = 1e-5   # far too small for the map
    counts = datablock_counts()
    with pytest.raises(RuntimeError, match="feature_size_m"):
        bpy.ops.rtc.generate_terrain()
    assert datablock_counts() == counts


def test_build_and_rebuild_leave_no_duplicates(props):
    from rtc_terrain.node_groups import build

    assert operators_terrain.TERRAIN_NAME == build.TERRAIN_NAME
    small_generator(props, 17)
    bpy.ops.rtc.add_child_layer(name="Rock")
    c = props.layers[1].conditions
    c.use_min_slope, c.min_slope, c.crossover_slope = True, 20.0, 5.0
    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    obj = bpy.data.objects[build.TERRAIN_NAME]
    assert obj.data.materials[0] == bpy.data.materials[build.MATERIAL_NAME]
    assert props.terrain_object == obj
    c.min_slope = 25.0
    props.terrain.generator.seed = 3
    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    for name in ("objects", "meshes", "materials", "node_groups", "cameras", "lights", "worlds"):
        names = [x.name for x in getattr(bpy.data, name)]
        assert not [n for n in names if n[-4:-3] == "." and n[-3:].isdigit()], (name, names)
    assert bpy.context.scene.camera.name == "RTC Camera"


def test_build_rejects_an_invalid_scene(props):
    small_generator(props, 17)
    props.layers[0].enabled = False
    with pytest.raises(RuntimeError, match="layers"):
        bpy.ops.rtc.build_terrain()
    assert operators_terrain.TERRAIN_NAME not in bpy.data.objects


def test_build_from_a_preset_with_a_relative_dem(props):
    bpy.ops.rtc.load_scene(filepath=str(ROOT / "scenes" / "mountains_ii.toml"))
    props.terrain.subdivision_render = 0
    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    obj = props.terrain_object
    assert (obj["rtc_rows"], obj["rtc_cols"]) == (344, 403)


# --------------------------------------------------------------------------
# Coverage preview
# --------------------------------------------------------------------------


def view3d_shadings():
    out = []
    for win in bpy.context.window_manager.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                sh = area.spaces.active.shading
                out.append((sh.type, sh.color_type))
    return out


def coverage_classes(obj):
    attr = obj.data.color_attributes[preview_overlay.ATTRIBUTE]
    buf = np.empty(len(attr.data) * 4, np.float32)
    attr.data.foreach_get("color", buf)
    rgba = buf.reshape(-1, 4)
    pal = preview_overlay._palette()
    d = np.abs(rgba[:, None, :] - pal[None, :, :]).sum(axis=-1)
    assert np.all(d.min(axis=1) < 1e-6)
    return d.argmin(axis=1)


def test_preview_toggle_shows_and_removes_without_leftovers(props):
    small_generator(props, 33)
    bpy.ops.rtc.generate_terrain()
    obj = props.terrain_object
    bpy.ops.rtc.add_child_layer(name="High")
    c = props.layers[1].conditions
    c.height_unit = "ratio"
    c.use_min_height, c.min_height, c.crossover_height = True, 0.5, 0.2
    user_attr = obj.data.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
    obj.data.color_attributes.active_color = user_attr
    for win in bpy.context.window_manager.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                area.spaces.active.shading.type = "MATERIAL"
                area.spaces.active.shading.color_type = "OBJECT"
    shading_before = view3d_shadings()
    assert shading_before
    counts = datablock_counts()

    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    assert props.coverage_preview
    attr = obj.data.color_attributes.get(preview_overlay.ATTRIBUTE)
    assert attr is not None and (attr.domain, attr.data_type) == ("POINT", "FLOAT_COLOR")
    assert obj.data.color_attributes.active_color.name == preview_overlay.ATTRIBUTE
    assert set(view3d_shadings()) == {("SOLID", "VERTEX")}
    classes = coverage_classes(obj)
    assert set(np.unique(classes)) == {0, 1, 2}          # uncovered, band, full all present

    # a condition change updates the colours at once (update= callback)
    c.min_height = 0.8
    assert (coverage_classes(obj) != classes).any()
    assert (coverage_classes(obj) == 2).sum() < (classes == 2).sum()
    # selecting the base layer shows full coverage everywhere
    props.active_layer_index = 0
    assert set(np.unique(coverage_classes(obj))) == {2}

    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    assert not props.coverage_preview
    assert obj.data.color_attributes.get(preview_overlay.ATTRIBUTE) is None
    assert obj.data.color_attributes.active_color.name == "Col"
    assert view3d_shadings() == shading_before
    assert datablock_counts() == counts
    assert props.coverage_restore == ""


def test_undo_of_show_coverage_puts_the_viewports_back(props):
    """Screens are not undone: after Ctrl+Z of Show Coverage the 3D views return to their
    own shading (not left in Solid › Attribute), Redo shows the colours again, and a later
    Show/Hide pair restores the user's shading, not the preview's."""
    small_generator(props, 17)
    bpy.ops.rtc.generate_terrain()
    obj_name = props.terrain_object.name
    for win in bpy.context.window_manager.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                area.spaces.active.shading.type = "MATERIAL"
    before = view3d_shadings()
    assert before and ("SOLID", "VERTEX") not in before
    bpy.ops.ed.undo_push(message="before the preview")
    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Show Coverage")
    assert set(view3d_shadings()) == {("SOLID", "VERTEX")}

    bpy.ops.ed.undo()
    props = bpy.context.scene.rtc
    assert not props.coverage_preview
    assert bpy.data.objects[obj_name].data.color_attributes.get(preview_overlay.ATTRIBUTE) is None
    assert view3d_shadings() == before

    bpy.ops.ed.redo()
    props = bpy.context.scene.rtc
    assert props.coverage_preview
    assert set(view3d_shadings()) == {("SOLID", "VERTEX")}
    bpy.ops.ed.undo()
    assert view3d_shadings() == before

    props = bpy.context.scene.rtc
    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    assert view3d_shadings() == before


def test_preview_matches_the_model_for_a_child_layer(props):
    """Colours = the model's effective mask (own × ancestors) classified full/band/none."""
    bpy.ops.rtc.load_scene(filepath=str(ROOT / "scenes" / "default.toml"))
    small_generator(props, 65, kind="ridged_multi_perlin")
    props.terrain.generator.params_ridged_multi_perlin.feature_size_m = 80.0
    bpy.ops.rtc.generate_terrain()
    obj = props.terrain_object
    select(props, "Lichen")
    bpy.ops.rtc.toggle_coverage_preview()
    got = coverage_classes(obj)

    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    z = co.reshape(65, 65, 3)[:, :, 2]
    points, normals = grid_points_normals(z, obj["rtc_cell_size_m"])
    root = convert.strip_ui(convert.props_to_scene(props).root)
    plan = plan_scene(root, float(z.max() - z.min()),
                      max(32 * obj["rtc_cell_size_m"], float(z.max() - z.min()), 1.0))
    index = [lp.name for lp in plan.layers].index("Lichen")
    eff = effective_mask_of(plan, index, points, normals).reshape(-1)
    want = (eff > 0).astype(int) + (eff >= 1).astype(int)
    np.testing.assert_array_equal(got, want)
    assert (want == 0).any() and (want == 2).any()
    # every layer's preview mask is the model's, bit for bit — also where a layer's crossover
    # noise was computed only on its bands (the first selection of a layer, fast)
    partial = 0
    entry = preview_overlay._terrain_cache(obj)
    for i, lp in enumerate(plan.layers):
        props.active_layer_index = i
        rn = preview_overlay._crossover_where_needed(entry, lp)
        partial += rn is not None and rn[0].size < len(points.reshape(-1, 3)) // 2
        np.testing.assert_array_equal(preview_overlay.effective_mask(bpy.context),
                                      effective_mask_of(plan, i, points, normals).reshape(-1),
                                      err_msg=lp.name)
    assert partial >= 1
    bpy.ops.rtc.toggle_coverage_preview()


def test_preview_of_terrain_analysis_conditions_matches_the_model(props):
    """Flow, curvature, exposure and aspect limits (with crossover noise) set in the sidebar:
    the preview's masks are the model's bit for bit — before a build (fields from the mesh's
    heights) and after it (the built scene's field images, what the render reads)."""
    from rtc_terrain.terrain_model.heightmap import Heightmap
    from rtc_terrain.terrain_model.terrain_fields import compute_fields

    bpy.ops.rtc.load_scene(filepath=str(ROOT / "scenes" / "default.toml"))
    small_generator(props, 65, kind="ridged_multi_perlin")
    props.terrain.generator.params_ridged_multi_perlin.feature_size_m = 80.0
    bpy.ops.rtc.generate_terrain()
    obj = props.terrain_object
    select(props, "Grass")
    c = props.layers[props.active_layer_index].conditions
    for name in ("use_min_height", "use_max_height", "use_min_slope", "use_max_slope"):
        setattr(c, name, False)
    c.use_min_flow, c.min_flow, c.crossover_flow = True, 0.5, 0.3
    c.use_max_curvature, c.max_curvature, c.crossover_curvature = True, 0.02, 0.01
    c.use_max_exposure, c.max_exposure, c.crossover_exposure = True, 0.9, 0.05
    c.use_aspect, c.min_aspect, c.max_aspect, c.crossover_aspect = True, 270.0, 90.0, 30.0
    c.use_crossover_noise = True

    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    z = co.reshape(65, 65, 3)[:, :, 2]
    cell = obj["rtc_cell_size_m"]
    points, normals = grid_points_normals(z, cell)
    fields = compute_fields(Heightmap(z, cell), ("flow", "curvature", "exposure"))
    root = convert.strip_ui(convert.props_to_scene(props).root)
    plan = plan_scene(root, float(z.max() - z.min()),
                      max(32 * cell, float(z.max() - z.min()), 1.0))
    assert plan.fields == ("flow", "curvature", "exposure") and plan.uses_aspect
    index = [lp.name for lp in plan.layers].index("Grass")
    want = effective_mask_of(plan, index, points, normals, fields).reshape(-1)
    assert 0.02 < float(np.mean(want > 0.5)) < 0.9
    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    np.testing.assert_array_equal(preview_overlay.effective_mask(bpy.context), want)
    got = coverage_classes(obj)
    np.testing.assert_array_equal(got, (want > 0).astype(int) + (want >= 1).astype(int))
    bpy.ops.rtc.toggle_coverage_preview()

    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    assert bpy.data.images.get("RTC Field flow") is not None
    assert bpy.ops.rtc.toggle_coverage_preview() == {"FINISHED"}
    np.testing.assert_allclose(preview_overlay.effective_mask(bpy.context), want, atol=1e-6)
    bpy.ops.rtc.toggle_coverage_preview()


def test_preview_survives_a_rebuild_and_save(props, tmp_path):
    small_generator(props, 17)
    bpy.ops.rtc.generate_terrain()
    bpy.ops.rtc.toggle_coverage_preview()
    bpy.ops.rtc.generate_terrain()          # mesh refilled in place: colours come back
    obj = props.terrain_object
    assert obj.data.color_attributes.get(preview_overlay.ATTRIBUTE) is not None
    restore = json.loads(props.coverage_restore)
    assert restore["object"] == obj.name
    blend = tmp_path / "p.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    props = bpy.context.scene.rtc
    assert props.coverage_preview
    bpy.ops.rtc.toggle_coverage_preview()
    assert props.terrain_object.data.color_attributes.get(preview_overlay.ATTRIBUTE) is None


def test_preview_poll_without_terrain(props):
    assert not bpy.ops.rtc.toggle_coverage_preview.poll()
    with pytest.raises(RuntimeError, match="No terrain object"):
        bpy.ops.rtc.toggle_coverage_preview()


# --------------------------------------------------------------------------
# Export and render
# --------------------------------------------------------------------------


def test_export_rsl(props, tmp_path):
    pytest.importorskip("rtc_terrain.rsl_export")
    small_generator(props, 17)
    out = tmp_path / "rsl"
    props.export_dir = str(out)
    assert bpy.ops.rtc.export_rsl() == {"FINISHED"}
    files = sorted(p.name for p in out.iterdir())
    assert "terrain.rib" in files and "terrain_shader.sl" in files
    with pytest.raises(RuntimeError, match="not empty"):
        bpy.ops.rtc.export_rsl()
    props.export_overwrite = True
    props.export_shading_interpolation = "constant"          # Match Cycles sets it back
    assert props.export_pixel_samples == 0                    # from the image's samples
    assert props.export_pixel_filter == "mitchell"
    assert bpy.ops.rtc.export_match_cycles() == {"FINISHED"}
    assert (props.export_shading_rate, props.export_shading_interpolation,
            props.export_noise_resolution, props.export_pixel_samples,
            props.export_pixel_filter) == (pytest.approx(0.05), "smooth", 2048, 12, "cycles")
    props.export_noise_resolution = 512                       # a small bake for the test
    assert bpy.ops.rtc.export_rsl() == {"FINISHED"}
    rib = (out / "terrain.rib").read_text()
    # Cycles' filter: 4x finer with a box, the same micropolygons and samples a final pixel
    assert "  ShadingRate 0.8\n  ShadingInterpolation \"smooth\"\n" in rib
    assert "  PixelSamples 3 3\n  PixelFilter \"box\" 1 1\n" in rib
    assert 'Display "terrain_x4.exr" "exr" "rgb"' in rib
    props.export_noise_resolution = 100
    with pytest.raises(RuntimeError, match="Noise Texels to 0"):
        bpy.ops.rtc.export_rsl()
    assert (out / "terrain.rib").read_text() == rib                  # nothing rewritten


def test_export_rsl_says_tick_overwrite_in_the_panel(props, tmp_path):
    small_generator(props, 17)
    out = tmp_path / "full"
    out.mkdir()
    (out / "keep.txt").write_text("user file")
    props.export_dir = str(out)
    with pytest.raises(RuntimeError, match="tick Overwrite") as err:
        bpy.ops.rtc.export_rsl()
    assert "--overwrite" not in str(err.value)


def test_export_and_render_with_aqsis_from_the_panel(props, tmp_path):
    from rtc_terrain.rsl_export.aqsis import HOW_TO_GET, find_aqsis

    if find_aqsis() is None:
        pytest.skip(f"Aqsis is not installed: {HOW_TO_GET}")
    small_generator(props, 17)
    props.image.width, props.image.height, props.image.samples = 48, 30, 4
    props.export_dir = str(tmp_path / "rsl")
    props.export_render = True
    assert bpy.ops.rtc.export_rsl() == {"FINISHED"}
    image = tmp_path / "rsl" / "terrain.tiff"
    assert image.is_file() and image.stat().st_size > 0
    assert (tmp_path / "rsl" / "terrain_shader.slx").is_file()
    # Pixel Filter › Cycles: Aqsis renders 4x finer, Export and Render filters it down
    props.export_pixel_filter, props.export_overwrite = "cycles", True
    assert bpy.ops.rtc.export_rsl() == {"FINISHED"}
    img = bpy.data.images.load(str(image), check_existing=False)
    try:
        assert tuple(img.size) == (48, 30)
    finally:
        bpy.data.images.remove(img)
    assert not list((tmp_path / "rsl").glob("*_x4.exr"))


def test_export_and_render_work_in_an_unsaved_file(props, tmp_path, monkeypatch):
    """The defaults (//...) in a file never saved go to ~/RTC Terrain, and the report says so."""
    monkeypatch.setenv("HOME", str(tmp_path))
    assert not bpy.data.filepath
    small_generator(props, 17)
    props.image.width, props.image.height, props.image.samples = 16, 12, 1
    props.export_dir, props.render_filepath = "//rsl/", "//renders/terrain.png"
    assert bpy.ops.rtc.export_rsl() == {"FINISHED"}
    assert (tmp_path / "RTC Terrain" / "rsl" / "terrain.rib").is_file()
    assert bpy.ops.rtc.render_image() == {"FINISHED"}
    assert (tmp_path / "RTC Terrain" / "renders" / "terrain.png").is_file()
    from rtc_terrain.rtc_addon.operators_render import output_path

    path, remark = output_path("//renders/terrain.png")
    assert path == tmp_path / "RTC Terrain" / "renders" / "terrain.png"
    assert remark == f" (the .blend is not saved yet, so // is {tmp_path / 'RTC Terrain'})"


@pytest.mark.render
def test_render_image_to_file(props, tmp_path):
    small_generator(props, 17)
    out = tmp_path / "out" / "terrain.png"
    props.render_filepath = str(out)
    assert bpy.ops.rtc.render_image() == {"FINISHED"}
    assert out.is_file()
    assert not [p for p in out.parent.iterdir() if p.name != "terrain.png"]   # no temp left
    img = bpy.data.images.load(str(out))
    try:
        assert tuple(img.size) == (32, 24)
    finally:
        bpy.data.images.remove(img)
    props.render_overwrite = False
    stamp = out.stat().st_mtime_ns
    with pytest.raises(RuntimeError, match="already exists"):
        bpy.ops.rtc.render_image()
    assert out.stat().st_mtime_ns == stamp


def test_render_refuses_an_unknown_extension(props, tmp_path):
    small_generator(props, 17)
    props.render_filepath = str(tmp_path / "x.gif")
    with pytest.raises(RuntimeError, match="unsupported image extension"):
        bpy.ops.rtc.render_image()


# --------------------------------------------------------------------------
# The preset gallery
# --------------------------------------------------------------------------


def test_every_preset_has_a_thumbnail_in_the_gallery(props):
    from rtc_terrain.rtc_addon import presets

    items = presets.preset_items()
    stems = [p.stem for p in sorted((ROOT / "scenes").glob("*.toml"))]
    assert sorted(i[0] for i in items) == stems and items[0][0] == "default"
    missing = [s for s in stems if not (ROOT / "scenes" / "thumbnails" / f"{s}.png").is_file()]
    assert not missing, f"run tools/make_thumbnails.py: no thumbnail for {missing}"
    pcoll = presets._state["previews"]                 # loaded as previews (icon ids come
    assert all(tuple(pcoll[s].image_size) == (192, 120) for s in stems)   # with a GUI only)
    titles = {i[0]: i[1] for i in items}
    assert titles["default"] == scene_io.load_scene(ROOT / "scenes" / "default.toml").name


def test_load_preset_loads_and_builds_the_look(props):
    bpy.context.window_manager.rtc_preset = "desert"
    assert bpy.ops.rtc.load_preset() == {"FINISHED"}
    want = scene_io.load_scene(ROOT / "scenes" / "desert.toml")
    assert props.name == want.name and props.camera_source == "FILE"
    assert props.terrain_object is not None and props.terrain_object.active_material is not None
    assert bpy.context.scene.camera is not None


def test_shipped_dems_import_at_true_size_with_the_dialogs_defaults(props):
    """No option set: the sidecar gives width, elevation range and cells."""
    path = ROOT / "scenes" / "dems" / "maunga_whau_nz.r16"
    assert bpy.ops.rtc.import_heightmap(filepath=str(path)) == {"FINISHED"}
    obj = props.terrain_object
    assert (obj["rtc_cols"], obj["rtc_rows"], obj["rtc_cell_size_m"]) == (87, 61, 10.0)
    # like an importer: the new terrain alone is selected and active (the views frame it)
    assert list(bpy.context.view_layer.objects.selected) == [obj]
    assert bpy.context.view_layer.objects.active == obj
    assert obj["rtc_range_m"] == pytest.approx(101.0, abs=0.01)


def test_a_raw_without_metadata_gets_its_plausible_widths_in_the_dialogs_words(props, tmp_path):
    path = tmp_path / "volcano.r16"
    (path).write_bytes((ROOT / "scenes" / "dems" / "maunga_whau_nz.r16").read_bytes())
    with pytest.raises(RuntimeError) as err:
        bpy.ops.rtc.import_heightmap(filepath=str(path))
    msg = str(err.value)
    assert "87 × 61 or 61 × 87 fit" in msg and "set Width to 87 or 61 in the import options" in msg
    assert "width=" not in msg
    assert bpy.ops.rtc.import_heightmap(filepath=str(path), width=87) == {"FINISHED"}


@pytest.mark.render
def test_quality_target_from_the_panel(props, tmp_path):
    """Render › Target Error: Predict shows the choice; Render uses it; an impossible Time
    Budget is one error in the panel's words."""
    small_generator(props, 17)
    props.image.width, props.image.height = 32, 20
    assert not bpy.ops.rtc.predict_quality.poll()             # no target yet
    props.image.max_error = 0.05
    assert bpy.ops.rtc.predict_quality() == {"FINISHED"}
    text = bpy.context.window_manager.rtc_quality_prediction
    m = re.fullmatch(r"\d+ samples?( \+ denoiser)?: predicted [\d.]+ s, error 0\.0[0-4]\d\d",
                     text)
    assert m, text
    assert bpy.context.scene.cycles.use_denoising == bool(m[1])      # as the choice says
    props.render_filepath = str(tmp_path / "q.png")
    assert bpy.ops.rtc.render_image() == {"FINISHED"} and (tmp_path / "q.png").is_file()
    props.image.max_error, props.image.time_budget_s = 0.0, 0.001
    with pytest.raises(RuntimeError, match="Time Budget 0.001: one sample already takes"):
        bpy.ops.rtc.render_image()


def test_build_reports_the_octave_split(props):
    """Render › Octaves › Near/Far: Build says the split the model chose (here none: a 17×17
    map's octaves are not worth one), for the Render panel; another mode clears it."""
    from rtc_terrain.terrain_model.quality import octave_split_text
    from rtc_terrain.rtc_addon import convert
    from rtc_terrain.terrain_model.terrain import load_terrain, plan_for

    small_generator(props, 17)
    props.image.octaves = "near_far"
    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    spec = convert.props_to_scene(props)
    want = octave_split_text(plan_for(spec, load_terrain(spec)))
    assert bpy.context.window_manager.rtc_octave_split == want and "octave split" in want
    props.image.octaves = "full"
    assert bpy.ops.rtc.build_terrain() == {"FINISHED"}
    assert bpy.context.window_manager.rtc_octave_split == ""
