"""Command line: ``rtc render SCENE.toml --out OUT.png [...]`` (see ``rtc.py``).

Runs with the ``bpy`` module (``python rtc.py render ...``) and inside Blender
(``blender --background --python rtc.py -- render ...``). Subcommands are
argparse sub-parsers: add one with :func:`add_subcommand` from a hook in
:data:`SUBCOMMAND_HOOKS` (e.g. ``export-rsl``).

Contract
--------
* exit 0 on success; on bad input exit 2 (usage) or 1 (anything else) with
  exactly **one** line ``rtc: error: <reason>`` on stderr — never a
  traceback for a user error (RTCError, argparse errors, OSError);
* outputs are atomic: rendered into a hidden temporary file in the output's
  folder and ``os.replace``-d over the output on success; an existing output
  is refused unless ``--overwrite``; an interrupted or failed render leaves
  neither a temporary file nor a partial output (Ctrl-C exits 130);
* ``--save-blend FILE`` saves the built scene (before rendering) the same way;
* the PNG is 8-bit sRGB RGB, view transform Standard (``scene_setup``);
* progress lines on stdout: ``rtc: rendering: 12/50 samples (24%), elapsed
  0:03, ETA 0:09``, from Cycles' own progress reports (``render_stats``)
  plus a ticker every :data:`TICK_S` seconds that repeats the last known
  count with the elapsed time and an ETA from the measured rate (Cycles in
  background mode reports samples rarely — every ~30 s for long renders —
  so the ticker keeps the user informed in between); before the first
  sample the ticker prints ``rtc: preparing: <Cycles' current step>``
  (scene sync, BVH, shader compilation).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import secrets
import signal
import sys
import threading
import time

PROG = "rtc"
#: Seconds between ticker progress lines while rendering.
TICK_S = 5.0
EXIT_USAGE = 2
EXIT_ERROR = 1
EXIT_INTERRUPTED = 130

_SAMPLE_RE = re.compile(r"Sample (\d+)/(\d+)")
_REMAINING_RE = re.compile(r"Remaining:\s*([0-9:.]+)")


class UsageError(Exception):
    """A command-line error (reported as one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse, but errors raise :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message):
        raise UsageError(message)


def _resolution(text: str) -> tuple:
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 640x480)")
    return int(m.group(1)), int(m.group(2))


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be ≥ 1")
    return v


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="RTC Terrain from the command line.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    parser.set_defaults(_subparsers=sub)
    r = sub.add_parser("render", help="build a scene file and render it to a PNG",
                       description="Build SCENE.toml and render it with Cycles to an 8-bit sRGB PNG.")
    r.add_argument("scene", metavar="SCENE.toml", help="scene file")
    r.add_argument("--out", required=True, metavar="OUT.png", help="output PNG")
    r.add_argument("--samples", type=_positive_int, metavar="N", help="override image.samples")
    r.add_argument("--res", type=_resolution, metavar="WxH", help="override image width/height")
    r.add_argument("--save-blend", metavar="FILE", help="also save the built scene as a .blend")
    r.add_argument("--overwrite", action="store_true", help="replace existing output files")
    r.set_defaults(func=cmd_render)
    e = sub.add_parser("export-rsl", help="export RSL shader modules and a RIB scene for Aqsis",
                       description="Write turbulence.h, colour.h, bump_mapping.h, resolve_function.h, "
                                   "setting.h, terrain_shader.sl and terrain.rib into DIR.")
    from ..rsl_export.export import add_cli_arguments

    add_cli_arguments(e)
    e.set_defaults(func=cmd_export_rsl)
    pv = sub.add_parser("preview", help="write the numpy reference's top-down render and the "
                                        "coverage preview of every layer (no Cycles)",
                        description="Write REFERENCE.png (lit, tree-resolved colour, top-down) and "
                                    "one coverage PNG per layer (red = full, orange = crossover band).")
    pv.add_argument("scene", metavar="SCENE.toml", help="scene file")
    pv.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    pv.add_argument("--overwrite", action="store_true", help="replace existing output files")
    pv.set_defaults(func=cmd_preview)
    _load_optional_subcommands()
    for hook in SUBCOMMAND_HOOKS:
        hook(parser)
    return parser


#: Callables ``hook(parser)`` run by :func:`build_parser`; each adds subcommands
#: with :func:`add_subcommand` (how e.g. ``export-rsl`` plugs in).
SUBCOMMAND_HOOKS: list = []


