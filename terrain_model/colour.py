"""Colour conversion and the four-colour mix of spec §4.1 (float32)."""

from __future__ import annotations

import numpy as np

_F32 = np.float32


def srgb_to_linear(c) -> np.ndarray:
    """sRGB in [0, 1] → scene-linear (IEC 61966-2-1), float64 in, same shape out."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c) -> np.ndarray:
    """Scene-linear → sRGB in [0, 1] (clipped), float64."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def smoothstep(e0, e1, x) -> np.ndarray:
    """float32 smoothstep as Cycles' Map Range computes it, with a hard step for e1 ≤ e0.

    0 for x < e0, 1 for x ≥ e1, (3 − 2t)·(t·t) between (Cycles' order) with t = (x − e0)/(e1 − e0).
    Where e1 ≤ e0 (zero-width band) the result is the hard step x ≥ e0 — never NaN.
    """
    e0 = np.asarray(e0, dtype=_F32)
    e1 = np.asarray(e1, dtype=_F32)
    x = np.asarray(x, dtype=_F32)
    width = (e1 - e0).astype(_F32)
    degenerate = width <= 0
    safe = np.where(degenerate, _F32(1.0), width).astype(_F32)
    t = ((x - e0) / safe).astype(_F32)
    s = ((_F32(3.0) - _F32(2.0) * t) * (t * t)).astype(_F32)
    s = np.where(x < e0, _F32(0.0), np.where(x >= e1, _F32(1.0), s))
    hard = (x >= e0).astype(_F32)
    return np.where(degenerate, hard, s).astype(_F32)


def mix(a, b, t) -> np.ndarray:
    """Cycles' Mix (colour, clamp factor on): a + clamp(t, 0, 1)·(b − a), float32.

    a, b: (..., 3); t: (...) broadcast over the channel axis.
    """
    a = np.asarray(a, dtype=_F32)
    b = np.asarray(b, dtype=_F32)
    t = np.clip(np.asarray(t, dtype=_F32), _F32(0.0), _F32(1.0))[..., None]
    return (a + t * (b - a)).astype(_F32)
