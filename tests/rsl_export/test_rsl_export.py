"""RSL export: the shader modules parse and check, emit only what the scene uses, carry
the plan's float32 constants exactly, and compute what the numpy reference computes.

Aqsis cannot be installed here; ``rsl_parser`` stands in for ``aqsl`` (a parser and
checker modelled on aqsl's grammar) and, with its evaluator, for ``aqsis`` (the
shader run on numpy arrays, with the reference's noise plugged in for RSL noise()).

Regenerate the golden files with ``RTC_REGEN_GOLDEN=1 pytest tests/rsl_export/test_rsl_export.py``.
"""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import rsl_parser as rp  # noqa: E402

from rtc_terrain.rsl_export import EXPORT_FILES, ExportError, export_scene, rtc_version  # noqa: E402
from rtc_terrain.rsl_export import export as export_module  # noqa: E402
from rtc_terrain.rsl_export.identifiers import (RESERVED, is_identifier,  # noqa: E402
                                                sanitize_identifier, unique_identifiers)
from rtc_terrain.rsl_export.modules import MODULE_FILES, layer_symbols, render_modules  # noqa: E402
from rtc_terrain.rsl_export.numbers import format_float, format_float_array  # noqa: E402
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.errors import RTCError  # noqa: E402
from rtc_terrain.terrain_model.heightmap import Heightmap  # noqa: E402
from rtc_terrain.terrain_model.layers import (BumpParams, Conditions, Layer, NoiseParams,  # noqa: E402
                                              iter_preorder)
from rtc_terrain.terrain_model.noise import noise3  # noqa: E402
from rtc_terrain.terrain_model.plan import plan_scene  # noqa: E402
from rtc_terrain.terrain_model.scene import (AmbientSpec, CameraSpec, ImageSpec, Scene,  # noqa: E402
                                             SunSpec, TerrainSpec)
from rtc_terrain.terrain_model.terrain import lighting_for, plan_for  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
GOLDEN = pathlib.Path(__file__).resolve().parents[1] / "golden" / "ruapehu"
_F32 = np.float32

#: The built-ins the exported modules may call (each is in rsl_parser.BUILTINS too).
EXPECTED_BUILTINS = {"noise", "abs", "smoothstep", "step", "mix", "normalize", "calculatenormal",
                     "faceforward", "ambient", "diffuse", "transform", "ntransform", "acos",
                     "degrees", "clamp", "zcomp", "max", "min", "comp", "sqrt", "Du", "Dv"}


# --------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------

def rgb(*c):
    return tuple(v / 255.0 for v in c)


def pyramid(rows=10, cols=12, peak=40, step=6):
    """An integer-valued (so platform-exact) stepped pyramid, float32 metres."""
    r, c = np.mgrid[0:rows, 0:cols]
    h = peak - step * np.maximum(np.abs(r - rows // 2), np.abs(c - cols // 2)) + (r * 7 + c * 3) % 5
    return np.maximum(h, 0).astype(np.float32)


def ruapehu_layers(bump=True) -> Layer:
    """The thesis's Mount Ruapehu layers (spec §7.1)."""
    def b(f, a, n, p):
        return BumpParams(bump, NoiseParams(f, a, n, p), size_m=0.25)

    base = Layer("Base", colours=[rgb(65, 49, 41), rgb(39, 53, 36), rgb(72, 66, 30), rgb(38, 29, 26)],
                 colour_noise=NoiseParams(0.09, 0.7, 5, 0.5), bump=b(0.4, 0.7, 7, 0.5), noise_seed=0)
    rock = Layer("Rock", colours=[rgb(128, 128, 128), rgb(192, 192, 192), rgb(64, 0, 0), rgb(128, 128, 64)],
                 colour_noise=NoiseParams(0.15, 0.7, 4, 0.5), bump=b(0.8, 0.7, 4, 0.5), noise_seed=1,
                 conditions=Conditions(use_min_height=True, min_height=13.38, crossover_height=25.78,
                                       use_min_slope=True, min_slope=1.0, use_max_slope=True,
                                       max_slope=5.0, crossover_slope=3.0, use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.8, 0.7, 4, 0.5)))
    snow = Layer("Snow", colours=[rgb(255, 255, 255), rgb(252, 252, 252), rgb(252, 252, 252),
                                  rgb(248, 248, 248)],
                 colour_noise=NoiseParams(0.2, 0.7, 4, 0.5), bump=b(0.2, 0.7, 4, 0.5), noise_seed=2,
                 conditions=Conditions(use_min_height=True, min_height=17.85, crossover_height=35.7,
                                       use_max_slope=True, max_slope=50.0, crossover_slope=10.0,
                                       use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.8, 0.7, 4, 0.5)))
    base.children = [rock, snow]
    return base


def make_scene(root: Layer, name="Test scene") -> Scene:
    return Scene(name=name, root=root, terrain=TerrainSpec(path="synthetic.raw", cell_size_m=2.0),
                 camera=CameraSpec(x_m=-3.0, y_m=-14.0, height_above_terrain_m=25.0, heading_deg=10.0,
                                   pitch_deg=-35.0, fov_deg=55.0),
                 sun=SunSpec(azimuth_deg=110.0, elevation_deg=28.0, strength=4.5),
                 ambient=AmbientSpec(colour=rgb(0x9d, 0xb4, 0xd8), strength=0.3),
                 image=ImageSpec(width=320, height=200, samples=9))


def ruapehu_scene(bump=True) -> Scene:
    return make_scene(ruapehu_layers(bump), "Mount Ruapehu (test)")


