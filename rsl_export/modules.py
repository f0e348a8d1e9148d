"""The text of the thesis's shader modules, compiled from a :class:`ScenePlan`.

Files (spec §4): ``setting.h`` (every layer's constants as ``#define``),
``turbulence.h`` (T of §3.1), ``colour.h`` (the four-colour mix per layer and
the lighting), ``bump_mapping.h`` (the bumped normal of §4.2),
``resolve_function.h`` (each layer's mask of §4.3) and ``terrain_shader.sl``
(the surface shader: per layer colour, normal, lit colour, then the tree
resolve of §4.4).

The RSL is the subset Aqsis 1.8's ``aqsl`` accepts (RSL 1): no structs or
arrays, no variables outside a function or the shader, every function defined
before it is called, exactly one ``return`` in a non-void function (an aqsl
rule), relations (``<``, ``>=``) only in conditions, ``/* */`` comments and
plain ASCII. Only what the scene uses is emitted: a layer without bump has no
bump call, a layer without crossover noise no crossover turbulence, a
switched-off limit no test, a one-colour layer no colour turbulence; when no
layer bumps, ``bump_mapping.h`` holds no code at all.

Operation order follows ``terrain_model/reference.py`` exactly:
``e0 = lower + rn``, ``e1 = upper + rn`` (analysis limits: ``rn × NOISE_SCALE``);
masks multiplied min height, max height, min slope, max slope, then the
analysis limits in plan order (fields read by ``rtc_field``: bilinear point
lookups of ``rtc_field_<name>.tex``; aspect by ``rtc_aspect_distance``);
effective mask ``M_L · M_parent``; ``result = mix(result, lit_L, M_eff)`` in
pre-order. A quality cap's dropped colour octaves are the constant ``…_BIAS``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..terrain_model.layers import FIELD_QUANTITIES
from ..terrain_model.plan import LayerPlan, ScenePlan, TurbulencePlan
from .identifiers import unique_identifiers
from .noise_bake import MARGIN as NOISE_MARGIN
from .numbers import format_float, format_int

__all__ = ["SHADER_NAME", "MODULE_FILES", "ShaderParameter", "LayerSymbols", "layer_symbols",
           "field_texture_files",
           "AOV_MASK_PREFIX", "AOV_LINEAR", "CONSTANT_SHADING", "CENTRE_FUNCTIONS", "aov_mask_names",
           "shader_parameters", "render_modules", "comment_text"]

#: The surface shader's name (its file is ``terrain_shader.sl``, compiled ``terrain_shader.slx``).
SHADER_NAME = "terrain_shader"

#: The module files, in include order (the shader last).
MODULE_FILES = ("setting.h", "turbulence.h", "colour.h", "bump_mapping.h", "resolve_function.h",
                "terrain_shader.sl")

_F32 = np.float32


# --------------------------------------------------------------------------
# Names
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class LayerSymbols:
    """The RSL names belonging to one layer."""

    index: int
    name: str
    ident: str
    """Sanitised, unique identifier (see :mod:`.identifiers`)."""

    @property
    def macro(self) -> str:
        """Prefix of the layer's ``#define``s in ``setting.h``: ``L<index>``."""
        return f"L{self.index}"


def layer_symbols(plan: ScenePlan) -> list[LayerSymbols]:
    """Identifiers for the plan's layers, in pre-order."""
    ids = unique_identifiers([lp.name for lp in plan.layers])
    return [LayerSymbols(lp.index, lp.name, ident) for lp, ident in zip(plan.layers, ids)]


@dataclass(frozen=True)
class ShaderParameter:
    """One parameter of ``terrain_shader``: its RSL type, name and default (float32 values)."""

    type: str            # "float" or "color"
    name: str
    value: tuple         # float32 components (1 for float, 3 for color)
    macro: str           # the setting.h #define holding the default

    def rsl_default(self) -> str:
        return self.macro


def comment_text(text) -> str:
    """``text`` made safe inside ``/* */`` and ``#`` comments: one ASCII line, no ``*/``."""
    s = str(text).encode("ascii", "backslashreplace").decode("ascii")
    s = " ".join(s.split())
    # no comment delimiters, no trigraphs (??/ is a backslash to a C preprocessor)
    return s.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")


def _used_colours(lp: LayerPlan) -> list[int]:
    """Indices (0..3) of the colours the layer's mix reads."""
    t1, t2, t3 = lp.colour_turbulence
    if t3 is None:
        return [0]
    used = [0]
    if t1 is not None:
        used.append(1)
    used.append(2)
    if t2 is not None:
        used.append(3)
    return used


def shader_parameters(plan: ScenePlan, symbols=None) -> list[ShaderParameter]:
    """The shader's parameters: per layer Ka, Kd and the colours its mix reads.

    Their defaults are the ``setting.h`` constants; the RIB passes the same
    values explicitly so a user can change them without recompiling.
    """
    symbols = symbols or layer_symbols(plan)
    out = []
    for lp, sym in zip(plan.layers, symbols):
        out.append(ShaderParameter("float", f"Ka_{sym.ident}", (_F32(lp.ka),), f"{sym.macro}_KA"))
        out.append(ShaderParameter("float", f"Kd_{sym.ident}", (_F32(lp.kd),), f"{sym.macro}_KD"))
        for k in _used_colours(lp):
            rgb = tuple(_F32(c) for c in lp.colours_linear[k])
            out.append(ShaderParameter("color", f"c{k + 1}_{sym.ident}", rgb, f"{sym.macro}_C{k + 1}"))
    return out


#: Arbitrary output variables of ``terrain_shader`` (``Display "+file" ... "<name>"``): each
#: layer's effective mask (its coverage after its ancestors') and the linear unlit-by-haze colour.
AOV_MASK_PREFIX = "out_eff_"
AOV_LINEAR = "out_linear"


#: The shader's uniform float parameter the RIB sets to 1 under ``ShadingInterpolation
#: "constant"``: Ci is then moved to the micropolygon's centre as the AOVs always are.
CONSTANT_SHADING = "constant_shading"

