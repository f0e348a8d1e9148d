"""Property-based fuzzing of every heightmap loader and the scene loader.

Each input must give either a valid result (finite float32 heights, a
validated scene) or the project's own error with a message — never another
exception, a NaN or a hang. CI runs a reduced count; the documented full run
is ``RTC_FUZZ_EXAMPLES=10000 .venv/bin/python -m pytest tests/terrain_model/test_fuzz.py``.
"""

from __future__ import annotations

import math
import os
import pathlib
import struct
import tempfile
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtc_terrain.terrain_model import scene_io
from rtc_terrain.terrain_model.errors import HeightmapError, RTCError
from rtc_terrain.terrain_model.heightmap_io import load_heightmap

EXAMPLES = int(os.environ.get("RTC_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=2000, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
ROOT = pathlib.Path(__file__).resolve().parents[2]
TMP = pathlib.Path(tempfile.mkdtemp(prefix="rtc-fuzz-"))


def _load(data: bytes, suffix: str, **options):
    path = TMP / f"input{suffix}"
    path.write_bytes(data)
    try:
        hm = load_heightmap(path, **options)
    except HeightmapError as err:
        assert str(path) in str(err) and err.reason
        return None
    assert hm.heights.dtype == np.float32 and hm.heights.ndim == 2
    assert hm.rows >= 2 and hm.cols >= 2
    assert np.all(np.isfinite(hm.heights))
    return hm


@FUZZ
@given(st.binary(max_size=5000), st.sampled_from([".raw", ".r16"]),
       st.sampled_from(["little", "big"]), st.booleans(),
       st.one_of(st.none(), st.integers(min_value=-3, max_value=80)))
def test_fuzz_raw(data, suffix, order, flip, width):
    _load(data, suffix, byte_order=order, flip_ns=flip, width=width)


def _ter_bytes(draw_chunks):
    return b"TERRAGENTERRAIN " + b"".join(draw_chunks)


chunk = st.one_of(
    st.builds(lambda n: b"SIZE" + struct.pack("<hh", n, 0), st.integers(-5, 70)),
    st.builds(lambda n: b"XPTS" + struct.pack("<hh", n, 0), st.integers(-5, 70)),
    st.builds(lambda n: b"YPTS" + struct.pack("<hh", n, 0), st.integers(-5, 70)),
    st.builds(lambda a, b, c: b"SCAL" + struct.pack("<fff", a, b, c),
              st.floats(width=32), st.floats(width=32), st.floats(width=32)),
    st.builds(lambda r: b"CRAD" + struct.pack("<f", r), st.floats(width=32)),
    st.builds(lambda m: b"CRVM" + struct.pack("<I", m), st.integers(0, 2**32 - 1)),
    st.builds(lambda s, b, body: b"ALTW" + struct.pack("<hh", s, b) + body,
              st.integers(-32768, 32767), st.integers(-32768, 32767), st.binary(max_size=9000)),
    st.just(b"EOF "),
    st.binary(max_size=12),
)


@FUZZ
@given(st.lists(chunk, max_size=8))
def test_fuzz_terragen(chunks):
    _load(_ter_bytes(chunks), ".ter")


@FUZZ
@given(st.binary(max_size=64), st.integers(0, 200), st.sampled_from(["fill", "reject"]),
       st.sampled_from([1201]))
def test_fuzz_hgt(prefix, holes, policy, side):
    rng = np.random.default_rng(len(prefix) * 7919 + holes)
    v = rng.integers(-500, 9000, side * side).astype(">i2")
    if holes:
        v[rng.integers(0, v.size, holes)] = -32768
    data = prefix + v.tobytes()[len(prefix):] if prefix else v.tobytes()
    _load(data, ".hgt", nodata=policy)


@FUZZ
@given(st.binary(max_size=3000), st.sampled_from([".png", ".tif", ".exr"]))
def test_fuzz_image_bytes(data, suffix):
    # random bytes, and random bytes behind a valid signature
    signature = {".png": b"\x89PNG\r\n\x1a\n", ".tif": b"II*\x00", ".exr": b"v/1\x01"}[suffix]
    _load(data, suffix)
    _load(signature + data, suffix)


@FUZZ
@given(st.integers(1, 9), st.integers(1, 9), st.sampled_from(["uint8", "uint16", "float"]),
       st.integers(1, 4), st.data())
def test_fuzz_valid_images_with_nasty_values(w, h, fmt, channels, data):
    import OpenImageIO as oiio
    if fmt == "float":
        values = data.draw(st.lists(st.floats(width=32, allow_nan=True, allow_infinity=True),
                                    min_size=w * h * channels, max_size=w * h * channels))
        arr = np.array(values, np.float32).reshape(h, w, channels)
    else:
        top = 255 if fmt == "uint8" else 65535
        values = data.draw(st.lists(st.integers(0, top), min_size=w * h * channels,
                                    max_size=w * h * channels))
        arr = np.array(values, fmt).reshape(h, w, channels)
    path = TMP / ("img.exr" if fmt == "float" else "img.tif")
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(w, h, channels, fmt))
    out.write_image(arr)
    out.close()
    hm = _load(path.read_bytes(), path.suffix)
    if hm is not None and fmt != "float":
        assert hm.heights.shape == (h, w)


# --------------------------------------------------------------------------
# scene files
# --------------------------------------------------------------------------

PRESET = tomllib.loads((ROOT / "scenes" / "default.toml").read_text())

scalar = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                   st.lists(st.integers(-300, 300), max_size=5),
                   st.lists(st.floats(-2, 2), max_size=4),
                   st.dictionaries(st.text(max_size=6), st.integers(), max_size=3))


def _paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


PATHS = sorted(set(_paths(PRESET)), key=str)


def _set(obj, path, value):
    for k in path[:-1]:
        obj = obj[k]
    if value is None:
        if isinstance(obj, dict):
            obj.pop(path[-1], None)
        else:
            obj[path[-1]] = 0
    else:
        obj[path[-1]] = value


def _copy(obj):
    return tomllib.loads(__import__("rtc_terrain.terrain_model.toml_writer",
                                    fromlist=["dumps"]).dumps(obj))


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(PATHS), scalar), min_size=1, max_size=4))
def test_fuzz_scene_structure(mutations):
    data = _copy(PRESET)
    for path, value in mutations:
        try:
            _set(data, path, value)
        except (KeyError, IndexError, TypeError):
            pass
    try:
        scene = scene_io.scene_from_dict(data, "fuzz.toml")
    except RTCError as err:
        assert "fuzz.toml" in str(err)
        return
    # what loads is valid and survives a save/load round trip
    text = scene_io.dumps_scene(scene)
    again = scene_io.loads_scene(text)
    assert again == scene


@FUZZ
@given(st.text(max_size=400))
def test_fuzz_scene_text(text):
    try:
        scene_io.loads_scene(text, "fuzz.toml")
    except RTCError as err:
        assert "fuzz.toml" in str(err)
