"""Sky, haze and water in Cycles — built only when the scene asks for them.

Everything comes from the model's :class:`~..terrain_model.effects.EffectsPlan`
(see docs/effects.md for the choices and the measurements behind them):

* **Physical sky** (:func:`add_sky`, called by ``scene_setup.setup_world``):
  ``RTC Sky`` (Sky Texture: "Multiple Scattering" in 5.0, "Nishita" in
  4.2–4.5, Hosek-Wilkie as a last resort) → ``RTC Background`` (strength from
  the plan). Its sun is placed where the sun lamp's light comes from:
  elevation = asin(d_z), rotation = atan2(d_x, d_y) of the lamp's world
  direction d (measured: the Sky Texture's sun sits at compass azimuth
  ``sun_rotation`` — 0 north, 90° east — in Blender's x east / y north frame).
  The sky's own sun disc is off: the lamp is the sun (with shadows and the
  scene's strength), so sunlight is not counted twice.
* **Haze below the horizon** (:func:`add_horizon_haze`, both haze methods):
  the world shows the haze's radiance where the view goes below the horizon
  past the map's edge, as ground that far away would look.
* **Haze, depth blend** (:func:`add_haze_blend`): in a material, before its
  output, ``RTC Haze Mix`` = Mix Shader(1 − exp(−density · View Distance),
  surface, ``RTC Haze Emission`` of the haze's radiance), with ``RTC Haze
  Camera`` (Camera Data), ``RTC Haze Optical Depth``, ``RTC Haze
  Transmittance`` and ``RTC Haze Factor`` (Math). Applied to the terrain and
  the water material.
* **Haze, volume** (:func:`build_haze_volume`): object ``RTC Haze`` (a box
  around terrain and camera) with material ``RTC Haze``: ``RTC Haze Volume``
  (Principled Volume, density, albedo colour, isotropic; with a colour sky an
  emission of density × albedo × ambient radiance, the ambient in-scatter the
  unlit world cannot give). Not a world volume: a world volume is infinite,
  so Cycles' shadow rays towards the sun lamp cross infinite haze and the
  terrain gets no sunlight at all (measured: a lit white plane renders 0).
* **Water** (:func:`build_water`): object ``RTC Water`` (one quad over the
  whole map at the water level) with material ``RTC Water``: ``RTC Water
  BSDF`` (Principled: body colour, low roughness, IOR 1.333) and, when the
  waves have a size, ``RTC Water Coordinates`` → ``RTC Water Waves`` (Noise
  Texture) → ``RTC Water Bump``.

* **Clouds**: ``node_groups/clouds.py`` (the plane ``RTC Clouds``).

An effect that is off has no object, no node and no bounce:
:func:`remove_effect_objects` deletes a previous build's ``RTC Water`` /
``RTC Haze`` / ``RTC Clouds`` objects, and ``scene_setup.setup_render`` adds glossy bounces
only for water (``clouds.build_clouds`` the transparent bounces only for clouds).
"""

from __future__ import annotations

import math

import bpy
from mathutils import Matrix, Vector

from ..terrain_model.effects import EffectsPlan, HazePlan, SkyPlan, WaterPlan
from .datablocks import (PREFIX, active_output, get_or_create_material, is_rtc, link, new_node,
                         rgba, tag)
from .objects import get_or_create_object

__all__ = ["add_sky", "sky_type", "sky_sun_angles", "add_haze_blend", "remove_haze_blend",
           "add_horizon_haze", "HORIZON_NODES",
           "build_water", "build_haze_volume", "remove_effect_objects", "WATER_NAME", "HAZE_NAME",
           "HAZE_NODES", "SKY_MAP_RESOLUTION"]

WATER_NAME = "RTC Water"
HAZE_NAME = "RTC Haze"
#: Names of the depth-blend haze nodes in a material.
HAZE_NODES = ("RTC Haze Camera", "RTC Haze Optical Depth", "RTC Haze Transmittance",
              "RTC Haze Factor", "RTC Haze Emission", "RTC Haze Mix")
