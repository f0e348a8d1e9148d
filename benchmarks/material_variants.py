"""Alternative terrain materials, used only by the benchmarks and their tests (not shipped).

Both builders take the arguments of ``node_groups.material.build_terrain_material``
(``plan, *, name, ambient_rgb, shading, aov_outputs``), so either can be passed
to ``build_scene(..., material_builder=…)``, and both are assembled from the
same public group builders (Turbulence, Four Colour, Bump, Resolve, Terrain
Inputs) with the same constants from the plan. They differ from the shipped
material only in *how* the layers are put together:

:func:`build_mix_color_material` — "Mix Color" layering
    The modules the plan needs (pruned as in the shipped material), but **one**
    Diffuse BSDF: its colour is the layer tree resolved with Mix Color nodes
    (``result = mix(result, Kd_L·Ct_L, M_eff_L)`` in pre-order), its normal the
    same tree resolved with Mix Vector nodes over the layers' bump normals
    (the smooth shading normal for a layer without bump), normalised; the
    ambient term is one Emission of the tree-resolved ``Ct_L·Ka_L·ambient``.
    Every layer's colour and bump subgraph is then evaluated at every shading
    point — what design-notes §1 says Mix Shader layering avoids. Unlit it is
    one Emission of the tree-resolved Ct, which equals the shipped unlit
    material up to float rounding (Mix Shader of emissions is linear in the
    colours). Lit it is *not* the same model: RTC lights each layer with its
    own bump normal and then mixes the lit colours; mixing normals first
    differs inside crossover bands.

:func:`build_mirror_material` — "mirror everything"
    What a literal port of the thesis's ``terrain_shader.sl`` would build:
    every module for every layer, whatever the plan switches off — three
    colour Turbulences and a Four Colour per layer (even for a constant
    colour), a Bump per layer (a switched-off bump: amplitude 0, Size 0), an
    ambient Emission per layer (colour 0 where Ka·ambient is 0), a Resolve
    group with all four limits per layer, the root included (a switched-off
    limit is a band far outside the terrain, so its factor is exactly 1), a
    crossover Turbulence per layer (amplitude 0 when off), and an effective
    mask multiplied down the whole tree. A missing turbulence takes the octave
    count and frequency of a sibling turbulence of its layer, or
    ``terrain_model.layers.NoiseParams``'s defaults. It renders the
    same image as the shipped material; the benchmark measures what the extra
    nodes cost after Cycles' constant folding (design-notes §3).

:func:`node_count` counts the nodes of a material as Cycles receives them
(group nodes expanded recursively; group sockets, reroutes and frames not
counted) — before Cycles' own constant folding.

These materials replace every node in a material of the same name (no
user-node bookkeeping: they are benchmark fixtures, not the add-on's).
"""

from __future__ import annotations

import bpy
import numpy as np

from rtc_terrain.terrain_model.layers import NoiseParams
from rtc_terrain.terrain_model.plan import (SLOT_BUMP, SLOT_COLOUR_1, SLOT_CROSSOVER, MaskTerm, ScenePlan,
                                  TurbulencePlan, layer_noise_offset, octave_table)
from rtc_terrain.node_groups.bump import build_bump_group
from rtc_terrain.node_groups.datablocks import (PREFIX, feed, get_or_create_material, link, new_node,
                         remove_unused_rtc_groups, rgba, socket, tag)
from rtc_terrain.node_groups.four_colour import build_four_colour_group
from rtc_terrain.node_groups.material import field_lookup, mask_inputs
from rtc_terrain.node_groups.resolve import QUANTITY_INPUTS, build_resolve_group, set_resolve_inputs
from rtc_terrain.node_groups.terrain_inputs import build_terrain_inputs_group
from rtc_terrain.node_groups.turbulence import build_turbulence_group, set_turbulence_inputs

__all__ = ["build_mix_color_material", "build_mirror_material", "node_count", "VARIANTS"]

_F32 = np.float32
SHADINGS = ("lit", "unlit")
_DY = -1000.0

#: Order of a full Resolve group's terms in the mirror material (the plan's order).
_KINDS = ("min_height", "max_height", "min_slope", "max_slope")
#: A switched-off limit in the mirror material: a soft band far outside any terrain
#: (heights ≥ 0 m, slopes 0..90°), so its smoothstep is exactly 1 everywhere.
_NEUTRAL = {
    "min_height": MaskTerm("min_height", "height", _F32(-1.0e6), _F32(-1.0e6 + 1.0), True),
    "max_height": MaskTerm("max_height", "height", _F32(1.0e6 - 1.0), _F32(1.0e6), False),
    "min_slope": MaskTerm("min_slope", "slope", _F32(-2.0), _F32(-1.0), True),
    "max_slope": MaskTerm("max_slope", "slope", _F32(91.0), _F32(92.0), False),
}


