"""The Cycles material against the numpy oracle, at exactly the shaded points.

Two tiny renders (Cycles CPU, 48×48, 1 sample, BOX 0.01 px, 32-bit float
multilayer EXR with shader AOVs; see cycles-nodes.md §9–§10):

* ``unlit`` — shading="unlit", world black; the terrain object is moved,
  rotated (about x and z) and scaled non-uniformly. Turbulences, height,
  slope, masks, effective masks, per-layer colours and the tree-resolved
  Combined pass are compared with ``terrain_model.reference`` evaluated at the
  object-space positions/normals the shader saw (AOVs ``rtc_pos``/``rtc_nrm``).
  Positions and normals are also checked against the mesh itself, which shows
  that height and slope come from the terrain's own space.
* ``lit`` — shading="lit" with a sun, smooth shading; unit scale (bump
  distances are world units in Cycles, object units in the oracle), moved and
  rotated. The Bump outputs (AOVs ``rtc_bump_<i>``, turned into object space)
  are compared with a replica of Cycles' finite-difference bump applied to the
  oracle's turbulence (tight), and
* ``lit_flat`` — the same, flat shaded (N = Ng), compared with
  ``reference.bump_normal`` within a few degrees away from creases of T.
  Cycles' finite-difference step is Filter Width × the pixel footprint: 0.1 px
  from Blender 4.4 on, a whole pixel in 4.2 – 4.3 (``bump.cycles_filter_width``).
  So that the comparison measures the same thing on every version, this view
  keeps the step at 0.1 × 10 m / 48 px ≈ 0.021 m: on 4.2 it is rendered at
  96 px over 2 m instead of 48 px over 10 m.

Measured maxima are printed (run pytest with ``-s``) and quoted in assertion
messages.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from rtc_terrain.node_groups import build_terrain_material, declare_aovs  # noqa: E402
from rtc_terrain.node_groups.bump import FILTER_WIDTH, cycles_filter_width  # noqa: E402
from rtc_terrain.terrain_model import reference as ref  # noqa: E402
from rtc_terrain.terrain_model.layers import (BumpParams, Conditions, Layer,  # noqa: E402
                                              NoiseParams)
from rtc_terrain.terrain_model.plan import SLOT_BUMP, plan_scene  # noqa: E402

import cycles_probe as cp  # noqa: E402

pytestmark = pytest.mark.render

RESOLUTION = 48
ORTHO_SCALE = 10.0
TURB_TOL = 1e-4
MASK_TOL = 1e-4
COLOUR_TOL = 1.0 / 255.0
#: Bump normals vs ``reference.bump_normal`` (flat shading, away from creases of T):
#: Cycles takes one-sided differences over Filter Width 0.1 px (≈ 0.02 m here), the
#: oracle central differences of 0.01 m; the truncation error of the one-sided
#: difference on T's curvature is ~2° for the 2–3.2 /m octaves here. Degrees.
BUMP_TOL_DEG = 2.5
#: Points closer than this to a crease of T are left out of that comparison (metres).
CREASE_MARGIN_M = 0.02
#: Bump output vs a replica of Cycles' finite-difference bump formula, degrees.
REPLICA_TOL_DEG = 0.1
#: Cycles' Bump step in pixel footprints on this Blender (0.1; 1.0 on 4.2 – 4.3).
BUMP_FILTER_WIDTH = cycles_filter_width()
#: The ``lit_flat`` view: the same finite-difference step in metres on every version
#: (0.1 px × 10 m / 48 px); with a 1-px step (4.2) twice the pixels over a fifth of the
#: width. At the 48 px / 10 m view 4.2's 0.21 m step gives up to 16–27° (mean 2–5°)
#: against the analytic bump — a real, footprint-dependent 4.2 difference, not tested.
if BUMP_FILTER_WIDTH == FILTER_WIDTH:
    FLAT_RESOLUTION, FLAT_ORTHO_SCALE = RESOLUTION, ORTHO_SCALE
else:
    FLAT_RESOLUTION = 2 * RESOLUTION
    FLAT_ORTHO_SCALE = ORTHO_SCALE / RESOLUTION * FILTER_WIDTH / BUMP_FILTER_WIDTH * FLAT_RESOLUTION
#: Points this close to a band edge e0/e1 (metres or degrees) are left out of the
#: mask comparison: there a 1-ulp difference in x or rn may flip a hard step.
EDGE_MARGIN = 1e-3

MEASURED: dict = {}


def _srgb(*rgb8):
    return tuple(v / 255.0 for v in rgb8)


def make_plan(height_range_m: float):
    """Five layers: base; rock (child) with lichen (grandchild); snow; sand.

    Covers all four limits, soft bands and hard steps, crossover noise on and
    off (also on a hard step), ratio and metre heights, one-colour layers and
    pairs of equal colours, bump on/off, mimic/bumpiness.
    """
    base = Layer("Base", colours=[_srgb(78, 79, 49), _srgb(84, 58, 55), _srgb(55, 57, 51),
                                  _srgb(155, 165, 90)],
                 colour_noise=NoiseParams(0.15, 0.8, 4, 0.5),
                 bump=BumpParams(True, NoiseParams(0.3, 0.6, 3, 0.5), size_m=0.3), noise_seed=11)
    rock = Layer("Rock", colours=[_srgb(184, 180, 133), _srgb(128, 128, 128), _srgb(192, 192, 192),
                                  _srgb(83, 84, 56)],
                 colour_noise=NoiseParams(0.2, 0.7, 4, 0.5),
                 bump=BumpParams(True, NoiseParams(0.5, 0.7, 3, 0.5), size_m=0.25),
                 conditions=Conditions(use_min_slope=True, min_slope=22.0, crossover_slope=8.0,
                                       use_max_height=True, max_height=10.0, crossover_height=3.0,
                                       use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.6, 1.5, 3, 0.5)),
                 noise_seed=12)
    lichen = Layer("Lichen", colours=[_srgb(60, 70, 40)] * 2 + [_srgb(90, 100, 50),
                                                               _srgb(120, 110, 60)],
                   colour_noise=NoiseParams(0.4, 1.0, 3, 0.5),
                   bump=BumpParams(enabled=False),
                   conditions=Conditions(use_min_height=True, min_height=5.0, crossover_height=0.0,
                                         use_max_slope=True, max_slope=40.0, crossover_slope=0.0),
                   noise_seed=13)
    snow = Layer("Snow", colours=[_srgb(248, 248, 248)] * 4,
                 bump=BumpParams(True, NoiseParams(0.4, 0.7, 3, 0.5), size_m=0.2, bumpiness=0.5,
                                 mimic=2.0),
                 conditions=Conditions(height_unit="ratio", use_min_height=True, min_height=0.5,
                                       crossover_height=0.1, use_max_slope=True, max_slope=40.0,
                                       crossover_slope=10.0, use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.8, 0.7, 4, 0.5)),
                 noise_seed=14)
    sand = Layer("Sand", colours=[_srgb(197, 141, 37), _srgb(186, 152, 50), _srgb(215, 185, 64),
                                  _srgb(174, 106, 66)],
                 colour_noise=NoiseParams(0.3, 0.5, 2, 0.5),
                 bump=BumpParams(enabled=False),
                 conditions=Conditions(use_max_height=True, max_height=4.0, crossover_height=0.0,
                                       use_crossover_noise=True,
                                       crossover_noise=NoiseParams(0.5, 1.0, 2, 0.5)),
                 noise_seed=15)
    rock.children.append(lichen)
    base.children.extend([rock, snow, sand])
    return plan_scene(base, height_range_m=height_range_m)


def _render(tmp_path_factory, shading: str, transform, smooth: bool = True,
            resolution: int = RESOLUTION, ortho_scale: float = ORTHO_SCALE):
    cp.reset_blender()
    scene = bpy.context.scene
    heights, cell = cp.test_heights()
    obj = cp.make_terrain(heights, cell, smooth=smooth)
    transform(obj)
    bpy.context.view_layer.update()
    from mathutils import Vector
    centre = obj.matrix_world @ Vector((0.0, 0.0, 6.0))
    cp.add_ortho_camera(centre, ortho_scale)
    cp.set_black_world(scene)
    if shading == "lit":
        cp.add_sun()
    plan = make_plan(float(heights.max() - heights.min()))
    mat = build_terrain_material(plan, shading=shading, aov_outputs=True)
    obj.data.materials.append(mat)
    declare_aovs(bpy.context.view_layer, mat)
    cp.configure_exact_render(scene, resolution)
    passes = cp.render_passes(scene, tmp_path_factory.mktemp(f"render_{shading}"))
    alpha = passes["Combined"][..., 3].reshape(-1)
    hit = alpha > 0.999
    flat = {k: v.reshape(-1, v.shape[-1])[hit] for k, v in passes.items()}
    return {
        "plan": plan,
        "shading": shading,
        "passes": flat,
        "pos": flat["rtc_pos"][:, :3].copy(),
        "nrm": flat["rtc_nrm"][:, :3].copy(),
        "coverage": float(np.mean(hit)),
        "matrix": np.array(obj.matrix_world, dtype=np.float64),
        "surface": cp.mesh_surface(obj),
        "camera_xy": (float(centre.x), float(centre.y)),
        "pixel_xy": _pixel_centres(centre, resolution, ortho_scale)[hit],
        "footprint_m": ortho_scale / resolution,
    }


def _pixel_centres(centre, n=RESOLUTION, ortho_scale=ORTHO_SCALE):
    """World (x, y) of each pixel centre, in the EXR's row order (top row first)."""
    px = (np.arange(n) + 0.5) / n - 0.5
    xs = centre.x + px * ortho_scale
    ys = centre.y - px * ortho_scale  # first stored row = top of the image = +y
    X, Y = np.meshgrid(xs, ys)
    return np.stack([X, Y], -1).reshape(-1, 2)