def _load_optional_subcommands() -> None:
    """Import ``farm.cli`` (it adds itself to :data:`SUBCOMMAND_HOOKS`) when the ``farm``
    package is present (it is not in the extension zip) and dask.distributed is installed."""
    import importlib
    import importlib.util

    if importlib.util.find_spec("distributed") is None:
        return
    try:
        importlib.import_module("..farm.cli", __package__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__package__.rpartition('.')[0]}.farm":
            raise


def add_subcommand(parser, name: str, func, **kwargs) -> argparse.ArgumentParser:
    """Add subcommand ``name`` to a parser from :func:`build_parser`; returns its sub-parser.

    ``func(args) -> int`` runs it; raise :class:`UsageError` or an RTCError for
    a one-line error.
    """
    sub = parser.get_default("_subparsers")
    p = sub.add_parser(name, **kwargs)
    p.set_defaults(func=func)
    return p


# ---------------------------------------------------------------------------
# output files
# ---------------------------------------------------------------------------

def check_output(path: pathlib.Path, suffix: str, option: str, overwrite: bool) -> pathlib.Path:
    """Refuse early what would fail late: wrong suffix, missing folder, existing file."""
    if path.suffix.lower() != suffix:
        raise UsageError(f"{option} {path}: must end in {suffix}")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder")
    folder = path.parent if str(path.parent) else pathlib.Path(".")
    if not folder.is_dir():
        raise UsageError(f"{option} {path}: the folder {str(folder)!r} does not exist")
    if path.exists() and not overwrite:
        raise UsageError(f"{option} {path}: exists already (pass --overwrite to replace it)")
    return path


def temp_path(path: pathlib.Path) -> pathlib.Path:
    """A hidden temporary name beside ``path``, with the same suffix."""
    return path.with_name(f".{path.stem}.{secrets.token_hex(4)}.rtc-tmp{path.suffix}")


def _unlink(p) -> None:
    if p is None:
        return
    try:
        os.unlink(p)
    except FileNotFoundError:
        pass
    except OSError:
        pass


def commit(tmp: pathlib.Path, path: pathlib.Path, overwrite: bool) -> None:
    """Move a finished temporary file over ``path`` (re-checking the overwrite rule)."""
    if not tmp.is_file() or tmp.stat().st_size == 0:
        raise RuntimeError(f"{path}: nothing was written")
    if path.exists() and not overwrite:
        raise UsageError(f"{path}: was created meanwhile (pass --overwrite to replace it)")
    os.replace(tmp, path)


# ---------------------------------------------------------------------------
# progress and interruption
# ---------------------------------------------------------------------------