#: Aqsis 1.8 stores an output variable (an AOV) -- and Ci under constant interpolation -- from
#: a micropolygon's first grid vertex, its lowest (u, v) corner (``micropolygon.cpp``,
#: ``bucketprocessor.cpp`` StoreExtraData), half a micropolygon off the samples it covers.
#: These give the mean of a value over the micropolygon's four corners from the grid's
#: differences; Du(u) rescales them (Aqsis takes forward differences at half weight under
#: constant interpolation, centred ones under smooth: ``math/derivatives.h``). Centred
#: differences can overshoot a step, so the results are clamped: masks to 0..1, colours to
#: >= 0. The terrain shader centres its colour AOV (and Ci under constant interpolation) so;
#: its masks are computed for the micropolygon directly (:data:`COVER_HEADER`), since
#: centring a mask after the fact undershoots where it steps within a micropolygon.
CENTRE_FUNCTIONS = [
    f"{kind} rtc_centre_{name}({kind} x)\n"
    "{\n"
    "    float ku = du / max(Du(u), 1e-12);\n"
    "    float kv = dv / max(Dv(v), 1e-12);\n"
    f"    {kind} xv = Dv(x) * kv;\n"
    f"    {kind} y = x + 0.5 * (Du(x) * ku + xv) + 0.25 * Du(xv) * ku;\n"
    f"    return {clamp};\n"
    "}\n"
    for kind, name, clamp in (
        ("float", "mask", "clamp(y, 0, 1)"),
        ("color", "colour", "color(max(comp(y, 0), 0), max(comp(y, 1), 0), max(comp(y, 2), 0))"))]


#: The crossovers filtered over a micropolygon (RenderMan's analytic antialiasing). Aqsis
#: shades a grid's vertices and keeps one value a micropolygon for an AOV (or interpolates
#: between the vertices for Ci), so ``step`` puts a hard edge anywhere within half a
#: micropolygon of where it lies, and a crossover narrower than a micropolygon likewise;
#: Cycles evaluates both at every sample. With the argument taken as linear across the
#: micropolygon (its changes a, b over one micropolygon in u and v, from the grid's
#: differences rescaled by Du(u) as in :data:`CENTRE_FUNCTIONS`), a hard step becomes the share
#: of a micropolygon-sized box where x >= edge (the distribution function of the a + b-wide
#: trapezoid), a smooth one its mean over a box of the same variance. Each returns that box
#: centred on the vertex (Ci) and puts into ``share`` the box of the micropolygon the vertex
#: starts (its AOV: the argument moved half a micropolygon in u and v, exact for a linear
#: argument). Branch-free, one user-function call a statement (Aqsis 1.8 traps: a varying
#: ``if`` in an inlined function called under another's ``if`` went wrong here). Where the argument does not change across the micropolygon (the
#: smooth one: by less than 1e-3 of its band), or du = dv = 0 (point shading), both values are
#: ``step`` and ``smoothstep`` at the vertex.
COVER_HEADER = [
    "",
    "/* The crossovers filtered over a micropolygon, the argument taken as linear across it",
    " * (fu, fv: its change over one micropolygon in u and v). Each returns the filter centred",
    " * on the vertex (for Ci, which Aqsis interpolates between vertices) and puts into",
    " * share the one over the micropolygon the vertex starts (an AOV's value). Both are",
    " * step(edge, x) and smoothstep(lower, upper, x) where the micropolygon has no size. */"]
#: The hard step's, with :data:`COVER_HEADER`.
STEP_COVER_FUNCTIONS = [
    "float rtc_ramp_integral(float q)",
    "{",
    "    float c = clamp(q, 0, 1);",
    "    return 0.5 * c * c + max(q - 1, 0);",
    "}",
    "",
    "/* The share of a box where f >= 0 for f linear across it, changing by wide and narrow",
    " * (wide >= narrow > 0) along its sides and f at its centre. */",
    "float rtc_trapezoid(float f; float wide; float narrow)",
    "{",
    "    float h = 0.5 * (wide + narrow);",
    "    float fc = clamp(f, -h, h);",
    "    float g_hi = rtc_ramp_integral((fc + h) / wide);",
    "    float g_lo = rtc_ramp_integral((fc + h - narrow) / wide);",
    "    return clamp(wide / narrow * (g_hi - g_lo), 0, 1);",
    "}",
    "",
    "/* step(edge, x) over the micropolygon. */",
    "float rtc_step_cover(float edge; float x; output float share)",
    "{",
    "    float f = x - edge;",
    "    float fu = Du(f) * du / max(Du(u), 1e-12);",
    "    float fv = Dv(f) * dv / max(Dv(v), 1e-12);",
    "    float wide = max(max(abs(fu), abs(fv)), 1e-9);",
    "    float narrow = max(min(abs(fu), abs(fv)), 1e-3 * wide);",
    "    float sized = step(1e-9, max(abs(fu), abs(fv)));",
    "    share = mix(step(0, f), rtc_trapezoid(f + 0.5 * (fu + fv), wide, narrow), sized);",
    "    return mix(step(0, f), rtc_trapezoid(f, wide, narrow), sized);",
    "}",
    ""]
