"""One RIB frame for shader tests in the real Aqsis: a square bilinear patch filling an
orthographic frame of ``size`` × ``size`` pixels (s = 0 … 1 across it, t = 0 … 1 down it),
ShadingRate 16 (micropolygons of 4 × 4 pixels), PixelSamples 4 × 4 and a 1-px box filter,
Ci to ``ci.exr`` and each float AOV of ``aovs`` to ``<name>.exr`` (float, unquantised)."""

from __future__ import annotations


def patch_rib(surface: str, aovs, size: int, *, interpolation: str = "smooth",
              options: str = "") -> str:
    """``surface``: the RIB's Surface line's arguments (``'"name" "float p" [1]'``);
    ``options``: more lines before the displays (``'  Hider "hidden" "jitter" [0]\\n'``)."""
    displays = "".join(f'  Declare "{n}" "varying float"\n'
                       f'  Display "+{n}.exr" "exr" "{n}" "quantize" [0 0 0 0] '
                       '"string exrpixeltype" ["float"]\n' for n in aovs)
    return f"""FrameBegin 1
  Format {size} {size} 1
  PixelSamples 4 4
  PixelFilter "box" 1 1
  Exposure 1 1
  Quantize "rgba" 0 0 0 0
{options}  ShadingRate 16
  ShadingInterpolation "{interpolation}"
  Display "ci.exr" "exr" "rgb" "quantize" [0 0 0 0] "string exrpixeltype" ["float"]
{displays}  Projection "orthographic"
  ScreenWindow -1 1 -1 1
  WorldBegin
    Translate 0 0 5
    Surface {surface}
    Patch "bilinear" "P" [-1 1 0  1 1 0  -1 -1 0  1 -1 0]
  WorldEnd
FrameEnd
"""
