"""Shared helpers for the benchmarks: load the repo as the package, time things."""

from __future__ import annotations

import os
import pathlib
import platform
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_package():
    """The repository root as the package ``rtc_terrain`` (``rtc.load_package``)."""
    sys.path.insert(0, str(ROOT))
    try:
        import rtc
    finally:
        sys.path.remove(str(ROOT))
    return sys.modules[rtc.load_package()]


def median_time(fn, repeats: int = 3) -> float:
    """Median wall time of ``fn()`` over ``repeats`` runs (seconds)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
