"""The terrain material: a ``ScenePlan`` compiled into Cycles shader nodes.

Layout of the material node tree (every RTC node is named ``"RTC …"`` and
tagged ``rtc_generated``; layer i is the i-th layer in pre-order):

* ``RTC Terrain Inputs`` — one "RTC Terrain Inputs" group node: Position,
  Height, Slope, Normal in object space;
* per layer i, the colour Ct: ``RTC L<i> Colour`` (an RGB node) when
  ``lp.constant_colour``, else ``RTC L<i> Four Colour`` fed by up to three
  ``RTC L<i> Colour T<k>`` Turbulence group nodes (a ``None`` turbulence leaves
  its T socket at 0 and has no node);
* per layer, the closure:
  - ``shading="lit"``: ``RTC L<i> Diffuse`` (Diffuse BSDF, roughness 0) with
    colour Kd·Ct (``RTC L<i> Kd``, Vector Math Scale) and, only with bump,
    normal from ``RTC L<i> Bump`` (the "RTC Bump" group, Height from
    ``RTC L<i> Bump T``, Size = ``BumpPlan.distance_m``); plus, where
    Ka·ambient_rgb ≠ 0, an ``RTC L<i> Ambient Emission`` of Ct·(Ka·ambient_rgb)
    (``RTC L<i> Ambient``, Vector Math Multiply) added with ``RTC L<i> Lit``
    (Add Shader). This emission *is* the RSL ambient term ``Ka·ambient()``: the
    world must then light the terrain for the camera only (no diffuse world
    light), which the scene set-up arranges;
  - ``shading="unlit"``: ``RTC L<i> Unlit``, an Emission of Ct with strength 1,
    so the Combined pass shows the tree-resolved unlit colour (tests);
* where a layer reads the smooth normal (slope or aspect limits; ``plan.surface_grid``),
  the B-spline surface's normal and slope (:func:`surface_normal`, nodes ``RTC Surface
  …``) replace the Terrain Inputs' mesh normal for the masks and the AOVs, so a layer's
  edge does not move with the mesh's subdivision; and they read it at the surface's point
  along the ray (:func:`surface_point`, ``RTC Surface Hit …``: a Newton and a secant step
  from the facet's hit point), as do the masks' height, fields and crossover noise;
* per analysis field the plan reads (``plan.fields``), ``RTC Field <name>``: its image
  (``field_textures``) at the object position (:func:`field_lookup`), shared by every
  Resolve group that reads it (AOV ``rtc_field_<name>``);
* per non-root layer with limits, the mask M_L: ``RTC L<i> Resolve`` (an "RTC
  Resolve …" group), its crossover noise from ``RTC L<i> Cross T``; the
  effective mask ``RTC L<i> Eff`` = M_L × M_eff(parent) (Math Multiply; not
  built when the parent is the root or either factor is the constant 1);
* composition in pre-order: result = root closure, then for each later layer
  ``RTC L<i> Mix`` = Mix Shader(Fac = M_eff, A = result, B = closure) — Cycles
  then skips a layer's whole branch where its weight is 0 (design-notes §1);
* with a near/far octave split (``plan.far``, ``image.octaves = "near_far"``): per level k
  ``RTC Split <k>`` (Map Range, smoothstep of ``RTC Split Distance``'s View Distance from
  the level's start to its end, 0 nearer, 1 beyond) and, per layer whose octaves change at
  level k, its colour and closure for that level (the same nodes named ``RTC L<i> … Far<k>``)
  nested by ``RTC L<i> Near Far <k>`` (Mix Shader, Fac = the split: the stage before, then
  the level's) — Cycles skips a side whose weight is 0, so each shading point pays for one
  stage, two in a band;
* ``RTC Output`` (Material Output, active).

With ``aov_outputs=True`` Shader AOV Output nodes (``RTC AOV <name>``) write
``rtc_pos`` (colour: object position), ``rtc_nrm`` (colour: object unit
normal), ``rtc_height``, ``rtc_slope``, per layer ``rtc_colour_<i>`` (colour
Ct), ``rtc_mask_<i>``, ``rtc_eff_<i>``, per turbulence ``rtc_t_<i>_<slot>``
(slot numbers of ``terrain_model.plan``: 0–2 colour, 3 bump, 4 crossover) and,
lit with bump, ``rtc_bump_<i>`` (colour: the Bump output turned into object
space and normalised). :func:`declare_aovs` declares them on a view layer.
Cycles evaluates AOV dependencies regardless of closure weights. The AOVs show the near
layers (a split's far nodes have none).

Rebuilds are idempotent: the same Material and the same groups are refilled
in place (never ``.001`` copies), each shared group once per build however
many group nodes use it (``datablocks.GroupRegistry``); RTC nodes are
replaced, the user's untagged nodes stay, and links between them and RTC
nodes are restored where the sockets still exist (what could not be restored is logged and listed in the
material's ``rtc_rebuild_report`` JSON property). RTC groups left without
users are removed.
"""

from __future__ import annotations

import json
import logging

import bpy
import numpy as np

from ..terrain_model.plan import SLOT_BUMP, SLOT_CROSSOVER, LayerPlan, ScenePlan
from .bump import GROUP_NAME as BUMP_GROUP
from .field_textures import SURFACE_IMAGE, field_image_name
from .bump import build_bump_group
from .datablocks import (PREFIX, GroupRegistry, feed, get_or_create_material, is_rtc, link,
                         new_node, remove_unused_rtc_groups, rgba, socket, tag)
