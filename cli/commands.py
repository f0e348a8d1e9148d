"""The commands of ``rtc``: ``render``, ``export-rsl``, ``preview``, ``export-maps``.

Each is a :class:`Command` (name, help, arguments, the function that runs it);
:data:`COMMANDS` lists them in the order ``rtc --help`` shows. Another
package adds its own by passing a longer list to :func:`.main.main` (``rtc.py``
adds the farm's) — nothing registers itself on import.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
import typing

from .args import (OVERWRITE_FIX, PROG, UsageError, output_file, positive_float, positive_int,
                   resolution)

__all__ = ["Command", "COMMANDS", "RENDER", "EXPORT_RSL", "PREVIEW", "EXPORT_MAPS", "say"]


@dataclasses.dataclass(frozen=True)
class Command:
    """One subcommand: ``run(args) -> exit status`` after ``add_arguments(parser)``.

    ``help`` None leaves it out of ``rtc --help`` (internal commands)."""

    name: str
    run: typing.Callable
    add_arguments: typing.Callable
    help: str | None = None
    description: str | None = None


def say(text: str) -> None:
    """One progress line on stdout: ``rtc: <text>``."""
    print(f"{PROG}: {text}", flush=True)


# ---------------------------------------------------------------------------
# render
# ---------------------------------------------------------------------------

def _render_arguments(p) -> None:
    p.add_argument("scene", metavar="SCENE.toml", help="scene file")
    p.add_argument("--out", required=True, metavar="OUT.png", help="output PNG")
    quality = p.add_mutually_exclusive_group()
    quality.add_argument("--samples", type=positive_int, metavar="N",
                         help="override image.samples")
    quality.add_argument("--max-error", type=positive_float, metavar="E",
                         help="the fewest samples whose RMSE against a converged render "
                              "(8-bit sRGB, 0..1; 1/255 = 0.0039) is at most E, predicted by a "
                              "short probe of this scene; with image.denoise on, a denoised "
                              "setting when the probe predicts it cheaper (adaptive sampling "
                              "off)")
    quality.add_argument("--time-budget", type=positive_float, metavar="SECONDS",
                         help="the most accurate setting (samples, the denoiser with "
                              "image.denoise on) whose render fits in SECONDS, predicted by the "
                              "probe (which runs first and is not counted)")
    quality.add_argument("--quality", choices=("draft", "preview", "final"),
                         help="a named target error: draft 0.04, preview 0.02, final 0.01 "
                              "(as --max-error)")
    p.add_argument("--res", type=resolution, metavar="WxH", help="override image width/height")
    p.add_argument("--engine", choices=("cycles", "eevee", "auto"),
                   help="override image.engine: Cycles, EEVEE (the same node groups; its "
                        "samples are EEVEE's), or auto: with a target (--max-error, "
                        "--time-budget, --quality) the probe measures EEVEE too and takes it "
                        "where it predicts it cheaper or more accurate; without one, Cycles")
    p.add_argument("--octaves", choices=("full", "footprint", "near_far"),
                   help="override image.octaves: every noise octave; footprint: per layer only "
                        "those not finer than a pixel at the nearest terrain (the dropped "
                        "colour octaves keep their mean); near_far: that near the camera and, "
                        "where it is predicted to pay, fewer octaves beyond a split distance "
                        "(those not finer than a pixel there), blended by distance")
    p.add_argument("--save-blend", metavar="FILE", help="also save the built scene as a .blend")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def _choose_quality(args, scene_spec, bpy_scene):
    """``--max-error`` / ``--time-budget`` (else the scene's ``image.max_error`` /
    ``image.time_budget_s``): probe, set the samples, say so; the choice or None."""
    from ..node_groups.probe import choose_samples
    from ..terrain_model.quality_probe import QualityError
    from ..terrain_model.scene import QUALITY_LEVELS

    im = scene_spec.image
    from_cli = args.max_error is not None or args.time_budget is not None
    if getattr(args, "quality", None) is not None:
        error, budget = QUALITY_LEVELS[args.quality], 0.0
        options = (f"--quality {args.quality}", "--time-budget")
        from_cli = True
    elif from_cli:
        error, budget = args.max_error or 0.0, args.time_budget or 0.0
        options = ("--max-error", "--time-budget")
    elif args.samples is None:
        error, budget = im.target()
        options = (f"image.quality {im.quality!r}" if im.quality != "custom"
                   else "image.max_error", "image.time_budget_s")
    else:
        return None
    try:
        choice = choose_samples(bpy_scene, error, budget, error_option=options[0],
                                budget_option=options[1], engine=im.engine)
    except QualityError as err:
        if from_cli:                            # the command line's own options
            raise UsageError(str(err)) from None
        raise                                   # the scene file's: one error line too
    if choice is not None:
        say(f"quality: {choice.describe()}")
    return choice


def run_render(args) -> int:
    """Build SCENE.toml and render it to an 8-bit sRGB PNG (atomic; ``--save-blend`` too)."""
    from ..terrain_model.scene_io import load_scene

    out = output_file(args.out, ".png", "--out", args.overwrite)
    blend = None
    if args.save_blend:
        blend = output_file(args.save_blend, ".blend", "--save-blend", args.overwrite)
        if blend.resolve() == out.resolve():
            raise UsageError("--save-blend and --out name the same file")
    scene_spec = load_scene(args.scene)          # RTCError → one line
    if args.octaves is not None:
        scene_spec.image.octaves = args.octaves
    if args.engine is not None:
        scene_spec.image.engine = args.engine

    from ..node_groups.build import build_scene
    from ..node_groups.render_file import fresh_scene, render_to_file, save_blend
    from .progress import RenderProgress

    bpy_scene = fresh_scene()
    t0 = time.monotonic()
    result = build_scene(scene_spec, bpy_scene, samples=args.samples, resolution=args.res)
    hm = result.heightmap
    r = bpy_scene.render
    say(f"built {scene_spec.name!r}: terrain {hm.cols}×{hm.rows} at {hm.cell_text}, "
        f"{len(result.plan.layers)} layers, {r.resolution_x}×{r.resolution_y} px, "
        + (f"EEVEE, {bpy_scene.eevee.taa_render_samples} samples"
           if bpy_scene.render.engine != "CYCLES" else f"{bpy_scene.cycles.samples} samples")
        + f" ({time.monotonic() - t0:.1f} s)")
    capped = [lp.name for lp in result.plan.layers
              if any(t is not None and t.bias != 0 for t in lp.colour_turbulence)]
    if scene_spec.image.octaves in ("footprint", "near_far"):
        say(f"quality: octaves capped at the pixel footprint; colour octaves dropped (means "
            f"kept) in {len(capped)} of {len(result.plan.layers)} layers"
            + (f" ({', '.join(capped)})" if capped else ""))
    if scene_spec.image.octaves == "near_far":
        from ..terrain_model.quality import octave_split_text

        say("quality: " + octave_split_text(result.plan))
    for w in result.warnings:
        say(f"warning: {w}")
    choice = _choose_quality(args, scene_spec, bpy_scene)
    if blend is not None:
        save_blend(blend, overwrite=args.overwrite, overwrite_fix=OVERWRITE_FIX)
        say(f"saved {blend}")
    progress = RenderProgress()
    t_render = time.monotonic()
    render_to_file(bpy_scene, out, overwrite=args.overwrite, around=progress,
                   on_temp=progress.cleanup_paths.append, overwrite_fix=OVERWRITE_FIX)
    took = time.monotonic() - t_render
    say(f"wrote {out} ({took:.1f} s render)")
    if choice is not None:
        say(f"quality: rendered in {took:.1f} s (predicted {choice.seconds:.1f} s)")
    return 0


RENDER = Command("render", run_render, _render_arguments,
                 help="build a scene file and render it to a PNG",
                 description="Build SCENE.toml and render it with Cycles to an 8-bit sRGB PNG.")


# ---------------------------------------------------------------------------
# export-rsl
# ---------------------------------------------------------------------------

def _export_rsl_arguments(p) -> None:
    from ..rsl_export.noise_bake import NOISE_MODES
    from ..rsl_export.export import MATCHING_CYCLES
    from ..rsl_export.pixel_filter import PIXEL_FILTERS
    from ..rsl_export.rib_writer import SHADING_INTERPOLATIONS

    p.add_argument("scene", metavar="SCENE.toml", help="scene file")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for the RSL modules and terrain.rib (created if missing)")
    p.add_argument("--overwrite", action="store_true",
                   help="write into a non-empty folder, replacing the exported files")
    p.add_argument("--decimate", type=positive_int, default=None, metavar="N",
                   help="keep every N-th heightmap sample in the RIB's patch mesh")
    p.add_argument("--noise", choices=NOISE_MODES, default="baked",
                   help="baked (default): the coarse noise octaves as textures of Cycles' "
                        "noise, so Aqsis shows the Blender picture; procedural: Aqsis's "
                        "noise() only, as the thesis")
    p.add_argument("--shading-rate", type=positive_float, default=None, metavar="R",
                   help="the picture's RenderMan ShadingRate (pixels a micropolygon covers; "
                        "default 1): 0.25 agrees closer with Cycles at about 1.6x the render "
                        "time")
    p.add_argument("--shading-interpolation", choices=SHADING_INTERPOLATIONS, default=None,
                   help="the picture's RenderMan ShadingInterpolation: smooth (default) "
                        "between the shaded micropolygon vertices, or constant: one value a "
                        "micropolygon, the shader's at its centre")
    p.add_argument("--noise-resolution", type=positive_int, default=None, metavar="N",
                   help="texels of the baked noise along the map's longer side (256..4096; "
                        "default 4 a pixel of the image, at most 2048)")
    p.add_argument("--pixel-samples", type=positive_int, default=None, metavar="N",
                   help="the picture's RenderMan PixelSamples, N x N a pixel (1..64; default "
                        "ceil(sqrt(image.samples)))")
    p.add_argument("--pixel-filter", choices=PIXEL_FILTERS, default=None,
                   help="mitchell (default): Aqsis's Mitchell 2x2; cycles: Cycles' "
                        "Blackman-Harris 1.5 px, Aqsis rendering 4x finer with a box and "
                        "--render filtering its *_x4.exr pictures down")
    p.add_argument("--match-cycles", action="store_true",
                   help="the settings at which the layers' edges agree closest with Cycles' "
                        "(" + ", ".join(f"--{k.replace('_', '-')} {v}"
                                        for k, v in MATCHING_CYCLES.items())
                        + "; about 3-7x Aqsis's time); an option given as well wins")
    p.add_argument("--render", action="store_true",
                   help="then compile every shader with aqsl and render terrain.tiff with "
                        "aqsis (Aqsis 1.8: PATH, or RTC_AQSIS=prefix)")


def _quality_options(args) -> dict:
    """shading_rate, shading_interpolation, noise_resolution, pixel_samples, pixel_filter: the
    options given, else ``--match-cycles``'s, else the export's defaults."""
    from ..rsl_export.export import MATCHING_CYCLES
    from ..rsl_export.pixel_filter import DEFAULT_PIXEL_FILTER
    from ..rsl_export.rib_writer import DEFAULT_SHADING_INTERPOLATION, DEFAULT_SHADING_RATE

    chosen = {"shading_rate": DEFAULT_SHADING_RATE,
              "shading_interpolation": DEFAULT_SHADING_INTERPOLATION, "noise_resolution": None,
              "pixel_samples": None, "pixel_filter": DEFAULT_PIXEL_FILTER}
    if args.match_cycles:
        chosen.update(MATCHING_CYCLES)
    for key in chosen:
        if getattr(args, key) is not None:
            chosen[key] = getattr(args, key)
    return chosen


def run_export_rsl(args) -> int:
    """The RSL/RIB export (refuses a non-empty DIR); with ``--render`` every shader is
    compiled with aqsl and the RIB rendered with aqsis."""
    from ..rtc_addon.renderman import compile_hint, export_renderman
    from ..terrain_model.scene_io import load_scene

    options = _quality_options(args)
    result = export_renderman(load_scene(args.scene), args.out, overwrite=args.overwrite,
                              decimate=args.decimate, render=args.render, noise=args.noise,
                              progress=say, **options)
    if result.image is None:
        say(f"compile and render: {compile_hint(result.files)}")
        if options["pixel_filter"] == "cycles":
            say("aqsis then writes *_x4.exr pictures: --render filters them down with "
                "Cycles' pixel filter into terrain.tiff")
    return 0


EXPORT_RSL = Command("export-rsl", run_export_rsl, _export_rsl_arguments,
                     help="export RSL shader modules and a RIB scene for Aqsis",
                     description="Write turbulence.h, colour.h, bump_mapping.h, "
                                 "resolve_function.h, setting.h, terrain_shader.sl, the effect "
                                 "and sky shaders and terrain.rib into DIR (with --render: "
                                 "compile them and render with Aqsis).")


# ---------------------------------------------------------------------------
# preview
# ---------------------------------------------------------------------------

def _preview_arguments(p) -> None:
    p.add_argument("scene", metavar="SCENE.toml", help="scene file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def _safe_name(text: str) -> str:
    from ..terrain_model.maps import safe_name      # the one implementation

    return safe_name(text)


def run_preview(args) -> int:
    """Reference render + per-layer coverage PNGs (bpy-free)."""
    from ..terrain_model import png, preview, reference, terrain
    from ..terrain_model.scene_io import load_scene

    scene = load_scene(args.scene)
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    pts, nrm = reference.grid_points_normals(hm.heights, *hm.cell_xy_m)
    fields = terrain.fields_for(plan, hm)
    images = {"reference.png": preview.reference_render(plan, pts, nrm, terrain.lighting_for(scene),
                                                        fields=fields)}
    sun = terrain.sun_direction(scene.sun.azimuth_deg, scene.sun.elevation_deg)
    cache = preview.CoverageCache(pts, nrm, fields=fields)
    shade = preview.hillshade(nrm, sun)
    for lp in plan.layers[1:]:
        images[f"coverage_{lp.index:02d}_{_safe_name(lp.name)}.png"] = preview.coverage_overlay(
            shade, cache.effective_mask(plan, lp.index))
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    targets = {name: output_file(out / name, ".png", "--out", args.overwrite) for name in images}
    for name, rgb in images.items():
        png.write_png(targets[name], rgb, overwrite=True)
        say(f"wrote {targets[name]}")
    for w in plan.warnings:
        say(f"warning: {w}")
    return 0


PREVIEW = Command("preview", run_preview, _preview_arguments,
                  help="write the numpy reference's top-down render and the coverage preview of "
                       "every layer (no Cycles)",
                  description="Write REFERENCE.png (lit, tree-resolved colour, top-down) and one "
                              "coverage PNG per layer (red = full, orange = crossover band).")



# ---------------------------------------------------------------------------
# export-maps
# ---------------------------------------------------------------------------

def _export_maps_arguments(p) -> None:
    p.add_argument("scene", metavar="SCENE.toml", help="scene file")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for the maps (created if missing)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def run_export_maps(args) -> int:
    """The terrain's maps for other tools (``terrain_model.maps``, bpy-free)."""
    from ..terrain_model.maps import export_maps
    from ..terrain_model.scene_io import load_scene

    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out.absolute()}: is a file, not a folder")
    result = export_maps(load_scene(args.scene), out, overwrite=args.overwrite, progress=say,
                         overwrite_fix=OVERWRITE_FIX)
    for w in result.warnings:
        say(f"warning: {w}")
    say(f"exported {len(result.files)} files into {result.folder} "
        f"({sum(result.seconds.values()):.1f} s)")
    return 0


EXPORT_MAPS = Command("export-maps", run_export_maps, _export_maps_arguments,
                      help="write the terrain's height, analysis and layer-weight maps for other "
                           "tools (no Cycles)",
                      description="Write height.exr (metres), flow.exr, curvature.exr, "
                                  "aspect.exr, exposure.exr (deposition.exr and erosion.json "
                                  "when eroded), weights/<layer>.png (16-bit visible weights, "
                                  "summing to 1) and weights.json into DIR, north-up, at the "
                                  "heightmap's samples.")

#: The commands of the extension's command line, in ``--help`` order.
COMMANDS = (RENDER, EXPORT_RSL, PREVIEW, EXPORT_MAPS)