def _fmt_s(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class RenderProgress:
    """Progress lines from Cycles' ``render_stats`` reports plus a ticker thread.

    Also watches for SIGINT/SIGTERM while the render runs: Python runs signal
    handlers only between bytecodes of the main thread, which is inside
    Cycles until the render ends, so the signal's wake-up byte (``signal.
    set_wakeup_fd``) is read here instead; the temporary output is removed and
    the process exits at once (nothing has been moved into place yet).
    """

    def __init__(self, out=None, tick_s: float = TICK_S):
        self.out = out or sys.stdout
        self.tick_s = tick_s
        self.done = 0
        self.total = 0
        self.remaining = None
        self.t0 = None
        self.t_first = None
        self.t_last = None
        self.s_first = 0
        self.last_print = 0.0
        self.last_line = None
        self.rendering = False
        self.phase = "starting"
        self.cleanup_paths = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads = []
        self._rfd = self._wfd = None
        self._old_wakeup = None
        self._old_handlers = {}

    # -- Cycles' reports ------------------------------------------------------
    def on_stats(self, *args):
        try:
            text = str(args[0]) if args else ""
        except Exception:  # noqa: BLE001 - never let a report break the render
            return
        m = _SAMPLE_RE.search(text)
        if not m:
            phase = text.split("|", 1)[1].strip() if "|" in text else text.strip()
            if phase:
                self.phase = phase
            return
        done, total = int(m.group(1)), int(m.group(2))
        rem = _REMAINING_RE.search(text)
        with self._lock:
            now = time.monotonic()
            if self.t_first is None:
                self.t_first, self.s_first = now, done
            try:
                self.remaining = (rem.group(1), now) if rem else None
                if rem:
                    self._eta(now)              # parses
            except ValueError:
                self.remaining = None
            changed = (done, total) != (self.done, self.total)
            if changed:
                self.t_last = now
            self.done, self.total = done, total
        if changed and (done == total or done <= 1 or now - self.last_print >= 1.0):
            self.emit()

    def _eta(self, now: float) -> str:
        """Cycles' own "Remaining" estimate if it gave one, else the measured sample rate."""
        if self.total and self.done >= self.total:
            return "0:00"
        if self.remaining is not None:
            text, when = self.remaining
            secs = 0.0
            for part in text.split(":"):
                secs = secs * 60 + float(part)
            return _fmt_s(max(secs - (now - when), 0.0))
        if self.t_first is not None and self.done > self.s_first and self.t_last > self.t_first:
            rate = (self.done - self.s_first) / (self.t_last - self.t_first)
            return _fmt_s(max((self.total - self.done) / rate - (now - self.t_last), 0.0))
        return "?"

    def emit(self):
        now = time.monotonic()
        with self._lock:
            if not self.total:
                line = f"rtc: preparing: {self.phase}, elapsed {_fmt_s(now - self.t0)}"
                self.last_print = now
                print(line, file=self.out, flush=True)
                return
            pct = 100.0 * self.done / self.total
            line = (f"rtc: rendering: {self.done}/{self.total} samples ({pct:.0f}%), "
                    f"elapsed {_fmt_s(now - self.t0)}, ETA {self._eta(now)}")
            self.last_print = now
        print(line, file=self.out, flush=True)
        self.last_line = line

    # -- ticker and signal watcher --------------------------------------------
    def _tick(self):
        while not self._stop.wait(self.tick_s):
            if time.monotonic() - self.last_print >= self.tick_s * 0.9:
                self.emit()

    def _watch(self):
        import select

        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._rfd], [], [], 0.2)
            except (OSError, ValueError):
                return
            if not ready:
                continue
            try:
                data = os.read(self._rfd, 64)
            except OSError:
                return
            if self.rendering and any(b in (signal.SIGINT, signal.SIGTERM) for b in data):
                for p in self.cleanup_paths:
                    _unlink(p)
                print(f"{PROG}: error: interrupted (signal {data[-1]}); no output written",
                      file=sys.stderr, flush=True)
                os._exit(EXIT_INTERRUPTED)

    def __enter__(self):
        import bpy

        self.t0 = time.monotonic()
        bpy.app.handlers.render_stats.append(self.on_stats)
        if threading.current_thread() is threading.main_thread():
            try:
                self._rfd, self._wfd = os.pipe()
                os.set_blocking(self._wfd, False)
                self._old_wakeup = signal.set_wakeup_fd(self._wfd, warn_on_full_buffer=False)
                for sig in (signal.SIGINT, signal.SIGTERM):
                    self._old_handlers[sig] = signal.signal(sig, _raise_interrupt)
                t = threading.Thread(target=self._watch, name="rtc-signal-watch", daemon=True)
                t.start()
                self._threads.append(t)
            except (OSError, ValueError):
                self._rfd = self._wfd = None
        t = threading.Thread(target=self._tick, name="rtc-progress", daemon=True)
        t.start()
        self._threads.append(t)
        self.rendering = True
        return self

    def __exit__(self, *exc):
        import bpy

        self.rendering = False
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        try:
            bpy.app.handlers.render_stats.remove(self.on_stats)
        except ValueError:
            pass
        if self._wfd is not None:
            signal.set_wakeup_fd(self._old_wakeup if self._old_wakeup is not None else -1)
            for sig, h in self._old_handlers.items():
                signal.signal(sig, h)
            for fd in (self._rfd, self._wfd):
                try:
                    os.close(fd)
                except OSError:
                    pass
        return False


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


# ---------------------------------------------------------------------------
# render
# ---------------------------------------------------------------------------

