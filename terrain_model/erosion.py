"""Erosion of a heightmap: a virtual-pipe hydraulic model, then thermal erosion.

:func:`erode` runs ``params.iterations`` steps of the shallow-water "virtual
pipe" model (Mei, Decaudin & Hu 2007) on the grid's true cell spacings, then
``params.thermal_iterations`` steps of thermal erosion (material above the
talus angle slides to lower neighbours). Pure numpy, vectorised per step,
float32 state, deterministic (same map and parameters → byte-identical
result).

One hydraulic step, cells of dx (east-west) × dy (north-south) metres,
area S = dx·dy, terrain b, water depth d, suspended sediment s (metres of
material per cell), outflow flux f to each of the 4 neighbours (m³/s):

1. rain: d += rain (× a seeded jitter 1 ± ``rain_jitter`` when asked);
2. pipes: f ← max(0, f + Δt·g·A·Δh/l), Δh the water-surface (b + d) drop to
   the neighbour, pipe length l = dx or dy, cross-section A = (face width)·ℓ
   with ℓ = min(dx, dy); then all four scaled by K = min(1, d·S/(Σf·Δt)) so
   a cell never sends more water than it holds;
3. water: d += Δt·(Σf_in − Σf_out)/S (clamped ≥ 0);
4. velocity from the flux through the cell, u = ΔW_x/(dy·d̄), v = ΔW_y/(dx·d̄)
   (d̄ the mean depth before/after), |v| capped at min(dx, dy)/Δt;
5. capacity C = capacity·|v|·max(sin α, min_slope), α the terrain's slope;
   where C > s the bed is eroded by erosion_rate·(C − s), else
   deposition_rate·(s − C) is laid down (b and s change by the same amount);
6. sediment moves with the water, upwind and conservatively: a cell sends
   each neighbour the fraction f·Δt/(d·S) of its sediment that its water
   sends there;
7. evaporation: d *= 1 − evaporation.

Thermal step: for each of the 8 neighbours at distance L (dx, dy or
√(dx²+dy²)), excess eᵢ = max(0, Δhᵢ − tan(talus)·L); a cell gives
thermal_rate·max(eᵢ)/2 in total, shared in proportion to eᵢ (the steepest pair
is levelled exactly to the talus slope at rate 1).

Edges: ``"closed"`` — nothing crosses the border, so terrain + suspended
sediment is conserved (and, the suspended sediment being laid down where it
is at the end, the terrain volume itself); ``"open"`` — water drains over the
border into a dry cell at the border cell's ground level, carrying its share
of sediment, which is reported in :attr:`ErosionResult.volume_out_m3`.
Thermal erosion never crosses the border.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np

from .errors import FieldError
from .heightmap import Heightmap

__all__ = ["ErosionParams", "ErosionResult", "erode", "stable_time_step", "volume_m3",
           "EDGES", "FIELD"]

FIELD = "terrain.erosion"
EDGES = ("open", "closed")
_F32 = np.float32
_TINY_DEPTH = 1e-12      # m: below this a cell is dry (velocity 0, no transport)
_SAFETY = 0.5            # fraction of the pipe model's stability limit a step may use
_THERMAL_TOL_M = 1e-6    # m: thermal erosion stops once no excess over the talus is larger


@dataclass(frozen=True)
class ErosionParams:
    """Erosion settings (:func:`erode`); :meth:`validate` checks the ranges below."""

    iterations: int = 200
    """Hydraulic steps, 0..100000."""
    rain: float = 0.01
    """Water added to every cell each step, metres (0..1000)."""
    evaporation: float = 0.02
    """Fraction of the water that evaporates each step, 0..1."""
    capacity: float = 0.01
    """Sediment capacity constant Kc, metres of sediment per m/s of flow speed (0..1000)."""
    erosion_rate: float = 0.1
    """Fraction of the capacity deficit picked up each step, 0..1."""
    deposition_rate: float = 0.1
    """Fraction of the capacity excess laid down each step, 0..1."""
    min_slope: float = 0.01
    """Lower bound of sin(slope) in the capacity, 0..1 (flat water still carries some)."""
    gravity: float = 9.81
    """m/s², (0, 1000]."""
    time_step: float = 0.1
    """Seconds per step, > 0; capped at half the pipe model's stability limit
    (:func:`stable_time_step`, about 0.11 s for 1 m cells, ∝ √cell)."""
    thermal_iterations: int = 10
    """Thermal steps after the hydraulic ones, 0..100000."""
    talus_deg: float = 40.0
    """Angle of repose, degrees 0..90: steeper slopes shed material."""
    thermal_rate: float = 0.5
    """Fraction of the excess moved per thermal step, 0..1."""
    seed: int = 0
    """Seed of the rain jitter (unused while ``rain_jitter`` is 0), 0..2³¹−1."""
    edges: str = "closed"
    """``"closed"`` (nothing leaves the map) or ``"open"`` (water and sediment leave)."""
    rain_jitter: float = 0.0
    """Rain per cell and step varies by ±this fraction (seeded), 0..1."""

    def validate(self) -> "ErosionParams":
        """Check every field; returns self. Raises :class:`~.errors.FieldError`
        (``terrain.erosion.<name>``) with the value and the allowed range."""
        _check_int("iterations", self.iterations, 0, 100_000)
        _check_int("thermal_iterations", self.thermal_iterations, 0, 100_000)
        _check_int("seed", self.seed, 0, 2**31 - 1)
        for name, lo, hi in (("rain", 0.0, 1000.0), ("evaporation", 0.0, 1.0),
                             ("capacity", 0.0, 1000.0), ("erosion_rate", 0.0, 1.0),
                             ("deposition_rate", 0.0, 1.0), ("min_slope", 0.0, 1.0),
                             ("talus_deg", 0.0, 90.0), ("thermal_rate", 0.0, 1.0),
                             ("rain_jitter", 0.0, 1.0)):
            _check_float(name, getattr(self, name), lo, hi)
        _check_float("gravity", self.gravity, 0.0, 1000.0, open_lo=True)
        _check_float("time_step", self.time_step, 0.0, math.inf, open_lo=True)
        if self.edges not in EDGES:
            raise FieldError(f"{FIELD}.edges", f"{self.edges!r} is not one of "
                             f"{', '.join(repr(e) for e in EDGES)}")
        return self


def _check_int(name, value, lo, hi):
    field = f"{FIELD}.{name}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise FieldError(field, f"{value!r} is not an integer (allowed {lo}..{hi})")
    if not lo <= int(value) <= hi:
        raise FieldError(field, f"{int(value)} is outside {lo}..{hi}")


def _check_float(name, value, lo, hi, open_lo=False):
    field = f"{FIELD}.{name}"
    allowed = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise FieldError(field, f"{value!r} is not a number (allowed {allowed})")
    f = float(value)
    if not math.isfinite(f):
        raise FieldError(field, f"{f!r} is not a finite number (allowed {allowed})")
    if f < lo or f > hi or (open_lo and f <= lo):
        raise FieldError(field, f"{f:g} is outside {allowed}")


@dataclass(frozen=True)
class ErosionResult:
    """What :func:`erode` returns. Arrays are float32 of the map's shape."""

    heightmap: Heightmap
    """The eroded map: same cells and description, a note added."""
    flow: np.ndarray
    """Water flux through each cell, m³/s, time-averaged over the hydraulic steps
    (|ΔW|, the mean of inflow and outflow as a vector); 0 without hydraulic steps."""
    deposition: np.ndarray
    """Net metres laid down (final − initial where positive), ≥ 0."""
    wear: np.ndarray
    """Net metres removed (initial − final where positive), ≥ 0."""
    volume_before_m3: float
    """Material above the input's lowest sample, m³ (float64 sum)."""
    volume_after_m3: float
    """The same for the output (suspended sediment laid down included), m³."""
    volume_out_m3: float
    """Sediment carried over open edges, m³ (0 for closed edges)."""
    suspended_m3: float
    """Sediment still suspended after the last step, laid down where it was, m³."""
    water_out_m3: float
    """Water drained over open edges, m³ (0 for closed edges)."""
    time_step_s: float
    """The hydraulic step used (``params.time_step`` or the stability cap), s."""


