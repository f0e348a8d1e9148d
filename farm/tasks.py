"""One farm task on a worker: its command line, and the ``.done`` sidecar that makes it idempotent.

Standard library only (it runs on the client and inside the render process).

A task is a JSON *payload*::

    {"scene": "/abs/scene.toml", "overrides": [["camera.x_m", 12.5], ...],
     "out": "/abs/out/frames/frame_0001.png", "format": "png8" | "png16" | "exr",
     "border": null | [x0, y0, x1, y1], "key": "<sha256 hex>", "threads": 0,
     "force": false, "log": "/abs/out/farm-log.jsonl" | null, "name": "frame_0001"}

run as ``python rtc.py farm-render PAYLOAD`` (:func:`command`) in a fresh
process: the Dask worker calls ``subprocess.run(command, check=True, ...)``
so a crash, a leak or a hung render in Blender kills only that process, and
the worker — which holds no bpy at all — reports it to the scheduler, which
retries the task. ``border`` is in pixels, top-left origin, half-open
([x0, x1) × [y0, y1)), within the full image of the scene's
``image.width`` × ``image.height``.

Completion: the output is written to a temporary name and moved into place
(``os.replace``), then a sidecar ``.NAME.done`` (JSON: the task's key, the
file's size and SHA-256, timings) is written the same way. An output is
*complete* when the sidecar exists, its key equals the task's key (the hash
of everything that determines the pixels: the scene after overrides, the
border, the format, the heightmap file's size and mtime) and the file's size
and SHA-256 match. Anything else — no sidecar, another key (the scene or
the parameters changed), a truncated or replaced file — is rendered again.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import socket
import time

from ..terrain_model.atomic import write_text

__all__ = ["done_path", "file_sha256", "is_complete", "read_done", "write_done", "command",
           "border_fractions", "append_log", "RESULT_VERSION", "FORMATS"]

#: Bump when what a task writes changes in a way old outputs do not have.
RESULT_VERSION = 1

#: Output formats: name → (suffix, description).
FORMATS = {
    "png8": (".png", "8-bit sRGB PNG (as `rtc render`)"),
    "png16": (".png", "16-bit sRGB PNG"),
    "exr": (".exr", "32-bit float OpenEXR, scene-linear, ZIP"),
}


def done_path(out) -> pathlib.Path:
    """The sidecar of ``out``: ``.NAME.done`` beside it (hidden, so frame globs miss it)."""
    out = pathlib.Path(out)
    return out.with_name(f".{out.name}.done")


def file_sha256(path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            block = fh.read(chunk)
            if not block:
                break
            h.update(block)
    return h.hexdigest()


def read_done(out) -> dict | None:
    """The sidecar's content, or None when missing or unreadable."""
    try:
        data = json.loads(done_path(out).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_complete(out, key: str) -> bool:
    """True when ``out`` was written by a finished task with this ``key`` and is intact."""
    out = pathlib.Path(out)
    info = read_done(out)
    if info is None or info.get("key") != key:
        return False
    try:
        if out.stat().st_size != info.get("bytes"):
            return False
        return file_sha256(out) == info.get("sha256")
    except OSError:
        return False


def write_done(out, key: str, **info) -> dict:
    """Record ``out`` as complete for ``key`` (after ``out`` itself is in place)."""
    out = pathlib.Path(out)
    data = {"version": RESULT_VERSION, "key": key, "file": out.name,
            "bytes": out.stat().st_size, "sha256": file_sha256(out),
            "host": socket.gethostname(), "finished": time.time(), **info}
    write_text(done_path(out), json.dumps(data, indent=1, sort_keys=True) + "\n", overwrite=True)
    return data


def append_log(log, **entry) -> None:
    """Append one JSON line to the job's render log (``O_APPEND``: whole lines, any process)."""
    if not log:
        return
    entry = {"t": time.time(), "pid": os.getpid(), "host": socket.gethostname(), **entry}
    line = (json.dumps(entry, sort_keys=True) + "\n").encode()
    try:
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)
        finally:
            os.close(fd)
    except OSError:
        pass


def command(payload: dict, python: str, rtc: str) -> list:
    """The render process's command line for one task payload."""
    return [str(python), str(rtc), "farm-render", json.dumps(payload, sort_keys=True)]


def border_fractions(rect, width: int, height: int) -> tuple:
    """Blender's border (min_x, max_x, min_y, max_y), 0..1 with y up, for a pixel rect.

    ``rect`` = (x0, y0, x1, y1), top-left origin, half-open. Blender turns
    the fractions back into pixels by truncating ``fraction × size`` (in
    float32), so each edge is placed half a pixel inside its pixel: the
    truncation then lands on the intended pixel whatever the rounding.
    """
    x0, y0, x1, y1 = (int(v) for v in rect)
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
        raise ValueError(f"border {rect} is not inside {width}×{height}")

    def frac(p, size):
        return 1.0 if p >= size else (p + 0.5) / size

    return (frac(x0, width), frac(x1, width), frac(height - y1, height), frac(height - y0, height))
