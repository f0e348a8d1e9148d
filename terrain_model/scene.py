"""The whole scene as plain dataclasses (spec §5), with validation.

Coordinates: the map is centred on the origin, x points east, y north, z up,
all in metres; heights (z) are metres above the terrain's lowest sample.
Angles are degrees. Compass directions (camera heading, sun azimuth) are
measured from north, clockwise (90 = east), as in Terragen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .erosion import ErosionParams
from .errors import FieldError, SceneValidationError
from .layers import FIELD_QUANTITIES, HEIGHT_UNITS, LEVEL_UNITS, Layer, NoiseParams, iter_preorder

SCHEMA_VERSION = 1

GENERATOR_KINDS = ("subdivide_displace", "perlin", "ridged_perlin", "multi_perlin",
                   "ridged_multi_perlin", "stratovolcano")
NODATA_POLICIES = ("fill", "reject")
#: How the terrain becomes geometry (``terrain.mesh``): "auto" = the full mesh when it fits in
#: memory, else "adaptive" (a coarse mesh displaced by the heights, diced by Cycles per pixel).
MESH_MODES = ("auto", "full", "adaptive")


@dataclass
class GeneratorSpec:
    """A procedurally generated heightmap (see ``generators.generate``)."""

    kind: str = "ridged_multi_perlin"
    width: int = 257
    height: int = 257
    seed: int = 1
    relief_m: float = 60.0
    """Height of the highest point above the lowest, metres."""
    params: dict = field(default_factory=dict)
    """Generator-specific keywords (feature_size_m, octaves, roughness, ...)."""


@dataclass
class TerrainSpec:
    """Where the heights come from and how they become a mesh."""

    path: str | None = None
    """Heightmap file, relative to the scene file's folder (or absolute)."""
    format: str | None = None
    """Loader format; None = by extension."""
    generator: GeneratorSpec | None = None
    """Used when ``path`` is None."""
    cell_size_m: float | None = None
    """East-west spacing in metres (and north-south unless ``cell_size_y_m``); None = the
    file's own (SRTM and GeoTIFF: from the file's geography; 1 m for RAW)."""
    cell_size_y_m: float | None = None
    """North-south spacing in metres, with ``cell_size_m``; None = square cells."""
    height_scale: float = 1.0
    """Multiplies heights (for RAW the thesis's scaleY: byte 255 → 255·scaleY m)."""
    elevation_range_m: tuple | None = None
    """(lo, hi): map the integer range of a RAW/image linearly to lo..hi metres."""
    raw_width: int | None = None
    """Width of a non-square RAW."""
    byte_order: str | None = None
    """16-bit RAW: "little" or "big"; None = the sidecar's (ENVI .hdr), else little."""
    flip_ns: bool = False
    """Swap north and south while loading (Terragen's RAW orientation)."""
    nodata: str = "fill"
    subdivision_viewport: int = 1
    subdivision_render: int = 2
    decimate: int = 1
    """Keep every n-th sample (1 = all)."""
    erosion: ErosionParams | None = None
    """``[terrain.erosion]``: hydraulic and thermal erosion after loading and decimating
    (``terrain_model.erosion``); None = none."""
    mesh: str = "auto"
    """:data:`MESH_MODES`: "full" = one vertex per sample, Catmull–Clark subdivided;
    "adaptive" = a coarse mesh displaced by a height texture, diced by Cycles at about a
    pixel (memory grows with the picture, not the DEM); "auto" = full when its estimated
    memory fits (``node_groups.memory``), else adaptive."""


@dataclass
class CameraSpec:
    x_m: float = 0.0
    """Position east of the map centre, metres."""
    y_m: float = 0.0
    """Position north of the map centre, metres."""
    height_above_terrain_m: float = 30.0
    heading_deg: float = 0.0
    """Direction of view, compass degrees (0 north, 90 east)."""
    pitch_deg: float = -20.0
    """0 = horizontal, negative looks down, −90 straight down."""
    fov_deg: float = 60.0
    """Horizontal field of view, degrees (0 < fov < 180)."""


@dataclass
class SunSpec:
    azimuth_deg: float = 135.0
    """Compass direction *towards* the sun (where light comes from)."""
    elevation_deg: float = 35.0
    """Above the horizon, degrees (−90..90)."""
    strength: float = 4.0
    """Irradiance in W/m² (Cycles sun strength)."""
    angle_deg: float = 0.53
    """Angular diameter (soft shadows), degrees."""
    colour: tuple = (1.0, 0.98, 0.95)
    """sRGB in [0, 1]."""