def _transform_unlit(obj):
    obj.location = (5.0, -3.0, 2.0)
    obj.rotation_euler = (math.radians(10.0), 0.0, math.radians(30.0))
    obj.scale = (1.3, 0.8, 1.1)


def _transform_lit(obj):
    obj.location = (-4.0, 7.0, -1.5)
    obj.rotation_euler = (math.radians(-8.0), math.radians(5.0), math.radians(-40.0))


@pytest.fixture(scope="module")
def unlit(tmp_path_factory):
    return _render(tmp_path_factory, "unlit", _transform_unlit)


@pytest.fixture(scope="module")
def lit(tmp_path_factory):
    return _render(tmp_path_factory, "lit", _transform_lit)


@pytest.fixture(scope="module")
def lit_flat(tmp_path_factory):
    return _render(tmp_path_factory, "lit", _transform_lit, smooth=False,
                   resolution=FLAT_RESOLUTION, ortho_scale=FLAT_ORTHO_SCALE)


def _record(name, value, tol):
    MEASURED[name] = float(value)
    print(f"  max error {name:<28} {float(value):.3e}  (tolerance {tol:.1e})")
    return f"{name}: max error {float(value):.3e} > {tol:.1e}"


def _turbulences(lp):
    slots = list(lp.colour_turbulence) + [lp.bump.turbulence if lp.bump else None, lp.crossover]
    return [(k, tp) for k, tp in enumerate(slots) if tp is not None]


