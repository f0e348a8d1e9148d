"""The sidebar's *Export Maps* (``rtc.export_maps``) with the bpy module: the same files as
``rtc export-maps`` for the sidebar's scene, Overwrite, an unsaved file's ``//`` folder, the
button in the Render panel."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

import bpy

from rtc_terrain.rtc_addon import ui_panels
from rtc_terrain.rtc_addon.operators_terrain import model_scene
from rtc_terrain.terrain_model import maps


def small_generator(props, size=17):
    g = props.terrain.generator
    g.kind = "perlin"
    g.width = g.height = size
    g.relief_m = 20.0


def files_in(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_export_maps_writes_the_sidebar_scene_and_needs_overwrite(props, tmp_path):
    small_generator(props, 17)
    out = tmp_path / "maps"
    props.maps_dir = str(out)
    assert bpy.ops.rtc.export_maps() == {"FINISHED"}
    names = files_in(out)
    assert names == sorted(["height.exr", "flow.exr", "curvature.exr", "exposure.exr",
                            "aspect.exr", "weights.json", "weights/Base.png"])
    meta = json.loads((out / "weights.json").read_text())
    assert meta["size"] == {"cols": 17, "rows": 17}
    assert [layer["name"] for layer in meta["layers"]] == [item.name for item in props.layers]
    # the same bytes as the model-side export of the scene the sidebar converts to
    again = tmp_path / "model"
    maps.export_maps(model_scene(props), again)
    for name in names:
        assert (out / name).read_bytes() == (again / name).read_bytes(), name
    before = {n: (out / n).read_bytes() for n in names}
    with pytest.raises(RuntimeError, match="already exists.*tick Overwrite") as err:
        bpy.ops.rtc.export_maps()
    assert "--overwrite" not in str(err.value)
    assert {n: (out / n).read_bytes() for n in names} == before
    props.maps_overwrite = True
    props.terrain.generator.seed += 1
    assert bpy.ops.rtc.export_maps() == {"FINISHED"}
    assert (out / "height.exr").read_bytes() != before["height.exr"]


def test_blender_reads_the_exported_exr_exactly(props, tmp_path):
    """Blender's own image loader (no OpenImageIO module involved) reads height.exr: the
    heights in metres, north-up (Blender's pixels start at the bottom row)."""
    from rtc_terrain.terrain_model.exr import read_exr

    small_generator(props, 9)
    props.maps_dir = str(tmp_path / "maps")
    assert bpy.ops.rtc.export_maps() == {"FINISHED"}
    want = read_exr(tmp_path / "maps" / "height.exr")[0][..., 0]
    img = bpy.data.images.load(str(tmp_path / "maps" / "height.exr"))
    try:
        assert tuple(img.size) == (9, 9) and img.is_float
        px = np.array(img.pixels[:], np.float32).reshape(9, 9, img.channels)
        assert np.array_equal(px[::-1, :, 0], want)
    finally:
        bpy.data.images.remove(img)
    assert want.max() - want.min() == pytest.approx(20.0, rel=1e-5)   # the generator's relief


def test_export_maps_directory_argument_and_unsaved_file(props, tmp_path, monkeypatch):
    small_generator(props, 9)
    chosen = tmp_path / "chosen"
    assert bpy.ops.rtc.export_maps(directory=str(chosen)) == {"FINISHED"}   # the file browser's
    assert (chosen / "height.exr").is_file()
    monkeypatch.setenv("HOME", str(tmp_path))
    assert not bpy.data.filepath
    props.maps_dir = "//maps/"
    assert bpy.ops.rtc.export_maps() == {"FINISHED"}
    assert (tmp_path / "RTC Terrain" / "maps" / "weights" / "Base.png").is_file()


def test_export_maps_polls_for_a_folder(props):
    props.maps_dir = ""
    assert not bpy.ops.rtc.export_maps.poll()


def test_render_panel_has_the_export_maps_button(props):
    drawn = []

    class Layout:
        def __getattr__(self, name):
            def call(*args, **kwargs):
                drawn.append((name, args, kwargs))
                return Layout() if name in ("row", "column", "box", "split") else None
            return call

        def __setattr__(self, key, value):
            pass

    fake = types.SimpleNamespace(layout=Layout(), bl_label=ui_panels.RTC_PT_render.bl_label)
    ui_panels.RTC_PT_render.draw(fake, bpy.context)
    ops = [args[0] for name, args, _ in drawn if name == "operator"]
    props_drawn = [args[1] for name, args, _ in drawn if name == "prop"]
    assert "rtc.export_maps" in ops and ops.index("rtc.export_maps") > ops.index("rtc.export_rsl")
    assert "maps_dir" in props_drawn and "maps_overwrite" in props_drawn