#: The smooth crossover's.
SMOOTH_COVER_FUNCTIONS = [
    "float rtc_smooth_integral(float q)",
    "{",
    "    float c = clamp(q, 0, 1);",
    "    return c * c * c - 0.5 * c * c * c * c + max(q - 1, 0);",
    "}",
    "",
    "/* smoothstep(0, 1, ramp) averaged over a box w wide around ramp (w >= 1e-3). */",
    "float rtc_smooth_box(float ramp; float w)",
    "{",
    "    float rc = clamp(ramp, -0.5 * w, 1 + 0.5 * w);",
    "    float g_hi = rtc_smooth_integral(rc + 0.5 * w);",
    "    float g_lo = rtc_smooth_integral(rc - 0.5 * w);",
    "    return clamp((g_hi - g_lo) / w, 0, 1);",
    "}",
    "",
    "/* smoothstep(lower, upper, x) over the micropolygon. */",
    "float rtc_smooth_cover(float lower; float upper; float x; output float share)",
    "{",
    "    float ramp = (x - lower) / (upper - lower);",
    "    float ru = Du(ramp) * du / max(Du(u), 1e-12);",
    "    float rv = Dv(ramp) * dv / max(Dv(v), 1e-12);",
    "    float wr = sqrt(ru * ru + rv * rv);",
    "    float w = max(wr, 1e-3);",
    "    float sized = step(1e-3, wr);",
    "    share = mix(smoothstep(0, 1, ramp), rtc_smooth_box(ramp + 0.5 * (ru + rv), w), sized);",
    "    return mix(smoothstep(0, 1, ramp), rtc_smooth_box(ramp, w), sized);",
    "}"]


def aov_mask_names(symbols) -> list:
    """The shader's effective-mask AOV names, one per layer in pre-order."""
    return [f"{AOV_MASK_PREFIX}{sym.ident}" for sym in symbols]


# --------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------

def _num(x) -> str:
    return format_float(x)


def _scalar_define(value) -> str:
    text = _num(value)
    return f"({text})" if text.startswith("-") else text


def _triple(kind: str, values) -> str:
    return f"{kind} (" + ", ".join(_num(v) for v in values) + ")"


def _check_octave_table(tp: TurbulencePlan, what: str):
    """The RSL loop (f /= p, a *= p in float32) must reproduce the plan's table exactly."""
    p = _F32(tp.persistence)
    f = _F32(tp.frequencies[0])
    a = _F32(tp.amplitudes[0])
    with np.errstate(over="ignore", under="ignore"):
        for i in range(tp.octaves):
            if f != tp.frequencies[i] or a != tp.amplitudes[i]:
                raise ValueError(f"{what}: octave {i} of the plan is not f_0/p^i, a_0·p^i in float32; "
                                 "the RSL turbulence loop cannot reproduce it")
            f = _F32(f / p)
            a = _F32(a * p)


def _turbulence_defines(prefix: str, tp: TurbulencePlan, what: str) -> list[str]:
    _check_octave_table(tp, what)
    out = [
        f"#define {prefix}_FREQ {_scalar_define(tp.frequency)}",
        f"#define {prefix}_AMP {_scalar_define(tp.amplitude)}",
        f"#define {prefix}_OCTAVES {format_int(tp.octaves)}",
        f"#define {prefix}_PERSISTENCE {_scalar_define(tp.persistence)}",
    ]
    if tp.bias != 0.0:
        out += ["/* the mean of the octaves a quality cap dropped, added to T */",
                f"#define {prefix}_BIAS {_scalar_define(tp.bias)}"]
    return out


def _biased(call: str, prefix: str, tp: TurbulencePlan | None) -> str:
    """``call`` plus the turbulence's :attr:`TurbulencePlan.bias` when it has one."""
    if tp is None or tp.bias == 0.0:
        return call
    return f"{call} + {prefix}_BIAS"


def _turbulence_call(point: str, prefix: str, offset_macro: str, baked: str | None = None) -> str:
    """The RSL call of one turbulence; ``baked``: the macro prefix of its baked part
    (``noise_bake``), whose texture holds its coarse octaves."""
    if baked is not None:
        return (f"rtc_turbulence_baked({point}, {baked}_MAP, {baked}_CHANNEL, {baked}_SCALE, "
                f"{baked}_REST_FREQ, {baked}_REST_AMP, {baked}_REST_OCTAVES, "
                f"{prefix}_PERSISTENCE, {offset_macro})")
    return (f"rtc_turbulence({point}, {prefix}_FREQ, {prefix}_AMP, {prefix}_OCTAVES, "
            f"{prefix}_PERSISTENCE, {offset_macro})")


_SLOT_KIND = {0: "COLOUR1", 1: "COLOUR2", 2: "COLOUR3", 3: "BUMP", 4: "CROSS"}


def _baked_prefix(feat, lp, slot) -> str | None:
    """``L<i>_<KIND>`` when the turbulence (layer, slot) is baked, else None."""
    if feat.bake is None or feat.bake.get(lp.index, slot) is None:
        return None
    return f"L{lp.index}_{_SLOT_KIND[slot]}"


def _baked_defines(bake, lp) -> list:
    from .noise_bake import texture_files

    out = []
    for slot in range(5):
        e = bake.get(lp.index, slot) if bake is not None else None
        if e is None:
            continue
        key = f"L{lp.index}_{_SLOT_KIND[slot]}"
        tp = e.tp
        rest = tp.octaves - e.split
        f = tp.frequencies[e.split] if rest else _F32(0)
        a = tp.amplitudes[e.split] if rest else _F32(0)
        out += [f"/* octaves 0..{e.split - 1} baked, {rest} procedural */",
                f"#define {key}_MAP \"{texture_files(e.texture)[1]}\"",
                f"#define {key}_CHANNEL {format_int(e.channel)}",
                f"#define {key}_SCALE {_scalar_define(np.float32(e.scale))}",
                f"#define {key}_REST_FREQ {_scalar_define(f)}",
                f"#define {key}_REST_AMP {_scalar_define(a)}",
                f"#define {key}_REST_OCTAVES {format_int(rest)}"]
    return out


def _shared_colour_turbulence(lp: LayerPlan) -> TurbulencePlan | None:
    present = [t for t in lp.colour_turbulence if t is not None]
    if not present:
        return None
    first = present[0]
    for t in present[1:]:
        same = (t.octaves == first.octaves and np.array_equal(t.frequencies, first.frequencies)
                and np.array_equal(t.amplitudes, first.amplitudes)
                and _F32(t.persistence) == _F32(first.persistence)
                and _F32(t.bias) == _F32(first.bias))
        if not same:
            raise ValueError(f"layer {lp.name!r}: the three colour turbulences differ in f, a, n or p; "
                             "the export shares one set of colour-noise constants per layer")
    return first


