"""The cloud layer in Cycles: one large plane at the altitude (issue 18, docs/effects.md "Clouds").

Everything comes from the model's :class:`~..terrain_model.effects.CloudPlan`:

* object ``RTC Clouds``: one quad [−R, R]² (``half_extent_m``: the camera sees it down to
  0.25° above/below the horizon, and it covers twice the sun-shadow footprint of the map) at
  the altitude, carried by the terrain object's transform (like the water);
* material ``RTC Clouds``:

  - ``RTC Clouds Coordinates`` (Texture Coordinate › Object: terrain-local metres) →
    ``RTC Clouds Shift`` (+ (−wind, 0)) → ``RTC Clouds Scale`` (× (1/feature size, …, 0)) →
    ``RTC Clouds Offset`` (+ the seed's offset) → ``RTC Clouds Noise`` (Noise Texture, 3-D
    fBm, Detail 4, Roughness 0.5, Lacunarity 2, normalised: ``noise.noise_texture_fac``) →
    ``RTC Clouds Alpha`` (Map Range, smooth step edge0 → edge1): the reference's alpha;
  - ``RTC Clouds Edge`` (Separate XYZ) → ``RTC Clouds |x|``/``|y|`` → ``RTC Clouds Reach``
    (maximum) → ``RTC Clouds Fade`` (Map Range, smooth step from 1 at ``fade_start_m`` to 0
    at R);
  - ``RTC Clouds Faded`` (alpha × fade) → ``RTC Clouds Opacity`` (× (1 − exp(−density)));
  - ``RTC Clouds Mix`` = Mix Shader(opacity, ``RTC Clouds Transparent``, the lit cloud:
    ``RTC Clouds Scatter`` = ½ ``RTC Clouds Diffuse`` + ½ ``RTC Clouds Translucent`` in the
    cloud colour, plus ``RTC Clouds Ambient`` (Emission of colour × ambient) with the colour
    sky, whose world lights nothing).

With ``method = "volume"`` the object is a closed slab [−R, R]² × [0, thickness] above the
altitude and the material a Principled Volume (colour = the cloud colour, density alpha ·
fade · density / thickness): vertical optical depth alpha · density, self-shadowed and lit
by the sun as a volume (single scattering), at a volume's cost (``bench_effects.py``).

The plane (or slab) is invisible to diffuse bounces (camera, glossy and shadow rays see it).
The sun lamp's shadow rays pass the transparent part: the ground gets 1 − opacity of the
sunlight where its sun ray crosses the layer — the model's transmittance, with Cycles' own
soft shadows from the sun's angular size. That needs transparent bounces
(:data:`TRANSPARENT_BOUNCES`; the plain build has 0) and a camera clip end beyond the
plane's far corner (:func:`build_clouds` raises it).
"""

from __future__ import annotations

import math

from mathutils import Matrix

from ..terrain_model.effects import (CLOUD_DETAIL, CLOUD_LACUNARITY, CLOUD_ROUGHNESS,
                                     CloudPlan)
from .datablocks import get_or_create_material, link, new_node, rgba, tag
from .objects import get_or_create_object

__all__ = ["CLOUDS_NAME", "CLOUD_NODES", "TRANSPARENT_BOUNCES", "build_clouds",
           "cloud_alpha_socket", "cloud_opacity_socket", "clip_end_for"]

CLOUDS_NAME = "RTC Clouds"
#: Transparent bounces with clouds: a camera ray passes the plane once, a shadow ray once;
#: one spare.
TRANSPARENT_BOUNCES = 2
#: Every node of the cloud material (the ambient emission only with the colour sky).
CLOUD_NODES = ("RTC Clouds Coordinates", "RTC Clouds Shift", "RTC Clouds Scale",
               "RTC Clouds Offset", "RTC Clouds Noise", "RTC Clouds Alpha", "RTC Clouds Edge",
               "RTC Clouds |x|", "RTC Clouds |y|", "RTC Clouds Reach", "RTC Clouds Fade",
               "RTC Clouds Faded", "RTC Clouds Opacity", "RTC Clouds Transparent",
               "RTC Clouds Diffuse", "RTC Clouds Translucent", "RTC Clouds Scatter",
               "RTC Clouds Ambient", "RTC Clouds Lit", "RTC Clouds Mix", "RTC Clouds Output")


def clip_end_for(clouds: CloudPlan, scale: float = 1.0) -> float:
    """A camera clip end (world units) beyond the plane's farthest corner from the camera."""
    cx, cy, cz = clouds.camera
    r = clouds.half_extent_m
    far = math.hypot(abs(cx) + r, abs(cy) + r)
    return (math.hypot(far, abs(clouds.altitude_m - cz)) * 1.05 + 10.0) * max(scale, 1e-6)


