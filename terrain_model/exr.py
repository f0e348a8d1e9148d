"""A minimal OpenEXR writer and reader (no OpenImageIO needed): float maps for other tools.

Blender's bundled Python may lack OpenImageIO's module (Debian's build does), and the
pip ``bpy`` module has none of its own, so the maps of ``rtc export-maps``
(:mod:`.maps`) are written here: a single-part **scanline** OpenEXR 2.0 file,
**uncompressed**, one or more channels of 32-bit **FLOAT** samples, increasing-y
line order, data window = display window = (0, 0)–(cols−1, rows−1), row 0 the top
of the picture. Every OpenEXR reader (OpenImageIO, Blender, Godot's tinyexr, Unreal,
Photoshop, GIMP, Nuke) reads it. Rows are streamed in blocks of about 64 MiB, so a
16385² map needs no second copy in memory.

Layout (OpenEXR file layout, version 2): magic ``76 2f 31 01``, version ``2``; the
header's attributes (name, type, size, value; sorted by name) ended by a NUL; the
line offset table (one uint64 per scanline, NO_COMPRESSION = one line per chunk);
then per scanline its y (int32), its byte count (int32) and each channel's samples
in channel-name order, all little-endian.

:func:`read_exr` reads back what :func:`write_exr` writes (and any other
uncompressed scanline FLOAT file) — for tests and tools without OpenImageIO.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["write_exr", "read_exr", "read_exr_header", "EXR_MAGIC"]

EXR_MAGIC = b"\x76\x2f\x31\x01"
_VERSION = 2
_FLOAT = 2                       # pixel type: 0 UINT, 1 HALF, 2 FLOAT
_NO_COMPRESSION = 0
_INCREASING_Y = 0
_BLOCK_BYTES = 64 << 20
_MAX_NAME = 31                   # longer attribute or channel names need the long-names flag


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode("ascii") + b"\0" + kind.encode("ascii") + b"\0" + \
        struct.pack("<i", len(value)) + value


def _check_name(name, what) -> str:
    if not isinstance(name, str) or not name or not name.isascii() or "\0" in name \
            or len(name) > _MAX_NAME:
        raise ValueError(f"{what} {name!r} must be 1..{_MAX_NAME} ASCII characters")
    return name


def _header(cols: int, rows: int, channels, attributes) -> bytes:
    chlist = b"".join(name.encode("ascii") + b"\0" + struct.pack("<iB3xii", _FLOAT, 0, 1, 1)
                      for name in channels) + b"\0"
    window = struct.pack("<4i", 0, 0, cols - 1, rows - 1)
    attrs = {
        "channels": ("chlist", chlist),
        "compression": ("compression", bytes([_NO_COMPRESSION])),
        "dataWindow": ("box2i", window),
        "displayWindow": ("box2i", window),
        "lineOrder": ("lineOrder", bytes([_INCREASING_Y])),
        "pixelAspectRatio": ("float", struct.pack("<f", 1.0)),
        "screenWindowCenter": ("v2f", struct.pack("<2f", 0.0, 0.0)),
        "screenWindowWidth": ("float", struct.pack("<f", 1.0)),
    }
    for name, text in (attributes or {}).items():
        _check_name(name, "attribute name")
        if name in attrs:
            raise ValueError(f"attribute {name!r} is one the writer sets itself")
        attrs[name] = ("string", str(text).encode("utf-8"))
    return EXR_MAGIC + struct.pack("<i", _VERSION) + b"".join(
        _attribute(name, *attrs[name]) for name in sorted(attrs)) + b"\0"


def write_exr(path, pixels, channels=("Y",), attributes: dict | None = None) -> None:
    """Write (rows, cols) or (rows, cols, n) pixels (converted to float32; row 0 = the top)
    to ``path`` as an uncompressed scanline OpenEXR with FLOAT channels named
    ``channels`` (one name per channel, e.g. ``("Y",)`` for a grey map, ``("B", "G",
    "R")``; written in sorted name order, each with its own samples). ``attributes``:
    extra string attributes for the header (``{"comments": "..."}``)."""
    px = np.asarray(pixels)
    if px.ndim == 2:
        px = px[:, :, None]
    channels = tuple(channels)
    if px.ndim != 3 or px.shape[2] != len(channels) or not channels:
        raise ValueError(f"expected (rows, cols) or (rows, cols, {len(channels)}) pixels for "
                         f"the channels {channels}, got shape {np.shape(pixels)}")
    if not np.issubdtype(px.dtype, np.floating) and not np.issubdtype(px.dtype, np.integer):
        raise ValueError(f"expected numeric pixels, got {px.dtype}")
    for name in channels:
        _check_name(name, "channel name")
    if len(set(channels)) != len(channels):
        raise ValueError(f"duplicate channel names in {channels}")
    rows, cols, n = px.shape
    if rows < 1 or cols < 1:
        raise ValueError(f"a {cols}×{rows} image has no pixels")
    if cols * n * 4 >= 2 ** 31 - 8 or rows >= 2 ** 31:
        raise ValueError(f"{cols}×{rows}×{n} pixels are too large for one scanline chunk")
    order = sorted(range(n), key=lambda k: channels[k])
    header = _header(cols, rows, [channels[k] for k in order], attributes)
    line = 8 + cols * n * 4
    first = len(header) + 8 * rows
    offsets = first + line * np.arange(rows, dtype=np.uint64)
    step = max(1, _BLOCK_BYTES // line)
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(offsets.astype("<u8").tobytes())
        for r in range(0, rows, step):
            block = px[r:r + step]
            k = block.shape[0]
            buf = np.empty((k, 2 + cols * n), "<f4")
            ints = buf.view("<i4")
            ints[:, 0] = np.arange(r, r + k, dtype=np.int32)
            ints[:, 1] = cols * n * 4
            for j, c in enumerate(order):
                buf[:, 2 + j * cols: 2 + (j + 1) * cols] = block[:, :, c]
            fh.write(buf.tobytes())


def _read_attributes(data: bytes, pos: int):
    attrs = {}
    while True:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode("ascii")
        pos = end + 1
        if not name:
            return attrs, pos
        end = data.index(b"\0", pos)
        kind = data[pos:end].decode("ascii")
        (size,) = struct.unpack_from("<i", data, end + 1)
        start = end + 5
        attrs[name] = (kind, data[start:start + size])
        pos = start + size


def _channels(value: bytes) -> list:
    out, pos = [], 0
    while value[pos:pos + 1] != b"\0":
        end = value.index(b"\0", pos)
        kind, _linear, xs, ys = struct.unpack_from("<iB3xii", value, end + 1)
        out.append((value[pos:end].decode("ascii"), kind, xs, ys))
        pos = end + 1 + 16
    return out


def _parse_header(data: bytes, path):
    """(attributes, offset table position, channels, (x0, y0, cols, rows)) of the OpenEXR
    header at the start of ``data``; ValueError for what :func:`read_exr` does not read."""
    if data[:4] != EXR_MAGIC:
        raise ValueError(f"{path}: not an OpenEXR file")
    (version,) = struct.unpack_from("<i", data, 4)
    if version & 0xFF != _VERSION or version & ~0x4FF:
        raise ValueError(f"{path}: version/flags {version:#x} (only single-part scanline files)")
    attrs, pos = _read_attributes(data, 8)
    if attrs["compression"][1] != bytes([_NO_COMPRESSION]):
        raise ValueError(f"{path}: compressed ({attrs['compression'][1][0]}); only uncompressed")
    chans = _channels(attrs["channels"][1])
    if any(kind != _FLOAT or xs != 1 or ys != 1 for _, kind, xs, ys in chans):
        raise ValueError(f"{path}: only FLOAT channels without subsampling, got {chans}")
    x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"][1])
    return attrs, pos, chans, (x0, y0, x1 - x0 + 1, y1 - y0 + 1)


def read_exr_header(path) -> tuple:
    """``((rows, cols), channels, attributes)`` of a file :func:`read_exr` reads, from its
    header alone (read in growing blocks from 64 KiB); the same ValueErrors."""
    with open(path, "rb") as fh:
        data = fh.read(1 << 16)
        if data[:4] != EXR_MAGIC:
            raise ValueError(f"{path}: not an OpenEXR file")
        while True:
            try:
                _read_attributes(data, 8)
                break
            except (ValueError, IndexError, struct.error):      # the header goes on
                more = fh.read(len(data))
                if not more:
                    raise ValueError(f"{path}: the OpenEXR header is cut short") from None
                data += more
    attrs, _, chans, (_, _, cols, rows) = _parse_header(data, path)
    return (rows, cols), [c[0] for c in chans], attrs


def read_exr(path) -> tuple:
    """``(pixels, channels, attributes)`` of an uncompressed single-part scanline OpenEXR
    with FLOAT channels: float32 (rows, cols, n) with row 0 the top, the channel names
    (sorted, as stored) and ``{name: (type, raw bytes)}`` of the header. Raises
    ``ValueError`` for anything else (compressed, tiled, multi-part, half)."""
    with open(path, "rb") as fh:
        data = fh.read()
    attrs, pos, chans, (x0, y0, cols, rows) = _parse_header(data, path)
    n = len(chans)
    offsets = np.frombuffer(data, "<u8", rows, pos)
    out = np.empty((rows, cols, n), np.float32)
    for i, off in enumerate(offsets):
        y, size = struct.unpack_from("<ii", data, int(off))
        if size != cols * n * 4:
            raise ValueError(f"{path}: scanline {y} holds {size} bytes, expected {cols * n * 4}")
        line = np.frombuffer(data, "<f4", cols * n, int(off) + 8).reshape(n, cols)
        out[y - y0] = line.T
    return out, [c[0] for c in chans], attrs
