"""``terrain_model.maps`` (the maps of ``rtc export-maps``), its EXR writer and the 16-bit
grey PNG: files, shapes, north-up orientation, units, the weights summing to 1, the
erosion balance, atomicity. bpy-free; OpenImageIO only cross-checks the files."""

from __future__ import annotations

import dataclasses
import json
import pathlib
import struct
import zlib

import numpy as np
import pytest

from rtc_terrain.terrain_model import erosion, maps, reference, terrain
from rtc_terrain.terrain_model.errors import OutputError
from rtc_terrain.terrain_model.exr import read_exr, write_exr
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.heightmap_io import save_heightmap
from rtc_terrain.terrain_model.layers import Conditions, Layer
from rtc_terrain.terrain_model.png import encode_png_grey16
from rtc_terrain.terrain_model.scene import GeneratorSpec, Scene, TerrainSpec
from rtc_terrain.terrain_model.terrain_fields import compute_fields

try:
    import OpenImageIO as oiio
except ImportError:            # Blender builds without it (e.g. Debian's): the own readers still check
    oiio = None

NEEDS_OIIO = "OpenImageIO's Python module is not installed: the files are checked by this test's own readers only"


def read_png_grey16(path) -> np.ndarray:
    """A 16-bit grey PNG (filters None/Sub/Up, as written here) → uint16 (rows, cols)."""
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack_from(">I", data, pos)
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        assert zlib.crc32(tag + body) & 0xFFFFFFFF == struct.unpack_from(">I", data, pos + 8 + n)[0]
        if tag == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    cols, rows, depth, colour, _, _, interlace = header
    assert (depth, colour, interlace) == (16, 0, 0)
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(rows, 1 + 2 * cols)
    out = np.zeros((rows, 2 * cols), np.uint8)
    for r in range(rows):
        f, line = raw[r, 0], raw[r, 1:].copy()
        if f == 1:
            for i in range(2, len(line)):
                line[i] += line[i - 2]
        elif f == 2 and r:
            line += out[r - 1]
        else:
            assert f in (0, 2)
        out[r] = line
    return out.view(">u2").astype(np.uint16)


def oiio_pixels(path, kind):
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.spec(), buf.get_pixels(kind)


# --------------------------------------------------------------------------
# The writers
# --------------------------------------------------------------------------


def test_exr_round_trip_streams_rows_in_blocks(tmp_path, monkeypatch):
    from rtc_terrain.terrain_model import exr

    monkeypatch.setattr(exr, "_BLOCK_BYTES", 100)          # several row blocks
    a = (np.arange(11 * 7, dtype=np.float32).reshape(11, 7) - 30.25) * np.float32(1.5)
    write_exr(tmp_path / "a.exr", a, attributes={"comments": "units: m"})
    px, channels, attrs = read_exr(tmp_path / "a.exr")
    assert channels == ["Y"] and px.shape == (11, 7, 1) and np.array_equal(px[..., 0], a)
    assert attrs["comments"] == ("string", b"units: m")
    rgb = np.random.default_rng(1).random((5, 4, 3), dtype=np.float32)
    write_exr(tmp_path / "c.exr", rgb, channels=("R", "G", "B"))
    px, channels, _ = read_exr(tmp_path / "c.exr")
    assert channels == ["B", "G", "R"] and np.array_equal(px, rgb[..., ::-1])
    with pytest.raises(ValueError, match="channels"):
        write_exr(tmp_path / "bad.exr", rgb, channels=("Y",))
    if oiio is None:
        pytest.skip(NEEDS_OIIO)
    spec, got = oiio_pixels(tmp_path / "a.exr", oiio.FLOAT)
    assert (spec.width, spec.height, spec.channelnames, str(spec.format)) == (7, 11, ("Y",), "float")
    assert spec.get_string_attribute("compression") == "none"
    assert np.array_equal(got[..., 0], a)                   # row 0 = the top, exactly
    spec, got = oiio_pixels(tmp_path / "c.exr", oiio.FLOAT)
    assert spec.channelnames == ("R", "G", "B") and np.array_equal(got, rgb)


def test_png_grey16_round_trip():
    g = np.random.default_rng(2).integers(0, 65536, (9, 13)).astype(np.uint16)
    g[0, 0], g[-1, -1] = 65535, 0
    data = encode_png_grey16(g)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "g.png"
        path.write_bytes(data)
        assert np.array_equal(read_png_grey16(path), g)
        if oiio is None:
            pytest.skip(NEEDS_OIIO)
        spec, got = oiio_pixels(path, oiio.UINT16)
        assert (spec.width, spec.height, spec.nchannels, str(spec.format)) == (13, 9, 1, "uint16")
        assert np.array_equal(got[..., 0], g)
    with pytest.raises(ValueError, match="uint16"):
        encode_png_grey16(g.astype(np.uint8))