from .four_colour import GROUP_NAME as FOUR_COLOUR_GROUP
from .four_colour import build_four_colour_group
from .resolve import QUANTITY_INPUTS, build_resolve_group, resolve_group_name, set_resolve_inputs
from .terrain_inputs import GROUP_NAME as TERRAIN_INPUTS_GROUP
from .terrain_inputs import build_terrain_inputs_group, slope_of_normal
from .turbulence import build_turbulence_group, set_turbulence_inputs, turbulence_group_name

log = logging.getLogger(__name__)

SHADINGS = ("lit", "unlit")
_F32 = np.float32

# Layout (node editor coordinates).
_LAYER_DY = -1000.0
_X_INPUTS = -1800.0
_X_TURB = -1300.0
_X_GROUP = -900.0
_X_SHADE = -500.0
_X_CLOSURE = -200.0
_X_MIX = 200.0


def layer_node_name(index: int, role: str) -> str:
    """Name of layer ``index``'s node for ``role`` (e.g. ``"RTC L2 Resolve"``)."""
    return f"{PREFIX}L{index} {role}"


def aov_node_name(aov: str) -> str:
    return f"{PREFIX}AOV {aov}"


class _Builder:
    def __init__(self, tree, plan: ScenePlan, ambient_rgb, shading: str, aov_outputs: bool,
                 groups: GroupRegistry, on_surface: bool = True):
        self.tree = tree
        self.on_surface = on_surface
        self.plan = plan
        self.groups = groups
        self.ambient = np.asarray(ambient_rgb, dtype=_F32).reshape(3)
        self.shading = shading
        self.aovs = aov_outputs
        self._aov_row = 0
        self._fields = {}
        self._suffix = ""          # " Far<k>" while a split level's stage is built
        self._splits = {}          # split level -> its factor socket, built once

    # -- helpers ---------------------------------------------------------
    def node(self, idname, name, location, **props):
        return new_node(self.tree, idname, name, location, rtc_tag=True, **props)

    def group_node(self, group, name, location):
        n = self.node("ShaderNodeGroup", name, location)
        n.node_tree = group
        n.label = name[len(PREFIX):]
        return n

    def name(self, lp: LayerPlan, role: str) -> str:
        """Layer ``lp``'s node name for ``role`` (`` Far`` appended in a split's far half)."""
        return layer_node_name(lp.index, role + self._suffix)

    def aov(self, aov_name, value, kind):
        """Shader AOV Output writing ``value`` (socket or constant) as COLOR or VALUE."""
        if not self.aovs or self._suffix:
            return
        n = self.node("ShaderNodeOutputAOV", aov_node_name(aov_name),
                      (900.0, -120.0 * self._aov_row), aov_name=aov_name)
        self._aov_row += 1
        n["rtc_aov_type"] = kind
        target = n.inputs["Color"] if kind == "COLOR" else n.inputs["Value"]
        if not isinstance(value, bpy.types.NodeSocket) and kind == "COLOR":
            value = rgba(value[:3])
        feed(self.tree, target, value)

    def turbulence(self, lp: LayerPlan, slot: int, tp, role: str, location):
        """Turbulence ``tp`` at the shading point: the masks' (:func:`mask_inputs`) for the
        crossover noise, the mesh's hit point for colour and bump, which do not need the
        surface's exact point (and the Bump node evaluates its input three times)."""
        g = self.groups.get(turbulence_group_name(tp.octaves), build_turbulence_group, tp.octaves)
        n = self.group_node(g, self.name(lp, role), location)
        position = self.position if slot == SLOT_CROSSOVER else self.inputs.outputs["Position"]
        link(self.tree, position, n.inputs["Vector"])
        set_turbulence_inputs(n, tp)
        out = n.outputs["Value"]
        if tp.bias != 0.0:       # the mean of the octaves a quality cap dropped
            add = self.node("ShaderNodeMath", self.name(lp, f"{role} Mean"),
                            (location[0] + 180.0, location[1]), operation="ADD")
            link(self.tree, out, add.inputs[0])
            add.inputs[1].default_value = float(tp.bias)
            out = add.outputs[0]
        self.aov(f"rtc_t_{lp.index}_{slot}", out, "VALUE")
        return out

    def field(self, name: str):
        """The analysis field ``name`` at the shading point (:func:`field_lookup`), once."""
        sock = self._fields.get(name)
        if sock is None:
            k = len(self._fields)
            sock = field_lookup(self.plan, name, self.position, self.node,
                                (_X_INPUTS, 500.0 + 260.0 * k))
            self._fields[name] = sock
            self.aov(f"rtc_field_{name}", sock, "VALUE")
        return sock

    # -- parts -----------------------------------------------------------
    def build(self):
        tree = self.tree
        g = self.groups.get(TERRAIN_INPUTS_GROUP, build_terrain_inputs_group)
        self.inputs = self.group_node(g, f"{PREFIX}Terrain Inputs", (_X_INPUTS, 0.0))
        ti = self.inputs.outputs
        self.position, self.height, self.normal, self.slope = mask_inputs(
            self.plan, ti, self.node, _X_INPUTS, self.on_surface)
        self.aov("rtc_pos", self.position, "COLOR")
        self.aov("rtc_nrm", self.normal, "COLOR")
        self.aov("rtc_height", self.height, "VALUE")
        self.aov("rtc_slope", self.slope, "VALUE")

        closures, effective = [], []
        for lp in self.plan.layers:
            y = lp.index * _LAYER_DY
            ct = self.colour(lp, y)
            self.aov(f"rtc_colour_{lp.index}", ct, "COLOR")
            closure = self.closure(lp, ct, y)
            if self.plan.far is not None and self.plan.far.differs(lp.index, lp):
                closure = self.near_far(lp, closure, y)
            closures.append(closure)
            effective.append(self.mask(lp, effective, y))

        result = closures[0]
        for lp in self.plan.layers[1:]:
            y = lp.index * _LAYER_DY
            mix = self.node("ShaderNodeMixShader", layer_node_name(lp.index, "Mix"),
                            (_X_MIX + 150.0 * lp.index, y))
            feed(tree, mix.inputs[0], effective[lp.index] if effective[lp.index] is not None
                 else 1.0)
            link(tree, result, mix.inputs[1])
            link(tree, closures[lp.index], mix.inputs[2])
            result = mix.outputs[0]
        output = self.node("ShaderNodeOutputMaterial", f"{PREFIX}Output",
                           (_X_MIX + 150.0 * len(self.plan.layers) + 200.0, 0.0), target="ALL")
        link(tree, result, output.inputs["Surface"])
        for n in tree.nodes:
            if n.bl_idname == "ShaderNodeOutputMaterial" and n != output:
                n.is_active_output = False
        output.is_active_output = True

    def split_factor(self, level: int):
        """``RTC Split <level>``: 0 nearer than the level's start, 1 beyond its end (smoothstep
        of the camera distance, clamped, so Cycles can skip either side); built once."""
        if level in self._splits:
            return self._splits[level]
        if not self._splits:
            self._distance = self.node("ShaderNodeCameraData", f"{PREFIX}Split Distance",
                                       (_X_INPUTS, 900.0)).outputs["View Distance"]
        lv = self.plan.far.levels[level - 1]
        mr = self.node("ShaderNodeMapRange", f"{PREFIX}Split {level}",
                       (_X_TURB, 900.0 + 260.0 * level),
                       interpolation_type="SMOOTHSTEP", clamp=True)
        link(self.tree, self._distance, mr.inputs["Value"])
        mr.inputs["From Min"].default_value = float(lv.start_m)
        mr.inputs["From Max"].default_value = float(lv.end_m)
        mr.inputs["To Min"].default_value = 0.0
        mr.inputs["To Max"].default_value = 1.0
        self._splits[level] = mr.outputs["Result"]
        return self._splits[level]

    def near_far(self, lp: LayerPlan, near_closure, y):
        """Layer ``lp``'s closure over its octave stages near to far (``OctaveSplit.stages``),
        nested Mix Shaders by the split factors: where a factor is 0 or 1 Cycles skips the
        side it does not weigh, so a shading point pays for one stage (two in a band)."""
        stages = self.plan.far.stages(lp.index, lp)
        closures = [near_closure]
        for level, plan_lp in stages[1:]:
            self._suffix = f" Far{level}"
            try:
                ct = self.colour(plan_lp, y - 500.0 * level)
                closures.append(self.closure(plan_lp, ct, y - 500.0 * level))
            finally:
                self._suffix = ""
        result = closures[-1]
        for k in range(len(stages) - 1, 0, -1):          # from the far end inwards
            level = stages[k][0]
            mix = self.node("ShaderNodeMixShader", layer_node_name(lp.index, f"Near Far {level}"),
                            (_X_CLOSURE + 360.0 + 120.0 * level, y))
            link(self.tree, self.split_factor(level), mix.inputs[0])
            link(self.tree, closures[k - 1], mix.inputs[1])
            link(self.tree, result, mix.inputs[2])
            result = mix.outputs[0]
        return result

    def colour(self, lp: LayerPlan, y):
        c = lp.colours_linear
        if lp.constant_colour:
            rgb = self.node("ShaderNodeRGB", self.name(lp, "Colour"), (_X_GROUP, y))
            rgb.outputs[0].default_value = rgba(c[0])
            return rgb.outputs[0]
        g = self.groups.get(FOUR_COLOUR_GROUP, build_four_colour_group)
        fc = self.group_node(g, self.name(lp, "Four Colour"), (_X_GROUP, y))
        for k in range(4):
            fc.inputs[f"C{k + 1}"].default_value = rgba(c[k])
        for k, tp in enumerate(lp.colour_turbulence):
            if tp is None:
                fc.inputs[f"T{k + 1}"].default_value = 0.0
                continue
            t = self.turbulence(lp, k, tp, f"Colour T{k + 1}", (_X_TURB, y + 250.0 - 180.0 * k))
            link(self.tree, t, fc.inputs[f"T{k + 1}"])
        return fc.outputs["Colour"]

    def closure(self, lp: LayerPlan, ct, y):
        tree = self.tree
        if self.shading == "unlit":
            em = self.node("ShaderNodeEmission", self.name(lp, "Unlit"),
                           (_X_CLOSURE, y))
            link(tree, ct, em.inputs["Color"])
            em.inputs["Strength"].default_value = 1.0
            return em.outputs[0]
        normal = None
        if lp.bump is not None:
            bt = self.turbulence(lp, SLOT_BUMP, lp.bump.turbulence, "Bump T",
                                 (_X_TURB, y - 350.0))
            g = self.groups.get(BUMP_GROUP, build_bump_group)
            bump = self.group_node(g, self.name(lp, "Bump"), (_X_GROUP, y - 350.0))
            link(tree, bt, bump.inputs["Height"])
            bump.inputs["Size"].default_value = float(lp.bump.distance_m)
            normal = bump.outputs["Normal"]
            if self.aovs and not self._suffix:
                xf = self.node("ShaderNodeVectorTransform",
                               self.name(lp, "Bump to Object"),
                               (_X_SHADE, y - 500.0), vector_type="NORMAL",
                               convert_from="WORLD", convert_to="OBJECT")
                link(tree, normal, xf.inputs[0])
                nz = self.node("ShaderNodeVectorMath", self.name(lp, "Bump Normalize"),
                               (_X_CLOSURE, y - 500.0), operation="NORMALIZE")
                link(tree, xf.outputs[0], nz.inputs[0])
                self.aov(f"rtc_bump_{lp.index}", nz.outputs["Vector"], "COLOR")
        kd = self.node("ShaderNodeVectorMath", self.name(lp, "Kd"), (_X_SHADE, y),
                       operation="SCALE")
        link(tree, ct, kd.inputs[0])
        socket(kd.inputs, "Scale").default_value = float(lp.kd)
        diffuse = self.node("ShaderNodeBsdfDiffuse", self.name(lp, "Diffuse"),
                            (_X_CLOSURE, y))
        link(tree, kd.outputs["Vector"], diffuse.inputs["Color"])
        diffuse.inputs["Roughness"].default_value = 0.0
        if normal is not None:
            link(tree, normal, diffuse.inputs["Normal"])
        ambient = (_F32(lp.ka) * self.ambient).astype(_F32)
        if not np.any(ambient > 0):
            return diffuse.outputs[0]
        amb = self.node("ShaderNodeVectorMath", self.name(lp, "Ambient"),
                        (_X_SHADE, y - 180.0), operation="MULTIPLY")
        link(tree, ct, amb.inputs[0])
        amb.inputs[1].default_value = tuple(float(v) for v in ambient)
        em = self.node("ShaderNodeEmission", self.name(lp, "Ambient Emission"),
                       (_X_CLOSURE, y - 180.0))
        link(tree, amb.outputs["Vector"], em.inputs["Color"])
        em.inputs["Strength"].default_value = 1.0
        add = self.node("ShaderNodeAddShader", self.name(lp, "Lit"),
                        (_X_CLOSURE + 180.0, y))
        link(tree, diffuse.outputs[0], add.inputs[0])
        link(tree, em.outputs[0], add.inputs[1])
        return add.outputs[0]

    def mask(self, lp: LayerPlan, effective, y):
        """Build M_L and M_eff; returns the M_eff socket (None = constant 1)."""
        tree = self.tree
        own = None
        if lp.mask_terms:
            rn = None
            if lp.crossover is not None:
                rn = self.turbulence(lp, SLOT_CROSSOVER, lp.crossover, "Cross T",
                                     (_X_TURB, y - 650.0))
            has_noise = rn is not None
            g = self.groups.get(resolve_group_name(lp.mask_terms, has_noise), build_resolve_group,
                                lp.mask_terms, has_noise)
            res = self.group_node(g, layer_node_name(lp.index, "Resolve"), (_X_GROUP, y - 650.0))
            given = {"Height": self.height, "Slope": self.slope,
                     "Normal": self.normal}
            for q, sock in given.items():
                if q in res.inputs:
                    link(tree, sock, res.inputs[q])
            for q in self.plan.fields:
                name = QUANTITY_INPUTS[q]
                if name in res.inputs:
                    link(tree, self.field(q), res.inputs[name])
            if rn is not None:
                link(tree, rn, res.inputs["Noise"])
            set_resolve_inputs(res, lp.mask_terms)
            own = res.outputs["Mask"]
        parent = effective[lp.parent] if lp.parent >= 0 else None
        if lp.is_root or self.plan.layers[lp.parent].is_root or parent is None:
            eff = own
        elif own is None:
            eff = parent
        else:
            mul = self.node("ShaderNodeMath", layer_node_name(lp.index, "Eff"),
                            (_X_SHADE, y - 650.0), operation="MULTIPLY")
            link(tree, own, mul.inputs[0])
            link(tree, parent, mul.inputs[1])
            eff = mul.outputs[0]
        self.aov(f"rtc_mask_{lp.index}", own if own is not None else 1.0, "VALUE")
        self.aov(f"rtc_eff_{lp.index}", eff if eff is not None else 1.0, "VALUE")
        return eff


