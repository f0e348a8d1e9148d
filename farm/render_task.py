"""The bpy side of a farm task: ``rtc.py farm-render PAYLOAD`` (one render, one process).

Why a fresh process per task, not bpy inside the Dask worker:

* **crashes stay in the task** — a segfault, an out-of-memory kill or a
  hung Cycles render ends this process; the worker survives, sees a failed
  ``subprocess.run`` and Dask retries the task (``retries=``), on any worker;
* **no state leaks between tasks** — every render starts from
  ``read_homefile(use_empty=True)`` in a new interpreter (no accumulating
  datablocks, handlers, caches or memory fragmentation);
* **bpy wants the main thread** — Dask runs tasks in a worker thread, and
  Blender's operators (``render.render``) are not meant for that; here the
  render runs in the main thread of its own process;
* the worker itself imports no bpy (stays small and responsive: heartbeats
  continue during a long render).

The cost is Blender's start-up, about 2 s a task on this machine
(``benchmarks/bench_farm.py`` measures it), small against production renders.

The process:

1. watches the worker that started it (the pipe its result goes to, and its
   parent pid): if the worker dies (killed node, ``kill -9``), the render is
   abandoned at once — temporary file removed, a line in the job log —
   rather than finishing as an orphan while Dask has already rescheduled the
   task elsewhere;
2. re-reads the scene file, applies the overrides and recomputes the task
   key; a key that differs from the planned one means the scene file
   changed after planning — refused;
3. skips if the output is already complete (``tasks.is_complete``) unless
   ``force``;
4. builds the scene (``build_scene``), sets the output format, the border
   (``render.use_border`` + ``use_crop_to_border``) and the thread count,
   renders into a temporary file beside the output, checks its size, moves it
   into place and writes the ``.done`` sidecar;
5. prints one JSON line on its real stdout (Blender's own chatter goes to
   /dev/null): ``{"status": "rendered" | "skipped", "seconds": ...}``.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import select
import stat
import sys
import threading
import time

from ..cli.args import UsageError
from ..cli.progress import RenderProgress
from ..terrain_model.atomic import own_temps, remove_quietly
from ..terrain_model.errors import RTCError
from . import tasks as _tasks
from .jobs import FORMATS, effective_scene, load_base, task_key

__all__ = ["render_payload", "cmd_farm_render", "ParentWatch"]

#: Exit status of a render abandoned because its worker died.
EXIT_ORPHANED = 3


class ParentWatch:
    """Abandon the process when the worker that started it goes away.

    Two signs, checked every ``period_s``: the result pipe (our stdout, read
    by the worker's ``subprocess.run``) reports an error — its reading end
    closed, which also catches a worker that died before this process got
    this far — or the parent process id changed (re-parented).
    """

    def __init__(self, period_s: float = 0.25, log=None, name=None, pipe_fd: int | None = None):
        self.ppid = os.getppid()
        self.period_s = period_s
        self.cleanup_outputs = []
        self.log = log
        self.name = name
        self._poll = None
        if pipe_fd is not None:
            try:
                if stat.S_ISFIFO(os.fstat(pipe_fd).st_mode):
                    self._poll = select.poll()
                    self._poll.register(pipe_fd, 0)     # only POLLERR / POLLHUP / POLLNVAL
            except (OSError, AttributeError):
                self._poll = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rtc-farm-parent", daemon=True)

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()

    def orphaned(self) -> str | None:
        """Why this process is orphaned, or None."""
        if self._poll is not None:
            try:
                if self._poll.poll(0):
                    return "the worker closed the result pipe (it is gone)"
            except OSError:
                pass
        if os.getppid() != self.ppid:
            return f"worker process {self.ppid} is gone"
        return None

    def _run(self):
        while not self._stop.wait(self.period_s):
            reason = self.orphaned()
            if reason and not self._stop.is_set():
                self._remove_temps()
                _tasks.append_log(self.log, task=self.name, status="abandoned", reason=reason)
                self._remove_temps()        # one Cycles may have written meanwhile
                os._exit(EXIT_ORPHANED)

    def _remove_temps(self):
        """Remove this process's temporaries of every registered output: found by name
        (:func:`~..terrain_model.atomic.own_temps`), so one created a moment ago counts too."""
        for out in list(self.cleanup_outputs):
            for tmp in own_temps(out):
                remove_quietly(tmp)


def _expected_size(payload, scene) -> tuple:
    b = payload.get("border")
    if b:
        return b[2] - b[0], b[3] - b[1]
    return scene.image.width, scene.image.height


def _set_format(r, fmt: str) -> None:
    s = r.image_settings
    if fmt == "png8":
        return                                  # setup_render's 8-bit sRGB PNG
    if fmt == "png16":
        s.file_format = "PNG"
        s.color_mode = "RGB"
        s.color_depth = "16"
        return
    if fmt == "exr":
        s.file_format = "OPEN_EXR"
        s.color_mode = "RGB"
        s.color_depth = "32"
        s.exr_codec = "ZIP"
        return
    raise UsageError(f"format {fmt!r}: must be one of " + ", ".join(FORMATS))


def _check_image(path: pathlib.Path, size: tuple) -> None:
    """The file Blender wrote has the expected size (a crop that went wrong is caught here)."""
    try:
        import OpenImageIO as oiio
    except ImportError:                         # the worker has no OIIO: trust Blender
        return
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise RuntimeError(f"{path}: Cycles wrote an unreadable image ({oiio.geterror()})")
    try:
        spec = inp.spec()
        got = (spec.width, spec.height)
    finally:
        inp.close()
    if got != tuple(size):
        raise RuntimeError(f"{path}: the render is {got[0]}×{got[1]}, "
                           f"expected {size[0]}×{size[1]}")


def render_payload(payload: dict, *, watch: ParentWatch | None = None) -> dict:
    """Run one task in this process (imports bpy); returns the result dict."""
    t0 = time.monotonic()
    out = pathlib.Path(payload["out"])
    fmt = payload.get("format", "png8")
    if out.suffix.lower() != FORMATS.get(fmt, ("?",))[0]:
        raise UsageError(f"{out}: must end in {FORMATS.get(fmt, ('?',))[0]} for format {fmt!r}")
    base = load_base(payload["scene"])           # RTCError → one line
    scene = effective_scene(base, payload.get("overrides", ()))
    border = tuple(payload["border"]) if payload.get("border") else None
    key = task_key(scene, border=border, fmt=fmt)
    if payload.get("key") and key != payload["key"]:
        raise RTCError(f"{payload['scene']}: the scene (or its heightmap) changed after the job "
                       "was planned; run the farm command again")
    log, name = payload.get("log"), payload.get("name", out.stem)
    if not payload.get("force") and _tasks.is_complete(out, key):
        _tasks.append_log(log, task=name, status="skipped")
        return {"status": "skipped", "seconds": time.monotonic() - t0}
    if not out.parent.is_dir():
        out.parent.mkdir(parents=True, exist_ok=True)

    from ..node_groups.build import build_scene
    from ..node_groups.render_file import fresh_scene, render_to_file

    bpy_scene = fresh_scene()
    t_build = time.monotonic()
    build_scene(scene, bpy_scene)
    r = bpy_scene.render
    _set_format(r, fmt)
    if border:
        from .tasks import border_fractions

        r.use_border = True
        r.use_crop_to_border = True
        (r.border_min_x, r.border_max_x,
         r.border_min_y, r.border_max_y) = border_fractions(border, r.resolution_x, r.resolution_y)
    threads = int(payload.get("threads") or 0)
    if threads > 0:
        r.threads_mode = "FIXED"
        r.threads = threads
    from ..node_groups.probe import choose_samples

    # a target error or time budget: this task's own probe (of its tile, with its threads)
    choice = choose_samples(bpy_scene, *scene.image.target(), engine=scene.image.engine)
    progress = RenderProgress(out=io.StringIO(), tick_s=3600.0)
    size = _expected_size(payload, scene)

    def on_temp(tmp):
        progress.cleanup_paths.append(tmp)

    if watch is not None:
        watch.cleanup_outputs.append(out)       # before its temporary exists
    t_render = time.monotonic()
    render_to_file(bpy_scene, out, overwrite=True, around=progress, on_temp=on_temp,
                   check=lambda tmp: _check_image(tmp, size))
    t_end = time.monotonic()
    info = {"name": name, "format": fmt, "border": list(border) if border else None,
            "width": size[0], "height": size[1], "build_s": round(t_render - t_build, 3),
            "render_s": round(t_end - t_render, 3), "total_s": round(t_end - t0, 3),
            "samples": int(bpy_scene.cycles.samples)}
    if choice is not None:
        info.update(predicted_s=round(choice.seconds, 3), predicted_error=round(choice.error, 5))
    _tasks.write_done(out, key, **info)
    _tasks.append_log(log, task=name, status="rendered", seconds=round(t_end - t0, 3))
    return {"status": "rendered", "seconds": t_end - t0, **info}


def cmd_farm_render(args) -> int:
    """``rtc farm-render PAYLOAD`` (internal: what each farm task runs)."""
    try:
        payload = json.loads(args.payload)
    except ValueError as exc:
        raise UsageError(f"farm-render: the payload is not JSON ({exc})") from None
    if not isinstance(payload, dict) or not {"scene", "out"} <= set(payload):
        raise UsageError("farm-render: the payload needs at least 'scene' and 'out'")
    # Blender prints to fd 1; the result line goes to the real stdout only.
    sys.stdout.flush()
    real = os.dup(1)
    watch = ParentWatch(log=payload.get("log"), name=payload.get("name"), pipe_fd=real).start()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    try:
        result = render_payload(payload, watch=watch)
    finally:
        sys.stdout.flush()
        watch.stop()
    os.write(real, (json.dumps(result, sort_keys=True) + "\n").encode())
    os.close(real)
    return 0
