"""Cycles-exact Perlin noise in vectorised numpy (float32).

Implements ``../shared/specs/cycles-nodes.md`` §1–§3: Bob Jenkins' lookup3
hash ("final" only), 3-D gradient noise with quintic fade, the 0.9820 scale,
the precision-preserving 100 000 wrap of Blender 4.2+, and the Noise Texture
node's fBm (3-D, Normalize on/off, fractional Detail).

All inputs are converted to float32 and all arithmetic stays in float32 so that
results match Cycles renders to about 1e-7.
"""

from __future__ import annotations

import numpy as np

_F32 = np.float32
_U32 = np.uint32

#: The 3-D noise normaliser Cycles inherits from OSL.
SNOISE3_SCALE = _F32(0.9820)


def _rotl(x: np.ndarray, k: int) -> np.ndarray:
    return (x << _U32(k)) | (x >> _U32(32 - k))


def _final(a, b, c):
    c ^= b
    c -= _rotl(b, 14)
    a ^= c
    a -= _rotl(c, 11)
    b ^= a
    b -= _rotl(a, 25)
    c ^= b
    c -= _rotl(b, 16)
    a ^= c
    a -= _rotl(c, 4)
    b ^= a
    b -= _rotl(a, 14)
    c ^= b
    c -= _rotl(b, 24)
    return c


def hash3_u32(kx, ky, kz) -> np.ndarray:
    """lookup3 hash of three 32-bit keys (int arrays, two's complement) → uint32."""
    with np.errstate(over="ignore"):
        kx = np.asarray(kx).astype(np.int64).astype(_U32)
        ky = np.asarray(ky).astype(np.int64).astype(_U32)
        kz = np.asarray(kz).astype(np.int64).astype(_U32)
        init = _U32(0xDEADBEEF + (3 << 2) + 13)
        a = np.full(np.broadcast(kx, ky, kz).shape, init, dtype=_U32)
        b = a.copy()
        c = a.copy()
        c += kz
        b += ky
        a += kx
        return _final(a, b, c)


def hash2_u32(kx, ky) -> np.ndarray:
    """lookup3 hash of two 32-bit keys → uint32."""
    with np.errstate(over="ignore"):
        kx = np.asarray(kx).astype(np.int64).astype(_U32)
        ky = np.asarray(ky).astype(np.int64).astype(_U32)
        init = _U32(0xDEADBEEF + (2 << 2) + 13)
        a = np.full(np.broadcast(kx, ky).shape, init, dtype=_U32)
        b = a.copy()
        c = a.copy()
        b += ky
        a += kx
        return _final(a, b, c)


def float_bits(x) -> np.ndarray:
    """The float32 bit pattern of ``x`` as uint32."""
    return np.asarray(x, dtype=_F32).view(_U32)


def hash_float2_to_float(x, y) -> np.ndarray:
    """Cycles' ``hash_float2_to_float``: hash of two float bit patterns → [0, 1]."""
    h = hash2_u32(float_bits(x), float_bits(y))
    return (h.astype(_F32) * _F32(1.0 / 4294967296.0)).astype(_F32)


def random_float3_offset(seed: float) -> np.ndarray:
    """Cycles' seed offset for Noise Texture colour/distortion, shape (3,), in [100, 200]."""
    s = _F32(seed)
    comps = [hash_float2_to_float(s, _F32(k)) for k in range(3)]
    return (_F32(100.0) + _F32(100.0) * np.array(comps, dtype=_F32)).astype(_F32)


def fade(t):
    """Perlin's quintic fade 6t⁵ − 15t⁴ + 10t³, in Cycles' operation order (float32 in,
    float32 out, bit for bit as ``snoise3``; ``generators`` uses it too)."""
    return (t * t) * (t * (t * (_F32(6.0) * t - _F32(15.0)) + _F32(10.0)))


def lerp(a, b, t):
    """``a + t·(b − a)``, Cycles' ``mix`` order (the one every bit-exact test relies on)."""
    return a + t * (b - a)


# grad(h, x, y, z) of the 12-edge set as a table: G[h & 15] · (x, y, z). Each row
# has two entries ±1 and one 0, so the dot product is bit-identical to the
# branchy "±u ± v" form (adding 0·z is exact).
_GRADIENTS = np.zeros((16, 3), np.float32)
for _h in range(16):
    _u = 0 if _h < 8 else 1
    _v = 1 if _h < 4 else (0 if _h in (12, 14) else 2)
    _GRADIENTS[_h, _u] += -1.0 if _h & 1 else 1.0
    _GRADIENTS[_h, _v] += -1.0 if _h & 2 else 1.0
_GX, _GY, _GZ = (np.ascontiguousarray(_GRADIENTS[:, k]) for k in range(3))
_INIT3 = _U32(0xDEADBEEF + (3 << 2) + 13)
_CHUNK = 32768


