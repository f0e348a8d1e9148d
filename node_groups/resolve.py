"""The Resolve node groups ("RTC Resolve …"), spec §4.3 / ``resolve_function.h``.

One group per *mask signature*: which limits a layer uses, in plan order
(min height, max height, min slope, max slope), whether each is a soft band
or a hard step, and whether crossover noise is present. The name spells the
signature out::

    "RTC Resolve " + " ".join(token for each term) [+ " noise"]
    token = minh | maxh | mins | maxs, followed by "~" (soft band) or "|" (hard step)

e.g. ``"RTC Resolve minh~ maxs|"`` (soft min-height band, hard max-slope step,
no crossover noise) or ``"RTC Resolve mins~ maxs~ noise"``.

Inputs: Height (metres; only if a height term exists), Slope (degrees; only if
a slope term exists), Noise (the crossover turbulence rn; only with crossover
noise), and per term ``"<Term> Lower"`` / ``"<Term> Upper"`` (a hard term has
``Lower`` only: its single edge). Output: Mask in [0, 1].

Per term (x = Height or Slope): e0 = Lower + Noise, e1 = Upper + Noise (Math
Add; no add nodes without noise), then

* soft: Map Range (Float, Smooth Step, clamp on) From e0..e1 To 0..1 (rising:
  min limits) or To 1..0 (falling: max limits; Map Range computes 1 + f·(0 − 1)
  = 1 − f exactly);
* hard (``MaskTerm.hard``): the step x ≥ e0 exactly — rising
  1 − LessThan(x, e0) (Math Less Than, Math Subtract), falling LessThan(x, e0).

The terms are multiplied left to right in plan order (Math Multiply). A
switched-off limit is not in the plan and produces no nodes and no sockets.
"""

from __future__ import annotations

import bpy

from .datablocks import (FLOAT, PREFIX, ensure_interface, get_or_create_node_group, inp, link,
                         new_node, out, socket)

TOKENS = {"min_height": "minh", "max_height": "maxh", "min_slope": "mins", "max_slope": "maxs"}
LABELS = {"min_height": "Min Height", "max_height": "Max Height", "min_slope": "Min Slope",
          "max_slope": "Max Slope"}


def resolve_group_name(terms, has_noise: bool) -> str:
    """Group name for a layer's ``mask_terms`` (see the module docstring)."""
    if not terms:
        raise ValueError("a layer without limits has no Resolve group")
    toks = [TOKENS[t.kind] + ("|" if t.hard else "~") for t in terms]
    return PREFIX + "Resolve " + " ".join(toks) + (" noise" if has_noise else "")


def lower_socket_name(term) -> str:
    return f"{LABELS[term.kind]} Lower"


def upper_socket_name(term) -> str:
    return f"{LABELS[term.kind]} Upper"


def _interface(terms, has_noise):
    specs = []
    if any(t.quantity == "height" for t in terms):
        specs.append(inp("Height", FLOAT, 0.0, description="Metres above the lowest point"))
    if any(t.quantity == "slope" for t in terms):
        specs.append(inp("Slope", FLOAT, 0.0, description="Degrees"))
    if has_noise:
        specs.append(inp("Noise", FLOAT, 0.0, description="Crossover turbulence rn"))
    for t in terms:
        specs.append(inp(lower_socket_name(t), FLOAT, 0.0))
        if not t.hard:
            specs.append(inp(upper_socket_name(t), FLOAT, 0.0))
    specs.append(out("Mask", FLOAT))
    return tuple(specs)


def build_resolve_group(terms, has_noise: bool) -> bpy.types.ShaderNodeTree:
    """Get or (re)build the Resolve group for these ``MaskTerm`` s (plan order)."""
    terms = tuple(terms)
    tree = get_or_create_node_group(resolve_group_name(terms, has_noise))
    ensure_interface(tree, _interface(terms, has_noise))
    tree.nodes.clear()
    dx = 220.0
    gin = new_node(tree, "NodeGroupInput", "Group Input", (-3 * dx, 0))
    gout = new_node(tree, "NodeGroupOutput", "Group Output", (4 * dx, 0))
    noise = gin.outputs["Noise"] if has_noise else None
    factors = []
    for k, t in enumerate(terms):
        tok = TOKENS[t.kind]
        y = -k * 300.0
        x = gin.outputs["Height" if t.quantity == "height" else "Slope"]
        e0 = gin.outputs[lower_socket_name(t)]
        e1 = None if t.hard else gin.outputs[upper_socket_name(t)]
        if noise is not None:
            add0 = new_node(tree, "ShaderNodeMath", f"{tok} e0", (-2 * dx, y + 60), operation="ADD")
            link(tree, e0, add0.inputs[0])
            link(tree, noise, add0.inputs[1])
            e0 = add0.outputs[0]
            if e1 is not None:
                add1 = new_node(tree, "ShaderNodeMath", f"{tok} e1", (-2 * dx, y - 60),
                                operation="ADD")
                link(tree, e1, add1.inputs[0])
                link(tree, noise, add1.inputs[1])
                e1 = add1.outputs[0]
        if t.hard:
            lt = new_node(tree, "ShaderNodeMath", f"{tok} x<e0", (-dx, y), operation="LESS_THAN")
            link(tree, x, lt.inputs[0])
            link(tree, e0, lt.inputs[1])
            if t.rising:
                step = new_node(tree, "ShaderNodeMath", f"{tok} x>=e0", (0, y),
                                operation="SUBTRACT")
                step.inputs[0].default_value = 1.0
                link(tree, lt.outputs[0], step.inputs[1])
                factors.append(step.outputs[0])
            else:
                factors.append(lt.outputs[0])
        else:
            mr = new_node(tree, "ShaderNodeMapRange", tok, (-dx, y), data_type="FLOAT",
                          interpolation_type="SMOOTHSTEP", clamp=True)
            link(tree, x, socket(mr.inputs, "Value"))
            link(tree, e0, socket(mr.inputs, "From Min"))
            link(tree, e1, socket(mr.inputs, "From Max"))
            socket(mr.inputs, "To Min").default_value = 0.0 if t.rising else 1.0
            socket(mr.inputs, "To Max").default_value = 1.0 if t.rising else 0.0
            factors.append(mr.outputs["Result"])
    m = factors[0]
    for k, f in enumerate(factors[1:], start=1):
        mul = new_node(tree, "ShaderNodeMath", f"M{k}", (dx * (1 + k * 0.5), -k * 150.0),
                       operation="MULTIPLY")
        link(tree, m, mul.inputs[0])
        link(tree, f, mul.inputs[1])
        m = mul.outputs[0]
    link(tree, m, gout.inputs["Mask"])
    return tree


def set_resolve_inputs(node, terms) -> None:
    """Set a Resolve group node's edge constants from its ``MaskTerm`` s."""
    for t in terms:
        node.inputs[lower_socket_name(t)].default_value = float(t.lower)
        if not t.hard:
            node.inputs[upper_socket_name(t)].default_value = float(t.upper)