@dataclass
class AmbientSpec:
    colour: tuple = (0.55, 0.65, 0.8)
    """sRGB in [0, 1]."""
    strength: float = 0.35
    """Ambient radiance multiplier; a layer's Ka scales it (spec §4.1)."""


@dataclass
class ImageSpec:
    width: int = 640
    height: int = 480
    samples: int = 32
    seed: int = 0
    denoise: bool = True
    adaptive_threshold: float = 0.0
    """Cycles adaptive-sampling noise threshold; 0 = adaptive sampling off."""
    max_error: float = 0.0
    """> 0: render the fewest samples whose RMSE against a converged render (8-bit sRGB,
    0..1) is at most this, predicted by a probe of the scene (``quality_probe``); replaces
    ``samples`` (adaptive sampling off; with ``denoise`` on, a denoised setting when the
    probe predicts it cheaper). 0 = use ``samples``."""
    time_budget_s: float = 0.0
    """> 0: render the most samples that fit in this many seconds (probe-predicted);
    0 = use ``samples``. At most one of max_error and time_budget_s."""
    octaves: str = "full"
    """"full": every noise octave; "footprint": per layer, the colour and bump octaves finer
    than a pixel at the nearest visible terrain are dropped, each dropped colour octave
    replaced by its mean (only detail goes, not brightness); "near_far": that cap near the
    camera and, where it is predicted to pay, fewer octaves (those not finer than a pixel
    at the split distance) beyond a split distance, blended by camera distance (Cycles;
    ``plan.OctaveSplit``)."""
    engine: str = "cycles"
    """"cycles", "eevee" (``samples`` are then EEVEE's render samples), or "auto": with a
    target (quality, max_error, time_budget_s) the probe measures EEVEE too and takes it
    where it predicts it cheaper (error) or more accurate (budget); without one, Cycles."""
    quality: str = "custom"
    """"custom" (samples, or max_error / time_budget_s) or a named target error
    (:data:`QUALITY_LEVELS`): "draft" 0.04, "preview" 0.02, "final" 0.01 — RMSE of the 8-bit
    sRGB image against a converged render, met by the probe's choice of samples."""

    def target(self) -> tuple:
        """(max_error, time_budget_s) this image asks for: a named quality's error, else
        its own fields (0 = none)."""
        if self.quality in QUALITY_LEVELS:
            return QUALITY_LEVELS[self.quality], 0.0
        return float(self.max_error), float(self.time_budget_s)


#: ``image.quality``: a name for a target error (RMSE, 8-bit sRGB, 0..1).
QUALITY_LEVELS = {"draft": 0.04, "preview": 0.02, "final": 0.01}


#: ``image.engine``: Cycles, EEVEE, or whichever a quality target's probe predicts best.
ENGINES = ("cycles", "eevee", "auto")
#: ``image.octaves``: every octave, the footprint cap (dropped octaves keep their mean), or
#: that cap near the camera and a coarser one far away.
OCTAVE_MODES = ("full", "footprint", "near_far")
SKY_KINDS = ("colour", "physical")
HAZE_METHODS = ("depth", "volume")


@dataclass
class SkySpec:
    """The sky (docs/effects.md).

    "colour": the ambient colour as a plain background that lights nothing
    (the thesis's ambient term is the layers' own emission). "physical":
    Cycles' Sky Texture with the sun at ``sun.azimuth_deg``/``elevation_deg``;
    it lights the terrain and replaces the ambient term (Ka and the ambient
    colour are then unused).
    """

    kind: str = "colour"
    """"colour" (the ambient colour as a plain background) or "physical"."""
    strength: float = 1.0
    """Physical sky only: brightness relative to the sun lamp. 1 = the sky is as
    bright next to the lamp as the physical sky is next to its own sun (its
    radiance is scaled by sun.strength / the sky sun's irradiance)."""


@dataclass
class HazeSpec:
    """Aerial perspective: distant terrain fades into a lit haze."""

    enabled: bool = False
    density: float = 0.0005
    """Extinction per metre (the haze's optical depth over d metres is density·d)."""
    colour: tuple = (0.75, 0.8, 0.9)
    """sRGB scattering colour (albedo) of the haze, in [0, 1]."""
    method: str = "depth"
    """"depth": a blend in the materials by 1 − exp(−density·distance) towards the
    haze's lit colour (cheap); "volume": a scattering volume around terrain
    and camera (shadowed, noisier, slower). See docs/effects.md."""