def field_lookup(plan: ScenePlan, name: str, position, make_node, location):
    """The analysis field ``name`` at the shading point: its image (``field_textures``),
    Image Texture *Linear* at u′ = ½ + x·sx, v′ = ½ + y·sy of the object ``position``
    (texel centres = samples: bilinear between them), its red channel. ``make_node(idname,
    name, location, **props)`` creates the (tagged) nodes; returns the value socket."""
    image = bpy.data.images.get(field_image_name(name))
    grid = plan.field_grid
    if image is None or grid is None:
        raise ValueError(f"the plan reads the {name} field but its image "
                         f"{field_image_name(name)!r} is missing: build the scene with "
                         "build.build_scene (or field_textures.ensure_field_images first)")
    return _texel_value(make_node, f"{PREFIX}Field {name}", image, grid, position, location,
                        "Linear")


def _texel_value(make_node, name, image, grid, position, location, interpolation,
                 offset=(0.0, 0.0)):
    """``image``'s red channel at the object ``position`` + ``offset`` (metres), with the
    texel centres on ``grid``: Mapping u′ = ½ + x·sx, v′ = ½ + y·sy (``<name> Texel``) →
    Image Texture ``<name>`` (``interpolation``, Extend) → Separate Color (``<name> Value``)."""
    x, y = location
    sx, sy = grid.texel_scale
    texel = make_node("ShaderNodeMapping", f"{name} Texel", (x, y), vector_type="POINT")
    texel.inputs["Scale"].default_value = (sx, sy, 1.0)
    texel.inputs["Location"].default_value = (0.5 + offset[0] * sx, 0.5 + offset[1] * sy, 0.0)
    tree = texel.id_data
    link(tree, position, texel.inputs["Vector"])
    tex = make_node("ShaderNodeTexImage", name, (x + 200, y), interpolation=interpolation,
                    extension="EXTEND")
    tex.image = image
    link(tree, texel.outputs["Vector"], tex.inputs["Vector"])
    sep = make_node("ShaderNodeSeparateColor", f"{name} Value", (x + 400, y))
    link(tree, tex.outputs["Color"], sep.inputs[0])
    return sep.outputs[0]