#: World importance map for the physical sky: it has no sun disc, so it is smooth and a
#: small map suffices (the default "Auto" map cost 5 s more per render, measured).
SKY_MAP_RESOLUTION = 256
#: Preferred Sky Texture types, best first (5.0 renamed/replaced "NISHITA").
SKY_TYPES = ("MULTIPLE_SCATTERING", "NISHITA", "SINGLE_SCATTERING", "HOSEK_WILKIE")


def _set(obj, attr, value) -> None:
    if hasattr(obj, attr):
        setattr(obj, attr, value)


# ---------------------------------------------------------------------------
# Sky
# ---------------------------------------------------------------------------

def sky_type(node) -> str:
    """The best Sky Texture type this Blender has (see :data:`SKY_TYPES`)."""
    items = {i.identifier for i in node.bl_rna.properties["sky_type"].enum_items}
    for t in SKY_TYPES:
        if t in items:
            return t
    return node.sky_type


def sky_sun_angles(direction_world) -> tuple[float, float]:
    """(sun_elevation, sun_rotation) in radians for a unit vector *towards* the sun (world).

    sun_rotation is the compass azimuth (clockwise from +y, the north of an
    unrotated terrain) — the Sky Texture's convention, verified by rendering
    (tests/node_groups/test_effects_cycles.py).
    """
    d = Vector(direction_world).normalized()
    elevation = math.asin(max(-1.0, min(1.0, d.z)))
    rotation = math.atan2(d.x, d.y) % (2.0 * math.pi)
    return elevation, rotation


