"""Blender properties that mirror the model's :class:`~..terrain_model.scene.Scene`.

``bpy.types.Scene.rtc`` is an :class:`RTC_SceneSettings`. Its sections have the
model's field names (``terrain``, ``camera``, ``sun``, ``ambient``, ``image``,
``effects``) and the layer tree is a flat :class:`RTC_LayerItem` collection in
pre-order with a ``depth`` (0 = the base), exactly the model's ``flatten`` form
and the UI form of Blender's collection manager. ``convert.py`` turns these
into a model ``Scene`` and back, losslessly.

Units follow the model: metres, degrees (plain floats, not Blender's radian
angles), colours as the model's sRGB values in 0..1 (``COLOR_GAMMA``: Blender
shows them as picked, no linear conversion). Blender stores floats in single
precision; ``convert.py`` keeps each double the model gave next to it (an ID
property ``rtc_exact``) so a round trip returns it unchanged.

Optional model fields (``None`` there) have a ``use_*`` switch here:
``terrain.use_cell_size``, ``terrain.use_elevation_range``,
``terrain.use_generator``; an empty ``terrain.path`` is ``None``,
``terrain.format = 'AUTO'`` is ``None`` and ``terrain.raw_width = 0`` is ``None``.

Changing a condition, the crossover noise or the selected layer updates the
live coverage preview (``preview_overlay.py``) while it is on: through the
callback ``registration`` sets with :func:`set_settings_changed_callback`
(the preview reads these properties through ``convert``, so this module does
not import it).
"""

from __future__ import annotations

import contextlib

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, IntProperty, PointerProperty, StringProperty)
from bpy.types import PropertyGroup

from ..terrain_model.generators import GENERATOR_PARAMS, KINDS
from ..terrain_model.heightmap_io import FORMATS
from ..terrain_model.layers import LEVEL_UNITS

#: Key of the ID property holding the exact (double) model values of a group's floats.
EXACT_KEY = "rtc_exact"

_suspended = 0


