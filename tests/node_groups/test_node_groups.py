"""Structure of the RTC node groups and the terrain material (no rendering).

* reviewed snapshots (tests/snapshots/*.json) of small hand-built plans;
  regenerate with ``RTC_UPDATE_SNAPSHOTS=1`` and review the diff;
* switched-off features leave no nodes;
* rebuilds are idempotent and leave no ``.001`` copies or orphan groups, and
  the user's own nodes survive.
"""

from __future__ import annotations


import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from node_snapshot import check_snapshot, snapshot_material  # noqa: E402
from rtc_terrain.node_groups import (build_terrain_material, build_turbulence_group,  # noqa: E402
                                     declare_aovs, rebuild_report)
from rtc_terrain.node_groups import material as material_module  # noqa: E402
from rtc_terrain.node_groups.datablocks import TAG, GroupRegistry, is_rtc  # noqa: E402
from rtc_terrain.node_groups.resolve import resolve_group_name  # noqa: E402
from rtc_terrain.terrain_model.layers import (BumpParams, Conditions, Layer,  # noqa: E402
                                              NoiseParams)
from rtc_terrain.terrain_model.plan import plan_scene  # noqa: E402



@pytest.fixture(autouse=True)
def empty_blender():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield


def small_tree() -> Layer:
    """Base (4 colours, bump) › Rock (hard max height, soft min slope, noise) › Ice."""
    base = Layer("Base", colours=[(0.30, 0.25, 0.20), (0.40, 0.30, 0.20), (0.20, 0.30, 0.10),
                                  (0.60, 0.60, 0.50)],
                 colour_noise=NoiseParams(0.2, 0.7, 2, 0.5),
                 bump=BumpParams(True, NoiseParams(0.4, 0.7, 2, 0.5), size_m=0.25),
                 ka=0.5, noise_seed=1)
    rock = Layer("Rock", colours=[(0.5, 0.5, 0.5)] * 2 + [(0.7, 0.7, 0.7), (0.3, 0.3, 0.25)],
                 colour_noise=NoiseParams(0.3, 0.8, 2, 0.5),
                 bump=BumpParams(enabled=False),
                 conditions=Conditions(use_max_height=True, max_height=12.0, crossover_height=0.0,
                                       use_min_slope=True, min_slope=30.0, crossover_slope=10.0,
                                       use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.8, 0.7, 2, 0.5)),
                 ka=0.0, kd=0.8, noise_seed=2)
    ice = Layer("Ice", colours=[(0.9, 0.95, 1.0)] * 4,
                bump=BumpParams(True, NoiseParams(0.5, 0.6, 3, 0.5), size_m=0.1, mimic=2.0,
                                bumpiness=0.5),
                conditions=Conditions(use_min_height=True, min_height=5.0, crossover_height=2.0),
                noise_seed=3)
    rock.children.append(ice)
    base.children.append(rock)
    return base


def small_plan():
    return plan_scene(small_tree(), height_range_m=20.0)


def _names(tree):
    return {n.name for n in tree.nodes}


# ---------------------------------------------------------------------------
# Snapshots
# ---------------------------------------------------------------------------

def test_snapshot_small_lit():
    mat = build_terrain_material(small_plan(), ambient_rgb=(0.10, 0.11, 0.13), shading="lit")
    check_snapshot("small_lit", snapshot_material(mat))


def test_snapshot_one_layer_unlit_aov():
    root = Layer("Only", colours=[(0.2, 0.4, 0.6)] * 4, bump=BumpParams(enabled=False))
    mat = build_terrain_material(plan_scene(root, height_range_m=10.0), shading="unlit",
                                 aov_outputs=True)
    check_snapshot("one_layer_unlit_aov", snapshot_material(mat))


# ---------------------------------------------------------------------------
# Only what the plan uses is built
# ---------------------------------------------------------------------------

