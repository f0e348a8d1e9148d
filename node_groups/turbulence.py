"""The Turbulence node group ("RTC Turbulence <n>"), spec §3.1 / ``turbulence.h``.

    T(P) = Σ_{i<n} a_i · |snoise3((P + o) · f_i)|,  f_{i+1} = f_i / p,  a_{i+1} = a_i · p

One reusable group per octave count ``n``. Inside:

* Vector Math Add: q = Vector + Offset (float32 per component);
* per octave a Noise Texture (3D, fBM, Detail 0, Normalize **off**,
  Distortion 0) with Vector = q and Scale = f_i. With Normalize off and Detail 0
  the node returns exactly ``snoise3(q · f_i)`` (its fBm loop runs once with
  amplitude 1 and frequency 1; cycles-nodes.md §3.3), the signed noise
  ``2·noise − 1`` of the thesis; Roughness and Lacunarity are then unused;
* Math Absolute, then Math Multiply by a_i, summed with Math Add left to right
  (separate Multiply and Add nodes: Multiply Add may be fused on CPU);
* f_{i+1} = f_i / p (Math Divide) and a_{i+1} = a_i · p (Math Multiply) inside
  the group — the float32 operations of ``terrain_model.plan.octave_table``, so
  a group node fed with (``tp.frequency``, ``tp.amplitude``, ``tp.persistence``)
  reproduces ``terrain_model.reference.turbulence`` (Cycles folds these
  constant chains at compile time with the same float32 arithmetic).

Sockets: inputs Vector (object-space P, metres), Offset (metres), Frequency
(cycles per metre), Amplitude, Persistence; output Value.
"""

from __future__ import annotations

import bpy

from .datablocks import (FLOAT, PREFIX, VECTOR, ensure_interface, get_or_create_node_group, inp,
                         link, new_node, out)

#: Interface of every Turbulence group.
INTERFACE = (
    inp("Vector", VECTOR, hide_value=True, description="Object-space position P, metres"),
    inp("Offset", VECTOR, (0.0, 0.0, 0.0), description="Offset o added to P, metres"),
    inp("Frequency", FLOAT, 1.0, description="f_0, cycles per metre"),
    inp("Amplitude", FLOAT, 1.0, description="a_0"),
    inp("Persistence", FLOAT, 0.5, description="p: f_{i+1} = f_i / p, a_{i+1} = a_i · p"),
    out("Value", FLOAT, description="T(P)"),
)


def turbulence_group_name(octaves: int) -> str:
    return f"{PREFIX}Turbulence {int(octaves)}"


def build_turbulence_group(octaves: int) -> bpy.types.ShaderNodeTree:
    """Get or (re)build the Turbulence group with ``octaves`` ≥ 1 octaves."""
    octaves = int(octaves)
    if octaves < 1:
        raise ValueError(f"octaves: {octaves} must be ≥ 1 (a zero turbulence has no group)")
    tree = get_or_create_node_group(turbulence_group_name(octaves))
    ensure_interface(tree, INTERFACE)
    tree["rtc_octaves"] = octaves
    tree.nodes.clear()
    dx = 200.0
    gin = new_node(tree, "NodeGroupInput", "Group Input", (-3 * dx, 0))
    gout = new_node(tree, "NodeGroupOutput", "Group Output", ((octaves + 3) * dx, 0))
    add = new_node(tree, "ShaderNodeVectorMath", "P + Offset", (-2 * dx, 0), operation="ADD")
    link(tree, gin.outputs["Vector"], add.inputs[0])
    link(tree, gin.outputs["Offset"], add.inputs[1])
    q = add.outputs["Vector"]
    freq = gin.outputs["Frequency"]
    amp = gin.outputs["Amplitude"]
    pers = gin.outputs["Persistence"]
    total = None
    for i in range(octaves):
        x = i * dx
        if i > 0:
            fdiv = new_node(tree, "ShaderNodeMath", f"f{i}", (x - dx / 2, 400), operation="DIVIDE")
            link(tree, freq, fdiv.inputs[0])
            link(tree, pers, fdiv.inputs[1])
            freq = fdiv.outputs[0]
            amul = new_node(tree, "ShaderNodeMath", f"a{i}", (x - dx / 2, -400),
                            operation="MULTIPLY")
            link(tree, amp, amul.inputs[0])
            link(tree, pers, amul.inputs[1])
            amp = amul.outputs[0]
        noise = new_node(tree, "ShaderNodeTexNoise", f"Noise {i}", (x, 200))
        noise.noise_dimensions = "3D"
        if hasattr(noise, "noise_type"):
            noise.noise_type = "FBM"
        noise.normalize = False
        noise.inputs["Detail"].default_value = 0.0
        noise.inputs["Distortion"].default_value = 0.0
        link(tree, q, noise.inputs["Vector"])
        link(tree, freq, noise.inputs["Scale"])
        absn = new_node(tree, "ShaderNodeMath", f"|noise {i}|", (x, 0), operation="ABSOLUTE")
        link(tree, noise.outputs["Fac"], absn.inputs[0])
        mul = new_node(tree, "ShaderNodeMath", f"term {i}", (x, -200), operation="MULTIPLY")
        link(tree, absn.outputs[0], mul.inputs[0])
        link(tree, amp, mul.inputs[1])
        if total is None:
            total = mul.outputs[0]
        else:
            s = new_node(tree, "ShaderNodeMath", f"sum {i}", (x + dx / 2, -300), operation="ADD")
            link(tree, total, s.inputs[0])
            link(tree, mul.outputs[0], s.inputs[1])
            total = s.outputs[0]
    link(tree, total, gout.inputs["Value"])
    return tree


def set_turbulence_inputs(node, tp) -> None:
    """Set a Turbulence group node's constants from a ``TurbulencePlan``."""
    node.inputs["Offset"].default_value = tuple(float(v) for v in tp.offset)
    node.inputs["Frequency"].default_value = float(tp.frequency)
    node.inputs["Amplitude"].default_value = float(tp.amplitude)
    node.inputs["Persistence"].default_value = float(tp.persistence)
