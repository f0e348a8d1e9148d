"""Camera, sun, world and render settings of an RTC scene (spec §5), in Blender.

Frames and units: the terrain object's own space is the model's — map centred
on the origin, x east, y north, z up, metres, z = height above the lowest
sample. The camera and the sun are placed in that frame and carried into the
world by the terrain object's matrix (so moving, rotating or scaling the
terrain moves the view with it). Compass angles (camera heading, sun
azimuth) are degrees clockwise from north.

Every datablock made here is named ``"RTC …"`` and tagged ``rtc_generated``;
a rebuild reuses and refills the same datablocks (never ``.001`` copies).

Render choices (:func:`setup_render`), all set explicitly because several
defaults changed between Blender 4.2 and 5.0:

* Cycles on the CPU; resolution and samples from the scene's image section
  (or the caller's override); adaptive sampling exactly when the scene's
  threshold is > 0; denoising with OpenImageDenoise when the scene asks for
  it and the build has it; the scene's seed, not animated.
* Colour: view transform **Standard** (look None, exposure 0, gamma 1, no
  curves, display sRGB). Standard is the plain sRGB transfer function, so an
  8-bit PNG holds exactly the sRGB encoding of the scene-linear result — the
  colours the thesis's RenderMan pipeline wrote and that the numpy reference
  predicts. (AgX/Filmic would tone-map them.) Dither is 0 so the PNG is
  repeatable.
* Light paths: the RTC model is local illumination — Ct·(Ka·ambient + Kd·diffuse)
  — where the ambient term is an emission in the material and the world
  lights nothing. So glossy, transmission, volume and transparent bounces are
  0 and caustics are off — unless an effect needs one: water adds one glossy
  bounce (its reflections); nothing else does (the haze volume is single
  scattering, lit directly). **One diffuse bounce** (``max_bounces`` 1) is kept
  by default: sunlight reflected once off the terrain into its own shadows
  and valleys, the physically based part of what RenderMan's ``ambient()``
  stood in for, at little cost. Pass ``diffuse_bounces=0`` for the thesis's
  strictly local lighting (what the numpy reference computes). No clamping,
  no path guiding, no light-threshold culling: an unbiased estimate.
"""

from __future__ import annotations

import math

import numpy as np

import bpy
from mathutils import Euler, Matrix, Vector

from ..terrain_model.colour import srgb_to_linear
from ..terrain_model.effects import SKY_MEAN_RADIANCE, SkyPlan, sky_background_strength
from ..terrain_model.heightmap import Heightmap, terrain_height_at
from ..terrain_model.terrain import sun_direction
from .datablocks import tag
from .engines import use_engine
from .effects import SKY_MAP_RESOLUTION, add_horizon_haze, add_sky
from .objects import get_or_create_object

#: ``setup_world`` has a parameter named ``sun_direction``.
sun_direction_of = sun_direction

__all__ = ["setup_camera", "setup_sun", "setup_world", "setup_render", "camera_matrix_local",
           "use_denoiser", "denoiser_available", "CAMERA_NAME", "SUN_NAME", "WORLD_NAME", "DIFFUSE_BOUNCES"]

CAMERA_NAME = "RTC Camera"
SUN_NAME = "RTC Sun"
WORLD_NAME = "RTC World"
#: Default diffuse bounces (see the module docstring).
DIFFUSE_BOUNCES = 1
#: Near clip distance, metres (Cycles has no depth buffer, so a small value costs nothing).
CLIP_START_M = 0.01


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def _scene(bpy_scene):
    return bpy_scene if bpy_scene is not None else bpy.context.scene


def _terrain_matrix(terrain_object) -> Matrix:
    return terrain_object.matrix_world.copy() if terrain_object is not None else Matrix.Identity(4)


# ---------------------------------------------------------------------------
# camera
# ---------------------------------------------------------------------------

def camera_matrix_local(camera_spec, heightmap: Heightmap) -> Matrix:
    """Camera-to-terrain matrix: position above the terrain, heading and pitch.

    Position (x_m, y_m, terrain_height_at(x, y) + height_above_terrain_m).
    Blender cameras look down their local −z with +y up; rotating by
    90° + pitch about x makes pitch 0 look north (+y) and −90 straight down,
    then −heading about z turns it clockwise (90 = east).
    """
    x, y = float(camera_spec.x_m), float(camera_spec.y_m)
    z = terrain_height_at(heightmap, x, y) + float(camera_spec.height_above_terrain_m)
    rot = Euler((math.radians(90.0 + camera_spec.pitch_deg), 0.0,
                 math.radians(-camera_spec.heading_deg)), "XYZ").to_matrix().to_4x4()
    return Matrix.Translation((x, y, z)) @ rot