def tree_scene() -> Scene:
    """A tree exercising every resolve case: grandchild, no-limit children, hard steps, ratio units."""
    base = Layer("Base", colours=[rgb(66, 50, 34), rgb(50, 48, 35), rgb(60, 55, 47), rgb(69, 77, 64)],
                 colour_noise=NoiseParams(0.1, 0.9, 6, 0.5), bump=BumpParams(False))
    rock = Layer("Rock", colours=[rgb(159, 165, 156), rgb(80, 69, 48), rgb(87, 95, 84), rgb(73, 78, 67)],
                 colour_noise=NoiseParams(0.3, 1.0, 4, 0.5), bump=BumpParams(False), noise_seed=1,
                 conditions=Conditions(use_min_slope=True, min_slope=20.0, crossover_slope=7.0,
                                       use_max_height=True, max_height=0.8, crossover_height=0.1,
                                       height_unit="ratio", use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.5, 1.7, 4, 0.5)))
    lichen = Layer("Lichen", colours=[rgb(120, 140, 60)] * 2 + [rgb(90, 100, 40)] * 2,
                   colour_noise=NoiseParams(0.6, 1.0, 3, 0.5), bump=BumpParams(False), noise_seed=2,
                   conditions=Conditions(use_min_height=True, min_height=12.0, crossover_height=0.0,
                                         use_max_slope=True, max_slope=35.0, crossover_slope=0.0))
    stain = Layer("Stain", colours=[rgb(40, 30, 20)] * 4, bump=BumpParams(False), noise_seed=3)
    snow = Layer("Snow", colours=[rgb(255, 255, 255)] * 4, bump=BumpParams(False), noise_seed=4,
                 conditions=Conditions(use_min_height=True, min_height=30.0, crossover_height=6.0,
                                       use_max_slope=True, max_slope=40.0, crossover_slope=12.0))
    rock.children = [lichen, stain]
    base.children = [rock, snow]
    return make_scene(base, "Tree")


def export(tmp_path, scene, heightmap=None, name="out", **kw):
    hm = Heightmap(pyramid(), 2.0) if heightmap is None else heightmap
    out = tmp_path / name
    files = export_scene(scene, out, heightmap=hm, **{"noise": "procedural", **kw})
    return out, files, hm


def checked(out) -> rp.CheckedProgram:
    return rp.check_shader_file(out / "terrain_shader.sl")


def text(out, name) -> str:
    return (out / name).read_text(encoding="ascii")


# --------------------------------------------------------------------------
# The parser itself: accepts the subset, rejects broken code
# --------------------------------------------------------------------------

GOOD = """
/* a block comment */ // and a line comment
#define SCALE 2.5
#define ORIGIN point (1, -2, .5e1)
float helper(float a, b; color c; output float o)
{
    float acc = a * b + SCALE;
    float i;
    for (i = 0; i < 3; i += 1) {
        acc += i;
    }
    while (acc > 100) acc = acc / 2;
    if (a < b && !(b >= 10) || a == 1) {
        acc -= 1;
    } else if (a != 0) acc *= 2; else { acc /= 3; }
    o = acc;
    float m = a > 0 ? a : -a;
    return acc + m + comp(c, 0);
}
surface test_shader(float Kd = 1; color tint = color (0.5, 0.25, 1);
                    string label = "x\\"y"; point where = ORIGIN; vector dir = vector (0, 0, 1))
{
    float out1;
    normal n = normalize(N);
    point q = transform("shader", P) + dir * SCALE;
    float d = (q - where) . dir;
    vector cr = dir ^ vector (1, 0, 0);
    color c = mix(tint, color (1, 1, 1), smoothstep(0, 1, d)) * helper(xcomp(q), 2, tint, out1);
    Oi = Os;
    Ci = Oi * c * Kd * diffuse(faceforward(n, I)) + ambient();
}
"""

BAD = [
    ("surface s() { Ci = 1 }", "expected ';'"),
    ("surface s() { Ci = 1; Oi = 1;", "missing '}'"),
    ("surface s() { Ci = frobnicate(1); Oi = 1; }", "unknown function"),
    ("surface s() { Ci = x; Oi = 1; }", "not declared"),
    ("surface s() { Ci = later(1); Oi = 1; } float later(float a) { return a; }", "before it is defined"),
    ("float f(float a) { return a; return a; } surface s() { Ci = f(1); Oi = 1; }", "exactly one return"),
    ("float f(float a) { a = 1; } surface s() { Ci = f(1); Oi = 1; }", "exactly one return"),
    ("void f(float a) { return a; } surface s() { f(1); Ci = 1; Oi = 1; }", "void function"),
    ("surface s() { Ci = 1; Oi = 1; return 1; }", "return outside a function"),
    ("surface s() { float b = 1 < 2; Ci = b; Oi = 1; }", "only allowed in a condition"),
    ("float g = 1; surface s() { Ci = g; Oi = 1; }", "outside a function or shader"),
    ("surface s() { /* never closed Ci = 1; Oi = 1; }", "unterminated /* comment"),
    ('surface s() { string t = "open; Ci = 1; Oi = 1; }', "unterminated string"),
    ("surface s() { Ci = 1 @ 2; Oi = 1; }", "unexpected character"),
    ("surface s() { point p = color (1, 0, 0); Ci = 1; Oi = 1; }", "cannot initialise point"),
    ("surface s() { Ci = mix(1, 2); Oi = 1; }", "no built-in mix"),
    ("float f(float a) { return a; } surface s() { Ci = f(1, 2); Oi = 1; }", "takes 1 arguments"),
    ("surface s() { float a[3]; Ci = 1; Oi = 1; }", "arrays are not in the emitted subset"),
    ("surface s() { float a = 1; float a = 2; Ci = a; Oi = 1; }", "declared twice"),
    ("surface s(float k) { Ci = k; Oi = 1; }", "needs a default value"),
    ("surface s() { Oi = 1; }", "never sets Ci"),
    ("surface s() { Ng = N; Ci = 1; Oi = 1; }", "read-only"),
    ("surface s() { Ci = (1, 2); Oi = 1; }", "expected ','"),
    ("surface s() { Ci = 1 + * 2; Oi = 1; }", "expected an expression"),
    ("surface s() { if 1 < 2 Ci = 1; Oi = 1; }", "expected '('"),
    ("surface s() { Ci = 1; Oi = 1; } }", "expected a shader or function definition"),
    ("surface s() { float noise = 1; Ci = noise; Oi = 1; }", "shadows a function"),
    ("float f(float a) { return f(a); } surface s() { Ci = f(1); Oi = 1; }", "calls itself"),
    ("surface s() { string tx = \"a\"; float x = tx + 1; Ci = x; Oi = 1; }", "arithmetic"),
    ("float f(float a) { float b = Kd; return b; } surface s(float Kd = 1) { Ci = f(1); Oi = 1; }",
     "not declared"),   # a function does not see the shader's names (aqsl)
    ("#include \"missing.h\"\nsurface s() { Ci = 1; Oi = 1; }", "no such file"),
    ("#endif\nsurface s() { Ci = 1; Oi = 1; }", "#endif without"),
    ("#ifndef G\nsurface s() { Ci = 1; Oi = 1; }", "without #endif"),
    ("#if 1\n#endif\nsurface s() { Ci = 1; Oi = 1; }", "unsupported preprocessor directive"),
    ("#define F(x) x\nsurface s() { Ci = 1; Oi = 1; }", "function-like macros"),
    ("", "no shader or function definition"),
]


