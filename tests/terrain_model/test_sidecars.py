"""RAW sidecars (the project's JSON, ENVI ``.hdr``) and the non-square RAW error.

Every file and sidecar is written here by hand (numpy with explicit dtypes,
text); expected heights follow the documented rules and expected spacings the
WGS84 formulas written out below — never the code under test.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest

from rtc_terrain.terrain_model.errors import HeightmapError
from rtc_terrain.terrain_model.heightmap_io import load_heightmap
from rtc_terrain.terrain_model.heightmap_io.raw import plausible_shapes
from rtc_terrain.terrain_model.heightmap_io.sidecar import find_sidecar

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "scenes" / "dems"
SHARED_DEMS = ROOT.parent / "shared" / "data" / "dems"
needs_shared = pytest.mark.skipif(not SHARED_DEMS.is_dir(),
                                  reason=f"the shared DEMs are not at {SHARED_DEMS} "
                                         "(clone the repository next to shared/)")

A, F = 6378137.0, 1 / 298.257223563


def wgs84_cell_m(dlon_deg, dlat_deg, lat_deg):
    """(east-west, north-south) metres of a dlon × dlat degree cell at lat_deg."""
    e2 = F * (2 - F)
    phi = math.radians(lat_deg)
    w = 1 - e2 * math.sin(phi) ** 2
    return (A / math.sqrt(w) * math.cos(phi) * math.radians(dlon_deg),
            A * (1 - e2) / w ** 1.5 * math.radians(dlat_deg))


def codes(rows=3, cols=5):
    """A (rows, cols) uint16 ramp that is not symmetric (a wrong shape or order shows)."""
    return (np.arange(rows * cols, dtype=np.uint32).reshape(rows, cols) * 4099 % 65536).astype(np.uint16)


def write_json(path: pathlib.Path, **meta) -> pathlib.Path:
    path.write_text(json.dumps(meta))
    return path


def dem(tmp_path, name="m.r16", v=None, **meta):
    """A little-endian 16-bit RAW and its JSON sidecar (the shipped DEMs' keys by default)."""
    v = codes() if v is None else v
    p = tmp_path / name
    p.write_bytes(v.astype("<u2").tobytes())
    base = {"file": name, "format": "raw, unsigned 16-bit little-endian, row-major, no header",
            "width": v.shape[1], "height": v.shape[0], "row_order": "first row = north edge, first column = west edge",
            "encoding": "normalised: elevation_m = min_elevation_m + value/65535*(max_elevation_m-min_elevation_m)",
            "min_elevation_m": 100.0, "max_elevation_m": 200.0, "cell_size": {"m": 10.0}}
    base.update(meta)
    write_json(p.with_suffix(".json"), **{k: v for k, v in base.items() if v is not None})
    return p, v


def envi(path: pathlib.Path, **keys) -> pathlib.Path:
    """An ENVI header: ``header_offset=7`` → ``header offset = 7``."""
    lines = ["ENVI", "description = {written by a test,", "  spanning = two lines}"]
    lines += [f"{k.replace('_', ' ')} = {v}" for k, v in keys.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def raises(path, **kw) -> HeightmapError:
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(path, **kw)
    return ei.value


# ---------------------------------------------------------------------------
# the project's JSON sidecar
# ---------------------------------------------------------------------------

def test_json_gives_shape_range_and_cells(tmp_path):
    p, v = dem(tmp_path)
    hm = load_heightmap(p)
    assert (hm.cols, hm.rows) == (5, 3) and hm.format == "raw16"
    np.testing.assert_allclose(hm.heights, 100 + v / 65535 * 100, atol=2e-5)
    assert hm.cell_xy_m == (10.0, 10.0) and hm.cell_size_y_m is None
    assert hm.notes[0] == "read m.json: 5 × 3 samples, 100..200 m, cells 10 m"


def test_json_is_found_and_described(tmp_path):
    p, _ = dem(tmp_path)
    side = find_sidecar(p)
    assert (side.path, side.width, side.height, side.bits, side.sample) == (p.with_suffix(".json"), 5, 3, 16, "uint16")
    assert (side.byte_order, side.header_offset, side.elevation_range_m) == ("little", 0, (100.0, 200.0))
    assert side.cell_xy_m == (10.0, 10.0) and side.nodata_value is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        side.width = 7
    lonely = tmp_path / "lonely.r16"
    lonely.write_bytes(bytes(8))
    assert find_sidecar(lonely) is None


@pytest.mark.parametrize("cell,lat,deg", [
    ({"deg": 1 / 1200}, 36.6, (1 / 1200, 1 / 1200)),
    ({"deg_ew": 0.00275, "deg_ns": 0.00211, "approx_m_ew": 1}, -40.4, (0.00275, 0.00211)),
])
def test_json_degrees_become_metres_at_the_centre_latitude(tmp_path, cell, lat, deg):
    bounds = {"north": lat + 0.1, "south": lat - 0.1, "west": 0, "east": 1}
    p, _ = dem(tmp_path, cell_size=cell, bounds_deg=bounds)
    hm = load_heightmap(p)
    assert hm.cell_xy_m == pytest.approx(wgs84_cell_m(*deg, lat), rel=1e-12)
    assert hm.cell_size_y_m is not None and hm.cell_x_m < hm.cell_y_m
    assert f"at {abs(lat):g}° {'N' if lat > 0 else 'S'}, WGS84" in hm.notes[0]


def test_json_of_another_file_is_ignored(tmp_path):
    p, _ = dem(tmp_path, file="other.r16")
    err = raises(p)  # 15 samples, not square, and no sidecar of its own
    assert "15 16-bit samples (30 bytes) are not a square: 5 × 3 or 3 × 5 fit" in str(err)


def test_json_format_sets_depth_and_byte_order(tmp_path):
    v = codes()
    p = tmp_path / "b.raw"
    p.write_bytes(v.astype(">u2").tobytes())
    write_json(tmp_path / "b.json", width=5, height=3, format="raw, unsigned 16-bit big-endian")
    hm = load_heightmap(p)  # .raw alone would be 8-bit
    assert hm.format == "raw16"
    np.testing.assert_array_equal(hm.heights, (v / 256).astype(np.float32))
    assert hm.notes == ["read b.json: 5 × 3 samples, big-endian"] and hm.cell_xy_m == (1.0, 1.0)
    # without a bit depth the size decides: 15 bytes are 8-bit
    p8 = tmp_path / "c.raw"
    p8.write_bytes(bytes(range(15)))
    write_json(tmp_path / "c.json", width=5, height=3)
    hm8 = load_heightmap(p8)
    assert hm8.format == "raw8"
    np.testing.assert_array_equal(hm8.heights, np.arange(15, dtype=np.float32).reshape(3, 5))


def test_explicit_options_win_over_the_json(tmp_path):
    p, v = dem(tmp_path, v=codes(6, 4))
    hm = load_heightmap(p, width=6, elevation_range_m=(0.0, 65535 / 256), cell_size_m=2.0, byte_order="big")
    assert (hm.cols, hm.rows) == (6, 4) and hm.cell_xy_m == (2.0, 2.0)
    swapped = v.astype("<u2").view(">u2").reshape(4, 6)
    np.testing.assert_allclose(hm.heights, swapped / 256, atol=1e-6)
    assert hm.notes[1] == "the options given override m.json: width, byte_order, elevation_range_m, cell_size_m"
    # the same values as the sidecar's are no override
    assert not any("override" in n for n in load_heightmap(p, width=4, cell_size_m=10.0).notes)


def test_explicit_depth_that_cannot_fill_the_sidecar_shape_says_both(tmp_path):
    p, _ = dem(tmp_path, name="m.raw")
    err = raises(p, bits=8)
    assert str(err).startswith(f"{p}: bits=8 contradicts m.json: its 5 × 3 samples fill the file at 16-bit "
                               f"(30 bytes), not at 8-bit (15 bytes)")
    err = raises(p, width=4)
    assert "not a multiple of width=4" in str(err) and "m.json says 5 × 3 uint16 samples" in str(err)
    assert err.field == "width" and err.choices == (5, 3)


@pytest.mark.parametrize("meta,key,value", [
    ({"width": 4}, '"width"', "4 × "),
    ({"row_order": "first row = south edge"}, '"row_order"', '"first row = south edge"'),
    ({"format": "raw, unsigned 8-bit, row-major"}, '"format"', '"raw, unsigned 8-bit, row-major"'),
    ({"format": "raw, signed 16-bit little-endian"}, '"format"', "'signed' is not understood"),
    ({"format": "raw, 16-bit big-endian little-endian"}, '"format"', "contradicts itself"),
    ({"encoding": "log2"}, '"encoding"', '"log2"'),
    ({"min_elevation_m": 300.0}, '"min_elevation_m"', "300.0"),
    ({"max_elevation_m": None}, '"max_elevation_m"', "missing"),
    ({"cell_size": {"ft": 3}}, '"cell_size"', '{"ft": 3}'),
    ({"cell_size": {"m": -1}}, '"cell_size"', '{"m": -1}'),
    ({"cell_size": {"deg": 0.001}}, '"bounds_deg"', "missing"),
    ({"cell_size": {"deg": 0.001}, "bounds_deg": {"north": 10, "south": 20}}, '"bounds_deg"', '"north": 10'),
    ({"height": 2.5}, '"height"', "2.5"),
    ({"file": 7}, '"file"', "7"),
])
def test_json_contradictions_name_the_sidecar_key_and_value(tmp_path, meta, key, value):
    p, _ = dem(tmp_path, **meta)
    err = raises(p)
    assert err.path == str(p.with_suffix(".json"))
    assert key in err.reason and value in err.reason, err.reason
    assert "m.r16" in str(err)  # the fix says which file it was read for


def test_json_size_mismatch_wording(tmp_path):
    p, _ = dem(tmp_path, width=4)
    assert raises(p).reason == ('"width" 4 × "height" 3 × 2 bytes = 24 bytes by "format" = "raw, unsigned 16-bit '
                                'little-endian, row-major, no header", but m.r16 has 30 bytes')


def test_json_that_is_not_json_is_an_error(tmp_path):
    p, _ = dem(tmp_path)
    p.with_suffix(".json").write_text("{width: 5")
    err = raises(p)
    assert err.path.endswith("m.json") and "not valid JSON" in err.reason


# ---------------------------------------------------------------------------
# ENVI headers
# ---------------------------------------------------------------------------

def test_envi_int16_big_endian_after_a_header(tmp_path):
    v = np.array([[-12, 0, 300], [4000, -400, 7]], dtype=">i2")
    p = tmp_path / "e.r16"
    p.write_bytes(b"JUNKHDR" + v.tobytes())
    envi(tmp_path / "e.hdr", samples=3, lines=2, bands=1, header_offset=7, data_type=2, byte_order=1,
         interleave="bsq")
    hm = load_heightmap(p, height_scale=2.0)
    np.testing.assert_array_equal(hm.heights, 2.0 * v.astype(np.float32))
    assert hm.format == "raw16" and hm.cell_xy_m == (1.0, 1.0)
    assert hm.notes == ["read e.hdr (ENVI): 3 × 2 int16 samples, big-endian, 7-byte header"]


def test_envi_float32_no_data_and_nan(tmp_path):
    v = np.array([[1.5, -9999, 2.5], [3.5, np.nan, 4.5], [5.5, 6.5, 7.5]], dtype="<f4")
    p = tmp_path / "f.raw"
    p.write_bytes(v.tobytes())
    envi(tmp_path / "f.raw.hdr", samples=3, lines=3, bands=1, data_type=4, byte_order=0,
         data_ignore_value=-9999)
    hm = load_heightmap(p)
    assert hm.format == "raw32" and np.all(np.isfinite(hm.heights))
    np.testing.assert_array_equal(hm.nodata_mask, np.isnan(v) | (v == -9999))
    np.testing.assert_array_equal(hm.heights[~hm.nodata_mask], v[~hm.nodata_mask])
    assert "read f.raw.hdr (ENVI): 3 × 3 float32 samples, no-data -9999" in hm.notes
    assert "filled 2 no-data samples from their neighbours" in hm.notes
    err = raises(p, nodata="reject")
    assert "2 no-data samples, the first at (row 0, col 1)" in str(err)
    assert str(raises(p, elevation_range_m=(0, 1))).startswith(
        f"{p}: elevation_range_m applies to 8/16-bit codes only; these samples are float32 metres "
        f"(f.raw.hdr says 3 × 3 float32 samples)")


def test_envi_uint16_big_endian_codes(tmp_path):
    v = codes()
    p = tmp_path / "u.r16"
    p.write_bytes(v.astype(">u2").tobytes())
    envi(tmp_path / "u.hdr", samples=5, lines=3, bands=1, data_type=12, byte_order=1)
    np.testing.assert_array_equal(load_heightmap(p).heights, (v / 256).astype(np.float32))
    np.testing.assert_allclose(load_heightmap(p, elevation_range_m=(10, 20)).heights, 10 + v / 65535 * 10, atol=2e-6)
    # an explicit byte order wins (and so reads other values)
    assert not np.array_equal(load_heightmap(p, byte_order="little").heights, load_heightmap(p).heights)


def test_envi_uint8(tmp_path):
    p = tmp_path / "b.r8"
    p.write_bytes(bytes(range(0, 240, 10)))
    envi(tmp_path / "b.hdr", samples=6, lines=4, data_type=1)
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, np.arange(0, 240, 10, dtype=np.float32).reshape(4, 6))


@pytest.mark.parametrize("info,cell,note", [
    ("{UTM, 1.000, 1.000, 500000.0, 4500000.0, 3.0e+001, 2.5e+001, 13, North, WGS-84, units=Meters}",
     (30.0, 25.0), "cells 30 m E-W × 25 m N-S"),
    ("{State Plane, 1, 1, 0, 0, 100, 100, units=Feet}", (30.48, 30.48), "cells 30.48 m (100 ft)"),
    ("{UTM, 1, 1, 500000, 4500000, 30, 30, 13, North, WGS-84}", (30.0, 30.0), "cells 30 m"),
])
def test_envi_map_info_in_metres_and_feet(tmp_path, info, cell, note):
    p = tmp_path / "g.r16"
    p.write_bytes(bytes(2 * 4 * 2))
    envi(tmp_path / "g.hdr", samples=4, lines=2, data_type=12, map_info=info)
    hm = load_heightmap(p)
    assert hm.cell_xy_m == pytest.approx(cell, rel=1e-12)
    assert hm.notes[0].endswith(note)


@pytest.mark.parametrize("units", [", units=Degrees", ""])
def test_envi_map_info_in_degrees(tmp_path, units):
    rows, ref_y, northing, d = 40, 1.5, 46.9, 1 / 1200
    p = tmp_path / "d.r16"
    p.write_bytes(bytes(2 * 30 * rows))
    envi(tmp_path / "d.hdr", samples=30, lines=rows, data_type=2,
         map_info=f"{{Geographic Lat/Lon, 1.0, {ref_y}, 7.0, {northing}, {d}, {d}, WGS-84{units}}}")
    centre = northing - (rows / 2 - (ref_y - 1)) * d
    assert load_heightmap(p).cell_xy_m == pytest.approx(wgs84_cell_m(d, d, centre), rel=1e-12)
    # the caller's cell size wins
    assert load_heightmap(p, cell_size_m=5.0).cell_xy_m == (5.0, 5.0)


@pytest.mark.parametrize("keys,what", [
    ({"data_type": 5}, "data type = 5 (float64) is not supported (1 = uint8, 2 = int16, 4 = float32, 12 = uint16)"),
    ({"data_type": 2, "bands": 3}, "bands = 3: a heightmap has one band"),
    ({"data_type": 2, "byte_order": 2}, "byte order = 2 is not 0 (little-endian) or 1 (big-endian)"),
    ({"data_type": 4}, "data type = 4 (float32) gives 32-bit samples, but the .r16 extension of h.r16 means 16-bit"),
    ({"data_type": 2, "samples": 5}, "samples 5 × lines 2 × 2 bytes = 20 bytes by data type = 2 (int16), "
                                     "but h.r16 has 16 bytes"),
    ({"data_type": 2, "header_offset": 4}, "header offset 4 = 20 bytes"),
    ({"data_type": 2, "data_ignore_value": "none"}, "data ignore value = none is not a number"),
    ({"data_type": 2, "map_info": "{UTM, 1, 1, 0, 0, 30, 30, units=Km}"}, "units=Km is not supported"),
    ({"data_type": 2, "map_info": "{UTM, 1, 1, 0, 0, 30, 30, rotation=15.0}"}, "rotation 15° is not supported"),
    ({"data_type": 2, "map_info": "{UTM, 1, 1, 0, 0, 30, -30}"}, "y size -30 must be finite and > 0"),
    ({"data_type": 2, "map_info": "{UTM, 1, 1, 0}"}, "is not {projection, ref x, ref y"),
    ({"data_type": 2, "map_info": "{Geographic Lat/Lon, 1, 1, 0, 95.0, 1, 1}"}, "centre latitude 94°"),
    ({}, "data type is missing"),
])
def test_envi_problems_name_the_header_key_and_value(tmp_path, keys, what):
    p = tmp_path / "h.r16"
    p.write_bytes(bytes(16))
    envi(tmp_path / "h.hdr", **{"samples": 4, "lines": 2, **keys})
    err = raises(p)
    assert err.path == str(tmp_path / "h.hdr") and what in err.reason, err.reason


def test_a_hdr_that_is_not_envi_is_skipped(tmp_path):
    p = tmp_path / "x.r16"
    p.write_bytes(bytes(2 * 16))
    (tmp_path / "x.hdr").write_text("NCOLS 4\nNROWS 4\nBYTEORDER I\n")
    hm = load_heightmap(p)
    assert (hm.rows, hm.cols) == (4, 4) and hm.notes == []


# ---------------------------------------------------------------------------
# a RAW without metadata that is not square
# ---------------------------------------------------------------------------

def test_non_square_raw_names_the_shapes_that_fit(tmp_path):
    p = tmp_path / "v.r16"
    p.write_bytes(bytes(10614))
    err = raises(p)
    assert err.reason == "5307 16-bit samples (10614 bytes) are not a square: 87 × 61 or 61 × 87 fit"
    assert err.fix == "give the width: 87 or 61"
    assert (err.field, err.choices) == ("width", (87, 61))
    assert (load_heightmap(p, width=87).cols, load_heightmap(p, width=61).cols) == (87, 61)


def test_non_square_raw_offers_at_most_six_shapes_most_square_first(tmp_path):
    p = tmp_path / "w.raw"
    p.write_bytes(bytes(44000))  # 5 pairs fit (220 × 200 .. 400 × 110; 440 × 100, 4000 × 11 are too narrow)
    err = raises(p)
    assert err.reason == ("44000 8-bit samples (44000 bytes) are not a square: "
                          "220 × 200, 200 × 220, 250 × 176, 176 × 250, 275 × 160 or 160 × 275 fit")
    assert err.choices == (220, 200, 250, 176, 275, 160)
    assert plausible_shapes(44000)[-1] == (160, 275) and (400, 110) not in plausible_shapes(44000)[:6]


def test_plausible_shapes_keep_aspect_four_and_drop_strips():
    assert plausible_shapes(36) == [(6, 6), (9, 4), (4, 9), (12, 3), (3, 12)]
    assert plausible_shapes(18) == [(6, 3), (3, 6)]  # 9 × 2 is 4.5 : 1
    assert plausible_shapes(40010) == []  # 4001 × 10: a strip, not offered
    shapes = plausible_shapes(2 ** 10 * 3 ** 5)
    assert len(shapes) == 6 and all(max(w, h) <= 4 * min(w, h) and w * h == 2 ** 10 * 3 ** 5 for w, h in shapes)


@pytest.mark.parametrize("size,name", [(65537, "p.raw"), (40010, "s.raw")])
def test_no_plausible_shape_keeps_the_nearest_squares(tmp_path, size, name):
    p = tmp_path / name
    p.write_bytes(bytes(size))
    err = raises(p)
    lo = math.isqrt(size)
    assert f"{size} bytes is not a square number of samples (nearest: {lo * lo} = {lo}², " in err.reason
    assert (err.field, err.choices) == (None, ())


def test_other_raw_size_errors_carry_the_option(tmp_path):
    p = tmp_path / "o.r16"
    p.write_bytes(bytes(33))
    err = raises(p)
    assert "odd size for 16-bit RAW" in err.reason and (err.field, err.choices) == ("bits", (8,))
    q = tmp_path / "q.r8"
    q.write_bytes(bytes(48))
    err = raises(q, width=5)
    assert "not a multiple of width=5" in err.reason and "8 × 6, 6 × 8, 12 × 4 or 4 × 12 fit" in err.reason
    assert (err.field, err.choices) == ("width", (8, 6, 12, 4))


# ---------------------------------------------------------------------------
# every shipped DEM imports at its true size with the defaults
# ---------------------------------------------------------------------------

def _check_dem(path: pathlib.Path):
    meta = json.loads(path.with_suffix(".json").read_text())
    hm = load_heightmap(path)
    assert (hm.cols, hm.rows) == (meta["width"], meta["height"])
    lo, hi, tol = meta["min_elevation_m"], meta["max_elevation_m"], meta["max_roundtrip_error_m"]
    assert abs(hm.min_m - lo) <= tol and abs(hm.max_m - hi) <= tol
    cell = meta["cell_size"]
    if "m" in cell:
        assert hm.cell_xy_m == (cell["m"], cell["m"])
    else:
        b = meta["bounds_deg"]
        deg = (cell["deg"], cell["deg"]) if "deg" in cell else (cell["deg_ew"], cell["deg_ns"])
        assert hm.cell_xy_m == pytest.approx(wgs84_cell_m(*deg, (b["north"] + b["south"]) / 2), rel=1e-12)
        assert hm.cell_xy_m == pytest.approx((cell["approx_m_ew"], cell["approx_m_ns"]), rel=5e-3)
    assert hm.notes[0].startswith(f"read {path.stem}.json: {meta['width']} × {meta['height']} samples")


SHIPPED_DEMS = sorted(SHIPPED.glob("*.r16"))


def test_the_shipped_dems_are_there():
    assert {p.stem for p in SHIPPED_DEMS} >= {"maunga_whau_nz", "jacksboro_fault_tn"}


@pytest.mark.parametrize("path", SHIPPED_DEMS, ids=lambda p: p.stem)
def test_shipped_dem_imports_with_defaults(path):
    _check_dem(path)


def test_jacksboro_cells_are_geographic():
    hm = load_heightmap(SHIPPED / "jacksboro_fault_tn.r16")
    assert hm.cell_xy_m == pytest.approx((74.4, 92.7), abs=0.3)


@needs_shared
@pytest.mark.parametrize("name", ["jacksboro_fault_tn", "rocky_mountain_np_co", "maunga_whau_nz"])
def test_shared_dem_imports_with_defaults(name):
    _check_dem(SHARED_DEMS / f"{name}.r16")


def test_file_metadata_tells_the_dialog_what_the_file_sets(tmp_path):
    from rtc_terrain.terrain_model.heightmap_io import file_metadata

    root = pathlib.Path(__file__).resolve().parents[2]
    assert file_metadata(root / "scenes" / "dems" / "maunga_whau_nz.r16") == \
        "read maunga_whau_nz.json: 87 × 61 samples, 94..195 m, cells 10 m"
    (tmp_path / "N46E007.hgt").write_bytes(b"")
    assert file_metadata(tmp_path / "N46E007.hgt") == "SRTM tile N46E007: cell sizes from its latitude"
    (tmp_path / "plain.r16").write_bytes(b"\0" * 8)
    assert file_metadata(tmp_path / "plain.r16") == ""
    assert file_metadata(tmp_path / "missing.r16") == ""
