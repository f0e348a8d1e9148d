"""Export a scene as the thesis's RSL modules and a RIB scene for Aqsis 1.8.

:func:`export_scene` is the entry point for the add-on's button and for the
command line (``rtc.py export-rsl SCENE --out DIR``, ``cli/commands.py``).

The folder receives ``setting.h``, ``turbulence.h``, ``colour.h``,
``bump_mapping.h``, ``resolve_function.h``, ``terrain_shader.sl``, the effect
shaders the scene uses (``rtc_haze.sl`` for haze, ``rtc_water.sl`` for water;
see ``effects.py``) and ``terrain.rib``. They are written into a temporary folder first and moved
into place only when all are complete (``terrain_model.atomic.atomic_folder``), so a failure
leaves nothing half written.
"""

from __future__ import annotations

import dataclasses
import math

import os
import pathlib

import numpy as np

from ..terrain_model.atomic import atomic_folder
from ..terrain_model.effects import plan_effects
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.scene import Scene, validate_scene
from ..terrain_model.terrain import decimate as decimate_heightmap
from ..terrain_model.terrain import load_terrain, plan_for
from ..terrain_model.terrain_fields import compute_fields
from ..terrain_model.tiff import write_tiff
from .displacement import (HEIGHTS_SL, HEIGHTS_TIFF, displaced_terrain, heights_shader,
                           write_heights_tiff)
from .effects import effect_files, render_effect_shaders
from .field_refine import refine_factor, refine_values, refined_grid
from .effects import bake_cloud_texture, cloud_texture_files, cloud_textures, render_cloud_shaders
from .modules import (AOV_LINEAR, MODULE_FILES, aov_mask_names, comment_text,
                      field_texture_files, layer_symbols, shader_parameters)
from .rib_writer import (DEFAULT_SHADING_INTERPOLATION, DEFAULT_SHADING_RATE,
                         PIXEL_SAMPLES_RANGE, RIB_FILE, SHADING_INTERPOLATIONS, write_rib)
from .pixel_filter import DEFAULT_PIXEL_FILTER, PIXEL_FILTERS
from .rsl_writer import ExportError, rtc_version, write_shader_modules
from .texture_filter import presharpen
from .noise_bake import (NOISE_MODES, RESOLUTION_RANGE, bake_resolution, bake_textures,
                         plan_noise_bake, texture_files)
from .world import SKY_FILE, SKY_TEXTURE, SKY_TIFF, sky_imager_sl, write_sky_tiff, write_texture_tiff

__all__ = ["export_scene", "EXPORT_FILES", "ExportError",
           "compile_hint", "aov_names"]

#: Every file an export of a scene without effects writes, in this order (effect shaders
#: come between the modules and the RIB: :func:`export_files`).
EXPORT_FILES = MODULE_FILES + (SKY_FILE, RIB_FILE)


def export_files(fx, sky_image: bool = False, noise_textures: int = 0,
                 displaced: bool = False, fields=()) -> tuple:
    """The files an export writes for the effects plan ``fx``, in order (``sky_image``: a
    picture of the sky was given; ``noise_textures``: how many baked-noise textures;
    ``displaced``: the terrain is a coarse mesh displaced by the heights; ``fields``: the
    analysis fields the layers read, ``plan.fields``)."""
    return MODULE_FILES + (SKY_FILE,) + effect_files(fx) \
        + ((HEIGHTS_SL, HEIGHTS_TIFF) if displaced else ()) + ((SKY_TIFF,) if sky_image else ()) \
        + tuple(texture_files(n)[0] for n in range(noise_textures)) \
        + tuple(field_texture_files(q)[0] for q in fields) + cloud_texture_files(fx) \
        + (RIB_FILE,)

#: Up to this many samples the RIB notes the decimation's RMS height error
#: (``terrain.decimate`` re-interpolates the whole map in float64 to measure it).
_RMS_LIMIT = 2049 * 2049