_TERM_MACRO = {"min_height": "MIN_HEIGHT", "max_height": "MAX_HEIGHT",
               "min_slope": "MIN_SLOPE", "max_slope": "MAX_SLOPE", "aspect": "ASPECT",
               **{f"{b}_{q}": f"{b}_{q}".upper() for q in FIELD_QUANTITIES
                  for b in ("min", "max")}}


def field_texture_files(name: str) -> tuple:
    """(tiff, texture) file names of the analysis field ``name`` (``terrain_fields``)."""
    return f"rtc_field_{name}.tif", f"rtc_field_{name}.tex"


def _term_x(term) -> str:
    """The RSL variable a term compares (inside the mask function)."""
    if term.quantity in ("height", "slope"):
        return term.quantity
    if term.quantity == "aspect":
        return "x_" + term.kind
    return "field_" + term.quantity


def _scaled_noise(term) -> bool:
    return term.quantity not in ("height", "slope")


def _header(filename: str, role: str, scene_name: str, version: str) -> list[str]:
    return [
        "/*",
        f" * {filename} -- {role}",
        f" * Written by RTC Terrain {comment_text(version)} from the scene \"{comment_text(scene_name)}\".",
        " * RenderMan Shading Language 1 for Aqsis 1.8: compile with  aqsl -I. terrain_shader.sl",
        " * Generated: re-export instead of editing; every number is the float32 value of the",
        " * scene's compiled plan, written so that it reads back bit-exactly.",
        " */",
    ]


def _guard(filename: str) -> str:
    return "RTC_" + filename.upper().replace(".", "_")


# --------------------------------------------------------------------------
# The modules
# --------------------------------------------------------------------------

class _Features:
    """Which parts of the model the scene uses."""

    def __init__(self, plan: ScenePlan, bake=None):
        self.bake = bake
        self.bump = any(lp.bump is not None for lp in plan.layers)
        self.plain_normal = any(lp.bump is None for lp in plan.layers)
        self.height = any(t.quantity == "height" for lp in plan.layers for t in lp.mask_terms)
        self.slope = any(t.quantity == "slope" for lp in plan.layers for t in lp.mask_terms)
        self.fields = plan.fields
        self.aspect = plan.uses_aspect
        self.crossover = any(lp.crossover is not None for lp in plan.layers)
        self.colour_noise = any(not lp.constant_colour for lp in plan.layers)
        self.turbulence = self.bump or self.crossover or self.colour_noise
        self.masks = any(lp.mask_terms for lp in plan.layers)


def _setting_h(plan, symbols, head, bake=None) -> str:
    g = _guard("setting.h")
    out = head + [
        f"#ifndef {g}",
        f"#define {g} 1",
        "",
        "/* Units: metres (heights, bump size, noise offsets), degrees (slopes), cycles per metre",
        " * (noise frequency); colours are scene-linear RGB (converted from the scene's sRGB).",
        " * Heights are metres above the terrain's lowest sample; ratio limits are already",
        f" * converted with the terrain's height range of {comment_text(_num(plan.height_range_m))} m.",
        " * A turbulence is T(P; FREQ, AMP, OCTAVES, PERSISTENCE, OFFSET) of turbulence.h;",
        " * bump FREQ and AMP already include mimic and bumpiness. A limit with LOWER/UPPER is a",
        " * smooth band (crossover); one with EDGE is a hard step (zero-width crossover). */",
    ]
    for lp, sym in zip(plan.layers, symbols):
        m = sym.macro
        if lp.is_root:
            where = "the base surface: covers everywhere"
        else:
            parent = symbols[lp.parent]
            where = f"child of layer {parent.index} \"{comment_text(parent.name)}\""
        out += ["", f"/* Layer {lp.index} \"{comment_text(lp.name)}\" (identifier {sym.ident}): {where} */",
                f"#define {m}_KA {_scalar_define(lp.ka)}",
                f"#define {m}_KD {_scalar_define(lp.kd)}"]
        for k in _used_colours(lp):
            out.append(f"#define {m}_C{k + 1} {_triple('color', lp.colours_linear[k])}")
        shared = _shared_colour_turbulence(lp)
        if shared is None:
            out.append("/* one colour: no colour noise */")
        else:
            out += _turbulence_defines(f"{m}_COLOUR", shared, f"layer {lp.name!r} colour noise")
            for slot, t in enumerate(lp.colour_turbulence, start=1):
                if t is not None:
                    out.append(f"#define {m}_COLOUR_OFFSET{slot} {_triple('vector', t.offset)}")
        if lp.bump is not None:
            out.append(f"#define {m}_BUMP_SIZE {_scalar_define(lp.bump.distance_m)}")
            out += _turbulence_defines(f"{m}_BUMP", lp.bump.turbulence, f"layer {lp.name!r} bump")
            out.append(f"#define {m}_BUMP_OFFSET {_triple('vector', lp.bump.turbulence.offset)}")
        for term in lp.mask_terms:
            key = f"{m}_{_TERM_MACRO[term.kind]}"
            if term.hard:
                out.append(f"#define {key}_EDGE {_scalar_define(term.lower)}")
            else:
                out.append(f"#define {key}_LOWER {_scalar_define(term.lower)}")
                out.append(f"#define {key}_UPPER {_scalar_define(term.upper)}")
            if lp.crossover is not None and _scaled_noise(term):
                out.append(f"#define {key}_NOISE_SCALE {_scalar_define(term.noise_scale)}")
            if term.quantity == "aspect":
                sin_c, cos_c = term.centre_sin_cos
                out.append(f"/* aspect sector centred on {term.centre_deg:g} degrees (compass) */")
                out.append(f"#define {key}_SIN {_scalar_define(sin_c)}")
                out.append(f"#define {key}_COS {_scalar_define(cos_c)}")
        if lp.crossover is not None:
            out += _turbulence_defines(f"{m}_CROSS", lp.crossover, f"layer {lp.name!r} crossover noise")
            out.append(f"#define {m}_CROSS_OFFSET {_triple('vector', lp.crossover.offset)}")
        out += _baked_defines(bake, lp)
    if plan.fields:
        g2 = plan.field_grid
        if g2 is None:
            raise ValueError("the plan reads analysis fields but has no field_grid "
                             "(compile it with terrain.plan_for)")
        out += ["", "/* Analysis fields (terrain_fields): one texture each over the map's samples,",
                " * cols x rows at cellx (east-west) x celly (north-south) metres; x0 = the west",
                " * column's x, y1 = the north row's y; bilinear between the samples. */",
                f"#define RTC_FIELD_COLS {format_int(g2.cols)}",
                f"#define RTC_FIELD_ROWS {format_int(g2.rows)}",
                f"#define RTC_FIELD_CELLX {_scalar_define(np.float32(g2.cell_x_m))}",
                f"#define RTC_FIELD_CELLY {_scalar_define(np.float32(g2.cell_y_m))}",
                f"#define RTC_FIELD_X0 {_scalar_define(np.float32(g2.x0))}",
                f"#define RTC_FIELD_Y1 {_scalar_define(np.float32(g2.y1))}"]
        for name in plan.fields:
            out.append(f"#define RTC_FIELD_{name.upper()}_MAP \"{field_texture_files(name)[1]}\"")
    if bake is not None:
        out += ["", "/* Baked noise (noise_bake): the coarse octaves are textures over the map,",
                " * x from RTC_MAP_X0 over RTC_MAP_WIDTH metres, y from RTC_MAP_Y1 (north edge)",
                " * southwards over RTC_MAP_HEIGHT metres. */",
                f"#define RTC_MAP_X0 {_scalar_define(np.float32(bake.x0))}",
                f"#define RTC_MAP_Y1 {_scalar_define(np.float32(bake.y0 + bake.extent_y))}",
                f"#define RTC_MAP_WIDTH {_scalar_define(np.float32(bake.extent_x))}",
                f"#define RTC_MAP_HEIGHT {_scalar_define(np.float32(bake.extent_y))}"]
    out += ["", f"#endif /* {g} */", ""]
    return "\n".join(out)


