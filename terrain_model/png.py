"""A dependency-free 8-bit RGB PNG writer (zlib + struct), written atomically."""

from __future__ import annotations

import pathlib
import struct
import zlib

import numpy as np

from .atomic import write_bytes


def encode_png(rgb: np.ndarray) -> bytes:
    """uint8 (rows, cols, 3) → PNG bytes."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected (rows, cols, 3) uint8, got {rgb.shape}")
    rows, cols, _ = rgb.shape
    raw = np.concatenate([np.zeros((rows, 1), np.uint8), rgb.reshape(rows, cols * 3)], axis=1)

    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", cols, rows, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


def write_png(path, rgb: np.ndarray, overwrite: bool = True) -> pathlib.Path:
    """Write uint8 RGB to ``path`` atomically (:mod:`.atomic`: never half-written)."""
    return write_bytes(path, encode_png(rgb), overwrite=overwrite)