@pytest.mark.parametrize("layers", [1, 2, 5, 14])     # 14: past the pairwise ranking
def test_quantised_weights_sum_to_exactly_65535_and_stay_within_one_code(layers):
    rng = np.random.default_rng(3)
    w = rng.dirichlet(np.ones(layers), size=(40, 30)).transpose(2, 0, 1).astype(np.float32)
    w[:, 0, 0] = np.eye(layers)[0]
    w[:, 0, 1] = 1.0 / layers                                 # ties
    q = maps.quantise_weights(w)
    assert q.dtype == np.uint16 and q.shape == w.shape
    assert (q.astype(np.int64).sum(axis=0) == maps.WEIGHT_MAX).all()
    assert np.abs(q - w.astype(np.float64) * maps.WEIGHT_MAX).max() <= 1.0
    assert list(q[:, 0, 0]) == [65535] + [0] * (layers - 1)
    assert q[:, 0, 1].max() - q[:, 0, 1].min() <= 1


def test_layer_file_names_are_safe_and_unique():
    names = maps.layer_file_names(["Rock", "rock", "Rock", "Snow/Ice", "..", "", "Grüne Wiese",
                                   "a b", "a_b"])
    assert names == ["weights/Rock.png", "weights/rock_2.png", "weights/Rock_3.png",
                     "weights/Snow_Ice.png", "weights/layer.png", "weights/layer_2.png",
                     "weights/Gr_ne_Wiese.png", "weights/a_b.png", "weights/a_b_2.png"]
    assert len({n.lower() for n in names}) == len(names)
    from rtc_terrain.cli import commands

    assert commands._safe_name("Snow/Ice") == maps.safe_name("Snow/Ice") == "Snow_Ice"


def test_aspect_map_flags_flat_samples():
    flat = Heightmap(np.full((5, 6), 12.0, np.float32), 2.0)
    assert (maps.aspect_map(flat) == maps.FLAT_ASPECT).all()


# --------------------------------------------------------------------------
# export_maps
# --------------------------------------------------------------------------

ROWS, COLS, CELL = 24, 31, 2.0