def _turbulence_h(feat, head) -> str:
    g = _guard("turbulence.h")
    out = head + [f"#ifndef {g}", f"#define {g} 1", ""]
    if not feat.turbulence:
        out += ["/* This scene uses no turbulence (one-colour layers, no bump, no crossover noise). */"]
    else:
        out += [
            "/* T(P; f, a, n, p, o) = sum over i < n of a_i * |2 noise((P + o) f_i) - 1|",
            " * with f_0 = f, a_0 = a, f_{i+1} = f_i / p, a_{i+1} = a_i p (spec 3.1), computed in",
            " * float32 exactly as the plan's octave table. Aqsis's noise() returns [0, 1]; it is not",
            " * Cycles' Perlin noise, so patterns differ from the Blender render (statistics agree).",
            " * Pt is in \"shader\" space: the terrain's object space in metres. */",
            "float rtc_turbulence(point Pt; float freq, amp, octaves, persistence; vector offset)",
            "{",
            "    point q = Pt + offset;",
            "    float f = freq;",
            "    float a = amp;",
            "    float total = 0;",
            "    float i;",
            "    float nv;",
            "    for (i = 0; i < octaves; i += 1) {",
            "        nv = noise(q * f);",
            "        total += a * abs(2 * nv - 1);",
            "        f = f / persistence;",
            "        a = a * persistence;",
            "    }",
            "    return total;",
            "}",
        ]
        if feat.bake is not None:
            out += [
                "",
                "/* The same T with its coarse octaves read from a texture of Cycles' noise on the",
                " * terrain (noise_bake: presharpened T_low / scale, channel of map), the rest",
                " * (from freq, amp) procedural. */",
                '#include "setting.h"',
                "float rtc_turbulence_baked(point Pt; string map; float channel, scale, freq, amp,",
                "                           octaves, persistence; vector offset)",
                "{",
                "    float ss = (xcomp(Pt) - RTC_MAP_X0) / RTC_MAP_WIDTH;",
                "    float tt = (RTC_MAP_Y1 - ycomp(Pt)) / RTC_MAP_HEIGHT;",
                f"    float low = scale * ({1 + 2 * NOISE_MARGIN:g} * float texture(map[channel], ss, tt)"
                f" - {NOISE_MARGIN:g});",
                "    float high = rtc_turbulence(Pt, freq, amp, octaves, persistence, offset);",
                "    return low + high;",
                "}",
            ]
    out += ["", f"#endif /* {g} */", ""]
    return "\n".join(out)


