"""Tests of terrain_model.heightmap_io: loaders, writers, no-data, atomic output.

Expected values of the read tests come from byte strings built here by hand
(struct / numpy), from the shared golden file written by GDAL, or from the
shared DEMs' JSON sidecars — never from the code under test.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import struct

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from rtc_terrain.terrain_model.errors import HeightmapError
from rtc_terrain.terrain_model.heightmap import Heightmap
from rtc_terrain.terrain_model.heightmap_io import (
    FORMATS,
    detect_format,
    fill_nodata,
    load_heightmap,
    save_heightmap,
)

SHARED = pathlib.Path(__file__).resolve().parents[3] / "shared"
DEMS = SHARED / "data" / "dems"
GOLDEN = SHARED / "data" / "golden"
#: The shared elevation data lives beside the checkout (../shared/data), as on the project's
#: machines and in CI; a clone elsewhere skips these tests and says so.
needs_shared = pytest.mark.skipif(not (DEMS.is_dir() and GOLDEN.is_dir()),
                                  reason=f"the shared DEMs are not at {SHARED / 'data'} "
                                         "(clone the repository next to shared/)")

oiio = pytest.importorskip("OpenImageIO")


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def write(path: pathlib.Path, data: bytes) -> pathlib.Path:
    path.write_bytes(data)
    return path


def ter_bytes(elev_rows_south_first, hs, bh, *, scal=None, square=False, extra=b"", eof=True):
    """A Terragen file built by hand: rows given south→north, as stored."""
    e = np.asarray(elev_rows_south_first, dtype="<i2")
    rows, cols = e.shape
    out = [b"TERRAGENTERRAIN ", b"SIZE", struct.pack("<hh", min(rows, cols) - 1, 0)]
    if not square:
        out += [b"XPTS", struct.pack("<hh", cols, 0), b"YPTS", struct.pack("<hh", rows, 0)]
    if scal is not None:
        out += [b"SCAL", struct.pack("<3f", scal, scal, scal)]
    out.append(extra)
    out += [b"ALTW", struct.pack("<hh", hs, bh), e.tobytes()]
    if e.size % 2:
        out.append(b"\0\0")
    if eof:
        out.append(b"EOF ")
    return b"".join(out)


def write_image_oiio(path: pathlib.Path, pixels: np.ndarray, fmt: str) -> None:
    """Write pixels (h, w[, c]) with OpenImageIO directly (independent of the code under test)."""
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    assert out.open(str(path), spec), out.geterror()
    assert out.write_image(np.ascontiguousarray(pixels)), out.geterror()
    out.close()


def read_image_oiio(path: pathlib.Path, fmt: str) -> np.ndarray:
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    a = inp.read_image(0, 0, 0, 1, fmt)
    inp.close()
    return np.asarray(a)[:, :, 0]


def png_bytes(samples: np.ndarray, colour_type: int, bit_depth: int) -> bytes:
    """A PNG written by hand (zlib + struct): samples (h, w, c), big-endian, filter 0."""
    import zlib

    h, w = samples.shape[:2]
    dtype = ">u2" if bit_depth == 16 else "u1"
    rows = np.ascontiguousarray(samples, dtype=dtype).reshape(h, -1)
    raw = b"".join(b"\0" + rows[r].tobytes() for r in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, bit_depth, colour_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"gAMA", struct.pack(">I", 45455))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def leftovers(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def smooth_map(rows, cols, lo=10.0, hi=200.0, seed=0):
    yy, xx = np.mgrid[0:rows, 0:cols]
    z = np.sin(xx / 5.0 + seed) * np.cos(yy / 7.0) + 0.3 * np.sin((xx + yy) / 3.0)
    z = (z - z.min()) / (z.max() - z.min())
    return (lo + z * (hi - lo)).astype(np.float32)


# ---------------------------------------------------------------------------
# detect_format and option validation
# ---------------------------------------------------------------------------

@pytest.mark.parametrize(
    "name,bits,expected",
    [
        ("a.raw", None, "raw8"), ("a.RAW", 8, "raw8"), ("a.raw", 16, "raw16"), ("a.r8", None, "raw8"),
        ("a.r16", None, "raw16"), ("a.hgt", None, "hgt"), ("N45E006.HGT", None, "hgt"), ("a.ter", None, "ter"),
        ("a.png", None, "image"), ("a.tif", None, "image"), ("a.tiff", None, "image"), ("a.exr", None, "image"),
    ],
)
def test_detect_format(name, bits, expected):
    assert detect_format(name, bits) == expected
    assert expected in FORMATS


def test_formats_tuple():
    assert FORMATS == ("raw8", "raw16", "hgt", "ter", "image")


@pytest.mark.parametrize("name", ["map.jpg", "map.bmp", "map"])
def test_detect_format_unknown_extension(name):
    with pytest.raises(HeightmapError) as ei:
        detect_format(name)
    msg = str(ei.value)
    assert name in msg
    assert ".r16" in msg and ".hgt" in msg and ".exr" in msg  # names the supported ones
    if "." in name:
        assert name.rsplit(".", 1)[1] in msg


@pytest.mark.parametrize("name,bits", [("a.raw", 12), ("a.r16", 8), ("a.r8", 16), ("a.raw", 32)])
def test_detect_format_bad_bits(name, bits):
    with pytest.raises(HeightmapError) as ei:
        detect_format(name, bits)
    assert "bits" in str(ei.value)


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"nodata": "x"}, "nodata"),
        ({"byte_order": "middle"}, "byte_order"),
        ({"bits": 12}, "bits"),
        ({"format": "jpeg"}, "format"),
        ({"height_scale": 0}, "height_scale"),
        ({"height_scale": float("nan")}, "height_scale"),
        ({"height_scale": -1.0}, "height_scale"),
        ({"cell_size_m": 0.0}, "cell_size_m"),
        ({"cell_size_m": float("inf")}, "cell_size_m"),
        ({"width": 1}, "width"),
        ({"elevation_range_m": (5.0, 1.0)}, "elevation_range_m"),
        ({"elevation_range_m": (0.0, float("nan"))}, "elevation_range_m"),
        ({"elevation_range_m": "abc"}, "elevation_range_m"),
    ],
)
def test_load_rejects_bad_options(tmp_path, kwargs, word):
    p = write(tmp_path / "m.r16", np.arange(16, dtype="<u2").tobytes())
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, **kwargs)
    assert word in str(ei.value)
    assert str(p) in str(ei.value)


def test_save_rejects_bad_options(tmp_path):
    hm = Heightmap(np.ones((4, 4), np.float32))
    for kwargs, word in [({"byte_order": "middle"}, "byte_order"), ({"bits": 12}, "bits"),
                         ({"height_scale": 0.0}, "height_scale"), ({"format": "x"}, "format")]:
        with pytest.raises(HeightmapError) as ei:
            save_heightmap(hm, tmp_path / "m.r16", **kwargs)
        assert word in str(ei.value)
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------------------
# RAW: hand-made golden files
# ---------------------------------------------------------------------------

def test_raw8_golden(tmp_path):
    p = write(tmp_path / "m.raw", bytes([0, 255, 10, 128]))
    hm = load_heightmap(p)
    assert hm.heights.dtype == np.float32
    np.testing.assert_array_equal(hm.heights, [[0, 255], [10, 128]])
    assert hm.format == "raw8" and hm.cell_size_m == 1.0 and hm.source == str(p)
    assert hm.nodata_mask is None
    hm = load_heightmap(p, height_scale=0.5, cell_size_m=2.5)
    np.testing.assert_array_equal(hm.heights, [[0, 127.5], [5, 64]])
    assert hm.cell_size_m == 2.5
    hm = load_heightmap(p, flip_ns=True)
    np.testing.assert_array_equal(hm.heights, [[10, 128], [0, 255]])


def test_raw8_non_square_width(tmp_path):
    p = write(tmp_path / "m.r8", bytes([1, 2, 3, 4, 5, 6]))
    hm = load_heightmap(p, width=3)
    np.testing.assert_array_equal(hm.heights, [[1, 2, 3], [4, 5, 6]])
    assert (hm.rows, hm.cols) == (2, 3)
    hm = load_heightmap(p, width=2)
    assert (hm.rows, hm.cols) == (3, 2)


def test_raw16_golden_little_and_big(tmp_path):
    codes = [0, 256, 65535, 512]
    expected = np.array([[0.0, 1.0], [65535 / 256, 2.0]], np.float32)
    le = write(tmp_path / "le.r16", struct.pack("<4H", *codes))
    be = write(tmp_path / "be.r16", struct.pack(">4H", *codes))
    np.testing.assert_array_equal(load_heightmap(le).heights, expected)
    np.testing.assert_array_equal(load_heightmap(be, byte_order="big").heights, expected)
    # the wrong byte order really gives other values (the option is not ignored)
    assert not np.array_equal(load_heightmap(be).heights, expected)
    # .raw with bits=16 is the same reader
    raw = write(tmp_path / "x.raw", struct.pack("<4H", *codes))
    np.testing.assert_array_equal(load_heightmap(raw, bits=16).heights, expected)
    assert load_heightmap(raw, bits=16).format == "raw16"


def test_raw16_and_its_8bit_reduction_give_same_metres(tmp_path):
    b8 = np.array([[0, 17], [200, 255]], np.uint8)
    p8 = write(tmp_path / "m.r8", b8.tobytes())
    p16 = write(tmp_path / "m.r16", (b8.astype("<u2") * 256).tobytes())
    np.testing.assert_array_equal(load_heightmap(p8, height_scale=3.0).heights,
                                  load_heightmap(p16, height_scale=3.0).heights)


def test_raw_elevation_range(tmp_path):
    p16 = write(tmp_path / "m.r16", struct.pack("<4H", 0, 65535, 32768, 13107))
    hm = load_heightmap(p16, elevation_range_m=(100.0, 1100.0))
    expected = 100.0 + np.array([[0, 65535], [32768, 13107]]) / 65535 * 1000.0
    np.testing.assert_allclose(hm.heights, expected, atol=1e-3)
    hm2 = load_heightmap(p16, elevation_range_m=(100.0, 1100.0), height_scale=2.0)
    np.testing.assert_allclose(hm2.heights, 2 * expected, atol=2e-3)
    p8 = write(tmp_path / "m.r8", bytes([0, 255, 51, 102]))
    np.testing.assert_allclose(load_heightmap(p8, elevation_range_m=(-10, 40)).heights,
                               [[-10, 40], [0, 10]], atol=1e-5)


def test_raw16_load_is_float32_contiguous_and_finite(tmp_path):
    p = write(tmp_path / "m.r16", np.arange(64 * 64, dtype="<u2").tobytes())
    for flip in (False, True):
        h = load_heightmap(p, flip_ns=flip).heights
        assert h.dtype == np.float32 and h.flags["C_CONTIGUOUS"] and np.all(np.isfinite(h))
    assert load_heightmap(p, flip_ns=True).heights[0, 0] == (63 * 64) / 256


# ---------------------------------------------------------------------------
# RAW: bad input
# ---------------------------------------------------------------------------

def test_raw8_not_square_message(tmp_path):
    p = write(tmp_path / "m.raw", bytes(65537))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    msg = str(ei.value)
    assert str(p) in msg
    assert "65537 bytes is not a square number of samples" in msg
    assert "65536 = 256²" in msg and "66049 = 257²" in msg
    assert "width=" in msg


def test_raw16_not_square_and_odd(tmp_path):
    p = write(tmp_path / "m.r16", bytes(2 * 17))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert "17 16-bit samples" in str(ei.value) and "16 = 4²" in str(ei.value) and "25 = 5²" in str(ei.value)
    p = write(tmp_path / "odd.r16", bytes(33))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert "odd" in str(ei.value) and "33" in str(ei.value)


def test_raw_width_not_dividing(tmp_path):
    p = write(tmp_path / "m.r8", bytes(10))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, width=3)
    assert "multiple of width=3" in str(ei.value)


@pytest.mark.parametrize("data,name", [(bytes(1), "one.r8"), (bytes(2), "one.r16"), (bytes(3), "row.r8")])
def test_raw_too_small(tmp_path, data, name):
    p = write(tmp_path / name, data)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, width=3 if name == "row.r8" else None)
    assert "2×2" in str(ei.value) or "2x2" in str(ei.value)


def test_width_option_rejected_for_self_describing_format(tmp_path):
    p = write(tmp_path / "m.ter", ter_bytes([[0, 0], [0, 0]], 1, 0, square=True))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, width=2)
    assert "width" in str(ei.value)


@pytest.mark.parametrize("name", ["m.raw", "m.r16", "m.hgt", "m.ter", "m.png", "m.exr"])
def test_empty_file(tmp_path, name):
    p = write(tmp_path / name, b"")
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert str(p) in str(ei.value) and "empty" in str(ei.value)


@pytest.mark.parametrize("name", ["missing.r16", "missing.hgt", "missing.ter", "missing.png"])
def test_missing_file(tmp_path, name):
    p = tmp_path / name
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert str(p) in str(ei.value) and "not found" in str(ei.value)


@pytest.mark.parametrize("name", ["dir.r16", "dir.ter", "dir.tif"])
def test_directory_instead_of_file(tmp_path, name):
    p = tmp_path / name
    p.mkdir()
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert str(p) in str(ei.value) and "directory" in str(ei.value)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can read anything")
def test_unreadable_file(tmp_path):
    p = write(tmp_path / "m.r8", bytes(4))
    p.chmod(0)
    try:
        with pytest.raises(HeightmapError) as ei:
            load_heightmap(p)
        assert str(p) in str(ei.value) and ("readable" in str(ei.value) or "permission" in str(ei.value).lower())
    finally:
        p.chmod(0o644)


@pytest.mark.parametrize("name", ["m.r16", "m.ter", "m.hgt"])
def test_read_error_becomes_heightmap_error(tmp_path, monkeypatch, name):
    """An OSError while reading (e.g. permission denied, I/O error) is a HeightmapError."""
    p = write(tmp_path / name, bytes(2 * 1201 * 1201) if name == "m.hgt" else b"TERRAGENTERRAIN " + bytes(16))

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(np, "fromfile", denied)
    monkeypatch.setattr("builtins.open", denied)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert str(p) in str(ei.value) and "Permission denied" in str(ei.value)


# ---------------------------------------------------------------------------
# SRTM .hgt
# ---------------------------------------------------------------------------

def hgt_codes(side=1201):
    c = np.zeros((side, side), dtype=">i2")
    c[0, 0] = 1234       # north-west corner
    c[0, -1] = -50       # north-east
    c[-1, 0] = 8848      # south-west
    c[-1, -1] = 7
    return c


def test_hgt_golden(tmp_path):
    p = write(tmp_path / "N00E000.hgt", hgt_codes().tobytes())
    hm = load_heightmap(p)
    assert hm.heights.shape == (1201, 1201) and hm.format == "hgt"
    assert hm.heights[0, 0] == 1234 and hm.heights[0, -1] == -50
    assert hm.heights[-1, 0] == 8848 and hm.heights[-1, -1] == 7
    # true WGS84 spacing of 3″ at the tile's centre, 0.5° N (test_geo_cells.py has the formulas)
    assert hm.cell_xy_m == pytest.approx((92.763, 92.145), abs=1e-3)
    assert any("N00E000" in n and "WGS84" in n for n in hm.notes)
    assert hm.nodata_mask is None
    square = load_heightmap(p, cell_size_m=92.6)
    assert square.cell_size_m == 92.6 and square.cell_size_y_m is None
    assert load_heightmap(p, flip_ns=True).heights[0, 0] == 8848
    assert load_heightmap(p, height_scale=2.0).heights[0, 0] == 2468


def test_hgt_3601_cell_size(tmp_path):
    p = tmp_path / "N00E001.hgt"
    with open(p, "wb") as fh:
        fh.truncate(2 * 3601 * 3601)  # all zeros (sparse)
    hm = load_heightmap(p)
    assert hm.heights.shape == (3601, 3601)
    assert hm.cell_xy_m == pytest.approx((30.921, 30.715), abs=1e-3)  # 1″ at 0.5° N, WGS84


def test_hgt_wrong_size(tmp_path):
    p = write(tmp_path / "bad.hgt", bytes(2 * 1200 * 1200))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    msg = str(ei.value)
    assert str(p) in msg and str(2 * 1200 * 1200) in msg
    assert "1201²" in msg and "3601²" in msg
    p = write(tmp_path / "trunc.hgt", bytes(2 * 1201 * 1201 - 1))
    with pytest.raises(HeightmapError):
        load_heightmap(p)


def test_hgt_nodata_fill_and_reject(tmp_path):
    c = np.full((1201, 1201), 100, dtype=">i2")
    c[500:505, 600:610] = -32768
    c[0, 3] = -32768
    p = write(tmp_path / "void.hgt", c.tobytes())
    hm = load_heightmap(p)
    assert hm.nodata_count == 51
    assert hm.nodata_mask[0, 3] and hm.nodata_mask[502, 605] and not hm.nodata_mask[0, 0]
    assert np.all(np.isfinite(hm.heights))
    np.testing.assert_allclose(hm.heights, 100.0, atol=1e-4)  # filled from a flat surround
    assert any("filled 51" in n for n in hm.notes)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, nodata="reject")
    msg = str(ei.value)
    assert str(p) in msg and "51 no-data" in msg and "(row 0, col 3)" in msg
    # with flip_ns the first void (north-up order) is elsewhere
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, nodata="reject", flip_ns=True)
    assert "(row 696, col 600)" in str(ei.value)


def test_hgt_all_nodata(tmp_path):
    p = write(tmp_path / "void.hgt", np.full((1201, 1201), -32768, ">i2").tobytes())
    for mode in ("fill", "reject"):
        with pytest.raises(HeightmapError) as ei:
            load_heightmap(p, nodata=mode)
        assert "no-data" in str(ei.value) and str(p) in str(ei.value)


def test_hgt_round_trip(tmp_path):
    h = np.random.default_rng(1).integers(-400, 8000, size=(1201, 1201)).astype(np.float32)
    p = save_heightmap(Heightmap(h), tmp_path / "t.hgt")
    np.testing.assert_array_equal(np.fromfile(p, ">i2").reshape(1201, 1201), h)
    np.testing.assert_array_equal(load_heightmap(p).heights, h)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.zeros((100, 100), np.float32)), tmp_path / "small.hgt")
    assert "1201" in str(ei.value)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.full((1201, 1201), 40000.0, np.float32)), tmp_path / "high.hgt")
    assert "height_scale" in str(ei.value) and "clipped" in str(ei.value)


# ---------------------------------------------------------------------------
# Terragen .ter
# ---------------------------------------------------------------------------

def test_ter_golden_handmade_3x2(tmp_path):
    # stored south→north; metres = (BH + E*HS/65536) * SCAL = (5 + E*2/65536) * 10
    south = [0, 16384, -32768]
    north = [32767, -16384, 8192]
    p = write(tmp_path / "m.ter", ter_bytes([south, north], hs=2, bh=5, scal=10.0))
    hm = load_heightmap(p)
    assert hm.format == "ter" and (hm.rows, hm.cols) == (2, 3)
    expected_north = [(5 + 32767 * 2 / 65536) * 10, 45.0, 52.5]
    expected_south = [50.0, 55.0, 40.0]
    np.testing.assert_allclose(hm.heights, [expected_north, expected_south], rtol=0, atol=1e-5)
    assert hm.cell_size_m == 10.0
    hm = load_heightmap(p, flip_ns=True, height_scale=2.0)
    np.testing.assert_allclose(hm.heights, 2 * np.array([expected_south, expected_north]), atol=1e-4)


def test_ter_square_default_scal_and_extra_chunks(tmp_path):
    extra = b"CRAD" + struct.pack("<f", 6370.0) + b"CRVM" + struct.pack("<I", 0)
    p = write(tmp_path / "sq.ter", ter_bytes([[0, 65536 // 4], [-65536 // 4, 100]], hs=4, bh=-1,
                                             square=True, extra=extra))
    hm = load_heightmap(p)
    # (−1 + E*4/65536) * 30 m (default SCAL)
    np.testing.assert_allclose(hm.heights, [[-30 * (1 + 1.0), -30 * (1 - 100 * 4 / 65536)], [-30.0, 0.0]],
                               atol=1e-4)
    assert hm.cell_size_m == 30.0


@needs_shared
def test_ter_shared_golden():
    meta = json.loads((GOLDEN / "golden_49x33_cell30.json").read_text())
    hm = load_heightmap(GOLDEN / "golden_49x33_cell30.ter")
    expected = np.fromfile(GOLDEN / "golden_49x33_cell30.expected.f32", "<f4").reshape(meta["height"], meta["width"])
    assert (hm.cols, hm.rows) == (49, 33)
    assert hm.cell_size_m == meta["cell_size_m"]
    diff = float(np.max(np.abs(hm.heights.astype(np.float64) - expected)))
    assert diff <= 1e-4, diff  # measured: 0.0 (bit-identical)
    assert math.isclose(hm.min_m, meta["min_m"], abs_tol=1e-4)
    assert math.isclose(hm.max_m, meta["max_m"], abs_tol=1e-4)


@needs_shared
def test_ter_shared_golden_rewritten_reads_back(tmp_path):
    hm = load_heightmap(GOLDEN / "golden_49x33_cell30.ter")
    p = save_heightmap(hm, tmp_path / "again.ter")
    back = load_heightmap(p)
    step = (hm.range_m + 30.0) / 65536 * 1.01  # HeightScale/65536 units, HeightScale <= range+1 unit
    assert np.max(np.abs(back.heights - hm.heights)) <= step
    assert back.cell_size_m == 30.0


@pytest.mark.parametrize("shape,cell", [((40, 40), 30.0), ((33, 49), 12.5), ((7, 3), 1.0), ((2, 2), 0.5)])
def test_ter_round_trip(tmp_path, shape, cell):
    h = smooth_map(*shape, lo=-120.0, hi=900.0)
    p = save_heightmap(Heightmap(h, cell_size_m=cell), tmp_path / "t.ter")
    data = p.read_bytes()
    assert data[:16] == b"TERRAGENTERRAIN " and data.endswith(b"EOF ")
    assert (b"XPTS" in data) == (shape[0] != shape[1])
    i = data.index(b"SCAL")
    assert struct.unpack_from("<3f", data, i + 4) == (cell, cell, cell)
    j = data.index(b"ALTW")
    hs, bh = struct.unpack_from("<hh", data, j + 4)
    elev = np.frombuffer(data, "<i2", count=h.size, offset=j + 8)
    assert np.abs(elev).max() > 30000  # uses the int16 range well
    back = load_heightmap(p)
    assert back.cell_size_m == cell and back.heights.shape == shape
    step_m = hs / 65536 * cell
    assert np.max(np.abs(back.heights - h)) <= 0.5 * step_m + 1e-4 * max(1.0, float(np.abs(h).max())) * 1e-2
    # south→north storage: the first stored row is the map's south edge
    south = (bh + elev[: shape[1]].astype(np.float64) * hs / 65536) * cell
    np.testing.assert_allclose(south, h[-1], atol=step_m)
    # flip_ns written and read back gives the original
    p2 = save_heightmap(Heightmap(h, cell_size_m=cell), tmp_path / "f.ter", flip_ns=True)
    np.testing.assert_allclose(load_heightmap(p2, flip_ns=True).heights, h, atol=step_m)
    np.testing.assert_allclose(load_heightmap(p2).heights, h[::-1], atol=step_m)


def test_ter_flat_map(tmp_path):
    h = np.full((5, 5), 123.0, np.float32)
    p = save_heightmap(Heightmap(h, cell_size_m=30.0), tmp_path / "flat.ter")
    np.testing.assert_allclose(load_heightmap(p).heights, h, atol=30 / 65536)


def test_ter_does_not_fit(tmp_path):
    h = np.array([[0, 0], [0, 5e6]], np.float32)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(h, cell_size_m=1.0), tmp_path / "big.ter")
    assert "clipped" in str(ei.value) and "cell_size_m" in str(ei.value)
    assert leftovers(tmp_path) == []


def test_ter_bad_inputs(tmp_path):
    good = ter_bytes([[1, 2, 3], [4, 5, 6]], hs=1, bh=0)
    cases = {
        "header": (b"TERRAGENTERRAXX " + good[16:], "not a Terragen"),
        "truncated": (good[:-20], "truncated"),
        "no_altw": (good[: good.index(b"ALTW")], "ALTW"),
        "unknown": (good[:16] + b"ABCD" + good[16:], "unknown chunk"),
        "tiny_header": (b"TERRAGEN", "not a Terragen"),
    }
    absurd = bytearray(good)
    i = absurd.index(b"XPTS")
    absurd[i + 4:i + 6] = struct.pack("<H", 30000)
    j = absurd.index(b"YPTS")
    absurd[j + 4:j + 6] = struct.pack("<H", 30000)
    cases["absurd"] = (bytes(absurd), "30000×30000")
    one = ter_bytes([[7]], hs=1, bh=0, square=True)
    cases["one_by_one"] = (one, "2×2")
    for name, (data, word) in cases.items():
        p = write(tmp_path / f"{name}.ter", data)
        with pytest.raises(HeightmapError) as ei:
            load_heightmap(p)
        assert str(p) in str(ei.value), name
        assert word in str(ei.value), (name, str(ei.value))


def test_ter_rejects_elevation_range(tmp_path):
    p = write(tmp_path / "m.ter", ter_bytes([[0, 0], [0, 0]], 1, 0, square=True))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, elevation_range_m=(0, 1))
    assert "elevation_range_m" in str(ei.value)


# ---------------------------------------------------------------------------
# shared DEMs
# ---------------------------------------------------------------------------

@needs_shared
@pytest.mark.parametrize("name", ["jacksboro_fault_tn", "rocky_mountain_np_co", "maunga_whau_nz"])
def test_shared_dems(name, tmp_path):
    meta = json.loads((DEMS / f"{name}.json").read_text())
    lo, hi = meta["min_elevation_m"], meta["max_elevation_m"]
    hm = load_heightmap(DEMS / f"{name}.r16", width=meta["width"], elevation_range_m=(lo, hi))
    assert (hm.cols, hm.rows) == (meta["width"], meta["height"])
    tol = meta["max_roundtrip_error_m"]
    assert abs(hm.min_m - lo) <= tol and abs(hm.max_m - hi) <= tol
    v = np.fromfile(DEMS / f"{name}.r16", "<u2").reshape(meta["height"], meta["width"])
    np.testing.assert_allclose(hm.heights, lo + v / 65535 * (hi - lo), atol=max(tol, 1e-3) * 0.5)
    # without the range (and without the sidecar beside it) they follow the plain 16-bit rule value/256
    bare = write(tmp_path / f"{name}.r16", (DEMS / f"{name}.r16").read_bytes())
    plain = load_heightmap(bare, width=meta["width"])
    np.testing.assert_array_equal(plain.heights, (v / 256).astype(np.float32))


@needs_shared
def test_shared_dem_round_trip_through_ter_and_tiff(tmp_path):
    meta = json.loads((DEMS / "jacksboro_fault_tn.json").read_text())
    hm = load_heightmap(DEMS / "jacksboro_fault_tn.r16", width=meta["width"],
                        elevation_range_m=(meta["min_elevation_m"], meta["max_elevation_m"]), cell_size_m=74.4)
    t = load_heightmap(save_heightmap(hm, tmp_path / "j.ter"))
    assert np.max(np.abs(t.heights - hm.heights)) <= (hm.range_m + 74.4) / 65536
    f = load_heightmap(save_heightmap(hm, tmp_path / "j.exr"))
    np.testing.assert_array_equal(f.heights, hm.heights)


# ---------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------

@pytest.mark.parametrize(
    "name,kwargs,step",
    [
        ("m.raw", {}, 1.0),
        ("m.r8", {"height_scale": 2.0}, 2.0),
        ("m.r16", {}, 1 / 256),
        ("m.r16", {"byte_order": "big"}, 1 / 256),
        ("m.r16", {"flip_ns": True}, 1 / 256),
        ("m.raw", {"bits": 16, "height_scale": 4.0}, 4 / 256),
        ("m.png", {}, 1 / 256),
        ("m.png", {"bits": 8}, 1.0),
        ("m.tif", {}, 1 / 256),
        ("m.tiff", {"bits": 8}, 1.0),
        ("m.tif", {"bits": 32}, 0.0),
        ("m.exr", {}, 0.0),
        ("m.exr", {"flip_ns": True, "height_scale": 3.0}, 0.0),
    ],
)
def test_round_trip(tmp_path, name, kwargs, step):
    h = smooth_map(37, 23, lo=0.0, hi=250.0)
    hm = Heightmap(h, cell_size_m=2.0)
    p = save_heightmap(hm, tmp_path / name, **kwargs)
    assert p == tmp_path / name and p.is_file()
    assert leftovers(tmp_path) == [name]
    load_kw = {k: v for k, v in kwargs.items() if k != "bits" or name.endswith(".raw")}
    if name.endswith((".raw", ".r8", ".r16")):
        load_kw["width"] = h.shape[1]
    back = load_heightmap(p, **load_kw)
    assert back.heights.shape == h.shape
    err = float(np.max(np.abs(back.heights - h)))
    if step:
        assert err <= 0.5 * step + 1e-4
        assert err > 0  # it really was quantised
    elif kwargs.get("height_scale", 1.0) == 1.0:
        assert err == 0.0  # float formats store the float32 metres exactly
    else:
        assert err <= 1e-6 * float(np.abs(h).max())  # h / scale * scale: float rounding only


def test_raw16_written_bytes(tmp_path):
    h = np.array([[0.0, 1.0], [255.99609375, 2.001]], np.float32)
    p = save_heightmap(Heightmap(h), tmp_path / "m.r16")
    assert p.read_bytes() == struct.pack("<4H", 0, 256, 65535, 512)
    p = save_heightmap(Heightmap(h), tmp_path / "b.r16", byte_order="big", flip_ns=True)
    assert p.read_bytes() == struct.pack(">4H", 65535, 512, 0, 256)
    p = save_heightmap(Heightmap(h), tmp_path / "m.r8", height_scale=1 / 255 * 256)
    assert p.read_bytes() == bytes([0, 1, 255, 2])


def test_image_written_values_independent_reader(tmp_path):
    h = np.array([[0.0, 1.0, 2.0], [255.99609375, 100.5, 0.25]], np.float32)
    p = save_heightmap(Heightmap(h), tmp_path / "m.png")
    np.testing.assert_array_equal(read_image_oiio(p, "uint16"), [[0, 256, 512], [65535, 25728, 64]])
    p = save_heightmap(Heightmap(h), tmp_path / "m.exr", height_scale=0.5)
    np.testing.assert_array_equal(read_image_oiio(p, "float"), h * 2)


@settings(max_examples=30, deadline=None)
@given(hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=2, max_side=9),
                  elements=st.floats(0, 255.5, width=32)))
def test_raw16_round_trip_property(tmp_path_factory, h):
    d = tmp_path_factory.mktemp("prop")
    p = save_heightmap(Heightmap(h), d / "m.r16")
    back = load_heightmap(p, width=h.shape[1])
    assert np.max(np.abs(back.heights - h)) <= 0.5 / 256 + 1e-6


# ---------------------------------------------------------------------------
# writers refuse values that do not fit
# ---------------------------------------------------------------------------

def test_writer_refuses_out_of_range(tmp_path):
    h = np.array([[0, 10], [300, 20]], np.float32)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(h), tmp_path / "m.r8")
    msg = str(ei.value)
    assert str(tmp_path / "m.r8") in msg and "300" in msg and "clipped" in msg
    assert "height_scale >= 1.17647" in msg  # 300/255
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(h), tmp_path / "m.r16")
    assert "height_scale >= 1.17189" in str(ei.value)  # 300/(65535/256)
    # the suggested scale works
    save_heightmap(Heightmap(h), tmp_path / "ok.r16", height_scale=1.1719)
    neg = np.array([[-5, 10], [30, 20]], np.float32)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(neg), tmp_path / "neg.png")
    assert "negative" in str(ei.value) and "-5" in str(ei.value)
    assert sorted(leftovers(tmp_path)) == ["ok.r16"]


def test_writer_refuses_nan_and_tiny(tmp_path):
    h = np.array([[0, np.nan], [1, 2]], np.float32)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(h), tmp_path / "m.exr")
    assert "NaN" in str(ei.value)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.zeros((1, 5), np.float32)), tmp_path / "m.r16")
    assert "2×2" in str(ei.value)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.zeros((3, 3), np.float32)), tmp_path / "m.exr", bits=16)
    assert "bits" in str(ei.value)
    with pytest.raises(HeightmapError):
        save_heightmap(Heightmap(np.zeros((3, 3), np.float32)), tmp_path / "m.jpg", format="image")
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------------------
# overwrite and atomicity
# ---------------------------------------------------------------------------

def test_overwrite_refused_then_allowed(tmp_path):
    p = write(tmp_path / "m.r8", b"keep")
    hm = Heightmap(np.full((2, 2), 9.0, np.float32))
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(hm, p)
    assert str(p) in str(ei.value) and "exists" in str(ei.value) and "overwrite=True" in str(ei.value)
    assert p.read_bytes() == b"keep"
    save_heightmap(hm, p, overwrite=True)
    assert p.read_bytes() == bytes([9, 9, 9, 9])
    assert leftovers(tmp_path) == ["m.r8"]


def test_save_into_missing_folder(tmp_path):
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.zeros((2, 2), np.float32)), tmp_path / "no" / "m.r8")
    assert "does not exist" in str(ei.value)


def test_failure_mid_write_leaves_nothing(tmp_path, monkeypatch):
    import rtc_terrain.terrain_model.heightmap_io.raw as raw_mod

    def broken(heights, tmp, final, **kw):
        with open(tmp, "wb") as fh:
            fh.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(raw_mod, "write_raw", broken)
    with pytest.raises(HeightmapError) as ei:
        save_heightmap(Heightmap(np.zeros((4, 4), np.float32)), tmp_path / "m.r16")
    assert "No space left" in str(ei.value)
    assert leftovers(tmp_path) == []
    # an existing file is left untouched by a failed overwrite
    p = write(tmp_path / "m.r16", b"old!")
    with pytest.raises(HeightmapError):
        save_heightmap(Heightmap(np.zeros((4, 4), np.float32)), p, overwrite=True)
    assert p.read_bytes() == b"old!" and leftovers(tmp_path) == ["m.r16"]


def test_failure_in_rename_leaves_nothing(tmp_path, monkeypatch):
    import rtc_terrain.terrain_model.atomic as atomic_mod

    def broken_replace(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic_mod.os, "replace", broken_replace)
    for name in ("m.ter", "m.png", "m.r8"):
        with pytest.raises(HeightmapError) as ei:
            save_heightmap(Heightmap(np.ones((3, 3), np.float32)), tmp_path / name)
        assert "Input/output error" in str(ei.value)
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------------------
# images
# ---------------------------------------------------------------------------

def test_png16_golden_and_8bit(tmp_path):
    codes = np.array([[0, 256, 65535], [512, 1, 1000]], np.uint16)
    p = tmp_path / "g16.png"
    write_image_oiio(p, codes, "uint16")
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, codes / 256)
    assert hm.format == "image" and hm.notes == []
    np.testing.assert_allclose(load_heightmap(p, elevation_range_m=(10, 20)).heights, 10 + codes / 65535 * 10,
                               atol=1e-5)
    b = np.array([[0, 255], [7, 128]], np.uint8)
    p8 = tmp_path / "g8.tif"
    write_image_oiio(p8, b, "uint8")
    np.testing.assert_array_equal(load_heightmap(p8).heights, b)
    np.testing.assert_array_equal(load_heightmap(p8, flip_ns=True).heights, b[::-1])


def test_handmade_png_raw_values_not_colour_managed(tmp_path):
    """Grey+alpha 16-bit PNG with a gamma chunk: the grey codes come back untouched
    (no premultiplication by alpha, no gamma or colour conversion)."""
    grey = np.array([[0, 1000, 65535], [30000, 256, 12345]], np.uint16)
    alpha = np.array([[65535, 0, 30000], [100, 65535, 1]], np.uint16)
    p = write(tmp_path / "ga.png", png_bytes(np.stack([grey, alpha], axis=-1), colour_type=4, bit_depth=16))
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, grey / 256)
    assert any("2 channels" in n for n in hm.notes)
    g8 = np.array([[0, 255, 3], [128, 64, 200]], np.uint8)
    p8 = write(tmp_path / "g8.png", png_bytes(g8[:, :, None], colour_type=0, bit_depth=8))
    np.testing.assert_array_equal(load_heightmap(p8, height_scale=2.0).heights, g8 * 2.0)


def test_int16_tiff_is_metres(tmp_path):
    v = np.array([[-400, 0], [8848, 1234]], np.int16)
    p = tmp_path / "srtm.tif"
    write_image_oiio(p, v, "int16")
    np.testing.assert_array_equal(load_heightmap(p).heights, v)
    np.testing.assert_array_equal(load_heightmap(p, height_scale=0.5).heights, v / 2)


def test_image_first_channel_only(tmp_path):
    rgb = np.zeros((3, 4, 3), np.uint16)
    rgb[..., 0] = 512
    rgb[..., 1] = 60000
    rgb[..., 2] = 7
    p = tmp_path / "rgb.png"
    write_image_oiio(p, rgb, "uint16")
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, np.full((3, 4), 2.0))
    assert any("first" in n and "3 channels" in n for n in hm.notes)


def test_float_tiff_with_nan_fill_and_reject(tmp_path):
    h = smooth_map(20, 30, lo=50, hi=60)
    h[5, 7] = np.nan
    h[12:14, 20:23] = np.inf
    p = tmp_path / "f.tif"
    write_image_oiio(p, h, "float")
    hm = load_heightmap(p)
    assert np.all(np.isfinite(hm.heights))
    assert hm.nodata_count == 7 and hm.nodata_mask[5, 7] and hm.nodata_mask[13, 22]
    ok = np.isfinite(h)
    np.testing.assert_array_equal(hm.heights[ok], h[ok])
    assert 50 <= hm.heights[5, 7] <= 60 and 50 <= hm.heights[13, 21] <= 60
    assert any("filled 7" in n for n in hm.notes)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, nodata="reject")
    assert "7 no-data" in str(ei.value) and "(row 5, col 7)" in str(ei.value)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, elevation_range_m=(0, 1))
    assert "elevation_range_m" in str(ei.value)


def test_all_nan_image(tmp_path):
    p = tmp_path / "nan.exr"
    write_image_oiio(p, np.full((4, 4), np.nan, np.float32), "float")
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert "no-data" in str(ei.value)


def test_bad_images(tmp_path):
    junk = write(tmp_path / "junk.png", b"this is not a png at all" * 4)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(junk)
    assert str(junk) in str(ei.value)
    good = tmp_path / "g.png"
    write_image_oiio(good, np.arange(64, dtype=np.uint16).reshape(8, 8) * 1000, "uint16")
    trunc = write(tmp_path / "trunc.png", good.read_bytes()[:60])
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(trunc)
    assert str(trunc) in str(ei.value)
    tiny = tmp_path / "tiny.tif"
    write_image_oiio(tiny, np.zeros((1, 1), np.uint16), "uint16")
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(tiny)
    assert "2×2" in str(ei.value)


# ---------------------------------------------------------------------------
# fill_nodata
# ---------------------------------------------------------------------------

def test_fill_nodata_plane_and_unchanged_valid():
    yy, xx = np.mgrid[0:120, 0:150].astype(np.float32)
    z = 0.5 * xx + 0.25 * yy + 10
    m = (xx - 70) ** 2 + (yy - 60) ** 2 < 15 ** 2
    h = z.copy()
    h[m] = np.nan
    f, n = fill_nodata(h, m)
    assert n == int(m.sum()) and f.dtype == np.float32
    np.testing.assert_array_equal(f[~m], z[~m])
    assert np.max(np.abs(f[m] - z[m])) < 0.6  # a linear slope is followed through the hole (measured 0.46)
    assert not np.shares_memory(f, h)


def test_fill_nodata_counts_nan_outside_mask_and_edges():
    h = np.arange(36, dtype=np.float32).reshape(6, 6)
    h[0, 0] = np.nan
    m = np.zeros((6, 6), bool)
    m[5, :] = True
    f, n = fill_nodata(h, m)
    assert n == 7 and np.all(np.isfinite(f))
    assert h[1:5].min() <= f[5].min() and f[5].max() <= h[1:5].max()
    f, n = fill_nodata(np.ones((3, 3), np.float32), np.zeros((3, 3), bool))
    assert n == 0 and np.all(f == 1)


def test_fill_nodata_single_valid_sample():
    h = np.full((5, 7), np.nan, np.float32)
    h[2, 3] = 42
    f, n = fill_nodata(h, ~np.isfinite(h))
    assert n == 34 and np.all(f == 42)


def test_fill_nodata_all_missing_and_bad_shape():
    with pytest.raises(ValueError):
        fill_nodata(np.zeros((3, 3)), np.ones((3, 3), bool))
    with pytest.raises(ValueError):
        fill_nodata(np.zeros((3, 3)), np.zeros((2, 3), bool))


def test_fill_nodata_near_the_float32_limit_stays_finite():
    """Regression (found by tests/terrain_model/test_fuzz.py): neighbours near 1.9e38 summed to inf."""
    from rtc_terrain.terrain_model.heightmap_io import fill_nodata

    h = np.array([[0.0, 0.0], [1.85608549e38, np.inf]], np.float32)
    filled, count = fill_nodata(h, np.zeros(h.shape, bool))
    assert count == 1 and np.all(np.isfinite(filled))
    assert filled[0, 0] == 0 and filled[1, 0] == np.float32(1.85608549e38)
    big = np.full((5, 5), 3.0e38, np.float32)
    big[2, 2] = np.nan
    out, _ = fill_nodata(big, np.zeros(big.shape, bool))
    assert np.isfinite(out[2, 2]) and abs(out[2, 2] / 3.0e38 - 1) < 1e-6
