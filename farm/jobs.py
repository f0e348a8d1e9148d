"""Farm jobs as plain objects: a job is a list of tasks, each one render of the scene.

Every task is (scene file, field overrides, optional border, output file):

* **frames** — one task per frame; the overrides are the camera fields of a
  :class:`~.camera_path.CameraPath` at that frame. Outputs
  ``DIR/frames/frame_0001.png`` …
* **tiles** — the image split into COLS × ROWS regions (pixel rects), one
  Cycles border render each (``DIR/tiles/tile_r0_c0.png`` …), stitched into
  ``DIR/still.png`` (or ``.exr``) on the client.
* **sweep** — the product of the values of one or more fields, one task per
  combination (``DIR/sweep/sweep_000.png`` …), plus ``DIR/sweep.json`` and a
  labelled ``DIR/contact_sheet.png``.

``--set KEY=VALUE``, ``--samples`` and ``--res`` are overrides applied to every
task first (``image.samples``, ``image.width``/``height``).

Planning applies each task's overrides to the scene dict
(``scene_io.scene_to_dict``) and validates the result with
``scene_from_dict``, so a bad value fails here — before any worker starts —
with the field's path. Each task's key is the SHA-256 of what determines its
pixels (see :func:`task_key`); the render process recomputes it from the
scene file and refuses to run if the file changed since planning.

No bpy, no dask.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import pathlib
import re
from dataclasses import dataclass, field

from ..terrain_model.errors import RTCError
from ..terrain_model.scene import Scene
from ..terrain_model.scene_io import load_scene, scene_from_dict, scene_to_dict
from . import fields
from .camera_path import cloud_wind_overrides
from .tasks import FORMATS, RESULT_VERSION

__all__ = ["FORMATS", "Task", "Job", "JobError", "parse_frames", "parse_tiles", "tile_rects",
           "effective_scene", "task_key", "plan_frames", "plan_tiles", "plan_sweep",
           "BaseScene", "load_base"]

MAX_TASKS = 100_000


class JobError(RTCError):
    """A job that cannot be planned (bad frames, tiles, sweep or overrides)."""


@dataclass
class Task:
    name: str
    """Unique within the job, e.g. ``frame_0001``, ``tile_r0_c1``, ``sweep_003``."""
    out: str
    """Absolute output path."""
    overrides: tuple
    """((dotted path, value), ...) applied to the scene dict, in order."""
    key: str
    """SHA-256 hex of everything that determines the output (:func:`task_key`)."""
    border: tuple | None = None
    """(x0, y0, x1, y1) pixels, top-left origin, half-open; None = the whole image."""
    labels: dict = field(default_factory=dict)
    """What varies in this task: {"frame": 12}, {"row": 0, "col": 1}, {field: value, ...}."""


@dataclass
class Job:
    kind: str
    """"frames", "tiles" or "sweep"."""
    scene: str
    out_dir: str
    fmt: str
    width: int
    height: int
    tasks: list
    base_overrides: tuple = ()
    grid: tuple | None = None
    """Tiles: (cols, rows). Sweep: the number of values per key."""
    sweep: list = field(default_factory=list)
    """Sweep: [(key, [values]), ...]."""
    final: str | None = None
    """The still (tiles) or the contact sheet (sweep); None for frames."""

    def manifest(self) -> dict:
        return {"kind": self.kind, "scene": self.scene, "format": self.fmt,
                "width": self.width, "height": self.height, "grid": self.grid,
                "base_overrides": [list(o) for o in self.base_overrides],
                "sweep": [[k, list(v)] for k, v in self.sweep], "final": self.final,
                "tasks": [{"name": t.name, "out": t.out, "key": t.key, "border": t.border,
                           "labels": t.labels, "overrides": [list(o) for o in t.overrides]}
                          for t in self.tasks]}


# ---------------------------------------------------------------------------
# command-line values
# ---------------------------------------------------------------------------

def parse_frames(text: str) -> list:
    """``"1-240"``, ``"1,5,10-20"``, ``"1-240:4"`` (every 4th) → sorted unique frame numbers."""
    frames = set()
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(-?\d+)(?:\s*-\s*(-?\d+)(?:\s*:\s*(\d+))?)?", part)
        if not m:
            raise ValueError(f"{text!r} is not a frame list (e.g. 1-240, 1,5,10-20 or 1-240:4)")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        step = int(m.group(3)) if m.group(3) else 1
        if b < a:
            raise ValueError(f"{part!r}: the range ends before it starts")
        if step < 1:
            raise ValueError(f"{part!r}: the step must be ≥ 1")
        if (b - a) // step + 1 + len(frames) > MAX_TASKS:
            raise ValueError(f"{text!r}: more than {MAX_TASKS} frames")
        frames.update(range(a, b + 1, step))
    return sorted(frames)


def parse_tiles(text: str) -> tuple:
    """``"4x4"`` → (cols, rows), each 1..256."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", str(text))
    if not m:
        raise ValueError(f"{text!r} is not COLSxROWS (e.g. 4x4)")
    cols, rows = int(m.group(1)), int(m.group(2))
    if not (1 <= cols <= 256 and 1 <= rows <= 256):
        raise ValueError(f"{text!r}: columns and rows must be 1..256")
    return cols, rows