def test_parser_accepts_the_subset():
    c = rp.check_source(GOOD)
    assert c.shader.name == "test_shader"
    assert list(c.functions) == ["helper"]
    p = c.parameters
    assert [(q.type, q.name) for q in p.values()] == [
        ("float", "Kd"), ("color", "tint"), ("string", "label"), ("point", "where"), ("vector", "dir")]
    assert p["tint"].value == (_F32(0.5), _F32(0.25), _F32(1))
    assert p["label"].value == 'x"y'
    assert p["where"].value == (_F32(1), _F32(-2), _F32(5))
    assert c.called("helper") == 1 and c.called("smoothstep") == 1
    assert c.defines["SCALE"].text == "2.5"


@pytest.mark.parametrize("source, message", BAD, ids=[m for _, m in BAD])
def test_parser_rejects_malformed_code(source, message):
    with pytest.raises(rp.RSLError, match=re.escape(message)):
        rp.check_source(source)


def test_preprocessor_resolves_includes_guards_and_macros():
    files = {
        "a.h": ('#ifndef A_H\n#define A_H 1\n#include "b.h"\n'
                'float fa(float x) { return x * B_SCALE; }\n#endif\n'),
        "b.h": "#ifndef B_H\n#define B_H 1\n#define B_SCALE (-3)\n#endif\n",
    }
    src = '#include "a.h"\n#include "a.h"\n#include "b.h"\nsurface s() { Ci = fa(2); Oi = 1; }\n'
    c = rp.check_source(src, files=files)
    assert list(c.functions) == ["fa"]                     # the guard kept a.h to one copy
    assert rp.define_value(c.defines, "B_SCALE") == _F32(-3)
    cyclic = {"c.h": '#include "c.h"\n'}
    with pytest.raises(rp.RSLError, match="nested too deeply"):
        rp.check_source('#include "c.h"\nsurface s() { Ci = 1; Oi = 1; }', files=cyclic)
    redefined = {"d.h": "#define X 1\n#define X 2\n"}
    with pytest.raises(rp.RSLError, match="redefined"):
        rp.check_source('#include "d.h"\nsurface s() { Ci = 1; Oi = 1; }', files=redefined)


# --------------------------------------------------------------------------
# The exported modules
# --------------------------------------------------------------------------

def test_export_writes_the_modules_and_they_check(tmp_path):
    out, files, _ = export(tmp_path, ruapehu_scene())
    assert [f.name for f in files] == list(EXPORT_FILES)
    assert list(MODULE_FILES) == ["setting.h", "turbulence.h", "colour.h", "bump_mapping.h",
                                  "resolve_function.h", "terrain_shader.sl"]
    for f in files:
        data = f.read_bytes()
        assert data.isascii() and b"\r" not in data, f.name
    c = checked(out)
    assert c.shader.kind == "surface" and c.shader.name == "terrain_shader"
    # every .h was read from the export folder (repeats stop at their include guards)
    assert all(pathlib.Path(f).parent == out for f in c.files)
    assert list(dict.fromkeys(pathlib.Path(f).name for f in c.files)) == [
        "terrain_shader.sl", "setting.h", "turbulence.h", "colour.h", "bump_mapping.h",
        "resolve_function.h"]
    assert list(c.functions) == ["rtc_turbulence", "rtc_lit", "rtc_colour_Base", "rtc_colour_Rock",
                                 "rtc_colour_Snow", "rtc_bump", "rtc_smooth_integral",
                                 "rtc_smooth_box", "rtc_smooth_cover", "rtc_slope_degrees",
                                 "rtc_mask_Rock", "rtc_mask_Snow", "rtc_centre_colour"]
    for name in MODULE_FILES:
        head = text(out, name)[:600]
        assert f"RTC Terrain {rtc_version()} " in head
        assert '"Mount Ruapehu (test)"' in head


def test_every_call_is_defined_earlier_or_a_builtin(tmp_path):
    c = checked(export(tmp_path, ruapehu_scene())[0])
    order = list(c.functions)
    for caller, callee, builtin in c.calls:
        if builtin:
            assert callee in rp.BUILTINS
        else:
            assert callee in c.functions
            if caller in c.functions:
                assert order.index(callee) < order.index(caller), (caller, callee)
    used = {callee for _, callee, b in c.calls if b}
    assert used == EXPECTED_BUILTINS - {"min"}                # no zero-width crossover here
    assert "rtc_step_cover" not in c.functions
    tree = checked(export(tmp_path, tree_scene(), name="tree")[0])
    assert {callee for _, callee, b in tree.calls if b} <= EXPECTED_BUILTINS
    # the tree's two hard steps, filtered over the micropolygon
    assert tree.called("rtc_step_cover") == 2 and tree.calls_in("rtc_step_cover").count("Du") == 2