def mask_inputs(plan: ScenePlan, inputs, make_node, x: float, on_surface: bool = True):
    """(position, height, normal, slope) sockets the layers' masks read (``inputs``: the
    Terrain Inputs group node's outputs; nodes from node-editor column ``x``). Where
    ``plan.surface_grid`` is set: the hit point moved onto the B-spline surface
    (:func:`surface_point`, unless not ``on_surface``) and the surface's normal there
    (:func:`smooth_normal`); else the Terrain Inputs'."""
    if plan.surface_grid is None or not on_surface:
        position, height = inputs["Position"], inputs["Height"]
    else:
        position, height = surface_point(plan, inputs, make_node, (x, -1700.0))
    return (position, height) + tuple(smooth_normal(plan, inputs, make_node, (x, -700.0),
                                                    position))


def smooth_normal(plan: ScenePlan, inputs, make_node, location, position=None):
    """(normal, slope) sockets the layers' limits read: the B-spline surface's at
    ``position`` (default: the Terrain Inputs' Position; :func:`surface_normal`, nodes at
    ``location``) where ``plan.surface_grid`` is set, else the Terrain Inputs group's mesh
    normal (``inputs``: that group node's outputs)."""
    if plan.surface_grid is None:
        return inputs["Normal"], inputs["Slope"]
    return surface_normal(plan, inputs["Position"] if position is None else position,
                          make_node, location)


