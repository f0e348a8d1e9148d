"""The Resolve node groups ("RTC Resolve …"), spec §4.3 / ``resolve_function.h``.

One group per *mask signature*: which limits a layer uses, in plan order
(min height, max height, min slope, max slope), whether each is a soft band
or a hard step, and whether crossover noise is present. The name spells the
signature out::

    "RTC Resolve " + " ".join(token for each term) [+ " noise"]
    token = minh | maxh | mins | maxs | minf | maxf | minc | maxc | mine | maxe | mind | maxd
            | asp, followed by "~" (soft band) or "|" (hard step)

e.g. ``"RTC Resolve minh~ maxs|"`` (soft min-height band, hard max-slope step,
no crossover noise) or ``"RTC Resolve mins~ maxs~ noise"``.

Inputs: Height (metres; only if a height term exists), Slope (degrees; only if
a slope term exists), Flow / Curvature / Exposure / Deposition (the analysis
fields at the point, ``terrain_fields``; only where used), Normal (aspect
terms), Noise (the crossover turbulence rn; only with crossover noise), and per
term ``"<Term> Lower"`` / ``"<Term> Upper"`` (a hard term has ``Lower`` only:
its single edge), ``"<Term> Noise Scale"`` (analysis terms with noise: rn is
multiplied by it) and ``"Aspect Sin"`` / ``"Aspect Cos"`` (the aspect centre;
x is then ``reference.aspect_distance``). Output: Mask in [0, 1].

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

import math

import bpy

from ..terrain_model.layers import FIELD_UNITS
from .datablocks import (FLOAT, PREFIX, VECTOR, ensure_interface, get_or_create_node_group, inp,
                         link, new_node, out, socket)

TOKENS = {"min_height": "minh", "max_height": "maxh", "min_slope": "mins", "max_slope": "maxs",
          "min_flow": "minf", "max_flow": "maxf", "min_curvature": "minc",
          "max_curvature": "maxc", "min_exposure": "mine", "max_exposure": "maxe",
          "min_deposition": "mind", "max_deposition": "maxd", "aspect": "asp"}
LABELS = {kind: " ".join(w.capitalize() for w in kind.split("_")) for kind in TOKENS}
#: Group inputs of the quantities (the field inputs are named after the field).
QUANTITY_INPUTS = {"height": "Height", "slope": "Slope", "flow": "Flow",
                   "curvature": "Curvature", "exposure": "Exposure", "deposition": "Deposition"}
_QUANTITY_HELP = {"height": "Metres above the lowest point", "slope": "Degrees",
                  **{q: unit[0].upper() + unit[1:] for q, unit in FIELD_UNITS.items()}}


#: degrees(x) = x · this (the reference's factor, rounded to float32 by the socket).
DEG_PER_RAD = math.degrees(1.0)


def _scaled_noise(term) -> bool:
    """Analysis limits move their edges by rn × their crossover (``MaskTerm.noise_scale``)."""
    return term.quantity not in ("height", "slope")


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


def noise_scale_socket_name(term) -> str:
    return f"{LABELS[term.kind]} Noise Scale"


def aspect_socket_names(term) -> tuple:
    """(sin, cos) inputs of an aspect term's centre."""
    return f"{LABELS[term.kind]} Sin", f"{LABELS[term.kind]} Cos"


def _interface(terms, has_noise):
    specs = []
    quantities = {t.quantity for t in terms}
    for q, name in QUANTITY_INPUTS.items():
        if q in quantities:
            specs.append(inp(name, FLOAT, 0.0, description=_QUANTITY_HELP[q]))
    if "aspect" in quantities:
        specs.append(inp("Normal", VECTOR, (0.0, 0.0, 1.0),
                         description="Unit smooth normal, object space (aspect)"))
    if has_noise:
        specs.append(inp("Noise", FLOAT, 0.0, description="Crossover turbulence rn"))
    for t in terms:
        specs.append(inp(lower_socket_name(t), FLOAT, 0.0))
        if not t.hard:
            specs.append(inp(upper_socket_name(t), FLOAT, 0.0))
        if has_noise and _scaled_noise(t):
            specs.append(inp(noise_scale_socket_name(t), FLOAT, 1.0))
        if t.quantity == "aspect":
            sin_name, cos_name = aspect_socket_names(t)
            specs.append(inp(sin_name, FLOAT, 0.0))
            specs.append(inp(cos_name, FLOAT, 1.0))
    specs.append(out("Mask", FLOAT))
    return tuple(specs)


