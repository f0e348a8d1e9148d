"""How much memory a terrain build and its Cycles render take — estimated before anything
is allocated — and how much the machine (or ``ulimit``) allows (bpy-free).

The estimate is a fitted model of the peak resident memory of a fresh
``rtc render`` process (bpy, the build, Blender's subdivision, Cycles' scene,
BVH and textures), measured by ``benchmarks/bench_big_dem.py`` on this
project's reference machine (coefficients below, within 25 % of every
measured peak from 513² to 8193²):

``full``     (one vertex per sample, Catmull–Clark at ``subdivision_render`` L)
    base + 409 B per sample + 244 B per render vertex (samples · 4^L, L ≥ 1)
    + 1140 B per sample when L ≥ 1 (Blender's subdivision of the base mesh)
``adaptive`` (coarse mesh + height texture, Cycles dicing at about a pixel)
    base + 90 MB (990 MB on Blender 4.2 – 4.4) + 9 B per sample (the heights and
    Cycles' float texture)
    + 1134 B per micropolygon — ``dicing.micropolygons`` counts them for the
    scene's view (Cycles dices every coarse quad, hidden slopes included); without
    a view, 4 a pixel

``base`` is bpy with Cycles initialised (about 330 MB). What is compared with
what the machine allows is the **growth** of this process: the estimate without
``base`` (the new terrain comes on top of whatever the process holds), plus what
of ``base`` is not resident yet, against ``MemAvailable`` (``/proc/meminfo``) and
against ``RLIMIT_AS`` (``ulimit -v``) minus the current ``VmSize`` — Cycles
aborts the whole process on a failed allocation, so a build that would not fit
is refused instead. ``RTC_MEMORY_AVAILABLE_MB`` overrides MemAvailable (for a
shared machine, and for tests).
"""

from __future__ import annotations

import dataclasses
import os
import resource

from .errors import RTCError

__all__ = ["MemoryEstimate", "MemoryBudget", "MemoryBudgetError", "estimate", "budget",
           "choose_mesh", "check_fits", "format_bytes", "HEADROOM"]

_MB = 1 << 20
BASE_PART = "Blender and Cycles"
#: bpy + Cycles initialised, measured (MiB).
BASE_MB = 330.0
FULL_PER_SAMPLE = 409.0
FULL_PER_RENDER_VERTEX = 244.0
FULL_SUBDIVISION_PER_SAMPLE = 1140.0
ADAPTIVE_FIXED_MB = 90.0
#: Blender 4.2 – 4.4 (adaptive subdivision in the Experimental feature set) measured about
#: 900 MB more for the adaptive terrain at every size (bpy 4.2.23, 513² – 4097²).
ADAPTIVE_FIXED_MB_EXPERIMENTAL = 990.0
ADAPTIVE_PER_SAMPLE = 9.0
ADAPTIVE_PER_MICROPOLYGON = 1134.0
#: Micropolygons a pixel when no view is known (measured 1.6 – 9.5 at 320×180 and 960×540).
MICROPOLYGONS_PER_PIXEL = 4.0
#: Only this share of what is available is planned for (the rest: the OS, other programs,
#: the estimate's error).
HEADROOM = 0.8
#: Address space a render reserves beyond what it makes resident (thread stacks and
#: malloc arenas of Cycles' threads; measured VmPeak − VmHWM growth ≈ 0.2–0.3 GB).
ADDRESS_SPACE_OVERHEAD_MB = 512.0


@dataclasses.dataclass(frozen=True)
class MemoryEstimate:
    """The estimated peak of one build + render (bytes), by part."""

    method: str
    """"full" or "adaptive"."""
    parts: dict
    """Part name → bytes."""

    @property
    def peak_bytes(self) -> int:
        return int(sum(self.parts.values()))

    def growth_bytes(self, rss_bytes: int) -> int:
        """How much a process holding ``rss_bytes`` grows by: the parts beyond the base, and
        what of the base is not resident yet."""
        base = self.parts.get(BASE_PART, 0.0)
        return int(self.peak_bytes - base + max(0.0, base - rss_bytes))

    def describe(self) -> str:
        return f"{format_bytes(self.peak_bytes)} ({self.method} mesh)"


@dataclasses.dataclass(frozen=True)
class MemoryBudget:
    """What this process may still grow by (bytes), and why."""

    available_bytes: int | None
    """MemAvailable now (None where /proc/meminfo is missing)."""
    address_space_left: int | None
    """RLIMIT_AS minus the current VmSize (None: no limit)."""
    rss_bytes: int
    """What this process holds now."""

    @property
    def growth_bytes(self) -> int | None:
        """The most the process should grow by: :data:`HEADROOM` of MemAvailable, and of the
        address space left less what a render reserves without using
        (:data:`ADDRESS_SPACE_OVERHEAD_MB`)."""
        limits = []
        if self.available_bytes is not None:
            limits.append(self.available_bytes * HEADROOM)
        if self.address_space_left is not None:
            limits.append(max(0.0, self.address_space_left * HEADROOM
                              - ADDRESS_SPACE_OVERHEAD_MB * _MB))
        return int(min(limits)) if limits else None

    def describe(self) -> str:
        bits = []
        if self.available_bytes is not None:
            bits.append(f"{format_bytes(self.available_bytes)} available (MemAvailable)")
        if self.address_space_left is not None:
            bits.append(f"{format_bytes(self.address_space_left)} of address space left "
                        "(ulimit -v)")
        bits.append(f"{format_bytes(self.rss_bytes)} in use by this process")
        return ", ".join(bits)


