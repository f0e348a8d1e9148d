"""The benchmark-only terrain materials (benchmarks/material_variants.py).

* Both variants build for every preset, lit and unlit, with a linked output;
  "Mix Color" has one Diffuse BSDF for the whole tree (the shipped material
  one per layer); "mirror everything" has more nodes than the shipped
  (pruned) material for every preset.
* Tiny renders (Cycles CPU, 48×30 px, the presets' effects included, render
  subdivision 0):
  - unlit, 1 sample: Mix Color layering against the shipped Mix Shader
    layering agree within :data:`UNLIT_TOL` (linear pixels);
  - lit, 4 samples: the mirror graph renders the shipped material's image
    within :data:`MIRROR_TOL`.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
oiio = pytest.importorskip("OpenImageIO")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
import material_variants as V  # noqa: E402
from rtc_terrain.node_groups.build import build_scene, load_scene_terrain  # noqa: E402
from rtc_terrain.node_groups.material import build_terrain_material  # noqa: E402
from rtc_terrain.node_groups.field_textures import (ensure_field_images,  # noqa: E402
                                                  ensure_surface_image)
from rtc_terrain.terrain_model import scene_io  # noqa: E402
from rtc_terrain.terrain_model.terrain import plan_for  # noqa: E402

SCENES = pathlib.Path(__file__).resolve().parents[2] / "scenes"
PRESETS = sorted(p.stem for p in SCENES.glob("*.toml"))
#: Presets rendered (several layers with crossover bands and noise; one with sky and haze).
RENDERED = [p for p in ("mountains", "ruapehu") if p in PRESETS]

#: Unlit Mix Color vs Mix Shader, linear pixel values. Both compute the tree-resolved
#: colour: Mix Color as a + f·(b − a) per nested layer, Mix Shader as the closure
#: weights (1 − f)·a + f·b. In float32 the two forms differ by ≤ 2 ulp per nesting
#: level; with ≤ 5 levels and values ≤ 4 (sky and snow included) that is
#: ≤ 10 · 2 · 2⁻²³ · 4 ≈ 1e-5. Measured on every preset: ≤ 6e-8 (one ulp at 0.5–1).
UNLIT_TOL = 1e-5
#: Mirror everything vs the shipped material, lit, linear pixel values. Same closures
#: with the same weights (switched-off parts are exact zeros and ones), so the same
#: random decisions per sample: measured 0 on every preset; a little room for a
#: constant folded in another order.
MIRROR_TOL = 1e-5


def _unlit(builder):
    def build(plan, **kw):
        return builder(plan, **{**kw, "shading": "unlit"})
    return build


def _scene(name):
    spec = scene_io.load_scene(SCENES / f"{name}.toml")
    spec.terrain.subdivision_render = 0
    spec.terrain.subdivision_viewport = 0
    return spec


def _render(spec, builder, path, samples):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    build_scene(spec, samples=samples, resolution=(48, 30), material_builder=builder)
    sc = bpy.context.scene
    sc.cycles.use_denoising = False
    sc.cycles.use_adaptive_sampling = False
    sc.cycles.seed = 0
    f = sc.render.image_settings
    f.file_format = "OPEN_EXR"
    f.color_depth = "32"
    f.color_mode = "RGB"
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(oiio.FLOAT)[..., :3]


@pytest.mark.parametrize("preset", PRESETS)
def test_variants_build(preset):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    spec = scene_io.load_scene(SCENES / f"{preset}.toml")
    hm, _ = load_scene_terrain(spec)
    plan = plan_for(spec, hm)
    ensure_field_images(plan, hm)
    ensure_surface_image(plan, hm)
    n_layers = len(plan.layers)
    counts = {}
    for shading in ("lit", "unlit"):
        shipped = build_terrain_material(plan, name=f"shipped {shading}", ambient_rgb=(0.1, 0.1, 0.1),
                                         shading=shading)
        for key, builder in V.VARIANTS.items():
            mat = builder(plan, name=f"{key} {shading}", ambient_rgb=(0.1, 0.1, 0.1),
                          shading=shading)
            out = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
            assert len(out) == 1 and out[0].inputs["Surface"].is_linked
            assert mat["rtc_variant"] == key
            counts[(key, shading)] = V.node_count(mat)
        counts[("shipped", shading)] = V.node_count(shipped)
        if shading == "lit":
            diffuse = {k: sum(n.bl_idname == "ShaderNodeBsdfDiffuse" for n in m.node_tree.nodes)
                       for k, m in (("shipped", shipped),
                                    ("mix_color", bpy.data.materials["mix_color lit"]),
                                    ("mirror", bpy.data.materials["mirror lit"]))}
            assert diffuse == {"shipped": n_layers, "mix_color": 1, "mirror": n_layers}
    for shading in ("lit", "unlit"):
        assert counts[("mirror", shading)] > counts[("shipped", shading)], counts
    with pytest.raises(NotImplementedError):
        V.build_mirror_material(plan, aov_outputs=True)
    with pytest.raises(ValueError):
        V.build_mix_color_material(plan, shading="flat")


def test_rebuild_in_place_keeps_one_material():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    spec = scene_io.load_scene(SCENES / f"{PRESETS[0]}.toml")
    hm, _ = load_scene_terrain(spec)
    plan = plan_for(spec, hm)
    ensure_field_images(plan, hm)
    ensure_surface_image(plan, hm)
    a = V.build_mirror_material(plan, name="RTC Variant")
    n = V.node_count(a)
    b = V.build_mirror_material(plan, name="RTC Variant")
    assert a == b and V.node_count(b) == n
    assert not [m for m in bpy.data.materials if m.name.startswith("RTC Variant.")]


@pytest.mark.render
@pytest.mark.parametrize("preset", RENDERED)
def test_mix_color_matches_mix_shader_unlit(preset, tmp_path):
    spec = _scene(preset)
    shipped = _render(spec, _unlit(build_terrain_material), tmp_path / "shipped.exr", 1)
    mixed = _render(spec, _unlit(V.build_mix_color_material), tmp_path / "mix.exr", 1)
    diff = float(np.max(np.abs(shipped - mixed)))
    print(f"{preset}: unlit Mix Color vs Mix Shader max |Δ| = {diff:.3g} (linear)")
    assert diff <= UNLIT_TOL, f"{preset}: {diff:.3g} > {UNLIT_TOL}"
    assert float(np.ptp(shipped)) > 0.05       # a real image, not a blank one


@pytest.mark.render
@pytest.mark.parametrize("preset", RENDERED)
def test_mirror_renders_the_pruned_image(preset, tmp_path):
    spec = _scene(preset)
    shipped = _render(spec, None, tmp_path / "shipped.exr", 4)
    mirror = _render(spec, V.build_mirror_material, tmp_path / "mirror.exr", 4)
    diff = float(np.max(np.abs(shipped - mirror)))
    print(f"{preset}: lit mirror vs pruned max |Δ| = {diff:.3g} (linear)")
    assert diff <= MIRROR_TOL, f"{preset}: {diff:.3g} > {MIRROR_TOL}"