def _far_distance(heightmap: Heightmap, position: Vector) -> float:
    """Largest distance (terrain-local metres) from ``position`` to the terrain's bounding box."""
    ex, ey = heightmap.extent_m
    corners = np.array([[sx * ex / 2, sy * ey / 2, z] for sx in (-1, 1) for sy in (-1, 1)
                        for z in (0.0, heightmap.range_m)])
    return float(np.max(np.linalg.norm(corners - np.asarray(position), axis=1)))


def setup_camera(scene_spec, heightmap: Heightmap, bpy_scene=None, *, terrain_object=None,
                 name: str = CAMERA_NAME):
    """Place the scene's camera (``scene_spec.camera``) and make it the scene camera.

    Parameters
    ----------
    scene_spec : Scene
        Uses ``camera`` (x_m, y_m, height_above_terrain_m, heading_deg,
        pitch_deg, fov_deg = horizontal field of view).
    heightmap : Heightmap
        The terrain the mesh was built from (its heights place the camera).
    bpy_scene : bpy.types.Scene, optional
        Default: the context scene.
    terrain_object : bpy.types.Object, optional
        The terrain; its world matrix carries the camera (identity if None).

    Returns
    -------
    bpy.types.Object
        "RTC Camera": perspective, ``sensor_fit='HORIZONTAL'``, ``angle`` =
        the FOV, clip end beyond the farthest terrain corner.
    """
    bpy_scene = _scene(bpy_scene)
    cam = scene_spec.camera
    obj = get_or_create_object(name, "CAMERA", bpy_scene.collection)
    data = obj.data
    data.type = "PERSP"
    data.lens_unit = "FOV"
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = 36.0
    data.sensor_height = 24.0
    data.angle = math.radians(cam.fov_deg)   # with HORIZONTAL fit: the horizontal angle
    data.shift_x = 0.0
    data.shift_y = 0.0
    data.dof.use_dof = False
    local = camera_matrix_local(cam, heightmap)
    world = _terrain_matrix(terrain_object)
    obj.matrix_world = world @ local
    scale = max(world.to_scale()) if terrain_object is not None else 1.0
    far = _far_distance(heightmap, local.to_translation()) * max(scale, 1e-6)
    data.clip_start = CLIP_START_M
    data.clip_end = max(far * 1.5 + 10.0, 100.0)
    bpy_scene.camera = obj
    return obj


# ---------------------------------------------------------------------------
# sun
# ---------------------------------------------------------------------------

def setup_sun(scene_spec, bpy_scene=None, *, terrain_object=None, heightmap: Heightmap | None = None,
              name: str = SUN_NAME):
    """The sun lamp "RTC Sun": light travels *from* ``sun_direction(azimuth, elevation)``.

    Strength = ``sun.strength`` (W/m², Cycles sun irradiance), colour =
    ``sun.colour`` converted from sRGB to linear, angle = ``sun.angle_deg``
    (angular diameter). The lamp's −z axis points along −sun_direction in the
    terrain's frame; its location (cosmetic for a sun) is on that line,
    outside the map.
    """
    bpy_scene = _scene(bpy_scene)
    s = scene_spec.sun
    obj = get_or_create_object(name, "LIGHT", bpy_scene.collection,
                               new_data=lambda n: bpy.data.lights.new(n, "SUN"))
    light = obj.data
    if light.type != "SUN":
        light.type = "SUN"
        light = obj.data
    light.energy = float(s.strength)
    light.color = tuple(float(c) for c in srgb_to_linear(s.colour))
    light.angle = math.radians(s.angle_deg)
    light.use_shadow = True
    if hasattr(light, "cycles") and hasattr(light.cycles, "cast_shadow"):
        light.cycles.cast_shadow = True
    toward = Vector(tuple(float(v) for v in sun_direction(s.azimuth_deg, s.elevation_deg)))
    rot = (-toward).to_track_quat("-Z", "Y").to_matrix().to_4x4()
    reach = 100.0
    if heightmap is not None:
        ex, ey = heightmap.extent_m
        reach = max(reach, 0.5 * math.hypot(ex, ey) + heightmap.range_m)
    local = Matrix.Translation(toward * reach) @ rot
    obj.matrix_world = _terrain_matrix(terrain_object) @ local
    return obj


# ---------------------------------------------------------------------------
# world
# ---------------------------------------------------------------------------