def _name(index: int, role: str) -> str:
    return f"{PREFIX}L{index} {role}"


class _Base:
    """Shared parts: node helpers, the inputs group, turbulences, colour, bump, masks."""

    def __init__(self, tree, plan: ScenePlan, ambient_rgb, shading: str):
        self.tree = tree
        self.plan = plan
        self.ambient = np.asarray(ambient_rgb, dtype=_F32).reshape(3)
        self.shading = shading
        self.fields = {}

    def node(self, idname, name, location=(0.0, 0.0), **props):
        return new_node(self.tree, idname, name, location, rtc_tag=True, **props)

    def group_node(self, group, name, location=(0.0, 0.0)):
        n = self.node("ShaderNodeGroup", name, location)
        n.node_tree = group
        n.label = name[len(PREFIX):]
        return n

    def start(self):
        self.inputs = self.group_node(build_terrain_inputs_group(), f"{PREFIX}Terrain Inputs",
                                      (-1800.0, 0.0))
        self.ti = self.inputs.outputs
        # the masks' point and normal, as the shipped material's
        self.position, self.height, self.normal, self.slope = mask_inputs(
            self.plan, self.ti, self.node, -1800.0)

    def turbulence(self, index, role, tp: TurbulencePlan, y):
        """At the masks' point for the crossover noise ("Cross T"), else at the hit point, as
        the shipped material."""
        n = self.group_node(build_turbulence_group(tp.octaves), _name(index, role), (-1300.0, y))
        position = self.position if role == "Cross T" else self.ti["Position"]
        link(self.tree, position, n.inputs["Vector"])
        set_turbulence_inputs(n, tp)
        return n.outputs["Value"]

    def four_colour(self, lp, turbulences, y):
        fc = self.group_node(build_four_colour_group(), _name(lp.index, "Four Colour"),
                             (-900.0, y))
        for k in range(4):
            fc.inputs[f"C{k + 1}"].default_value = rgba(lp.colours_linear[k])
        for k, t in enumerate(turbulences):
            if t is None:
                fc.inputs[f"T{k + 1}"].default_value = 0.0
            else:
                link(self.tree, t, fc.inputs[f"T{k + 1}"])
        return fc.outputs["Colour"]

    def bump(self, index, height, size, y):
        b = self.group_node(build_bump_group(), _name(index, "Bump"), (-900.0, y - 350.0))
        link(self.tree, height, b.inputs["Height"])
        b.inputs["Size"].default_value = float(size)
        return b.outputs["Normal"]

    def scale(self, index, role, colour, factor, y):
        kd = self.node("ShaderNodeVectorMath", _name(index, role), (-500.0, y), operation="SCALE")
        link(self.tree, colour, kd.inputs[0])
        socket(kd.inputs, "Scale").default_value = float(factor)
        return kd.outputs["Vector"]

    def multiply(self, index, role, colour, rgb, y):
        m = self.node("ShaderNodeVectorMath", _name(index, role), (-500.0, y - 180.0),
                      operation="MULTIPLY")
        link(self.tree, colour, m.inputs[0])
        m.inputs[1].default_value = tuple(float(v) for v in rgb)
        return m.outputs["Vector"]

    def resolve(self, lp, terms, rn, y):
        g = build_resolve_group(terms, rn is not None)
        res = self.group_node(g, _name(lp.index, "Resolve"), (-900.0, y - 650.0))
        given = {"Height": self.height, "Slope": self.slope, "Normal": self.normal}
        for q, sock in given.items():
            if q in res.inputs:
                link(self.tree, sock, res.inputs[q])
        for k, q in enumerate(self.plan.fields):          # analysis fields, as the shipped one
            if QUANTITY_INPUTS[q] in res.inputs:
                if q not in self.fields:
                    self.fields[q] = field_lookup(self.plan, q, self.position, self.node,
                                                  (-1800.0, 500.0 + 260.0 * len(self.fields)))
                link(self.tree, self.fields[q], res.inputs[QUANTITY_INPUTS[q]])
        if rn is not None:
            link(self.tree, rn, res.inputs["Noise"])
        set_resolve_inputs(res, terms)
        return res.outputs["Mask"]

    def times(self, index, a, b, y):
        mul = self.node("ShaderNodeMath", _name(index, "Eff"), (-500.0, y - 650.0),
                        operation="MULTIPLY")
        link(self.tree, a, mul.inputs[0])
        link(self.tree, b, mul.inputs[1])
        return mul.outputs[0]

    def output(self, surface, x=1200.0):
        out = self.node("ShaderNodeOutputMaterial", f"{PREFIX}Output", (x, 0.0), target="ALL")
        link(self.tree, surface, out.inputs["Surface"])
        out.is_active_output = True
        return out