def test_turbulence_group_has_the_plans_octaves():
    # f = 1/m doubling per octave; octaves whose |P|·f_i exceeds 2^17 are dropped
    # by the plan (max coordinate 1e4 m + offsets): 8 asked, 4 kept.
    root = Layer("Base", colours=[(0.1, 0.2, 0.3), (0.3, 0.2, 0.1)] * 2,
                 colour_noise=NoiseParams(1.0, 0.5, 8, 0.5), bump=BumpParams(enabled=False))
    plan = plan_scene(root, height_range_m=10.0)
    tp = plan.layers[0].colour_turbulence[0]
    assert tp.octaves == 4 and tp.warnings
    mat = build_terrain_material(plan)
    node = mat.node_tree.nodes["RTC L0 Colour T1"]
    assert node.node_tree.name == "RTC Turbulence 4"
    inner = node.node_tree.nodes
    noises = [n for n in inner if n.bl_idname == "ShaderNodeTexNoise"]
    assert len(noises) == tp.octaves
    for n in noises:
        assert n.noise_dimensions == "3D" and n.noise_type == "FBM" and not n.normalize
        assert n.inputs["Detail"].default_value == 0.0
        assert n.inputs["Distortion"].default_value == 0.0
        assert n.inputs["Scale"].is_linked and n.inputs["Vector"].is_linked
    ops = [n.operation for n in inner if n.bl_idname == "ShaderNodeMath"]
    assert ops.count("ABSOLUTE") == 4
    assert ops.count("DIVIDE") == 3          # f_{i+1} = f_i / p
    assert ops.count("MULTIPLY") == 3 + 4    # a_{i+1} = a_i · p, and a_i · |noise|
    assert ops.count("ADD") == 3             # left-to-right sum
    assert "MULTIPLY_ADD" not in ops
    assert node.inputs["Frequency"].default_value == pytest.approx(float(tp.frequency))
    assert node.inputs["Persistence"].default_value == pytest.approx(float(tp.persistence))
    assert tuple(node.inputs["Offset"].default_value) == pytest.approx(
        tuple(float(v) for v in tp.offset))


def test_disabled_features_leave_no_nodes():
    plan = small_plan()
    base, rock, ice = plan.layers
    mat = build_terrain_material(plan, ambient_rgb=(0.1, 0.1, 0.1))
    names = _names(mat.node_tree)
    # Base: four colours, three colour turbulences, bump, no limits (root).
    assert {"RTC L0 Four Colour", "RTC L0 Colour T1", "RTC L0 Colour T2", "RTC L0 Colour T3",
            "RTC L0 Bump", "RTC L0 Bump T"} <= names
    assert not any(n.startswith(("RTC L0 Resolve", "RTC L0 Cross", "RTC L0 Mix", "RTC L0 Eff"))
                   for n in names)
    # Rock: c1 == c2 → no T1; bump off → no bump nodes; Ka 0 → no ambient emission.
    assert rock.colour_turbulence[0] is None
    assert "RTC L1 Colour T1" not in names and "RTC L1 Colour T2" in names
    assert mat.node_tree.nodes["RTC L1 Four Colour"].inputs["T1"].default_value == 0.0
    assert not mat.node_tree.nodes["RTC L1 Four Colour"].inputs["T1"].is_linked
    assert not any(n.startswith("RTC L1 Bump") for n in names)
    assert not any(n.startswith("RTC L1 Ambient") for n in names) and "RTC L1 Lit" not in names
    assert "RTC L1 Cross T" in names
    # Rock's parent is the root: no effective-mask multiply.
    assert "RTC L1 Eff" not in names
    # Ice: one colour → an RGB node, no Four Colour, no colour turbulence; no crossover noise.
    assert ice.constant_colour
    assert "RTC L2 Colour" in names
    assert not any(n.startswith(("RTC L2 Four Colour", "RTC L2 Colour T", "RTC L2 Cross"))
                   for n in names)
    assert "RTC L2 Eff" in names  # child of a child: M_ice × M_rock
    # Resolve groups: only the enabled terms; the noise socket only with crossover noise.
    rg = mat.node_tree.nodes["RTC L1 Resolve"].node_tree
    assert rg.name == "RTC Resolve maxh| mins~ noise"
    inner = {n.name for n in rg.nodes}
    assert inner == {"Group Input", "Group Output", "maxh e0", "maxh x<e0", "mins e0", "mins e1",
                     "mins", "M1"}
    ig = mat.node_tree.nodes["RTC L2 Resolve"].node_tree
    assert ig.name == "RTC Resolve minh~"
    assert "Noise" not in mat.node_tree.nodes["RTC L2 Resolve"].inputs
    assert "Slope" not in mat.node_tree.nodes["RTC L2 Resolve"].inputs
    assert {n.name for n in ig.nodes} == {"Group Input", "Group Output", "minh"}
    assert not any(n.bl_idname == "ShaderNodeMath" for n in ig.nodes)


