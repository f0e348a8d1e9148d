"""Layer names → valid, unique RSL identifiers.

A layer may be called anything ("Snow", "2nd rock", "Moss and mud",
"Schnee über 2000 m", "surface", two layers both called "Rock"). The shader
modules name their per-layer functions and parameters after the layer
(``rtc_colour_<id>``, ``Ka_<id>``), so each layer needs an identifier that

* matches ``[A-Za-z_][A-Za-z0-9_]*`` (aqsl's scanner),
* is not an RSL keyword, a shader global variable or a built-in function
  name (Aqsis resolves those before user names),
* is unique among the scene's layers.

Rules (deterministic, so re-exporting gives the same names): accents are
stripped (NFKD, "über" → "uber"), other characters become ``_``, runs of
``_`` collapse, leading/trailing ``_`` go; an empty result becomes
``layer<index>``, a leading digit gets the prefix ``L``; a reserved word gets
a trailing ``_`` (never produced otherwise, so it cannot collide); the
result is cut to :data:`MAX_LENGTH` characters; a repeat gets ``_2``,
``_3``, … in tree order.
"""

from __future__ import annotations

import re
import unicodedata

__all__ = ["RSL_KEYWORDS", "RSL_GLOBALS", "RSL_BUILTIN_FUNCTIONS", "RESERVED", "MAX_LENGTH",
           "sanitize_identifier", "unique_identifiers", "is_identifier"]

#: Keywords of aqsl's scanner (Aqsis 1.8 ``libs/slcomp/parse/scanner.ll``).
RSL_KEYWORDS = frozenset("""
break continue else float point vector normal string void matrix color for if return while
uniform varying output extern atmosphere surface volume displacement imager attribute option
rendererinfo incident opposite transformation light lightsource illuminate illuminance solar
gather texture environment bump shadow occlusion textureinfo rayinfo
""".split())

#: Shader global variables (RI spec 3.2 §12 and Aqsis extras).
RSL_GLOBALS = frozenset("""
P N Ng I E L Cs Os Ci Oi Cl Ol s t u v du dv dPdu dPdv dPdtime ncomps time dtime alpha PI
""".split())

#: Built-in functions of Aqsis 1.8 (``funcdef.cpp``); a user name must not shadow them.
RSL_BUILTIN_FUNCTIONS = frozenset("""
radians degrees sin asin cos acos tan atan pow exp sqrt log mod abs sign min max clamp floor
ceil round step smoothstep spline Du Dv Deriv random noise xcomp ycomp zcomp length distance
area normalize faceforward reflect refract fresnel transform depth calculatenormal comp setcomp
mix ambient diffuse specular phong trace printf vtransform ntransform ctransform cellnoise
setxcomp setycomp setzcomp ptlined inversesqrt concat format match rotate filterstep
specularbrdf pnoise mtransform determinant translate scale shadername bake occlusion_rt bake3d
texture3d
""".split())

RESERVED = RSL_KEYWORDS | RSL_GLOBALS | RSL_BUILTIN_FUNCTIONS

#: Longest identifier produced (before a ``_N`` suffix).
MAX_LENGTH = 32

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def is_identifier(text: str) -> bool:
    """True if ``text`` is a syntactically valid RSL identifier (keywords included)."""
    return bool(_IDENT.match(text))


def sanitize_identifier(name: str, index: int = 0) -> str:
    """One name → a valid, non-reserved RSL identifier (not yet unique).

    >>> sanitize_identifier("Moss and mud"), sanitize_identifier("2nd rock"), sanitize_identifier("surface")
    ('Moss_and_mud', 'L2nd_rock', 'surface_')
    >>> sanitize_identifier("Schnee über 2000 m"), sanitize_identifier("雪", 3)
    ('Schnee_uber_2000_m', 'layer3')
    """
    text = unicodedata.normalize("NFKD", str(name))
    text = "".join(ch for ch in text if not unicodedata.combining(ch))
    text = text.encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^A-Za-z0-9_]+", "_", text)
    text = re.sub(r"_+", "_", text).strip("_")
    if not text:
        text = f"layer{index}"
    if text[0].isdigit():
        text = "L" + text
    text = text[:MAX_LENGTH].rstrip("_")
    if text in RESERVED:
        text += "_"
    return text


def unique_identifiers(names) -> list[str]:
    """Identifiers for a list of layer names (tree order), unique and valid.

    >>> unique_identifiers(["Rock", "Rock", "Rock_2", "float"])
    ['Rock', 'Rock_3', 'Rock_2', 'float_']
    """
    names = list(names)
    base = [sanitize_identifier(n, i) for i, n in enumerate(names)]
    # A name that is already unique keeps its identifier, so a layer literally
    # called "Rock_2" keeps it even when an earlier duplicate "Rock" needs a suffix.
    taken = set(base)
    seen = set()
    out = []
    for b in base:
        if b not in seen:
            seen.add(b)
            out.append(b)
            continue
        k = 2
        while f"{b}_{k}" in taken:
            k += 1
        new = f"{b}_{k}"
        taken.add(new)
        out.append(new)
    return out
