"""A minimal baseline TIFF writer (no OpenImageIO needed): textures for Aqsis and Cycles.

Blender builds without OpenImageIO's Python module (e.g. Debian's) must still
export and build: the baked-noise and sky textures of the RenderMan export and
the height texture of a displaced terrain are written here as little-endian,
uncompressed, one-strip TIFFs — 1 (grey) or 3 (RGB) channels of 8- or 16-bit unsigned
or 32-bit float samples — which libtiff (Aqsis's ``MakeTexture``) and
OpenImageIO (Cycles' image loader) read. Pixels are streamed in row blocks, so
a 16385² float map needs no second copy in memory.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["write_tiff"]

_SHORT, _LONG = 3, 4
_BLOCK_BYTES = 64 << 20


def write_tiff(path, pixels, offset: float | None = None) -> None:
    """Write (rows, cols) or (rows, cols, 1 | 3) ``uint8``, ``uint16`` or ``float32`` pixels (row 0 =
    the top) to ``path``; ``offset`` (float32 only) is subtracted from every sample on the
    way, block by block (no full-size temporary)."""
    px = np.asarray(pixels)
    if px.ndim == 2:
        px = px[:, :, None]
    if px.ndim != 3 or px.shape[2] not in (1, 3):
        raise ValueError(f"expected (rows, cols), (rows, cols, 1) or (rows, cols, 3) pixels, "
                         f"got shape {np.shape(pixels)}")
    if px.dtype in (np.uint8, np.uint16):
        sample_format = 1
    elif px.dtype == np.float32:
        sample_format = 3
    else:
        raise ValueError(f"expected uint8, uint16 or float32 pixels, got {px.dtype}")
    if offset is not None and px.dtype != np.float32:
        raise ValueError("an offset is only for float32 pixels")
    rows, cols, channels = px.shape
    nbytes = rows * cols * channels * px.dtype.itemsize
    if nbytes >= 2 ** 32 - 4096:
        raise ValueError(f"{cols}×{rows}×{channels} pixels ({nbytes / 2**30:.1f} GiB) exceed a "
                         "baseline TIFF's 4 GiB")
    bits = px.dtype.itemsize * 8
    bits_offset = 8                                 # BitsPerSample values (3 channels), then the data
    data_offset = bits_offset + 6 + (6 - (bits_offset + 6) % 2) % 2
    ifd_offset = data_offset + nbytes
    ifd_offset += ifd_offset % 2
    bits_entry = (258, _SHORT, 3, bits_offset) if channels == 3 else (258, _SHORT, 1, bits)
    entries = [(256, _LONG, 1, cols), (257, _LONG, 1, rows), bits_entry,
               (259, _SHORT, 1, 1), (262, _SHORT, 1, 2 if channels == 3 else 1),
               (273, _LONG, 1, data_offset), (277, _SHORT, 1, channels), (278, _LONG, 1, rows),
               (279, _LONG, 1, nbytes), (284, _SHORT, 1, 1), (339, _SHORT, 1, sample_format)]
    little = px.dtype.newbyteorder("<")
    step = max(1, _BLOCK_BYTES // max(1, cols * channels * px.dtype.itemsize))
    with open(path, "wb") as fh:
        fh.write(b"II" + struct.pack("<HI", 42, ifd_offset))
        fh.write(struct.pack("<3H", bits, bits, bits))
        fh.write(b"\0" * (data_offset - fh.tell()))
        for r in range(0, rows, step):
            block = np.ascontiguousarray(px[r:r + step], dtype=little)
            if offset is not None:
                block = block - np.float32(offset)
            fh.write(block.astype(little, copy=False).tobytes())
        fh.write(b"\0" * (ifd_offset - fh.tell()))
        fh.write(struct.pack("<H", len(entries)))
        for tag, kind, count, value in entries:
            packed = struct.pack("<H", value) + b"\0\0" if kind == _SHORT and count == 1 \
                else struct.pack("<I", value)
            fh.write(struct.pack("<HHI", tag, kind, count) + packed)
        fh.write(struct.pack("<I", 0))
