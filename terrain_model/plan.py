"""The compiled form of a layer tree: every constant the back ends need.

The numpy reference, the Cycles node builder and the RSL exporter all read a
:class:`ScenePlan` rather than the raw :class:`~.layers.Layer` tree, so the three
agree on every float32 constant, every octave and every switched-off feature.

Simulate only what is needed: a turbulence that is identically zero, a bump
that cannot move the normal, a switched-off limit or crossover noise without
limits is simply absent (``None`` / not listed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .colour import srgb_to_linear
from .errors import FieldError
from .layers import FIELD_QUANTITIES, Layer, NoiseParams, iter_preorder
from .noise import hash3_u32

_F32 = np.float32

#: Offset slots of a layer's five turbulences (spec §4.1: distinct offsets o1..o3).
SLOT_COLOUR_1, SLOT_COLOUR_2, SLOT_COLOUR_3, SLOT_BUMP, SLOT_CROSSOVER = range(5)
#: Offsets lie in [-OFFSET_RANGE_M/2, OFFSET_RANGE_M/2) metres on each axis.
OFFSET_RANGE_M = 1000.0
#: An octave whose noise input |P + o|·f_i would exceed this is dropped: beyond it
#: float32 keeps fewer than 7 bits below the lattice cell (noise turns to steps).
MAX_NOISE_INPUT = float(2 ** 17)


def layer_noise_offset(seed: int, slot: int) -> np.ndarray:
    """Fixed offset vector o (metres, float32 (3,)) for a layer's turbulence.

    o_k = (hash3(seed, slot, k) / 2³²) · 1000 − 500 for k = x, y, z, with the
    lookup3 hash of ``noise.hash3_u32``. Distinct slots give the three colour
    turbulences, the bump and the crossover noise distinct, repeatable patterns.
    """
    h = hash3_u32(np.full(3, seed), np.full(3, slot), np.arange(3))
    unit = h.astype(np.float64) / 4294967296.0
    return (unit * OFFSET_RANGE_M - OFFSET_RANGE_M / 2).astype(_F32)


@dataclass(frozen=True)
class TurbulencePlan:
    """T(P) = Σ_i amplitudes[i] · |snoise3((P + offset) · frequencies[i])|.

    ``frequencies``/``amplitudes`` are float32 (n,), n ≥ 1; ``offset`` float32 (3,).
    ``frequency``, ``amplitude``, ``persistence`` are the float32 inputs that
    reproduce the table (f_0, a_0, p).
    ``warnings`` lists octaves that were dropped and why.
    """

    frequencies: np.ndarray
    amplitudes: np.ndarray
    offset: np.ndarray
    persistence: np.float32 = _F32(0.5)
    warnings: tuple = ()
    bias: np.float32 = _F32(0.0)
    """Added to T: the mean of the octaves a quality cap dropped (Σ μ·a_i with μ =
    :data:`MEAN_ABS_NOISE`), so that a cap removes only detail, not brightness; 0 uncapped."""

    @property
    def frequency(self) -> np.float32:
        return self.frequencies[0]

    @property
    def amplitude(self) -> np.float32:
        return self.amplitudes[0]

    @property
    def octaves(self) -> int:
        return int(self.frequencies.shape[0])

    @property
    def upper_bound(self) -> float:
        """Largest value T can take (Σ a_i + bias, as |snoise3| ≤ 1)."""
        return float(np.sum(self.amplitudes, dtype=np.float64)) + float(self.bias)


def octave_table(noise: NoiseParams, frequency_scale: float = 1.0, amplitude_scale: float = 1.0,
                 max_coordinate_m: float = 1.0e4, max_octaves: int | None = None):
    """Per-octave float32 frequencies and amplitudes, and warnings.

    f_0 = f32(f·frequency_scale), a_0 = f32(a·amplitude_scale), then in float32
    f_{i+1} = f_i / p and a_{i+1} = a_i · p (spec §3.1) — the very operations the
    Cycles Turbulence group performs with Math nodes, so both agree bit for bit.
    Octaves are dropped (with a warning) when a_i rounds to 0, f_i is not finite,
    or max_coordinate_m · f_i exceeds :data:`MAX_NOISE_INPUT`; ``max_octaves``
    caps the count (quality settings).
    """
    f = _F32(float(noise.frequency) * float(frequency_scale))
    a = _F32(float(noise.amplitude) * float(amplitude_scale))
    p = _F32(noise.persistence)
    n = int(noise.octaves) if max_octaves is None else min(int(noise.octaves), int(max_octaves))
    freqs, amps, warnings = [], [], []
    if a == 0.0 or n <= 0:
        return np.zeros(0, _F32), np.zeros(0, _F32), ()
    with np.errstate(over="ignore", under="ignore"):
        for i in range(n):
            if not np.isfinite(f) or max_coordinate_m * float(f) > MAX_NOISE_INPUT:
                warnings.append(
                    f"octaves {i}..{n - 1} dropped: frequency {float(f):.3g}/m is finer than "
                    f"float32 resolves over ±{max_coordinate_m:.3g} m")
                break
            if a == 0.0:
                warnings.append(f"octaves {i}..{n - 1} dropped: amplitude underflows to 0")
                break
            freqs.append(f)
            amps.append(a)
            f = _F32(f / p)
            a = _F32(a * p)
    return np.array(freqs, _F32), np.array(amps, _F32), tuple(warnings)


#: E|snoise3| of ``noise.snoise3`` (= Cycles' signed Perlin noise), measured over 6·10⁶
#: random points: 0.2163 (± 0.0001 between samples of 2·10⁶; standard deviation 0.153).
MEAN_ABS_NOISE = 0.2163


def plan_turbulence(noise: NoiseParams, offset, frequency_scale=1.0, amplitude_scale=1.0,
                    max_coordinate_m=1.0e4, max_octaves=None,
                    warnings: list | None = None, keep_mean: bool = True
                    ) -> TurbulencePlan | None:
    """A :class:`TurbulencePlan`, or None when T is identically 0.

    ``max_octaves`` (a quality cap, ≥ 1) keeps the first octaves; with ``keep_mean``
    the dropped ones are replaced by their mean (:attr:`TurbulencePlan.bias`), so the
    cap removes only detail. Dropped-octave warnings are also appended to ``warnings``
    when given (they matter most when every octave was dropped and no plan is returned).
    """
    f, a, w = octave_table(noise, frequency_scale, amplitude_scale, max_coordinate_m)
    bias = _F32(0.0)
    if max_octaves is not None:
        k = max(1, int(max_octaves))
        if keep_mean and f.shape[0] > k:
            bias = _F32(MEAN_ABS_NOISE * float(np.sum(a[k:], dtype=np.float64)))
        if k <= f.shape[0]:
            w = ()                 # what float32 could not resolve lies beyond the cap anyway
        f, a = f[:k], a[:k]
    if warnings is not None:
        warnings.extend(w)
    if f.shape[0] == 0:
        return None
    return TurbulencePlan(f, a, np.asarray(offset, _F32), _F32(noise.persistence), w, bias)


@dataclass(frozen=True)
class MaskTerm:
    """One limit: ``smoothstep(lower + s·rn, upper + s·rn, x)`` if rising, else 1 − that.

    ``quantity`` is "height" (metres above the lowest point), "slope" (degrees), one of
    ``layers.FIELD_QUANTITIES`` (the field's value at the point, ``terrain_fields``) or
    "aspect": x is then the angle in degrees (0..180) between the compass direction the
    slope faces and ``centre_deg`` (180 on flat ground, which faces nowhere).
    ``lower``/``upper`` are float32; ``lower == upper`` means a hard step
    (x ≥ lower + s·rn), never a division by zero. ``noise_scale`` s is 1 for height and
    slope (the thesis: rn in the limit's own unit) and the crossover width for the
    analysis limits (rn ≈ 1 moves their edges by about one crossover).
    """

    kind: str       # min_height | max_height | min_slope | max_slope | min_<field> | … | aspect
    quantity: str   # height | slope | <field> | aspect
    lower: np.float32
    upper: np.float32
    rising: bool
    noise_scale: np.float32 = _F32(1.0)
    centre_deg: float | None = None

    @property
    def hard(self) -> bool:
        return bool(self.upper <= self.lower)

    @property
    def centre_sin_cos(self) -> tuple:
        """float32 (sin, cos) of ``centre_deg`` (aspect terms)."""
        c = np.radians(float(self.centre_deg or 0.0))
        return _F32(np.sin(c)), _F32(np.cos(c))


@dataclass(frozen=True)
class BumpPlan:
    turbulence: TurbulencePlan
    distance_m: np.float32
    """The displacement scale (Bump node Distance), metres."""


@dataclass(frozen=True)
class LayerPlan:
    """Everything the back ends need for one layer, in pre-order position ``index``."""

    index: int
    name: str
    depth: int
    parent: int
    """Pre-order index of the parent layer's plan, −1 for the root."""
    colours_linear: np.ndarray
    """float32 (4, 3), scene-linear RGB (from the sRGB colours)."""
    colour_turbulence: tuple
    """(t1, t2, t3): TurbulencePlan or None each; None means a mix factor of 0."""
    bump: BumpPlan | None
    mask_terms: tuple
    crossover: TurbulencePlan | None
    ka: np.float32
    kd: np.float32
    enabled: bool = True
    warnings: tuple = ()
    """Octaves dropped from this layer's turbulences, and why."""

    @property
    def is_root(self) -> bool:
        return self.parent < 0

    @property
    def constant_colour(self) -> bool:
        return all(t is None for t in self.colour_turbulence)


def _octave_signature(lp) -> tuple:
    return (tuple(None if t is None else (t.octaves, float(t.bias)) for t in lp.colour_turbulence),
            None if lp.bump is None else lp.bump.turbulence.octaves)


@dataclass(frozen=True)
class SplitLevel:
    """One step of the near/far octave split: beyond :attr:`start_m` (blended in up to
    :attr:`end_m`) the layers :attr:`layers`, with the octaves finer than a pixel at
    :attr:`start_m` (:attr:`footprint_m`) dropped, their means kept."""

    start_m: float
    end_m: float
    layers: tuple
    """LayerPlans, index for index the plan's; masks and fields as the plan's."""
    footprint_m: float


@dataclass(frozen=True)
class OctaveSplit:
    """The near/far octave split (``image.octaves = "near_far"``): the plan's own layers near
    the camera, then each of :attr:`levels` (nearest first, bands apart) beyond its start
    distance, blended by camera distance over its band (smoothstep)."""

    levels: tuple
    """SplitLevel, nearest first; each band ends before the next starts."""
    predicted_ratio: float
    """Predicted shading cost against the plan's layers everywhere (the cost model of
    ``quality.octave_split``: noise evaluations per shading point)."""

    @property
    def start_m(self) -> float:
        """Camera distance (m) where the first far level starts to blend in."""
        return self.levels[0].start_m

    @property
    def end_m(self) -> float:
        """Camera distance (m) where the first level's band ends."""
        return self.levels[0].end_m

    @property
    def layers(self) -> tuple:
        """The farthest level's layers (the fewest octaves)."""
        return self.levels[-1].layers

    @property
    def far_footprint_m(self) -> float:
        """The pixel footprint (m) the farthest level is capped at."""
        return self.levels[-1].footprint_m

    def differs(self, index: int, near: "LayerPlan") -> bool:
        """Whether layer ``index``'s octaves change anywhere beyond ``near`` (its near plan)."""
        return len(self.stages(index, near)) > 1

    def stages(self, index: int, near: "LayerPlan") -> list:
        """Layer ``index``'s distinct octave stages from near to far: [(level number or 0 for
        near, LayerPlan)], a level kept only where its octaves differ from the stage before."""
        out = [(0, near)]
        for k, lv in enumerate(self.levels, start=1):
            lp = lv.layers[index]
            if _octave_signature(lp) != _octave_signature(out[-1][1]):
                out.append((k, lp))
        return out


@dataclass(frozen=True)
class ScenePlan:
    """The enabled layers in evaluation order (pre-order), and the terrain facts used."""

    layers: tuple
    height_range_m: float
    max_coordinate_m: float
    warnings: tuple = ()
    water_level_m: float = 0.0
    """Metres above the lowest point that ``"above_water"`` heights are measured from."""
    field_grid: object = None
    """The sample grid the analysis fields are looked up on (``terrain_fields.FieldGrid``),
    set by ``terrain.plan_for`` when :attr:`fields` is not empty."""
    far: OctaveSplit | None = None
    """The near/far octave split, set by ``terrain.plan_for`` for ``image.octaves =
    "near_far"`` where it is predicted to pay (Cycles; the RSL export and the numpy
    reference evaluate :attr:`layers` everywhere)."""
    surface_grid: object = None
    """Where the control points of the terrain's B-spline surface sit (``bspline.control_grid``),
    set by ``terrain.plan_for`` when a layer reads the smooth normal (:attr:`reads_normal`):
    Cycles then takes slope and aspect from that surface's normal (its control points as a
    texture, *Cubic*), not from the tessellated mesh's. Aqsis renders the surface itself."""

    @property
    def fields(self) -> tuple:
        """The analysis fields some layer's limits read, in ``FIELD_QUANTITIES`` order."""
        used = {t.quantity for lp in self.layers for t in lp.mask_terms}
        return tuple(q for q in FIELD_QUANTITIES if q in used)

    @property
    def uses_aspect(self) -> bool:
        return any(t.quantity == "aspect" for lp in self.layers for t in lp.mask_terms)

    @property
    def reads_normal(self) -> bool:
        """Some layer has a slope or aspect limit (they read the smooth normal)."""
        return any(t.quantity in ("slope", "aspect") for lp in self.layers for t in lp.mask_terms)


def _hardened(lower: float, upper: float, noise_bound: float):
    """float32 band edges; a band too thin for float32 at its magnitude becomes a hard step.

    Both back ends add the crossover noise (≤ noise_bound) to both edges; if
    float32 could round ``upper + rn`` onto ``lower + rn`` the band is made an
    explicit hard step so that the reference and Cycles agree.
    """
    lo = _F32(lower)
    hi = _F32(upper)
    magnitude = max(abs(float(lo)), abs(float(hi))) + noise_bound
    if float(hi) - float(lo) <= 8.0 * float(np.spacing(_F32(magnitude))):
        hi = lo
    return lo, hi


def height_to_metres(value: float, unit: str, height_range_m: float,
                     water_level_m: float = 0.0) -> float:
    """A height limit in ``unit`` → metres above the terrain's lowest point.

    "metres": as is; "ratio": × the height range; "above_water": + the water
    level (metres above the lowest point). Crossover widths are not shifted:
    use ``value × height_range_m`` for ratio, ``value`` otherwise.
    """
    if unit == "ratio":
        return float(value) * float(height_range_m)
    if unit == "above_water":
        return float(value) + float(water_level_m)
    return float(value)


def _mask_terms(layer: Layer, height_range_m: float, noise_bound: float,
                water_level_m: float = 0.0):
    c = layer.conditions
    scale = float(height_range_m) if c.height_unit == "ratio" else 1.0
    # "above_water": metres above the water level — the band edges just shift by it
    shift = float(water_level_m) if c.height_unit == "above_water" else 0.0
    ch = c.crossover_height * scale
    cs = c.crossover_slope
    terms = []
    if c.use_min_height:
        v = c.min_height * scale + shift
        lo, hi = _hardened(v, v + ch, noise_bound)
        terms.append(MaskTerm("min_height", "height", lo, hi, True))
    if c.use_max_height:
        v = c.max_height * scale + shift
        lo, hi = _hardened(v - ch, v, noise_bound)
        terms.append(MaskTerm("max_height", "height", lo, hi, False))
    if c.use_min_slope:
        lo, hi = _hardened(c.min_slope, c.min_slope + cs, noise_bound)
        terms.append(MaskTerm("min_slope", "slope", lo, hi, True))
    if c.use_max_slope:
        lo, hi = _hardened(c.max_slope - cs, c.max_slope, noise_bound)
        terms.append(MaskTerm("max_slope", "slope", lo, hi, False))
    for q in FIELD_QUANTITIES:
        cross = float(getattr(c, f"crossover_{q}"))
        scale = _F32(cross)
        bound = noise_bound * cross
        if getattr(c, f"use_min_{q}"):
            v = float(getattr(c, f"min_{q}"))
            lo, hi = _hardened(v, v + cross, bound)
            terms.append(MaskTerm(f"min_{q}", q, lo, hi, True, scale))
        if getattr(c, f"use_max_{q}"):
            v = float(getattr(c, f"max_{q}"))
            lo, hi = _hardened(v - cross, v, bound)
            terms.append(MaskTerm(f"max_{q}", q, lo, hi, False, scale))
    if c.use_aspect:
        width = (float(c.max_aspect) - float(c.min_aspect)) % 360.0
        if width == 0.0:
            width = 360.0          # the whole circle (every sloping point)
        half = width / 2.0
        cross = min(float(c.crossover_aspect), half)
        centre = (float(c.min_aspect) + half) % 360.0
        lo, hi = _hardened(half - cross, half, noise_bound * cross)
        terms.append(MaskTerm("aspect", "aspect", lo, hi, False, _F32(cross), centre))
    return tuple(terms)


def plan_layer(layer: Layer, index: int, depth: int, parent: int, height_range_m: float,
               max_coordinate_m: float, max_colour_octaves=None, max_bump_octaves=None,
               is_root: bool = False, water_level_m: float = 0.0) -> LayerPlan:
    """Compile one layer (see :func:`plan_scene`). The bump's dropped octaves need no mean:
    a constant does not move the bumped normal."""
    colours = srgb_to_linear(np.asarray(layer.colours, dtype=np.float64)).astype(_F32)
    seed = int(layer.noise_seed)
    coord = max_coordinate_m + OFFSET_RANGE_M / 2
    warnings: list = []

    def colour_t(slot):
        return plan_turbulence(layer.colour_noise, layer_noise_offset(seed, slot),
                               max_coordinate_m=coord, max_octaves=max_colour_octaves,
                               warnings=warnings)

    c1, c2, c3, c4 = (tuple(float(v) for v in c) for c in colours)
    t1 = colour_t(SLOT_COLOUR_1) if c1 != c2 else None
    t2 = colour_t(SLOT_COLOUR_2) if c3 != c4 else None
    t3 = colour_t(SLOT_COLOUR_3) if not (c1 == c2 == c3 == c4) else None

    bump = None
    b = layer.bump
    if b.enabled and b.size_m > 0:
        bt = plan_turbulence(b.noise, layer_noise_offset(seed, SLOT_BUMP),
                             frequency_scale=b.mimic, amplitude_scale=b.bumpiness,
                             max_coordinate_m=coord, max_octaves=max_bump_octaves,
                             warnings=warnings, keep_mean=False)
        if bt is not None:
            bump = BumpPlan(bt, _F32(b.size_m))

    terms = ()
    crossover = None
    if not is_root and layer.conditions.any_limit():
        if layer.conditions.use_crossover_noise:
            crossover = plan_turbulence(layer.conditions.crossover_noise,
                                        layer_noise_offset(seed, SLOT_CROSSOVER),
                                        max_coordinate_m=coord, warnings=warnings)
        bound = crossover.upper_bound if crossover is not None else 0.0
        terms = _mask_terms(layer, height_range_m, bound, water_level_m)

    return LayerPlan(index=index, name=layer.name, depth=depth, parent=parent,
                     colours_linear=colours, colour_turbulence=(t1, t2, t3), bump=bump,
                     mask_terms=terms, crossover=crossover, ka=_F32(layer.ka), kd=_F32(layer.kd),
                     enabled=True, warnings=tuple(dict.fromkeys(warnings)))


def _lower_cap(a, b):
    if a is None:
        return b
    return a if b is None else min(int(a), int(b))


def plan_scene(root: Layer, height_range_m: float, max_coordinate_m: float = 1.0e4,
               max_colour_octaves=None, max_bump_octaves=None,
               water_level_m: float = 0.0, octave_caps=None) -> ScenePlan:
    """Compile the enabled layers of a tree, in pre-order (spec §4.4).

    Quality caps: ``max_colour_octaves``/``max_bump_octaves`` for every layer, and
    ``octave_caps(layer) -> (colour cap, bump cap)`` (None = no cap) per layer; the
    lower of the two holds. A capped colour turbulence keeps the mean of what it drops.

    A disabled layer is left out together with its whole subtree.
    ``height_range_m`` converts ratio conditions to metres (0 for a flat map:
    ratio limits then sit at 0 m and become hard steps). ``max_coordinate_m``
    bounds |P| over the terrain (for the octave cap). ``water_level_m`` (metres
    above the lowest point) shifts the edges of ``"above_water"`` height limits.
    Raises :class:`~.errors.FieldError` (``layers[0].enabled``) when nothing is enabled.
    """
    plans = []
    warnings = []
    index_map = {}
    skipped = set()
    for entry in iter_preorder(root):
        if entry.parent in skipped or not entry.layer.enabled:
            skipped.add(entry.index)
            continue
        parent = index_map.get(entry.parent, -1)
        colour_cap, bump_cap = max_colour_octaves, max_bump_octaves
        if octave_caps is not None:
            own = octave_caps(entry.layer)
            colour_cap, bump_cap = (_lower_cap(colour_cap, own[0]), _lower_cap(bump_cap, own[1]))
        lp = plan_layer(entry.layer, len(plans), entry.depth, parent, height_range_m,
                        max_coordinate_m, colour_cap, bump_cap,
                        is_root=entry.index == 0, water_level_m=water_level_m)
        index_map[entry.index] = lp.index
        plans.append(lp)
        warnings.extend(f"layer {lp.name!r}: {w}" for w in lp.warnings)
    if not plans:
        raise FieldError("layers[0].enabled", "the base layer cannot be disabled")
    return ScenePlan(tuple(plans), float(height_range_m), float(max_coordinate_m),
                     tuple(dict.fromkeys(warnings)), float(water_level_m))