def east_facing_heights():
    """A plane falling to the east (1 m per cell) with a step down to the north: the north
    half is lower, so "Low" covers it. Integer metres (exact in a 16-bit RAW)."""
    c = np.arange(COLS, dtype=np.float32)
    h = 1000.0 + (COLS - 1 - c)[None, :] * np.ones((ROWS, 1), np.float32)
    h[: ROWS // 2] -= 200.0
    return h.astype(np.float32)


def low_layer(name="Low", max_height=50.0):
    return Layer(name=name, conditions=Conditions(use_max_height=True, max_height=max_height,
                                                  crossover_height=0.0))


def raw_scene(tmp_path, heights, children=None, erosion_params=None) -> Scene:
    path = tmp_path / "terrain.r16"
    save_heightmap(Heightmap(heights, CELL), path, height_scale=256.0)   # 1 code = 1 m
    scene = Scene(name="maps test", terrain=TerrainSpec(
        path=str(path), format="raw16", raw_width=heights.shape[1], cell_size_m=CELL,
        height_scale=256.0, erosion=erosion_params))
    scene.root.children = list(children if children is not None else [low_layer()])
    return scene


def test_export_maps_writes_every_map_north_up_in_its_units(tmp_path, stray_temp_files):
    h = east_facing_heights()
    scene = raw_scene(tmp_path, h, [low_layer(), Layer(name="Top", conditions=Conditions(
        use_min_slope=True, min_slope=89.5))])
    out = tmp_path / "maps"
    lines = []
    result = maps.export_maps(scene, out, progress=lines.append)
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == sorted(["height.exr", "flow.exr", "curvature.exr", "exposure.exr",
                            "aspect.exr", "weights.json", "weights/Base.png", "weights/Low.png",
                            "weights/Top.png"])
    assert sorted(str(p.relative_to(out)) for p in result.files) == names
    assert not result.eroded and result.erosion is None
    assert (result.cols, result.rows, result.cell_xy_m) == (COLS, ROWS, (CELL, CELL))
    assert any(line.startswith("computed exposure (") for line in lines)
    assert stray_temp_files(tmp_path) == []

    hm = terrain.load_terrain(scene)
    maps_read = {}
    for name in ("height", "flow", "curvature", "exposure", "aspect"):
        px, channels, attrs = read_exr(out / f"{name}.exr")
        assert channels == [maps.EXR_CHANNEL] and px.shape == (ROWS, COLS, 1), name
        assert np.isfinite(px).all(), name
        maps_read[name] = px[..., 0]
        assert b"row 0 north" in attrs["comments"][1]
    # true elevations in metres, row 0 = the north edge (the file's first row), column 0 west
    assert np.array_equal(maps_read["height"], h)
    assert maps_read["height"][0, 0] == 1000.0 + COLS - 1 - 200.0
    assert maps_read["height"][-1, -1] == 1000.0
    fields = compute_fields(hm, ("flow", "curvature", "exposure"))
    for name in ("flow", "curvature", "exposure"):
        assert np.array_equal(maps_read[name], fields[name]), name
    # a plane facing east: aspect 90° (away from the step between the halves)
    assert np.allclose(maps_read["aspect"][2:ROWS // 2 - 2], 90.0)
    assert np.allclose(maps_read["aspect"][ROWS // 2 + 2:], 90.0)
    step = maps_read["aspect"][ROWS // 2 - 1: ROWS // 2 + 1, 1:-1]
    assert np.all((step > 0.0) & (step < 90.0))   # the step down to the north turns it north-east

    meta = json.loads((out / "weights.json").read_text())
    assert meta["size"] == {"cols": COLS, "rows": ROWS}
    assert meta["cell_size_m"] == {"x": CELL, "y": CELL}
    assert meta["order"] == ["weights/Base.png", "weights/Low.png", "weights/Top.png"]
    assert meta["files"] == {"Base": "weights/Base.png", "Low": "weights/Low.png",
                             "Top": "weights/Top.png"}
    assert [(l["name"], l["parent"]) for l in meta["layers"]] == [
        ("Base", None), ("Low", "Base"), ("Top", "Base")]
    assert "sum to 1" in meta["note"] and "north" in meta["orientation"]
    codes = {f: read_png_grey16(out / f) for f in meta["order"]}
    assert all(c.shape == (ROWS, COLS) for c in codes.values())
    # "Low" (below 50 m above the lowest sample) is the north half: north-up
    low = codes["weights/Low.png"]
    assert (low[: ROWS // 2 - 1] == 65535).all() and (low[ROWS // 2 + 1:] == 0).all()
    assert (codes["weights/Top.png"] == 0).all()              # no slope of 89.5° (the step: 88.9°)
    total = sum(c.astype(np.int64) for c in codes.values())
    assert (total == maps.WEIGHT_MAX).all()
    if oiio is not None:
        spec, got = oiio_pixels(out / "weights/Low.png", oiio.UINT16)
        assert spec.nchannels == 1 and np.array_equal(got[..., 0], low)
        spec, got = oiio_pixels(out / "height.exr", oiio.FLOAT)
        assert spec.channelnames == ("Y",) and np.array_equal(got[..., 0], h)


def test_weights_are_the_references_visible_weights_and_sum_to_one(tmp_path, monkeypatch):
    """A generated terrain, crossover bands and noise, a child layer: each PNG is the
    reference's visible weight within 16-bit rounding, and they sum to 1."""
    monkeypatch.setattr(maps, "_QUANTISE_BLOCK", 100)     # quantised a row at a time
    scene = Scene(terrain=TerrainSpec(generator=GeneratorSpec(kind="perlin", width=41, height=37,
                                                              relief_m=30.0), cell_size_m=1.5))
    rock = Layer(name="Rock", conditions=Conditions(use_min_slope=True, min_slope=12.0,
                                                    crossover_slope=8.0, use_crossover_noise=True))
    rock.children = [Layer(name="Rock", conditions=Conditions(     # same name: a unique file
        use_min_height=True, min_height=12.0, crossover_height=6.0))]
    scene.root.children = [low_layer("Grass", 15.0), rock]
    scene.root.children[0].conditions.crossover_height = 5.0
    out = tmp_path / "maps"
    result = maps.export_maps(scene, out)
    assert [f for _, f in result.layers] == ["weights/Base.png", "weights/Grass.png",
                                             "weights/Rock.png", "weights/Rock_2.png"]
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    pts, nrm = reference.grid_points_normals(hm.heights, *hm.cell_xy_m)
    ev = reference.evaluate(plan, pts, nrm, fields=terrain.fields_for(plan, hm))
    want = reference.visible_weights(plan, ev.effective)
    assert np.allclose(want.sum(axis=0), 1.0, atol=1e-5)
    got = np.stack([read_png_grey16(out / f) for _, f in result.layers]).astype(np.float64)
    assert np.abs(got / maps.WEIGHT_MAX - want).max() <= 1.0 / maps.WEIGHT_MAX + 1e-6
    assert (got.sum(axis=0) == maps.WEIGHT_MAX).all()
    for k in range(1, 4):
        assert 0 < got[k].max() and got[k].min() < maps.WEIGHT_MAX   # every layer shows a band
    meta = json.loads((out / "weights.json").read_text())
    assert meta["files"] == {"Base": "weights/Base.png", "Grass": "weights/Grass.png",
                             "Rock": "weights/Rock.png", "Rock #2": "weights/Rock_2.png"}


def test_eroded_scene_adds_deposition_and_the_erosion_balance_eroding_once(tmp_path, monkeypatch):
    params = erosion.ErosionParams(iterations=12, thermal_iterations=2, edges="open", rain=0.02)
    scene = Scene(terrain=TerrainSpec(generator=GeneratorSpec(kind="perlin", width=33, height=29,
                                                              relief_m=25.0, seed=4),
                                      cell_size_m=1.0, erosion=params))
    scene.root.children = [low_layer()]
    calls = []
    real = erosion.erode
    monkeypatch.setattr(erosion, "erode", lambda *a, **k: calls.append(1) or real(*a, **k))
    terrain._ERODED.clear()
    out = tmp_path / "maps"
    result = maps.export_maps(scene, out)
    assert len(calls) == 1                                  # the cache gave the volumes
    assert (out / "deposition.exr").is_file() and (out / "erosion.json").is_file()
    assert result.eroded
    before = terrain.load_terrain(dataclasses.replace(
        scene, terrain=dataclasses.replace(scene.terrain, erosion=None)))
    direct = real(before, params)
    record = json.loads((out / "erosion.json").read_text())
    for key in ("volume_before_m3", "volume_after_m3", "volume_out_m3"):
        assert record[key] == getattr(direct, key), key
    assert record["volume_out_m3"] > 0                       # open edges: some left the map
    assert record["volume_before_m3"] - record["volume_out_m3"] == pytest.approx(
        record["volume_after_m3"], rel=1e-4)
    assert record["parameters"] == dataclasses.asdict(params)
    dep, channels, _ = read_exr(out / "deposition.exr")
    assert channels == ["Y"] and np.array_equal(dep[..., 0], direct.deposition)
    height, _, _ = read_exr(out / "height.exr")
    assert np.array_equal(height[..., 0], direct.heightmap.heights)
    # terrain.erosion_volumes: the same numbers, and None for a map it did not erode
    assert terrain.erosion_volumes(terrain.load_terrain(scene), params)["volume_out_m3"] == \
        direct.volume_out_m3
    assert terrain.erosion_volumes(before, params) is None


def test_existing_files_are_refused_without_overwrite(tmp_path, stray_temp_files):
    scene = raw_scene(tmp_path, east_facing_heights())
    out = tmp_path / "maps"
    maps.export_maps(scene, out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(OutputError, match="height.exr: already exists.*pass overwrite=True"):
        maps.export_maps(scene, out)
    with pytest.raises(OutputError, match="tick Overwrite"):
        maps.export_maps(scene, out, overwrite_fix="tick Overwrite to replace it")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    # only a weights file in the way: refused too (checked once the layers are known)
    (out / "height.exr").unlink()
    for name in ("flow", "curvature", "exposure", "aspect"):
        (out / f"{name}.exr").unlink()
    (out / "weights.json").unlink()
    (out / "weights" / "Base.png").unlink()
    with pytest.raises(OutputError, match="Low.png: already exists"):
        maps.export_maps(scene, out)
    assert sorted(p.name for p in out.rglob("*") if p.is_file()) == ["Low.png"]
    result = maps.export_maps(scene, out, overwrite=True)
    assert len(result.files) == 8 and stray_temp_files(tmp_path) == []


def test_nothing_is_left_behind_on_error(tmp_path, monkeypatch, stray_temp_files):
    from rtc_terrain.terrain_model import png

    scene = raw_scene(tmp_path, east_facing_heights())

    def broken(*_args, **_kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(png, "encode_png_grey16", broken)    # the last files written
    out = tmp_path / "new" / "maps"
    with pytest.raises(OutputError, match="No space left on device; nothing was written"):
        maps.export_maps(scene, out)
    assert not (tmp_path / "new").exists()                  # the folders made are gone too
    keep = tmp_path / "full"
    keep.mkdir()
    (keep / "height.exr").write_bytes(b"the user's own")
    with pytest.raises(OutputError):
        maps.export_maps(scene, keep, overwrite=True)
    assert sorted(p.name for p in keep.rglob("*")) == ["height.exr"]
    assert (keep / "height.exr").read_bytes() == b"the user's own"
    assert stray_temp_files(tmp_path) == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        maps.export_maps(scene, tmp_path / "file")
