"""Images the model makes without a renderer: hillshade, the coverage preview of
spec §4.5, and a top-down reference render of the lit, tree-resolved colour."""

from __future__ import annotations

import numpy as np

from .colour import linear_to_srgb
from .plan import ScenePlan
from .reference import (LightingSetup, effective_masks, evaluate, mask_term, slope_degrees,
                        term_noise, term_values, turbulence)

PREVIEW_RED = np.array([230, 30, 30], np.float32)
PREVIEW_ORANGE = np.array([255, 150, 20], np.float32)


def hillshade(normals: np.ndarray, sun_direction) -> np.ndarray:
    """Lambert shading max(0, N·L) of unit normals (rows, cols, 3) → float32 in [0, 1],
    lifted a little (0.25 + 0.75·shade) so that shadowed slopes keep their shape."""
    d = np.asarray(sun_direction, np.float32)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    shade = np.clip(np.sum(np.asarray(normals, np.float32) * d, axis=-1), 0.0, 1.0)
    return (0.25 + 0.75 * shade).astype(np.float32)


def _turbulence_key(tp) -> tuple:
    return (tp.frequencies.tobytes(), tp.amplitudes.tobytes(), tp.offset.tobytes())


class CoverageCache:
    """Terrain quantities and crossover-noise values kept between preview updates.

    A condition change (a limit, a crossover width) only re-runs the smoothsteps;
    the crossover turbulence, which depends on the noise parameters alone, is
    evaluated once per parameter set. ``points``/``normals``: float32 (..., 3).
    """

    def __init__(self, points, normals, max_entries: int = 16, fields=None):
        self.points = np.asarray(points, np.float32)
        self.normals = np.asarray(normals, np.float32)
        self.heights = self.points[..., 2]
        self.slopes = slope_degrees(self.normals)
        self.fields = fields
        """``{name: values at the points}`` for analysis limits (``terrain_fields``)."""
        self._noise: dict = {}
        self.max_entries = max_entries

    def crossover_noise(self, tp):
        if tp is None:
            return None
        key = _turbulence_key(tp)
        value = self._noise.get(key)
        if value is None:
            if len(self._noise) >= self.max_entries:
                self._noise.pop(next(iter(self._noise)))
            value = turbulence(self.points, tp)
            self._noise[key] = value
        return value

    def layer_mask(self, lp) -> np.ndarray:
        if not lp.mask_terms:
            return np.ones(self.heights.shape, np.float32)
        rn = self.crossover_noise(lp.crossover)
        m = None
        for term in lp.mask_terms:
            x = term_values(term, self.heights, self.slopes, self.normals, self.fields)
            f = mask_term(term, x, term_noise(term, rn))
            m = f if m is None else (m * f).astype(np.float32)
        return m

    def effective_mask(self, plan: ScenePlan, layer_index: int) -> np.ndarray:
        """Own mask × every ancestor's, float32 (...)."""
        eff = np.ones(self.heights.shape, np.float32)
        i = layer_index
        while i >= 0:
            lp = plan.layers[i]
            if lp.mask_terms:
                eff = (eff * self.layer_mask(lp)).astype(np.float32)
            i = lp.parent
        return eff


def effective_mask_of(plan: ScenePlan, layer_index: int, points, normals,
                      fields=None) -> np.ndarray:
    """The effective mask (own × ancestors) of one plan layer, float32 (rows, cols).

    Only that layer's ancestors are evaluated (what a live preview needs).
    """
    return CoverageCache(points, normals, fields=fields).effective_mask(plan, layer_index)


def coverage_overlay(shade: np.ndarray, eff: np.ndarray, opacity: float = 0.65) -> np.ndarray:
    """Spec §4.5: grey hillshade, red where eff == 1, orange where 0 < eff < 1 → uint8 RGB."""
    grey = np.repeat((np.asarray(shade, np.float32) * 255.0)[..., None], 3, axis=-1)
    full = eff >= 1.0
    band = (eff > 0.0) & ~full
    out = grey.copy()
    out[full] = (1 - opacity) * grey[full] + opacity * PREVIEW_RED
    out[band] = (1 - opacity) * grey[band] + opacity * PREVIEW_ORANGE
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def coverage_preview(plan: ScenePlan, layer_index: int, points, normals, sun_direction,
                     fields=None) -> np.ndarray:
    """The selected layer's coverage on the shaded terrain, uint8 (rows, cols, 3)."""
    eff = effective_mask_of(plan, layer_index, points, normals, fields)
    return coverage_overlay(hillshade(normals, sun_direction), eff)


def reference_render(plan: ScenePlan, points, normals, light: LightingSetup,
                     shadow_floor: float = 0.0, fields=None) -> np.ndarray:
    """Top-down image of the lit, tree-resolved colour (sRGB uint8 (rows, cols, 3)).

    Local illumination only (no cast shadows), like the thesis's RSL shaders.
    """
    result = evaluate(plan, points, normals, light, only_visible=True, fields=fields)
    rgb = linear_to_srgb(np.maximum(result.lit, shadow_floor))
    return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)


__all__ = ["hillshade", "CoverageCache", "effective_mask_of", "coverage_overlay", "coverage_preview",
           "reference_render", "effective_masks"]