def compile_hint(files) -> str:
    """The shell line that compiles every exported shader and renders (for a user without
    ``--render``)."""
    files = [pathlib.Path(f) for f in files]
    compiles = " && ".join(f"aqsl {f.name} -o {f.stem}.slx" for f in files if f.suffix == ".sl")
    return f"cd {files[0].parent} && {compiles} && aqsis {RIB_FILE}"


def aov_names(plan) -> list:
    """The AOVs an ``aovs=True`` export displays: every layer's effective mask, the linear colour."""
    return aov_mask_names(layer_symbols(plan)) + [AOV_LINEAR]


def _check_decimate(decimate, out_dir) -> int:
    if decimate is None:
        return 1
    if isinstance(decimate, bool) or not isinstance(decimate, (int, np.integer)) or int(decimate) < 1:
        raise ExportError(out_dir, f"decimate {decimate!r} must be an integer ≥ 1",
                          "use 1 (or leave it out) to keep every sample")
    return int(decimate)


def _as_heightmap(heightmap, scene: Scene) -> Heightmap:
    if heightmap is None:
        return load_terrain(scene)
    if isinstance(heightmap, Heightmap):
        return heightmap
    arr = np.asarray(heightmap)
    return Heightmap(arr, float(scene.terrain.cell_size_m or 1.0), source="array", format="array",
                     cell_size_y_m=scene.terrain.cell_size_y_m)


def _check_folder(out_dir: pathlib.Path, overwrite: bool) -> bool:
    """Refuse a file or a non-empty folder (unless ``overwrite``); True if the folder exists."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ExportError(out_dir, "is a file, not a folder", "choose a folder for the export")
    if out_dir.is_dir():
        try:
            non_empty = any(out_dir.iterdir())
        except OSError as exc:
            raise ExportError(out_dir, f"cannot be read: {exc.strerror or exc}") from None
        if non_empty and not overwrite:
            raise ExportError(out_dir, "the folder is not empty; refusing to write into it",
                              "choose an empty or new folder, or pass overwrite=True "
                              "(--overwrite) to replace the exported files",
                              panel_fix="choose an empty or new folder, or tick Overwrite to "
                                        "replace the exported files")
        return True
    return False


def _write_all(folder: pathlib.Path, scene, heightmap, plan, factor, version, fx,
               sky_image=None, aovs=False, bake=None, displaced=None,
               shading_rate=DEFAULT_SHADING_RATE,
               shading_interpolation=DEFAULT_SHADING_INTERPOLATION, pixel_samples=None,
               pixel_filter=DEFAULT_PIXEL_FILTER) -> None:
    symbols = layer_symbols(plan)
    if displaced is not None:
        write_heights_tiff(folder / HEIGHTS_TIFF, heightmap)
        with open(folder / HEIGHTS_SL, "w", encoding="ascii", newline="\n") as fh:
            fh.write(heights_shader(comment_text(scene.name), version))
    k = refine_factor(plan.field_grid) if plan.fields and plan.field_grid is not None else 1
    if k > 1:                      # k texels a cell: the shader's bilinear is the samples'
        plan = dataclasses.replace(plan, field_grid=refined_grid(plan.field_grid, k))
    write_shader_modules(folder, plan, scene_name=scene.name, version=version, bake=bake)
    for name, values in (compute_fields(heightmap, plan.fields).items() if plan.fields else ()):
        # presharpened: Aqsis's point lookups at the texel centres give the samples back
        write_tiff(folder / field_texture_files(name)[0], presharpen(refine_values(values, k)))
    if bake is not None:
        for n, pixels in bake_textures(bake, heightmap):
            write_texture_tiff(folder / texture_files(n)[0], pixels)
    with open(folder / SKY_FILE, "w", encoding="ascii", newline="\n") as fh:
        fh.write(sky_imager_sl(scene.name, version, clouds=fx.clouds is not None))
    _write_clouds(folder, scene, fx, version)
    for name, text in render_effect_shaders(scene, fx, scene_name=scene.name, version=version,
                                            aov_masks=aov_mask_names(symbols)).items():
        with open(folder / name, "w", encoding="ascii", newline="\n") as fh:
            fh.write(text)
    if sky_image is not None:
        write_sky_tiff(folder / SKY_TIFF, sky_image)
    note = ""
    if factor > 1 and heightmap.rows * heightmap.cols <= _RMS_LIMIT:
        # terrain.decimate keeps the same samples; it also measures what dropping them costs
        small, _ = decimate_heightmap(heightmap, factor)
        note = f"decimation height RMS error {small.decimation.rms_m:.4g} m"
    with open(folder / RIB_FILE, "w", encoding="ascii", newline="\n", buffering=1 << 20) as fh:
        write_rib(fh, scene, heightmap, plan, shader_parameters(plan, symbols), version=version,
                  decimate=factor, decimation_note=note, effects=fx,
                  skymap=SKY_TEXTURE if sky_image is not None else "",
                  aovs=aov_names(plan) if aovs else (),
                  textures=[texture_files(n) for n in range(bake.textures if bake else 0)]
                  + [field_texture_files(q) for q in plan.fields],
                  displaced=displaced, shading_rate=shading_rate,
                  shading_interpolation=shading_interpolation, pixel_samples=pixel_samples,
                  pixel_filter=pixel_filter)


def _write_clouds(folder: pathlib.Path, scene, fx, version) -> None:
    """The clouds' light shader and baked coverage textures (nothing without clouds)."""
    for name, text in render_cloud_shaders(fx, scene_name=scene.name, version=version).items():
        with open(folder / name, "w", encoding="ascii", newline="\n") as fh:
            fh.write(text)
    for tex in cloud_textures(fx, scene.image.width, scene.image.height):
        write_texture_tiff(folder / tex.tiff, bake_cloud_texture(fx.clouds, tex))


