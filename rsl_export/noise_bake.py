"""Baked noise: the coarse octaves of every turbulence as textures, so Aqsis shows Cycles' pattern.

Aqsis's ``noise()`` is not Cycles' Perlin noise (and RSL 1 has no integer
arithmetic to rebuild Cycles' hash), so a procedural export gets the right
statistics but another pattern: other rock and snow patches than Cycles.
With ``noise="baked"`` the export splits each turbulence
T = Σᵢ aᵢ·|2·noise((P+o)·fᵢ) − 1| at the first octave k that the texels cannot
sample (fₖ·texel > 1/2, fewer than two texels a cycle): octaves i < k are
evaluated here with the model's bit-exact Cycles noise (``terrain_model.reference``)
on the terrain's surface and stored as textures over the map; octaves i ≥ k
stay procedural (``rtc_turbulence`` from fₖ, aₖ), right in their statistics
only. An octave of two to four texels a cycle comes back from the texture
blurred (about 0.8 of its contrast) but in Cycles' pattern, which is nearer
Cycles than Aqsis's own noise: baking it halves the turbulence's error
(``docs/aqsis.md``, "Matching Cycles' masks").

Surface. The terrain is a height field, so T on it is a function of (x, y):
texel centres are evaluated at z of the uniform bicubic B-spline surface of
the export's patch mesh (the heightmap samples plus the phantom ring), the
surface Aqsis renders. Textures: 16-bit RGB TIFFs ``rtc_noise_<n>.tif``
(three turbulences each), mip-mapped by the RIB's ``MakeTexture`` into
``rtc_noise_<n>.tex``; row 0 is the map's north edge. Each channel holds
(t / scale + :data:`MARGIN`) / (1 + 2·MARGIN), t the texels that
``texture_filter.presharpen`` makes of T_low at the texel centres, so that
Aqsis's filtered lookup gives T_low back there instead of a blur of it (which
lowers every peak of the octaves a texel barely resolves).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..terrain_model.bspline import surface_heights as bspline_heights
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.plan import ScenePlan, TurbulencePlan
from ..terrain_model.reference import turbulence as reference_turbulence
from .texture_filter import presharpen

__all__ = ["NOISE_MODES", "BakedTurbulence", "NoiseBake", "plan_noise_bake", "bspline_heights",
           "bake_resolution", "texture_files", "RESOLUTION_RANGE", "MARGIN", "decode"]

NOISE_MODES = ("baked", "procedural")
#: The texels sample an octave when f · texel ≤ this (Nyquist: two texels a cycle).
RESOLVED = 0.5
#: Room in the 16-bit code for the presharpened texels' overshoot, in units of ``scale``:
#: code/65535 = (t / scale + MARGIN) / (1 + 2·MARGIN); the shader reads
#: scale·((1 + 2·MARGIN)·texture − MARGIN).
MARGIN = 0.5
_F32 = np.float32


@dataclasses.dataclass(frozen=True)
class BakedTurbulence:
    """One turbulence's baked part: octaves < ``split`` are in channel ``channel`` of texture
    ``texture`` (index into :attr:`NoiseBake.textures`) as T_low / ``scale``."""

    layer: int
    slot: int
    split: int
    texture: int
    channel: int
    scale: float
    tp: TurbulencePlan


@dataclasses.dataclass(frozen=True)
class NoiseBake:
    """Which turbulences are baked, into which textures, over which rectangle."""

    entries: dict
    """{(layer index, slot): BakedTurbulence}; slots as ``terrain_model.plan``: 0–2 colour,
    3 bump, 4 crossover."""
    textures: int
    width: int
    height: int
    x0: float
    """West edge of the map (metres); textures span x0 .. x0 + extent_x, y0 .. y0 + extent_y."""
    y0: float
    extent_x: float
    extent_y: float

    def get(self, layer: int, slot: int):
        return self.entries.get((layer, slot))


def texture_files(n: int) -> tuple:
    """(tiff, texture) file names of baked texture ``n``."""
    return f"rtc_noise_{n}.tif", f"rtc_noise_{n}.tex"


#: The texels along the map's longer side a user may ask for (``--noise-resolution``): a
#: 4096² texture of three turbulences is 100 MB as a TIFF, and a scene has up to 10 of them.
RESOLUTION_RANGE = (256, 4096)


def bake_resolution(image_width: int, image_height: int) -> int:
    """Texels along the map's longer side: 4 per pixel of the image's longer side, 256..2048."""
    return int(min(2048, max(256, 4 * max(int(image_width), int(image_height)))))


def _turbulences(plan: ScenePlan):
    for lp in plan.layers:
        for slot, tp in enumerate(lp.colour_turbulence):
            if tp is not None:
                yield lp.index, slot, tp
        if lp.bump is not None:
            yield lp.index, 3, lp.bump.turbulence
        if lp.crossover is not None:
            yield lp.index, 4, lp.crossover


def plan_noise_bake(plan: ScenePlan, heightmap: Heightmap, resolution: int) -> NoiseBake | None:
    """What to bake for ``plan`` on ``heightmap`` at ``resolution`` texels on the longer side;
    None when no turbulence has an octave a texel resolves."""
    ex, ey = (float(v) for v in heightmap.extent_m)
    longest = max(ex, ey)
    if not (longest > 0 and math.isfinite(longest)):
        return None
    texel = longest / max(int(resolution), 2)
    w = max(2, int(round(ex / texel)))
    h = max(2, int(round(ey / texel)))
    texel = max(ex / w, ey / h)
    entries = {}
    n = 0
    for layer, slot, tp in _turbulences(plan):
        f = np.asarray(tp.frequencies, dtype=np.float64)
        resolved = np.nonzero(f * texel > RESOLVED)[0]
        split = int(resolved[0]) if resolved.size else tp.octaves
        if split == 0:
            continue
        scale = float(np.sum(np.abs(np.asarray(tp.amplitudes[:split], dtype=np.float64))))
        if not (scale > 0 and math.isfinite(scale)):
            continue
        entries[(layer, slot)] = BakedTurbulence(layer, slot, split, n // 3, n % 3, scale, tp)
        n += 1
    if not entries:
        return None
    return NoiseBake(entries, (n + 2) // 3, w, h, -ex / 2, -ey / 2, ex, ey)


def bake_textures(bake: NoiseBake, heightmap: Heightmap, *, rows_per_chunk: int = 128):
    """Yield (texture index, (height, width, 3) uint16 array) for every texture of ``bake``:
    the codes of the presharpened T_low / scale (:data:`MARGIN`; :func:`decode` reads them)."""
    xs = bake.x0 + (np.arange(bake.width) + 0.5) * bake.extent_x / bake.width
    ys = (bake.y0 + bake.extent_y) - (np.arange(bake.height) + 0.5) * bake.extent_y / bake.height
    by_texture = {}
    for e in bake.entries.values():
        by_texture.setdefault(e.texture, []).append(e)
    for n in range(bake.textures):
        out = np.zeros((bake.height, bake.width, 3), dtype=np.uint16)
        entries = by_texture.get(n, [])
        values = np.zeros((len(entries), bake.height, bake.width), dtype=_F32)
        for r0 in range(0, bake.height, rows_per_chunk):
            yc = ys[r0:r0 + rows_per_chunk]
            z = bspline_heights(heightmap, xs, yc)
            pts = np.stack(np.broadcast_arrays(xs[None, :], yc[:, None], z), axis=-1).astype(_F32)
            for i, e in enumerate(entries):
                low = dataclasses.replace(e.tp, frequencies=e.tp.frequencies[:e.split],
                                          amplitudes=e.tp.amplitudes[:e.split])
                values[i, r0:r0 + len(yc)] = reference_turbulence(pts, low) / _F32(e.scale)
        for i, e in enumerate(entries):
            code = (presharpen(values[i]) + _F32(MARGIN)) / _F32(1 + 2 * MARGIN)
            out[..., e.channel] = np.round(np.clip(code, 0, 1) * 65535)
        yield n, out


def decode(codes: np.ndarray, scale: float) -> np.ndarray:
    """The texel values (T units) of a channel's 16-bit ``codes``: what Aqsis filters."""
    return (np.asarray(codes, dtype=np.float64) / 65535 * (1 + 2 * MARGIN) - MARGIN) * scale