@dataclass
class WaterSpec:
    """A water plane over the whole map at ``level``."""

    enabled: bool = False
    level: float = 0.0
    """Above the terrain's lowest point, in ``level_unit``."""
    level_unit: str = "metres"
    """"metres" or "ratio" (of the terrain's height range)."""
    colour: tuple = (0.06, 0.16, 0.2)
    """sRGB body colour of the water (what is not reflected), in [0, 1]."""
    roughness: float = 0.04
    """Reflection roughness in [0, 1] (0 = mirror)."""
    wave_size_m: float = 0.05
    """Height of the wave bump, metres (0 = flat water)."""
    wave_frequency: float = 0.5
    """Wave noise frequency, cycles per metre (> 0)."""


@dataclass
class CloudsSpec:
    """A cloud layer (issue 18; docs/effects.md "Clouds"): noise-shaped, lit by the sun,
    casting shadows on the land."""

    enabled: bool = False
    altitude_m: float = 500.0
    """Height of the layer above the terrain's lowest point, metres (> 0 and not below the
    terrain's top: checked when the terrain is known)."""
    coverage: float = 0.5
    """Fraction of the sky covered, 0..1 (0 = clear, 1 = overcast)."""
    density: float = 3.0
    """Optical thickness of a fully covered point, ≥ 0: it lets exp(−density) of the
    sunlight through (0 = invisible clouds)."""
    softness: float = 0.3
    """Width of the clouds' soft edge, 0..1 (a fraction of the noise's range; 0 = hard)."""
    feature_size_m: float = 400.0
    """Size of the largest cloud features, metres (> 0): the noise's period."""
    seed: int = 0
    """Another seed, another cloud pattern (0..2³¹−1)."""
    wind_offset_m: tuple = (0.0, 0.0)
    """(x, y) metres the pattern is moved by (east, north: the clouds drift with it)."""
    wind_m_per_frame: tuple = (0.0, 0.0)
    """(x, y) metres added to the offset per frame by ``rtc farm --frames`` (frame f renders
    with wind_offset_m + f · wind_m_per_frame); a single render uses wind_offset_m."""
    colour: tuple = (1.0, 1.0, 1.0)
    """sRGB albedo of the cloud, in [0, 1]."""
    method: str = "plane"
    """"plane" (a transparent plane: cheap; Cycles and RenderMan) or "volume" (Cycles: a slab
    of scattering volume ``thickness_m`` thick around the altitude with the same coverage,
    vertical optical depth alpha·density; the RenderMan export draws the plane)."""
    thickness_m: float = 0.0
    """Volume only: the slab's thickness, metres (0 = a quarter of feature_size_m)."""


#: ``effects.clouds.method``.
CLOUD_METHODS = ("plane", "volume")


@dataclass
class EffectsSpec:
    """Effects beyond the thesis (issue: effects on demand). All off by default.

    An effect that is off leaves nothing in Blender: no node, no object, no
    volume and no extra light bounce.
    """

    sky: SkySpec = field(default_factory=SkySpec)
    haze: HazeSpec = field(default_factory=HazeSpec)
    water: WaterSpec = field(default_factory=WaterSpec)
    clouds: CloudsSpec = field(default_factory=CloudsSpec)


def default_root_layer() -> Layer:
    return Layer(name="Base")


@dataclass
class Scene:
    name: str = "Untitled"
    notes: str = ""
    """What the thesis gave for this scene and what we chose."""
    terrain: TerrainSpec = field(default_factory=lambda: TerrainSpec(generator=GeneratorSpec()))
    root: Layer = field(default_factory=default_root_layer)
    camera: CameraSpec = field(default_factory=CameraSpec)
    sun: SunSpec = field(default_factory=SunSpec)
    ambient: AmbientSpec = field(default_factory=AmbientSpec)
    image: ImageSpec = field(default_factory=ImageSpec)
    effects: EffectsSpec = field(default_factory=EffectsSpec)
    source_dir: str | None = None
    """Folder the scene was loaded from (for relative paths); not saved."""


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------