def _material(clouds: CloudPlan):
    mat, _ = get_or_create_material(CLOUDS_NAME)
    tree = mat.node_tree
    tree.nodes.clear()

    def node(idname, name, loc, **props):
        return new_node(tree, idname, name, loc, rtc_tag=True, **props)

    tc = node("ShaderNodeTexCoord", "RTC Clouds Coordinates", (-1400.0, 200.0))
    shift = node("ShaderNodeVectorMath", "RTC Clouds Shift", (-1200.0, 200.0), operation="ADD")
    link(tree, tc.outputs["Object"], shift.inputs[0])
    shift.inputs[1].default_value = tuple(float(v) for v in clouds.shift)
    scale = node("ShaderNodeVectorMath", "RTC Clouds Scale", (-1000.0, 200.0),
                 operation="MULTIPLY")
    link(tree, shift.outputs["Vector"], scale.inputs[0])
    scale.inputs[1].default_value = (float(clouds.scale), float(clouds.scale), 0.0)
    off = node("ShaderNodeVectorMath", "RTC Clouds Offset", (-800.0, 200.0), operation="ADD")
    link(tree, scale.outputs["Vector"], off.inputs[0])
    off.inputs[1].default_value = tuple(float(v) for v in clouds.offset)
    noise = node("ShaderNodeTexNoise", "RTC Clouds Noise", (-600.0, 200.0))
    noise.noise_dimensions = "3D"
    if hasattr(noise, "noise_type"):
        noise.noise_type = "FBM"
    noise.normalize = True
    link(tree, off.outputs["Vector"], noise.inputs["Vector"])
    noise.inputs["Scale"].default_value = 1.0
    noise.inputs["Detail"].default_value = CLOUD_DETAIL
    noise.inputs["Roughness"].default_value = CLOUD_ROUGHNESS
    if "Lacunarity" in noise.inputs:
        noise.inputs["Lacunarity"].default_value = CLOUD_LACUNARITY
    noise.inputs["Distortion"].default_value = 0.0
    alpha = node("ShaderNodeMapRange", "RTC Clouds Alpha", (-400.0, 200.0),
                 interpolation_type="SMOOTHSTEP", clamp=True)
    link(tree, noise.outputs["Fac"], alpha.inputs["Value"])
    alpha.inputs["From Min"].default_value = float(clouds.edge0)
    alpha.inputs["From Max"].default_value = float(clouds.edge1)
    alpha.inputs["To Min"].default_value = 0.0
    alpha.inputs["To Max"].default_value = 1.0

    sep = node("ShaderNodeSeparateXYZ", "RTC Clouds Edge", (-1200.0, -100.0))
    link(tree, tc.outputs["Object"], sep.inputs[0])
    ax = node("ShaderNodeMath", "RTC Clouds |x|", (-1000.0, -50.0), operation="ABSOLUTE")
    link(tree, sep.outputs["X"], ax.inputs[0])
    ay = node("ShaderNodeMath", "RTC Clouds |y|", (-1000.0, -200.0), operation="ABSOLUTE")
    link(tree, sep.outputs["Y"], ay.inputs[0])
    reach = node("ShaderNodeMath", "RTC Clouds Reach", (-800.0, -100.0), operation="MAXIMUM")
    link(tree, ax.outputs[0], reach.inputs[0])
    link(tree, ay.outputs[0], reach.inputs[1])
    fade = node("ShaderNodeMapRange", "RTC Clouds Fade", (-600.0, -100.0),
                interpolation_type="SMOOTHSTEP", clamp=True)
    link(tree, reach.outputs[0], fade.inputs["Value"])
    fade.inputs["From Min"].default_value = float(clouds.fade_start_m)
    fade.inputs["From Max"].default_value = float(clouds.half_extent_m)
    fade.inputs["To Min"].default_value = 1.0
    fade.inputs["To Max"].default_value = 0.0

    faded = node("ShaderNodeMath", "RTC Clouds Faded", (-200.0, 100.0), operation="MULTIPLY")
    link(tree, alpha.outputs["Result"], faded.inputs[0])
    link(tree, fade.outputs["Result"], faded.inputs[1])
    if clouds.method == "volume":
        return _volume_shading(mat, tree, node, clouds, faded.outputs[0])
    opacity = node("ShaderNodeMath", "RTC Clouds Opacity", (0.0, 100.0), operation="MULTIPLY",
                   use_clamp=True)
    link(tree, faded.outputs[0], opacity.inputs[0])
    opacity.inputs[1].default_value = float(clouds.opacity_max)

    clear = node("ShaderNodeBsdfTransparent", "RTC Clouds Transparent", (0.0, -100.0))
    clear.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    diff = node("ShaderNodeBsdfDiffuse", "RTC Clouds Diffuse", (0.0, -250.0))
    diff.inputs["Color"].default_value = rgba(clouds.colour)
    trans = node("ShaderNodeBsdfTranslucent", "RTC Clouds Translucent", (0.0, -400.0))
    trans.inputs["Color"].default_value = rgba(clouds.colour)
    scatter = node("ShaderNodeMixShader", "RTC Clouds Scatter", (200.0, -300.0))
    scatter.inputs[0].default_value = 0.5
    link(tree, diff.outputs[0], scatter.inputs[1])
    link(tree, trans.outputs[0], scatter.inputs[2])
    lit = scatter.outputs[0]
    if any(float(v) > 0 for v in clouds.ambient):
        amb = node("ShaderNodeEmission", "RTC Clouds Ambient", (200.0, -500.0))
        amb.inputs["Color"].default_value = rgba(clouds.ambient)
        amb.inputs["Strength"].default_value = 1.0
        add = node("ShaderNodeAddShader", "RTC Clouds Lit", (400.0, -350.0))
        link(tree, scatter.outputs[0], add.inputs[0])
        link(tree, amb.outputs[0], add.inputs[1])
        lit = add.outputs[0]
    mix = node("ShaderNodeMixShader", "RTC Clouds Mix", (600.0, 0.0))
    link(tree, opacity.outputs[0], mix.inputs[0])
    link(tree, clear.outputs[0], mix.inputs[1])
    link(tree, lit, mix.inputs[2])
    out = node("ShaderNodeOutputMaterial", "RTC Clouds Output", (800.0, 0.0), target="ALL")
    out.is_active_output = True
    link(tree, mix.outputs[0], out.inputs["Surface"])
    from .material import no_light_sampling

    no_light_sampling(mat)
    for attr, value in (("blend_method", "HASHED"), ("shadow_method", "HASHED")):
        if hasattr(mat, attr):                      # EEVEE's viewport (4.2+); Cycles ignores it
            try:
                setattr(mat, attr, value)
            except (TypeError, AttributeError):
                pass
    tag(mat)
    return mat