def test_hard_steps_are_less_than_nodes():
    """Rising hard step = 1 − (x < e0); falling = (x < e0); soft = Map Range 0..1 / 1..0."""
    base = Layer("Base", colours=[(0.5, 0.5, 0.5)] * 4, bump=BumpParams(enabled=False))
    top = Layer("Top", colours=[(0.9, 0.9, 0.9)] * 4, bump=BumpParams(enabled=False),
                conditions=Conditions(use_min_height=True, min_height=3.0, crossover_height=0.0,
                                      use_max_slope=True, max_slope=40.0, crossover_slope=5.0))
    base.children.append(top)
    plan = plan_scene(base, height_range_m=10.0)
    mat = build_terrain_material(plan)
    g = mat.node_tree.nodes["RTC L1 Resolve"].node_tree
    assert g.name == resolve_group_name(plan.layers[1].mask_terms, False) == "RTC Resolve minh| maxs~"
    nodes = g.nodes
    assert nodes["minh x<e0"].operation == "LESS_THAN"
    assert nodes["minh x>=e0"].operation == "SUBTRACT"
    assert nodes["minh x>=e0"].inputs[0].default_value == 1.0
    mr = nodes["maxs"]
    assert mr.interpolation_type == "SMOOTHSTEP" and mr.clamp and mr.data_type == "FLOAT"
    assert (mr.inputs["To Min"].default_value, mr.inputs["To Max"].default_value) == (1.0, 0.0)
    res = mat.node_tree.nodes["RTC L1 Resolve"]
    assert res.inputs["Min Height Lower"].default_value == 3.0
    assert "Min Height Upper" not in res.inputs
    assert res.inputs["Max Slope Lower"].default_value == 35.0
    assert res.inputs["Max Slope Upper"].default_value == 40.0


def test_unlit_has_emission_only():
    mat = build_terrain_material(small_plan(), ambient_rgb=(0.1, 0.1, 0.1), shading="unlit")
    types = [n.bl_idname for n in mat.node_tree.nodes]
    assert "ShaderNodeBsdfDiffuse" not in types
    assert not any(n.name.endswith(("Bump", "Bump T")) for n in mat.node_tree.nodes)
    assert types.count("ShaderNodeEmission") == 3
    assert types.count("ShaderNodeMixShader") == 2


def test_lit_layer_closure_and_no_ambient():
    plan = small_plan()
    mat = build_terrain_material(plan, ambient_rgb=(0.0, 0.0, 0.0))
    nodes = mat.node_tree.nodes
    assert not any(n.bl_idname == "ShaderNodeEmission" for n in nodes)
    assert nodes["RTC L1 Kd"].operation == "SCALE"
    assert nodes["RTC L1 Kd"].inputs["Scale"].default_value == pytest.approx(0.8)
    assert nodes["RTC L0 Diffuse"].inputs["Normal"].is_linked      # bump
    assert not nodes["RTC L1 Diffuse"].inputs["Normal"].is_linked  # no bump
    out = nodes["RTC Output"]
    assert out.is_active_output and out.inputs["Surface"].links[0].from_node.name == "RTC L2 Mix"
    mix2 = nodes["RTC L2 Mix"]
    assert mix2.inputs[0].links[0].from_node.name == "RTC L2 Eff"
    assert mix2.inputs[1].links[0].from_node.name == "RTC L1 Mix"
    assert mix2.inputs[2].links[0].from_node.name == "RTC L2 Diffuse"
    bump = nodes["RTC L0 Bump"].node_tree.nodes["Bump"]
    assert bump.inputs["Strength"].default_value == 1.0 and not bump.invert
    assert bump.inputs["Distance"].is_linked
    if "Filter Width" in bump.inputs:
        assert bump.inputs["Filter Width"].default_value == pytest.approx(0.1)
    assert nodes["RTC L0 Bump"].inputs["Size"].default_value == pytest.approx(0.25)
    (gi,) = [i for i in nodes["RTC L0 Bump"].node_tree.interface.items_tree
             if i.item_type == "SOCKET" and i.in_out == "INPUT" and i.name == "Normal"]
    assert gi.hide_value  # unlinked → the inner Bump node's implicit shading normal