def setup_world(scene_spec, bpy_scene=None, *, name: str = WORLD_NAME, sun_direction=None,
                reflections: bool = False, haze=None):
    """The world "RTC World".

    Colour sky (``effects.sky.kind == "colour"``, the thesis's set-up):
    background = ambient colour (linear) × strength, visible to camera rays
    only: the material adds the ambient term itself (Ka·ambient·Ct emission
    per layer), so the world must not light the terrain — diffuse,
    transmission and volume-scatter visibility are off and the world is not
    sampled as a light. With ``reflections`` (water) glossy rays see it too.

    Physical sky: ``RTC Sky`` (``effects.add_sky``) feeds the background; its
    sun sits at ``sun_direction`` (world, towards the sun; default: the
    model's sun on an unrotated terrain). The world then lights everything
    (all visibility on, sampled as a light with a 256² importance map) and the
    materials leave out their ambient emission (``build.build_scene``).
    With ``haze`` (a ``HazePlan``) the background below the horizon is the
    haze's radiance (``effects.add_horizon_haze``). The world never has a
    volume (``effects`` explains why).
    """
    bpy_scene = _scene(bpy_scene)
    amb = scene_spec.ambient
    sky_spec = scene_spec.effects.sky
    physical = sky_spec.kind == "physical"
    world = bpy.data.worlds.get(name)
    if world is None:
        world = bpy.data.worlds.new(name)
    tag(world)
    if bpy.app.version < (5, 0, 0) and not world.use_nodes:
        world.use_nodes = True       # always on (and deprecated) from 5.0
    rgb = tuple(float(c) for c in srgb_to_linear(amb.colour))
    tree = world.node_tree
    tree.nodes.clear()
    bg = tree.nodes.new("ShaderNodeBackground")
    bg.name = "RTC Background"
    bg.location = (0.0, 0.0)
    bg.inputs["Color"].default_value = (*rgb, 1.0)
    bg.inputs["Strength"].default_value = float(amb.strength)
    out = tree.nodes.new("ShaderNodeOutputWorld")
    out.name = "RTC World Output"
    out.location = (250.0, 0.0)
    if hasattr(out, "target"):
        out.target = "ALL"
    out.is_active_output = True
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    world.color = tuple(c * float(amb.strength) for c in rgb)   # viewport (Workbench/EEVEE) colour
    sky_node = None
    if physical:
        s = scene_spec.sun
        if sun_direction is None:
            sun_direction = sun_direction_of(s.azimuth_deg, s.elevation_deg)
        strength = sky_background_strength(sky_spec.strength, s.strength, s.elevation_deg)
        sky_node = add_sky(tree, SkyPlan(strength, np.zeros(3)),
                           tuple(float(v) for v in sun_direction), bg)
        world.color = tuple(float(v) * strength for v in SKY_MEAN_RADIANCE[4][1])
    if haze is not None:
        add_horizon_haze(tree, haze, bg, out, sky_node=sky_node if physical else None)
    # Assign first: Cycles' update callbacks of the settings below read context.scene.world.
    bpy_scene.world = world

    vis = getattr(world, "cycles_visibility", None)
    if vis is not None:
        for flag, value in (("camera", True), ("diffuse", physical),
                            ("glossy", physical or bool(reflections)),
                            ("transmission", physical), ("scatter", physical)):
            if hasattr(vis, flag):
                setattr(vis, flag, value)
    wc = getattr(world, "cycles", None)
    if wc is not None and hasattr(wc, "sampling_method"):
        if physical:
            wc.sampling_method = "MANUAL"
            if hasattr(wc, "sample_map_resolution"):
                wc.sample_map_resolution = SKY_MAP_RESOLUTION
        else:
            wc.sampling_method = "NONE"      # never sampled as a light (it lights nothing)
    return world


# ---------------------------------------------------------------------------
# render settings
# ---------------------------------------------------------------------------

def _set(obj, attr, value) -> None:
    """Set ``obj.attr`` when this Blender has it (4.2 – 5.0 differences)."""
    if hasattr(obj, attr):
        setattr(obj, attr, value)


def use_denoiser(cycles, on: bool) -> bool:
    """Cycles' final-render denoiser on (OpenImageDenoise, albedo + normal passes, accurate
    prefilter, CPU) or off; False when asked for but not in this build (then off)."""
    on = bool(on) and denoiser_available(cycles)
    cycles.use_denoising = on
    if on:
        cycles.denoiser = "OPENIMAGEDENOISE"
        _set(cycles, "denoising_input_passes", "RGB_ALBEDO_NORMAL")
        _set(cycles, "denoising_prefilter", "ACCURATE")
        _set(cycles, "denoising_quality", "HIGH")
        _set(cycles, "denoising_use_gpu", False)
    return on


def denoiser_available(cycles, wanted: str = "OPENIMAGEDENOISE") -> bool:
    """Whether this Cycles build has the ``wanted`` denoiser."""
    try:
        items = cycles.bl_rna.properties["denoiser"].enum_items
        if any(i.identifier == wanted for i in items):
            return True
    except (KeyError, AttributeError):
        pass
    try:
        import _cycles

        return bool(getattr(_cycles, "with_openimagedenoise", False))
    except ImportError:
        return False


