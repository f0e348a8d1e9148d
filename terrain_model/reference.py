"""The vectorised numpy reference evaluation — the test oracle (spec §3–§4).

Everything is evaluated at arbitrary object-space points (metres; z = height
above the terrain's lowest sample) with their smooth unit normals, in float32,
with the same operation order as the Cycles node groups:

* turbulence: q = P + o (Vector Math Add); per octave |snoise3(q·f_i)|·a_i,
  summed left to right;
* four-colour mix: Mix(Mix(c1, c2, ss(t1)), Mix(c3, c4, ss(t2)), ss(t3)) with
  ss = smoothstep(0, 1, ·) (Map Range);
* masks: e0 = lower + rn, e1 = upper + rn; smoothstep (rising) or 1 − smoothstep
  (falling), hard step where the band has zero width; product in the order
  min height, max height, min slope, max slope; times the parent's effective mask;
* tree resolve: result = mix(result, C_L, M_eff) in pre-order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .colour import mix, smoothstep
from .noise import snoise3
from .plan import LayerPlan, MaskTerm, ScenePlan, TurbulencePlan

_F32 = np.float32
_DEG_PER_RAD = _F32(180.0 / np.pi)


def turbulence(points, tp: TurbulencePlan | None) -> np.ndarray:
    """T(P) of spec §3.1 at ``points`` (..., 3) → float32 (...); zeros for None."""
    p = np.asarray(points, dtype=_F32)
    if tp is None:
        return np.zeros(p.shape[:-1], dtype=_F32)
    q = (p + tp.offset).astype(_F32)
    total = None
    for f, a in zip(tp.frequencies, tp.amplitudes):
        term = (np.abs(snoise3((q * f).astype(_F32))) * a).astype(_F32)
        total = term if total is None else (total + term).astype(_F32)
    if tp.bias != 0.0:
        total = (total + tp.bias).astype(_F32)
    return total


def slope_degrees(normals) -> np.ndarray:
    """Slope in degrees of unit normals (..., 3): degrees(acos(clamp(|n_z|, 0, 1)))."""
    n = np.asarray(normals, dtype=_F32)
    up = np.clip(np.abs(n[..., 2]), _F32(0.0), _F32(1.0))
    return (np.arccos(up).astype(_F32) * _DEG_PER_RAD).astype(_F32)


def layer_colour(lp: LayerPlan, points) -> np.ndarray:
    """Unlit colour Ct (scene-linear RGB, float32 (..., 3)) of one layer."""
    p = np.asarray(points, dtype=_F32)
    shape = p.shape[:-1]
    c = lp.colours_linear
    t1, t2, t3 = lp.colour_turbulence
    zero = np.zeros(shape, _F32)
    one = _F32(1.0)
    f1 = smoothstep(_F32(0.0), one, turbulence(p, t1)) if t1 is not None else zero
    f2 = smoothstep(_F32(0.0), one, turbulence(p, t2)) if t2 is not None else zero
    f3 = smoothstep(_F32(0.0), one, turbulence(p, t3)) if t3 is not None else zero
    c12 = mix(np.broadcast_to(c[0], shape + (3,)), c[1], f1)
    c34 = mix(np.broadcast_to(c[2], shape + (3,)), c[3], f2)
    return mix(c12, c34, f3)


def mask_term(term: MaskTerm, x, rn=None) -> np.ndarray:
    """One limit's factor in [0, 1] for quantity values ``x`` and crossover noise ``rn``."""
    x = np.asarray(x, dtype=_F32)
    e0 = term.lower if rn is None else (term.lower + rn).astype(_F32)
    e1 = term.upper if rn is None else (term.upper + rn).astype(_F32)
    if term.hard:
        e1 = e0
    s = smoothstep(e0, e1, x)
    return s if term.rising else (_F32(1.0) - s).astype(_F32)


#: Subtracted from the facing cosine so that a flat point (no facing direction) is 180°
#: from every aspect centre: atan2(0, −ε) = 180° in numpy, Cycles and RSL alike.
ASPECT_FLAT_EPSILON = _F32(1e-9)


def aspect_distance(term: MaskTerm, normals) -> np.ndarray:
    """Degrees (0..180) between the compass direction unit ``normals`` (..., 3) face and the
    term's centre: s = nx·cos c − ny·sin c, k = nx·sin c + ny·cos c − ε,
    degrees(atan2(|s|, k)) in float32 (180 where the normal is vertical)."""
    n = np.asarray(normals, dtype=_F32)
    sc, cc = term.centre_sin_cos
    s = (n[..., 0] * cc - n[..., 1] * sc).astype(_F32)
    k = (n[..., 0] * sc + n[..., 1] * cc).astype(_F32)
    k = (k - ASPECT_FLAT_EPSILON).astype(_F32)
    return (np.arctan2(np.abs(s), k).astype(_F32) * _DEG_PER_RAD).astype(_F32)