def add_sky(tree, sky: SkyPlan, direction_world, background):
    """Feed ``background`` (a Background node) from a physical Sky Texture ``RTC Sky``."""
    node = tree.nodes.new("ShaderNodeTexSky")
    node.name = f"{PREFIX}Sky"
    node.location = (-300.0, 0.0)
    node.sky_type = sky_type(node)
    elevation, rotation = sky_sun_angles(direction_world)
    _set(node, "sun_disc", False)
    _set(node, "sun_elevation", elevation)
    _set(node, "sun_rotation", rotation)
    for attr in ("air_density", "dust_density", "aerosol_density", "ozone_density"):
        _set(node, attr, 1.0)
    if node.sky_type == "HOSEK_WILKIE" and hasattr(node, "sun_direction"):
        node.sun_direction = Vector(direction_world).normalized()
    tree.links.new(node.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = float(sky.strength)
    return node


#: Horizon haze: the background is fully haze this far below the horizon (z of the unit
#: view direction; 0.03 ≈ 1.7°), with a smooth step from the horizon down.
HORIZON_BAND = 0.03
#: World nodes of the horizon haze (colour sky / physical sky).
HORIZON_NODES = ("RTC Haze Direction", "RTC Haze Direction Z", "RTC Haze Below Horizon",
                 "RTC Haze Background", "RTC Haze Horizon")
SKY_HORIZON_NODES = ("RTC Haze Direction", "RTC Haze Direction Z", "RTC Haze Above Horizon",
                     "RTC Haze Horizon Vector", "RTC Haze Horizon Direction")
#: Physical sky in haze: below the horizon the view direction's z is raised to this.
HORIZON_Z = 0.002


def _world_node(tree, idname, name, loc, **props):
    n = tree.nodes.new(idname)
    n.name = name
    n.location = loc
    for k, v in props.items():
        setattr(n, k, v)
    return n


def add_horizon_haze(tree, haze: HazePlan, background, output, sky_node=None):
    """Below the horizon the world shows haze instead of the sky's ground.

    A map ends; beyond it the view goes below the horizon into nothing (the
    colour sky's plain colour, the physical sky's dark ground). In haze, ground
    that far away is lost in it:

    * physical sky (``sky_node``): the Sky Texture is looked up with the view
      direction's z raised to at least :data:`HORIZON_Z`, so the sky's own
      horizon colour continues downwards — no seam at the horizon;
    * colour sky: ``RTC Haze Horizon`` mixes ``background`` with ``RTC Haze
      Background`` (the haze radiance) by a smooth step of the view
      direction's z from 0 to −:data:`HORIZON_BAND`.
    """
    def node(idname, name, loc, **props):
        return _world_node(tree, idname, name, loc, **props)

    if sky_node is not None:
        tc = node("ShaderNodeTexCoord", "RTC Haze Direction", (-1100.0, 0.0))
        sep = node("ShaderNodeSeparateXYZ", "RTC Haze Direction Z", (-950.0, 0.0))
        tree.links.new(tc.outputs["Generated"], sep.inputs[0])
        up = node("ShaderNodeMath", "RTC Haze Above Horizon", (-800.0, -100.0),
                  operation="MAXIMUM")
        tree.links.new(sep.outputs["Z"], up.inputs[0])
        up.inputs[1].default_value = HORIZON_Z
        comb = node("ShaderNodeCombineXYZ", "RTC Haze Horizon Vector", (-650.0, 0.0))
        tree.links.new(sep.outputs["X"], comb.inputs["X"])
        tree.links.new(sep.outputs["Y"], comb.inputs["Y"])
        tree.links.new(up.outputs[0], comb.inputs["Z"])
        nrm = node("ShaderNodeVectorMath", "RTC Haze Horizon Direction", (-500.0, 0.0),
                   operation="NORMALIZE")
        tree.links.new(comb.outputs[0], nrm.inputs[0])
        tree.links.new(nrm.outputs["Vector"], sky_node.inputs["Vector"])
        return nrm

    tc = node("ShaderNodeTexCoord", "RTC Haze Direction", (-900.0, -300.0))
    sep = node("ShaderNodeSeparateXYZ", "RTC Haze Direction Z", (-700.0, -300.0))
    tree.links.new(tc.outputs["Generated"], sep.inputs[0])
    below = node("ShaderNodeMapRange", "RTC Haze Below Horizon", (-500.0, -300.0),
                 interpolation_type="SMOOTHSTEP")
    tree.links.new(sep.outputs["Z"], below.inputs["Value"])
    below.inputs["From Min"].default_value = 0.0
    below.inputs["From Max"].default_value = -HORIZON_BAND
    hbg = node("ShaderNodeBackground", "RTC Haze Background", (-200.0, -200.0))
    hbg.inputs["Color"].default_value = rgba(haze.radiance)
    hbg.inputs["Strength"].default_value = 1.0
    mix = node("ShaderNodeMixShader", "RTC Haze Horizon", (100.0, 0.0))
    tree.links.new(below.outputs["Result"], mix.inputs[0])
    tree.links.new(background.outputs["Background"], mix.inputs[1])
    tree.links.new(hbg.outputs["Background"], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    return mix


# ---------------------------------------------------------------------------
# Haze: depth blend in a material
# ---------------------------------------------------------------------------

def remove_haze_blend(material) -> None:
    """Take a previous :func:`add_haze_blend` out again (the surface relinked to the output)."""
    tree = material.node_tree
    mix = tree.nodes.get("RTC Haze Mix")
    if mix is not None:
        src = mix.inputs[1].links[0].from_socket if mix.inputs[1].is_linked else None
        out = active_output(tree)
        if src is not None and out is not None:
            tree.links.new(src, out.inputs["Surface"])
    for name in HAZE_NODES:
        n = tree.nodes.get(name)
        if n is not None:
            tree.nodes.remove(n)


def add_haze_blend(material, haze: HazePlan) -> bool:
    """Blend ``material``'s surface towards the haze by 1 − exp(−density·View Distance).

    Idempotent (an earlier blend is replaced). Returns False (and changes
    nothing) when the material has no active output with a linked Surface.
    """
    remove_haze_blend(material)
    tree = material.node_tree
    out = active_output(tree)
    if out is None or not out.inputs["Surface"].is_linked:
        return False
    surface = out.inputs["Surface"].links[0].from_socket
    x, y = out.location.x, out.location.y
    out.location = (x + 900.0, y)

    def node(idname, name, dx, dy, **props):
        return new_node(tree, idname, name, (x + dx, y + dy), rtc_tag=True, **props)

    cam = node("ShaderNodeCameraData", "RTC Haze Camera", 0.0, -300.0)
    tau = node("ShaderNodeMath", "RTC Haze Optical Depth", 180.0, -300.0, operation="MULTIPLY")
    link(tree, cam.outputs["View Distance"], tau.inputs[0])
    tau.inputs[1].default_value = -float(haze.density)
    trans = node("ShaderNodeMath", "RTC Haze Transmittance", 360.0, -300.0, operation="EXPONENT")
    link(tree, tau.outputs[0], trans.inputs[0])
    fac = node("ShaderNodeMath", "RTC Haze Factor", 540.0, -300.0, operation="SUBTRACT")
    fac.inputs[0].default_value = 1.0
    link(tree, trans.outputs[0], fac.inputs[1])
    em = node("ShaderNodeEmission", "RTC Haze Emission", 540.0, -120.0)
    em.inputs["Color"].default_value = rgba(haze.radiance)
    em.inputs["Strength"].default_value = 1.0
    mix = node("ShaderNodeMixShader", "RTC Haze Mix", 720.0, 0.0)
    link(tree, fac.outputs[0], mix.inputs[0])
    link(tree, surface, mix.inputs[1])
    link(tree, em.outputs[0], mix.inputs[2])
    link(tree, mix.outputs[0], out.inputs["Surface"])
    from .material import no_light_sampling

    no_light_sampling(material)
    return True


# ---------------------------------------------------------------------------
# Objects: water plane, haze box
# ---------------------------------------------------------------------------

def _effect_object(name: str, bpy_scene):
    """The RTC mesh object ``name`` (created if missing; one of RTC's own) in the scene."""
    return get_or_create_object(name, "MESH", bpy_scene.collection, own_only=True)


def _fill_mesh(mesh, verts, faces) -> None:
    mesh.clear_geometry()
    mesh.from_pydata([tuple(float(c) for c in v) for v in verts], [], faces)
    mesh.update()


def _assign(obj, material) -> None:
    obj.data.materials.clear()
    obj.data.materials.append(material)


def _fresh_material(name: str):
    mat, _ = get_or_create_material(name)
    mat.node_tree.nodes.clear()
    return mat


def _terrain_matrix(terrain_object) -> Matrix:
    return terrain_object.matrix_world.copy() if terrain_object is not None else Matrix.Identity(4)


def build_water(water: WaterPlan, bpy_scene, *, terrain_object=None, haze: HazePlan | None = None):
    """The water plane ``RTC Water`` and its material (see the module docstring)."""
    obj = _effect_object(WATER_NAME, bpy_scene)
    hx, hy = water.half_extent_m
    _fill_mesh(obj.data, [(-hx, -hy, 0.0), (hx, -hy, 0.0), (hx, hy, 0.0), (-hx, hy, 0.0)],
               [(0, 1, 2, 3)])
    obj.matrix_world = _terrain_matrix(terrain_object) @ Matrix.Translation((0.0, 0.0, water.level_m))
    mat = _fresh_material(WATER_NAME)
    tree = mat.node_tree

    def node(idname, name, loc, **props):
        return new_node(tree, idname, name, loc, rtc_tag=True, **props)

    bsdf = node("ShaderNodeBsdfPrincipled", "RTC Water BSDF", (0.0, 0.0))
    bsdf.inputs["Base Color"].default_value = rgba(water.colour)
    bsdf.inputs["Roughness"].default_value = float(water.roughness)
    bsdf.inputs["IOR"].default_value = float(water.ior)
    bsdf.inputs["Metallic"].default_value = 0.0
    if water.wave_size_m > 0:
        tc = node("ShaderNodeTexCoord", "RTC Water Coordinates", (-800.0, -300.0))
        noise = node("ShaderNodeTexNoise", "RTC Water Waves", (-600.0, -300.0))
        link(tree, tc.outputs["Object"], noise.inputs["Vector"])
        noise.inputs["Scale"].default_value = float(water.wave_frequency)
        noise.inputs["Detail"].default_value = 3.0
        noise.inputs["Roughness"].default_value = 0.5
        bump = node("ShaderNodeBump", "RTC Water Bump", (-300.0, -300.0))
        link(tree, noise.outputs["Fac"], bump.inputs["Height"])
        bump.inputs["Distance"].default_value = float(water.wave_size_m)
        bump.inputs["Strength"].default_value = 1.0
        if "Filter Width" in bump.inputs:
            bump.inputs["Filter Width"].default_value = 0.1
        link(tree, bump.outputs["Normal"], bsdf.inputs["Normal"])
    out = node("ShaderNodeOutputMaterial", "RTC Water Output", (400.0, 0.0), target="ALL")
    out.is_active_output = True
    link(tree, bsdf.outputs[0], out.inputs["Surface"])
    if haze is not None and haze.method == "depth":
        add_haze_blend(mat, haze)
    tag(mat)
    _assign(obj, mat)
    return obj


def build_haze_volume(haze: HazePlan, bpy_scene, *, terrain_object=None):
    """The haze box ``RTC Haze`` (volume method) and its material."""
    obj = _effect_object(HAZE_NAME, bpy_scene)
    (x0, y0, z0), (x1, y1, z1) = haze.box_min, haze.box_max
    verts = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
             (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    _fill_mesh(obj.data, verts, faces)
    obj.matrix_world = _terrain_matrix(terrain_object)
    obj.display_type = "WIRE"
    obj.hide_select = True
    mat = _fresh_material(HAZE_NAME)
    tree = mat.node_tree
    vol = new_node(tree, "ShaderNodeVolumePrincipled", "RTC Haze Volume", (0.0, 0.0), rtc_tag=True)
    vol.inputs["Color"].default_value = rgba(haze.albedo)
    vol.inputs["Density"].default_value = float(haze.density)
    vol.inputs["Anisotropy"].default_value = 0.0
    if any(float(v) > 0 for v in haze.ambient_inscatter):
        vol.inputs["Emission Strength"].default_value = float(haze.density)
        vol.inputs["Emission Color"].default_value = rgba(haze.ambient_inscatter)
    out = new_node(tree, "ShaderNodeOutputMaterial", "RTC Haze Output", (300.0, 0.0),
                   rtc_tag=True, target="ALL")
    out.is_active_output = True
    link(tree, vol.outputs[0], out.inputs["Volume"])
    mc = getattr(mat, "cycles", None)
    if mc is not None:
        _set(mc, "homogeneous_volume", True)       # 4.2–4.4; 5.0 detects it
        _set(mc, "volume_sampling", "MULTIPLE_IMPORTANCE")
    tag(mat)
    _assign(obj, mat)
    return obj


def remove_effect_objects(names) -> list[str]:
    """Delete the RTC objects ``names`` (e.g. an effect switched off); their data is purged
    later by ``build.purge_rtc_orphans``. Returns the names removed."""
    removed = []
    for name in names:
        obj = bpy.data.objects.get(name)
        if obj is not None and is_rtc(obj):
            bpy.data.objects.remove(obj)
            removed.append(name)
    return removed


def effect_objects(effects: EffectsPlan) -> dict:
    """Which effect objects a plan needs: {name: wanted}."""
    from .clouds import CLOUDS_NAME

    return {WATER_NAME: effects.water is not None,
            HAZE_NAME: effects.haze is not None and effects.haze.method == "volume",
            CLOUDS_NAME: getattr(effects, "clouds", None) is not None}