def _rot_sub(dst, src, k, t1, t2):
    """dst -= rotl(src, k), in place."""
    np.left_shift(src, _U32(k), out=t1)
    np.right_shift(src, _U32(32 - k), out=t2)
    np.bitwise_or(t1, t2, out=t1)
    np.subtract(dst, t1, out=dst)


def _final_inplace(a, b, c, t1, t2):
    np.bitwise_xor(c, b, out=c)
    _rot_sub(c, b, 14, t1, t2)
    np.bitwise_xor(a, c, out=a)
    _rot_sub(a, c, 11, t1, t2)
    np.bitwise_xor(b, a, out=b)
    _rot_sub(b, a, 25, t1, t2)
    np.bitwise_xor(c, b, out=c)
    _rot_sub(c, b, 16, t1, t2)
    np.bitwise_xor(a, c, out=a)
    _rot_sub(a, c, 4, t1, t2)
    np.bitwise_xor(b, a, out=b)
    _rot_sub(b, a, 14, t1, t2)
    np.bitwise_xor(c, b, out=c)
    _rot_sub(c, b, 24, t1, t2)
    return c


def _corner_gradients_hashed(keys, start, n, a, b, c, t1, t2):
    """Gradient indices (h & 15) of the 8 cube corners by hashing each one."""
    out = {}
    with np.errstate(over="ignore"):
        for k in (0, 1):
            for j in (0, 1):
                for i in (0, 1):
                    np.copyto(a, start[0][i])
                    np.copyto(b, start[1][j])
                    np.copyto(c, start[2][k])
                    h = _final_inplace(a, b, c, t1, t2)
                    np.bitwise_and(h, _U32(15), out=h)
                    out[i, j, k] = h.astype(np.intp)
    return out


class _LatticeTable:
    """Gradient indices of every lattice point in a box, hashed once.

    For low frequencies many shading points share lattice corners; looking the
    index up is far cheaper than hashing it again (and bit-identical).
    """

    def __init__(self, lo, shape):
        self.lo = lo
        self.shape = shape
        nx, ny, nz = shape
        gx, gy, gz = np.meshgrid(np.arange(nx, dtype=np.int64) + lo[0],
                                 np.arange(ny, dtype=np.int64) + lo[1],
                                 np.arange(nz, dtype=np.int64) + lo[2], indexing="ij")
        self.table = (hash3_u32(gx, gy, gz) & _U32(15)).astype(np.uint8).reshape(-1)
        self.strides = (ny * nz, nz, 1)

    def corners(self, keys):
        sx, sy, sz = self.strides
        base = ((keys[0].astype(np.intp) - self.lo[0]) * sx
                + (keys[1].astype(np.intp) - self.lo[1]) * sy
                + (keys[2].astype(np.intp) - self.lo[2]))
        out = {}
        for k in (0, 1):
            for j in (0, 1):
                for i in (0, 1):
                    out[i, j, k] = self.table[base + (i * sx + j * sy + k * sz)]
        return out


def _perlin3_chunk(x, y, z, lattice=None):
    """Raw Perlin of 1-D float32 arrays (cache-sized chunk)."""
    n = x.shape[0]
    fx0, fy0, fz0 = np.floor(x), np.floor(y), np.floor(z)
    fx, fy, fz = x - fx0, y - fy0, z - fz0
    u, v, w = fade(fx), fade(fy), fade(fz)
    one = _F32(1.0)
    offs = ((fx, fx - one), (fy, fy - one), (fz, fz - one))
    keys = [fl.astype(np.int32) for fl in (fx0, fy0, fz0)]
    if lattice is not None:
        grads = lattice.corners(keys)
    else:
        with np.errstate(over="ignore"):
            ukeys = [k.view(_U32) for k in keys]
            start = [(k + _INIT3, k + _U32(_INIT3 + 1)) for k in ukeys]
        grads = _corner_gradients_hashed(ukeys, start, n, *(np.empty(n, _U32) for _ in range(5)))
    corner = {}
    for (i, j, k), hi in grads.items():
        corner[i, j, k] = _GX[hi] * offs[0][i] + _GY[hi] * offs[1][j] + _GZ[hi] * offs[2][k]
    # x first (4 lerps), then y (2), then z (1), as the SIMD CPU kernel does.
    x00 = lerp(corner[0, 0, 0], corner[1, 0, 0], u)
    x10 = lerp(corner[0, 1, 0], corner[1, 1, 0], u)
    x01 = lerp(corner[0, 0, 1], corner[1, 0, 1], u)
    x11 = lerp(corner[0, 1, 1], corner[1, 1, 1], u)
    return lerp(lerp(x00, x10, v), lerp(x01, x11, v), w)


_POOL = None


def _pool():
    global _POOL
    if _POOL is None:
        import concurrent.futures
        import os

        _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, min(os.cpu_count() or 1, 8)),
                                                      thread_name_prefix="rtc-noise")
    return _POOL


