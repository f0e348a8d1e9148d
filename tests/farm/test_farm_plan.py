"""The render farm's planning side (farm/): no cluster, no render.

Field paths, camera paths, frame/tile/sweep parsing, task keys, the .done
sidecar, tile borders as Blender rounds them, stitching and the contact
sheet on synthetic images, and the CLI's one-line errors.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from rtc_terrain.farm import bitmap_font, fields, jobs, tasks
from rtc_terrain.farm.camera_path import CameraPathError, camera_path_from_dict
from rtc_terrain.terrain_model.scene import CameraSpec

ROOT = pathlib.Path(__file__).resolve().parents[2]
#: ``rtc farm`` is registered only where dask.distributed is installed (not in every venv).
needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                                reason="dask.distributed is not installed")

SCENE = """\
schema_version = 1
name = "farm plan test"
# a comment

[terrain]
cell_size_m = 4.0
subdivision_viewport = 0
subdivision_render = 0

[terrain.generator]
kind = "perlin"
width = 17
height = 17
seed = 4
relief_m = 12.0

[camera]
x_m = 0.0
y_m = -40.0
height_above_terrain_m = 15.0
heading_deg = 0.0
pitch_deg = -20.0
fov_deg = 60.0

[sun]
elevation_deg = 35.0

[image]
width = 48
height = 32
samples = 2
denoise = {denoise}

[[layers]]
name = "Base"
colours = ["#4e4f31", "#543a37", "#373933", "#6d6a45"]