def surface_step(grid) -> float:
    """The central differences' half step of :func:`surface_normal`, in cells: (7.3e-8·n)^⅓
    for n control points a side, within 1/64 … 1/4 — where their truncation (≈ 0.4·h² of the
    gradient on the roughest B-spline) meets float32's rounding of texel coordinates (≈ n·6e-8
    / h); on 129² samples 1/64 (≤ 0.02° of slope error), 4097²: 0.067."""
    n = max(int(grid.cols), int(grid.rows))
    return float(min(0.25, max(1.0 / 64.0, (7.3e-8 * n) ** (1.0 / 3.0))))


def _surface_image(plan: ScenePlan):
    image = bpy.data.images.get(SURFACE_IMAGE)
    grid = plan.surface_grid
    if image is None or grid is None:
        raise ValueError(f"the plan reads the terrain's surface normal but its image "
                         f"{SURFACE_IMAGE!r} is missing: build the scene with "
                         "build.build_scene (or field_textures.ensure_surface_image first)")
    return image, grid


def _surface_gradient(make_node, image, grid, position, location, label: str):
    """(−∂z/∂x, −∂z/∂y, 1) of the B-spline surface below ``position`` (socket of the
    Combine XYZ ``<label> Gradient``): taps ``<label> E|W|N|S`` of ``"RTC Surface"``,
    *Cubic*, at x ± h, y ± h (h = :func:`surface_step` cells), central differences."""
    x, y = location
    step = surface_step(grid)
    hx, hy = step * grid.cell_x_m, step * grid.cell_y_m
    taps = {side: _texel_value(make_node, f"{label} {side}", image, grid, position,
                               (x, y - 220.0 * k), "Cubic", offset)
            for k, (side, offset) in enumerate((("E", (hx, 0.0)), ("W", (-hx, 0.0)),
                                                ("N", (0.0, hy)), ("S", (0.0, -hy))))}
    tree = position.id_data
    grads = []
    for name, (a, b), h in (("dz/dx", ("E", "W"), hx), ("dz/dy", ("N", "S"), hy)):
        row = y - 200.0 * len(grads)
        d = make_node("ShaderNodeMath", f"{label} {name}", (x + 600, row),
                      operation="SUBTRACT")
        link(tree, taps[a], d.inputs[0])
        link(tree, taps[b], d.inputs[1])
        neg = make_node("ShaderNodeMath", f"{label} -{name}", (x + 750, row),
                        operation="MULTIPLY")
        link(tree, d.outputs[0], neg.inputs[0])
        neg.inputs[1].default_value = -0.5 / h
        grads.append(neg.outputs[0])
    comb = make_node("ShaderNodeCombineXYZ", f"{label} Gradient", (x + 900, y))
    link(tree, grads[0], comb.inputs["X"])
    link(tree, grads[1], comb.inputs["Y"])
    comb.inputs["Z"].default_value = 1.0
    return comb.outputs[0]