@contextlib.contextmanager
def updates_suspended():
    """Within this block, property ``update`` callbacks do nothing (bulk writes)."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def updates_active() -> bool:
    return _suspended == 0


#: Called with the context when a condition, the crossover noise or the selected layer
#: changes (``registration`` sets it to ``preview_overlay.on_settings_changed``).
_settings_changed = None


def set_settings_changed_callback(func) -> None:
    """Make ``func(context)`` the callback of :func:`_preview_update` (None: nothing)."""
    global _settings_changed
    _settings_changed = func


def _preview_update(self, context):
    """A condition (or the selection) changed: refresh the coverage preview if it is on."""
    if not updates_active() or _settings_changed is None:
        return
    _settings_changed(context)


def _noise_update(self, context):
    # Only the crossover noise moves the coverage; colour and bump noise do not.
    if not updates_active():
        return
    try:
        path = self.path_from_id()
    except (ValueError, AttributeError):
        path = ""
    if "crossover_noise" in path:
        _preview_update(self, context)


def _enum(values, labels=None):
    labels = labels or {}
    return [(v, labels.get(v, v.replace("_", " ").title()), "") for v in values]


_COLOUR = dict(subtype="COLOR_GAMMA", size=3, min=0.0, max=1.0)

#: Path properties accept Blender's "//" (relative to the .blend); from 4.5 on
#: that has to be declared.
_BLEND_RELATIVE = ({"PATH_SUPPORTS_BLEND_RELATIVE"} if bpy.app.version >= (4, 5, 0) else set())

# --------------------------------------------------------------------------
# Layers
# --------------------------------------------------------------------------


class RTC_NoiseSettings(PropertyGroup):
    """Turbulence T(P; f, a, n, p) (spec §3.1)."""

    frequency: FloatProperty(name="Frequency", description="f: cycles per metre (> 0)",
                             default=0.2, min=1e-9, soft_max=10.0, precision=3,
                             update=_noise_update)
    amplitude: FloatProperty(name="Amplitude", description="a: first octave's amplitude (0 = off)",
                             default=0.7, min=0.0, soft_max=5.0, precision=3, update=_noise_update)
    octaves: IntProperty(name="Octaves", description="n: number of octaves (0 = off)",
                         default=4, min=0, max=64, soft_max=12, update=_noise_update)
    persistence: FloatProperty(name="Persistence",
                               description="p in (0, 1]: each octave multiplies the frequency by "
                                           "1/p and the amplitude by p",
                               default=0.5, min=1e-6, max=1.0, precision=3, update=_noise_update)


class RTC_BumpSettings(PropertyGroup):
    """Bump mapping (spec §4.2)."""

    enabled: BoolProperty(name="Bump", description="Bump-map this layer", default=True)
    noise: PointerProperty(type=RTC_NoiseSettings, name="Bump Noise")
    size_m: FloatProperty(name="Size", description="Scale of the bump displacement, metres (≥ 0)",
                          default=0.25, min=0.0, soft_max=5.0, precision=3)
    bumpiness: FloatProperty(name="Bumpiness", description="Multiplies the bump amplitude (≥ 0)",
                             default=1.0, min=0.0, soft_max=10.0, precision=3)
    mimic: FloatProperty(name="Mimic", description="Multiplies the bump frequency (> 0)",
                         default=1.0, min=1e-9, soft_max=10.0, precision=3)


#: The analysis limits' sidebar facts: label, unit, soft range, default max (``terrain_fields``).
FIELD_LIMITS = {"flow": ("Flow", "log10 of the cells drained", 0.0, 6.0, 0.0),
                "curvature": ("Curvature", "1/m, convex positive", -1.0, 1.0, 0.0),
                "exposure": ("Exposure", "sky-view factor 0..1", 0.0, 1.0, 1.0),
                "deposition": ("Deposition", "metres laid down by erosion", 0.0, 10.0, 0.0)}


class RTC_ConditionSettings(PropertyGroup):
    """Where a layer shows (spec §4.3). A switched-off limit is a factor of 1."""

    height_unit: EnumProperty(
        name="Height Unit",
        items=[("metres", "Metres", "Heights in metres above the terrain's lowest point"),
               ("ratio", "Ratio", "Heights as a ratio of the terrain's height range "
                                  "(0 = lowest, 1 = highest)"),
               ("above_water", "Above Water", "Heights in metres above the water level "
                                              "(Effects › Water; negative = below it)")],
        default="metres", update=_preview_update)
    use_min_height: BoolProperty(name="Min Height", default=False, update=_preview_update)
    min_height: FloatProperty(name="Min Height", description="Lowest height the layer shows at",
                              default=0.0, precision=3, update=_preview_update)
    use_max_height: BoolProperty(name="Max Height", default=False, update=_preview_update)
    max_height: FloatProperty(name="Max Height", description="Highest height the layer shows at",
                              default=0.0, precision=3, update=_preview_update)
    crossover_height: FloatProperty(name="Crossover Height",
                                    description="Width of the soft band at a height limit "
                                                "(same unit as the heights; 0 = hard edge)",
                                    default=0.0, min=0.0, precision=3, update=_preview_update)
    use_min_slope: BoolProperty(name="Min Slope", default=False, update=_preview_update)
    min_slope: FloatProperty(name="Min Slope", description="Degrees (0 = horizontal, 90 = vertical)",
                             default=0.0, min=0.0, max=90.0, precision=2, update=_preview_update)
    use_max_slope: BoolProperty(name="Max Slope", default=False, update=_preview_update)
    max_slope: FloatProperty(name="Max Slope", description="Degrees (0 = horizontal, 90 = vertical)",
                             default=90.0, min=0.0, max=90.0, precision=2, update=_preview_update)
    crossover_slope: FloatProperty(name="Crossover Slope",
                                   description="Width of the soft band at a slope limit, degrees "
                                               "(0 = hard edge)",
                                   default=0.0, min=0.0, max=90.0, precision=2,
                                   update=_preview_update)
    use_crossover_noise: BoolProperty(name="Crossover Noise",
                                      description="Break the crossover band's edge up with turbulence",
                                      default=False, update=_preview_update)
    crossover_noise: PointerProperty(type=RTC_NoiseSettings, name="Crossover Noise")
    # terrain-analysis limits (terrain_fields): min/max/crossover of each field, and aspect
    for _q, (_label, _unit, _lo, _hi, _default_max) in FIELD_LIMITS.items():
        __annotations__[f"use_min_{_q}"] = BoolProperty(name=f"Min {_label}", default=False,
                                                        update=_preview_update)
        __annotations__[f"min_{_q}"] = FloatProperty(
            name=f"Min {_label}", description=f"Least {_label.lower()} the layer shows at ({_unit})",
            default=0.0, soft_min=_lo, soft_max=_hi, precision=4, update=_preview_update)
        __annotations__[f"use_max_{_q}"] = BoolProperty(name=f"Max {_label}", default=False,
                                                        update=_preview_update)
        __annotations__[f"max_{_q}"] = FloatProperty(
            name=f"Max {_label}",
            description=f"Greatest {_label.lower()} the layer shows at ({_unit})",
            default=_default_max, soft_min=_lo, soft_max=_hi, precision=4, update=_preview_update)
        __annotations__[f"crossover_{_q}"] = FloatProperty(
            name=f"Crossover {_label}",
            description=f"Width of the soft band at a {_label.lower()} limit ({_unit}; 0 = hard "
                        "edge); crossover noise moves the edges by about one such width",
            default=0.0, min=0.0, soft_max=max(abs(_lo), abs(_hi)), precision=4,
            update=_preview_update)
    del _q, _label, _unit, _lo, _hi, _default_max
    use_aspect: BoolProperty(name="Aspect",
                             description="Only slopes facing the compass sector From → To "
                                         "(clockwise; flat ground faces nowhere)",
                             default=False, update=_preview_update)
    min_aspect: FloatProperty(name="From", description="Start of the sector, compass degrees "
                                                       "(0 = north, 90 = east)",
                              default=0.0, min=0.0, max=360.0, precision=1,
                              update=_preview_update)
    max_aspect: FloatProperty(name="To", description="End of the sector, clockwise from From "
                                                     "(315 → 45 faces north)",
                              default=360.0, min=0.0, max=360.0, precision=1,
                              update=_preview_update)
    crossover_aspect: FloatProperty(name="Crossover Aspect",
                                    description="Width of the soft band inside the sector's "
                                                "edges, degrees (0 = hard edge)",
                                    default=0.0, min=0.0, max=180.0, precision=1,
                                    update=_preview_update)


class RTC_LayerItem(PropertyGroup):
    """One surface layer in the flat pre-order list (``name`` is PropertyGroup's own)."""

    enabled: BoolProperty(name="Enabled",
                          description="Show this layer (a disabled layer hides its children too)",
                          default=True)
    depth: IntProperty(name="Depth", description="Tree depth: 0 = the base layer, children one deeper",
                       default=0, min=0)
    expanded: BoolProperty(name="Expanded", description="Show this layer's children in the list",
                           default=True)
    noise_seed: IntProperty(name="Noise Seed",
                            description="Chooses the layer's fixed noise offsets",
                            default=0, min=0, max=2**31 - 1)
    colour_1: FloatVectorProperty(name="Colour 1", default=(0.5, 0.5, 0.5), **_COLOUR)
    colour_2: FloatVectorProperty(name="Colour 2", default=(0.5, 0.5, 0.5), **_COLOUR)
    colour_3: FloatVectorProperty(name="Colour 3", default=(0.5, 0.5, 0.5), **_COLOUR)
    colour_4: FloatVectorProperty(name="Colour 4", default=(0.5, 0.5, 0.5), **_COLOUR)
    colour_noise: PointerProperty(type=RTC_NoiseSettings, name="Colour Noise")
    bump: PointerProperty(type=RTC_BumpSettings, name="Bump")
    conditions: PointerProperty(type=RTC_ConditionSettings, name="Conditions")
    ka: FloatProperty(name="Ka", description="Ambient coefficient (≥ 0)", default=1.0, min=0.0,
                      soft_max=2.0, precision=3)
    kd: FloatProperty(name="Kd", description="Diffuse coefficient (≥ 0)", default=1.0, min=0.0,
                      soft_max=2.0, precision=3)


COLOUR_PROPS = ("colour_1", "colour_2", "colour_3", "colour_4")

# --------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------


def _mark_explicit(name):
    def update(self, context):
        if not updates_active():
            return
        keys = [k for k in self.explicit.split(",") if k]
        if name not in keys:
            keys.append(name)
            self.explicit = ",".join(keys)
    return update


def _make_params_class(kind: str):
    """A PropertyGroup with one typed property per entry of ``GENERATOR_PARAMS[kind]``.

    ``explicit`` lists (comma-separated) the parameters the scene sets; the
    others take the generator's default and are left out of the scene file.
    """
    ann = {}
    for name, (default, lo, hi, doc) in GENERATOR_PARAMS[kind].items():
        label = name.replace("_m", "").replace("_", " ").title()
        if isinstance(default, bool):
            ann[name] = BoolProperty(name=label, description=doc, default=default,
                                     update=_mark_explicit(name))
        elif isinstance(default, int):
            ann[name] = IntProperty(name=label, description=doc, default=default, min=int(lo),
                                    max=int(hi), update=_mark_explicit(name))
        else:
            ann[name] = FloatProperty(name=label, description=doc, default=float(default),
                                      min=float(lo), max=float(hi), precision=3,
                                      update=_mark_explicit(name))
    ann["explicit"] = StringProperty(name="Set Parameters", options={"HIDDEN"},
                                     description="Parameters the scene sets (others: defaults)")
    ann["extra"] = StringProperty(name="Other Parameters", options={"HIDDEN"},
                                  description="JSON of parameters this version does not know")
    return type(f"RTC_GeneratorParams_{kind}", (PropertyGroup,),
                {"__annotations__": ann, "__doc__": f"Parameters of the {kind} generator."})


GENERATOR_PARAM_CLASSES = tuple(_make_params_class(kind) for kind in KINDS)


def params_attr(kind: str) -> str:
    """Name of the RTC_GeneratorSettings pointer holding ``kind``'s parameters."""
    return f"params_{kind}"


_KIND_LABELS = {"subdivide_displace": "Subdivide & Displace", "perlin": "Perlin",
                "ridged_perlin": "Ridged Perlin", "multi_perlin": "Multi Perlin",
                "ridged_multi_perlin": "Ridged Multi Perlin", "stratovolcano": "Stratovolcano"}

_gen_ann = {
    "kind": EnumProperty(name="Generator", items=_enum(KINDS, _KIND_LABELS),
                         default="ridged_multi_perlin"),
    "width": IntProperty(name="Width", description="Samples west→east", default=257, min=2,
                         max=16385, soft_max=4097),
    "height": IntProperty(name="Height", description="Samples north→south", default=257, min=2,
                          max=16385, soft_max=4097),
    "seed": IntProperty(name="Seed", default=1, min=0, max=2**31 - 1),
    "relief_m": FloatProperty(name="Relief", description="Highest point above the lowest, metres",
                              default=60.0, min=0.0, soft_max=2000.0, precision=2),
}
for _cls, _kind in zip(GENERATOR_PARAM_CLASSES, KINDS):
    _gen_ann[params_attr(_kind)] = PointerProperty(type=_cls)

RTC_GeneratorSettings = type("RTC_GeneratorSettings", (PropertyGroup,), {
    "__annotations__": _gen_ann,
    "__doc__": "A procedurally generated heightmap (model: GeneratorSpec).",
    "active_params": property(lambda self: getattr(self, params_attr(self.kind))),
})


class RTC_ErosionSettings(PropertyGroup):
    """``terrain.erosion`` (``terrain_model.erosion.ErosionParams``)."""

    iterations: IntProperty(name="Hydraulic Steps", description="Steps of the water model "
                            "(rain, flow, erosion, deposition)", default=200, min=0,
                            max=100000, soft_max=2000)
    rain: FloatProperty(name="Rain", description="Metres of water a step", default=0.01,
                        min=0.0, max=1000.0, soft_max=0.1, precision=4)
    evaporation: FloatProperty(name="Evaporation", description="Fraction of the water a step",
                               default=0.02, min=0.0, max=1.0, precision=3)
    capacity: FloatProperty(name="Capacity", description="Sediment a metre-per-second flow "
                            "carries, metres", default=0.01, min=0.0, max=1000.0,
                            soft_max=1.0, precision=4)
    erosion_rate: FloatProperty(name="Erosion Rate", description="Fraction of the missing "
                                "load picked up a step", default=0.1, min=0.0, max=1.0,
                                precision=3)
    deposition_rate: FloatProperty(name="Deposition", description="Fraction of the excess "
                                   "load laid down a step", default=0.1, min=0.0, max=1.0,
                                   precision=3)
    min_slope: FloatProperty(name="Min Slope", description="Least sine of the slope in the "
                             "capacity (flat ground still carries)", default=0.01, min=0.0,
                             max=1.0, precision=3)
    gravity: FloatProperty(name="Gravity", description="m/s²", default=9.81, min=1e-6,
                           max=1000.0, precision=2)
    time_step: FloatProperty(name="Time Step", description="Seconds a step (capped for "
                             "stability)", default=0.1, min=1e-6, soft_max=10.0, precision=3)
    thermal_iterations: IntProperty(name="Thermal Steps", description="Steps of slope "
                                    "collapse above the talus angle", default=10, min=0,
                                    max=100000, soft_max=500)
    talus_deg: FloatProperty(name="Talus Angle", description="Steepest stable slope, degrees",
                             default=40.0, min=0.0, max=90.0, precision=1)
    thermal_rate: FloatProperty(name="Thermal Rate", description="Fraction of the excess "
                                "moved a step", default=0.5, min=0.0, max=1.0, precision=3)
    seed: IntProperty(name="Seed", description="For the rain's jitter", default=0, min=0,
                      max=2**31 - 1)
    edges: EnumProperty(name="Edges", items=[("closed", "Closed", "Nothing leaves the map "
                                              "(the volume is kept)"),
                                             ("open", "Open", "Water and sediment may leave "
                                              "over the edges")], default="closed")
    rain_jitter: FloatProperty(name="Rain Jitter", description="Rain varies by ± this "
                               "fraction per cell (seeded)", default=0.0, min=0.0, max=1.0,
                               precision=3)


class RTC_TerrainSettings(PropertyGroup):
    """Where the heights come from and how they become a mesh (model: TerrainSpec)."""

    path: StringProperty(name="Heightmap", description="Heightmap file (empty: generated)",
                         subtype="FILE_PATH", default="", options=_BLEND_RELATIVE)
    format: EnumProperty(name="Format",
                         items=[("AUTO", "Auto", "From the file extension")]
                         + _enum(FORMATS, {"raw8": "RAW 8-bit", "raw16": "RAW 16-bit",
                                           "hgt": "SRTM .hgt", "ter": "Terragen .ter",
                                           "image": "Image (PNG/TIFF/EXR)"}),
                         default="AUTO")
    use_generator: BoolProperty(name="Generated", description="The scene has a generator section",
                                default=True)
    generator: PointerProperty(type=RTC_GeneratorSettings)
    use_cell_size: BoolProperty(name="Cell Size",
                                description="Set the horizontal spacing (else the file's own: "
                                "SRTM and GeoTIFF from their geography, 1 m for RAW)",
                                default=False)
    cell_size_m: FloatProperty(name="Cell Size",
                               description="East-west sample spacing (and north-south unless "
                               "N-S Cell is set), metres",
                               default=1.0, min=1e-9, soft_min=0.01, soft_max=100.0, precision=3)
    use_cell_size_y: BoolProperty(name="N-S Cell",
                                  description="Set a different north-south spacing "
                                  "(non-square cells)", default=False)
    cell_size_y_m: FloatProperty(name="N-S Cell", description="North-south sample spacing, metres",
                                 default=1.0, min=1e-9, soft_min=0.01, soft_max=100.0,
                                 precision=3)
    height_scale: FloatProperty(name="Height Scale",
                                description="Multiplies heights (RAW: byte 255 → 255·scale m)",
                                default=1.0, min=1e-9, soft_max=100.0, precision=4)
    use_elevation_range: BoolProperty(name="Elevation Range",
                                      description="Map the integer range of a RAW/image to lo..hi "
                                                  "metres", default=False)
    elevation_range_m: FloatVectorProperty(name="Elevation Range", size=2, default=(0.0, 100.0),
                                           precision=3)
    raw_width: IntProperty(name="RAW Width", description="Width of a non-square RAW (0 = square)",
                           default=0, min=0, max=1 << 20)
    byte_order: EnumProperty(name="Byte Order",
                             items=[("AUTO", "Auto", "From the file's sidecar (ENVI .hdr), "
                                     "else little-endian")] + _enum(("little", "big")),
                             default="AUTO")
    flip_ns: BoolProperty(name="Flip N/S",
                          description="Swap north and south (Terragen's RAW orientation)",
                          default=False)
    nodata: EnumProperty(name="No-Data",
                         items=[("fill", "Fill", "Fill no-data samples from their neighbours"),
                                ("reject", "Reject", "Refuse a map with no-data samples")],
                         default="fill")
    subdivision_viewport: IntProperty(name="Viewport Subdivision", default=1, min=0, max=6)
    subdivision_render: IntProperty(name="Render Subdivision", default=2, min=0, max=6)
    decimate: IntProperty(name="Decimate", description="Keep every n-th sample (1 = all)",
                          default=1, min=1, max=1024, soft_max=16)
    use_erosion: BoolProperty(name="Erosion", description="Erode the terrain (hydraulic, then "
                              "thermal) after loading it", default=False)
    erosion: PointerProperty(type=RTC_ErosionSettings)
    mesh: EnumProperty(
        name="Mesh",
        items=[("auto", "Auto", "The full mesh when it fits in memory, else Adaptive"),
               ("full", "Full", "One vertex per sample, subdivided (the thesis's surface)"),
               ("adaptive", "Adaptive", "A coarse mesh displaced by the heights, diced by Cycles "
                                        "at about a pixel: memory grows with the picture")],
        default="auto")


# --------------------------------------------------------------------------
# Camera, lights, image, effects
# --------------------------------------------------------------------------


def _camera_edited(self, context):
    """A camera field changed by hand: the camera is now the user's (Frame Terrain and an
    import leave it alone)."""
    scene = getattr(context, "scene", None)
    if updates_active() and scene is not None and hasattr(scene, "rtc"):
        scene.rtc.camera_source = "USER"


class RTC_CameraSettings(PropertyGroup):
    x_m: FloatProperty(name="X", description="East of the map centre, metres", default=0.0,
                       precision=2, update=_camera_edited)
    y_m: FloatProperty(name="Y", description="North of the map centre, metres", default=0.0,
                       precision=2, update=_camera_edited)
    height_above_terrain_m: FloatProperty(name="Height", description="Above the terrain, metres",
                                          default=30.0, precision=2, update=_camera_edited)
    heading_deg: FloatProperty(name="Heading", description="Compass degrees (0 north, 90 east)",
                               default=0.0, soft_min=-360.0, soft_max=360.0, precision=2, update=_camera_edited)
    pitch_deg: FloatProperty(name="Pitch", description="Degrees: 0 horizontal, −90 straight down",
                             default=-20.0, min=-90.0, max=90.0, precision=2, update=_camera_edited)
    fov_deg: FloatProperty(name="Field of View", description="Horizontal, degrees (0 < fov < 180)",
                           default=60.0, min=1e-6, max=179.99, soft_min=5.0, soft_max=150.0,
                           precision=2, update=_camera_edited)


class RTC_SunSettings(PropertyGroup):
    azimuth_deg: FloatProperty(name="Azimuth", description="Compass direction towards the sun",
                               default=135.0, soft_min=0.0, soft_max=360.0, precision=2)
    elevation_deg: FloatProperty(name="Elevation", description="Above the horizon, degrees",
                                 default=35.0, min=-90.0, max=90.0, precision=2)
    strength: FloatProperty(name="Strength", description="Irradiance, W/m²", default=4.0, min=0.0,
                            soft_max=20.0, precision=3)
    angle_deg: FloatProperty(name="Angle", description="Angular diameter (soft shadows), degrees",
                             default=0.53, min=0.0, max=180.0, precision=3)
    colour: FloatVectorProperty(name="Colour", default=(1.0, 0.98, 0.95), **_COLOUR)


class RTC_AmbientSettings(PropertyGroup):
    colour: FloatVectorProperty(name="Colour", default=(0.55, 0.65, 0.8), **_COLOUR)
    strength: FloatProperty(name="Strength", description="Ambient radiance (Ka scales it)",
                            default=0.35, min=0.0, soft_max=5.0, precision=3)


class RTC_ImageSettings(PropertyGroup):
    width: IntProperty(name="Width", default=640, min=1, max=65536, soft_max=8192)
    height: IntProperty(name="Height", default=480, min=1, max=65536, soft_max=8192)
    samples: IntProperty(name="Samples", default=32, min=1, max=1 << 20, soft_max=4096)
    seed: IntProperty(name="Seed", default=0, min=0, max=2**31 - 1)
    denoise: BoolProperty(name="Denoise", default=True,
                          description="OpenImageDenoise on the final render; with a Quality, "
                          "Target Error or Time Budget: the probe measures the denoiser too and "
                          "uses it where it predicts it cheaper (error) or more accurate "
                          "(budget)")
    adaptive_threshold: FloatProperty(name="Noise Threshold",
                                      description="Adaptive sampling threshold (0 = off)",
                                      default=0.0, min=0.0, soft_max=1.0, precision=4)
    max_error: FloatProperty(name="Target Error",
                             description="Render the fewest samples whose RMSE against a "
                             "converged render (8-bit sRGB, 1/255 = 0.0039) is at most this, "
                             "predicted by a short probe of the scene (0 = use Samples)",
                             default=0.0, min=0.0, soft_max=0.1, precision=4, step=0.1)
    time_budget_s: FloatProperty(name="Time Budget (s)",
                                 description="Render the most samples that fit in this many "
                                 "seconds, predicted by a short probe (0 = use Samples)",
                                 default=0.0, min=0.0, soft_max=600.0, precision=1)
    quality: EnumProperty(name="Quality",
                          items=[("custom", "Custom", "Samples, or the Target Error / Time "
                                  "Budget below"),
                                 ("draft", "Draft", "Target error 0.04 (RMSE, 8-bit sRGB)"),
                                 ("preview", "Preview", "Target error 0.02"),
                                 ("final", "Final", "Target error 0.01")],
                          default="custom")
    engine: EnumProperty(name="Engine",
                         items=[("cycles", "Cycles", "Path tracing (the reference)"),
                                ("eevee", "EEVEE", "The same node groups in EEVEE (fast on a "
                                 "GPU; its own approximation of the lighting); Samples are "
                                 "EEVEE's render samples"),
                                ("auto", "Automatic", "With a Quality, Target Error or Time "
                                 "Budget the probe measures EEVEE too and takes it where it "
                                 "predicts it cheaper or more accurate; otherwise Cycles")],
                         default="cycles")
    octaves: EnumProperty(name="Octaves",
                          items=[("full", "Full", "Every noise octave"),
                                 ("footprint", "Footprint",
                                  "Per layer, drop the colour and bump octaves finer than a "
                                  "pixel at the nearest terrain; a dropped colour octave keeps "
                                  "its mean, so only detail goes"),
                                 ("near_far", "Near/Far",
                                  "Footprint near the camera and, where it is predicted to "
                                  "pay, fewer octaves beyond a split distance (those not finer "
                                  "than a pixel there), blended by camera distance (Cycles)")],
                          default="full")


class RTC_SkySettings(PropertyGroup):
    kind: EnumProperty(name="Sky", items=[("colour", "Colour", "The ambient colour as background"),
                                          ("physical", "Physical",
                                           "A physical sky with the sun's position; it lights "
                                           "the terrain instead of the ambient term")],
                       default="colour")
    strength: FloatProperty(name="Strength",
                            description="Physical sky brightness relative to the sun "
                                        "(1 = the physical sky's own balance)",
                            default=1.0, min=0.0, soft_max=5.0, precision=3)


class RTC_HazeSettings(PropertyGroup):
    enabled: BoolProperty(name="Haze", default=False)
    density: FloatProperty(name="Density", description="Extinction per metre", default=0.0005,
                           min=0.0, soft_max=0.1, precision=5)
    colour: FloatVectorProperty(name="Colour", description="Scattering colour of the haze",
                                default=(0.75, 0.8, 0.9), **_COLOUR)
    method: EnumProperty(name="Method",
                         items=[("depth", "Depth Blend", "Blend the surfaces towards the lit haze "
                                                         "by distance (fast)"),
                                ("volume", "Volume", "A scattering volume around terrain and "
                                                     "camera (shadowed, slower, noisier)")],
                         default="depth")


class RTC_WaterSettings(PropertyGroup):
    enabled: BoolProperty(name="Water", default=False)
    level: FloatProperty(name="Level", description="Above the terrain's lowest point",
                         default=0.0, precision=3, update=_preview_update)
    level_unit: EnumProperty(name="Level Unit", items=_enum(LEVEL_UNITS), default="metres",
                             update=_preview_update)
    colour: FloatVectorProperty(name="Colour", description="Body colour of the water",
                                default=(0.06, 0.16, 0.2), **_COLOUR)
    roughness: FloatProperty(name="Roughness", description="Reflection roughness (0 = mirror)",
                             default=0.04, min=0.0, max=1.0, precision=3)
    wave_size_m: FloatProperty(name="Wave Size", description="Height of the wave bump, metres "
                                                             "(0 = flat)",
                               default=0.05, min=0.0, soft_max=1.0, precision=3)
    wave_frequency: FloatProperty(name="Wave Frequency", description="Cycles per metre (> 0)",
                                  default=0.5, min=1e-9, soft_max=10.0, precision=3)


class RTC_CloudSettings(PropertyGroup):
    """``[effects.clouds]`` (``scene.CloudsSpec``): a cloud layer casting shadows."""

    enabled: BoolProperty(name="Clouds", default=False)
    altitude_m: FloatProperty(name="Altitude", description="Height of the cloud layer above "
                              "the terrain's lowest point, metres (not below its top)",
                              default=500.0, min=1e-6, soft_max=5000.0, precision=1)
    coverage: FloatProperty(name="Coverage", description="Fraction of the sky covered "
                            "(0 = clear, 1 = overcast)", default=0.5, min=0.0, max=1.0,
                            precision=3)
    density: FloatProperty(name="Density", description="Optical thickness of a fully covered "
                           "point: it lets exp(-density) of the sunlight through (0 = invisible)",
                           default=3.0, min=0.0, soft_max=10.0, precision=3)
    softness: FloatProperty(name="Softness", description="Width of the clouds' soft edge "
                            "(0 = hard, 1 = all soft)", default=0.3, min=0.0, max=1.0,
                            precision=3)
    feature_size_m: FloatProperty(name="Feature Size", description="Size of the largest cloud "
                                  "features, metres", default=400.0, min=1e-6, soft_max=5000.0,
                                  precision=1)
    seed: IntProperty(name="Seed", description="Another seed, another cloud pattern",
                      default=0, min=0, max=2**31 - 1)
    wind_offset_m: FloatVectorProperty(name="Wind Offset", description="Metres the pattern is "
                                       "moved by (east, north)", size=2, default=(0.0, 0.0),
                                       precision=1, subtype="XYZ")
    wind_m_per_frame: FloatVectorProperty(name="Wind per Frame", description="Metres added to "
                                          "the offset per frame by rtc farm --frames "
                                          "(east, north)", size=2, default=(0.0, 0.0),
                                          precision=2, subtype="XYZ")
    colour: FloatVectorProperty(name="Colour", description="Albedo of the clouds",
                                default=(1.0, 1.0, 1.0), **_COLOUR)
    method: EnumProperty(name="Method",
                         items=[("plane", "Plane", "A transparent plane at the altitude: cheap "
                                 "(Cycles and RenderMan)"),
                                ("volume", "Volume", "A slab of scattering volume above the "
                                 "altitude (Cycles; slower; RenderMan draws the plane)")],
                         default="plane")
    thickness_m: FloatProperty(name="Thickness (m)", description="The volume's thickness, "
                               "metres (0 = a quarter of the feature size)",
                               default=0.0, min=0.0, soft_max=1000.0, precision=1)


class RTC_EffectsSettings(PropertyGroup):
    sky: PointerProperty(type=RTC_SkySettings)
    haze: PointerProperty(type=RTC_HazeSettings)
    water: PointerProperty(type=RTC_WaterSettings)
    clouds: PointerProperty(type=RTC_CloudSettings)


# --------------------------------------------------------------------------
# The scene
# --------------------------------------------------------------------------


def _poll_mesh(self, obj):
    return obj.type == "MESH"


class RTC_SceneSettings(PropertyGroup):
    """``bpy.types.Scene.rtc``: the model scene plus UI state (``name`` is the scene's name)."""

    notes: StringProperty(name="Notes", description="What the thesis gave and what was chosen",
                          default="")
    source_dir: StringProperty(name="Source Folder", options={"HIDDEN"}, subtype="DIR_PATH",
                               description="Folder the scene file was loaded from (relative "
                                           "terrain paths resolve against it)", default="")
    terrain: PointerProperty(type=RTC_TerrainSettings)
    layers: CollectionProperty(type=RTC_LayerItem)
    active_layer_index: IntProperty(name="Active Layer", default=0, min=0,
                                    update=_preview_update)
    camera: PointerProperty(type=RTC_CameraSettings)
    camera_source: EnumProperty(
        name="Camera Source", options={"HIDDEN"},
        items=[("AUTO", "Framed", "Placed by Frame Terrain: re-framed when the terrain changes"),
               ("FILE", "Scene File", "From the scene file: kept when the terrain is "
                "regenerated, re-framed when another heightmap is imported"),
               ("USER", "Set by Hand", "Edited in the Camera panel: always kept")],
        default="AUTO")
    sun: PointerProperty(type=RTC_SunSettings)
    ambient: PointerProperty(type=RTC_AmbientSettings)
    image: PointerProperty(type=RTC_ImageSettings)
    effects: PointerProperty(type=RTC_EffectsSettings)

    # UI and output state (not part of the model scene)
    initialised: BoolProperty(options={"HIDDEN"}, default=False)
    terrain_object: PointerProperty(type=bpy.types.Object, name="Terrain Object",
                                    description="The terrain object the sidebar acts on",
                                    poll=_poll_mesh)
    render_filepath: StringProperty(name="Output", description="Image file to render into "
                                    "(// = the .blend's folder; ~/RTC Terrain until it is saved)",
                                    subtype="FILE_PATH", default="//rtc_render.png",
                                    options=_BLEND_RELATIVE)
    render_overwrite: BoolProperty(name="Overwrite", description="Replace an existing image file",
                                   default=True)
    export_dir: StringProperty(name="Export Folder", description="Folder for the RSL modules and "
                               "terrain.rib (// = the .blend's folder; ~/RTC Terrain until it "
                               "is saved)",
                               subtype="DIR_PATH", default="//rsl_export/",
                               options=_BLEND_RELATIVE)
    export_overwrite: BoolProperty(name="Overwrite",
                                   description="Allow exporting into a non-empty folder",
                                   default=False)
    export_render: BoolProperty(name="Render with Aqsis",
                                description="After exporting, compile every shader with aqsl and "
                                            "render terrain.tiff with aqsis (Aqsis 1.8: on PATH, "
                                            "or RTC_AQSIS naming its prefix)",
                                default=False)
    export_noise: EnumProperty(name="Noise", default="baked",
                               items=[("baked", "Baked", "The coarse noise octaves as textures of "
                                       "Cycles' own noise: Aqsis shows the Blender picture"),
                                      ("procedural", "Procedural", "Aqsis's noise() only, as the "
                                       "thesis: the same statistics, another pattern")])
    export_shading_rate: FloatProperty(name="Shading Rate", default=1.0, min=0.01, soft_max=4.0,
                                       description="RenderMan ShadingRate of the picture (pixels "
                                                   "a micropolygon covers): 1 is RenderMan's "
                                                   "usual, 0.25 agrees closer with Cycles at about "
                                                   "1.6x Aqsis's time; 0.05 with Noise Texels 2048 "
                                                   "and Pixel Samples 12 matches Cycles' layer "
                                                   "edges closest")
    export_shading_interpolation: EnumProperty(
        name="Interpolation", default="smooth",
        description="RenderMan ShadingInterpolation of the picture",
        items=[("smooth", "Smooth", "Interpolate between the shaded micropolygon vertices "
                "(RenderMan's usual)"),
               ("constant", "Constant", "One value a micropolygon, the shader's at its centre "
                "(blocky at Shading Rate 1; no closer to Cycles than Smooth at 0.1 or finer)")])
    export_noise_resolution: IntProperty(
        name="Noise Texels", default=0, min=0, max=4096,
        description="Texels of the baked noise along the map's longer side, 256..4096 "
                    "(0 = 4 a pixel of the image, at most 2048); finer bakes more of the "
                    "crossover noise as Cycles' pattern, which shows near the camera")
    export_pixel_samples: IntProperty(
        name="Pixel Samples", default=0, min=0, max=64,
        description="RenderMan PixelSamples of the picture, N x N a pixel, 1..64 (0 = from "
                    "the image's samples, the square root rounded up); 12 matches Cycles' "
                    "layer edges closer for about 1.1-1.3x Aqsis's time")
    export_pixel_filter: EnumProperty(
        name="Pixel Filter", default="mitchell",
        description="How Aqsis's samples become pixels",
        items=[("mitchell", "Mitchell", "Aqsis's Mitchell 2x2, the nearest of its filters to "
                "Cycles'"),
               ("cycles", "Cycles", "Cycles' Blackman-Harris 1.5 px: Aqsis renders 4x finer "
                "with a box and Export and Render filters the picture down (layer edges "
                "nearer Cycles')")])
    maps_dir: StringProperty(name="Maps Folder", description="Folder for Export Maps: height, "
                             "flow, curvature, aspect, exposure EXRs and the layer weights "
                             "(// = the .blend's folder; ~/RTC Terrain until it is saved)",
                             subtype="DIR_PATH", default="//maps/", options=_BLEND_RELATIVE)
    maps_overwrite: BoolProperty(name="Overwrite", description="Replace existing map files",
                                 default=False)
    coverage_preview: BoolProperty(name="Coverage Preview", options={"HIDDEN"}, default=False,
                                   description="The selected layer's coverage is shown")
    coverage_restore: StringProperty(options={"HIDDEN"}, default="",
                                     description="What the coverage preview changed (JSON)")

    @property
    def active_layer(self):
        i = self.active_layer_index
        return self.layers[i] if 0 <= i < len(self.layers) else None


classes = (
    RTC_NoiseSettings,
    RTC_BumpSettings,
    RTC_ConditionSettings,
    RTC_LayerItem,
    *GENERATOR_PARAM_CLASSES,
    RTC_GeneratorSettings,
    RTC_ErosionSettings,
    RTC_TerrainSettings,
    RTC_CameraSettings,
    RTC_SunSettings,
    RTC_AmbientSettings,
    RTC_ImageSettings,
    RTC_SkySettings,
    RTC_HazeSettings,
    RTC_WaterSettings,
    RTC_CloudSettings,
    RTC_EffectsSettings,
    RTC_SceneSettings,
)


def register_scene_property():
    bpy.types.Scene.rtc = PointerProperty(type=RTC_SceneSettings, name="RTC Terrain")


def unregister_scene_property():
    if hasattr(bpy.types.Scene, "rtc"):
        del bpy.types.Scene.rtc