[[layers]]
name = "Snow"
colours = ["#ffffff", "#f0f0f0", "#e0e0e0", "#fafafa"]
[layers.conditions]
use_min_height = true
min_height = 8.0
"""


def write_scene(folder, name="scene.toml", denoise=False, extra=""):
    p = pathlib.Path(folder) / name
    p.write_text(SCENE.format(denoise=str(denoise).lower()) + extra, encoding="utf-8")
    return p


PATH = {"keys": [{"frame": 1, "x_m": -10.0, "y_m": -40.0, "heading_deg": 10.0},
                 {"frame": 4, "x_m": 10.0, "y_m": -35.0, "heading_deg": -10.0,
                  "height_above_terrain_m": 20.0}]}


# ---------------------------------------------------------------------------
# field paths
# ---------------------------------------------------------------------------

def test_parse_path():
    assert fields.parse_path("sun.elevation_deg") == ["sun", "elevation_deg"]
    assert fields.parse_path("layers[4].conditions.min_height") == [
        "layers", 4, "conditions", "min_height"]
    p = fields.parse_path("layers[Snow].colours[2]")
    assert p == ["layers", "Snow", "colours", 2] and isinstance(p[1], fields.ByName)
    assert fields.format_path(p) == "layers[Snow].colours[2]"
    for bad in ("", "sun..x", "sun.1x", "a b"):
        with pytest.raises(fields.FieldPathError):
            fields.parse_path(bad)


def test_get_and_set_fields(tmp_path):
    base = jobs.load_base(write_scene(tmp_path))
    d = base.data
    assert fields.get_field(d, "layers[1].conditions.min_height") == 8.0
    assert fields.get_field(d, "layers[Snow].conditions.min_height") == 8.0
    fields.set_field(d, "layers[Snow].conditions.min_height", 30)
    v = fields.get_field(d, "layers[1].conditions.min_height")
    assert v == 30.0 and isinstance(v, float)          # int → float for a float field
    fields.set_field(d, "terrain.generator.params.octaves", 3)   # free-form table: new key
    assert d["terrain"]["generator"]["params"]["octaves"] == 3
    with pytest.raises(fields.FieldPathError, match=r"'elevation' is not a field of sun; known: "
                                                    r".*elevation_deg"):
        fields.set_field(d, "sun.elevation", 3.0)
    with pytest.raises(fields.FieldPathError, match=r"layers has 2 entries \(indices 0..1\)"):
        fields.set_field(d, "layers[5].ka", 1.0)
    with pytest.raises(fields.FieldPathError, match="no entries named 'Rock'"):
        fields.set_field(d, "layers[Rock].ka", 1.0)
    with pytest.raises(fields.FieldPathError, match="is a table"):
        fields.set_field(d, "sun", 1.0)
    with pytest.raises(fields.FieldPathError, match="not set in this scene"):
        fields.set_field(d, "terrain.elevation_range_m.x", 1.0)


def test_values_and_assignments():
    assert fields.parse_value("30") == 30 and fields.parse_value("2.5") == 2.5
    assert fields.parse_value("true") is True
    assert fields.parse_value('"#ffffff"') == "#ffffff"
    assert fields.parse_value("#ffffff") == "#ffffff"            # not TOML: the plain text
    assert fields.parse_value("[1, 0.5, 0]") == [1, 0.5, 0]
    assert fields.split_values("[1,1,1],[1,0.9,0.8]") == ["[1,1,1]", "[1,0.9,0.8]"]
    assert fields.split_values('"a,b",c') == ['"a,b"', "c"]
    assert fields.parse_assignment("sun.elevation_deg=20,35.5") == ("sun.elevation_deg",
                                                                    [20, 35.5])
    assert fields.parse_assignment("image.seed=3", many=False) == ("image.seed", 3)
    for bad in ("sun.elevation_deg", "=3", "sun.elevation_deg=1,,2"):
        with pytest.raises(fields.FieldPathError):
            fields.parse_assignment(bad)


# ---------------------------------------------------------------------------
# camera paths
# ---------------------------------------------------------------------------

def test_camera_path_passes_through_keys_and_inherits():
    base = CameraSpec(x_m=0.0, y_m=0.0, height_above_terrain_m=15.0, heading_deg=0.0,
                      pitch_deg=-20.0, fov_deg=50.0)
    path = camera_path_from_dict(PATH, base)
    c1, c4 = path.camera_at(1), path.camera_at(4)
    assert (c1["x_m"], c1["y_m"], c1["heading_deg"]) == (-10.0, -40.0, 10.0)
    assert c1["height_above_terrain_m"] == 15.0 and c1["fov_deg"] == 50.0   # from [camera]
    assert c1["pitch_deg"] == -20.0
    assert (c4["x_m"], c4["y_m"], c4["height_above_terrain_m"]) == (10.0, -35.0, 20.0)
    assert c4["heading_deg"] == pytest.approx(350.0)            # -10 → 0..360
    mid = path.camera_at(2.5)
    assert mid["heading_deg"] == pytest.approx(0.0, abs=1e-9) or \
        mid["heading_deg"] == pytest.approx(360.0)
    assert mid["x_m"] == pytest.approx(0.0)


def test_camera_path_heading_unwraps_and_scalars_do_not_overshoot():
    d = {"keys": [{"frame": 0, "x_m": 0, "y_m": 0, "heading_deg": 350.0,
                   "height_above_terrain_m": 10.0},
                  {"frame": 10, "x_m": 10, "y_m": 0, "heading_deg": 10.0,
                   "height_above_terrain_m": 40.0},
                  {"frame": 20, "x_m": 20, "y_m": 10, "heading_deg": 30.0,
                   "height_above_terrain_m": 41.0},
                  {"frame": 30, "x_m": 20, "y_m": 30, "heading_deg": 30.0,
                   "height_above_terrain_m": 5.0}]}
    path = camera_path_from_dict(d)
    assert path.camera_at(5)["heading_deg"] % 360 == pytest.approx(0.0, abs=1.0) or \
        path.camera_at(5)["heading_deg"] == pytest.approx(360.0, abs=1.0)
    hs = [path.camera_at(f / 4)["height_above_terrain_m"] for f in range(0, 121)]
    keys = [10.0, 40.0, 41.0, 5.0]
    for k in range(3):                    # monotone cubic: within each segment's end values
        seg = hs[k * 40:(k + 1) * 40 + 1]
        lo, hi = sorted(keys[k:k + 2])
        assert min(seg) >= lo - 1e-9 and max(seg) <= hi + 1e-9
    # position: smooth (no jump in velocity at a key)
    v_before = path.velocity_at(10 - 1e-6)
    v_after = path.velocity_at(10 + 1e-6)
    assert np.allclose(v_before, v_after, atol=1e-4)


def test_camera_path_tangent_heading_and_linear():
    d = {"heading": "tangent", "interpolation": "linear",
         "keys": [{"frame": 1, "x_m": 0, "y_m": 0}, {"frame": 5, "x_m": 40, "y_m": 0},
                  {"frame": 9, "x_m": 40, "y_m": -40}]}
    path = camera_path_from_dict(d)
    assert path.camera_at(3)["heading_deg"] == pytest.approx(90.0)      # travelling east
    assert path.camera_at(7)["heading_deg"] == pytest.approx(180.0)     # then south
    assert path.camera_at(3)["x_m"] == pytest.approx(20.0)


@pytest.mark.parametrize("data,needle", [
    ({"keys": []}, "non-empty"),
    ({"keys": [{"frame": 1, "x_m": 0}]}, "keys[0].y_m: is missing"),
    ({"keys": [{"frame": 2, "x_m": 0, "y_m": 0}, {"frame": 2, "x_m": 1, "y_m": 0}]},
     "keys[1].frame: 2 must be greater"),
    ({"keys": [{"frame": 1, "x_m": 0, "y_m": 0, "zoom": 2}]}, "keys[0].zoom: is not a known"),
    ({"keys": [{"frame": 1, "x_m": 0, "y_m": 0, "pitch_deg": -100}]}, "outside -90..90"),
    ({"keys": [{"frame": 1.5, "x_m": 0, "y_m": 0}]}, "must be an integer"),
    ({"interpolation": "bezier", "keys": [{"frame": 1, "x_m": 0, "y_m": 0}]}, "'spline'"),
    ({"speed": 3, "keys": [{"frame": 1, "x_m": 0, "y_m": 0}]}, "speed: is not a known"),
])
def test_camera_path_errors(data, needle):
    with pytest.raises(CameraPathError) as info:
        camera_path_from_dict(data, source="path.toml")
    assert needle in str(info.value) and str(info.value).startswith("path.toml: ")


def test_camera_path_refuses_frames_outside_the_keys():
    path = camera_path_from_dict(PATH)
    with pytest.raises(CameraPathError, match="frame 5 is outside the path's keys"):
        path.check_frames([1, 2, 5])


# ---------------------------------------------------------------------------
# frames, tiles, borders
# ---------------------------------------------------------------------------

def test_parse_frames_and_tiles():
    assert jobs.parse_frames("1-4") == [1, 2, 3, 4]
    assert jobs.parse_frames("1,5,10-12") == [1, 5, 10, 11, 12]
    assert jobs.parse_frames("1-9:4") == [1, 5, 9]
    assert jobs.parse_frames("3,1-3") == [1, 2, 3]
    for bad in ("4-1", "a", "1-3:0", ""):
        with pytest.raises(ValueError):
            jobs.parse_frames(bad)
    assert jobs.parse_tiles("4x4") == (4, 4) and jobs.parse_tiles("3X2") == (3, 2)
    for bad in ("0x2", "4", "2x300"):
        with pytest.raises(ValueError):
            jobs.parse_tiles(bad)


@pytest.mark.parametrize("w,h,cols,rows", [(48, 32, 2, 2), (48, 32, 3, 3), (101, 37, 4, 5),
                                           (16384, 8192, 4, 4), (7, 5, 7, 5)])
def test_tiles_partition_the_image(w, h, cols, rows):
    cover = np.zeros((h, w), dtype=np.int32)
    rects = jobs.tile_rects(w, h, cols, rows)
    assert len(rects) == cols * rows
    for _, _, (x0, y0, x1, y1) in rects:
        cover[y0:y1, x0:x1] += 1
    assert (cover == 1).all()


def test_too_many_tiles():
    with pytest.raises(jobs.JobError, match="more tiles than pixels"):
        jobs.tile_rects(4, 4, 5, 1)


def _blender_rect(fr, w, h):
    """What Blender makes of a border: int(float32(fraction) * size) (render pipeline)."""
    f = [np.float32(v) for v in fr]
    xmin, xmax = int(f[0] * np.float32(w)), int(f[1] * np.float32(w))
    ymin, ymax = int(f[2] * np.float32(h)), int(f[3] * np.float32(h))
    return xmin, h - ymax, xmax, h - ymin          # back to top-left origin


@pytest.mark.parametrize("w,h", [(48, 32), (101, 37), (1920, 1080), (16384, 8192), (65536, 3)])
def test_border_fractions_round_trip_through_blender_truncation(w, h):
    for cols, rows in ((1, 1), (2, 2), (3, 3), (7, 3)):
        if cols > w or rows > h:
            continue
        for _, _, rect in jobs.tile_rects(w, h, cols, rows):
            assert _blender_rect(tasks.border_fractions(rect, w, h), w, h) == rect
    with pytest.raises(ValueError):
        tasks.border_fractions((0, 0, w + 1, h), w, h)


# ---------------------------------------------------------------------------
# planning and keys
# ---------------------------------------------------------------------------

def test_plan_frames(tmp_path):
    scene = write_scene(tmp_path)
    base = jobs.load_base(scene)
    path = camera_path_from_dict(PATH, jobs.effective_scene(base, ()).camera)
    job = jobs.plan_frames(base, tmp_path / "out", [1, 2, 3, 4], path)
    assert [t.name for t in job.tasks] == ["frame_0001", "frame_0002", "frame_0003", "frame_0004"]
    assert job.tasks[0].out == str(tmp_path / "out" / "frames" / "frame_0001.png")
    assert len({t.key for t in job.tasks}) == 4
    ov = dict(job.tasks[0].overrides)
    assert ov["camera.x_m"] == -10.0 and ov["camera.heading_deg"] == 10.0
    again = jobs.plan_frames(jobs.load_base(scene), tmp_path / "out", [1, 2, 3, 4], path)
    assert [t.key for t in again.tasks] == [t.key for t in job.tasks]
    with pytest.raises(CameraPathError):
        jobs.plan_frames(base, tmp_path / "out", [0, 1], path)


def test_task_key_follows_content_not_formatting(tmp_path):
    scene = write_scene(tmp_path)
    k0 = jobs.task_key(jobs.effective_scene(jobs.load_base(scene), ()))
    scene.write_text(scene.read_text().replace("# a comment", "# another comment\n\n"))
    k1 = jobs.task_key(jobs.effective_scene(jobs.load_base(scene), ()))
    assert k1 == k0
    scene.write_text(scene.read_text().replace("elevation_deg = 35.0", "elevation_deg = 36.0"))
    k2 = jobs.task_key(jobs.effective_scene(jobs.load_base(scene), ()))
    assert k2 != k0
    base = jobs.load_base(scene)
    s = jobs.effective_scene(base, ())
    assert jobs.task_key(s, border=(0, 0, 24, 16)) != jobs.task_key(s)
    assert jobs.task_key(s, fmt="exr") != jobs.task_key(s)


def test_plan_sweep_product_and_errors(tmp_path):
    base = jobs.load_base(write_scene(tmp_path))
    job = jobs.plan_sweep(base, tmp_path / "o", [("image.seed", [1, 2]),
                                                 ("layers[1].conditions.min_height", [4, 9.5])])
    assert [t.labels for t in job.tasks] == [
        {"image.seed": 1, "layers[1].conditions.min_height": 4},
        {"image.seed": 1, "layers[1].conditions.min_height": 9.5},
        {"image.seed": 2, "layers[1].conditions.min_height": 4},
        {"image.seed": 2, "layers[1].conditions.min_height": 9.5}]
    assert job.grid == (2, 2) and job.final == str(tmp_path / "o" / "contact_sheet.png")
    with pytest.raises(jobs.JobError, match=r"sun.elevation_deg: 120(\.0)? is outside -90..90"):
        jobs.plan_sweep(base, tmp_path / "o", [("sun.elevation_deg", [20, 120])])
    with pytest.raises(jobs.JobError, match="'elevation' is not a field of sun"):
        jobs.plan_sweep(base, tmp_path / "o", [("sun.elevation", [20])])
    with pytest.raises(jobs.JobError, match="given twice"):
        jobs.plan_sweep(base, tmp_path / "o", [("image.seed", [1]), ("image.seed", [2])])


def test_plan_tiles(tmp_path):
    base = jobs.load_base(write_scene(tmp_path))
    job = jobs.plan_tiles(base, tmp_path / "o", 2, 2)
    assert [t.border for t in job.tasks] == [(0, 0, 24, 16), (24, 0, 48, 16), (0, 16, 24, 32),
                                             (24, 16, 48, 32)]
    assert job.final.endswith("still.png") and job.fmt == "png16"
    with pytest.raises(jobs.JobError, match="denois"):
        jobs.plan_tiles(jobs.load_base(write_scene(tmp_path, "d.toml", denoise=True)),
                        tmp_path / "o", 2, 2)
    big = jobs.plan_tiles(base, tmp_path / "o", 4, 4,
                          base_overrides=[("image.width", 16384), ("image.height", 8192)])
    assert big.width == 16384 and big.tasks[-1].border == (12288, 6144, 16384, 8192)


def test_missing_heightmap_fails_at_planning(tmp_path):
    extra = '\n'
    scene = write_scene(tmp_path).read_text().replace(
        "[terrain.generator]", 'path = "missing.r16"\n[terrain.generator]')
    p = tmp_path / "s.toml"
    p.write_text(scene + extra)
    with pytest.raises(jobs.JobError, match="missing.r16"):
        jobs.plan_tiles(jobs.load_base(p), tmp_path / "o", 1, 1)


# ---------------------------------------------------------------------------
# .done sidecars
# ---------------------------------------------------------------------------

def test_done_sidecar(tmp_path):
    out = tmp_path / "frame.png"
    assert not tasks.is_complete(out, "k")
    out.write_bytes(b"\x89PNG fake image")
    assert not tasks.is_complete(out, "k")                 # no sidecar
    tasks.write_done(out, "k", name="frame")
    assert tasks.done_path(out).name == ".frame.png.done"
    assert tasks.is_complete(out, "k")
    assert not tasks.is_complete(out, "other")            # other parameters
    out.write_bytes(b"\x89PNG fake imagf")                # same size, other content
    assert not tasks.is_complete(out, "k")
    out.write_bytes(b"\x89PNG")                           # truncated
    assert not tasks.is_complete(out, "k")
    tasks.done_path(out).write_text("{not json")
    assert not tasks.is_complete(out, "k")
    assert not [p for p in tmp_path.iterdir() if ".rtc-tmp" in p.name]


def test_command_and_payload_round_trip():
    payload = {"scene": "/s.toml", "overrides": [["camera.x_m", 1.5]], "out": "/o.png",
               "format": "png8", "border": None, "key": "abc"}
    cmd = tasks.command(payload, "/py", "/rtc.py")
    assert cmd[:3] == ["/py", "/rtc.py", "farm-render"] and json.loads(cmd[3]) == payload


# ---------------------------------------------------------------------------
# stitching and the contact sheet (synthetic images)
# ---------------------------------------------------------------------------

def _write(path, arr):
    oiio = pytest.importorskip("OpenImageIO")
    fmt = {np.dtype(np.uint8): oiio.UINT8, np.dtype(np.uint16): oiio.UINT16,
           np.dtype(np.float32): oiio.FLOAT}[arr.dtype]
    buf = oiio.ImageBuf(oiio.ImageSpec(arr.shape[1], arr.shape[0], arr.shape[2], fmt))
    buf.set_pixels(oiio.ROI(), arr)
    assert buf.write(str(path), fmt), buf.geterror()


@pytest.mark.parametrize("dtype,ext", [(np.uint16, ".png"), (np.float32, ".exr"),
                                       (np.uint8, ".png")])
def test_stitch_is_lossless(tmp_path, dtype, ext):
    oiio = pytest.importorskip("OpenImageIO")
    from rtc_terrain.farm.stitch import stitch

    rng = np.random.default_rng(1)
    w, h = 37, 23
    if dtype == np.float32:
        img = rng.random((h, w, 3), dtype=np.float32) * 4.0
    else:
        img = rng.integers(0, np.iinfo(dtype).max + 1, (h, w, 3)).astype(dtype)
    tiles = []
    for r, c, (x0, y0, x1, y1) in jobs.tile_rects(w, h, 3, 2):
        p = tmp_path / f"t{r}{c}{ext}"
        _write(p, np.ascontiguousarray(img[y0:y1, x0:x1]))
        tiles.append((p, (x0, y0, x1, y1)))
    out = stitch(tiles, w, h, tmp_path / f"still{ext}")
    got = oiio.ImageBuf(str(out))
    assert got.spec().format == {np.uint16: oiio.UINT16, np.float32: oiio.FLOAT,
                                 np.uint8: oiio.UINT8}[dtype]
    assert np.array_equal(got.get_pixels(got.spec().format), img)


def test_stitch_refuses_a_wrong_tile(tmp_path):
    pytest.importorskip("OpenImageIO")
    from rtc_terrain.farm.stitch import StitchError, stitch

    _write(tmp_path / "a.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(StitchError, match="is 4×4, its region"):
        stitch([(tmp_path / "a.png", (0, 0, 5, 4))], 5, 4, tmp_path / "s.png")
    with pytest.raises(StitchError, match="missing"):
        stitch([(tmp_path / "b.png", (0, 0, 4, 4))], 4, 4, tmp_path / "s.png")


def test_bitmap_font():
    assert len({bitmap_font.glyph(c).tobytes() for c in "0123456789"}) == 10
    assert len({bitmap_font.glyph(chr(c)).tobytes() for c in range(0x21, 0x7f)}) >= 90
    assert not bitmap_font.glyph(" ").any()
    assert np.array_equal(bitmap_font.glyph("é"), bitmap_font.glyph("?"))
    m = bitmap_font.text_mask("seed=12", scale=2)
    assert m.shape == (16, bitmap_font.text_width("seed=12", 2)) and m.any()


@pytest.mark.parametrize("font", ["bitmap", "auto"])
def test_contact_sheet_layout_and_labels(tmp_path, font):
    oiio = pytest.importorskip("OpenImageIO")
    from rtc_terrain.farm.contact_sheet import font_available, make_contact_sheet

    items = []
    for i in range(4):
        p = tmp_path / f"s{i}.png"
        _write(p, np.full((32, 48, 3), 60 * i, np.uint8))
        items.append((p, [f"image.seed={i}", "sun.elevation_deg=20"]))
    items[3] = (None, items[3][1])                           # a failed render
    info = make_contact_sheet(items, tmp_path / "sheet.png", cols=2, font=font)
    assert info["missing"] == 1 and (info["cols"], info["rows"]) == (2, 2)
    if font == "auto":
        assert info["font"] == ("oiio" if font_available() else "bitmap")
    buf = oiio.ImageBuf(str(tmp_path / "sheet.png"))
    cw, ch = info["cell"]
    assert (buf.spec().width, buf.spec().height) == (2 * cw, 2 * ch)
    assert buf.spec().format == oiio.UINT8
    px = buf.get_pixels(oiio.FLOAT)
    for i in range(4):
        r, c = divmod(i, 2)
        cell = px[r * ch:(r + 1) * ch, c * cw:(c + 1) * cw]
        image_rows = cell[6:6 + 32]
        label_rows = cell[6 + 32 + 6:]
        centre = image_rows[16, cw // 2]
        expect = 0.3 if i == 3 else 60 * i / 255.0
        assert centre == pytest.approx([expect] * 3, abs=1 / 255 + 1e-6)
        assert (label_rows > 0.8).any(), f"no text under image {i}"   # the label is drawn


# ---------------------------------------------------------------------------
# the command line (in-process: errors before any cluster)
# ---------------------------------------------------------------------------

def _one_line(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rtc: error: "), err
    return err


def _rtc_commands():
    sys.path.insert(0, str(ROOT))
    try:
        import rtc
    finally:
        sys.path.remove(str(ROOT))
    return rtc.commands(rtc.load_package())


@needs_dask
def test_farm_is_a_subcommand_and_farm_render_is_unlisted():
    from rtc_terrain.cli.main import build_parser
    from rtc_terrain.farm.cli import FARM_COMMANDS

    names = [c.name for c in _rtc_commands()]
    assert names == ["render", "export-rsl", "preview", "export-maps", "farm", "farm-render"]
    assert [c.name for c in FARM_COMMANDS] == ["farm", "farm-render"]
    help_text = build_parser(_rtc_commands()).format_help()
    assert "farm " in help_text and "farm-render" not in help_text


@needs_dask
@pytest.mark.parametrize("args,code,needle", [
    (["--frames", "1-4"], 2, "--camera-path"),
    (["--frames", "1-4", "--tiles", "2x2"], 2, "not allowed with"),
    (["--tiles", "2by2"], 2, "COLSxROWS"),
    (["--sweep", "image.seed"], 2, "KEY=VALUE"),
    (["--sweep", "sun.elevation=1,2"], 1, "'elevation' is not a field of sun"),
    (["--sweep", "sun.elevation_deg=20,95"], 1, "sun.elevation_deg: 95"),
    (["--tiles", "2x2", "--set", "image.denoise=true"], 1, "denois"),
    (["--tiles", "2x2", "--camera-path", "p.toml"], 2, "only for --frames"),
    (["--frames", "1-9", "--camera-path", "PATH"], 1, "frame 5 is outside"),
    (["--tiles", "2x2", "--workers", "0"], 2, "≥ 1"),
])
def test_cli_errors_are_one_line(tmp_path, capsys, args, code, needle):
    scene = write_scene(tmp_path)
    (tmp_path / "path.toml").write_text(
        "[[keys]]\nframe = 1\nx_m = 0.0\ny_m = -40.0\n[[keys]]\nframe = 4\nx_m = 5.0\n"
        "y_m = -40.0\n")
    args = [str(tmp_path / "path.toml") if a == "PATH" else a for a in args]
    from rtc_terrain.cli.main import main as cli_main

    assert cli_main(["farm", str(scene), *args, "--out", str(tmp_path / "o")],
                    _rtc_commands()) == code
    assert needle in _one_line(capsys)
    assert not (tmp_path / "o" / "frames").exists()


def test_without_dask_there_is_no_farm_subcommand():
    code = ("import importlib.util, sys, pathlib\n"
            f"root = pathlib.Path({str(ROOT)!r})\n"
            "real = importlib.util.find_spec\n"
            "importlib.util.find_spec = lambda n, *a: None if n == 'distributed' else real(n, *a)\n"
            "sys.path.insert(0, str(root)); import rtc; sys.path.pop(0)\n"
            "package = rtc.load_package()\n"
            "names = [c.name for c in rtc.commands(package)]\n"
            "assert 'farm' not in names and 'render' in names, names\n"
            "assert 'rtc_terrain.farm.cli' not in sys.modules\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr


def test_the_extension_zip_has_no_farm(tmp_path):
    tools = sorted(ROOT.glob(".venv/lib/python3*/site-packages/bpy/*/scripts/addons_core/bl_pkg/"
                             "cli/blender_ext.py"))
    if not tools:
        import bpy

        tools = sorted(pathlib.Path(bpy.__file__).parent.glob(
            "*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not tools:
        pytest.skip("the extension tool of the bpy wheel is not found")
    proc = subprocess.run([sys.executable, str(tools[0]), "build", "--source-dir", str(ROOT),
                           "--output-dir", str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import zipfile

    (zip_path,) = tmp_path.glob("*.zip")
    names = zipfile.ZipFile(zip_path).namelist()
    assert "cli/main.py" in names and "rtc.py" in names
    assert not [n for n in names if n.startswith("farm/")]


def test_planning_imports_neither_bpy_nor_dask():
    code = ("import importlib.util, sys, pathlib\n"
            f"root = pathlib.Path({str(ROOT)!r})\n"
            "sys.path.insert(0, str(root)); import rtc; sys.path.pop(0)\n"
            "package = rtc.load_package()\n"
            "import rtc_terrain.farm.jobs, rtc_terrain.farm.camera_path, rtc_terrain.farm.cli\n"
            "bad = [n for n in ('bpy', 'distributed', 'dask') if n in sys.modules]\n"
            "assert not bad, bad\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr


ORPHAN_CHILD = """\
import os, pathlib, sys, time
sys.path.insert(0, sys.argv[3])
import rtc
rtc.load_package()
from rtc_terrain.farm.render_task import ParentWatch
from rtc_terrain.terrain_model.atomic import atomic_output
out, log = pathlib.Path(sys.argv[1]), sys.argv[2]
real = os.dup(1)
watch = ParentWatch(period_s=0.05, log=log, name="frame_0001", pipe_fd=real)
watch.cleanup_outputs.append(out)
# the temporary appears only after the watch starts, and is never passed to it
watch.start()
with atomic_output(out, overwrite=True) as tmp:
    os.write(real, b"made\\n")
    time.sleep(30)