def surface_normal(plan: ScenePlan, position, make_node, location):
    """The unit normal (object space) of the terrain's B-spline surface at the shading point,
    and its slope in degrees: ``RTC Surface <E|W|N|S>`` read ``"RTC Surface"`` (the control
    points, ``field_textures.ensure_surface_image``) with Image Texture *Cubic* — Cycles'
    uniform cubic B-spline of the texels, i.e. the surface's height — at x ± h, y ± h
    (h = :func:`surface_step` cells; Mapping u′ = ½ + x·sx, v′ = ½ + y·sy of
    ``plan.surface_grid``); n = normalize(−∂z/∂x, −∂z/∂y, 1) from the central differences
    (``RTC Surface Normal``), slope = degrees(acos(min(|n_z|, 1))) (``RTC Surface …``).
    Returns (normal socket, slope socket)."""
    image, grid = _surface_image(plan)
    x, y = location
    gradient = _surface_gradient(make_node, image, grid, position, location, f"{PREFIX}Surface")
    tree = position.id_data
    nrm = make_node("ShaderNodeVectorMath", f"{PREFIX}Surface Normal", (x + 1050, y),
                    operation="NORMALIZE")
    link(tree, gradient, nrm.inputs[0])
    slope = slope_of_normal(make_node, nrm.outputs["Vector"], (x + 1200, y),
                            prefix=f"{PREFIX}Surface ")
    return nrm.outputs["Vector"], slope


#: The smallest I·n (cosine between the incoming direction and the mesh normal) the first
#: step of :func:`surface_point` divides by: a ray within 0.06° of the facet, a silhouette.
GRAZING = 1e-3
#: :func:`surface_point`'s first secant factor is kept in 0 … this (1 when the first step is
#: exact).
SECANT_MAX = 4.0
#: :func:`surface_point`'s second secant step is kept within ± this share of a cell.
SECANT_REACH = 0.25


def surface_point(plan: ScenePlan, inputs, make_node, location):
    """The shading point moved along its ray onto the B-spline surface, and its height.

    Cycles hits the subdivided mesh's flat facets, millimetres off the surface, and at
    grazing angles that is centimetres along the ground. From the hit point P (object
    space, ``inputs``: the Terrain Inputs group node's outputs) along the incoming
    direction I (unit, towards the viewer), P(s) = P − s·I, g(s) = P(s)_z − S(P(s)) with S
    the surface's height (``"RTC Surface"``, *Cubic*): a Newton step with the mesh's normal
    n, s₁ = g(0)·n_z / max(I·n, :data:`GRAZING`), clamped to ± one cell (``RTC Surface Hit
    …``), then two secant steps: s₂ = s₁·r, r = g(0)/(g(0) − g(s₁)) within 0 …
    :data:`SECANT_MAX`, clamped again; s₃ = s₂ + g(s₂)·(s₂ − s₁)/(g(s₁) − g(s₂)), the
    correction within ± :data:`SECANT_REACH` cells (Math Divide gives 0 for 0/0: a point
    already on the surface stays). Three surface taps; on a rough map at 12° from a
    subdivision-1 mesh, 99 % of the points end within 0.2 mm of the surface (the facets: 7 cm;
    ``tests/node_groups/test_surface_normal_cycles.py``). Returns (position socket P(s₃),
    height socket: its z, metres above the lowest sample)."""
    image, grid = _surface_image(plan)
    x, y = location
    label = f"{PREFIX}Surface Hit"
    position = inputs["Position"]
    tree = position.id_data
    cell = float(max(grid.cell_x_m, grid.cell_y_m))

    def math(role, op, a, b, at):
        n = make_node("ShaderNodeMath", f"{label} {role}", at, operation=op)
        for sock, v in zip(n.inputs, (a, b)):
            feed(tree, sock, v)
        return n.outputs[0]

    def clamp(role, value, lo, hi, at):
        n = make_node("ShaderNodeClamp", f"{label} {role}", at)
        link(tree, value, n.inputs["Value"])
        n.inputs["Min"].default_value = lo
        n.inputs["Max"].default_value = hi
        return n.outputs[0]

    def moved(role, step, at):
        sc = make_node("ShaderNodeVectorMath", f"{label} {role} Move", at, operation="SCALE")
        link(tree, inc.outputs["Vector"], sc.inputs[0])
        link(tree, step, sc.inputs["Scale"])
        p = make_node("ShaderNodeVectorMath", f"{label} {role}", (at[0] + 150, at[1]),
                      operation="SUBTRACT")
        link(tree, position, p.inputs[0])
        link(tree, sc.outputs["Vector"], p.inputs[1])
        sep = make_node("ShaderNodeSeparateXYZ", f"{label} {role} XYZ", (at[0] + 300, at[1]))
        link(tree, p.outputs["Vector"], sep.inputs[0])
        return p.outputs["Vector"], sep.outputs["Z"]

    def gap(role, pos, z, at):
        below = _texel_value(make_node, f"{label} {role} S", image, grid, pos, at, "Cubic")
        return math(f"{role} Gap", "SUBTRACT", z, below, (at[0] + 600, at[1]))

    geo = make_node("ShaderNodeNewGeometry", f"{label} Geometry", (x, y))
    xf = make_node("ShaderNodeVectorTransform", f"{label} Incoming", (x + 150, y),
                   vector_type="VECTOR", convert_from="WORLD", convert_to="OBJECT")
    link(tree, geo.outputs["Incoming"], xf.inputs[0])
    inc = make_node("ShaderNodeVectorMath", f"{label} Incoming Unit", (x + 300, y),
                    operation="NORMALIZE")
    link(tree, xf.outputs[0], inc.inputs[0])
    cos = make_node("ShaderNodeVectorMath", f"{label} Cosine", (x + 450, y),
                    operation="DOT_PRODUCT")
    link(tree, inc.outputs["Vector"], cos.inputs[0])
    link(tree, inputs["Normal"], cos.inputs[1])
    nsep = make_node("ShaderNodeSeparateXYZ", f"{label} Normal XYZ", (x + 450, y - 150))
    link(tree, inputs["Normal"], nsep.inputs[0])
    g0 = gap("P", position, inputs["Height"], (x, y - 450))         # Height: P's z
    guard = math("Guard", "MAXIMUM", cos.outputs["Value"], GRAZING, (x + 600, y))
    slope = math("Rise", "MULTIPLY", g0, nsep.outputs["Z"], (x + 750, y - 150))
    s1 = clamp("Step 1 Clamp", math("Step 1", "DIVIDE", slope, guard, (x + 900, y)),
               -cell, cell, (x + 1050, y))
    p1, z1 = moved("P1", s1, (x + 1200, y))
    g1 = gap("P1", p1, z1, (x + 1200, y - 300))
    diff = math("Secant Gap", "SUBTRACT", g0, g1, (x + 1950, y - 300))
    ratio = clamp("Secant Clamp", math("Secant", "DIVIDE", g0, diff, (x + 2100, y - 300)),
                  0.0, SECANT_MAX, (x + 2250, y - 300))
    s2 = clamp("Step 2 Clamp", math("Step 2", "MULTIPLY", s1, ratio, (x + 2400, y - 300)),
               -cell, cell, (x + 2550, y - 300))
    p2, z2 = moved("P2", s2, (x + 2700, y - 300))
    g2 = gap("P2", p2, z2, (x + 2700, y - 600))
    d21 = math("Secant 2 Gap", "SUBTRACT", g1, g2, (x + 3300, y - 600))
    run = math("Secant 2 Run", "SUBTRACT", s2, s1, (x + 3300, y - 750))
    rate = math("Secant 2 Rate", "DIVIDE", run, d21, (x + 3450, y - 600))
    step = clamp("Secant 2 Clamp", math("Secant 2 Step", "MULTIPLY", g2, rate, (x + 3600, y - 600)),
                 -SECANT_REACH * cell, SECANT_REACH * cell, (x + 3750, y - 600))
    s3 = math("Step 3", "ADD", s2, step, (x + 3900, y - 600))
    return moved("Position", s3, (x + 4050, y - 600))