class _Checker:
    def __init__(self, source=None):
        self.source = source

    def fail(self, path, value, reason):
        raise SceneValidationError(path, value, reason, self.source)

    def finite(self, path, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, value, "must be a number")
        if not math.isfinite(value):
            self.fail(path, value, "must be finite")
        return float(value)

    def between(self, path, value, lo, hi):
        v = self.finite(path, value)
        if not lo <= v <= hi:
            self.fail(path, value, f"is outside {lo:g}..{hi:g}")

    def positive(self, path, value):
        if self.finite(path, value) <= 0:
            self.fail(path, value, "must be > 0")

    def non_negative(self, path, value):
        if self.finite(path, value) < 0:
            self.fail(path, value, "must be ≥ 0")

    def integer(self, path, value, lo, hi):
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, value, "must be an integer")
        if not lo <= value <= hi:
            self.fail(path, value, f"is outside {lo}..{hi}")

    def boolean(self, path, value):
        if not isinstance(value, bool):
            self.fail(path, value, "must be true or false")

    def choice(self, path, value, allowed):
        if value not in allowed:
            self.fail(path, value, "must be one of " + ", ".join(repr(a) for a in allowed))

    def colour(self, path, value):
        if not isinstance(value, (tuple, list)) or len(value) != 3:
            self.fail(path, value, "must be an (r, g, b) triple")
        for k, c in enumerate(value):
            self.between(f"{path}[{k}]", c, 0.0, 1.0)

    def noise(self, path, n: NoiseParams):
        self.positive(f"{path}.frequency", n.frequency)
        self.non_negative(f"{path}.amplitude", n.amplitude)
        self.integer(f"{path}.octaves", n.octaves, 0, 64)
        p = self.finite(f"{path}.persistence", n.persistence)
        if not 0.0 < p <= 1.0:
            self.fail(f"{path}.persistence", n.persistence, "is outside (0, 1]")


def validate_layer(layer: Layer, path: str, check: _Checker, is_root: bool):
    if not isinstance(layer.name, str) or not layer.name.strip():
        check.fail(f"{path}.name", layer.name, "must be a non-empty string")
    check.boolean(f"{path}.enabled", layer.enabled)
    if not isinstance(layer.colours, (list, tuple)) or len(layer.colours) != 4:
        check.fail(f"{path}.colours", layer.colours, "must hold exactly four colours")
    for k, c in enumerate(layer.colours):
        check.colour(f"{path}.colours[{k}]", c)
    check.noise(f"{path}.colour_noise", layer.colour_noise)
    b = layer.bump
    check.boolean(f"{path}.bump.enabled", b.enabled)
    check.noise(f"{path}.bump.noise", b.noise)
    check.non_negative(f"{path}.bump.size_m", b.size_m)
    check.non_negative(f"{path}.bump.bumpiness", b.bumpiness)
    check.positive(f"{path}.bump.mimic", b.mimic)
    check.non_negative(f"{path}.ka", layer.ka)
    check.non_negative(f"{path}.kd", layer.kd)
    check.integer(f"{path}.noise_seed", layer.noise_seed, 0, 2**31 - 1)
    c = layer.conditions
    cp = f"{path}.conditions"
    check.choice(f"{cp}.height_unit", c.height_unit, HEIGHT_UNITS)
    for name in ("use_min_height", "use_max_height", "use_min_slope", "use_max_slope",
                 "use_crossover_noise"):
        check.boolean(f"{cp}.{name}", getattr(c, name))
    if is_root and c.any_limit():
        check.fail(f"{cp}", "limits on", "the base layer covers everywhere: switch its limits off")
    check.finite(f"{cp}.min_height", c.min_height)
    check.finite(f"{cp}.max_height", c.max_height)
    check.non_negative(f"{cp}.crossover_height", c.crossover_height)
    check.between(f"{cp}.min_slope", c.min_slope, 0.0, 90.0)
    check.between(f"{cp}.max_slope", c.max_slope, 0.0, 90.0)
    check.between(f"{cp}.crossover_slope", c.crossover_slope, 0.0, 90.0)
    if c.use_min_height and c.use_max_height and c.min_height > c.max_height:
        check.fail(f"{cp}.min_height", c.min_height,
                   f"is above max_height {c.max_height!r}: swap them or switch one off")
    if c.use_min_slope and c.use_max_slope and c.min_slope > c.max_slope:
        check.fail(f"{cp}.min_slope", c.min_slope,
                   f"is above max_slope {c.max_slope!r}: swap them or switch one off")
    check.noise(f"{cp}.crossover_noise", c.crossover_noise)
    for q in FIELD_QUANTITIES:
        for b in ("min", "max"):
            check.boolean(f"{cp}.use_{b}_{q}", getattr(c, f"use_{b}_{q}"))
            check.finite(f"{cp}.{b}_{q}", getattr(c, f"{b}_{q}"))
        check.non_negative(f"{cp}.crossover_{q}", getattr(c, f"crossover_{q}"))
        lo, hi = getattr(c, f"min_{q}"), getattr(c, f"max_{q}")
        if getattr(c, f"use_min_{q}") and getattr(c, f"use_max_{q}") and lo > hi:
            check.fail(f"{cp}.min_{q}", lo,
                       f"is above max_{q} {hi!r}: swap them or switch one off")
    check.boolean(f"{cp}.use_aspect", c.use_aspect)
    check.between(f"{cp}.min_aspect", c.min_aspect, 0.0, 360.0)
    check.between(f"{cp}.max_aspect", c.max_aspect, 0.0, 360.0)
    check.between(f"{cp}.crossover_aspect", c.crossover_aspect, 0.0, 180.0)