def _volume_shading(mat, tree, node, clouds: CloudPlan, faded):
    """``method = "volume"``: a Principled Volume in the cloud colour whose density is
    alpha · fade · density / thickness, so a vertical ray through the slab sees the optical
    depth alpha · density (transmittance exp(−alpha·density); the plane's 1 − alpha·(1 −
    e^−density) is the same where alpha is 0 or 1)."""
    sigma = node("ShaderNodeMath", "RTC Clouds Extinction", (0.0, 100.0), operation="MULTIPLY")
    link(tree, faded, sigma.inputs[0])
    sigma.inputs[1].default_value = float(clouds.density) / max(float(clouds.thickness_m), 1e-6)
    vol = node("ShaderNodeVolumePrincipled", "RTC Clouds Volume", (300.0, 0.0))
    vol.inputs["Color"].default_value = rgba(clouds.colour)
    link(tree, sigma.outputs[0], vol.inputs["Density"])
    out = node("ShaderNodeOutputMaterial", "RTC Clouds Output", (600.0, 0.0), target="ALL")
    out.is_active_output = True
    link(tree, vol.outputs[0], out.inputs["Volume"])
    tag(mat)
    return mat


def cloud_alpha_socket(material):
    """The cloud material's coverage output (alpha, before fade and density) — for tests."""
    return material.node_tree.nodes["RTC Clouds Alpha"].outputs["Result"]


def cloud_opacity_socket(material):
    """The cloud material's opacity output — for tests."""
    return material.node_tree.nodes["RTC Clouds Opacity"].outputs[0]


def build_clouds(clouds: CloudPlan, bpy_scene, *, terrain_object=None, camera=None):
    """The plane ``RTC Clouds`` and its material (module docstring); sets the scene's
    transparent bounces and raises ``camera``'s clip end to see the whole plane."""
    obj = get_or_create_object(CLOUDS_NAME, "MESH", bpy_scene.collection, own_only=True)
    r = float(clouds.half_extent_m)
    mesh = obj.data
    mesh.clear_geometry()
    if clouds.method == "volume":           # a closed slab from the altitude up
        t = float(clouds.thickness_m)
        verts = [(x, y, z) for z in (0.0, t) for x, y in ((-r, -r), (r, -r), (r, r), (-r, r))]
        faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6),
                 (3, 0, 4, 7)]
        mesh.from_pydata(verts, [], faces)
    else:
        mesh.from_pydata([(-r, -r, 0.0), (r, -r, 0.0), (r, r, 0.0), (-r, r, 0.0)], [],
                         [(0, 1, 2, 3)])
    mesh.update()
    world = terrain_object.matrix_world.copy() if terrain_object is not None else Matrix.Identity(4)
    obj.matrix_world = world @ Matrix.Translation((0.0, 0.0, float(clouds.altitude_m)))
    obj.hide_select = True
    # seen by the camera, in reflections and by shadow rays, not by diffuse bounces: the colour
    # sky's world lights nothing, and a cloud lighting the terrain only through its bounce
    # rays is noise (measured: the lake's terrain noise 0.031 → 0.020 at 4 spp, against 0.018
    # without clouds; docs/effects.md "Clouds")
    obj.visible_diffuse = False
    mat = _material(clouds)
    mesh.materials.clear()
    mesh.materials.append(mat)
    c = bpy_scene.cycles
    c.transparent_max_bounces = max(int(c.transparent_max_bounces), TRANSPARENT_BOUNCES)
    if camera is not None and camera.type == "CAMERA":
        scale = max(world.to_scale()) if terrain_object is not None else 1.0
        camera.data.clip_end = max(float(camera.data.clip_end), clip_end_for(clouds, scale))
    return obj