# ---------------------------------------------------------------------------
# Rebuild bookkeeping
# ---------------------------------------------------------------------------

def _socket_ref(s):
    return {"identifier": s.identifier, "name": s.name}


def _find_socket(sockets, ref):
    for s in sockets:
        if s.identifier == ref["identifier"] and s.name == ref["name"]:
            return s
    named = [s for s in sockets if s.name == ref["name"] and s.enabled]
    return named[0] if len(named) == 1 else None


def _remove_rtc_nodes(tree) -> list:
    """Remove RTC nodes; return the links that joined them to user nodes."""
    kept = []
    for lk in tree.links:
        a, b = is_rtc(lk.from_node), is_rtc(lk.to_node)
        if a != b:
            kept.append({"from": lk.from_node.name,
                         "from_socket": _socket_ref(lk.from_socket),
                         "to": lk.to_node.name,
                         "to_socket": _socket_ref(lk.to_socket),
                         "rtc_to": b})
    for n in [n for n in tree.nodes if is_rtc(n)]:
        tree.nodes.remove(n)
    # A user node squatting on an RTC name is renamed out of the way.
    for n in tree.nodes:
        if n.name.startswith(PREFIX):
            old = n.name
            n.name = "User " + old
            log.info("renamed user node %r to %r (the RTC prefix is reserved)", old, n.name)
            for rec in kept:
                for k in ("from", "to"):
                    if rec[k] == old:
                        rec[k] = n.name
    return kept


def _restore_links(tree, saved) -> tuple[list, list]:
    restored, lost = [], []
    for rec in saved:
        desc = (f"{rec['from']}:{rec['from_socket']['name']} -> "
                f"{rec['to']}:{rec['to_socket']['name']}")
        fn, tn = tree.nodes.get(rec["from"]), tree.nodes.get(rec["to"])
        fs = _find_socket(fn.outputs, rec["from_socket"]) if fn else None
        ts = _find_socket(tn.inputs, rec["to_socket"]) if tn else None
        if fs is None or ts is None or (rec["rtc_to"] and ts.is_linked):
            lost.append(desc)
            continue
        tree.links.new(fs, ts)
        restored.append(desc)
    for d in lost:
        log.warning("rebuild could not restore the link %s", d)
    return restored, lost