def test_everything_is_tagged_and_prefixed():
    mat = build_terrain_material(small_plan(), aov_outputs=True)
    assert is_rtc(mat) and mat.name == "RTC Terrain"
    for n in mat.node_tree.nodes:
        assert is_rtc(n) and n.name.startswith("RTC "), n.name
    for g in bpy.data.node_groups:
        assert is_rtc(g) and g.name.startswith("RTC "), g.name
    assert {g.name for g in bpy.data.node_groups} == {
        "RTC Terrain Inputs", "RTC Four Colour", "RTC Turbulence 2", "RTC Turbulence 3",
        "RTC Bump", "RTC Resolve maxh| mins~ noise", "RTC Resolve minh~"}


# ---------------------------------------------------------------------------
# Rebuilds
# ---------------------------------------------------------------------------

def _state():
    return (sorted(m.name for m in bpy.data.materials), sorted(g.name for g in bpy.data.node_groups))


def test_rebuild_is_idempotent_and_keeps_user_nodes():
    plan = small_plan()
    mat = build_terrain_material(plan, ambient_rgb=(0.1, 0.1, 0.1))
    first = snapshot_material(mat)
    state = _state()
    tree = mat.node_tree
    # The user adds a node fed by an RTC node, and one feeding nothing.
    mine = tree.nodes.new("ShaderNodeMath")
    mine.name = "My Brightness"
    tree.links.new(tree.nodes["RTC L0 Four Colour"].outputs["Colour"], mine.inputs[0])
    note = tree.nodes.new("ShaderNodeValue")
    note.name = "My Value"

    again = build_terrain_material(plan, ambient_rgb=(0.1, 0.1, 0.1))
    assert again == mat
    assert _state() == state
    assert "My Brightness" in tree.nodes and "My Value" in tree.nodes
    assert not is_rtc(tree.nodes["My Brightness"])
    link = tree.nodes["My Brightness"].inputs[0].links[0]
    assert link.from_node.name == "RTC L0 Four Colour"
    assert rebuild_report(mat)["lost"] == []
    tree.nodes.remove(tree.nodes["My Brightness"])
    tree.nodes.remove(tree.nodes["My Value"])
    assert snapshot_material(mat) == first
    assert not any(".0" in name for name in state[0] + state[1])


def test_rebuild_after_changes_leaves_no_copies_or_orphans():
    tree = small_tree()
    build_terrain_material(plan_scene(tree, height_range_m=20.0))
    assert "RTC Turbulence 3" in bpy.data.node_groups  # Ice's bump
    # Change parameters: Ice's bump off, base colour octaves 2 → 5, Rock's slope band hard.
    ice = tree.children[0].children[0]
    ice.bump.enabled = False
    tree.colour_noise.octaves = 5
    tree.children[0].conditions.crossover_slope = 0.0
    mat = build_terrain_material(plan_scene(tree, height_range_m=20.0))
    mats, groups = _state()
    assert mats == ["RTC Terrain"]
    assert not any("." in g for g in groups)
    assert "RTC Turbulence 3" not in groups  # no longer used: removed
    assert "RTC Resolve maxh| mins~ noise" not in groups
    assert {"RTC Turbulence 5", "RTC Resolve maxh| mins| noise"} <= set(groups)
    for g in bpy.data.node_groups:
        assert g.users > 0, f"orphan group {g.name}"
    assert mat.node_tree.nodes["RTC L0 Colour T1"].node_tree.name == "RTC Turbulence 5"
    # A third build with the same plan changes nothing.
    before = snapshot_material(mat), _state()
    build_terrain_material(plan_scene(tree, height_range_m=20.0))
    assert (snapshot_material(mat), _state()) == before