# ---------------------------------------------------------------------------
# Mix Color layering: the pruned modules, one BSDF
# ---------------------------------------------------------------------------

class _MixColor(_Base):
    def colour(self, lp, y):
        if lp.constant_colour:
            rgb = self.node("ShaderNodeRGB", _name(lp.index, "Colour"), (-900.0, y))
            rgb.outputs[0].default_value = rgba(lp.colours_linear[0])
            return rgb.outputs[0]
        ts = [None if tp is None else
              self.turbulence(lp.index, f"Colour T{k + 1}", tp, y + 250.0 - 180.0 * k)
              for k, tp in enumerate(lp.colour_turbulence)]
        return self.four_colour(lp, ts, y)

    def mask(self, lp, effective, y):
        own = None
        if lp.mask_terms:
            rn = (self.turbulence(lp.index, "Cross T", lp.crossover, y - 650.0)
                  if lp.crossover is not None else None)
            own = self.resolve(lp, lp.mask_terms, rn, y)
        parent = effective[lp.parent] if lp.parent >= 0 else None
        if lp.is_root or self.plan.layers[lp.parent].is_root or parent is None:
            return own
        if own is None:
            return parent
        return self.times(lp.index, own, parent, y)

    def mix(self, index, kind, role, fac, a, b, x, y):
        """Mix node (RGBA or VECTOR): a + fac·(b − a); ``b`` a socket or a constant."""
        if kind == "RGBA":
            m = self.node("ShaderNodeMix", _name(index, role), (x, y), data_type="RGBA",
                          blend_type="MIX", clamp_factor=True, clamp_result=False)
            ka, kb, ko = "A_Color", "B_Color", "Result_Color"
        else:
            m = self.node("ShaderNodeMix", _name(index, role), (x, y),
                          data_type="VECTOR", factor_mode="UNIFORM", clamp_factor=True)
            ka, kb, ko = "A_Vector", "B_Vector", "Result_Vector"
        feed(self.tree, socket(m.inputs, "Factor_Float"), fac if fac is not None else 1.0)
        feed(self.tree, socket(m.inputs, ka), a)
        feed(self.tree, socket(m.inputs, kb), b)
        return socket(m.outputs, ko)

    def chain(self, kind, role, values, effective, role_y):
        result = values[0]
        for lp in self.plan.layers[1:]:
            result = self.mix(lp.index, kind, role, effective[lp.index], result, values[lp.index],
                              200.0 + 150.0 * lp.index, role_y + lp.index * _DY)
        return result

    def build(self):
        self.start()
        tree = self.tree
        cts, kdcts, normals, ambients, effective = [], [], [], [], []
        geometry = None
        lit = self.shading == "lit"
        for lp in self.plan.layers:
            y = lp.index * _DY
            ct = self.colour(lp, y)
            cts.append(ct)
            effective.append(self.mask(lp, effective, y))
            if not lit:
                continue
            kdcts.append(self.scale(lp.index, "Kd", ct, lp.kd, y))
            if lp.bump is not None:
                bt = self.turbulence(lp.index, "Bump T", lp.bump.turbulence, y - 350.0)
                normals.append(self.bump(lp.index, bt, lp.bump.distance_m, y))
            else:
                normals.append(None)
            ambient = (_F32(lp.ka) * self.ambient).astype(_F32)
            ambients.append(self.multiply(lp.index, "Ambient", ct, ambient, y)
                            if np.any(ambient > 0) else None)
        if not lit:
            em = self.node("ShaderNodeEmission", f"{PREFIX}Unlit", (900.0, 0.0))
            link(tree, self.chain("RGBA", "Mix Colour", cts, effective, 0.0), em.inputs["Color"])
            em.inputs["Strength"].default_value = 1.0
            self.output(em.outputs[0])
            return
        diffuse = self.node("ShaderNodeBsdfDiffuse", f"{PREFIX}Diffuse", (900.0, 0.0))
        diffuse.inputs["Roughness"].default_value = 0.0
        link(tree, self.chain("RGBA", "Mix Colour", kdcts, effective, 0.0), diffuse.inputs["Color"])
        if any(n is not None for n in normals):
            geometry = self.node("ShaderNodeNewGeometry", f"{PREFIX}Geometry", (-1800.0, 400.0))
            normals = [n if n is not None else geometry.outputs["Normal"] for n in normals]
            mixed = self.chain("VECTOR", "Mix Normal", normals, effective, -120.0)
            nz = self.node("ShaderNodeVectorMath", f"{PREFIX}Normal Normalize", (750.0, -200.0),
                           operation="NORMALIZE")
            link(tree, mixed, nz.inputs[0])
            link(tree, nz.outputs["Vector"], diffuse.inputs["Normal"])
        surface = diffuse.outputs[0]
        if any(a is not None for a in ambients):
            black = (0.0, 0.0, 0.0, 1.0)
            ambients = [a if a is not None else black for a in ambients]
            if isinstance(ambients[0], tuple):
                rgb = self.node("ShaderNodeRGB", f"{PREFIX}L0 Ambient", (-500.0, -180.0))
                rgb.outputs[0].default_value = black
                ambients[0] = rgb.outputs[0]
            em = self.node("ShaderNodeEmission", f"{PREFIX}Ambient Emission", (900.0, -300.0))
            link(tree, self.chain("RGBA", "Mix Ambient", ambients, effective, -240.0), em.inputs["Color"])
            em.inputs["Strength"].default_value = 1.0
            add = self.node("ShaderNodeAddShader", f"{PREFIX}Lit", (1050.0, 0.0))
            link(tree, surface, add.inputs[0])
            link(tree, em.outputs[0], add.inputs[1])
            surface = add.outputs[0]
        self.output(surface)