def build_terrain_material(plan: ScenePlan, *, name: str = "RTC Terrain",
                           ambient_rgb=(0.0, 0.0, 0.0), shading: str = "lit",
                           aov_outputs: bool = False,
                           groups: GroupRegistry | None = None,
                           on_surface: bool = True) -> bpy.types.Material:
    """Build (or rebuild in place) the terrain material for ``plan``.

    Parameters
    ----------
    plan : ScenePlan
        The compiled layer tree; every float32 constant comes from it.
    name : str
        Material name (reused if it exists; RTC nodes in it are replaced, the
        user's nodes kept).
    ambient_rgb : (3,) float
        Ambient radiance, scene-linear RGB; each layer adds an emission of
        Ct·Ka·ambient_rgb (omitted where that is 0).
    shading : "lit" | "unlit"
        "lit": per layer a Diffuse BSDF (colour Kd·Ct, bump normal) plus the
        ambient emission; "unlit": per layer an Emission of Ct (strength 1).
    aov_outputs : bool
        Add the Shader AOV outputs described in the module docstring (declare
        them with :func:`declare_aovs`).
    groups : GroupRegistry, optional
        The shared node groups already (re)built in this build. Default: a
        fresh registry, so each group this material uses ("RTC Turbulence 4",
        "RTC Four Colour", …) is cleared and refilled exactly once per call,
        however many group nodes use it. Pass one registry to several builds
        to build each group once across them; its ``builds`` counts the
        (re)builds per group name.
    on_surface : bool
        Where a layer reads the smooth normal (``plan.surface_grid``), its masks read the
        B-spline surface's point along the ray (:func:`surface_point`); False: the mesh's
        hit point, as before (for comparisons: ``benchmarks/bench_surface_normal.py``).

    Returns
    -------
    bpy.types.Material
        Tagged ``rtc_generated``; ``rtc_rebuild_report`` holds a JSON object
        with the user links that were ``restored`` and ``lost``.
    """
    if shading not in SHADINGS:
        raise ValueError(f"shading: {shading!r} must be one of {SHADINGS}")
    if not plan.layers:
        raise ValueError("plan.layers: empty")
    mat, created = get_or_create_material(name)
    tree = mat.node_tree
    if created:
        tree.nodes.clear()  # the default Principled BSDF + Material Output
    saved = _remove_rtc_nodes(tree)
    _Builder(tree, plan, ambient_rgb, shading, bool(aov_outputs),
             GroupRegistry() if groups is None else groups, bool(on_surface)).build()
    restored, lost = _restore_links(tree, saved)
    mat["rtc_rebuild_report"] = json.dumps({"restored": restored, "lost": lost})
    mat["rtc_shading"] = shading
    mat.diffuse_color = (*viewport_colour(plan), 1.0)
    no_light_sampling(mat)
    tag(mat)
    remove_unused_rtc_groups()
    return mat


def viewport_colour(plan: ScenePlan) -> tuple:
    """The Solid view's colour of the terrain: the mean of its base layer's four colours
    (scene-linear RGB, as ``Material.diffuse_color`` takes it)."""
    c = np.asarray(plan.layers[0].colours_linear, dtype=np.float64).reshape(-1, 3)
    return tuple(float(v) for v in c.mean(axis=0))


def no_light_sampling(material) -> None:
    """Never sample the material's emission as a light.

    The ambient term (and the haze's depth blend) is an emission that stands
    for light already counted, not a lamp. With Cycles' default ("Auto")
    every emissive triangle of the terrain goes into the light tree, whose
    build evaluates the shader per triangle: measured 7.9–10.2 s against
    1.1–1.4 s for an 80×50, 4-sample render of the 129² lake scene
    (benchmarks/bench_effects.py). The emission still shows to camera and
    bounce rays, so the expected image is the same.
    """
    mc = getattr(material, "cycles", None)
    if mc is not None and hasattr(mc, "emission_sampling"):
        mc.emission_sampling = "NONE"


def rebuild_report(material) -> dict:
    """The links to user nodes that the last rebuild restored / lost."""
    return json.loads(material.get("rtc_rebuild_report", '{"restored": [], "lost": []}'))


def declare_aovs(view_layer, material) -> list[str]:
    """Declare ``material``'s Shader AOV outputs on ``view_layer`` (idempotent).

    RTC AOV nodes say their type (COLOR / VALUE); for other AOV nodes a linked
    Color input means COLOR. Stale ``rtc_*`` AOVs that the material no longer
    writes are removed. Returns the declared names.
    """
    wanted = {}
    for n in material.node_tree.nodes:
        if n.bl_idname != "ShaderNodeOutputAOV" or not n.aov_name:
            continue
        kind = n.get("rtc_aov_type") or ("COLOR" if n.inputs["Color"].is_linked else "VALUE")
        wanted[n.aov_name] = kind
    existing = {a.name: a for a in view_layer.aovs}
    for aov_name in list(existing):
        if aov_name.startswith("rtc_") and aov_name not in wanted:
            view_layer.aovs.remove(existing.pop(aov_name))
    for aov_name, kind in wanted.items():
        a = existing.get(aov_name)
        if a is None:
            a = view_layer.aovs.add()
            a.name = aov_name
        a.type = kind
    return list(wanted)


__all__ = ["build_terrain_material", "declare_aovs", "rebuild_report", "layer_node_name",
           "aov_node_name", "mask_inputs", "smooth_normal", "surface_normal",
           "surface_point", "surface_step", "GRAZING", "SECANT_MAX", "SECANT_REACH",
           "SHADINGS"]
