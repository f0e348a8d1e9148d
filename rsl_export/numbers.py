"""Numbers written so that every float32 constant survives the trip to Aqsis.

Aqsis reads a number in RSL source (``aqsl``'s scanner) and in RIB with
``atof`` — decimal to double — and stores it as a 32-bit float. A decimal
string ``s`` therefore round-trips a float32 ``x`` when
``float32(float(s)) == x``. :func:`format_float` writes the shortest such
string (numpy's shortest float32 repr, checked through the double path and
widened to 9 significant digits if the check ever fails), so ``0.09`` stays
``0.09`` and not ``0.0900000036``.
"""

from __future__ import annotations

import numpy as np

_F32 = np.float32

__all__ = ["f32", "format_float", "format_float_array", "format_int", "round_trips"]


def f32(x) -> np.float32:
    """``x`` as a float32 scalar (the precision every back end computes in)."""
    return _F32(x)


def round_trips(text: str, value) -> bool:
    """True if ``text`` read as Aqsis reads it (atof, then float32) gives ``value`` exactly."""
    return bool(_F32(float(text)) == _F32(value))


def format_float(x) -> str:
    """Shortest decimal for the float32 value of ``x`` that reads back bit-exactly.

    Positional notation for 1e-4 ≤ |x| < 1e7, scientific otherwise; no
    trailing ``.0`` (RSL and RIB numbers are all floats); ``-0`` is written
    ``0``. Raises ValueError for NaN or infinity, which neither RSL nor RIB
    can express.

    >>> format_float(0.09), format_float(1.0), format_float(-2.5e-7)
    ('0.09', '1', '-2.5e-07')
    """
    v = _F32(x)
    if not np.isfinite(v):
        raise ValueError(f"{float(x)!r} is not finite: RSL and RIB numbers must be finite")
    if v == 0:
        return "0"
    a = abs(float(v))
    if 1e-4 <= a < 1e7:
        text = np.format_float_positional(v, unique=True, trim="-")
    else:
        text = np.format_float_scientific(v, unique=True, trim="-")
    if not round_trips(text, v):  # double rounding through atof: widen (never seen in practice)
        text = "%.9g" % float(v)
    return text


def format_int(n) -> str:
    """An integer count (octaves, handles, sizes) as a plain decimal."""
    if isinstance(n, float) and not n.is_integer():
        raise ValueError(f"{n!r} is not an integer")
    return str(int(n))


def format_float_array(values) -> list[str]:
    """:func:`format_float` for a 1-D array, fast enough for a 4097-sample row.

    Tries 7, then 8, then 9 significant digits (``%g``), keeping for each
    element the shortest that round-trips float32; 9 always does.
    """
    v = np.asarray(values, dtype=_F32).ravel()
    if not np.all(np.isfinite(v)):
        bad = float(v[~np.isfinite(v)][0])
        raise ValueError(f"{bad!r} is not finite: RIB numbers must be finite")
    d = v.astype(np.float64).tolist()
    out = ["%.7g" % x for x in d]
    parsed = np.array(out, dtype=np.float64).astype(_F32)      # strtod, as Aqsis's atof
    bad = np.nonzero(parsed != v)[0]
    for i in bad.tolist():
        x = d[i]
        s = "%.8g" % x
        if _F32(float(s)) != v[i]:
            s = "%.9g" % x
        out[i] = s
    if "-0" in out:                                            # valid, but reads oddly
        out = ["0" if s == "-0" else s for s in out]
    return out