def test_every_shader_parameter_is_read_with_its_type(tmp_path):
    scene = ruapehu_scene()
    out, _, hm = export(tmp_path, scene)
    c = checked(out)
    plan = plan_for(scene, hm)
    reads = {name for where, name in c.reads if where == "terrain_shader"}
    for p in c.parameters.values():
        if p.detail == "varying":           # the AOV outputs: written, not read
            assert p.name.startswith(("out_eff_", "out_linear")), p.name
            continue
        assert p.name in reads, f"parameter {p.name} is never read"
    syms = layer_symbols(plan)
    for lp, sym in zip(plan.layers, syms):
        assert c.parameters[f"Ka_{sym.ident}"].type == "float"
        assert c.parameters[f"Ka_{sym.ident}"].value == lp.ka
        assert c.parameters[f"Kd_{sym.ident}"].value == lp.kd
        assert c.parameters[f"c1_{sym.ident}"].type == "color"
        assert c.parameters[f"c1_{sym.ident}"].value == tuple(lp.colours_linear[0])


def _bits(x):
    return np.asarray(x, dtype=_F32).view(np.uint32).tolist()


def _assert_f32(defines, name, expected):
    got = rp.define_value(defines, name)
    assert _bits(got) == _bits(expected), f"{name}: {got!r} != {expected!r}"


@pytest.mark.parametrize("make", [ruapehu_scene, tree_scene], ids=["ruapehu", "tree"])
def test_setting_h_holds_the_plans_float32_values_exactly(tmp_path, make):
    scene = make()
    out, _, hm = export(tmp_path, scene)
    plan = plan_for(scene, hm)
    d = checked(out).defines
    seen_hard = False
    for lp in plan.layers:
        m = f"L{lp.index}"
        _assert_f32(d, f"{m}_KA", lp.ka)
        _assert_f32(d, f"{m}_KD", lp.kd)
        _assert_f32(d, f"{m}_C1", lp.colours_linear[0])
        t1, t2, t3 = lp.colour_turbulence
        if t3 is not None:
            _assert_f32(d, f"{m}_C3", lp.colours_linear[2])
            _assert_f32(d, f"{m}_COLOUR_FREQ", t3.frequency)
            _assert_f32(d, f"{m}_COLOUR_AMP", t3.amplitude)
            _assert_f32(d, f"{m}_COLOUR_PERSISTENCE", t3.persistence)
            assert rp.define_value(d, f"{m}_COLOUR_OCTAVES") == t3.octaves
            for slot, t in enumerate(lp.colour_turbulence, start=1):
                if t is not None:
                    _assert_f32(d, f"{m}_COLOUR_OFFSET{slot}", t.offset)
                    if slot < 3:
                        _assert_f32(d, f"{m}_C{2 * slot}", lp.colours_linear[2 * slot - 1])
        if lp.bump is not None:
            _assert_f32(d, f"{m}_BUMP_SIZE", lp.bump.distance_m)
            _assert_f32(d, f"{m}_BUMP_FREQ", lp.bump.turbulence.frequency)
            _assert_f32(d, f"{m}_BUMP_AMP", lp.bump.turbulence.amplitude)
            _assert_f32(d, f"{m}_BUMP_OFFSET", lp.bump.turbulence.offset)
        if lp.crossover is not None:
            _assert_f32(d, f"{m}_CROSS_FREQ", lp.crossover.frequency)
            _assert_f32(d, f"{m}_CROSS_AMP", lp.crossover.amplitude)
            _assert_f32(d, f"{m}_CROSS_OFFSET", lp.crossover.offset)
        for term in lp.mask_terms:
            key = f"{m}_{term.kind.upper()}"
            if term.hard:
                seen_hard = True
                _assert_f32(d, f"{key}_EDGE", term.lower)
            else:
                _assert_f32(d, f"{key}_LOWER", term.lower)
                _assert_f32(d, f"{key}_UPPER", term.upper)
    assert seen_hard == (make is tree_scene)


def test_the_rsl_octave_loop_reproduces_the_plans_tables(tmp_path):
    scene = ruapehu_scene()
    out, _, hm = export(tmp_path, scene)
    plan = plan_for(scene, hm)
    d = checked(out).defines
    for lp in plan.layers:
        m = f"L{lp.index}"
        pairs = [("COLOUR", lp.colour_turbulence[2]), ("BUMP", lp.bump and lp.bump.turbulence),
                 ("CROSS", lp.crossover)]
        for key, tp in pairs:
            if tp is None:
                continue
            f = rp.define_value(d, f"{m}_{key}_FREQ")
            a = rp.define_value(d, f"{m}_{key}_AMP")
            p = rp.define_value(d, f"{m}_{key}_PERSISTENCE")
            n = int(rp.define_value(d, f"{m}_{key}_OCTAVES"))
            fs, as_ = [], []
            for _ in range(n):                      # turbulence.h: f = f / p; a = a * p (float32)
                fs.append(f)
                as_.append(a)
                f = _F32(f / p)
                a = _F32(a * p)
            assert _bits(fs) == _bits(tp.frequencies) and _bits(as_) == _bits(tp.amplitudes)


def _lights_from_rib(out):
    doc = rp.parse_rib_file(out / "terrain.rib")
    amb, sun = doc.find("LightSource")
    direction = sun.param("from") - sun.param("to")
    direction = direction / np.linalg.norm(direction)
    return (amb.param("intensity")[0] * amb.param("lightcolor"),
            [(direction, sun.param("intensity")[0] * sun.param("lightcolor"))])


