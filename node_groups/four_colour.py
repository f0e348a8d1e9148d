"""The Four Colour node group ("RTC Four Colour"), spec §4.1 / ``colour.h``.

    Ct = Mix(Mix(C1, C2, ss(T1)), Mix(C3, C4, ss(T2)), ss(T3)),  ss = smoothstep(0, 1, ·)

``ss`` is a Map Range (Float, Smooth Step, 0..1 → 0..1, clamp on: a no-op for
this range); each Mix is a Mix node (data type RGBA, blend Mix, clamp factor
on, clamp result off), ``A + t·(B − A)`` per channel. Colours are scene-linear
RGB (``LayerPlan.colours_linear``) with alpha 1. An unlinked T is 0, so the
mix keeps its A colour exactly (what the reference does for a ``None``
turbulence).
"""

from __future__ import annotations

import bpy

from .datablocks import (COLOR, FLOAT, PREFIX, ensure_interface, get_or_create_node_group, inp,
                         link, new_node, out, socket)

GROUP_NAME = f"{PREFIX}Four Colour"

INTERFACE = (
    inp("C1", COLOR, (0.5, 0.5, 0.5, 1.0)),
    inp("C2", COLOR, (0.5, 0.5, 0.5, 1.0)),
    inp("C3", COLOR, (0.5, 0.5, 0.5, 1.0)),
    inp("C4", COLOR, (0.5, 0.5, 0.5, 1.0)),
    inp("T1", FLOAT, 0.0, description="Turbulence mixing C1 → C2"),
    inp("T2", FLOAT, 0.0, description="Turbulence mixing C3 → C4"),
    inp("T3", FLOAT, 0.0, description="Turbulence mixing C12 → C34"),
    out("Colour", COLOR, description="Ct, scene-linear"),
)


def _smoothstep01(tree, name, location):
    node = new_node(tree, "ShaderNodeMapRange", name, location, data_type="FLOAT",
                    interpolation_type="SMOOTHSTEP", clamp=True)
    socket(node.inputs, "From Min").default_value = 0.0
    socket(node.inputs, "From Max").default_value = 1.0
    socket(node.inputs, "To Min").default_value = 0.0
    socket(node.inputs, "To Max").default_value = 1.0
    return node


def mix_rgba(tree, name, location):
    """A Mix node, data type RGBA, blend Mix, clamp factor on, clamp result off."""
    return new_node(tree, "ShaderNodeMix", name, location, data_type="RGBA", blend_type="MIX",
                    clamp_factor=True, clamp_result=False)


def build_four_colour_group() -> bpy.types.ShaderNodeTree:
    """Get or (re)build "RTC Four Colour"."""
    tree = get_or_create_node_group(GROUP_NAME)
    ensure_interface(tree, INTERFACE)
    tree.nodes.clear()
    gin = new_node(tree, "NodeGroupInput", "Group Input", (-600, 0))
    gout = new_node(tree, "NodeGroupOutput", "Group Output", (600, 0))
    ss = {}
    for k, y in ((1, 300), (2, 0), (3, -300)):
        ss[k] = _smoothstep01(tree, f"ss(T{k})", (-300, y))
        link(tree, gin.outputs[f"T{k}"], socket(ss[k].inputs, "Value"))
    m12 = mix_rgba(tree, "C12", (0, 300))
    m34 = mix_rgba(tree, "C34", (0, 0))
    mt = mix_rgba(tree, "Ct", (300, 0))
    for node, (a, b), s in ((m12, ("C1", "C2"), ss[1]), (m34, ("C3", "C4"), ss[2])):
        link(tree, s.outputs["Result"], socket(node.inputs, "Factor_Float"))
        link(tree, gin.outputs[a], socket(node.inputs, "A_Color"))
        link(tree, gin.outputs[b], socket(node.inputs, "B_Color"))
    link(tree, ss[3].outputs["Result"], socket(mt.inputs, "Factor_Float"))
    link(tree, socket(m12.outputs, "Result_Color"), socket(mt.inputs, "A_Color"))
    link(tree, socket(m34.outputs, "Result_Color"), socket(mt.inputs, "B_Color"))
    link(tree, socket(mt.outputs, "Result_Color"), gout.inputs["Colour"])
    return tree