def validate_scene(scene: Scene, source: str | None = None) -> Scene:
    """Check every field; raise :class:`SceneValidationError` naming the first bad one.

    Layers are addressed by pre-order index: ``layers[0]`` is the base.
    Returns the scene unchanged when valid.
    """
    check = _Checker(source)
    if not isinstance(scene.name, str):
        check.fail("name", scene.name, "must be a string")
    t = scene.terrain
    if t.path is None and t.generator is None:
        check.fail("terrain", None, "needs either a path or a generator")
    if t.path is not None and (not isinstance(t.path, str) or not t.path):
        check.fail("terrain.path", t.path, "must be a non-empty string")
    if t.cell_size_m is not None:
        check.positive("terrain.cell_size_m", t.cell_size_m)
    if t.cell_size_y_m is not None:
        check.positive("terrain.cell_size_y_m", t.cell_size_y_m)
        if t.cell_size_m is None:
            check.fail("terrain.cell_size_y_m", t.cell_size_y_m,
                       "needs terrain.cell_size_m too (the east-west spacing)")
    check.positive("terrain.height_scale", t.height_scale)
    if t.elevation_range_m is not None:
        r = t.elevation_range_m
        if not isinstance(r, (list, tuple)) or len(r) != 2:
            check.fail("terrain.elevation_range_m", r, "must be [lo, hi]")
        check.finite("terrain.elevation_range_m[0]", r[0])
        check.finite("terrain.elevation_range_m[1]", r[1])
        if r[1] < r[0]:
            check.fail("terrain.elevation_range_m", r, "has hi below lo")
    if t.raw_width is not None:
        check.integer("terrain.raw_width", t.raw_width, 2, 1 << 20)
    if t.erosion is not None:
        try:
            t.erosion.validate()
        except FieldError as err:
            name = err.field.rsplit(".", 1)[-1]
            check.fail(err.field, getattr(t.erosion, name, None), err.reason)
    if t.byte_order is not None:
        check.choice("terrain.byte_order", t.byte_order, ("little", "big"))
    check.boolean("terrain.flip_ns", t.flip_ns)
    check.choice("terrain.nodata", t.nodata, NODATA_POLICIES)
    check.integer("terrain.subdivision_viewport", t.subdivision_viewport, 0, 6)
    check.integer("terrain.subdivision_render", t.subdivision_render, 0, 6)
    check.integer("terrain.decimate", t.decimate, 1, 1024)
    check.choice("terrain.mesh", t.mesh, MESH_MODES)
    if t.generator is not None:
        g = t.generator
        check.choice("terrain.generator.kind", g.kind, GENERATOR_KINDS)
        check.integer("terrain.generator.width", g.width, 2, 16385)
        check.integer("terrain.generator.height", g.height, 2, 16385)
        check.integer("terrain.generator.seed", g.seed, 0, 2**31 - 1)
        check.non_negative("terrain.generator.relief_m", g.relief_m)
        if not isinstance(g.params, dict):
            check.fail("terrain.generator.params", g.params, "must be a table")
    for entry in iter_preorder(scene.root):
        validate_layer(entry.layer, f"layers[{entry.index}]", check, entry.index == 0)
    cam = scene.camera
    check.finite("camera.x_m", cam.x_m)
    check.finite("camera.y_m", cam.y_m)
    check.finite("camera.height_above_terrain_m", cam.height_above_terrain_m)
    check.finite("camera.heading_deg", cam.heading_deg)
    check.between("camera.pitch_deg", cam.pitch_deg, -90.0, 90.0)
    fov = check.finite("camera.fov_deg", cam.fov_deg)
    if not 0.0 < fov < 180.0:
        check.fail("camera.fov_deg", cam.fov_deg, "is outside (0, 180)")
    s = scene.sun
    check.finite("sun.azimuth_deg", s.azimuth_deg)
    check.between("sun.elevation_deg", s.elevation_deg, -90.0, 90.0)
    check.non_negative("sun.strength", s.strength)
    check.between("sun.angle_deg", s.angle_deg, 0.0, 180.0)
    check.colour("sun.colour", s.colour)
    check.colour("ambient.colour", scene.ambient.colour)
    check.non_negative("ambient.strength", scene.ambient.strength)
    im = scene.image
    check.integer("image.width", im.width, 1, 65536)
    check.integer("image.height", im.height, 1, 65536)
    check.integer("image.samples", im.samples, 1, 1 << 20)
    check.integer("image.seed", im.seed, 0, 2**31 - 1)
    check.boolean("image.denoise", im.denoise)
    check.non_negative("image.adaptive_threshold", im.adaptive_threshold)
    check.non_negative("image.max_error", im.max_error)
    check.non_negative("image.time_budget_s", im.time_budget_s)
    if im.max_error > 0 and im.time_budget_s > 0:
        check.fail("image.time_budget_s", im.time_budget_s,
                   "is set together with image.max_error: choose one")
    check.choice("image.octaves", im.octaves, OCTAVE_MODES)
    check.choice("image.quality", im.quality, ("custom",) + tuple(QUALITY_LEVELS))
    check.choice("image.engine", im.engine, ENGINES)
    if im.quality != "custom" and (im.max_error > 0 or im.time_budget_s > 0):
        check.fail("image.quality", im.quality,
                   "is set together with image.max_error or image.time_budget_s: choose one "
                   "(quality = \"custom\" uses them)")
    e = scene.effects
    check.choice("effects.sky.kind", e.sky.kind, SKY_KINDS)
    check.non_negative("effects.sky.strength", e.sky.strength)
    check.boolean("effects.haze.enabled", e.haze.enabled)
    check.non_negative("effects.haze.density", e.haze.density)
    check.colour("effects.haze.colour", e.haze.colour)
    check.choice("effects.haze.method", e.haze.method, HAZE_METHODS)
    w = e.water
    check.boolean("effects.water.enabled", w.enabled)
    check.finite("effects.water.level", w.level)
    check.choice("effects.water.level_unit", w.level_unit, LEVEL_UNITS)
    check.colour("effects.water.colour", w.colour)
    check.between("effects.water.roughness", w.roughness, 0.0, 1.0)
    check.non_negative("effects.water.wave_size_m", w.wave_size_m)
    check.positive("effects.water.wave_frequency", w.wave_frequency)
    validate_clouds(e.clouds, check)
    return scene