def test_capped_octaves_keep_their_mean_in_the_shader(tmp_path):
    """``image.octaves = "footprint"``: the plan drops colour octaves finer than a pixel and
    adds their mean (``TurbulencePlan.bias``); the exported shader computes the same colours
    as the reference (bias included), and the bias is what the dropped octaves averaged."""
    rows, cols = 40, 48
    r, c = np.mgrid[0:rows, 0:cols]
    h = (34.0 * np.exp(-((r - 20) ** 2 + (c - 22) ** 2) / 140.0) + 0.4 * c).astype(np.float32)
    hm = Heightmap(h, 1.0)
    scene = tree_scene()
    scene.image.width, scene.image.height = 32, 20        # coarse pixels: octaves are dropped
    for e in iter_preorder(scene.root):
        e.layer.colour_noise.octaves = 9
    scene.image.octaves = "footprint"
    plan = plan_for(scene, hm)
    biased = [t for lp in plan.layers for t in lp.colour_turbulence if t is not None and t.bias]
    assert biased, "the footprint cap dropped no colour octave: the test means nothing"
    out, _, _ = export(tmp_path, scene, hm)
    assert "_COLOUR_BIAS" in text(out, "setting.h")
    pts, nrm = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    ambient, distant = _lights_from_rib(out)
    ev = rp.Evaluator(checked(out), noise=noise3, ambient=ambient, distant=distant)
    ci, _ = ev.shade(pts, nrm)
    res = ref.evaluate(plan, pts, nrm, lighting_for(scene))
    np.testing.assert_allclose(ci, res.lit, atol=2e-6, rtol=1e-5)


def test_shader_computes_what_the_reference_computes(tmp_path):
    """Masks, four-colour mixes, tree resolve and lighting agree with reference.evaluate.

    RSL noise() is replaced by the reference's noise3 (Cycles' Perlin, mapped to
    [0, 1]) so the comparison can be exact; Aqsis's own noise differs in pattern only.
    The lights come from the exported RIB.
    """
    rows, cols = 40, 48
    r, c = np.mgrid[0:rows, 0:cols]
    h = (34.0 * np.exp(-((r - 20) ** 2 + (c - 22) ** 2) / 140.0) + 0.4 * c).astype(np.float32)
    hm = Heightmap(h, 1.0)
    scene = tree_scene()
    out, _, _ = export(tmp_path, scene, hm)
    plan = plan_for(scene, hm)
    pts, nrm = ref.grid_points_normals(hm.heights, *hm.cell_xy_m)
    ambient, distant = _lights_from_rib(out)
    ev = rp.Evaluator(checked(out), noise=noise3, ambient=ambient, distant=distant)
    ci, oi = ev.shade(pts, nrm)
    res = ref.evaluate(plan, pts, nrm, lighting_for(scene))
    np.testing.assert_allclose(oi, 1.0)
    np.testing.assert_allclose(ci, res.lit, atol=2e-6, rtol=1e-5)
    # every layer really shows somewhere and is absent somewhere: the test means something
    for lp in plan.layers[1:]:
        assert res.effective[lp.index].max() > 0.5 and res.effective[lp.index].min() < 0.01, lp.name
    # each layer's own mask function alone
    slope = ref.slope_degrees(nrm)
    for lp, sym in zip(plan.layers, layer_symbols(plan)):
        if not lp.mask_terms:
            continue
        args = ([pts] if lp.crossover is not None else []) \
            + ([pts[..., 2]] if any(t.quantity == "height" for t in lp.mask_terms) else []) \
            + ([slope] if any(t.quantity == "slope" for t in lp.mask_terms) else [])
        m = ev.call(f"rtc_mask_{sym.ident}", *args)
        np.testing.assert_allclose(m, res.masks[lp.index], atol=1e-6)
    for lp, sym in zip(plan.layers, layer_symbols(plan)):
        if not lp.constant_colour:
            np.testing.assert_allclose(ev.call(f"rtc_colour_{sym.ident}", pts, *(
                lp.colours_linear[k] for k in range(4)
                if k in (0, 2) or (k == 1 and lp.colour_turbulence[0] is not None)
                or (k == 3 and lp.colour_turbulence[1] is not None))), res.colours[lp.index], atol=1e-6)


def test_bumped_normals_match_the_reference(tmp_path):
    """calculatenormal of the displaced surface (Aqsis's forward differences on a grid)
    equals the reference's bump normal on a fine grid laid along the reference's tangent frame."""
    base = Layer("Base", colours=[(0.3, 0.5, 0.2), (0.6, 0.4, 0.2), (0.3, 0.5, 0.2), (0.5, 0.5, 0.5)],
                 colour_noise=NoiseParams(0.2, 0.8, 3, 0.5),
                 bump=BumpParams(True, NoiseParams(0.2, 0.7, 3, 0.5), size_m=0.5, bumpiness=1.2, mimic=0.9))
    scene = make_scene(base, "Bump")
    out, _, hm = export(tmp_path, scene, Heightmap(np.zeros((4, 4), np.float32), 1.0))
    ambient, distant = _lights_from_rib(out)
    ev = rp.Evaluator(checked(out), noise=noise3, ambient=ambient, distant=distant)
    h = 0.01                                          # the reference's step
    n = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
    tu = np.cross(n, [1.0, 0.0, 0.0])
    tu /= np.linalg.norm(tu)
    tv = np.cross(n, tu)
    i, j = np.mgrid[0:33, 0:33] * h                   # axis 0 along tu, axis 1 along tv
    pts = (np.array([1.0, 2.0, 3.0]) + i[..., None] * tu + j[..., None] * tv).astype(np.float32)
    nrm = np.broadcast_to(n, pts.shape).astype(np.float32)
    ci, _ = ev.shade(pts, nrm)
    plan = plan_for(scene, hm)
    res = ref.evaluate(plan, pts, nrm, lighting_for(scene))
    assert np.abs(res.normals[0] - nrm).max() > 0.05          # the bump does tilt the normals
    inner = (slice(0, -1), slice(0, -1))                       # forward differences exist there
    np.testing.assert_allclose(ci[inner], res.lit[inner], atol=1e-4)


# --------------------------------------------------------------------------
# Only what the scene uses
# --------------------------------------------------------------------------