def tile_rects(width: int, height: int, cols: int, rows: int) -> list:
    """[(row, col, (x0, y0, x1, y1)), ...] covering width × height exactly (row 0 at the top).

    Edges at round(k · size / n), so tiles differ in size by at most one pixel.
    """
    if cols > width or rows > height:
        raise JobError(f"--tiles {cols}x{rows}: more tiles than pixels in {width}×{height}")
    xs = [round(k * width / cols) for k in range(cols + 1)]
    ys = [round(k * height / rows) for k in range(rows + 1)]
    return [(r, c, (xs[c], ys[r], xs[c + 1], ys[r + 1])) for r in range(rows) for c in range(cols)]


# ---------------------------------------------------------------------------
# scenes and keys
# ---------------------------------------------------------------------------

@dataclass
class BaseScene:
    """A scene file read once for planning: its dict and where it came from."""

    path: str
    data: dict
    source_dir: str


def load_base(path) -> BaseScene:
    path = pathlib.Path(path).absolute()
    scene = load_scene(path)
    return BaseScene(str(path), scene_to_dict(scene), scene.source_dir)


def effective_scene(base: BaseScene, overrides) -> Scene:
    """The scene with ``overrides`` applied and validated (errors name the field)."""
    data = copy.deepcopy(base.data)
    for path, value in overrides:
        fields.set_field(data, path, value)
    scene = scene_from_dict(data, base.path)
    scene.source_dir = base.source_dir
    return scene


