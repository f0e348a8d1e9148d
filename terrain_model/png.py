"""A dependency-free PNG writer (zlib + struct), written atomically: 8-bit RGB
(:func:`encode_png`) and 16-bit grey (:func:`encode_png_grey16`)."""

from __future__ import annotations

import pathlib
import struct
import zlib

import numpy as np

from .atomic import write_bytes


def _chunk(tag: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + tag + data
            + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))


def _png(cols: int, rows: int, depth: int, colour_type: int, filtered: np.ndarray,
         level: int) -> bytes:
    """A PNG of the filtered scanlines ``filtered`` (rows, 1 + row bytes: each row's filter
    byte first)."""
    header = struct.pack(">IIBBBBB", cols, rows, depth, colour_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(filtered.tobytes(), level)) + _chunk(b"IEND", b""))


def encode_png(rgb: np.ndarray) -> bytes:
    """uint8 (rows, cols, 3) → PNG bytes."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected (rows, cols, 3) uint8, got {rgb.shape}")
    rows, cols, _ = rgb.shape
    raw = np.concatenate([np.zeros((rows, 1), np.uint8), rgb.reshape(rows, cols * 3)], axis=1)
    return _png(cols, rows, 8, 2, raw, 6)


def write_png(path, rgb: np.ndarray, overwrite: bool = True) -> pathlib.Path:
    """Write uint8 RGB to ``path`` atomically (:mod:`.atomic`: never half-written)."""
    return write_bytes(path, encode_png(rgb), overwrite=overwrite)


def encode_png_grey16(grey: np.ndarray, level: int = 6) -> bytes:
    """uint16 (rows, cols) → 16-bit greyscale PNG bytes (row 0 = the top; each row
    "Up"-filtered, which smooth maps compress well with)."""
    grey = np.asarray(grey)
    if grey.ndim != 2 or grey.dtype != np.uint16 or min(grey.shape) < 1:
        raise ValueError(f"expected (rows, cols) uint16, got {grey.shape} {grey.dtype}")
    rows, cols = grey.shape
    raw = np.ascontiguousarray(grey, dtype=">u2").view(np.uint8).reshape(rows, cols * 2)
    up = raw.copy()
    up[1:] -= raw[:-1]                                  # filter 2 (Up), bytes mod 256
    filtered = np.concatenate([np.full((rows, 1), 2, np.uint8), up], axis=1)
    return _png(cols, rows, 16, 0, filtered, level)


def write_png_grey16(path, grey: np.ndarray, overwrite: bool = True) -> pathlib.Path:
    """Write uint16 grey to ``path`` atomically (:mod:`.atomic`: never half-written)."""
    return write_bytes(path, encode_png_grey16(grey), overwrite=overwrite)