def test_no_bump_scene_has_no_bump_code(tmp_path):
    out, _, _ = export(tmp_path, ruapehu_scene(bump=False))
    c = checked(out)
    assert "rtc_bump" not in c.functions and c.called("calculatenormal") == 0
    assert "_BUMP_" not in text(out, "setting.h")
    bump_h = text(out, "bump_mapping.h")
    assert "calculatenormal" not in bump_h and "rtc_bump" not in bump_h
    assert "Nup" not in text(out, "terrain_shader.sl")
    # with bump: one rtc_bump call per bumping layer
    out2, _, _ = export(tmp_path, ruapehu_scene(bump=True), name="bumped")
    assert checked(out2).called("rtc_bump") == 3


def test_crossover_noise_off_emits_no_crossover_turbulence(tmp_path):
    root = ruapehu_layers()
    root.children[0].conditions.use_crossover_noise = False
    out, _, _ = export(tmp_path, make_scene(root))
    c = checked(out)
    assert "rtc_turbulence" not in c.calls_in("rtc_mask_Rock")
    assert "rtc_turbulence" in c.calls_in("rtc_mask_Snow")
    s = text(out, "setting.h")
    assert "L1_CROSS_" not in s and "L2_CROSS_FREQ" in s
    assert "float rtc_mask_Rock(float height, slope; output float share)" in text(out, "resolve_function.h")


def test_switched_off_limits_emit_no_test(tmp_path):
    root = ruapehu_layers()
    rock = root.children[0].conditions
    rock.use_min_slope = False
    rock.use_crossover_noise = False
    snow = root.children[1].conditions
    snow.use_max_slope = False
    out, _, _ = export(tmp_path, make_scene(root))
    c = checked(out)
    resolve = text(out, "resolve_function.h")
    assert "MIN_SLOPE" not in text(out, "setting.h").split("Layer 1")[1].split("Layer 2")[0]
    assert "L1_MIN_SLOPE" not in resolve and "L2_MAX_SLOPE" not in resolve
    assert c.calls_in("rtc_mask_Rock").count("rtc_smooth_cover") == 2   # min height, max slope
    assert c.calls_in("rtc_mask_Snow").count("rtc_smooth_cover") == 1   # min height only
    assert "float rtc_mask_Snow(point Psh; float height; output float share)" in resolve
    # a scene with no slope limit at all computes no slope
    for layer in root.children:
        layer.conditions.use_min_slope = layer.conditions.use_max_slope = False
    out2, _, _ = export(tmp_path, make_scene(root), name="noslope")
    c2 = checked(out2)
    assert "rtc_slope_degrees" not in c2.functions and c2.called("ntransform") == 0
    # ... and with no limits at all nothing is resolved
    for layer in root.children:
        layer.conditions.use_min_height = layer.conditions.use_max_height = False
    out3, _, _ = export(tmp_path, make_scene(root), name="nolimits")
    c3 = checked(out3)
    assert not any(f.startswith("rtc_mask_") for f in c3.functions)
    assert c3.called("smoothstep") == 9 and c3.called("step") == 0      # the colour mixes only
    assert "float height" not in text(out3, "terrain_shader.sl")


def test_hard_step_for_zero_width_crossover(tmp_path):
    out, _, _ = export(tmp_path, tree_scene())
    c = checked(out)
    lichen = c.calls_in("rtc_mask_Lichen")
    assert lichen.count("rtc_step_cover") == 2 and "rtc_smooth_cover" not in lichen
    resolve = text(out, "resolve_function.h")
    assert "rtc_step_cover(L2_MIN_HEIGHT_EDGE, height, mc_min_height)" in resolve
    assert "1 - rtc_step_cover(L2_MAX_SLOPE_EDGE, slope, mc_max_slope)" in resolve
    assert "mc_max_slope = 1 - mc_max_slope;" in resolve


def test_one_colour_layer_has_no_colour_turbulence(tmp_path):
    root = ruapehu_layers()
    root.children[1].colours = [rgb(250, 250, 250)] * 4                      # Snow: one colour
    root.children[0].colours = [rgb(128, 128, 128)] * 2 + [rgb(64, 0, 0), rgb(128, 128, 64)]   # c1 == c2
    out, _, _ = export(tmp_path, make_scene(root))
    c = checked(out)
    assert "rtc_colour_Snow" not in c.functions
    assert "L2_COLOUR" not in text(out, "setting.h")
    assert "c2_Snow" not in c.parameters and "c2_Rock" not in c.parameters
    assert c.calls_in("rtc_colour_Rock").count("rtc_turbulence") == 2        # t2, t3 only
    assert "L1_COLOUR_OFFSET1" not in text(out, "setting.h")
    assert "rtc_lit(c1_Snow, " in text(out, "terrain_shader.sl")


def test_a_minimal_scene_emits_no_turbulence_at_all(tmp_path):
    root = Layer("Plain", colours=[(0.4, 0.4, 0.4)] * 4, bump=BumpParams(False))
    out, _, _ = export(tmp_path, make_scene(root))
    c = checked(out)
    assert list(c.functions) == ["rtc_lit", "rtc_centre_colour"]
    assert c.called("noise") == 0
    assert "float rtc_turbulence" not in text(out, "turbulence.h")


def test_effective_masks_follow_the_tree(tmp_path):
    out, _, _ = export(tmp_path, tree_scene())
    sl = text(out, "terrain_shader.sl")
    assert "float M_Rock = rtc_mask_Rock(Psh, height, slope, Mc_Rock);" in sl
    assert "float M_Lichen = rtc_mask_Lichen(height, slope, Mc_Lichen) * M_Rock;" in sl  # grandchild
    assert "Mc_Lichen = Mc_Lichen * Mc_Rock;" in sl           # the AOV: over the micropolygon
    assert "out_eff_Lichen = Mc_Lichen;" in sl
    assert "result = mix(result, rtc_lit(c1_Stain, Nf, Ka_Stain, Kd_Stain), M_Rock);" in sl
    assert "float M_Snow = rtc_mask_Snow(height, slope, Mc_Snow);" in sl
    order = [sl.index(f'/* Layer {i} "') for i in range(5)]
    assert order == sorted(order)                                                # pre-order
    root = Layer("Base", colours=[(0.1, 0.2, 0.3)] * 4, bump=BumpParams(False),
                 children=[Layer("Cover", colours=[(0.5, 0.5, 0.5)] * 4, bump=BumpParams(False))])
    out2, _, _ = export(tmp_path, make_scene(root), name="cover")
    assert "    result = rtc_lit(c1_Cover, Nf, Ka_Cover, Kd_Cover);" in text(out2, "terrain_shader.sl")
    checked(out2)