def test_shared_groups_keep_other_materials_intact():
    plan = small_plan()
    a = build_terrain_material(plan, name="RTC Terrain")
    b = build_terrain_material(plan, name="RTC Terrain Preview", shading="unlit")
    snap_b = snapshot_material(b)
    root = small_tree()
    root.colour_noise.frequency = 0.25
    build_terrain_material(plan_scene(root, height_range_m=20.0), name="RTC Terrain")
    assert snapshot_material(b) == snap_b
    assert a.node_tree.nodes["RTC L0 Colour T1"].inputs["Frequency"].default_value == \
        pytest.approx(0.25)
    assert len(bpy.data.materials) == 2


def test_build_turbulence_group_reuses_datablock():
    g1 = build_turbulence_group(4)
    g2 = build_turbulence_group(4)
    assert g1 == g2 and g1.name == "RTC Turbulence 4" and g1[TAG]
    assert len([g for g in bpy.data.node_groups if g.name.startswith("RTC Turbulence 4")]) == 1
    with pytest.raises(ValueError):
        build_turbulence_group(0)


def shared_turbulence_plan():
    """Three layers whose colour, bump and crossover noises all use "RTC Turbulence 4"."""
    def layer(name, i, **kw):
        g = 0.1 * i
        return Layer(name, colours=[(0.2 + g, 0.3, 0.2), (0.4, 0.3 + g, 0.25),
                                    (0.5, 0.5, 0.4 + g), (0.3, 0.2, 0.1 + g)],
                     colour_noise=NoiseParams(0.1 + 0.01 * i, 0.8, 4, 0.5),
                     bump=BumpParams(True, NoiseParams(0.3 + 0.02 * i, 0.6, 4, 0.5), 0.2),
                     noise_seed=i, **kw)

    def band(lo):
        return Conditions(use_min_height=True, min_height=lo, crossover_height=2.0,
                          use_crossover_noise=True, crossover_noise=NoiseParams(0.5, 1.0, 4, 0.5))

    root = layer("Base", 0)
    root.children += [layer("Mid", 1, conditions=band(5.0)), layer("Top", 2, conditions=band(12.0))]
    return plan_scene(root, height_range_m=20.0)


def _group_users(mat):
    users = {}
    for n in mat.node_tree.nodes:
        if n.bl_idname == "ShaderNodeGroup":
            users.setdefault(n.node_tree.name, []).append(n.name)
    return users


def test_shared_groups_are_built_once_per_material_build(monkeypatch):
    # Every group builder the material calls, counted; the node pointers inside each group
    # are recorded right after its first fill.
    calls, first_fill = {}, {}
    for fn in ("build_turbulence_group", "build_four_colour_group", "build_bump_group",
               "build_resolve_group", "build_terrain_inputs_group"):
        def counted(*args, _fn=getattr(material_module, fn)):
            tree = _fn(*args)
            calls[tree.name] = calls.get(tree.name, 0) + 1
            first_fill.setdefault(tree.name, [n.as_pointer() for n in tree.nodes])
            return tree
        monkeypatch.setattr(material_module, fn, counted)
    registry = GroupRegistry()
    mat = build_terrain_material(shared_turbulence_plan(), groups=registry)
    users = _group_users(mat)
    assert len(users["RTC Turbulence 4"]) == 3 * 4 + 2  # colour T1-T3 + bump per layer, 2 cross
    assert len(users["RTC Four Colour"]) == 3 and len(users["RTC Bump"]) == 3
    assert len(users["RTC Resolve minh~ noise"]) == 2
    assert calls == {name: 1 for name in users}          # each shared group built once
    assert registry.builds == calls and set(registry.names()) == set(users)
    for name in users:                                   # and not refilled after that
        assert [n.as_pointer() for n in bpy.data.node_groups[name].nodes] == first_fill[name]
    # Refilling the groups again (what building each at every use did) changes nothing.
    snap = snapshot_material(mat)
    assert len(snap["groups"]["RTC Turbulence 4"]["nodes"]) == 2 + 1 + 4 * 3 + 3 * 2 + 3
    monkeypatch.undo()
    for tree in (build_turbulence_group(4), material_module.build_four_colour_group(),
                 material_module.build_bump_group(), material_module.build_terrain_inputs_group()):
        assert tree.name in users
    assert snapshot_material(mat) == snap


