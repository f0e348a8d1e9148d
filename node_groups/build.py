"""One call from a scene description to a renderable Blender scene.

:func:`build_scene` reads → checks → creates (the glTF importer's order):

1. check the scene (``validate_scene``), load or generate the heightmap at
   full resolution and decimate it (``terrain.decimate``, which also measures
   the RMS height error), compile the layer tree (``plan_for``) and the
   lighting (``lighting_for``) — all numpy, no bpy. Every bad input fails
   here, with the model's :class:`~..terrain_model.errors.RTCError`
   subclasses, before Blender's data is touched;
2. then create, in this order: the terrain material ("RTC Terrain",
   ``shading="lit"``, ambient from the lighting — none with a physical sky,
   which lights the terrain itself), the terrain object ("RTC Terrain"),
   camera, sun, world, the effects the scene asks for (``effects.py``:
   physical sky in the world, haze blend in the materials or a haze volume,
   water plane) and render settings (a glossy bounce only with water).
   Effect objects of an earlier build that the scene no longer asks for are
   removed.

If anything in step 2 raises, every datablock created since the build began
is removed again (the pre-existing ones were only refilled in place), so a
failed build leaves no half-built objects; the exception propagates.

Rebuilding the same scene leaves exactly one RTC camera, sun, world, terrain
object and material, and no orphaned RTC datablocks.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import bpy
from mathutils import Vector

from ..terrain_model.effects import EffectsPlan, plan_effects
from ..terrain_model.errors import FieldError, SceneValidationError
from ..terrain_model import dicing, memory
from ..terrain_model.heightmap import Heightmap
from ..terrain_model.plan import ScenePlan
from ..terrain_model.scene import Scene, validate_scene
from ..terrain_model.terrain import lighting_for, load_terrain, plan_for
from . import adaptive as _adaptive
from . import effects as _effects
from . import field_textures as _field_textures
from . import mesh as _mesh
from .datablocks import PREFIX, is_rtc, remove_unused_rtc_groups, tag
from .rollback import rollback_on_error
from .scene_setup import setup_camera, setup_render, setup_sun, setup_world

__all__ = ["BuildResult", "build_scene", "load_scene_terrain", "terrain_method", "purge_rtc_orphans",
           "TERRAIN_NAME", "MATERIAL_NAME"]

TERRAIN_NAME = "RTC Terrain"
MATERIAL_NAME = "RTC Terrain"

@dataclass
class BuildResult:
    """What :func:`build_scene` made."""

    terrain: object
    """bpy.types.Object "RTC Terrain"."""
    material: object
    """bpy.types.Material "RTC Terrain"."""
    camera: object
    sun: object
    world: object
    heightmap: Heightmap
    """The (decimated) heightmap the mesh was built from."""
    plan: ScenePlan
    decimation_rms_m: float = 0.0
    """RMS height error of the decimation (metres; 0 without)."""
    warnings: list = field(default_factory=list)
    effects: EffectsPlan | None = None
    """The compiled effects section (sky, haze, water: None when off)."""
    water: object = None
    """bpy.types.Object "RTC Water", or None."""
    haze: object = None
    """bpy.types.Object "RTC Haze" (volume haze), or None."""
    clouds: object = None
    """bpy.types.Object "RTC Clouds" (the cloud plane, ``node_groups.clouds``), or None."""

    @property
    def terrain_object(self):
        """Alias of :attr:`terrain`."""
        return self.terrain


#: What to lower when a build would not fit, in the scene file's and the sidebar's words.
_LOWER = {
    "scene": {"full": 'lower terrain.subdivision_render or set terrain.mesh = "adaptive" (or '
                      '"auto")',
              "adaptive": "lower image.width/height or set terrain.decimate"},
    "panel": {"full": "lower Terrain › Render Subdivision or set Terrain › Mesh to Adaptive "
                      "(or Auto)",
              "adaptive": "lower the image size (Render › Resolution) or raise Terrain › "
                          "Decimate"},
}


def terrain_method(hm: Heightmap, terrain, width_px: int, height_px: int,
                   method: str | None = None, words: str = "scene", scene: Scene | None = None):
    """(mesh method, memory estimate, notes) for building ``hm`` as ``terrain`` (a
    TerrainSpec) asks, rendered at ``width_px × height_px`` (``scene``: its camera, for the
    adaptive mesh's micropolygons); ``method`` overrides the scene.
    Raises ``MemoryBudgetError`` (in the scene file's or the sidebar's ``words``) when the
    build would not fit."""
    mode = {"vertices": "full", "displace": "full", "adaptive": "adaptive"}.get(method) \
        or terrain.mesh
    b = memory.budget()
    mp = (lambda: dicing.micropolygons(scene, hm, width_px, height_px)) if scene is not None \
        else None
    est = memory.choose_mesh(mode, hm.rows, hm.cols, terrain.subdivision_render, width_px,
                             height_px, b, mp, _adaptive.EXPERIMENTAL)
    where = "terrain.mesh" if words == "scene" else "Terrain › Mesh"
    memory.check_fits(est, where, b, lower=_LOWER[words][est.method])
    notes = []
    if mode == "auto" and est.method == "adaptive":
        full = memory.estimate(hm.rows, hm.cols, terrain.subdivision_render, width_px,
                               height_px, "full")
        notes.append(f"terrain.mesh: adaptive — the full mesh would need about "
                     f"{full.describe()}; a coarse mesh displaced by the heights, diced per "
                     f"pixel, needs about {est.describe()}")
    if method is None:
        method = "vertices" if est.method == "full" else "adaptive"
    return method, est, notes


def load_scene_terrain(scene: Scene) -> tuple[Heightmap, float]:
    """The scene's heightmap, decimated as the scene asks, and the RMS error (metres)."""
    hm = load_terrain(scene)
    return hm, (hm.decimation.rms_m if hm.decimation is not None else 0.0)


def purge_rtc_orphans() -> list[str]:
    """Remove RTC-tagged datablocks that nothing uses (repeats until stable); their names."""
    removed = list(remove_unused_rtc_groups())
    while True:
        victims = []
        for name in ("meshes", "materials", "lights", "cameras", "images", "worlds", "textures"):
            coll = getattr(bpy.data, name)
            victims += [(coll, i) for i in coll
                        if is_rtc(i) and i.name.startswith(PREFIX) and i.users == 0
                        and not i.use_fake_user]
        if not victims:
            break
        for coll, i in victims:
            removed.append(i.name)
            coll.remove(i)
        removed += remove_unused_rtc_groups()
    return removed


def _plan(scene: Scene, hm: Heightmap) -> ScenePlan:
    try:
        return plan_for(scene, hm)
    except FieldError as exc:        # e.g. layers[0].enabled: the base layer cannot be disabled
        raise SceneValidationError(exc.field, "", exc.reason, scene.source_dir) from None
    except ValueError as exc:
        raise SceneValidationError("layers", "", str(exc), scene.source_dir) from None


def _material(plan: ScenePlan, ambient_rgb, material_builder):
    if material_builder is None:
        from .material import build_terrain_material as material_builder
    old = bpy.data.materials.get(MATERIAL_NAME)
    mat = material_builder(plan, name=MATERIAL_NAME, ambient_rgb=ambient_rgb, shading="lit")
    if old is not None and mat is not old:
        # the builder made a new datablock: move every user over, drop the old one
        old.user_remap(mat)
        bpy.data.materials.remove(old)
        mat.name = MATERIAL_NAME
    tag(mat)
    # whatever builder made it: its ambient emission is no light (material.no_light_sampling)
    from .material import no_light_sampling

    no_light_sampling(mat)
    return mat


def build_scene(scene_spec: Scene, bpy_scene=None, *, samples: int | None = None,
                resolution: tuple | None = None, method: str | None = None,
                diffuse_bounces: int | None = None, material_builder=None,
                heightmap: Heightmap | None = None) -> BuildResult:
    """Build (or rebuild in place) the whole scene; see the module docstring.

    Parameters
    ----------
    scene_spec : Scene
        A scene, e.g. from ``scene_io.load_scene`` (relative heightmap paths
        resolve against ``scene_spec.source_dir``).
    bpy_scene : bpy.types.Scene, optional
        Default: the context scene.
    samples, resolution : optional
        Override the image section (``resolution`` = (width, height) pixels).
    method : {"vertices", "displace", "adaptive"}, optional
        Terrain mesh method (``mesh.build_terrain_object``). Default: the scene's
        ``terrain.mesh`` — "full" = "vertices", "adaptive", or "auto": the full mesh when
        its estimated memory fits (``terrain_model.memory``), else "adaptive".
    diffuse_bounces : int, optional
        Light path override (``scene_setup.setup_render``; default 1).
    material_builder : callable, optional
        Replaces ``material.build_terrain_material`` (same signature) — for tests.
    heightmap : Heightmap, optional
        Use this terrain instead of loading/generating ``scene_spec.terrain``
        (taken as is: no decimation, RMS 0) — for tests such as the hard-case
        matrix, like ``rsl_export.export_scene(heightmap=...)``.

    Raises
    ------
    RTCError (``terrain_model.errors``)
        Bad scene fields (``SceneValidationError``), unreadable or invalid
        heightmaps (``HeightmapError``), bad generator parameters, a build that
        would not fit in memory (``memory.MemoryBudgetError``) — raised before
        anything is created.
    """
    # ---- read and check: numpy only -------------------------------------------------
    validate_scene(scene_spec, scene_spec.source_dir)
    if samples is not None and (isinstance(samples, bool) or int(samples) < 1):
        raise SceneValidationError("samples", samples, "must be an integer ≥ 1")
    if resolution is not None and (len(resolution) != 2 or min(int(v) for v in resolution) < 1):
        raise SceneValidationError("resolution", resolution, "must be (width, height) ≥ 1")
    hm, rms = load_scene_terrain(scene_spec) if heightmap is None else (heightmap, 0.0)
    _mesh._check_shape(hm)
    # the octave footprint caps are for the pixels rendered: plan at the overriding resolution
    plan = _plan(scene_spec if resolution is None else dataclasses.replace(
        scene_spec, image=dataclasses.replace(scene_spec.image, width=int(resolution[0]),
                                              height=int(resolution[1]))), hm)
    lighting = lighting_for(scene_spec)
    fx = plan_effects(scene_spec, hm)
    # a physical sky lights the terrain itself: the layers' ambient emission would count it twice
    ambient_rgb = (0.0, 0.0, 0.0) if fx.world_lights else tuple(float(v) for v in lighting.ambient)
    warnings = list(dict.fromkeys([*hm.notes, *plan.warnings]))
    t = scene_spec.terrain
    width, height = resolution or (scene_spec.image.width, scene_spec.image.height)
    method, _est, notes = terrain_method(hm, t, width, height, method, scene=scene_spec)
    warnings += notes
    if method == "adaptive" and plan.surface_grid is not None:
        # the displaced dicing is the surface there: no second map-sized texture for the normal
        plan = dataclasses.replace(plan, surface_grid=None)

    # ---- create: bpy ----------------------------------------------------------------
    bpy_scene = bpy_scene if bpy_scene is not None else bpy.context.scene
    with rollback_on_error():
        fields = _field_textures.ensure_field_images(plan, hm, pack=method != "adaptive")
        _field_textures.remove_field_images(keep={img.name for img in fields})
        _field_textures.ensure_surface_image(plan, hm, pack=method != "adaptive")
        material = _material(plan, ambient_rgb, material_builder)
        terrain = _mesh.build_terrain_object(
            hm, name=TERRAIN_NAME, collection=None if bpy.data.objects.get(TERRAIN_NAME)
            else bpy_scene.collection, subdivision_viewport=t.subdivision_viewport,
            subdivision_render=t.subdivision_render, method=method,
            decimation=(t.decimate, rms))
        if terrain.name not in bpy_scene.collection.all_objects:
            bpy_scene.collection.objects.link(terrain)
        _mesh.assign_material(terrain, material)
        camera = setup_camera(scene_spec, hm, bpy_scene, terrain_object=terrain)
        sun = setup_sun(scene_spec, bpy_scene, terrain_object=terrain, heightmap=hm)
        toward_sun = sun.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))
        world = setup_world(scene_spec, bpy_scene, sun_direction=tuple(toward_sun),
                            reflections=fx.water is not None, haze=fx.haze)
        water = haze = None
        wanted = _effects.effect_objects(fx)
        _effects.remove_effect_objects([n for n, want in wanted.items() if not want])
        if fx.haze is not None and fx.haze.method == "depth":
            if not _effects.add_haze_blend(material, fx.haze):
                warnings.append("effects.haze: the terrain material has no linked output; "
                                "no haze blend added")
        if fx.haze is not None and fx.haze.method == "volume":
            haze = _effects.build_haze_volume(fx.haze, bpy_scene, terrain_object=terrain)
        if fx.water is not None:
            water = _effects.build_water(fx.water, bpy_scene, terrain_object=terrain, haze=fx.haze)
        kw = {} if diffuse_bounces is None else {"diffuse_bounces": diffuse_bounces}
        warnings += setup_render(scene_spec, bpy_scene, samples=samples, resolution=resolution,
                                 glossy_bounces=1 if fx.water is not None else 0, **kw)
        clouds = None
        if fx.clouds is not None:     # after setup_render: it sets the transparent bounces
            from .clouds import build_clouds

            clouds = build_clouds(fx.clouds, bpy_scene, terrain_object=terrain, camera=camera)
        if method == "adaptive":
            _adaptive.scene_settings(bpy_scene, terrain)
        bpy_scene["rtc_scene_name"] = scene_spec.name
        bpy_scene["rtc_octaves"] = scene_spec.image.octaves
        bpy_scene["rtc_generated"] = True
    purge_rtc_orphans()
    if not math.isfinite(rms):
        rms = 0.0
    return BuildResult(terrain=terrain, material=material, camera=camera, sun=sun, world=world,
                       heightmap=hm, plan=plan, decimation_rms_m=float(rms), warnings=warnings,
                       effects=fx, water=water, haze=haze, clouds=clouds)