class MemoryBudgetError(RTCError):
    """A build would need more memory than is available (estimated before allocating)."""


def format_bytes(n: float) -> str:
    """``1.5 GB``, ``640 MB`` (binary units, one decimal above 10 GB)."""
    n = float(n)
    if n >= 1 << 30:
        return f"{n / (1 << 30):.1f} GB"
    return f"{n / _MB:.0f} MB"


def estimate(rows: int, cols: int, subdivision_render: int, width_px: int, height_px: int,
             method: str, micropolygons: float | None = None,
             experimental: bool = False) -> MemoryEstimate:
    """The estimated peak memory of building and rendering a ``rows × cols`` map (see the
    module docstring); ``micropolygons``: ``dicing.micropolygons`` of the view, for
    "adaptive"; ``experimental``: Blender 4.2 – 4.4, whose adaptive subdivision costs more."""
    n = float(rows) * float(cols)
    base = BASE_MB * _MB
    if method == "full":
        level = int(subdivision_render)
        parts = {BASE_PART: base, "terrain mesh": FULL_PER_SAMPLE * n}
        if level >= 1:
            parts["subdivided render mesh"] = FULL_PER_RENDER_VERTEX * n * 4.0 ** level
            parts["subdivision tables"] = FULL_SUBDIVISION_PER_SAMPLE * n
        return MemoryEstimate("full", parts)
    if method == "adaptive":
        if micropolygons is None:
            micropolygons = MICROPOLYGONS_PER_PIXEL * float(width_px) * float(height_px)
        return MemoryEstimate("adaptive", {
            BASE_PART: base + (ADAPTIVE_FIXED_MB_EXPERIMENTAL if experimental
                               else ADAPTIVE_FIXED_MB) * _MB,
            "height texture": ADAPTIVE_PER_SAMPLE * n,
            "micropolygons": ADAPTIVE_PER_MICROPOLYGON * float(micropolygons)})
    raise ValueError(f"method {method!r} is not 'full' or 'adaptive'")


def _proc_status() -> dict:
    out = {}
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                key, _, rest = line.partition(":")
                if key in ("VmRSS", "VmSize"):
                    out[key] = int(rest.split()[0]) * 1024
    except OSError:
        pass
    return out


def _mem_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def budget() -> MemoryBudget:
    """What this process may grow by now."""
    status = _proc_status()
    rss = status.get("VmRSS", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    left = None
    if soft != resource.RLIM_INFINITY:
        left = max(0, int(soft) - status.get("VmSize", rss))
    override = os.environ.get("RTC_MEMORY_AVAILABLE_MB")     # tests, and users who share a box
    available = float(override) * _MB if override else _mem_available()
    return MemoryBudget(int(available) if available is not None else None, left, int(rss))


def choose_mesh(mode: str, rows: int, cols: int, subdivision_render: int, width_px: int,
                height_px: int, the_budget: MemoryBudget | None = None,
                micropolygons=None, experimental: bool = False) -> MemoryEstimate:
    """The mesh ``mode`` ("auto", "full", "adaptive") asks for, as an estimate: "auto" is
    "full" when its growth fits the budget, else "adaptive". ``micropolygons``: a number, or
    a function giving it (called only when the adaptive mesh is estimated: counting them
    walks the coarse mesh)."""
    if mode not in ("auto", "full", "adaptive"):
        raise ValueError(f"mesh mode {mode!r} is not auto, full or adaptive")
    if mode != "adaptive":
        full = estimate(rows, cols, subdivision_render, width_px, height_px, "full")
        if mode == "full":
            return full
        b = the_budget or budget()
        if b.growth_bytes is None or full.growth_bytes(b.rss_bytes) <= b.growth_bytes:
            return full
    mp = micropolygons() if callable(micropolygons) else micropolygons
    return estimate(rows, cols, subdivision_render, width_px, height_px, "adaptive", mp,
                    experimental)


def check_fits(est: MemoryEstimate, where: str, the_budget: MemoryBudget | None = None,
               lower: str = "") -> MemoryBudget:
    """Raise :class:`MemoryBudgetError` naming ``where``, the estimate, what is available and
    what to lower when the build would not fit; returns the budget it checked against."""
    b = the_budget or budget()
    growth = est.growth_bytes(b.rss_bytes)
    if b.growth_bytes is not None and growth > b.growth_bytes:
        biggest = max(est.parts, key=est.parts.get)
        raise MemoryBudgetError(
            f"{where}: the build would need about {est.describe()}, "
            f"{format_bytes(growth)} more than now, the most of it for the {biggest}; "
            f"{b.describe()} (planning with {HEADROOM:.0%} of that)"
            + (f"; {lower}" if lower else ""))
    return b
