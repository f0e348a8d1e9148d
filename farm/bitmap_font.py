"""A tiny built-in bitmap font (printable ASCII, 5 × 8 px) for labels when no font is found.

Glyphs in the style of the classic 5 × 7 LCD character generator: five
column bytes each, bit 0 the top row, bit 7 a descender row. Characters
outside printable ASCII are drawn as ``?``. numpy in, numpy out.
"""

from __future__ import annotations

import numpy as np

__all__ = ["GLYPH_W", "GLYPH_H", "ADVANCE", "glyph", "text_mask", "text_width"]

GLYPH_W = 5
GLYPH_H = 8
#: Horizontal advance per character (glyph + one blank column).
ADVANCE = GLYPH_W + 1

_COLUMNS = bytes.fromhex(
    "0000000000" "00005f0000" "0007000700" "147f147f14" "242a7f2a12"   # space ! " # $
    "2313086462" "3649562050" "0008070300" "001c224100" "0041221c00"   # % & ' ( )
    "2a1c7f1c2a" "08083e0808" "0080703000" "0808080808" "0000606000"   # * + , - .
    "2010080402" "3e5149453e" "00427f4000" "7249494946" "2141494d33"   # / 0 1 2 3
    "1814127f10" "2745454539" "3c4a494931" "4121110907" "3649494936"   # 4 5 6 7 8
    "464949291e" "0000140000" "0040340000" "0008142241" "1414141414"   # 9 : ; < =
    "0041221408" "0201590906" "3e415d594e" "7c1211127c" "7f49494936"   # > ? @ A B
    "3e41414122" "7f4141413e" "7f49494941" "7f09090901" "3e41415173"   # C D E F G
    "7f0808087f" "00417f4100" "2040413f01" "7f08142241" "7f40404040"   # H I J K L
    "7f021c027f" "7f0408107f" "3e4141413e" "7f09090906" "3e4151215e"   # M N O P Q
    "7f09192946" "2649494932" "03017f0103" "3f4040403f" "1f2040201f"   # R S T U V
    "3f4038403f" "6314081463" "0304780403" "6159494d43" "007f414141"   # W X Y Z [
    "0204081020" "004141417f" "0402010204" "4040404040" "0003070800"   # \ ] ^ _ `
    "2054547840" "7f28444438" "3844444428" "384444287f" "3854545418"   # a b c d e
    "00087e0902" "18a4a49c78" "7f08040478" "00447d4000" "2040403d00"   # f g h i j
    "7f10284400" "00417f4000" "7c04780478" "7c08040478" "3844444438"   # k l m n o
    "fc18242418" "18242418fc" "7c08040408" "4854545424" "04043f4424"   # p q r s t
    "3c4040207c" "1c2040201c" "3c4030403c" "4428102844" "4c9090907c"   # u v w x y
    "4464544c44" "0008364100" "0000770000" "0041360800" "0201020402"   # z { | } ~
)
_FIRST = 0x20
_COUNT = len(_COLUMNS) // GLYPH_W
assert _COUNT == 95


def glyph(ch: str) -> np.ndarray:
    """(GLYPH_H, GLYPH_W) bool mask of one character."""
    code = ord(ch) if len(ch) == 1 else ord("?")
    if not _FIRST <= code < _FIRST + _COUNT:
        code = ord("?")
    cols = _COLUMNS[(code - _FIRST) * GLYPH_W:(code - _FIRST + 1) * GLYPH_W]
    bits = np.array([[(c >> row) & 1 for c in cols] for row in range(GLYPH_H)], dtype=bool)
    return bits


def text_width(text: str, scale: int = 1) -> int:
    """Width in pixels of ``text`` drawn by :func:`text_mask`."""
    return max(len(text) * ADVANCE - 1, 0) * scale


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """(GLYPH_H·scale, text_width) bool mask of one line of text."""
    out = np.zeros((GLYPH_H, max(len(text) * ADVANCE - 1, 1)), dtype=bool)
    for i, ch in enumerate(text):
        out[:, i * ADVANCE:i * ADVANCE + GLYPH_W] = glyph(ch)
    if scale > 1:
        out = np.repeat(np.repeat(out, scale, axis=0), scale, axis=1)
    return out