def setup_render(scene_spec, bpy_scene=None, *, samples: int | None = None,
                 resolution: tuple | None = None, diffuse_bounces: int = DIFFUSE_BOUNCES,
                 glossy_bounces: int = 0, volume_bounces: int = 0) -> list:
    """Cycles settings for the scene (every one explicit; see the module docstring).

    Parameters
    ----------
    scene_spec : Scene
        Uses ``image`` (width, height, samples, seed, denoise, adaptive_threshold).
    samples : int, optional
        Overrides ``image.samples``.
    resolution : (int, int), optional
        (width, height) in pixels; overrides the image section.
    diffuse_bounces : int
        1 by default; 0 for strictly local lighting.
    glossy_bounces, volume_bounces : int
        0 by default; ``build_scene`` asks for a glossy bounce when the scene
        has water. ``max_bounces`` is the largest of the three.

    Returns
    -------
    list of str
        Warnings (e.g. denoising asked for but not available).
    """
    bpy_scene = _scene(bpy_scene)
    im = scene_spec.image
    warnings = []
    width, height = resolution if resolution is not None else (im.width, im.height)
    spp = int(samples if samples is not None else im.samples)
    if width < 1 or height < 1 or spp < 1:
        raise ValueError(f"resolution {width}x{height} and samples {spp} must be ≥ 1")

    r = bpy_scene.render
    r.engine = "CYCLES"
    r.resolution_x = int(width)
    r.resolution_y = int(height)
    r.resolution_percentage = 100
    r.pixel_aspect_x = 1.0
    r.pixel_aspect_y = 1.0
    r.use_border = False
    r.film_transparent = False
    r.use_motion_blur = False
    r.dither_intensity = 0.0
    r.use_persistent_data = False
    r.threads_mode = "AUTO"
    _set(r, "use_compositing", False)
    _set(r, "use_sequencer", False)
    r.use_file_extension = True
    r.use_overwrite = True
    r.use_placeholder = False

    c = bpy_scene.cycles
    c.device = "CPU"
    _set(c, "feature_set", "SUPPORTED")
    _set(c, "shading_system", False)          # SVM, not OSL
    c.samples = spp
    c.use_adaptive_sampling = im.adaptive_threshold > 0
    if im.adaptive_threshold > 0:
        c.adaptive_threshold = float(im.adaptive_threshold)
    c.adaptive_min_samples = 0
    _set(c, "time_limit", 0.0)
    c.seed = int(im.seed)
    c.use_animated_seed = False
    _set(c, "sample_offset", 0)
    if not use_denoiser(c, bool(im.denoise)) and im.denoise:
        warnings.append("image.denoise: OpenImageDenoise is not available in this build; "
                        "rendering without denoising")
    _set(c, "use_preview_denoising", False)

    # light paths: what a diffuse terrain under a sun needs
    db = int(diffuse_bounces)
    gb = int(glossy_bounces)
    vb = int(volume_bounces)
    c.max_bounces = max(db, gb, vb)
    c.diffuse_bounces = db
    c.glossy_bounces = gb
    c.transmission_bounces = 0
    c.volume_bounces = vb
    c.transparent_max_bounces = 0
    _set(c, "min_light_bounces", 0)
    _set(c, "min_transparent_bounces", 0)
    c.caustics_reflective = False
    c.caustics_refractive = False
    c.blur_glossy = 0.0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    _set(c, "use_fast_gi", False)
    _set(c, "ao_bounces", 0)
    _set(c, "ao_bounces_render", 0)
    _set(c, "use_guiding", False)
    _set(c, "use_light_tree", True)
    _set(c, "light_sampling_threshold", 0.0)
    _set(c, "use_layer_samples", "USE")

    # film and pixel filter
    c.film_exposure = 1.0
    c.pixel_filter_type = "BLACKMAN_HARRIS"
    c.filter_width = 1.5
    _set(c, "use_auto_tile", True)
    _set(c, "tile_size", 2048)
    if im.engine == "eevee":                  # the same nodes in EEVEE, its samples = image's
        use_engine(bpy_scene, "eevee", spp)

    # colour management: Standard sRGB (faithful colours)
    vs = bpy_scene.view_settings
    bpy_scene.display_settings.display_device = "sRGB"
    vs.view_transform = "Standard"
    vs.look = "None"
    vs.exposure = 0.0
    vs.gamma = 1.0
    vs.use_curve_mapping = False
    _set(vs, "use_white_balance", False)
    bpy_scene.sequencer_colorspace_settings.name = "sRGB"

    # output: 8-bit sRGB PNG
    fmt = r.image_settings
    _set(fmt, "media_type", "IMAGE")
    fmt.file_format = "PNG"
    fmt.color_mode = "RGB"
    fmt.color_depth = "8"
    fmt.compression = 15
    _set(fmt, "color_management", "FOLLOW_SCENE")
    return warnings