def _colour_h(plan, symbols, feat, head) -> str:
    g = _guard("colour.h")
    out = head + [f"#ifndef {g}", f"#define {g} 1", "", '#include "setting.h"',
                  '#include "turbulence.h"', "",
                  "/* Lit colour of one layer (spec 4.1): Ct (Ka ambient() + Kd diffuse(Nf)); the shader",
                  " * multiplies by Oi once, after the layers are mixed (as Cycles mixes closures). */",
                  "color rtc_lit(color Ct; normal Nf; float Ka, Kd)",
                  "{",
                  "    return Ct * (Ka * ambient() + Kd * diffuse(Nf));",
                  "}"]
    for lp, sym in zip(plan.layers, symbols):
        if lp.constant_colour:
            continue
        m = sym.macro
        t1, t2, t3 = lp.colour_turbulence
        t1_plan, t2_plan, t3_plan = t1, t2, t3
        params = ["color c1"]
        if t1 is not None:
            params.append("color c2")
        params.append("color c3")
        if t2 is not None:
            params.append("color c4")
        out += ["", f"/* Layer {lp.index} \"{comment_text(lp.name)}\": four-colour mix (spec 4.1):",
                " * Ct = mix(mix(c1, c2, ss(t1)), mix(c3, c4, ss(t2)), ss(t3)), ss = smoothstep(0, 1, .)",
                " * (a mix between two equal colours is left out). */",
                f"color rtc_colour_{sym.ident}(point Psh; " + "; ".join(params) + ")",
                "{"]
        if t1 is not None:
            out.append(f"    float t1 = {_biased(_turbulence_call('Psh', m + '_COLOUR', m + '_COLOUR_OFFSET1', _baked_prefix(feat, lp, 0)), m + '_COLOUR', t1_plan)};")
        if t2 is not None:
            out.append(f"    float t2 = {_biased(_turbulence_call('Psh', m + '_COLOUR', m + '_COLOUR_OFFSET2', _baked_prefix(feat, lp, 1)), m + '_COLOUR', t2_plan)};")
        out.append(f"    float t3 = {_biased(_turbulence_call('Psh', m + '_COLOUR', m + '_COLOUR_OFFSET3', _baked_prefix(feat, lp, 2)), m + '_COLOUR', t3_plan)};")
        c12 = "mix(c1, c2, smoothstep(0, 1, t1))" if t1 is not None else "c1"
        c34 = "mix(c3, c4, smoothstep(0, 1, t2))" if t2 is not None else "c3"
        out += [f"    color c12 = {c12};",
                f"    color c34 = {c34};",
                "    return mix(c12, c34, smoothstep(0, 1, t3));",
                "}"]
    out += ["", f"#endif /* {g} */", ""]
    return "\n".join(out)


def _bump_h(feat, head) -> str:
    g = _guard("bump_mapping.h")
    out = head + [f"#ifndef {g}", f"#define {g} 1", ""]
    if not feat.bump:
        out += ["/* No layer of this scene bumps: nothing here. */"]
    else:
        out += ['#include "turbulence.h"', "",
                "/* Bumped normal (spec 4.2): P' = P + size * T(P) * N, Nf = calculatenormal(P'),",
                " * kept on the side of Nup whatever the surface's orientation. Pcur: P in \"current\"",
                " * space (the camera transform is rigid, so metres there are metres in the terrain's",
                " * space); Psh: P in \"shader\" space, where the noise is evaluated; Nup: the unit",
                " * geometric normal facing the viewer. */",
                "normal rtc_bump(point Pcur, Psh; normal Nup;",
                "                float size, freq, amp, octaves, persistence; vector offset)",
                "{",
                "    float tb = rtc_turbulence(Psh, freq, amp, octaves, persistence, offset);",
                "    point Pb = Pcur + size * tb * Nup;",
                "    normal Nb = normalize(calculatenormal(Pb));",
                "    /* into a variable first: Aqsis 1.8.4 crashes on returning ?: of a varying normal */",
                "    normal Nr = Nb . Nup < 0 ? -Nb : Nb;",
                "    return Nr;",
                "}"]
        if feat.bake is not None and any(k[1] == 3 for k in feat.bake.entries):
            out += ["",
                    "/* The same with the turbulence's coarse octaves baked (rtc_turbulence_baked). */",
                    "normal rtc_bump_baked(point Pcur, Psh; normal Nup; float size; string map;",
                    "                      float channel, scale, freq, amp, octaves, persistence;",
                    "                      vector offset)",
                    "{",
                    "    float tb = rtc_turbulence_baked(Psh, map, channel, scale, freq, amp, octaves,",
                    "                                    persistence, offset);",
                    "    point Pb = Pcur + size * tb * Nup;",
                    "    normal Nb = normalize(calculatenormal(Pb));",
                    "    normal Nr = Nb . Nup < 0 ? -Nb : Nb;",
                    "    return Nr;",
                    "}"]
    out += ["", f"#endif /* {g} */", ""]
    return "\n".join(out)


def _mask_inputs(lp: LayerPlan) -> list[str]:
    """The float inputs of a layer's mask function, in order (height, slope, fields)."""
    quantities = {t.quantity for t in lp.mask_terms}
    names = [q for q in ("height", "slope") if q in quantities]
    return names + ["field_" + q for q in FIELD_QUANTITIES if q in quantities]


def _mask_params(lp: LayerPlan) -> list[str]:
    params = []
    if lp.crossover is not None:
        params.append("point Psh")
    floats = _mask_inputs(lp)
    if floats:
        params.append("float " + ", ".join(floats))
    if any(t.quantity == "aspect" for t in lp.mask_terms):
        params.append("normal Nsh")
    params.append("output float share")
    return params


def _mask_args(lp: LayerPlan) -> list[str]:
    args = []
    if lp.crossover is not None:
        args.append("Psh")
    args += _mask_inputs(lp)
    if any(t.quantity == "aspect" for t in lp.mask_terms):
        args.append("Nsh")
    return args