def _lattice_for(xf, yf, zf):
    """A :class:`_LatticeTable` when the points' lattice box is small enough to pay off."""
    count = xf.shape[0]
    if count < 4096:
        return None
    lo = [int(np.floor(v.min())) for v in (xf, yf, zf)]
    hi = [int(np.floor(v.max())) + 1 for v in (xf, yf, zf)]
    shape = tuple(h - l + 1 for l, h in zip(lo, hi))
    volume = shape[0] * shape[1] * shape[2]
    if volume > min(count // 2, 1 << 24):
        return None
    return _LatticeTable(lo, shape)


def perlin3(x, y, z) -> np.ndarray:
    """Raw 3-D Perlin value (no scale, no wrap), float32, magnitude ≲ 1.

    Evaluated in cache-sized chunks, on a thread pool for large inputs (numpy
    releases the GIL); lattice hashes are looked up from a table when the
    points span few lattice cells. Bit-identical to the plain formulation.
    """
    x, y, z = np.broadcast_arrays(np.asarray(x, dtype=_F32), np.asarray(y, dtype=_F32),
                                  np.asarray(z, dtype=_F32))
    shape = x.shape
    xf, yf, zf = (np.ascontiguousarray(v).reshape(-1) for v in (x, y, z))
    count = xf.shape[0]
    out = np.empty(count, _F32)
    lattice = _lattice_for(xf, yf, zf)

    def work(lo):
        hi = min(lo + _CHUNK, count)
        out[lo:hi] = _perlin3_chunk(xf[lo:hi], yf[lo:hi], zf[lo:hi], lattice)

    starts = range(0, count, _CHUNK)
    if count > 2 * _CHUNK:
        list(_pool().map(work, starts))
    else:
        for lo in starts:
            work(lo)
    return out.reshape(shape)


def wrap_coordinate(p) -> np.ndarray:
    """Blender 4.2+ precision wrap: remainder(p, 1e5) (+0.5 where |p| ≥ 1e6)."""
    p = np.asarray(p, dtype=_F32)
    corr = np.where(np.abs(p) >= _F32(1.0e6), _F32(0.5), _F32(0.0)).astype(_F32)
    return (np.fmod(p, _F32(100000.0)) + corr).astype(_F32)


def snoise3(points) -> np.ndarray:
    """Signed Cycles noise at ``points`` (..., 3) → (...) float32 in ≈[-1, 1].

    Non-finite inputs give 0 (Cycles' ``ensure_finite`` behaviour on the result).
    """
    p = np.asarray(points, dtype=_F32)
    finite = np.all(np.isfinite(p), axis=-1)
    if not finite.all():
        p = np.where(finite[..., None], p, _F32(0.0))
    if np.any(np.abs(p) >= _F32(100000.0)):
        p = wrap_coordinate(p)
    r = SNOISE3_SCALE * perlin3(p[..., 0], p[..., 1], p[..., 2])
    return np.where(finite, r, _F32(0.0)).astype(_F32)


def noise3(points) -> np.ndarray:
    """Unsigned Cycles noise (RSL ``noise``): 0.5·snoise3 + 0.5, ≈[0, 1], float32."""
    return (_F32(0.5) * snoise3(points) + _F32(0.5)).astype(_F32)


def noise_texture_fac(vector, scale=5.0, detail=2.0, roughness=0.5, lacunarity=2.0,
                      normalize=True) -> np.ndarray:
    """The Noise Texture node's Fac output (3-D fBm, no distortion), float32.

    ``vector`` is (..., 3); the other arguments are the node's socket values.
    """
    p = (np.asarray(vector, dtype=_F32) * _F32(scale)).astype(_F32)
    detail = float(np.clip(detail, 0.0, 15.0))
    roughness = _F32(max(roughness, 0.0))
    lacunarity = _F32(lacunarity)
    fscale = _F32(1.0)
    amp = _F32(1.0)
    maxamp = _F32(0.0)
    total = np.zeros(p.shape[:-1], dtype=_F32)
    for _ in range(int(detail) + 1):
        total = (total + amp * snoise3(fscale * p)).astype(_F32)
        maxamp = _F32(maxamp + amp)
        amp = _F32(amp * roughness)
        fscale = _F32(fscale * lacunarity)
    rmd = _F32(detail - np.floor(detail))
    half = _F32(0.5)
    if rmd != 0:
        total2 = (total + amp * snoise3(fscale * p)).astype(_F32)
        if normalize:
            a = half * total / maxamp + half
            b = half * total2 / (maxamp + amp) + half
            return lerp(a, b, rmd).astype(_F32)
        return lerp(total, total2, rmd).astype(_F32)
    if normalize:
        return (half * total / maxamp + half).astype(_F32)
    return total