def stable_time_step(cell_xy_m, gravity: float = 9.81) -> float:
    """Largest stable step of the pipe model, seconds: 1/√(g·ℓ·(1/dx² + 1/dy²)),
    ℓ = min(dx, dy) — the checkerboard wave's limit for this update order.
    :func:`erode` uses at most :data:`_SAFETY` (½) of it."""
    dx, dy = (float(c) for c in cell_xy_m)
    return 1.0 / math.sqrt(gravity * min(dx, dy) * (1.0 / dx**2 + 1.0 / dy**2))


def volume_m3(heights: np.ndarray, cell_xy_m, reference_m: float) -> float:
    """Σ(h − reference)·dx·dy in float64, m³ (negative where below the reference)."""
    dx, dy = (float(c) for c in cell_xy_m)
    return float(np.sum(heights, dtype=np.float64) - reference_m * heights.size) * dx * dy


# --------------------------------------------------------------------------
# Hydraulic: the virtual-pipe model
# --------------------------------------------------------------------------

class _Pipes:
    """State and buffers of the pipe model; :meth:`step` is one iteration.

    The terrain is ``base + delta`` (delta starts at 0), so small changes on
    high ground keep float32 precision and zero steps return the input exactly.
    """

    def __init__(self, base: np.ndarray, cell_xy_m, p: ErosionParams, dt: float):
        rows, cols = base.shape
        dx, dy = (float(c) for c in cell_xy_m)
        z = lambda shape=base.shape: np.zeros(shape, _F32)  # noqa: E731
        self.base, self.delta = base, z()
        self.b, self.d, self.d_new, self.s = z(), z(), z(), z()
        self.fE, self.fW, self.fN, self.fS = z(), z(), z(), z()
        self.out, self.flow = z(), z()
        self.t = [z() for _ in range(5)]
        self.tx, self.ty = z((rows, cols - 1)), z((rows - 1, cols))
        ell = min(dx, dy)
        self.dx, self.dy, self.S, self.dt = dx, dy, dx * dy, dt
        self.kx = _F32(dt * p.gravity * dy * ell / dx)
        self.ky = _F32(dt * p.gravity * dx * ell / dy)
        self.s_over_dt = _F32(self.S / dt)
        self.dt_over_s = _F32(dt / self.S)
        self.vmax = _F32(ell / dt)
        self.open = p.edges == "open"
        self.p = p
        self.square = dx == dy
        self.sed_out = 0.0       # m³
        self.water_out = 0.0     # m³
        self.rng = np.random.default_rng(p.seed) if p.rain_jitter > 0 else None

    def rain(self):
        p = self.p
        if self.rng is None:
            self.d += _F32(p.rain)
            return
        j = self.rng.random(self.d.shape, dtype=_F32)
        j *= _F32(2.0 * p.rain_jitter * p.rain)
        j += _F32((1.0 - p.rain_jitter) * p.rain)
        self.d += j

    def step(self):
        self.rain()
        self._fluxes()
        self._water()
        speed = self._speed()
        self._erode(speed)
        self._transport()
        self.d, self.d_new = self.d_new, self.d
        if self.p.evaporation:
            self.d *= _F32(1.0 - self.p.evaporation)

    def _fluxes(self):
        """Pipe fluxes from the water-surface drops, then scaled by K."""
        b, d, H, K = self.b, self.d, self.t[0], self.t[1]
        fE, fW, fN, fS, out = self.fE, self.fW, self.fN, self.fS, self.out
        np.add(self.base, self.delta, out=b)
        np.add(b, d, out=H)
        for drop, k, here, there, fwd, back in (
                (self.tx, self.kx, H[:, :-1], H[:, 1:], fE[:, :-1], fW[:, 1:]),
                (self.ty, self.ky, H[:-1], H[1:], fS[:-1], fN[1:])):
            np.subtract(here, there, out=drop)          # drop to the east / south neighbour
            drop *= k
            fwd += drop
            np.maximum(fwd, 0, out=fwd)
            back -= drop
            np.maximum(back, 0, out=back)
        if self.open:                   # the cell beyond the border is dry, at the border's ground
            for f, depth, k in ((fE[:, -1], d[:, -1], self.kx), (fW[:, 0], d[:, 0], self.kx),
                                (fN[0], d[0], self.ky), (fS[-1], d[-1], self.ky)):
                f += k * depth
        np.add(fE, fW, out=out)
        out += fN
        out += fS
        np.maximum(out, _F32(1e-30), out=K)
        np.divide(d, K, out=K)
        K *= self.s_over_dt
        np.minimum(K, 1, out=K)
        for f in (fE, fW, fN, fS, out):
            f *= K
        if self.open:
            self.water_out += self.dt * float(
                np.sum(fE[:, -1], dtype=np.float64) + np.sum(fW[:, 0], dtype=np.float64)
                + np.sum(fN[0], dtype=np.float64) + np.sum(fS[-1], dtype=np.float64))

    def _water(self):
        """New depth from in- and outflow; also ΔW (the through-flux) in t[3], t[4]."""
        fE, fW, fN, fS = self.fE, self.fW, self.fN, self.fS
        inflow, wx, wy = self.t[2], self.t[3], self.t[4]
        inflow[:, 0] = 0
        inflow[:, 1:] = fE[:, :-1]
        inflow[:, :-1] += fW[:, 1:]
        inflow[1:] += fS[:-1]
        inflow[:-1] += fN[1:]
        np.subtract(inflow, self.out, out=self.d_new)
        self.d_new *= self.dt_over_s
        self.d_new += self.d
        np.maximum(self.d_new, 0, out=self.d_new)
        # 2·ΔW: east- and south-going flux through the cell
        np.subtract(fE, fW, out=wx)
        wx[:, 1:] += fE[:, :-1]
        wx[:, :-1] -= fW[:, 1:]
        np.subtract(fS, fN, out=wy)
        wy[1:] += fS[:-1]
        wy[:-1] -= fN[1:]

    def _speed(self) -> np.ndarray:
        """|v| (m/s, capped) in t[0]; adds |ΔW| to the flow sum.

        Worked in metres of water per step (flux·Δt/S) and divided by the depth
        before squaring, so no intermediate overflows float32 whatever the rain.
        """
        ax, ay = self.t[3], self.t[4]
        q, depth = self.t[0], self.t[1]
        ax *= self.dt_over_s
        ay *= self.dt_over_s
        np.multiply(ax, ax, out=q)
        np.multiply(ay, ay, out=depth)
        q += depth
        np.sqrt(q, out=q)
        self.flow += q                                  # 2|ΔW|·Δt/S, scaled at the end
        np.add(self.d, self.d_new, out=depth)
        np.maximum(depth, _F32(_TINY_DEPTH), out=depth)
        if self.square:                                 # |v| = 2|ΔW|/(l·2d̄) = q·l/(Δt·2d̄)
            speed = q
            speed /= depth
        else:
            ax /= depth
            ay /= depth
            ax *= _F32(self.dx)
            ay *= _F32(self.dy)
            np.multiply(ax, ax, out=q)
            ay *= ay
            q += ay
            np.sqrt(q, out=q)
            speed = q
            speed *= _F32(1.0 / min(self.dx, self.dy))
        np.minimum(speed, 1, out=speed)                 # at most one cell a step
        speed *= self.vmax
        return speed

    def _erode(self, speed):
        """Capacity from speed and slope; erode or deposit toward it."""
        p = self.p
        b, s = self.b, self.s
        gx, gy = self.t[1], self.t[2]
        _gradient_sq(b, self.dx, self.dy, gx, gy)      # gx = |∇b|², gy scratch
        np.add(gx, 1, out=gy)
        gx /= gy
        np.sqrt(gx, out=gx)                             # sin(slope)
        np.maximum(gx, _F32(p.min_slope), out=gx)
        speed *= gx
        speed *= _F32(p.capacity)                       # capacity C
        diff = speed
        diff -= s                                       # C − s
        amount = gy
        if p.erosion_rate == p.deposition_rate:
            np.multiply(diff, _F32(p.erosion_rate), out=amount)
        else:
            np.maximum(diff, 0, out=amount)
            amount *= _F32(p.erosion_rate - p.deposition_rate)
            diff *= _F32(p.deposition_rate)
            amount += diff
        self.delta -= amount
        s += amount

    def _transport(self):
        """Sediment follows the water (upwind, conservative)."""
        fE, fW, fN, fS, s = self.fE, self.fW, self.fN, self.fS, self.s
        r, moved = self.t[0], self.t[1]
        np.maximum(self.d, _F32(_TINY_DEPTH), out=r)
        r *= self.s_over_dt
        np.divide(s, r, out=r)              # sediment per m³/s of outflow
        np.minimum(r, _F32(1e30), out=r)    # finite where a dry cell still holds sediment
        if self.open:
            self.sed_out += self.S * float(
                np.dot(fE[:, -1].astype(np.float64), r[:, -1])
                + np.dot(fW[:, 0].astype(np.float64), r[:, 0])
                + np.dot(fN[0].astype(np.float64), r[0])
                + np.dot(fS[-1].astype(np.float64), r[-1]))
        np.multiply(self.out, r, out=moved)
        s -= moved
        for f, dst, src in ((fE, (slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                            (fW, (slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                            (fS, (slice(1, None), slice(None)), (slice(None, -1), slice(None))),
                            (fN, (slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
            np.multiply(f[src], r[src], out=moved[src])
            s[dst] += moved[src]


def _gradient_sq(h, dx, dy, g2, tmp):
    """|∇h|² (central differences, one-sided at the border) into g2; tmp is scratch."""
    cols, rows = h.shape[1], h.shape[0]
    if cols > 2:
        np.subtract(h[:, 2:], h[:, :-2], out=g2[:, 1:-1])
        g2[:, 1:-1] *= _F32(0.5 / dx)
    np.subtract(h[:, 1], h[:, 0], out=g2[:, 0])
    np.subtract(h[:, -1], h[:, -2], out=g2[:, -1])
    g2[:, 0] *= _F32(1.0 / dx)
    g2[:, -1] *= _F32(1.0 / dx)
    if rows > 2:
        np.subtract(h[2:], h[:-2], out=tmp[1:-1])
        tmp[1:-1] *= _F32(0.5 / dy)
    np.subtract(h[1], h[0], out=tmp[0])
    np.subtract(h[-1], h[-2], out=tmp[-1])
    tmp[0] *= _F32(1.0 / dy)
    tmp[-1] *= _F32(1.0 / dy)
    g2 *= g2
    tmp *= tmp
    g2 += tmp


# --------------------------------------------------------------------------
# Thermal erosion
# --------------------------------------------------------------------------

def _pair_slices(di, dj):
    """(slice of cells a, slice of their neighbours b = a + (di, dj)); di ≥ 0."""
    ra, rb = slice(0, -di if di else None), slice(di, None)
    if dj >= 0:
        ca, cb = slice(0, -dj if dj else None), slice(dj, None)
    else:
        ca, cb = slice(-dj, None), slice(0, dj)
    return (ra, ca), (rb, cb)


def _thermal(base, delta, cell_xy_m, talus_deg, rate, iterations) -> int:
    """Thermal erosion on ``base + delta`` (delta changed in place). Returns the
    steps run (stops early once no slope exceeds the talus angle by more than
    :data:`_THERMAL_TOL_M` over one cell)."""
    if rate <= 0:
        return 0
    dx, dy = (float(c) for c in cell_xy_m)
    tan = math.tan(math.radians(talus_deg))
    diag = math.hypot(dx, dy)
    pairs = []
    for (di, dj), dist in (((0, 1), dx), ((1, 0), dy), ((1, 1), diag), ((1, -1), diag)):
        if base.shape[0] > di and base.shape[1] > abs(dj):
            pairs.append((*_pair_slices(di, dj), _F32(min(tan * dist, 3e38))))
    h, total, emax = (np.empty_like(base) for _ in range(3))
    done = 0
    for _ in range(iterations):
        np.add(base, delta, out=h)
        total.fill(0)
        emax.fill(0)
        excess = []
        for sa, sb, limit in pairs:
            drop = h[sa] - h[sb]                         # a above b
            ea = drop - limit
            np.maximum(ea, 0, out=ea)
            eb = np.add(drop, limit, out=drop)
            np.negative(eb, out=eb)
            np.maximum(eb, 0, out=eb)
            total[sa] += ea
            total[sb] += eb
            np.maximum(emax[sa], ea, out=emax[sa])
            np.maximum(emax[sb], eb, out=emax[sb])
            excess.append((sa, sb, ea, eb))
        if float(emax.max()) <= _THERMAL_TOL_M:
            break
        # factor = rate · emax / 2 / total (0 where nothing exceeds)
        np.maximum(total, _F32(1e-30), out=total)
        emax *= _F32(0.5 * rate)
        np.divide(emax, total, out=emax)
        factor = emax
        for sa, sb, ea, eb in excess:
            ea *= factor[sa]
            eb *= factor[sb]
            ea -= eb                                     # net a → b
            delta[sa] -= ea
            delta[sb] += ea
        done += 1
    return done


# --------------------------------------------------------------------------
# The entry point
# --------------------------------------------------------------------------

def erode(heightmap: Heightmap, params: ErosionParams | None = None) -> ErosionResult:
    """Erode ``heightmap`` (hydraulic, then thermal) with ``params`` (validated).

    Returns the eroded map (a copy; the input is not changed) with the flow,
    deposition and wear fields and the volume balance (see
    :class:`ErosionResult`). Zero hydraulic and thermal steps return the input
    heights exactly.
    """
    p = (params or ErosionParams()).validate()
    cell = heightmap.cell_xy_m
    base = np.ascontiguousarray(heightmap.heights, dtype=_F32)
    ref = float(np.min(base))
    before = volume_m3(base, cell, ref)
    dt_cap = _SAFETY * stable_time_step(cell, p.gravity)
    dt = min(float(p.time_step), dt_cap)
    notes = []
    if p.iterations and dt < p.time_step:
        notes.append(f"erosion: time step {p.time_step:g} s capped at {dt:.4g} s "
                     f"(the stable limit for {heightmap.cell_text} cells)")
    pipes = _Pipes(base, cell, p, dt)
    for _ in range(p.iterations):
        pipes.step()
    delta = pipes.delta
    suspended = float(np.sum(pipes.s, dtype=np.float64)) * pipes.S
    delta += pipes.s                     # lay down what is still suspended, where it is
    thermal_steps = _thermal(base, delta, cell, p.talus_deg, p.thermal_rate,
                             p.thermal_iterations)
    heights = base + delta if (p.iterations or thermal_steps) else base.copy()
    change = heights.astype(np.float64) - base
    after = volume_m3(heights, cell, ref)
    flow = pipes.flow
    if p.iterations:
        scale = 0.5 * pipes.S / (dt * p.iterations)
        flow = np.minimum(flow * scale, np.finfo(_F32).max).astype(_F32)
    notes.append(f"eroded: {p.iterations} hydraulic step(s) of {dt:.4g} s ({p.edges} edges), "
                 f"{thermal_steps} thermal step(s) at {p.talus_deg:g}°; "
                 f"{float(np.sum(np.abs(change))) * pipes.S / 2:.4g} m³ moved, "
                 f"{pipes.sed_out:.4g} m³ left over the edges")
    out_map = dataclasses.replace(heightmap, heights=heights,
                                  notes=list(heightmap.notes) + notes)
    return ErosionResult(
        heightmap=out_map, flow=flow,
        deposition=np.maximum(change, 0).astype(_F32),
        wear=np.maximum(-change, 0).astype(_F32),
        volume_before_m3=before, volume_after_m3=after, volume_out_m3=pipes.sed_out,
        suspended_m3=suspended, water_out_m3=pipes.water_out, time_step_s=dt)
