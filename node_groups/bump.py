"""The Bump node group ("RTC Bump"), spec §4.2 / ``bump_mapping.h``.

    P' = P + Size · Height · N,   Normal = normal of the displaced surface

A Bump node with Strength 1, Distance = Size (metres, world units), Invert off
and — where the socket exists (Blender ≥ 4.5) — Filter Width set explicitly to
:data:`FILTER_WIDTH` pixels (older Cycles uses a fixed step instead:
:func:`cycles_filter_width`). Height must be fed by the layer's bump turbulence
(``BumpPlan.turbulence``: mimic·f and bumpiness·a are already folded into its
frequency/amplitude). Blender flattens groups before Cycles sees the graph, so
Cycles' three evaluations of the Height sub-graph (at P and two offset points)
reach through the group boundaries into the Turbulence group and its Texture
Coordinate source (verified by tests/node_groups/test_material_vs_reference.py).

The Normal input is a hidden-value socket: left unlinked on the group node,
the inner Bump node gets its implicit default, the shading normal.

Units: Cycles differentiates in *world* space, the reference in object space;
the two agree when the terrain object has unit scale (rotation and
translation are fine).
"""

from __future__ import annotations

import bpy

from .datablocks import (FLOAT, PREFIX, VECTOR, ensure_interface, get_or_create_node_group, inp,
                         link, new_node, out)

GROUP_NAME = f"{PREFIX}Bump"
#: Bump node Filter Width (pixels; Blender ≥ 4.5) — Blender's default, set explicitly.
FILTER_WIDTH = 0.1


def cycles_filter_width(version=None) -> float:
    """The finite-difference step Cycles' Bump uses, in pixel footprints (cycles-nodes.md §7).

    :data:`FILTER_WIDTH` from Blender 4.5 on (the group sets the socket), a fixed 0.1 in
    4.4 and a fixed 1.0 — a whole pixel footprint — in 4.2 – 4.3, where the node has no
    Filter Width socket. ``version`` defaults to ``bpy.app.version``.
    """
    v = tuple(bpy.app.version if version is None else version)[:2]
    if v >= (4, 5):
        return FILTER_WIDTH
    return 0.1 if v >= (4, 4) else 1.0


INTERFACE = (
    inp("Height", FLOAT, 0.0, description="Bump turbulence T_b(P)"),
    inp("Size", FLOAT, 0.25, min_value=0.0, description="Displacement scale, metres"),
    inp("Normal", VECTOR, (0.0, 0.0, 0.0), hide_value=True,
        description="Normal to perturb (unlinked: the shading normal)"),
    out("Normal", VECTOR, description="Bumped normal, world space"),
)


def build_bump_group() -> bpy.types.ShaderNodeTree:
    """Get or (re)build "RTC Bump"."""
    tree = get_or_create_node_group(GROUP_NAME)
    ensure_interface(tree, INTERFACE)
    tree.nodes.clear()
    gin = new_node(tree, "NodeGroupInput", "Group Input", (-300, 0))
    gout = new_node(tree, "NodeGroupOutput", "Group Output", (300, 0))
    bump = new_node(tree, "ShaderNodeBump", "Bump", (0, 0), invert=False)
    bump.inputs["Strength"].default_value = 1.0
    if "Filter Width" in bump.inputs:
        bump.inputs["Filter Width"].default_value = FILTER_WIDTH
    link(tree, gin.outputs["Height"], bump.inputs["Height"])
    link(tree, gin.outputs["Size"], bump.inputs["Distance"])
    link(tree, gin.outputs["Normal"], bump.inputs["Normal"])
    link(tree, bump.outputs["Normal"], gout.inputs["Normal"])
    return tree
