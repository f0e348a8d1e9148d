"""True cell geometry from the file: SRTM tile names and GeoTIFF tags → (east-west,
north-south) metres; ``cell_size_m`` / ``cell_size_y_m`` overrides; GDAL_NODATA.

The expected spacings come from the WGS84 formulas written out here (not from
the code under test): N·cos φ·Δλ east-west and M·Δφ north-south.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from rtc_terrain.terrain_model.errors import HeightmapError
from rtc_terrain.terrain_model.heightmap_io import load_heightmap

tifffile = pytest.importorskip("tifffile")

A = 6378137.0
F = 1 / 298.257223563


def wgs84_cell_m(dlon_deg, dlat_deg, lat_deg):
    """(east-west, north-south) metres of a dlon × dlat degree cell at lat_deg."""
    e2 = F * (2 - F)
    phi = math.radians(lat_deg)
    w = 1 - e2 * math.sin(phi) ** 2
    n = A / math.sqrt(w)
    m = A * (1 - e2) / w ** 1.5
    return n * math.cos(phi) * math.radians(dlon_deg), m * math.radians(dlat_deg)


# ---------------------------------------------------------------------------
# SRTM .hgt
# ---------------------------------------------------------------------------

def hgt(tmp_path, name, side=1201):
    p = tmp_path / name
    with open(p, "wb") as fh:
        fh.truncate(2 * side * side)  # all zeros (sparse)
    return p


def test_hgt_n46e007_true_spacing(tmp_path):
    hm = load_heightmap(hgt(tmp_path, "N46E007.hgt"))
    x, y = wgs84_cell_m(3 / 3600, 3 / 3600, 46.5)
    assert hm.cell_xy_m == pytest.approx((x, y), abs=1e-6)
    assert hm.cell_xy_m == pytest.approx((64.0, 92.6), abs=0.1)
    assert hm.cell_size_y_m == pytest.approx(y, abs=1e-6)
    assert hm.extent_m == pytest.approx((1200 * x, 1200 * y))
    assert ("SRTM 1201² tile N46E007: cells 64.0 m east-west × 92.6 m north-south "
            "(3″ at 46.5° N, WGS84)") in hm.notes


def test_hgt_south_tile_lower_case_with_suffix(tmp_path):
    hm = load_heightmap(hgt(tmp_path, "s12w077.SRTMGL1.hgt"))
    x, y = wgs84_cell_m(3 / 3600, 3 / 3600, -11.5)
    assert hm.cell_xy_m == pytest.approx((x, y), abs=1e-6)
    assert any("tile S12W077" in n and "11.5° S" in n for n in hm.notes)


def test_hgt_3601_is_one_arc_second(tmp_path):
    hm = load_heightmap(hgt(tmp_path, "N46E007.hgt", 3601))
    x, y = wgs84_cell_m(1 / 3600, 1 / 3600, 46.5)
    assert hm.cell_xy_m == pytest.approx((x, y), abs=1e-6)
    assert any(n.startswith("SRTM 3601² tile N46E007") and "1″ at 46.5° N" in n for n in hm.notes)


def test_hgt_equator(tmp_path):
    hm = load_heightmap(hgt(tmp_path, "N00E010.hgt"))
    assert hm.cell_xy_m == pytest.approx(wgs84_cell_m(3 / 3600, 3 / 3600, 0.5), abs=1e-6)
    assert hm.cell_xy_m == pytest.approx((92.8, 92.1), abs=0.1)


@pytest.mark.parametrize("name, side, cell", [("tile.hgt", 1201, 90.0), ("dem_3601.hgt", 3601, 30.0),
                                              ("N95E007.hgt", 1201, 90.0), ("N46E007x.hgt", 1201, 90.0)])
def test_hgt_without_latitude_keeps_square_approximation(tmp_path, name, side, cell):
    hm = load_heightmap(hgt(tmp_path, name, side))
    assert hm.cell_size_m == cell and hm.cell_size_y_m is None
    (note,) = hm.notes
    assert name in note and "approximate" in note and "N46E007.hgt" in note and "cell_size_m" in note


def test_cell_size_overrides_on_hgt(tmp_path):
    p = hgt(tmp_path, "N46E007.hgt")
    square = load_heightmap(p, cell_size_m=30.0)
    assert square.cell_xy_m == (30.0, 30.0) and square.cell_size_y_m is None
    pair = load_heightmap(p, cell_size_m=20.0, cell_size_y_m=25.0)
    assert pair.cell_xy_m == (20.0, 25.0) and pair.cell_size_y_m == 25.0
    same = load_heightmap(p, cell_size_m=20.0, cell_size_y_m=20.0)
    assert same.cell_size_y_m is None


def test_cell_size_y_alone_is_refused(tmp_path):
    p = hgt(tmp_path, "N46E007.hgt")
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p, cell_size_y_m=30.0)
    msg = str(ei.value)
    assert str(p) in msg and "cell_size_y_m=30.0 needs cell_size_m" in msg


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "30"])
def test_cell_size_y_must_be_positive_finite(tmp_path, bad):
    with pytest.raises(HeightmapError, match="cell_size_y_m=.* must be a finite number > 0"):
        load_heightmap(hgt(tmp_path, "N46E007.hgt"), cell_size_m=30.0, cell_size_y_m=bad)


# ---------------------------------------------------------------------------
# GeoTIFF
# ---------------------------------------------------------------------------

def geokeys(keys: dict[int, int]) -> tuple[int, ...]:
    """A GeoKeyDirectoryTag: header (1, 1, 0, n), then (id, 0, 1, value) per key."""
    out = [1, 1, 0, len(keys)]
    for key_id, value in sorted(keys.items()):
        out += [key_id, 0, 1, value]
    return tuple(out)


def geotiff(path, pixels, *, keys=None, scale=(30.0, 30.0), tie=(0.0, 0.0), transform=None,
            nodata=None, **kw):
    """Write ``pixels`` with the geo tags given (None leaves a tag out)."""
    tags = []
    if scale is not None:
        tags.append((33550, 12, 3, (*scale, 0.0), False))
    if tie is not None:
        tags.append((33922, 12, 6, (0.0, 0.0, 0.0, *tie, 0.0), False))
    if transform is not None:
        tags.append((34264, 12, 16, tuple(np.ravel(transform)), False))
    if keys is not None:
        k = geokeys(keys)
        tags.append((34735, 3, len(k), k, False))
    if nodata is not None:
        tags.append((42113, 2, 0, nodata, False))
    tifffile.imwrite(path, pixels, extratags=tags, **kw)
    return path


PROJECTED_M = {1024: 1, 3076: 9001}
RAMP = np.arange(20, dtype=np.int16).reshape(4, 5) * 10


def test_geotiff_projected_metres(tmp_path):
    hm = load_heightmap(geotiff(tmp_path / "p.tif", RAMP, keys=PROJECTED_M))
    np.testing.assert_array_equal(hm.heights, RAMP)
    assert hm.cell_xy_m == (30.0, 30.0) and hm.cell_size_y_m is None
    assert hm.notes == ["GeoTIFF: projected CRS, cells 30 m × 30 m"]
    wide = load_heightmap(geotiff(tmp_path / "w.tiff", RAMP, keys=PROJECTED_M, scale=(10.0, 20.0)))
    assert wide.cell_xy_m == (10.0, 20.0) and wide.cell_size_y_m == 20.0


def test_geotiff_projected_without_unit_assumes_metres(tmp_path):
    hm = load_heightmap(geotiff(tmp_path / "p.tif", RAMP, keys={1024: 1}, scale=(5.0, 5.0)))
    assert hm.cell_xy_m == (5.0, 5.0)
    assert any("metres assumed" in n for n in hm.notes)


@pytest.mark.parametrize("unit, metres, name", [(9002, 0.3048, "feet"), (9003, 1200 / 3937, "US survey feet")])
def test_geotiff_projected_feet(tmp_path, unit, metres, name):
    hm = load_heightmap(geotiff(tmp_path / "f.tif", RAMP, keys={1024: 1, 3076: unit}, scale=(30.0, 10.0)))
    assert hm.cell_xy_m == pytest.approx((30 * metres, 10 * metres), rel=1e-12)
    assert any(f"(30 × 10 {name})" in n for n in hm.notes)


def test_geotiff_geographic_degrees_at_46n(tmp_path):
    d = 1 / 3600
    rows = RAMP.shape[0]
    p = geotiff(tmp_path / "g.tif", RAMP, keys={1024: 2, 2054: 9102}, scale=(d, d), tie=(7.0, 46.0 + rows / 2 * d))
    hm = load_heightmap(p)
    x, y = wgs84_cell_m(d, d, 46.0)
    assert hm.cell_xy_m == pytest.approx((x, y), rel=1e-9)
    assert hm.cell_x_m == pytest.approx(hm.cell_y_m * math.cos(math.radians(46.0)), rel=0.01)
    assert any(n.startswith("GeoTIFF: geographic CRS, cells 21.52 m × 30.88 m") and "46° N, WGS84" in n
               for n in hm.notes)
    default_unit = load_heightmap(geotiff(tmp_path / "g2.tif", RAMP, keys={1024: 2}, scale=(d, d),
                                          tie=(7.0, 46.0 + rows / 2 * d)))
    assert default_unit.cell_xy_m == hm.cell_xy_m


def test_geotiff_north_up_transformation_is_accepted(tmp_path):
    m = [[25.0, 0, 0, 500000.0], [0, -25.0, 0, 5100000.0], [0, 0, 0, 0], [0, 0, 0, 1]]
    hm = load_heightmap(geotiff(tmp_path / "t.tif", RAMP, keys=PROJECTED_M, scale=None, tie=None, transform=m))
    assert hm.cell_xy_m == (25.0, 25.0)


@pytest.mark.parametrize("m", [
    [[25.0, 3.0, 0, 0], [3.0, -25.0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]],   # rotated
    [[25.0, 0, 0, 0], [0, 25.0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]],        # south-up (mirrored)
])
def test_geotiff_rotated_transformation_is_refused(tmp_path, m):
    p = geotiff(tmp_path / "r.tif", RAMP, keys=PROJECTED_M, scale=None, tie=None, transform=m)
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    msg = str(ei.value)
    assert str(p) in msg and "ModelTransformationTag (34264)" in msg and "not a north-up grid" in msg


def test_geotiff_nodata_filled(tmp_path):
    px = RAMP.copy()
    px[1, 2] = px[3, 0] = -9999
    hm = load_heightmap(geotiff(tmp_path / "n.tif", px, keys=PROJECTED_M, nodata="-9999"))
    expected = np.zeros(px.shape, bool)
    expected[1, 2] = expected[3, 0] = True
    np.testing.assert_array_equal(hm.nodata_mask, expected)
    assert hm.min_m >= 0.0 and np.all(np.isfinite(hm.heights))
    assert "GeoTIFF: projected CRS, cells 30 m × 30 m; no-data -9999 (2 samples)" in hm.notes
    assert "filled 2 no-data samples from their neighbours" in hm.notes
    flipped = load_heightmap(tmp_path / "n.tif", flip_ns=True)
    np.testing.assert_array_equal(flipped.nodata_mask, expected[::-1])


def test_geotiff_nodata_rejected(tmp_path):
    px = RAMP.copy()
    px[1, 2] = -9999
    p = geotiff(tmp_path / "n.tif", px, keys=PROJECTED_M, nodata="-9999")
    with pytest.raises(HeightmapError, match=r"1 no-data samples, the first at \(row 1, col 2\)"):
        load_heightmap(p, nodata="reject")


@pytest.mark.parametrize("text", ["-3.4028234663852886e+38", "nan"])
def test_geotiff_float_nodata(tmp_path, text):
    px = RAMP.astype(np.float32)
    px[0, 0] = float(text) if text != "nan" else np.nan
    hm = load_heightmap(geotiff(tmp_path / "f.tif", px, keys=PROJECTED_M, nodata=text))
    assert hm.nodata_count == 1 and hm.nodata_mask[0, 0]
    assert any(f"no-data {text} (" in n for n in hm.notes)


def test_geotiff_nodata_out_of_type_range_matches_nothing(tmp_path):
    px = RAMP.astype(np.uint16)
    px[0, 0] = 32768  # what -32768 would wrap to in uint16
    hm = load_heightmap(geotiff(tmp_path / "u.tif", px, keys=PROJECTED_M, nodata="-32768"))
    assert hm.nodata_mask is None and hm.heights[0, 0] == 128.0
    assert any("no-data -32768 (0 samples)" in n for n in hm.notes)


def test_geotiff_nodata_not_a_number(tmp_path):
    p = geotiff(tmp_path / "bad.tif", RAMP, keys=PROJECTED_M, nodata="none")
    with pytest.raises(HeightmapError, match=r"GDAL_NODATA \(tag 42113\) 'none' is not a number"):
        load_heightmap(p)


def test_geotiff_unsupported_unit_names_file_and_code(tmp_path):
    p = geotiff(tmp_path / "link.tif", RAMP, keys={1024: 1, 3076: 9007})
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    msg = str(ei.value)
    assert msg.startswith(f"{p}: ") and "ProjLinearUnitsGeoKey (3076) = 9007" in msg
    # the fix it names works: an explicit cell size skips the file's spacing
    hm = load_heightmap(p, cell_size_m=5.0)
    assert hm.cell_xy_m == (5.0, 5.0)
    assert "GeoTIFF: cells from cell_size_m" in hm.notes


@pytest.mark.parametrize("keys, what", [({1024: 3}, "GTModelTypeGeoKey (1024) = 3"),
                                        ({3076: 9001}, "GTModelTypeGeoKey (1024) is missing"),
                                        ({1024: 2, 2054: 9101}, "GeogAngularUnitsGeoKey (2054) = 9101")])
def test_geotiff_unsupported_model_or_angle(tmp_path, keys, what):
    p = geotiff(tmp_path / "m.tif", RAMP, keys=keys, scale=(0.001, 0.001), tie=(7.0, 46.0))
    with pytest.raises(HeightmapError) as ei:
        load_heightmap(p)
    assert str(ei.value).startswith(f"{p}: ") and what in str(ei.value)


def test_geotiff_geographic_needs_a_tie_point(tmp_path):
    p = geotiff(tmp_path / "g.tif", RAMP, keys={1024: 2}, scale=(0.001, 0.001), tie=None)
    with pytest.raises(HeightmapError, match="needs ModelTiepointTag"):
        load_heightmap(p)


def test_geotiff_explicit_cell_size_overrides(tmp_path):
    p = geotiff(tmp_path / "p.tif", RAMP, keys=PROJECTED_M)
    assert load_heightmap(p, cell_size_m=2.0).cell_xy_m == (2.0, 2.0)
    assert load_heightmap(p, cell_size_m=2.0, cell_size_y_m=3.0).cell_xy_m == (2.0, 3.0)


def test_plain_tiff_is_one_metre_without_geo_note(tmp_path):
    p = tmp_path / "plain.tif"
    tifffile.imwrite(p, RAMP)
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, RAMP)
    assert hm.cell_xy_m == (1.0, 1.0) and hm.cell_size_y_m is None
    assert hm.nodata_mask is None and not any("GeoTIFF" in n for n in hm.notes)


def test_without_tifffile_the_tags_are_not_read(tmp_path, monkeypatch):
    p = geotiff(tmp_path / "p.tif", RAMP, keys=PROJECTED_M, nodata="0")
    monkeypatch.setitem(sys.modules, "tifffile", None)
    hm = load_heightmap(p)
    np.testing.assert_array_equal(hm.heights, RAMP)
    assert hm.cell_xy_m == (1.0, 1.0) and hm.nodata_mask is None
    assert any("were not read" in n and "pip install tifffile" in n for n in hm.notes)


@pytest.mark.parametrize("kw", [{}, {"compression": "zlib"}, {"compression": "zlib", "predictor": True}])
def test_without_oiio_tifffile_reads_the_pixels(tmp_path, monkeypatch, kw):
    px = RAMP.copy()
    px[2, 2] = -9999
    p = geotiff(tmp_path / "p.tif", np.stack([px, px + 1000], axis=-1), keys=PROJECTED_M, nodata="-9999",
                photometric="minisblack", planarconfig="contig", **kw)
    monkeypatch.setitem(sys.modules, "OpenImageIO", None)
    hm = load_heightmap(p)
    assert hm.cell_xy_m == (30.0, 30.0) and hm.nodata_count == 1 and hm.nodata_mask[2, 2]
    np.testing.assert_array_equal(np.delete(hm.heights.ravel(), 12), np.delete(RAMP.ravel(), 12))
    assert "used the first of 2 channels" in hm.notes


def test_without_oiio_other_compression_is_refused(tmp_path, monkeypatch):
    oiio = pytest.importorskip("OpenImageIO")
    p = str(tmp_path / "lzw.tif")
    spec = oiio.ImageSpec(5, 4, 1, "int16")
    spec.attribute("compression", "lzw")
    out = oiio.ImageOutput.create(p)
    assert out.open(p, spec) and out.write_image(RAMP.reshape(4, 5, 1)), out.geterror()
    out.close()
    monkeypatch.setitem(sys.modules, "OpenImageIO", None)
    with pytest.raises(HeightmapError, match="OpenImageIO is not available.*this one is LZW"):
        load_heightmap(p)
    png = tmp_path / "a.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    with pytest.raises(HeightmapError, match="OpenImageIO is not available"):
        load_heightmap(png)


def test_ter_keeps_non_square_cells_through_save_and_load(tmp_path):
    from rtc_terrain.terrain_model.heightmap import Heightmap
    from rtc_terrain.terrain_model.heightmap_io import load_heightmap, save_heightmap

    hm = Heightmap(np.linspace(0, 50, 6 * 9, dtype=np.float32).reshape(6, 9), 64.0,
                   cell_size_y_m=92.5)
    save_heightmap(hm, tmp_path / "t.ter")
    back = load_heightmap(tmp_path / "t.ter")
    assert back.cell_xy_m == (64.0, 92.5)
    np.testing.assert_allclose(back.heights, hm.heights, atol=0.05)
    assert any("64 m east-west × 92.5 m north-south" in n for n in back.notes)