def _aspect_distance(tree, gin, term, tok, x0, y):
    """Degrees between the facing direction and the term's centre (``reference.aspect_distance``):
    s = nx·cos c − ny·sin c, k = nx·sin c + ny·cos c − ε, degrees(atan2(|s|, k))."""
    from ..terrain_model.reference import ASPECT_FLAT_EPSILON

    sin_name, cos_name = aspect_socket_names(term)
    sin_c, cos_c = gin.outputs[sin_name], gin.outputs[cos_name]
    sep = new_node(tree, "ShaderNodeSeparateXYZ", f"{tok} N", (x0, y))
    link(tree, gin.outputs["Normal"], sep.inputs[0])
    nx, ny = sep.outputs["X"], sep.outputs["Y"]

    def op(operation, a, b, label, dx):
        n = new_node(tree, "ShaderNodeMath", f"{tok} {label}", (x0 + dx, y),
                     operation=operation)
        for sock, v in ((n.inputs[0], a), (n.inputs[1], b)):
            if isinstance(v, bpy.types.NodeSocket):
                link(tree, v, sock)
            else:
                sock.default_value = float(v)
        return n.outputs[0]

    s = op("SUBTRACT", op("MULTIPLY", nx, cos_c, "nx cos", 40),
           op("MULTIPLY", ny, sin_c, "ny sin", 60), "s", 80)
    k = op("ADD", op("MULTIPLY", nx, sin_c, "nx sin", 100),
           op("MULTIPLY", ny, cos_c, "ny cos", 120), "k", 140)
    k = op("SUBTRACT", k, float(ASPECT_FLAT_EPSILON), "k-eps", 160)
    a = op("ARCTAN2", op("ABSOLUTE", s, 0.0, "|s|", 180), k, "atan2", 200)
    return op("MULTIPLY", a, DEG_PER_RAD, "degrees", 220)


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
        if t.quantity == "aspect":
            x = _aspect_distance(tree, gin, t, tok, -4 * dx, y + 120)
        else:
            x = gin.outputs[QUANTITY_INPUTS[t.quantity]]
        e0 = gin.outputs[lower_socket_name(t)]
        e1 = None if t.hard else gin.outputs[upper_socket_name(t)]
        if noise is not None:
            tn = noise
            if _scaled_noise(t):
                mul = new_node(tree, "ShaderNodeMath", f"{tok} s·rn", (-2.5 * dx, y),
                               operation="MULTIPLY")
                link(tree, noise, mul.inputs[0])
                link(tree, gin.outputs[noise_scale_socket_name(t)], mul.inputs[1])
                tn = mul.outputs[0]
            add0 = new_node(tree, "ShaderNodeMath", f"{tok} e0", (-2 * dx, y + 60), operation="ADD")
            link(tree, e0, add0.inputs[0])
            link(tree, tn, add0.inputs[1])
            e0 = add0.outputs[0]
            if e1 is not None:
                add1 = new_node(tree, "ShaderNodeMath", f"{tok} e1", (-2 * dx, y - 60),
                                operation="ADD")
                link(tree, e1, add1.inputs[0])
                link(tree, tn, add1.inputs[1])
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
        scale = node.inputs.get(noise_scale_socket_name(t))
        if scale is not None:
            scale.default_value = float(t.noise_scale)
        if t.quantity == "aspect":
            sin_c, cos_c = t.centre_sin_cos
            sin_name, cos_name = aspect_socket_names(t)
            node.inputs[sin_name].default_value = float(sin_c)
            node.inputs[cos_name].default_value = float(cos_c)
