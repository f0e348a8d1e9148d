"""Images the model makes without a renderer: hillshade, the coverage preview of
spec §4.5, and a top-down reference render of the lit, tree-resolved colour."""

from __future__ import annotations

import numpy as np

from .colour import linear_to_srgb
from .plan import ScenePlan
from .reference import LightingSetup, evaluate, layer_mask, slope_degrees, effective_masks

PREVIEW_RED = np.array([230, 30, 30], np.float32)
PREVIEW_ORANGE = np.array([255, 150, 20], np.float32)


def hillshade(normals: np.ndarray, sun_direction) -> np.ndarray:
    """Lambert shading max(0, N·L) of unit normals (rows, cols, 3) → float32 in [0, 1],
    lifted a little (0.25 + 0.75·shade) so that shadowed slopes keep their shape."""
    d = np.asarray(sun_direction, np.float32)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    shade = np.clip(np.sum(np.asarray(normals, np.float32) * d, axis=-1), 0.0, 1.0)
    return (0.25 + 0.75 * shade).astype(np.float32)


def effective_mask_of(plan: ScenePlan, layer_index: int, points, normals) -> np.ndarray:
    """The effective mask (own × ancestors) of one plan layer, float32 (rows, cols).

    Only that layer's ancestors are evaluated (what a live preview needs).
    """
    p = np.asarray(points, np.float32)
    heights = p[..., 2]
    slopes = slope_degrees(normals)
    chain = []
    i = layer_index
    while i >= 0:
        chain.append(plan.layers[i])
        i = plan.layers[i].parent
    eff = np.ones(heights.shape, np.float32)
    for lp in chain:
        if lp.mask_terms:
            eff = (eff * layer_mask(lp, p, heights, slopes)).astype(np.float32)
    return eff


def coverage_overlay(shade: np.ndarray, eff: np.ndarray, opacity: float = 0.65) -> np.ndarray:
    """Spec §4.5: grey hillshade, red where eff == 1, orange where 0 < eff < 1 → uint8 RGB."""
    grey = np.repeat((np.asarray(shade, np.float32) * 255.0)[..., None], 3, axis=-1)
    full = eff >= 1.0
    band = (eff > 0.0) & ~full
    out = grey.copy()
    out[full] = (1 - opacity) * grey[full] + opacity * PREVIEW_RED
    out[band] = (1 - opacity) * grey[band] + opacity * PREVIEW_ORANGE
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def coverage_preview(plan: ScenePlan, layer_index: int, points, normals, sun_direction) -> np.ndarray:
    """The selected layer's coverage on the shaded terrain, uint8 (rows, cols, 3)."""
    eff = effective_mask_of(plan, layer_index, points, normals)
    return coverage_overlay(hillshade(normals, sun_direction), eff)


def reference_render(plan: ScenePlan, points, normals, light: LightingSetup,
                     shadow_floor: float = 0.0) -> np.ndarray:
    """Top-down image of the lit, tree-resolved colour (sRGB uint8 (rows, cols, 3)).

    Local illumination only (no cast shadows), like the thesis's RSL shaders.
    """
    result = evaluate(plan, points, normals, light)
    rgb = linear_to_srgb(np.maximum(result.lit, shadow_floor))
    return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)


__all__ = ["hillshade", "effective_mask_of", "coverage_overlay", "coverage_preview",
           "reference_render", "effective_masks"]