# ---------------------------------------------------------------------------
# Mirror everything: every module for every layer
# ---------------------------------------------------------------------------

def _zero_turbulence(template: TurbulencePlan | None, seed_offset, default: NoiseParams):
    """A turbulence of amplitude 0 (its octaves/frequency from ``template`` or ``default``)."""
    if template is not None:
        return TurbulencePlan(template.frequencies, np.zeros_like(template.amplitudes),
                              np.asarray(seed_offset, _F32), template.persistence)
    f, a, _ = octave_table(NoiseParams(default.frequency, 1.0, default.octaves,
                                       default.persistence))
    return TurbulencePlan(f, np.zeros_like(a), np.asarray(seed_offset, _F32),
                          _F32(default.persistence))


class _Mirror(_Base):
    def build(self):
        self.start()
        tree = self.tree
        closures, effective = [], []
        for lp in self.plan.layers:
            y = lp.index * _DY
            offsets = [layer_noise_offset(lp.index, SLOT_COLOUR_1 + k) for k in range(5)]
            present = [tp for tp in lp.colour_turbulence if tp is not None]
            template = present[0] if present else None
            ts = []
            for k, tp in enumerate(lp.colour_turbulence):
                tp = tp if tp is not None else _zero_turbulence(template, offsets[k],
                                                                NoiseParams())
                ts.append(self.turbulence(lp.index, f"Colour T{k + 1}", tp,
                                          y + 250.0 - 180.0 * k))
            ct = self.four_colour(lp, ts, y)
            # bump: always there (switched off: amplitude 0 and Size 0)
            if lp.bump is not None:
                btp, size = lp.bump.turbulence, lp.bump.distance_m
            else:
                btp = _zero_turbulence(None, offsets[SLOT_BUMP], NoiseParams(0.4, 0.7, 4, 0.5))
                size = 0.0
            normal = self.bump(lp.index, self.turbulence(lp.index, "Bump T", btp, y - 350.0),
                               size, y)
            if self.shading == "unlit":
                em = self.node("ShaderNodeEmission", _name(lp.index, "Unlit"), (-200.0, y))
                link(tree, ct, em.inputs["Color"])
                em.inputs["Strength"].default_value = 1.0
                closure = em.outputs[0]
            else:
                kd = self.scale(lp.index, "Kd", ct, lp.kd, y)
                diffuse = self.node("ShaderNodeBsdfDiffuse", _name(lp.index, "Diffuse"),
                                    (-200.0, y))
                diffuse.inputs["Roughness"].default_value = 0.0
                link(tree, kd, diffuse.inputs["Color"])
                link(tree, normal, diffuse.inputs["Normal"])
                amb = self.multiply(lp.index, "Ambient", ct,
                                    (_F32(lp.ka) * self.ambient).astype(_F32), y)
                em = self.node("ShaderNodeEmission", _name(lp.index, "Ambient Emission"),
                               (-200.0, y - 180.0))
                link(tree, amb, em.inputs["Color"])
                em.inputs["Strength"].default_value = 1.0
                add = self.node("ShaderNodeAddShader", _name(lp.index, "Lit"), (-20.0, y))
                link(tree, diffuse.outputs[0], add.inputs[0])
                link(tree, em.outputs[0], add.inputs[1])
                closure = add.outputs[0]
            closures.append(closure)
            # mask: all four limits, crossover noise always evaluated
            have = {t.kind: t for t in lp.mask_terms}
            terms = tuple(have.get(k, _NEUTRAL[k]) for k in _KINDS) + tuple(
                t for t in lp.mask_terms if t.kind not in _KINDS)   # analysis limits, as planned
            ctp = lp.crossover if lp.crossover is not None else _zero_turbulence(
                None, offsets[SLOT_CROSSOVER], NoiseParams(0.8, 0.7, 4, 0.5))
            rn = self.turbulence(lp.index, "Cross T", ctp, y - 650.0)
            own = self.resolve(lp, terms, rn, y)
            eff = own if lp.is_root else self.times(lp.index, own, effective[lp.parent], y)
            effective.append(eff)
        result = closures[0]
        for lp in self.plan.layers[1:]:
            mix = self.node("ShaderNodeMixShader", _name(lp.index, "Mix"),
                            (200.0 + 150.0 * lp.index, lp.index * _DY))
            link(tree, effective[lp.index], mix.inputs[0])
            link(tree, result, mix.inputs[1])
            link(tree, closures[lp.index], mix.inputs[2])
            result = mix.outputs[0]
        self.output(result)


