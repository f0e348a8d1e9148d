"""A minimal baseline TIFF writer for the export's textures (no OpenImageIO needed).

Blender builds without OpenImageIO's Python module (e.g. Debian's) must still
export: the baked-noise and sky textures are written here as little-endian,
uncompressed, one-strip RGB TIFFs (16-bit unsigned or 32-bit float samples),
which libtiff — and so Aqsis's ``MakeTexture`` — reads.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["write_tiff"]

_SHORT, _LONG = 3, 4


def write_tiff(path, pixels) -> None:
    """Write (rows, cols, 3) ``uint16`` or ``float32`` pixels (row 0 = the top) to ``path``."""
    px = np.ascontiguousarray(pixels)
    if px.ndim != 3 or px.shape[2] != 3:
        raise ValueError(f"expected (rows, cols, 3) pixels, got shape {px.shape}")
    if px.dtype == np.uint16:
        sample_format = 1
    elif px.dtype == np.float32:
        sample_format = 3
    else:
        raise ValueError(f"expected uint16 or float32 pixels, got {px.dtype}")
    rows, cols, _ = px.shape
    data = px.astype(px.dtype.newbyteorder("<"), copy=False).tobytes()
    bits_offset = 8                                 # 3 × SHORT BitsPerSample, then the IFD
    data_offset = bits_offset + 6 + (6 - (bits_offset + 6) % 2) % 2
    ifd_offset = data_offset + len(data)
    ifd_offset += ifd_offset % 2
    entries = [(256, _LONG, 1, cols), (257, _LONG, 1, rows), (258, _SHORT, 3, bits_offset),
               (259, _SHORT, 1, 1), (262, _SHORT, 1, 2), (273, _LONG, 1, data_offset),
               (277, _SHORT, 1, 3), (278, _LONG, 1, rows), (279, _LONG, 1, len(data)),
               (284, _SHORT, 1, 1), (339, _SHORT, 1, sample_format)]
    bits = px.dtype.itemsize * 8
    with open(path, "wb") as fh:
        fh.write(b"II" + struct.pack("<HI", 42, ifd_offset))
        fh.write(struct.pack("<3H", bits, bits, bits))
        fh.write(b"\0" * (data_offset - fh.tell()))
        fh.write(data)
        fh.write(b"\0" * (ifd_offset - fh.tell()))
        fh.write(struct.pack("<H", len(entries)))
        for tag, kind, count, value in entries:
            packed = struct.pack("<H", value) + b"\0\0" if kind == _SHORT and count == 1 \
                else struct.pack("<I", value)
            fh.write(struct.pack("<HHI", tag, kind, count) + packed)
        fh.write(struct.pack("<I", 0))