def test_disabled_layers_are_left_out(tmp_path):
    root = ruapehu_layers()
    root.children[0].enabled = False
    out, _, _ = export(tmp_path, make_scene(root))
    c = checked(out)
    assert "rtc_colour_Rock" not in c.functions and "Ka_Rock" not in c.parameters
    assert "Ka_Snow" in c.parameters


# --------------------------------------------------------------------------
# Names and numbers
# --------------------------------------------------------------------------

def test_identifier_sanitising():
    assert sanitize_identifier("Moss and mud") == "Moss_and_mud"
    assert sanitize_identifier("2nd rock") == "L2nd_rock"
    assert sanitize_identifier("surface") == "surface_"          # keyword
    assert sanitize_identifier("noise") == "noise_"              # built-in function
    assert sanitize_identifier("P") == "P_"                      # shader global
    assert sanitize_identifier("Schnee über 2000 m") == "Schnee_uber_2000_m"
    assert sanitize_identifier("雪", 4) == "layer4"
    assert sanitize_identifier("  --  ", 2) == "layer2"
    assert sanitize_identifier("Æsir/ﬁeld (north)") == "sir_field_north"
    long = sanitize_identifier("x" * 100)
    assert len(long) <= 32 and is_identifier(long)
    names = ["Rock", "Rock", "Rock_2", "rock", "float", "float_", "", "Ölberg", "Olberg"]
    ids = unique_identifiers(names)
    assert ids == ["Rock", "Rock_3", "Rock_2", "rock", "float_", "float__2", "layer6", "Olberg",
                   "Olberg_2"]
    assert len(set(ids)) == len(ids)
    for i in ids:
        assert is_identifier(i) and i not in RESERVED and i not in rp.KEYWORDS


def test_awkward_layer_names_export_and_check(tmp_path):
    names = ["float", "2nd rock", "Schnee über 2000 m", "Rock", "Rock", "雪", "noise", "Ci"]
    root = Layer("surface", colours=[(0.2, 0.3, 0.1)] * 4, bump=BumpParams(False))
    for k, name in enumerate(names):
        root.children.append(Layer(name, colours=[(0.1 * (k % 9), 0.5, 0.5)] * 2 + [(0.9, 0.1, 0.1)] * 2,
                                   bump=BumpParams(False), noise_seed=k + 1,
                                   conditions=Conditions(use_min_height=True, min_height=float(k))))
    out, _, _ = export(tmp_path, make_scene(root, 'Names "*/ \\ \n ünïcode'))
    c = checked(out)
    expected = ["surface_", "float_", "L2nd_rock", "Schnee_uber_2000_m", "Rock", "Rock_2", "layer6",
                "noise_", "Ci_"]
    assert [p.name[3:] for p in c.parameters.values() if p.name.startswith("Ka_")] == expected
    head = text(out, "setting.h").split("*/")[0]
    assert "Names" in head and "\\xfc" in head                   # the header comment stays one comment


def test_numbers_round_trip_float32():
    rng = np.random.default_rng(7)
    values = np.concatenate([
        rng.standard_normal(2000).astype(_F32) * _F32(1000),
        (rng.random(500) * 1e-6).astype(_F32),
        np.array([0.09, 0.7, 13.38, 25.78, 1e-30, 3.4e38, -2.5e-7, 1.0, 123456789.0, 1e-45, -0.0],
                 dtype=_F32),
        rng.integers(0, 2 ** 31, 2000).astype(np.uint32).view(_F32)[:2000],
    ])
    values = values[np.isfinite(values)]
    texts = [format_float(v) for v in values]
    for v, s in zip(values, texts):
        assert _F32(float(s)) == v, (v, s)
        assert re.fullmatch(rp._NUMBER, s.lstrip("-")), s                  # aqsl's number syntax
    arr = format_float_array(values)
    assert np.array_equal(np.array([float(s) for s in arr]).astype(_F32), values)
    assert format_float(0.09) == "0.09" and format_float(1.0) == "1" and format_float(-0.0) == "0"
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError):
            format_float(bad)
        with pytest.raises(ValueError):
            format_float_array([1.0, bad])


# --------------------------------------------------------------------------
# Version, golden files, folder handling, CLI
# --------------------------------------------------------------------------

def test_version_comes_from_the_manifest(tmp_path):
    assert rtc_version(tmp_path) == "dev"
    (tmp_path / "blender_manifest.toml").write_text('schema_version = "1.0.0"\nversion = "9.8.7"\n')
    assert rtc_version(tmp_path) == "9.8.7"
    (tmp_path / "blender_manifest.toml").write_text("this is [not toml")
    assert rtc_version(tmp_path) == "dev"
    manifest = ROOT / "blender_manifest.toml"
    if manifest.exists():
        import tomllib
        assert rtc_version() == tomllib.loads(manifest.read_text())["version"]


def _normalise(name, data: str) -> str:
    return data.replace(f"RTC Terrain {rtc_version()} ", "RTC Terrain <version> ")