def _check_turbulences(r):
    pos = r["pos"]
    for lp in r["plan"].layers:
        for slot, tp in _turbulences(lp):
            key = f"rtc_t_{lp.index}_{slot}"
            if key not in r["passes"] and r["shading"] == "unlit" and slot == SLOT_BUMP:
                continue  # unlit materials have no bump
            got = r["passes"][key][:, 0]
            err = float(np.max(np.abs(got - ref.turbulence(pos, tp))))
            msg = _record(key, err, TURB_TOL)
            assert err <= TURB_TOL, msg


def test_coverage_and_layers_visible(unlit):
    assert unlit["coverage"] == 1.0, "the camera must see terrain in every pixel"
    res = ref.evaluate(unlit["plan"], unlit["pos"], unlit["nrm"])
    for lp in unlit["plan"].layers[1:]:
        e = res.effective[lp.index]
        full, partial = float(np.mean(e >= 1.0)), float(np.mean((e > 0) & (e < 1)))
        print(f"  layer {lp.index} {lp.name}: covers {full:.0%}, band {partial:.0%}")
        assert 0.01 < float(np.mean(e > 0)) < 0.99, f"layer {lp.name} must show only in parts"


def test_turbulences_match_reference(unlit, lit):
    _check_turbulences(unlit)
    _check_turbulences(lit)


