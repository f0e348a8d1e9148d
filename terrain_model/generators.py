"""Terragen Classic's terrain generators, in vectorised numpy (no bpy).

Five kinds (``../shared/specs/rtc-model.md`` §2), all built on the
Cycles-exact signed Perlin noise of :mod:`.noise` (§3), and a shaped one:

``subdivide_displace``
    Diamond-square midpoint displacement on a (2^k+1)² grid that covers the
    map, cropped to the requested size.
``perlin``
    fBm: Σ aᵢ·n(P·fᵢ + oᵢ).
``ridged_perlin``
    Σ aᵢ·(1 − |n|)^sharpness: sharp crests, rounded valleys.
``multi_perlin``
    Musgrave's multiplicative multifractal: Π (offset + aᵢ·n).
``ridged_multi_perlin``
    Musgrave's ridged multifractal ("Texturing & Modeling"):
    signal = (offset − |n|)², weight = clamp(signal_prev·gain, 0, 1).
``stratovolcano`` (not Terragen's)
    One concave cone in the middle of the map, (1 − ρ)^concavity, ρ the
    distance from the centre over the cone radius (so the flanks steepen
    towards the top), a bowl-shaped summit crater, radial gullies
    (cos(k·θ) sharpened, meandering and of varying depth through noise) and
    fBm on the flanks; see :func:`_stratovolcano`.

with aᵢ = roughnessⁱ, fᵢ = lacunarityⁱ / feature_size_m, n the signed noise
``snoise3`` in ≈[−1, 1].

Conventions
-----------
- Output: a :class:`~.heightmap.Heightmap`, float32 heights of shape
  (height, width) = (rows, cols), row 0 = north, rescaled so that the lowest
  sample is 0 m and the highest exactly ``relief_m`` (a constant raw field,
  or ``relief_m == 0``, gives zeros).
- World position of a sample: x = col·cell_size_m (east), y = row·cell_size_m
  (south). The noise kinds sample the noise there, so the same seed and
  feature size give the same raw field on the overlapping area of maps of
  different sizes (the final rescale to 0..relief_m is per map, so the
  overlap agrees up to that affine map). Diamond-square depends on the grid
  size by construction and does not have this property.
- Seeds: each octave i has its own domain offset (oₓ, o_y, o_z) =
  hash3_u32(seed, i, axis) / 2³² · 5000, in [0, 5000) of noise space; z is
  that constant. Diamond-square displaces the grid point (r, c) by a
  uniform value from hash3_u32(r, c, seed). No floating-point library
  functions whose last bits vary by CPU (pow, exp, log) are used: the
  output is bit-identical on every platform.
- Octaves whose wavelength would be below 2 cells (the Nyquist limit of the
  grid) are left out — they would only add aliasing noise; the first octave
  is always kept. The Heightmap's ``notes`` say when that happens.
- Noise coordinates stay below 9·10⁴ in magnitude (Cycles' precision wrap
  starts at 10⁵); a feature size too small for the map is rejected.

Performance: the noise is evaluated on the separable grid directly — lattice
hashes are computed once per lattice point, not eight times per sample — and
is bit-for-bit equal to ``snoise3`` at the same points (tested): 2–3× faster
than calling ``snoise3`` on the points. A 1025² map with 6 octaves takes
about 1 s per noise kind on a 2-core box, diamond-square about 0.1 s
(``benchmarks/bench_generators.py``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import RTCError
from .heightmap import Heightmap
from .noise import SNOISE3_SCALE, fade, hash3_u32, lerp, snoise3, wrap_coordinate

__all__ = [
    "KINDS",
    "GENERATOR_PARAMS",
    "GeneratorError",
    "generate",
    "generate_from_spec",
    "param_defaults",
]

KINDS = ("subdivide_displace", "perlin", "ridged_perlin", "multi_perlin", "ridged_multi_perlin",
         "stratovolcano")

#: Allowed map sizes (samples per side), as in ``scene.validate``.
MIN_SIZE = 2
MAX_SIZE = 16385
MAX_SEED = 2**31 - 1

#: Seed offsets lie in [0, SEED_OFFSET_RANGE) noise units.
SEED_OFFSET_RANGE = 5000.0
#: Largest |noise coordinate| allowed (Cycles' wrap starts at 1e5).
MAX_NOISE_COORD = 90000.0
#: Samples per chunk of rows evaluated at once (bounds memory on big maps).
_CHUNK_SAMPLES = 1 << 21

_F32 = np.float32
_U32 = np.uint32


class GeneratorError(RTCError, ValueError):
    """A generator argument is invalid. A ``ValueError`` and an ``RTCError``.

    The message names the argument (``generators.<kind>.<name>``), the value
    and the allowed range or names.
    """


# --------------------------------------------------------------------------
# Parameter tables (the UI builds its fields from these)
# --------------------------------------------------------------------------

_FEATURE = (0.0, 0.0, 1.0e6,
            "Wavelength of the first (coarsest) octave, metres; 0 = auto: "
            "0.25 × map width (width·cell size)")
_OCTAVES = (6, 1, 16,
            "Number of noise octaves (integer); octaves finer than 2 cells are "
            "left out")
_ROUGHNESS = (0.5, 0.0, 1.0,
              "Amplitude gain from one octave to the next (unitless; 0.5 halves it)")
_LACUNARITY = (2.0, 1.0, 8.0,
               "Frequency gain from one octave to the next (unitless; 2 doubles it)")

GENERATOR_PARAMS: dict[str, dict[str, tuple]] = {
    "subdivide_displace": {
        "roughness": (0.5, 0.0, 1.0,
                      "Displacement amplitude factor per subdivision level "
                      "(unitless; the inverse of Terragen's smoothness: "
                      "0 = smooth, 1 = rough)"),
    },
    "perlin": {
        "feature_size_m": _FEATURE,
        "octaves": _OCTAVES,
        "roughness": _ROUGHNESS,
        "lacunarity": _LACUNARITY,
    },
    "ridged_perlin": {
        "feature_size_m": _FEATURE,
        "octaves": _OCTAVES,
        "roughness": _ROUGHNESS,
        "lacunarity": _LACUNARITY,
        "sharpness": (2.0, 0.25, 8.0,
                      "Exponent applied to each octave's ridge 1 − |n| "
                      "(unitless; higher = narrower ridges)"),
    },
    "multi_perlin": {
        "feature_size_m": _FEATURE,
        "octaves": _OCTAVES,
        "roughness": _ROUGHNESS,
        "lacunarity": _LACUNARITY,
        "offset": (1.0, 0.0, 2.0,
                   "Added to each octave's noise before the product "
                   "(unitless; lower = more heterogeneous)"),
    },
    "ridged_multi_perlin": {
        "feature_size_m": _FEATURE,
        "octaves": _OCTAVES,
        "roughness": _ROUGHNESS,
        "lacunarity": _LACUNARITY,
        "offset": (1.0, 0.0, 2.0,
                   "Ridge offset: signal = (offset − |n|)² (unitless)"),
        "gain": (2.0, 0.0, 8.0,
                 "Weight of the previous octave's signal on the next: "
                 "weight = clamp(signal·gain, 0, 1) (unitless)"),
    },
    "stratovolcano": {
        "radius_m": (0.0, 0.0, 1.0e6,
                     "Radius of the cone's foot, metres; 0 = auto: 0.45 × the map's "
                     "shorter side"),
        "concavity": (2.2, 1.0, 6.0,
                      "Profile exponent: height ∝ (1 − r/radius)^concavity (1 = a straight "
                      "cone; higher = a broad foot and a steep summit)"),
        "crater_radius": (0.1, 0.0, 0.5,
                          "Radius of the summit crater's rim as a fraction of the cone's "
                          "radius (0 = no crater)"),
        "crater_depth": (0.06, 0.0, 1.0,
                         "Depth of the crater below its rim as a fraction of the cone's "
                         "height"),
        "gullies": (28, 0, 256,
                    "Number of radial gullies around the cone (integer; 0 = none)"),
        "gully_depth": (0.025, 0.0, 0.5,
                        "Deepest cut of a gully (at mid-flank) as a fraction of the cone's "
                        "height"),
        "irregularity": (0.5, 0.0, 1.0,
                         "How much noise bends the gullies, varies their depth and breaks "
                         "the cone's round outline (0 = perfectly regular)"),
        "flank_noise": (0.03, 0.0, 0.5,
                        "Amplitude of the fBm on the cone and the plain around it, a "
                        "fraction of the cone's height"),
        "feature_size_m": (0.0, 0.0, 1.0e6,
                           "Wavelength of the flank noise's first octave, metres; 0 = auto: "
                           "0.3 × the cone's radius (at least 4 cells)"),
        "octaves": (5, 1, 16,
                    "Number of flank-noise octaves (integer); octaves finer than 2 cells "
                    "are left out (with the auto feature size the 5th is about 2 cells)"),
        "roughness": _ROUGHNESS,
        "lacunarity": _LACUNARITY,
    },
}


def param_defaults(kind: str) -> dict:
    """The default value of each parameter of ``kind`` (a new dict)."""
    _check_kind(kind)
    return {name: spec[0] for name, spec in GENERATOR_PARAMS[kind].items()}


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------

def _check_kind(kind):
    if not isinstance(kind, str) or kind not in KINDS:
        raise GeneratorError(
            f"generators.kind: {kind!r} is not a generator kind "
            f"(allowed: {', '.join(KINDS)})")


def _fmt(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


def _check_int(path, value, lo, hi):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise GeneratorError(f"{path}: {value!r} is not an integer (allowed {lo}..{hi})")
    if isinstance(value, numbers.Integral):
        v = int(value)
    else:
        f = float(value)
        if not math.isfinite(f) or f != math.floor(f):
            raise GeneratorError(f"{path}: {value!r} is not an integer (allowed {lo}..{hi})")
        v = int(f)
    if not lo <= v <= hi:
        raise GeneratorError(f"{path}: {v} is outside {lo}..{hi}")
    return v


def _check_float(path, value, lo, hi):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise GeneratorError(f"{path}: {value!r} is not a number (allowed {_fmt(lo)}..{_fmt(hi)})")
    f = float(value)
    if not math.isfinite(f):
        raise GeneratorError(f"{path}: {f} is not a finite number (allowed {_fmt(lo)}..{_fmt(hi)})")
    if not lo <= f <= hi:
        raise GeneratorError(f"{path}: {_fmt(f)} is outside {_fmt(lo)}..{_fmt(hi)}")
    return f


def _resolve_params(kind, params):
    table = GENERATOR_PARAMS[kind]
    unknown = [k for k in params if k not in table]
    if unknown:
        raise GeneratorError(
            f"generators.{kind}: unknown parameter(s) {', '.join(repr(k) for k in unknown)} "
            f"(allowed: {', '.join(table)})")
    out = {}
    for name, (default, lo, hi, _doc) in table.items():
        value = params.get(name, default)
        if name == "feature_size_m" and value is None:
            value = 0.0
        path = f"generators.{kind}.{name}"
        if isinstance(default, int) and not isinstance(default, bool):
            out[name] = _check_int(path, value, lo, hi)
        else:
            out[name] = _check_float(path, value, lo, hi)
    return out


# --------------------------------------------------------------------------
# Noise on a separable grid, bit-identical to snoise3
# --------------------------------------------------------------------------

def _grad_coeffs(h):
    """Gradient (gx, gy, gz) ∈ {−1, 0, 1}³ of Cycles' ``grad`` for hashes ``h``.

    ``grad(h, x, y, z) = u + v`` picks two of ±x, ±y, ±z; it equals
    gx·x + gy·y + gz·z, exactly (up to the sign of a zero result).
    """
    h4 = h & _U32(15)
    zero = np.zeros(h.shape, _F32)
    su = np.where((h4 & _U32(1)) != 0, _F32(-1.0), _F32(1.0)).astype(_F32)
    sv = np.where((h4 & _U32(2)) != 0, _F32(-1.0), _F32(1.0)).astype(_F32)
    u_is_x = h4 < 8
    v_is_y = h4 < 4
    v_is_x = (~v_is_y) & ((h4 == 12) | (h4 == 14))
    v_is_z = ~(v_is_y | v_is_x)
    gx = np.where(u_is_x, su, zero) + np.where(v_is_x, sv, zero)
    gy = np.where(~u_is_x, su, zero) + np.where(v_is_y, sv, zero)
    gz = np.where(v_is_z, sv, zero)
    return gx.astype(_F32), gy.astype(_F32), gz.astype(_F32)


def _snoise3_grid(xs, ys, z) -> np.ndarray:
    """``snoise3`` at the grid points (xs[c], ys[r], z) → (len(ys), len(xs)) float32.

    Equal to ``snoise3(np.stack(np.broadcast_arrays(xs[None, :], ys[:, None], z), -1))``
    (compared with ``np.array_equal``: the same float32 operations in the same
    order, up to the sign of zero results) but each lattice point is hashed
    once instead of eight times a sample.

    ``xs``, ``ys``: 1-D float32, finite; ``z``: a float32 scalar.

    How: Cycles' ``grad(h, x, y, z)`` adds exactly two of ±x, ±y, ±z, so a
    corner's value is gx·fx + gy·fy + gz·fz with two non-zero terms, and the
    sum is exact in any order. With z fixed, gz·fz is a per-lattice-point
    constant; with x depending on the column only, P = gx·fx + gz·fz is a
    per-(lattice row, column) table, and the corner value is P + gy·fy,
    where gy is another such table: per sample that is a row look-up, one
    multiply and one add.
    """
    xs = wrap_coordinate(np.asarray(xs, _F32))
    ys = wrap_coordinate(np.asarray(ys, _F32))
    zf = wrap_coordinate(np.asarray(z, _F32))
    fx0, fy0, fz0 = np.floor(xs), np.floor(ys), np.floor(zf)
    X, Y, Z = fx0.astype(np.int64), fy0.astype(np.int64), int(fz0)
    fx = (xs - fx0).astype(_F32)
    fy = (ys - fy0).astype(_F32)
    fz = _F32(zf - fz0)
    u = fade(fx)[None, :]
    v = fade(fy)[:, None]
    w = fade(fz)
    one = _F32(1.0)
    fxs = (fx, (fx - one).astype(_F32))
    fys = (fy[:, None], (fy - one).astype(_F32)[:, None])
    fzs = (fz, _F32(fz - one))

    x_lo, y_lo = int(X.min()), int(Y.min())
    nx = int(X.max()) - x_lo + 2
    ny = int(Y.max()) - y_lo + 2
    if ny > len(ys) or nx > len(xs):
        # More lattice points than samples (features finer than a cell): the
        # tables would cost more than evaluating point by point.
        pts = np.empty((len(ys), len(xs), 3), dtype=_F32)
        pts[..., 0] = xs[None, :]
        pts[..., 1] = ys[:, None]
        pts[..., 2] = zf
        return snoise3(pts)
    lx = np.arange(x_lo, x_lo + nx, dtype=np.int64)[None, :]
    ly = np.arange(y_lo, y_lo + ny, dtype=np.int64)[:, None]
    xi = X - x_lo
    yi = Y - y_lo

    xl = {}  # x-lerped corners, per (j, k)
    for k in (0, 1):
        gx, gy, gz = _grad_coeffs(hash3_u32(lx, ly, Z + k))   # (ny, nx) each
        cz = (gz * fzs[k]).astype(_F32)
        c = []
        for i in (0, 1):
            cols = xi + i
            # (ny, C) tables: P = gx·fx + gz·fz, Q = gy
            p_tab = (gx[:, cols] * fxs[i][None, :] + cz[:, cols]).astype(_F32)
            q_tab = gy[:, cols]
            c.append((p_tab, q_tab))
        for j in (0, 1):
            rows = yi + j
            c0 = c[0][0][rows] + c[0][1][rows] * fys[j]
            c1 = c[1][0][rows] + c[1][1][rows] * fys[j]
            xl[j, k] = lerp(c0, c1, u)
    y0 = lerp(xl[0, 0], xl[1, 0], v)
    y1 = lerp(xl[0, 1], xl[1, 1], v)
    return (SNOISE3_SCALE * lerp(y0, y1, w).astype(_F32)).astype(_F32)


# --------------------------------------------------------------------------
# The noise kinds
# --------------------------------------------------------------------------

def _octave_offsets(seed: int, octave: int) -> tuple[float, float, float]:
    h = hash3_u32(np.array([seed] * 3), np.array([octave] * 3), np.arange(3))
    o = h.astype(np.float64) * (SEED_OFFSET_RANGE / 4294967296.0)
    return float(o[0]), float(o[1]), float(o[2])


def _plan_octaves(kind, p, cols, rows, cell):
    """Frequencies (1/m) and amplitudes of the octaves used, plus notes."""
    feature = p["feature_size_m"] or 0.25 * cols * cell
    notes = []
    freqs, amps = [], []
    lac_i, amp_i = 1.0, 1.0  # lacunarityⁱ, roughnessⁱ by repeated products (exact IEEE)
    for i in range(p["octaves"]):
        f = lac_i / feature
        if i > 0 and 1.0 / f < 2.0 * cell * (1.0 - 1e-9):
            notes.append(f"octaves {i + 1}..{p['octaves']} of {kind} have wavelengths below "
                         f"2 cells ({2.0 * cell:g} m) and were left out")
            break
        freqs.append(f)
        amps.append(amp_i)
        lac_i *= p["lacunarity"]
        amp_i *= p["roughness"]
    extent = max(cols - 1, rows - 1) * cell
    top = extent * freqs[-1] + SEED_OFFSET_RANGE
    if top > MAX_NOISE_COORD:
        smallest = extent * p["lacunarity"] ** (len(freqs) - 1) / (MAX_NOISE_COORD - SEED_OFFSET_RANGE)
        raise GeneratorError(
            f"generators.{kind}.feature_size_m: {feature:g} m is too small for a "
            f"{cols}x{rows} map of {cell:g} m cells: noise coordinates would reach {top:.3g} "
            f"(limit {MAX_NOISE_COORD:g}); use at least {smallest:.3g} m")
    return feature, freqs, amps, notes


_LN2 = 0.6931471805599453
_SQRT_HALF = 0.7071067811865476


def _pow01(x, s):
    """x**s for float64 x in [0, 1] and s > 0, from + − × ÷ only.

    ``np.power``/``np.exp``/``np.log`` may be dispatched to CPU-specific
    SIMD code (SVML) whose last bits differ between machines; this version is
    bit-reproducible everywhere. Integer part by repeated products (exact for
    integer s), the fraction through 2^(frac·log2 x) with series accurate to
    ~1e-13 relative.
    """
    k = int(math.floor(s))
    frac = s - k
    out = np.ones_like(x)
    base = x.copy()
    while k:  # x**k by binary powering
        if k & 1:
            out *= base
        k >>= 1
        if k:
            base *= base
    if frac == 0.0:
        return out
    pos = x > 0.0
    xs = np.where(pos, x, 1.0)
    m, e = np.frexp(xs)                     # xs = m·2^e, m in [0.5, 1)
    low = m < _SQRT_HALF
    m = np.where(low, m * 2.0, m)           # m in [√½, √2)
    e = np.where(low, e - 1, e).astype(np.float64)
    t = (m - 1.0) / (m + 1.0)               # |t| ≤ 0.1716; ln m = 2·atanh t
    t2 = t * t
    series = np.full_like(t, 1.0 / 19.0)
    for j in range(17, 0, -2):
        series = series * t2 + 1.0 / j
    y = frac * (e + 2.0 * t * series / _LN2)  # frac·log2(x) ≤ 0
    n = np.floor(y)
    g = (y - n) * _LN2                      # in [0, ln 2)
    # 2^(y − n) = e^g = Σ g^j / j!, j = 0..13 (Horner)
    ex = np.full_like(g, 1.0 / math.factorial(13))
    for j in range(12, -1, -1):
        ex = ex * g + 1.0 / math.factorial(j)
    frac_pow = np.ldexp(ex, n.astype(np.int64))
    return np.where(pos, out * frac_pow, 0.0)


def _ridge(n):
    """1 − |n|, clamped at 0 (|snoise3| can exceed 1 by a hair)."""
    return np.maximum(1.0 - np.abs(n), 0.0)


def _noise_field(kind, cols, rows, seed, p, cell):
    """Raw (un-normalised) float32 field of a noise kind, shape (rows, cols)."""
    feature, freqs, amps, notes = _plan_octaves(kind, p, cols, rows, cell)
    offsets = [_octave_offsets(seed, i) for i in range(len(freqs))]
    xw = np.arange(cols, dtype=np.float64) * cell
    yw = np.arange(rows, dtype=np.float64) * cell
    xs = [(xw * f + o[0]).astype(_F32) for f, o in zip(freqs, offsets)]
    zs = [_F32(o[2]) for o in offsets]
    out = np.empty((rows, cols), dtype=_F32)
    step = max(1, _CHUNK_SAMPLES // cols)
    for r0 in range(0, rows, step):
        r1 = min(rows, r0 + step)
        ys = [(yw[r0:r1] * f + o[1]).astype(_F32) for f, o in zip(freqs, offsets)]

        def n(i):
            return _snoise3_grid(xs[i], ys[i], zs[i]).astype(np.float64)

        if kind == "perlin":
            acc = n(0)
            for i in range(1, len(freqs)):
                acc += amps[i] * n(i)
        elif kind == "ridged_perlin":
            s = p["sharpness"]
            acc = _pow01(_ridge(n(0)), s)
            for i in range(1, len(freqs)):
                acc += amps[i] * _pow01(_ridge(n(i)), s)
        elif kind == "multi_perlin":
            off = p["offset"]
            acc = off + n(0)
            for i in range(1, len(freqs)):
                acc *= off + amps[i] * n(i)
        elif kind == "ridged_multi_perlin":
            off, gain = p["offset"], p["gain"]
            signal = (off - np.abs(n(0))) ** 2
            acc = signal.copy()
            for i in range(1, len(freqs)):
                weight = np.clip(signal * gain, 0.0, 1.0)
                signal = (off - np.abs(n(i))) ** 2 * weight
                acc += amps[i] * signal
        else:  # pragma: no cover - guarded by _check_kind
            raise AssertionError(kind)
        out[r0:r1] = acc
    resolved = dict(p, feature_size_m=feature)
    return out, resolved, notes


# --------------------------------------------------------------------------
# Subdivide & displace (diamond-square)
# --------------------------------------------------------------------------

def _uniform_at(rows, cols, seed):
    """Uniform float32 in [−1, 1) keyed by grid position and seed (lookup3 hash)."""
    h = hash3_u32(rows, cols, seed) >> _U32(8)          # 24 random bits
    return (h.astype(_F32) * _F32(2.0 ** -23) - _F32(1.0)).astype(_F32)


def _diamond_square(cols, rows, seed, roughness):
    """Raw float32 diamond-square field, shape (rows, cols).

    Conceptually a grid of (N+1)² points, N = the smallest power of two
    ≥ max(cols, rows) − 1, cropped to the map: the four corners get uniform
    values in [−1, 1); each level sets the centres of its squares (mean of
    the 4 corners) and then the edge midpoints (mean of the 3 or 4
    neighbours inside the grid), each plus a uniform displacement in
    [−a, a); a = 1 at the first level and a ×= roughness per level.

    The displacement of the point at grid (row r, col c) is a hash of
    (r, c, seed), so it does not depend on evaluation order, and each level
    is computed only on the part of the grid that the requested rows and
    columns depend on: a 16385×2 map costs about as much as its samples,
    not the 16385² grid, and any crop of a map equals the smaller map with
    the same N (bit for bit).
    """
    n = 1
    while n < max(cols, rows) - 1:
        n *= 2
    # needed[s] = last row (col) index, in grid units, that must be right
    # after the level that refines spacing s to s/2.
    levels = []
    s = n
    while s > 1:
        levels.append(s)
        s //= 2
    need_r, need_c = {}, {}
    er, ec = rows - 1, cols - 1
    for s in reversed(levels):            # finest first
        need_r[s], need_c[s] = er, ec
        er = min(n, (er // s + 1) * s)
        ec = min(n, (ec // s + 1) * s)
    seed_key = np.int64(seed)
    corner = np.array([0, n], dtype=np.int64)
    g = _uniform_at(corner[:, None], corner[None, :], seed_key)   # spacing n, 2×2
    amp = _F32(1.0)
    r = _F32(roughness)
    quarter, one = _F32(0.25), _F32(1.0)
    for s in levels:
        h = s // 2
        mr, mc = g.shape
        f = np.zeros((2 * mr - 1, 2 * mc - 1), dtype=_F32)
        f[::2, ::2] = g
        rr = np.arange(2 * mr - 1, dtype=np.int64) * h    # grid row of each f row
        cc = np.arange(2 * mc - 1, dtype=np.int64) * h
        # Diamond step: square centres.
        f[1::2, 1::2] = ((f[:-2:2, :-2:2] + f[:-2:2, 2::2] + f[2::2, :-2:2] + f[2::2, 2::2])
                         * quarter + amp * _uniform_at(rr[1::2, None], cc[None, 1::2], seed_key))
        centres = f[1::2, 1::2]
        # Square step (a): even rows, odd columns — left, right, centres above/below.
        tot = f[0::2, :-2:2] + f[0::2, 2::2]
        cnt = np.full(tot.shape, 2.0, dtype=_F32)
        tot[1:] += centres
        cnt[1:] += one
        tot[:-1] += centres
        cnt[:-1] += one
        f[0::2, 1::2] = tot / cnt + amp * _uniform_at(rr[0::2, None], cc[None, 1::2], seed_key)
        # Square step (b): odd rows, even columns — up, down, centres left/right.
        tot = f[:-2:2, 0::2] + f[2::2, 0::2]
        cnt = np.full(tot.shape, 2.0, dtype=_F32)
        tot[:, 1:] += centres
        cnt[:, 1:] += one
        tot[:, :-1] += centres
        cnt[:, :-1] += one
        f[1::2, 0::2] = tot / cnt + amp * _uniform_at(rr[1::2, None], cc[None, 0::2], seed_key)
        # Keep only what the requested map depends on (region edges that are
        # not the grid's edge were averaged over too few neighbours: cut off).
        g = f[:need_r[s] // h + 1, :need_c[s] // h + 1]
        amp = _F32(amp * r)
    return np.ascontiguousarray(g[:rows, :cols])


# --------------------------------------------------------------------------
# Stratovolcano
# --------------------------------------------------------------------------

#: Seed-offset indices of the stratovolcano's helper noises (the fBm uses 0, 1, ...).
_VOLCANO_MEANDER, _VOLCANO_GULLY_DEPTH, _VOLCANO_OUTLINE = 1000, 1001, 1002
#: Helper-noise wavelengths as fractions of the cone's radius.
_MEANDER_WAVE, _GULLY_DEPTH_WAVE, _OUTLINE_WAVE = 0.35, 0.6, 1.2
#: Largest change of the cone's radius by the outline noise at irregularity 1 (fraction).
_OUTLINE_AMP = 0.15
#: Exponent that sharpens a gully's cos(k·θ) profile into a narrow channel.
_GULLY_SHARPNESS = 3.0
#: Exponent of the crater's bowl: rim − depth·(1 − q^4), q = ρ / crater radius (flat floor).
_CRATER_BOWL = 4


def _aux_noise(seed, index, wavelength, xw, yw):
    """Signed noise (float64, (len(yw), len(xw))) at world positions, one octave."""
    f = 1.0 / wavelength
    ox, oy, oz = _octave_offsets(seed, index)
    return _snoise3_grid((xw * f + ox).astype(_F32), (yw * f + oy).astype(_F32),
                         _F32(oz)).astype(np.float64)


def _unit_power_real(ux, uy, k):
    """Re((ux + i·uy)^k) by binary powering (+ − × only: bit-reproducible)."""
    pr, pim = np.ones_like(ux), np.zeros_like(ux)
    br, bi = ux, uy
    while k:
        if k & 1:
            pr, pim = pr * br - pim * bi, pr * bi + pim * br
        k >>= 1
        if k:
            br, bi = br * br - bi * bi, 2.0 * br * bi
    return pr


def _stratovolcano(cols, rows, seed, p, cell):
    """Raw float32 field of the stratovolcano kind, shape (rows, cols); 1 = the cone's apex.

    With ρ = r / radius (r the distance from the map's centre, the radius
    varied by ±15 %·irregularity by a noise of 1.2 radii so the foot is not a
    circle):

    - cone: (1 − ρ)^concavity for ρ < 1, else 0 (a flat plain); its slope
      concavity·(1 − ρ)^(concavity−1) grows towards the top;
    - crater (ρ < crater_radius = ρc): rim − crater_depth·(1 − (ρ/ρc)⁴), rim
      the cone's height at ρc: a flat floor, steep inner walls, a sharp rim;
    - gullies: minus gully_depth · 4t(1 − t) · ((1 + cos kθ')/2)³ · v, with
      t = (ρ − ρc)/(1 − ρc) clamped to 0..1 (none at the rim and the foot,
      deepest at mid-flank), θ' the azimuth turned by up to
      irregularity·π/k by a noise of 0.35 radii (the gullies meander) and
      v = clamp(1 + irregularity·n, 0, 2) a noise of 0.6 radii (some gullies
      are deeper than others). The azimuth is never computed: cos kθ' is
      Re(e^k), e the unit vector from the centre turned by (1, δ)/|(1, δ)|;
    - flank noise: flank_noise · Σ aᵢ·n(P·fᵢ + oᵢ) / Σ aᵢ (the perlin kind's
      fBm, same octaves, seeds and Nyquist rule).

    Helper-noise wavelengths are at least 4 cells. Everything is + − × ÷
    and √ (and the noise): the field is bit-identical on every platform.
    """
    ex, ey = (cols - 1) * cell, (rows - 1) * cell
    radius = p["radius_m"] or 0.45 * min(ex, ey)
    feature = p["feature_size_m"] or max(0.3 * radius, 4.0 * cell)
    _, freqs, amps, notes = _plan_octaves("stratovolcano", dict(p, feature_size_m=feature),
                                          cols, rows, cell)
    offsets = [_octave_offsets(seed, i) for i in range(len(freqs))]
    amp_sum = math.fsum(amps)

    def wave(fraction):
        return max(fraction * radius, 4.0 * cell)

    conc, irr = p["concavity"], p["irregularity"]
    rc, depth = p["crater_radius"], p["crater_depth"]
    k, g_depth, noise_amp = p["gullies"], p["gully_depth"], p["flank_noise"]
    rim = _pow01(np.array([1.0 - rc]), conc)[0]
    xw = np.arange(cols, dtype=np.float64) * cell
    yw = np.arange(rows, dtype=np.float64) * cell
    dx = (xw - 0.5 * ex)[None, :]
    xs = [(xw * f + o[0]).astype(_F32) for f, o in zip(freqs, offsets)]
    out = np.empty((rows, cols), dtype=_F32)
    step = max(1, _CHUNK_SAMPLES // cols)
    for r0 in range(0, rows, step):
        r1 = min(rows, r0 + step)
        y = yw[r0:r1]
        dy = (y - 0.5 * ey)[:, None]
        r = np.sqrt(dx * dx + dy * dy)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            rho = np.minimum(r / radius, 4.0)
        if irr > 0.0:
            rho = rho * (1.0 + _OUTLINE_AMP * irr
                         * _aux_noise(seed, _VOLCANO_OUTLINE, wave(_OUTLINE_WAVE), xw, y))
        h = _pow01(np.clip(1.0 - rho, 0.0, 1.0), conc)
        if rc > 0.0:
            q = _pow01(np.minimum(rho / rc, 1.0), float(_CRATER_BOWL))
            h = np.where(rho < rc, rim - depth * (1.0 - q), h)
        if k > 0 and g_depth > 0.0:
            t = np.clip((rho - rc) / (1.0 - rc), 0.0, 1.0)
            env = 4.0 * t * (1.0 - t)
            inv_r = 1.0 / np.maximum(r, 1e-300)
            ux, uy = dx * inv_r, dy * inv_r
            if irr > 0.0:
                delta = (irr * math.pi / k) * _aux_noise(seed, _VOLCANO_MEANDER,
                                                         wave(_MEANDER_WAVE), xw, y)
                norm = 1.0 / np.sqrt(1.0 + delta * delta)
                ux, uy = (ux - uy * delta) * norm, (ux * delta + uy) * norm
            c = _unit_power_real(ux, uy, k)
            shape = _pow01(np.clip(0.5 * (1.0 + c), 0.0, 1.0), _GULLY_SHARPNESS)
            cut = g_depth * env * shape
            if irr > 0.0:
                cut = cut * np.clip(1.0 + irr * _aux_noise(seed, _VOLCANO_GULLY_DEPTH,
                                                           wave(_GULLY_DEPTH_WAVE), xw, y),
                                    0.0, 2.0)
            h = h - cut
        if noise_amp > 0.0:
            fbm = np.zeros_like(h)
            for i, (f, o) in enumerate(zip(freqs, offsets)):
                ys = (y * f + o[1]).astype(_F32)
                fbm += amps[i] * _snoise3_grid(xs[i], ys, _F32(o[2])).astype(np.float64)
            h = h + (noise_amp / amp_sum) * fbm
        out[r0:r1] = h
    resolved = dict(p, radius_m=radius, feature_size_m=feature)
    return out, resolved, notes


# --------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------

def _rescale(raw, relief):
    """(raw − min) / (max − min) · relief as float32; zeros when flat."""
    out = np.zeros(raw.shape, dtype=_F32)
    if relief == 0.0:
        return out
    lo, hi = float(raw.min()), float(raw.max())
    if not (math.isfinite(lo) and math.isfinite(hi)):  # pragma: no cover - defensive
        raise GeneratorError("generators: the generator produced non-finite heights")
    span = hi - lo
    if span <= 0.0:
        return out
    step = max(1, _CHUNK_SAMPLES // raw.shape[1])
    for r0 in range(0, raw.shape[0], step):
        block = raw[r0:r0 + step].astype(np.float64)
        out[r0:r0 + step] = (block - lo) / span * relief
    return out


def generate(kind: str, width: int, height: int, seed: int, *, relief_m: float = 60.0,
             cell_size_m: float = 1.0, **params) -> Heightmap:
    """Generate a heightmap with one of Terragen Classic's generators.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    width, height : int
        Samples west→east (cols) and north→south (rows), 2..16385 each.
    seed : int
        0..2³¹−1. Same arguments → bit-identical heights.
    relief_m : float
        Height of the highest sample above the lowest, metres (≥ 0).
    cell_size_m : float
        Horizontal sample spacing, metres (> 0). Noise is sampled at
        x = col·cell_size_m, y = row·cell_size_m.
    **params
        Kind-specific parameters, see :data:`GENERATOR_PARAMS` (name →
        (default, min, max, doc)).

    Returns
    -------
    Heightmap
        float32 heights (height, width), min 0, max ``relief_m``,
        ``format="generated"``.

    Raises
    ------
    GeneratorError (a ValueError)
        Unknown kind or parameter, size or value out of range, non-finite
        value; the message names the parameter, the value and what is allowed.
    """
    _check_kind(kind)
    w = _check_int(f"generators.{kind}.width", width, MIN_SIZE, MAX_SIZE)
    h = _check_int(f"generators.{kind}.height", height, MIN_SIZE, MAX_SIZE)
    s = _check_int(f"generators.{kind}.seed", seed, 0, MAX_SEED)
    relief = _check_float(f"generators.{kind}.relief_m", relief_m, 0.0, 1.0e6)
    cell = _check_float(f"generators.{kind}.cell_size_m", cell_size_m, 0.0, 1.0e5)
    if cell <= 0.0:
        raise GeneratorError(f"generators.{kind}.cell_size_m: {cell:g} must be > 0 "
                             f"(allowed (0, 1e+05])")
    p = _resolve_params(kind, params)
    if kind == "subdivide_displace":
        raw = _diamond_square(w, h, s, p["roughness"])
        resolved, notes = p, []
    elif kind == "stratovolcano":
        raw, resolved, notes = _stratovolcano(w, h, s, p, cell)
    else:
        raw, resolved, notes = _noise_field(kind, w, h, s, p, cell)
    heights = _rescale(raw, relief)
    desc = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in resolved.items())
    source = (f"generated: {kind} {w}x{h} seed {s}, relief {relief:g} m, "
              f"cell {cell:g} m ({desc})")
    return Heightmap(heights=heights, cell_size_m=cell, source=source, format="generated",
                     nodata_mask=None, notes=list(notes))


def generate_from_spec(spec, cell_size_m: float = 1.0) -> Heightmap:
    """:func:`generate` from a :class:`~.scene.GeneratorSpec` (same result, same errors)."""
    params = dict(spec.params or {})
    bad = [k for k in params if not isinstance(k, str)]
    if bad:
        raise GeneratorError(f"generators.{spec.kind}: parameter names must be strings, got "
                             f"{', '.join(repr(k) for k in bad)} "
                             f"(allowed: {', '.join(GENERATOR_PARAMS.get(spec.kind, {}))})")
    return generate(spec.kind, spec.width, spec.height, spec.seed, relief_m=spec.relief_m,
                    cell_size_m=cell_size_m, **params)