def test_golden_ruapehu_export(tmp_path):
    """A preset-like scene exported byte for byte (version normalised). Review diffs, then
    regenerate with RTC_REGEN_GOLDEN=1."""
    out, files, _ = export(tmp_path, ruapehu_scene())
    regen = os.environ.get("RTC_REGEN_GOLDEN") == "1"
    if regen:
        GOLDEN.mkdir(parents=True, exist_ok=True)
    for f in files:
        got = _normalise(f.name, f.read_text(encoding="ascii"))
        golden = GOLDEN / f.name
        if regen:
            golden.write_text(got, encoding="ascii", newline="\n")
            continue
        assert golden.exists(), f"missing {golden}: run with RTC_REGEN_GOLDEN=1"
        want = golden.read_text(encoding="ascii")
        if got != want:
            diff = [f"{k + 1}: {a!r} != {b!r}" for k, (a, b) in
                    enumerate(zip(got.splitlines(), want.splitlines())) if a != b][:5]
            pytest.fail(f"{f.name} differs from the golden file:\n" + "\n".join(diff)
                        + "\n(if intended: RTC_REGEN_GOLDEN=1 pytest tests/rsl_export/test_rsl_export.py)")


def test_non_empty_folder_is_refused_unless_overwrite(tmp_path):
    scene = ruapehu_scene()
    hm = Heightmap(pyramid(), 2.0)
    target = tmp_path / "export"
    target.mkdir()
    (target / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="not empty") as err:
        export_scene(scene, target, heightmap=hm, noise="procedural")
    assert str(target) in str(err.value) and isinstance(err.value, RTCError)
    assert sorted(p.name for p in target.iterdir()) == ["notes.txt"]       # nothing written
    files = export_scene(scene, target, heightmap=hm, overwrite=True, noise="procedural")
    assert sorted(p.name for p in target.iterdir()) == sorted(list(EXPORT_FILES) + ["notes.txt"])
    assert (target / "notes.txt").read_text() == "mine"                     # foreign file kept
    first = [f.read_text() for f in files]
    export_scene(scene, target, heightmap=hm, overwrite=True, noise="procedural")                # re-export replaces
    assert [f.read_text() for f in files] == first
    empty = tmp_path / "empty"
    empty.mkdir()
    assert len(export_scene(scene, empty, heightmap=hm, noise="procedural")) == len(EXPORT_FILES)  # an empty folder is fine
    nested = tmp_path / "a" / "b" / "c"
    assert export_scene(scene, nested, heightmap=hm, noise="procedural")[0].parent == nested
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(ExportError, match="is a file"):
        export_scene(scene, a_file, heightmap=hm, noise="procedural")
    with pytest.raises(ExportError, match="decimate"):
        export_scene(scene, tmp_path / "dec", heightmap=hm, decimate=0, noise="procedural")


def test_a_failed_export_leaves_nothing_behind(tmp_path, monkeypatch):
    scene = ruapehu_scene()
    hm = Heightmap(pyramid(), 2.0)

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export_module, "write_rib", broken)
    with pytest.raises(ExportError, match="No space left"):
        export_scene(scene, tmp_path / "new", heightmap=hm, noise="procedural")
    assert list(tmp_path.iterdir()) == []                                    # no folder, no temp
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "terrain.rib").write_text("old")
    with pytest.raises(ExportError):
        export_scene(scene, existing, heightmap=hm, overwrite=True, noise="procedural")
    assert [p.name for p in existing.iterdir()] == ["terrain.rib"]
    assert (existing / "terrain.rib").read_text() == "old"                   # untouched


def test_cli_export_rsl(tmp_path, capsys):
    """``rtc export-rsl`` in process: files, the compile hint, one-line errors, exit codes."""
    from rtc_terrain.cli.main import main as cli_main
    from rtc_terrain.terrain_model.scene_io import save_scene

    scene = ruapehu_scene()
    heights = pyramid(12, 12).astype(np.uint8)
    (tmp_path / "synthetic.raw").write_bytes(heights.tobytes())
    scene.terrain = TerrainSpec(path="synthetic.raw", format="raw8", cell_size_m=2.0)
    save_scene(scene, tmp_path / "scene.toml")
    rsl = tmp_path / "rsl"
    argv = ["export-rsl", str(tmp_path / "scene.toml"), "--out", str(rsl), "--noise", "procedural"]
    assert cli_main(argv) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "rtc: compile and render: cd " in printed and "aqsl terrain_shader.sl" in printed
    checked(rsl)
    before = {f.name: f.read_bytes() for f in rsl.iterdir()}

    def one_error(code):
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rtc: error: "), err
        return err

    assert cli_main(argv) == 1                                           # now not empty
    err = one_error(1)
    assert "not empty" in err and str(rsl) in err and "--overwrite" in err
    assert {f.name: f.read_bytes() for f in rsl.iterdir()} == before
    assert cli_main(argv + ["--overwrite", "--decimate", "2"]) == 0
    capsys.readouterr()
    assert cli_main(["export-rsl", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")]) == 1
    assert "missing.toml" in one_error(1) and not (tmp_path / "x").exists()
    assert cli_main(argv[:4] + ["--decimate", "0"]) == 2
    assert "--decimate" in one_error(2)


@pytest.mark.parametrize("preset", sorted((ROOT / "scenes").glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_presets_export_and_check(tmp_path, preset):
    from rtc_terrain.terrain_model.scene_io import load_scene

    scene = load_scene(preset)
    out = tmp_path / "out"
    export_scene(scene, out, noise="procedural")
    checked(out)
    rp.parse_rib_file(out / "terrain.rib")


def test_rsl_export_does_not_import_bpy():
    code = ("import sys; sys.path.insert(0, %r); import conftest; "
            "import rtc_terrain.rsl_export, rtc_terrain.rsl_export.export, "
            "rtc_terrain.rsl_export.rib_writer, rtc_terrain.rsl_export.modules; "
            "assert 'bpy' not in sys.modules, 'bpy imported'; print('ok')") % str(ROOT / "tests")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_render_modules_is_deterministic():
    scene = ruapehu_scene()
    plan = plan_scene(scene.root, 40.0, 100.0)
    a = render_modules(plan, scene_name="x", version="v")
    b = render_modules(plan, scene_name="x", version="v")
    assert a == b and list(a) == list(MODULE_FILES)