def _check_picture_options(out_dir, shading_rate, shading_interpolation, noise_resolution,
                           pixel_samples=None, pixel_filter=DEFAULT_PIXEL_FILTER):
    """One ExportError naming the option (and the panel field) for a bad ShadingRate,
    ShadingInterpolation, noise resolution, PixelSamples or pixel filter."""
    if isinstance(shading_rate, bool) or not (isinstance(shading_rate, (int, float))
                                              and math.isfinite(shading_rate) and shading_rate > 0):
        raise ExportError(out_dir, f"shading rate {shading_rate!r} is not a number > 0",
                          "use --shading-rate 1 (RenderMan's usual) or 0.25 (closer to Cycles)",
                          panel_fix="set Shading Rate to 1, or 0.25 to agree closer with Cycles")
    if shading_interpolation not in SHADING_INTERPOLATIONS:
        raise ExportError(out_dir, f"shading interpolation {shading_interpolation!r} is not one "
                          f"of {', '.join(SHADING_INTERPOLATIONS)}",
                          "use --shading-interpolation smooth or --shading-interpolation constant",
                          panel_fix="choose Smooth or Constant shading interpolation")
    lo, hi = RESOLUTION_RANGE
    if not _whole_in(noise_resolution, lo, hi):
        raise ExportError(out_dir, f"noise resolution {noise_resolution!r} is not a whole "
                          f"number of texels in {lo}..{hi}",
                          f"use --noise-resolution {lo}..{hi} (2048 matches Cycles closer), or "
                          "leave it out for 4 texels a pixel",
                          panel_fix=f"set Noise Texels to 0 (automatic) or {lo}..{hi}")
    lo, hi = PIXEL_SAMPLES_RANGE
    if not _whole_in(pixel_samples, lo, hi):
        raise ExportError(out_dir, f"pixel samples {pixel_samples!r} is not a whole number in "
                          f"{lo}..{hi} (samples along each side of a pixel)",
                          f"use --pixel-samples {lo}..{hi} ({MATCHING_CYCLES['pixel_samples']} "
                          "matches Cycles' masks closer), or leave it out for "
                          "ceil(sqrt(image.samples))",
                          panel_fix=f"set Pixel Samples to 0 (from the image's samples) or "
                                    f"{lo}..{hi}")
    if pixel_filter not in PIXEL_FILTERS:
        raise ExportError(out_dir, f"pixel filter {pixel_filter!r} is not one of "
                          f"{', '.join(PIXEL_FILTERS)}",
                          "use --pixel-filter mitchell (Aqsis's) or --pixel-filter cycles",
                          panel_fix="choose the Mitchell or Cycles pixel filter")