def _terrain_file_stamp(scene: Scene):
    p = scene.terrain.path
    if p is None:
        return None
    path = pathlib.Path(p)
    if not path.is_absolute() and scene.source_dir:
        path = pathlib.Path(scene.source_dir) / path
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def task_key(scene: Scene, *, border=None, fmt: str = "png8") -> str:
    """SHA-256 hex of what determines a task's output.

    The scene after overrides (its dict, so comments and formatting of the
    file do not matter), the border, the format, the heightmap file's size
    and modification time (not its content: a DEM can be gigabytes), and
    :data:`~.tasks.RESULT_VERSION`. Not the render thread count (Cycles'
    result does not depend on it).
    """
    doc = {"v": RESULT_VERSION, "scene": scene_to_dict(scene),
           "border": list(border) if border else None, "format": fmt,
           "terrain_file": _terrain_file_stamp(scene)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _check_terrain_file(scene: Scene) -> None:
    p = scene.terrain.path
    if p is None:
        return
    path = pathlib.Path(p)
    if not path.is_absolute() and scene.source_dir:
        path = pathlib.Path(scene.source_dir) / path
    if not path.is_file():
        raise JobError(f"terrain.path {p!r}: {path} not found (the workers read it from there)")


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise JobError(f"--format {fmt!r}: must be one of " + ", ".join(FORMATS))
    return FORMATS[fmt][0]


def _plan_task(base, overrides, *, name, out, border=None, fmt, labels, context) -> Task:
    try:
        scene = effective_scene(base, overrides)
    except RTCError as exc:
        raise JobError(f"{context}: {exc}") from None
    return Task(name=name, out=str(out), overrides=tuple(tuple(o) for o in overrides),
                key=task_key(scene, border=border, fmt=fmt), border=border, labels=labels)


def _base_and_size(base: BaseScene, base_overrides):
    try:
        scene = effective_scene(base, base_overrides)
    except RTCError as exc:
        raise JobError(f"--set/--samples/--res: {exc}") from None
    _check_terrain_file(scene)
    return scene, scene.image.width, scene.image.height


# ---------------------------------------------------------------------------
# planners
# ---------------------------------------------------------------------------

def plan_frames(base: BaseScene, out_dir, frames, camera_path, *, fmt: str = "png8",
                base_overrides=()) -> Job:
    """One task per frame, the camera from ``camera_path`` (a ``CameraPath``)."""
    suffix = _check_format(fmt)
    if not frames:
        raise JobError("--frames: no frames")
    scene, w, h = _base_and_size(base, base_overrides)
    camera_path.check_frames(frames)
    out_dir = pathlib.Path(out_dir).absolute()
    digits = max(4, len(str(max(abs(f) for f in frames))))
    tasks = []
    for f in frames:
        cam = camera_path.camera_at(f)
        ov = list(base_overrides) + [(f"camera.{k}", float(v)) for k, v in cam.items()]
        ov += cloud_wind_overrides(scene, f)        # drifting clouds (camera_path.py)
        name = f"frame_{f:0{digits}d}" if f >= 0 else f"frame_m{-f:0{digits}d}"
        tasks.append(_plan_task(base, ov, name=name, out=out_dir / "frames" / f"{name}{suffix}",
                                fmt=fmt, labels={"frame": f}, context=f"frame {f}"))
    return Job(kind="frames", scene=base.path, out_dir=str(out_dir), fmt=fmt, width=w, height=h,
               tasks=tasks, base_overrides=tuple(base_overrides))


def plan_tiles(base: BaseScene, out_dir, cols: int, rows: int, *, fmt: str = "png16",
               base_overrides=()) -> Job:
    """COLS × ROWS border renders of one still, to be stitched into ``DIR/still.<ext>``."""
    suffix = _check_format(fmt)
    scene, w, h = _base_and_size(base, base_overrides)
    if scene.image.denoise and cols * rows > 1:
        raise JobError("--tiles: the scene has image.denoise = true; denoising works on the "
                       "whole image, so tiles would show seams — pass --set image.denoise=false")
    out_dir = pathlib.Path(out_dir).absolute()
    tasks = []
    for r, c, rect in tile_rects(w, h, cols, rows):
        name = f"tile_r{r}_c{c}"
        whole = rect == (0, 0, w, h)            # 1x1: a plain render, no border
        tasks.append(_plan_task(base, base_overrides, name=name,
                                out=out_dir / "tiles" / f"{name}{suffix}",
                                border=None if whole else rect, fmt=fmt,
                                labels={"row": r, "col": c}, context=name))
    return Job(kind="tiles", scene=base.path, out_dir=str(out_dir), fmt=fmt, width=w, height=h,
               tasks=tasks, base_overrides=tuple(base_overrides), grid=(cols, rows),
               final=str(out_dir / f"still{suffix}"))


def plan_sweep(base: BaseScene, out_dir, sweep, *, fmt: str = "png8", base_overrides=()) -> Job:
    """One task per combination of ``sweep`` = [(key, [values]), ...] (itertools.product order)."""
    suffix = _check_format(fmt)
    if not sweep:
        raise JobError("--sweep: no fields")
    keys = [k for k, _ in sweep]
    if len(set(keys)) != len(keys):
        raise JobError("--sweep: a field is given twice: " + ", ".join(keys))
    n = math.prod(len(v) for _, v in sweep)
    if n > MAX_TASKS:
        raise JobError(f"--sweep: {n} combinations (more than {MAX_TASKS})")
    scene, w, h = _base_and_size(base, base_overrides)
    out_dir = pathlib.Path(out_dir).absolute()
    digits = max(3, len(str(n - 1)))
    tasks = []
    for i, combo in enumerate(itertools.product(*[v for _, v in sweep])):
        labels = dict(zip(keys, combo))
        ov = list(base_overrides) + list(labels.items())
        name = f"sweep_{i:0{digits}d}"
        ctx = "--sweep " + ", ".join(f"{k}={v!r}" for k, v in labels.items())
        tasks.append(_plan_task(base, ov, name=name, out=out_dir / "sweep" / f"{name}{suffix}",
                                fmt=fmt, labels=labels, context=ctx))
    return Job(kind="sweep", scene=base.path, out_dir=str(out_dir), fmt=fmt, width=w, height=h,
               tasks=tasks, base_overrides=tuple(base_overrides),
               grid=tuple(len(v) for _, v in sweep), sweep=[(k, list(v)) for k, v in sweep],
               final=str(out_dir / "contact_sheet.png"))
