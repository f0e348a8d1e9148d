"""The Terrain Inputs node group ("RTC Terrain Inputs"): P, height and slope.

Outputs, all in the terrain object's own space, so they stay right when the
object is moved, rotated or scaled:

* Position — Texture Coordinate › Object (metres; the mesh is built with
  z = height − min, so z is the height above the lowest sample);
* Height — Position z (metres above the lowest sample);
* Slope — degrees(acos(clamp(|n_z|, 0, 1))) of the object-space unit smooth
  shading normal: Geometry › Normal (world, before any bump) → Vector
  Transform (Normal, World → Object) → Vector Math Normalize → Separate XYZ z →
  Math Absolute → Math Minimum 1 → Math Arccosine → Math To Degrees. Degrees,
  0 = horizontal, 90 = vertical (spec §4.3, deviation 1);
* Normal — that object-space unit normal (for AOVs / previews).

Where a layer reads the smooth normal and the plan has ``surface_grid`` (the full mesh),
the material uses the B-spline surface's normal and slope instead
(``material.surface_normal``, the same slope chain: :func:`slope_of_normal`).
"""

from __future__ import annotations

import bpy

from .datablocks import (FLOAT, PREFIX, VECTOR, ensure_interface, get_or_create_node_group, link,
                         new_node, out)

GROUP_NAME = f"{PREFIX}Terrain Inputs"

INTERFACE = (
    out("Position", VECTOR, description="Object-space position, metres"),
    out("Height", FLOAT, description="Metres above the terrain's lowest sample"),
    out("Slope", FLOAT, description="Slope of the smooth normal, degrees"),
    out("Normal", VECTOR, description="Object-space unit smooth normal"),
)


def slope_of_normal(make_node, normal, location, prefix: str = ""):
    """degrees(acos(min(|n_z|, 1))) of the unit ``normal`` socket (spec §4.3, deviation 1):
    Separate XYZ → Absolute → Minimum 1 → Arccosine → To Degrees, made by
    ``make_node(idname, name, location, **props)`` from ``location`` rightwards, names
    after ``prefix``; returns the degrees socket."""
    x, y = location
    sep = make_node("ShaderNodeSeparateXYZ", f"{prefix}Separate N", (x, y))
    tree = sep.id_data
    link(tree, normal, sep.inputs[0])
    absz = make_node("ShaderNodeMath", f"{prefix}|n_z|", (x + 200, y), operation="ABSOLUTE")
    link(tree, sep.outputs["Z"], absz.inputs[0])
    clampz = make_node("ShaderNodeMath", f"{prefix}min(|n_z|, 1)", (x + 350, y),
                       operation="MINIMUM")
    link(tree, absz.outputs[0], clampz.inputs[0])
    clampz.inputs[1].default_value = 1.0
    acos = make_node("ShaderNodeMath", f"{prefix}acos", (x + 500, y), operation="ARCCOSINE")
    link(tree, clampz.outputs[0], acos.inputs[0])
    deg = make_node("ShaderNodeMath", f"{prefix}degrees", (x + 650, y), operation="DEGREES")
    link(tree, acos.outputs[0], deg.inputs[0])
    return deg.outputs[0]


def build_terrain_inputs_group() -> bpy.types.ShaderNodeTree:
    """Get or (re)build "RTC Terrain Inputs"."""
    tree = get_or_create_node_group(GROUP_NAME)
    ensure_interface(tree, INTERFACE)
    tree.nodes.clear()
    gout = new_node(tree, "NodeGroupOutput", "Group Output", (1400, 0))
    tc = new_node(tree, "ShaderNodeTexCoord", "Texture Coordinate", (0, 300))
    sep_p = new_node(tree, "ShaderNodeSeparateXYZ", "Separate P", (300, 200))
    link(tree, tc.outputs["Object"], sep_p.inputs[0])
    link(tree, tc.outputs["Object"], gout.inputs["Position"])
    link(tree, sep_p.outputs["Z"], gout.inputs["Height"])

    geo = new_node(tree, "ShaderNodeNewGeometry", "Geometry", (0, -200))
    xf = new_node(tree, "ShaderNodeVectorTransform", "Normal to Object", (200, -200),
                  vector_type="NORMAL", convert_from="WORLD", convert_to="OBJECT")
    link(tree, geo.outputs["Normal"], xf.inputs[0])
    nrm = new_node(tree, "ShaderNodeVectorMath", "Normalize", (400, -200), operation="NORMALIZE")
    link(tree, xf.outputs[0], nrm.inputs[0])
    link(tree, nrm.outputs["Vector"], gout.inputs["Normal"])
    deg = slope_of_normal(lambda *a, **k: new_node(tree, *a, **k), nrm.outputs["Vector"],
                          (600, -200))
    link(tree, deg, gout.inputs["Slope"])
    return tree