def _whole_in(value, lo: int, hi: int) -> bool:
    """None (the default) or an int (not a bool) in lo..hi."""
    return value is None or (isinstance(value, int) and not isinstance(value, bool)
                             and lo <= value <= hi)


#: The export's settings at which the layers' masks agree closest with Cycles' (``rtc
#: export-rsl --match-cycles``): micropolygons a twentieth of a pixel, the noise baked at
#: 2048 texels, 12×12 samples a pixel (Cycles' masks converge over its many samples) and
#: Cycles' own pixel filter (``pixel_filter``: 4× finer with a box, Blackman-Harris after),
#: for about 3-7x Aqsis's time (docs/aqsis.md "Matching Cycles' masks"; constant
#: interpolation measured no closer once the AOVs are centred).
MATCHING_CYCLES = {"shading_rate": 0.05, "shading_interpolation": "smooth",
                   "noise_resolution": 2048, "pixel_samples": 12, "pixel_filter": "cycles"}


def export_scene(scene: Scene, out_dir, *, overwrite: bool = False, heightmap=None,
                 decimate: int | None = None, sky_image=None,
                 aovs: bool = False, noise: str = "baked",
                 shading_rate: float = DEFAULT_SHADING_RATE,
                 shading_interpolation: str = DEFAULT_SHADING_INTERPOLATION,
                 noise_resolution: int | None = None,
                 pixel_samples: int | None = None,
                 pixel_filter: str = DEFAULT_PIXEL_FILTER) -> list[pathlib.Path]:
    """Write the scene's RSL modules and ``terrain.rib`` into ``out_dir``.

    Parameters
    ----------
    scene : Scene
        The scene (validated here).
    out_dir : str or os.PathLike
        The export folder; created if missing (with its parents).
    overwrite : bool
        Allow writing into a non-empty folder; the export's files are
        replaced, other files are left alone. Without it a non-empty folder
        is refused with an :class:`ExportError` naming it.
    heightmap : Heightmap or 2-D array, optional
        The terrain as the Blender scene uses it (already decimated by the
        scene's ``terrain.decimate``). Default: ``load_terrain(scene)``.
        An array is taken as heights in metres with the scene's cell size.
    decimate : int, optional
        Keep only every n-th sample (and the last) for the RIB's patch mesh;
        the shaders' height range and the camera's ground height still come
        from the full map.
    sky_image : (H, W, 3) array, optional
        Linear RGB of the world in latitude-longitude (``node_groups.world_bake``);
        written as ``rtc_sky.tif``, turned into a texture by the RIB and shown
        behind the terrain by the ``rtc_sky`` imager. Without it the imager
        shows the colour sky, or the physical sky's mean radiance.
    noise : "baked" or "procedural"
        ``baked`` (default): each turbulence's coarse octaves are textures of Cycles'
        own noise on the terrain (``noise_bake``), so Aqsis shows Cycles' pattern;
        ``procedural``: Aqsis's ``noise()`` only, as the thesis (same statistics,
        another pattern).
    aovs : bool
        Also write each layer's effective mask and the linear colour as float OpenEXR
        images next to the image when rendered (:func:`aov_names` + ``.exr``).
    shading_rate : float
        The picture's RenderMan ``ShadingRate`` (pixels a micropolygon covers, > 0): 1 (the
        default) is RenderMan's usual; 0.25 agrees closer with Cycles (docs/aqsis.md) at about
        1.6× Aqsis's time.
    shading_interpolation : "smooth" or "constant"
        The picture's ``ShadingInterpolation``: "smooth" (default) interpolates between the
        shaded micropolygon vertices, "constant" takes one value a micropolygon (the shader's
        at its centre); the layers' masks agree with Cycles' as closely either way from
        ShadingRate 0.1 down (docs/aqsis.md "Matching Cycles' masks").
    noise_resolution : int, optional
        Texels of the baked noise along the map's longer side (256..4096); default
        ``bake_resolution`` (4 a pixel of the image's longer side, 256..2048). Finer bakes
        more of the crossover noise's octaves as Cycles' pattern instead of Aqsis's
        ``noise()``, which shows near the camera.
    pixel_samples : int, optional
        The picture's ``PixelSamples`` along each side of a pixel (1..64); default
        ceil(sqrt(image.samples)). 12 (``MATCHING_CYCLES``) brings the layers' masks nearer
        Cycles' converged ones for about 1.1-1.3× Aqsis's time.
    pixel_filter : "mitchell" or "cycles"
        ``mitchell`` (default): Aqsis's ``"mitchell" 2 2``, the nearest of its filters to
        Cycles'; ``cycles``: the picture and the AOVs rendered 4× finer with a box into
        ``*_x4.exr`` (uncompressed float), which ``pixel_filter.finish`` (``--render``)
        filters with Cycles' Blackman-Harris 1.5 px to the scene's size.

    Returns
    -------
    list of pathlib.Path
        The written files, in :func:`export_files` order (:data:`EXPORT_FILES`
        for a scene without effects).
    """
    out_dir = pathlib.Path(os.fspath(out_dir))
    validate_scene(scene)
    _check_picture_options(out_dir, shading_rate, shading_interpolation, noise_resolution,
                           pixel_samples, pixel_filter)
    factor = _check_decimate(decimate, out_dir)
    _check_folder(out_dir, overwrite)
    hm = _as_heightmap(heightmap, scene)
    if not all(np.isfinite(hm.heights[r:r + 256]).all() for r in range(0, hm.rows, 256)):
        raise ExportError(out_dir, "the heightmap holds non-finite heights",
                          "fill or reject no-data samples when loading it")
    if noise not in NOISE_MODES:
        raise ExportError(out_dir, f"noise {noise!r} is not one of {', '.join(NOISE_MODES)}",
                          "use --noise baked or --noise procedural",
                          panel_fix="choose Baked or Procedural noise")
    plan = plan_for(scene, hm)
    fx = plan_effects(scene, hm)
    texels = noise_resolution or bake_resolution(scene.image.width, scene.image.height)
    bake = plan_noise_bake(plan, hm, texels) if noise == "baked" else None
    if sky_image is not None:
        sky_image = np.asarray(sky_image, dtype=np.float32)
        if sky_image.ndim != 3 or sky_image.shape[2] < 3 or min(sky_image.shape[:2]) < 2 \
                or not np.isfinite(sky_image[..., :3]).all():
            raise ExportError(out_dir, f"the sky picture of shape {sky_image.shape} is not a finite "
                              "(rows, columns, 3) RGB image")
    displaced = displaced_terrain(scene, hm)
    names = export_files(fx, sky_image is not None, bake.textures if bake else 0,
                         displaced is not None, plan.fields)
    version = rtc_version()
    with atomic_folder(out_dir, overwrite, error=ExportError) as tmp:
        try:
            _write_all(tmp, scene, hm, plan, factor, version, fx, sky_image, aovs, bake, displaced,
                       shading_rate, shading_interpolation, pixel_samples, pixel_filter)
        except ValueError as exc:
            raise ExportError(out_dir, str(exc)) from None
        written = sorted(p.name for p in tmp.iterdir())
        if written != sorted(names):           # a writer left out (or added) a file: a bug
            raise ExportError(out_dir, f"the export wrote {written}, expected {sorted(names)}")
    return [out_dir / name for name in names]