def test_height_and_slope_come_from_the_terrain(unlit):
    """Object-space P/N from the AOVs lie on the mesh; height/slope AOVs equal the oracle's."""
    pos, nrm, p = unlit["pos"], unlit["nrm"], unlit["passes"]
    m = unlit["matrix"]
    # World position of each shaded point is under its pixel centre (orthographic, -Z).
    world = pos.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    off = float(np.max(np.abs(world[:, :2] - unlit["pixel_xy"])))
    assert off < 1e-3, _record("world xy vs pixel centre", off, 1e-3)
    _record("world xy vs pixel centre", off, 1e-3)
    # ... and on the object-space mesh surface.
    surf = unlit["surface"]
    z, n_obj = cp.interpolate_surface(surf, pos[:, :2].astype(np.float64))
    err_z = float(np.max(np.abs(z - pos[:, 2])))
    assert err_z < 1e-4, _record("height vs mesh surface", err_z, 1e-4)
    _record("height vs mesh surface", err_z, 1e-4)
    # Cycles applies the object transform to the vertex normals (normalised per vertex)
    # before interpolating them; replicate that, then map back to object space.
    a = m[:3, :3]
    n_world_v = surf["normal"] @ np.linalg.inv(a)  # rows: (A^-T n)^T = n^T A^-1
    n_world_v /= np.linalg.norm(n_world_v, axis=-1, keepdims=True)
    _, n_w = cp.interpolate_surface({**surf, "normal": n_world_v}, pos[:, :2].astype(np.float64))
    n_cycles = n_w @ a  # A^T n_w
    ang = float(np.max(cp.angle_deg(n_cycles, nrm)))
    assert ang < 0.01, _record("normal vs mesh (deg)", ang, 0.01)
    _record("normal vs mesh (deg)", ang, 0.01)
    naive = float(np.max(cp.angle_deg(n_obj, nrm)))
    print(f"  (object-space interpolated normal differs by up to {naive:.2f} deg under the "
          f"non-uniform scale)")
    err_h = float(np.max(np.abs(p["rtc_height"][:, 0] - pos[:, 2])))
    assert err_h == 0.0, _record("rtc_height", err_h, 0.0)
    err_s = float(np.max(np.abs(p["rtc_slope"][:, 0] - ref.slope_degrees(nrm))))
    assert err_s <= 1e-4, _record("rtc_slope (deg)", err_s, 1e-4)
    _record("rtc_slope (deg)", err_s, 1e-4)
    assert float(np.ptp(pos[:, 2])) > 5.0 and float(np.ptp(p["rtc_slope"])) > 30.0


def _edge_mask(lp, pos, heights, slopes):
    """True where every term's x is at least EDGE_MARGIN from its e0/e1 (oracle's rn)."""
    ok = np.ones(heights.shape, bool)
    if not lp.mask_terms:
        return ok
    rn = ref.turbulence(pos, lp.crossover) if lp.crossover is not None else np.float32(0.0)
    for t in lp.mask_terms:
        x = heights if t.quantity == "height" else slopes
        for e in {float(t.lower), float(t.upper)}:
            ok &= np.abs(x - (np.float32(e) + rn)) >= EDGE_MARGIN
    return ok


def test_masks_match_reference(unlit):
    plan, pos, nrm, p = unlit["plan"], unlit["pos"], unlit["nrm"], unlit["passes"]
    res = ref.evaluate(plan, pos, nrm)
    heights, slopes = pos[:, 2], ref.slope_degrees(nrm)
    own_ok = [_edge_mask(lp, pos, heights, slopes) for lp in plan.layers]
    eff_ok = []
    for lp in plan.layers:
        ok = own_ok[lp.index] if lp.parent < 0 else own_ok[lp.index] & eff_ok[lp.parent]
        eff_ok.append(ok)
    for lp in plan.layers:
        i = lp.index
        ok = own_ok[i]
        err = float(np.max(np.abs(p[f"rtc_mask_{i}"][:, 0] - res.masks[i])[ok]))
        assert err <= MASK_TOL, _record(f"rtc_mask_{i}", err, MASK_TOL)
        _record(f"rtc_mask_{i} ({np.sum(~ok)} near edges)", err, MASK_TOL)
        ok = eff_ok[i]
        err = float(np.max(np.abs(p[f"rtc_eff_{i}"][:, 0] - res.effective[i])[ok]))
        assert err <= MASK_TOL, _record(f"rtc_eff_{i}", err, MASK_TOL)
        _record(f"rtc_eff_{i}", err, MASK_TOL)
    # The hard steps really are steps, with both sides in view.
    for lp in plan.layers:
        for t in lp.mask_terms:
            if t.hard:
                x = heights if t.quantity == "height" else slopes
                rn = ref.turbulence(pos, lp.crossover) if lp.crossover else np.float32(0.0)
                above = x >= t.lower + rn
                assert 0 < np.sum(above) < above.size, f"{lp.name} {t.kind}: one-sided"