def _fresh_file():
    """Start from empty data (no default cube, camera or light), preferences untouched."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True, load_ui=False)
    return bpy.context.scene


def cmd_render(args) -> int:
    from ..terrain_model.scene_io import load_scene

    out = check_output(pathlib.Path(args.out).absolute(), ".png", "--out", args.overwrite)
    blend = None
    if args.save_blend:
        blend = check_output(pathlib.Path(args.save_blend).absolute(), ".blend", "--save-blend",
                             args.overwrite)
        if blend.resolve() == out.resolve():
            raise UsageError("--save-blend and --out name the same file")
    scene_spec = load_scene(args.scene)          # RTCError → one line

    import bpy

    from ..node_groups.build import build_scene

    bpy_scene = _fresh_file()
    t0 = time.monotonic()
    result = build_scene(scene_spec, bpy_scene, samples=args.samples, resolution=args.res)
    hm = result.heightmap
    r = bpy_scene.render
    print(f"{PROG}: built {scene_spec.name!r}: terrain {hm.cols}×{hm.rows} at {hm.cell_size_m:g} m, "
          f"{len(result.plan.layers)} layers, {r.resolution_x}×{r.resolution_y} px, "
          f"{bpy_scene.cycles.samples} samples ({time.monotonic() - t0:.1f} s)", flush=True)
    for w in result.warnings:
        print(f"{PROG}: warning: {w}", flush=True)

    if blend is not None:
        tmp_blend = temp_path(blend)
        try:
            bpy.ops.wm.save_as_mainfile(filepath=str(tmp_blend), copy=True, check_existing=False,
                                        compress=True)
            commit(tmp_blend, blend, args.overwrite)
        finally:
            _unlink(tmp_blend)
        print(f"{PROG}: saved {blend}", flush=True)

    tmp = temp_path(out)
    r.filepath = str(tmp)
    r.use_file_extension = True               # the temp name already ends in .png
    progress = RenderProgress()
    progress.cleanup_paths.append(tmp)
    try:
        with progress:
            status = bpy.ops.render.render(write_still=True, scene=bpy_scene.name)
        if "FINISHED" not in status:
            raise RuntimeError(f"the render did not finish ({', '.join(sorted(status))})")
        if not tmp.is_file():
            raise RuntimeError(f"Cycles wrote no image to {tmp}")
        commit(tmp, out, args.overwrite)
    finally:
        _unlink(tmp)
    print(f"{PROG}: wrote {out} ({time.monotonic() - progress.t0:.1f} s render)", flush=True)
    return 0


def cmd_export_rsl(args) -> int:
    """``export-rsl SCENE --out DIR [--render]``: the RSL/RIB export (refuses a non-empty DIR);
    with ``--render`` every shader is compiled with aqsl and the RIB rendered with aqsis."""
    from ..terrain_model.scene_io import load_scene
    from .renderman import compile_hint, export_renderman

    def say(text):
        print(f"{PROG}: {text}", flush=True)

    result = export_renderman(load_scene(args.scene), args.out, overwrite=args.overwrite,
                              decimate=args.decimate, render=bool(getattr(args, "render", False)),
                              noise=getattr(args, "noise", "baked"), progress=say)
    if result.image is None:
        say(f"compile and render: {compile_hint(result.files)}")
    return 0


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "layer"


def cmd_preview(args) -> int:
    """``preview SCENE --out DIR``: reference render + per-layer coverage PNGs (bpy-free)."""
    from ..terrain_model import png, preview, reference, terrain
    from ..terrain_model.scene_io import load_scene

    scene = load_scene(args.scene)
    hm = terrain.load_terrain(scene)
    plan = terrain.plan_for(scene, hm)
    pts, nrm = reference.grid_points_normals(hm.heights, hm.cell_size_m)
    images = {"reference.png": preview.reference_render(plan, pts, nrm, terrain.lighting_for(scene))}
    sun = terrain.sun_direction(scene.sun.azimuth_deg, scene.sun.elevation_deg)
    cache = preview.CoverageCache(pts, nrm)
    shade = preview.hillshade(nrm, sun)
    for lp in plan.layers[1:]:
        images[f"coverage_{lp.index:02d}_{_safe_name(lp.name)}.png"] = preview.coverage_overlay(
            shade, cache.effective_mask(plan, lp.index))
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    targets = {name: check_output(out / name, ".png", "--out", args.overwrite) for name in images}
    for name, rgb in images.items():
        png.write_png(targets[name], rgb, overwrite=True)
        print(f"{PROG}: wrote {targets[name]}", flush=True)
    for w in plan.warnings:
        print(f"{PROG}: warning: {w}", flush=True)
    return 0


# ---------------------------------------------------------------------------
# entry
# ---------------------------------------------------------------------------

def _one_line(exc) -> str:
    text = " ".join(str(exc).split())
    return text or exc.__class__.__name__


def main(argv=None) -> int:
    """Run the command line; returns the exit status (never raises for user errors)."""
    from ..terrain_model.errors import RTCError

    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv))
        return int(args.func(args) or 0)
    except SystemExit as exc:                  # --help / --version
        return exc.code if isinstance(exc.code, int) else 0
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except (RTCError, OSError) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"{PROG}: error: interrupted; no output written", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a bug: still one line, with its type
        if os.environ.get("RTC_TRACEBACK"):
            raise
        print(f"{PROG}: error: internal error: {exc.__class__.__name__}: {_one_line(exc)} "
              "(set RTC_TRACEBACK=1 for the traceback)", file=sys.stderr, flush=True)
        return EXIT_ERROR