"""


def test_orphaned_render_removes_its_own_temporaries_and_no_one_elses(tmp_path):
    out, log = tmp_path / "frame_0001.png", tmp_path / "job.log"
    other = tmp_path / ".frame_0001.1-0123456789ab.rtc-tmp.png"   # another process's
    other.write_bytes(b"x")
    child = subprocess.Popen([sys.executable, "-c", ORPHAN_CHILD, str(out), str(log), str(ROOT)],
                             stdout=subprocess.PIPE)
    assert child.stdout.readline() == b"made\n"
    assert len([p for p in tmp_path.iterdir() if ".rtc-tmp" in p.name]) == 2
    child.stdout.close()                                # the worker is gone
    assert child.wait(timeout=20) == 3                  # EXIT_ORPHANED
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([other.name, "job.log"])
    entry = json.loads(log.read_text().splitlines()[-1])
    assert (entry["task"], entry["status"]) == ("frame_0001", "abandoned")


def test_farm_quality_overrides_every_task(tmp_path):
    """``--quality final`` sets image.quality in every task (and clears a scene's own
    max_error / time budget); ``--max-error`` switches a named quality back to custom;
    ``--engine`` sets image.engine."""
    from rtc_terrain.cli.args import Parser
    from rtc_terrain.farm.cli import _farm_arguments, _plan

    scene = write_scene(tmp_path)
    p = Parser(prog="rtc farm")
    _farm_arguments(p)
    job = _plan(p.parse_args([str(scene), "--sweep", "sun.elevation_deg=30,40", "--out",
                              str(tmp_path / "out"), "--quality", "final"]))
    for t in job.tasks:
        o = [tuple(x) for x in t.overrides]
        assert ("image.quality", "final") in o and ("image.max_error", 0.0) in o
    job = _plan(p.parse_args([str(scene), "--sweep", "sun.elevation_deg=30", "--out",
                              str(tmp_path / "out2"), "--max-error", "0.02",
                              "--engine", "auto"]))
    o = [tuple(x) for x in job.tasks[0].overrides]
    assert ("image.quality", "custom") in o and ("image.max_error", 0.02) in o
    assert ("image.engine", "auto") in o             # each task's probe may take EEVEE


@pytest.mark.render
def test_a_farm_task_renders_to_a_target_error(tmp_path):
    """``rtc farm --max-error E`` puts image.max_error into every task; the task probes its
    own render and reports the samples and the prediction."""
    from rtc_terrain.cli.args import Parser, UsageError
    from rtc_terrain.farm.cli import _farm_arguments, _plan

    scene = write_scene(tmp_path)
    p = Parser(prog="rtc farm")
    _farm_arguments(p)
    args = p.parse_args([str(scene), "--sweep", "sun.elevation_deg=30,40", "--out",
                         str(tmp_path / "out"), "--max-error", "0.03"])
    job = _plan(args)
    assert all(("image.max_error", 0.03) in [tuple(o) for o in t.overrides] for t in job.tasks)
    with pytest.raises(UsageError, match="--max-error: not allowed with argument --samples"):
        p.parse_args([str(scene), "--sweep", "sun.elevation_deg=30", "--out", "o",
                      "--samples", "4", "--max-error", "0.03"])
    t = job.tasks[0]
    pathlib.Path(t.out).parent.mkdir(parents=True)
    payload = {"scene": str(scene), "overrides": [list(o) for o in t.overrides], "out": t.out,
               "format": "png8", "border": None, "key": t.key}
    proc = subprocess.run(tasks.command(payload, sys.executable, str(ROOT / "rtc.py")),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["status"] == "rendered" and result["samples"] >= 1
    assert 0 < result["predicted_error"] <= 0.03
    assert pathlib.Path(t.out).is_file()