def term_values(term: MaskTerm, heights, slopes, normals=None, fields=None) -> np.ndarray:
    """The quantity x a term compares: height, slope, a field's value or the aspect
    distance (``fields``: ``{name: float32 array}`` at the points)."""
    if term.quantity == "height":
        return heights
    if term.quantity == "slope":
        return slopes
    if term.quantity == "aspect":
        if normals is None:
            raise ValueError("an aspect limit needs the normals")
        return aspect_distance(term, normals)
    if fields is None or term.quantity not in fields:
        raise ValueError(f"a {term.quantity} limit needs the {term.quantity} field "
                         "(terrain_fields.compute_fields)")
    return np.asarray(fields[term.quantity], dtype=_F32)


def term_noise(term: MaskTerm, rn):
    """The crossover noise as ``term`` adds it to its edges: rn × ``noise_scale`` (rn itself
    for height and slope, whose scale is 1; None without noise)."""
    if rn is None or term.noise_scale == 1.0:
        return rn
    return (rn * term.noise_scale).astype(_F32)


def layer_mask(lp: LayerPlan, points, heights, slopes, normals=None, fields=None) -> np.ndarray:
    """The layer's own mask M_L (spec §4.3), float32 (...). 1 where it has no limits.

    ``normals`` (unbumped, unit) for aspect limits, ``fields`` (``{name: values at the
    points}``) for flow, curvature, exposure and deposition limits."""
    heights = np.asarray(heights, dtype=_F32)
    if not lp.mask_terms:
        return np.ones(heights.shape, _F32)
    rn = turbulence(points, lp.crossover) if lp.crossover is not None else None
    m = None
    for term in lp.mask_terms:
        x = term_values(term, heights, slopes, normals, fields)
        f = mask_term(term, x, term_noise(term, rn))
        m = f if m is None else (m * f).astype(_F32)
    return m