def test_colours_and_unlit_resolve_match_reference(unlit):
    plan, pos, nrm, p = unlit["plan"], unlit["pos"], unlit["nrm"], unlit["passes"]
    res = ref.evaluate(plan, pos, nrm)
    for lp in plan.layers:
        err = float(np.max(np.abs(p[f"rtc_colour_{lp.index}"][:, :3] - res.colours[lp.index])))
        assert err <= COLOUR_TOL, _record(f"rtc_colour_{lp.index}", err, COLOUR_TOL)
        _record(f"rtc_colour_{lp.index}", err, COLOUR_TOL)
    heights, slopes = pos[:, 2], ref.slope_degrees(nrm)
    ok = np.ones(len(pos), bool)
    for lp in plan.layers:
        ok &= _edge_mask(lp, pos, heights, slopes)
    err = float(np.max(np.abs(p["Combined"][:, :3] - res.unlit)[ok]))
    assert err <= COLOUR_TOL, _record("Combined (unlit resolve)", err, COLOUR_TOL)
    _record(f"Combined unlit ({np.sum(~ok)} near edges)", err, COLOUR_TOL)


def test_bump_group_is_cycles_bump_of_the_turbulence(lit):
    """Smooth shading (N ≠ Ng): the Bump output equals Cycles' documented finite-difference
    bump of the oracle's bump turbulence — so Height is evaluated at three points through
    the group boundaries, Distance = Size, Filter Width = 0.1 (4.2: the fixed 1 px step) and
    Normal = shading normal."""
    plan, pos, nrm, p = lit["plan"], lit["pos"], lit["nrm"], lit["passes"]
    ng = cp.triangle_normals(lit["surface"], pos[:, :2].astype(np.float64))
    rot = lit["matrix"][:3, :3]
    for lp in [lp for lp in plan.layers if lp.bump is not None]:
        tp = lp.bump.turbulence
        want = cp.cycles_bump_replica(lambda q, tp=tp: ref.turbulence(q, tp),
                                      float(lp.bump.distance_m), pos, nrm, ng, rot,
                                      lit["footprint_m"], BUMP_FILTER_WIDTH)
        err = float(np.max(cp.angle_deg(p[f"rtc_bump_{lp.index}"][:, :3], want)))
        assert err <= REPLICA_TOL_DEG, _record(f"rtc_bump_{lp.index} vs replica", err,
                                               REPLICA_TOL_DEG)
        _record(f"rtc_bump_{lp.index} vs replica (deg)", err, REPLICA_TOL_DEG)
        ref_all = cp.angle_deg(p[f"rtc_bump_{lp.index}"][:, :3], ref.bump_normal(lp, pos, nrm))
        print(f"    (smooth shading: vs reference.bump_normal max {np.max(ref_all):.2f} deg, "
              f"mean {np.mean(ref_all):.2f} deg; N–Ng up to "
              f"{np.max(cp.angle_deg(ng, nrm)):.1f} deg)")
    for lp in plan.layers:
        if lp.bump is None:  # no bump: no node, the BSDF keeps the shading normal
            assert f"rtc_bump_{lp.index}" not in p


def test_bump_normals_match_reference(lit_flat):
    """Flat shading (N = Ng): the Bump output against ``reference.bump_normal``.

    Points within CREASE_MARGIN_M of a crease of T (an octave's noise crossing 0,
    where |noise| has a gradient jump) are left out: there Cycles' one-sided
    difference over 0.1 px and the oracle's central difference see different sides.
    """
    plan, pos, nrm, p = lit_flat["plan"], lit_flat["pos"], lit_flat["nrm"], lit_flat["passes"]
    bumped = [lp for lp in plan.layers if lp.bump is not None]
    assert len(bumped) >= 2
    for lp in bumped:
        got = p[f"rtc_bump_{lp.index}"][:, :3]
        want = ref.bump_normal(lp, pos, nrm)
        ang = cp.angle_deg(got, want)
        tilt = cp.angle_deg(want, nrm)
        ok = cp.crease_distance(pos, lp.bump.turbulence) >= CREASE_MARGIN_M
        err = float(np.max(ang[ok]))
        print(f"  layer {lp.index}: bump tilts the normal up to {np.max(tilt):.1f} deg "
              f"(mean {np.mean(tilt):.1f}); error mean {np.mean(ang[ok]):.2f} deg away from "
              f"creases, max {np.max(ang):.1f} deg at all points ({np.mean(~ok):.0%} near creases)")
        assert np.max(tilt) > 3 * BUMP_TOL_DEG, "bump too weak to test"
        assert err <= BUMP_TOL_DEG, _record(f"rtc_bump_{lp.index} (deg)", err, BUMP_TOL_DEG)
        _record(f"rtc_bump_{lp.index} vs reference (deg)", err, BUMP_TOL_DEG)