def validate_clouds(c: CloudsSpec, check: _Checker) -> None:
    """``[effects.clouds]``'s own ranges (the altitude against the terrain's top is checked by
    ``effects.plan_clouds``, which knows the terrain)."""
    p = "effects.clouds"
    check.boolean(f"{p}.enabled", c.enabled)
    check.positive(f"{p}.altitude_m", c.altitude_m)
    check.between(f"{p}.coverage", c.coverage, 0.0, 1.0)
    check.non_negative(f"{p}.density", c.density)
    check.between(f"{p}.softness", c.softness, 0.0, 1.0)
    check.positive(f"{p}.feature_size_m", c.feature_size_m)
    check.integer(f"{p}.seed", c.seed, 0, 2**31 - 1)
    for name in ("wind_offset_m", "wind_m_per_frame"):
        v = getattr(c, name)
        if not isinstance(v, (tuple, list)) or len(v) != 2:
            check.fail(f"{p}.{name}", v, "must be an (x, y) pair of metres")
        for k, comp in enumerate(v):
            check.finite(f"{p}.{name}[{k}]", comp)
    check.colour(f"{p}.colour", c.colour)
    check.choice(f"{p}.method", c.method, CLOUD_METHODS)
    check.non_negative(f"{p}.thickness_m", c.thickness_m)