def bump_normal(lp: LayerPlan, points, normals, step_m: float = 0.01) -> np.ndarray:
    """Bumped unit normal Nf = normalize(N − d·∇_s T) (spec §4.2), float32 (..., 3).

    ∇_s is the gradient along the surface by forward differences of ``step_m``
    metres in a tangent frame of N — three turbulence evaluations a point, as
    Cycles' Bump node does (small-offset limit). Returns ``normals`` unchanged
    without bump.
    """
    n = np.asarray(normals, dtype=_F32)
    if lp.bump is None:
        return n
    p = np.asarray(points, dtype=np.float64)
    n64 = n.astype(np.float64)
    helper = np.where(np.abs(n64[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    tu = np.cross(n64, helper)
    tu /= np.linalg.norm(tu, axis=-1, keepdims=True)
    tv = np.cross(n64, tu)
    t = lp.bump.turbulence
    h = step_m

    def tb(q):
        return turbulence(q.astype(_F32), t).astype(np.float64)

    centre = tb(p)
    du = (tb(p + h * tu) - centre) / h
    dv = (tb(p + h * tv) - centre) / h
    grad = du[..., None] * tu + dv[..., None] * tv
    out = n64 - float(lp.bump.distance_m) * grad
    out /= np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-30)
    return out.astype(_F32)


@dataclass
class LightingSetup:
    """Sun and ambient for :func:`evaluate` (scene-linear RGB, float32 (3,))."""

    sun_direction: np.ndarray
    """Unit vector towards the sun, object space."""
    sun_radiance: np.ndarray
    """Sun colour × strength (irradiance, W/m²)."""
    ambient: np.ndarray
    """Ambient radiance (colour × strength)."""


@dataclass
class ReferenceResult:
    """Per-layer and resolved values at N points; layer axis first."""

    colours: np.ndarray      # (L, ..., 3) unlit Ct
    masks: np.ndarray        # (L, ...) own mask M_L
    effective: np.ndarray    # (L, ...) M_L × ancestors
    unlit: np.ndarray        # (..., 3) tree-resolved unlit colour
    lit: np.ndarray | None   # (..., 3) tree-resolved lit colour, if lighting given
    normals: np.ndarray | None  # (L, ..., 3) bumped normals, if lighting given


def effective_masks(plan: ScenePlan, masks: np.ndarray) -> np.ndarray:
    """M_eff[L] = M_L · M_eff[parent(L)] (root: 1)."""
    eff = np.empty_like(masks)
    for lp in plan.layers:
        if lp.parent < 0:
            eff[lp.index] = 1.0
        elif plan.layers[lp.parent].parent < 0:
            eff[lp.index] = masks[lp.index]
        else:
            eff[lp.index] = (masks[lp.index] * eff[lp.parent]).astype(_F32)
    return eff


def lit_layer_colour(lp: LayerPlan, colour, normal, light: LightingSetup) -> np.ndarray:
    """Ct · (Ka·ambient + Kd·E·max(0, N·L)/π) — Cycles' diffuse BSDF plus ambient term."""
    ndotl = np.maximum(np.sum(normal * light.sun_direction.astype(_F32), axis=-1), 0.0)
    sun = (ndotl[..., None] * (light.sun_radiance.astype(_F32) / _F32(np.pi))).astype(_F32)
    return (colour * (lp.ka * light.ambient.astype(_F32) + lp.kd * sun)).astype(_F32)


def visible_weights(plan: ScenePlan, eff: np.ndarray) -> np.ndarray:
    """How much of each layer reaches the result: M_eff[L] · Π_{K after L} (1 − M_eff[K])."""
    w = np.empty_like(eff)
    rest = np.ones(eff.shape[1:], _F32)
    for lp in reversed(plan.layers):
        w[lp.index] = eff[lp.index] * rest
        rest = rest * (_F32(1.0) - eff[lp.index])
    return w


def evaluate(plan: ScenePlan, points, normals, light: LightingSetup | None = None,
             only_visible: bool = False, fields=None) -> ReferenceResult:
    """Evaluate the whole layer tree at ``points``/``normals`` (..., 3).

    Height for the masks is ``points[..., 2]`` (object z = metres above the
    lowest sample); slope and aspect come from the (unbumped) ``normals``;
    ``fields`` maps each field the plan reads (``plan.fields``) to its values at
    the points (``terrain_fields.sample_at``, or the field itself on the grid).
    With ``only_visible`` a layer's colour and bump are computed only where
    it reaches the result (as Cycles skips closures of zero weight); elsewhere
    its per-layer colour is left 0. Resolved results are unchanged.
    """
    p = np.asarray(points, dtype=_F32)
    n = np.asarray(normals, dtype=_F32)
    shape = p.shape[:-1]
    heights = p[..., 2]
    slopes = slope_degrees(n)
    count = len(plan.layers)
    masks = np.ones((count,) + shape, _F32)
    for lp in plan.layers:
        masks[lp.index] = layer_mask(lp, p, heights, slopes, n, fields)
    eff = effective_masks(plan, masks)
    where = None
    if only_visible:
        where = visible_weights(plan, eff) > 0
    colours = np.zeros((count,) + shape + (3,), _F32)
    bumped = np.zeros((count,) + shape + (3,), _F32) if light is not None else None
    lit_layers = np.zeros((count,) + shape + (3,), _F32) if light is not None else None
    for lp in plan.layers:
        sel = Ellipsis if where is None else where[lp.index]
        pts = p[sel]
        colours[lp.index][sel] = layer_colour(lp, pts)
        if light is not None:
            bumped[lp.index][sel] = bump_normal(lp, pts, n[sel])
            lit_layers[lp.index][sel] = lit_layer_colour(lp, colours[lp.index][sel],
                                                         bumped[lp.index][sel], light)
    unlit = colours[0].copy()
    lit = None if light is None else lit_layers[0].copy()
    for lp in plan.layers[1:]:
        unlit = mix(unlit, colours[lp.index], eff[lp.index])
        if light is not None:
            lit = mix(lit, lit_layers[lp.index], eff[lp.index])
    return ReferenceResult(colours, masks, eff, unlit, lit, bumped)


def grid_points_normals(heights: np.ndarray, cell_size_m: float,
                        cell_size_y_m: float | None = None):
    """Object-space points and smooth normals of a heightmap's vertex grid.

    The map is centred on the origin (x east, y north); z is height above the
    lowest sample. ``cell_size_m``: east-west spacing, metres; ``cell_size_y_m``:
    north-south (None = square). Returns float32 (rows, cols, 3) points and unit
    normals (central differences, one-sided at the edges).
    """
    dy_m = cell_size_m if cell_size_y_m is None else cell_size_y_m
    z = np.asarray(heights, dtype=np.float64)
    z = z - np.min(z)
    rows, cols = z.shape
    x = (np.arange(cols) - (cols - 1) / 2.0) * cell_size_m
    y = ((rows - 1) / 2.0 - np.arange(rows)) * dy_m
    X, Y = np.meshgrid(x, y)
    dz_drow, dz_dcol = np.gradient(z, dy_m, cell_size_m)
    dz_dx = dz_dcol
    dz_dy = -dz_drow
    nrm = np.stack([-dz_dx, -dz_dy, np.ones_like(z)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    pts = np.stack([X, Y, z], axis=-1)
    return pts.astype(_F32), nrm.astype(_F32)