def _field_functions(feat) -> list[str]:
    out = []
    if feat.fields:
        out += ["",
                "/* An analysis field at the point: bilinear between the four samples around it",
                " * (point lookups at the texel centres; row 0 = north), clamped to the map. */",
                "float rtc_field(string map; point Psh)",
                "{",
                "    float c = clamp((xcomp(Psh) - RTC_FIELD_X0) / RTC_FIELD_CELLX, 0, RTC_FIELD_COLS - 1);",
                "    float r = clamp((RTC_FIELD_Y1 - ycomp(Psh)) / RTC_FIELD_CELLY, 0, RTC_FIELD_ROWS - 1);",
                "    float c0 = min(floor(c), RTC_FIELD_COLS - 2);",
                "    float r0 = min(floor(r), RTC_FIELD_ROWS - 2);",
                "    float fc = c - c0;",
                "    float fr = r - r0;",
                "    float s0 = (c0 + 0.5) / RTC_FIELD_COLS;",
                "    float s1 = (c0 + 1.5) / RTC_FIELD_COLS;",
                "    float t0 = (r0 + 0.5) / RTC_FIELD_ROWS;",
                "    float t1 = (r0 + 1.5) / RTC_FIELD_ROWS;",
                "    float v00 = float texture(map[0], s0, t0, s0, t0, s0, t0, s0, t0);",
                "    float v01 = float texture(map[0], s1, t0, s1, t0, s1, t0, s1, t0);",
                "    float v10 = float texture(map[0], s0, t1, s0, t1, s0, t1, s0, t1);",
                "    float v11 = float texture(map[0], s1, t1, s1, t1, s1, t1, s1, t1);",
                "    float top = v00 * (1 - fc) + v01 * fc;",
                "    float bottom = v10 * (1 - fc) + v11 * fc;",
                "    return top * (1 - fr) + bottom * fr;",
                "}"]
    if feat.aspect:
        out += ["",
                "/* Degrees (0..180) between the compass direction the slope faces and a sector's",
                " * centre (sin, cos): atan2(|across|, along - 1e-9), across = nx cos - ny sin,",
                " * along = nx sin + ny cos; flat ground faces nowhere (180 degrees from every",
                " * centre). */",
                "float rtc_aspect_distance(normal Nsh; float sinc; float cosc)",
                "{",
                "    normal n = normalize(Nsh);",
                "    float across = xcomp(n) * cosc - ycomp(n) * sinc;",
                "    float along = xcomp(n) * sinc + ycomp(n) * cosc;",
                "    along = along - 1e-9;",
                "    return degrees(atan(abs(across), along));",
                "}"]
    return out


def _resolve_h(plan, symbols, feat, head) -> str:
    g = _guard("resolve_function.h")
    out = head + [f"#ifndef {g}", f"#define {g} 1", ""]
    if not feat.masks:
        out += ["/* No layer of this scene has a height or slope limit: every layer covers",
                " * its parent fully, so nothing is resolved here. */"]
    else:
        out += ['#include "setting.h"']
        if feat.crossover:
            out.append('#include "turbulence.h"')
        out += _field_functions(feat)
        terms = [t for lp in plan.layers for t in lp.mask_terms]
        out += COVER_HEADER
        if any(t.hard for t in terms):
            out += STEP_COVER_FUNCTIONS
        if not all(t.hard for t in terms):
            out += SMOOTH_COVER_FUNCTIONS
        if feat.slope:
            out += ["",
                    "/* Slope in degrees (Deviation 1): degrees(acos(clamp(|n_up|, 0, 1))) of the unbumped",
                    " * normal in \"shader\" space (the terrain's object space, z up). */",
                    "float rtc_slope_degrees(normal Nsh)",
                    "{",
                    "    normal n = normalize(Nsh);",
                    "    return degrees(acos(clamp(abs(zcomp(n)), 0, 1)));",
                    "}"]
        for lp, sym in zip(plan.layers, symbols):
            if not lp.mask_terms:
                continue
            m = sym.macro
            out += ["", f"/* Layer {lp.index} \"{comment_text(lp.name)}\": its own mask M_L (spec 4.3),",
                    " * the product of its limits; a band lies inside the allowed range. height: metres",
                    " * above the lowest sample; slope: degrees."
                    + (" The crossover noise rn is added in each limit's own unit (Deviation 2). */"
                       if lp.crossover is not None else " No crossover noise. */"),
                    f"float rtc_mask_{sym.ident}(" + "; ".join(_mask_params(lp)) + ")",
                    "{"]
            rn = ""
            if lp.crossover is not None:
                out.append(f"    float rn = {_turbulence_call('Psh', m + '_CROSS', m + '_CROSS_OFFSET', _baked_prefix(feat, lp, 4))};")
                rn = " + rn"
            names, shares = [], []
            for term in lp.mask_terms:
                key = f"{m}_{_TERM_MACRO[term.kind]}"
                var = "m_" + term.kind
                cvar = "mc_" + term.kind
                x = _term_x(term)
                if term.quantity == "aspect":
                    out.append(f"    float {x} = rtc_aspect_distance(Nsh, {key}_SIN, {key}_COS);")
                trn = rn
                if rn and _scaled_noise(term):
                    trn = f" + rn * {key}_NOISE_SCALE"
                if term.hard:
                    expr = f"rtc_step_cover({key}_EDGE{trn}, {x}, {cvar})"
                else:
                    expr = f"rtc_smooth_cover({key}_LOWER{trn}, {key}_UPPER{trn}, {x}, {cvar})"
                out.append(f"    float {cvar};")
                if term.rising:
                    out.append(f"    float {var} = {expr};")
                else:
                    out += [f"    float {var} = 1 - {expr};", f"    {cvar} = 1 - {cvar};"]
                names.append(var)
                shares.append(cvar)
            out += [f"    share = {' * '.join(shares)};",
                    f"    return {' * '.join(names)};", "}"]
    out += ["", f"#endif /* {g} */", ""]
    return "\n".join(out)