def test_each_material_build_refreshes_user_edited_groups():
    plan = shared_turbulence_plan()
    mat = build_terrain_material(plan)
    first, state = snapshot_material(mat), _state()
    # The user edits shared groups in place: a node removed, a value changed, a node added.
    turb = bpy.data.node_groups["RTC Turbulence 4"]
    turb.nodes.remove(turb.nodes["sum 2"])
    turb.nodes["Noise 0"].inputs["Detail"].default_value = 3.0
    turb.nodes.new("ShaderNodeValue").name = "My Value"
    fc = bpy.data.node_groups["RTC Four Colour"]
    fc.nodes["Ct"].blend_type = "MULTIPLY"
    assert snapshot_material(mat) != first
    registry = GroupRegistry()
    again = build_terrain_material(plan, groups=registry)
    assert again == mat and _state() == state
    assert snapshot_material(mat) == first               # refreshed, once each
    assert registry.builds == {name: 1 for name in _group_users(mat)}
    assert "My Value" not in turb.nodes
    # A registry shared by two builds builds each group once across them …
    build_terrain_material(plan, name="RTC Terrain Preview", shading="unlit", groups=registry)
    assert set(registry.builds.values()) == {1}
    # … and rebuilds one that was deleted in between.
    bpy.data.node_groups.remove(bpy.data.node_groups["RTC Bump"])
    build_terrain_material(plan, groups=registry)
    assert registry.builds["RTC Bump"] == 2 and registry.builds["RTC Four Colour"] == 1
    assert snapshot_material(mat) == first


def test_declare_aovs():
    mat = build_terrain_material(small_plan(), aov_outputs=True)
    vl = bpy.context.scene.view_layers[0]
    names = declare_aovs(vl, mat)
    declared = {a.name: a.type for a in vl.aovs}
    assert declared == {n: declared[n] for n in names} and len(vl.aovs) == len(names)
    assert declared["rtc_pos"] == "COLOR" and declared["rtc_colour_2"] == "COLOR"
    assert declared["rtc_bump_0"] == "COLOR" and declared["rtc_bump_2"] == "COLOR"
    assert declared["rtc_height"] == "VALUE" and declared["rtc_eff_2"] == "VALUE"
    assert {"rtc_t_0_0", "rtc_t_0_1", "rtc_t_0_2", "rtc_t_0_3", "rtc_t_1_1", "rtc_t_1_2",
            "rtc_t_1_4", "rtc_t_2_3"} == {n for n in names if n.startswith("rtc_t_")}
    # Idempotent, and stale RTC AOVs go when the material stops writing them.
    declare_aovs(vl, mat)
    assert len(vl.aovs) == len(names)
    mat = build_terrain_material(small_plan(), aov_outputs=True, shading="unlit")
    names2 = declare_aovs(vl, mat)
    assert "rtc_bump_0" not in {a.name for a in vl.aovs} and len(vl.aovs) == len(names2)


def test_bad_shading_is_rejected():
    with pytest.raises(ValueError, match="shading"):
        build_terrain_material(small_plan(), shading="toon")


def test_colours_are_linear_with_alpha_one():
    plan = small_plan()
    mat = build_terrain_material(plan)
    fc = mat.node_tree.nodes["RTC L0 Four Colour"]
    for k in range(4):
        v = tuple(fc.inputs[f"C{k + 1}"].default_value)
        assert v[3] == 1.0
        np.testing.assert_array_equal(np.float32(v[:3]), plan.layers[0].colours_linear[k])
    rgb = mat.node_tree.nodes["RTC L2 Colour"].outputs[0].default_value
    np.testing.assert_array_equal(np.float32(tuple(rgb)[:3]), plan.layers[2].colours_linear[0])


def test_solid_view_colour_follows_the_base_layer():
    """Not Blender's default grey in Solid view: the mean of the base layer's colours."""
    plan = small_plan()
    mat = build_terrain_material(plan)
    want = np.asarray(plan.layers[0].colours_linear, np.float64).mean(axis=0)
    np.testing.assert_allclose(tuple(mat.diffuse_color)[:3], want, atol=1e-6)
    assert mat.diffuse_color[3] == 1.0
    assert np.ptp(want) > 0 or abs(want[0] - 0.8) > 0.01         # not the default 0.8 grey