# ---------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------

def _build(cls, variant, plan, name, ambient_rgb, shading, aov_outputs):
    if shading not in SHADINGS:
        raise ValueError(f"shading: {shading!r} must be one of {SHADINGS}")
    if aov_outputs:
        raise NotImplementedError(f"{variant}: AOV outputs are only built by the shipped material")
    if not plan.layers:
        raise ValueError("plan.layers: empty")
    mat, _ = get_or_create_material(name)
    mat.node_tree.nodes.clear()
    cls(mat.node_tree, plan, ambient_rgb, shading).build()
    mat["rtc_variant"] = variant
    mat["rtc_shading"] = shading
    tag(mat)
    remove_unused_rtc_groups()
    return mat


def build_mix_color_material(plan: ScenePlan, *, name: str = "RTC Terrain Mix Color",
                             ambient_rgb=(0.0, 0.0, 0.0), shading: str = "lit",
                             aov_outputs: bool = False) -> bpy.types.Material:
    """One BSDF fed by Mix Color / Mix Vector layering (see the module docstring)."""
    return _build(_MixColor, "mix_color", plan, name, ambient_rgb, shading, aov_outputs)


def build_mirror_material(plan: ScenePlan, *, name: str = "RTC Terrain Mirror",
                          ambient_rgb=(0.0, 0.0, 0.0), shading: str = "lit",
                          aov_outputs: bool = False) -> bpy.types.Material:
    """Every module for every layer, switched-off features neutral (see the module docstring)."""
    return _build(_Mirror, "mirror", plan, name, ambient_rgb, shading, aov_outputs)


#: name → builder (the shipped one is ``material.build_terrain_material``).
VARIANTS = {"mix_color": build_mix_color_material, "mirror": build_mirror_material}

_NOT_COUNTED = {"NodeGroupInput", "NodeGroupOutput", "NodeReroute", "NodeFrame"}


def _count(tree) -> int:
    n = 0
    for node in tree.nodes:
        if node.bl_idname in _NOT_COUNTED:
            continue
        if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None:
            n += _count(node.node_tree)
        else:
            n += 1
    return n


def node_count(material) -> int:
    """Nodes of ``material`` with every group node expanded (what Cycles is handed)."""
    return _count(material.node_tree)
