"""The RenderMan path in one call, for the command line and the sidebar alike.

:func:`export_renderman`: bake Cycles' world for a physical sky (so Aqsis
shows the same sky), write the RSL modules and the RIB
(``rsl_export.export_scene``), and — with ``render`` — compile every
shader with the real ``aqsl`` and render with the real ``aqsis``
(``rsl_export.aqsis``: logs scanned, image moved into place only when the
render is clean).
"""

from __future__ import annotations

import dataclasses
import pathlib
import time

from ..rsl_export import aqsis as _aqsis
from ..rsl_export.export import compile_hint, export_scene
from ..rsl_export.pixel_filter import DEFAULT_PIXEL_FILTER, check_memory
from ..rsl_export.rib_writer import (DEFAULT_SHADING_INTERPOLATION, DEFAULT_SHADING_RATE,
                                     IMAGE_FILE, RIB_FILE)
from ..terrain_model.effects import plan_effects
from ..terrain_model.terrain import load_terrain

__all__ = ["RenderManResult", "export_renderman", "compile_hint"]


@dataclasses.dataclass(frozen=True)
class RenderManResult:
    files: tuple
    """Every exported file, in order."""
    image: pathlib.Path | None
    """The rendered TIFF (with ``render``), else None."""
    render_seconds: float | None
    sky_baked: bool


def _bake_sky(scene, fx):
    try:
        from ..node_groups.world_bake import bake_world_latlong
    except ImportError:          # no bpy: the imager falls back to the sky's mean radiance
        return None
    return bake_world_latlong(scene, fx)


def export_renderman(scene, out_dir, *, overwrite: bool = False, decimate: int | None = None,
                     render: bool = False, noise: str = "baked", bake_sky: bool = True,
                     shading_rate: float = DEFAULT_SHADING_RATE,
                     shading_interpolation: str = DEFAULT_SHADING_INTERPOLATION,
                     noise_resolution: int | None = None, pixel_samples: int | None = None,
                     pixel_filter: str = DEFAULT_PIXEL_FILTER,
                     progress=None) -> RenderManResult:
    """Export ``scene`` for RenderMan into ``out_dir`` and, with ``render``, render it with Aqsis.

    ``noise``: "baked" (Cycles' noise pattern) or "procedural" (``export_scene``);
    ``shading_rate``: the picture's RenderMan ShadingRate (> 0; 0.25 agrees closer with Cycles);
    ``shading_interpolation``: "smooth" or "constant"; ``noise_resolution``: texels of the baked
    noise along the map (None: 4 a pixel); ``pixel_samples``: PixelSamples per axis (None:
    ceil(sqrt(image samples))); ``pixel_filter``: "mitchell" (Aqsis's) or "cycles" (4× finer
    with a box, then Cycles' Blackman-Harris: ``rsl_export.pixel_filter``);
    ``export.MATCHING_CYCLES`` holds the five for matching Cycles' masks (docs/aqsis.md).
    ``progress(text)`` gets one line per step. Raises an ``RTCError`` (ExportError,
    AqsisError) with one clear message; Aqsis is looked for before anything is written.
    """
    say = progress or (lambda text: None)
    out_dir = pathlib.Path(out_dir)
    if render and pixel_filter == "cycles":          # the 4x picture must fit to be filtered
        check_memory(out_dir, (scene.image.width, scene.image.height))
    tools = _aqsis.require_aqsis(out_dir) if render else None
    hm = load_terrain(scene)
    fx = plan_effects(scene, hm)
    sky = None
    if bake_sky and fx.sky is not None:
        t0 = time.monotonic()
        sky = _bake_sky(scene, fx)
        if sky is not None:
            say(f"baked Cycles' sky for the RenderMan background ({time.monotonic() - t0:.1f} s)")
    files = export_scene(scene, out_dir, overwrite=overwrite, heightmap=hm, decimate=decimate,
                         sky_image=sky, noise=noise, shading_rate=shading_rate,
                         shading_interpolation=shading_interpolation,
                         noise_resolution=noise_resolution, pixel_samples=pixel_samples,
                         pixel_filter=pixel_filter)
    for f in files:
        say(f"wrote {f}")
    if not render:
        return RenderManResult(tuple(files), None, None, sky is not None)
    names = [f.name for f in files]
    for n in names:
        if n.endswith(".sl"):
            _aqsis.compile_shader(tools, out_dir / n)
            say(f"compiled {n} with aqsl")
    say(f"rendering {RIB_FILE} with {tools.aqsis}")
    result = _aqsis.render_export(tools, out_dir, RIB_FILE, [IMAGE_FILE],
                                  (scene.image.width, scene.image.height),
                                  pixel_filter=pixel_filter, progress=say)
    image = out_dir / IMAGE_FILE
    say(f"wrote {image} ({result.seconds:.1f} s render)")
    return RenderManResult(tuple(files), image, result.seconds, sky is not None)