def _shader_sl(plan, symbols, feat, params, head) -> str:
    out = head + ['#include "setting.h"', '#include "turbulence.h"', '#include "colour.h"',
                  '#include "bump_mapping.h"', '#include "resolve_function.h"', "",
                  "/* The terrain's surface (spec 4): per layer in pre-order its colour, normal and lit",
                  " * colour; result = mix(result, lit_L, M_eff) with M_eff = M_L times its ancestors'",
                  " * masks (spec 4.4). Parameters: each layer's Ka, Kd and the colours it mixes, with",
                  " * the setting.h values as defaults (the RIB passes the same values). */",
                  CENTRE_FUNCTIONS[1],    # rtc_centre_colour (the masks' AOVs: each micropolygon's share)
                  f"surface {SHADER_NAME}("]
    decls = [f"    {p.type} {p.name} = {p.rsl_default()}" for p in params]
    decls.append(f"    float {CONSTANT_SHADING} = 0")
    decls += [f"    output varying float {name} = 0" for name in aov_mask_names(symbols)]
    decls.append(f"    output varying color {AOV_LINEAR} = 0")
    out.append(";\n".join(decls))
    out += [")", "{", "    point Psh = transform(\"shader\", P);"]
    if feat.height:
        out.append("    float height = zcomp(Psh);")
    if feat.slope:
        out.append("    float slope = rtc_slope_degrees(ntransform(\"shader\", N));")
    for name in feat.fields:
        out.append(f"    float field_{name} = rtc_field(RTC_FIELD_{name.upper()}_MAP, Psh);")
    if feat.aspect:
        out.append("    normal Nsh = ntransform(\"shader\", N);")
    if feat.bump:
        out.append("    normal Nup = faceforward(normalize(Ng), I);")
    if feat.plain_normal:
        out.append("    normal Nf = faceforward(normalize(N), I);")
    eff, eff_share = {}, {}
    for lp, sym in zip(plan.layers, symbols):
        i = sym.ident
        m = sym.macro
        if lp.is_root:
            what = "the base"
        else:
            what = f"child of \"{comment_text(symbols[lp.parent].name)}\""
        out += ["", f"    /* Layer {lp.index} \"{comment_text(lp.name)}\" ({what}) */"]
        if not lp.is_root:
            parent_eff = eff.get(lp.parent)
            if lp.mask_terms:
                own = f"rtc_mask_{i}(" + ", ".join(_mask_args(lp) + [f"Mc_{i}"]) + ")"
                out.append(f"    float Mc_{i};")
                if parent_eff is None:
                    out.append(f"    float M_{i} = {own};")
                else:
                    out += [f"    float M_{i} = {own} * {parent_eff};",
                            f"    Mc_{i} = Mc_{i} * {eff_share[lp.parent]};"]
                eff[lp.index] = f"M_{i}"
                eff_share[lp.index] = f"Mc_{i}"
            else:
                eff[lp.index] = parent_eff
                eff_share[lp.index] = eff_share.get(lp.parent)
        if lp.constant_colour:
            colour = f"c1_{i}"
        else:
            t1, t2, _ = lp.colour_turbulence
            args = [f"c1_{i}"] + ([f"c2_{i}"] if t1 is not None else []) + [f"c3_{i}"] \
                + ([f"c4_{i}"] if t2 is not None else [])
            out.append(f"    color Ct_{i} = rtc_colour_{i}(Psh, {', '.join(args)});")
            colour = f"Ct_{i}"
        baked_bump = _baked_prefix(feat, lp, 3) if lp.bump is not None else None
        if baked_bump is not None:
            b = baked_bump
            out.append(f"    normal Nf_{i} = rtc_bump_baked(P, Psh, Nup, {m}_BUMP_SIZE, {b}_MAP, "
                       f"{b}_CHANNEL, {b}_SCALE, {b}_REST_FREQ, {b}_REST_AMP, {b}_REST_OCTAVES, "
                       f"{m}_BUMP_PERSISTENCE, {m}_BUMP_OFFSET);")
        elif lp.bump is not None:
            out.append(f"    normal Nf_{i} = rtc_bump(P, Psh, Nup, {m}_BUMP_SIZE, {m}_BUMP_FREQ, "
                       f"{m}_BUMP_AMP, {m}_BUMP_OCTAVES, {m}_BUMP_PERSISTENCE, {m}_BUMP_OFFSET);")
        normal = f"Nf_{i}" if lp.bump is not None else "Nf"
        lit = f"rtc_lit({colour}, {normal}, Ka_{i}, Kd_{i})"
        if lp.is_root:
            out.append(f"    color result = {lit};")
            out.append(f"    {AOV_MASK_PREFIX}{i} = 1;")
        elif eff[lp.index] is None:
            out.append(f"    result = {lit};  /* no limits here or above: covers its parent fully */")
            out.append(f"    {AOV_MASK_PREFIX}{i} = 1;")
        else:
            out.append(f"    result = mix(result, {lit}, {eff[lp.index]});")
            out.append(f"    {AOV_MASK_PREFIX}{i} = {eff_share[lp.index]};"
                       "  /* over the micropolygon this vertex starts */")
    out += ["", "    Oi = Os;", "    Ci = Oi * result;",
            "    /* Aqsis keeps these from a micropolygon's first vertex: moved to its centre */",
            f"    if ({CONSTANT_SHADING} != 0) {{",
            "        Ci = rtc_centre_colour(Ci);",
            "    }",
            f"    {AOV_LINEAR} = rtc_centre_colour(result);"]
    out += ["}", ""]
    return "\n".join(out)


def render_modules(plan: ScenePlan, *, scene_name: str, version: str, symbols=None,
                   bake=None) -> dict:
    """All six module texts, ``{file name: text}``, in :data:`MODULE_FILES` order; ``bake``
    (a ``noise_bake.NoiseBake``) reads the coarse octaves of its turbulences from textures."""
    symbols = symbols or layer_symbols(plan)
    feat = _Features(plan, bake)
    params = shader_parameters(plan, symbols)

    def head(name, role):
        return _header(name, role, scene_name, version)

    texts = {
        "setting.h": _setting_h(plan, symbols, head("setting.h", "every layer's parameters"), bake),
        "turbulence.h": _turbulence_h(feat, head("turbulence.h", "the turbulence T of spec 3.1")),
        "colour.h": _colour_h(plan, symbols, feat,
                              head("colour.h", "each layer's colour from its four colours, and lighting")),
        "bump_mapping.h": _bump_h(feat, head("bump_mapping.h", "perturbed normals from turbulence")),
        "resolve_function.h": _resolve_h(plan, symbols, feat,
                                         head("resolve_function.h",
                                              "where each layer shows: height/slope limits, crossovers")),
        "terrain_shader.sl": _shader_sl(plan, symbols, feat, params,
                                        head("terrain_shader.sl", "the terrain's surface shader")),
    }
    return {name: texts[name] for name in MODULE_FILES}
