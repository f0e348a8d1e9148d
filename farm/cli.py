"""The ``farm`` subcommand of ``rtc`` (and the internal ``farm-render`` each task runs).

:data:`FARM_COMMANDS` lists them as ``cli.commands.Command`` entries; ``rtc.py``
passes them to ``cli.main.main`` beside the extension's own commands when the
``farm`` package is present and dask.distributed is installed. Nothing heavy
is imported until a farm command runs (``rtc render`` stays as fast).

    rtc farm SCENE.toml --frames 1-240 --camera-path PATH.toml --out DIR
    rtc farm SCENE.toml --tiles 4x4 --out DIR
    rtc farm SCENE.toml --sweep image.seed=1,2,3 layers[3].conditions.min_height=10,20 --out DIR
        [--scheduler tcp://HOST:8786 | --workers N] [--set KEY=VALUE ...]
        [--samples N] [--res WxH] [--format png8|png16|exr] [--retries N]
        [--task-timeout S] [--render-threads N] [--force] [--python PATH] [--rtc PATH]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import signal
import threading

from ..cli.args import (UsageError, non_negative_int, positive_float, positive_int,
                        resolution)
from ..cli.commands import Command
from ..cli.progress import raise_interrupt
from .tasks import FORMATS

__all__ = ["FARM_COMMANDS", "FARM", "FARM_RENDER", "cmd_farm", "default_workers"]

DESCRIPTION = """\
Render an animation (one task per frame along a camera path), a tiled still
(border renders stitched losslessly) or a parameter sweep (one render per
combination, plus a labelled contact sheet) on a Dask.distributed cluster:
--scheduler ADDRESS, or a local cluster of --workers processes. Each task
renders in a fresh process and writes its output atomically with a .done
sidecar; a re-run skips complete outputs. See docs/farm.md."""


def default_workers() -> int:
    """Local workers when --workers is not given: the cores, at most 4."""
    return max(1, min(4, os.cpu_count() or 1))


def _frames(text: str) -> list:
    from .jobs import parse_frames

    try:
        return parse_frames(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _tiles(text: str) -> tuple:
    from .jobs import parse_tiles

    try:
        return parse_tiles(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _assignment(many: bool):
    def parse(text: str):
        from .fields import FieldPathError, parse_assignment

        try:
            return parse_assignment(text, many=many)
        except FieldPathError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = "KEY=VALUES" if many else "KEY=VALUE"
    return parse


def _farm_arguments(p) -> None:
    p.add_argument("scene", metavar="SCENE.toml", help="scene file (the workers read it)")
    job = p.add_mutually_exclusive_group(required=True)
    job.add_argument("--frames", type=_frames, metavar="LIST",
                     help="animation: frames such as 1-240, 1,5,10-20 or 1-240:4 "
                          "(with --camera-path)")
    job.add_argument("--tiles", type=_tiles, metavar="COLSxROWS",
                     help="tiled still, e.g. 4x4, stitched into DIR/still.png")
    job.add_argument("--sweep", nargs="+", action="extend", type=_assignment(True),
                     metavar="KEY=V1,V2",
                     help="sweep the product of these values; KEY is a dotted field path such "
                          "as sun.elevation_deg or layers[3].conditions.min_height")
    p.add_argument("--camera-path", metavar="PATH.toml",
                   help="the camera's keyframes for --frames (docs/farm.md)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://head:8786")
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help=f"local cluster size (default {default_workers()} here)")
    p.add_argument("--set", action="append", type=_assignment(False), default=[],
                   metavar="KEY=VALUE", help="override a field in every task")
    quality = p.add_mutually_exclusive_group()
    quality.add_argument("--samples", type=positive_int, metavar="N",
                         help="override image.samples")
    quality.add_argument("--max-error", type=positive_float, metavar="E",
                         help="every task renders the fewest samples whose error against a "
                              "converged render is at most E (its own probe; image.max_error)")
    quality.add_argument("--time-budget", type=positive_float, metavar="SECONDS",
                         help="every task renders the most samples that fit in SECONDS "
                              "(its own probe; image.time_budget_s)")
    quality.add_argument("--quality", choices=("draft", "preview", "final"),
                         help="a named target error for every task (image.quality: draft "
                              "0.04, preview 0.02, final 0.01)")
    p.add_argument("--engine", choices=("cycles", "eevee", "auto"),
                   help="override image.engine in every task (auto: with a target, each task's "
                        "probe measures EEVEE too)")
    p.add_argument("--res", type=resolution, metavar="WxH",
                   help="override image.width/height (for --tiles: the whole still)")
    p.add_argument("--format", choices=tuple(FORMATS),
                   help="output format (default png8; png16 for --tiles)")
    p.add_argument("--retries", type=non_negative_int, default=2, metavar="N",
                   help="extra attempts of a failed render (default 2)")
    p.add_argument("--task-timeout", type=positive_float, metavar="S",
                   help="kill (and retry) a render that takes longer")
    p.add_argument("--render-threads", type=non_negative_int, metavar="N",
                   help="Cycles threads per render; 0 = all cores (default: cores ÷ workers "
                        "for a local cluster, 0 with --scheduler)")
    p.add_argument("--force", action="store_true", help="render complete outputs again")
    p.add_argument("--python", metavar="PATH",
                   help="interpreter with bpy on the workers (default: this one)")
    p.add_argument("--rtc", metavar="PATH", help="rtc.py on the workers (default: this one)")


def _farm_render(args) -> int:
    from .render_task import cmd_farm_render

    return cmd_farm_render(args)


def _plan(args):
    from ..terrain_model.errors import RTCError
    from .camera_path import load_camera_path
    from .jobs import JobError, effective_scene, load_base, plan_frames, plan_sweep, plan_tiles

    base = load_base(args.scene)                 # RTCError → one line
    overrides = list(args.set)
    if args.samples is not None:
        overrides.append(("image.samples", args.samples))
    if args.max_error is not None:
        overrides += [("image.quality", "custom"), ("image.max_error", args.max_error)]
    if args.time_budget is not None:
        overrides += [("image.quality", "custom"), ("image.time_budget_s", args.time_budget)]
    if getattr(args, "quality", None) is not None:
        overrides += [("image.max_error", 0.0), ("image.time_budget_s", 0.0),
                      ("image.quality", args.quality)]
    if getattr(args, "engine", None) is not None:
        overrides.append(("image.engine", args.engine))
    if args.res is not None:
        overrides += [("image.width", args.res[0]), ("image.height", args.res[1])]
    if args.camera_path and args.frames is None:
        raise UsageError("--camera-path is only for --frames")
    if args.frames is not None:
        if not args.camera_path:
            raise UsageError("--frames needs --camera-path PATH.toml (the camera's keyframes; "
                             "see docs/farm.md)")
        try:
            camera = effective_scene(base, overrides).camera
        except RTCError as exc:
            raise JobError(f"--set/--samples/--res: {exc}") from None
        path = load_camera_path(args.camera_path, camera)
        return plan_frames(base, args.out, args.frames, path, fmt=args.format or "png8",
                           base_overrides=overrides)
    if args.tiles is not None:
        return plan_tiles(base, args.out, *args.tiles, fmt=args.format or "png16",
                          base_overrides=overrides)
    return plan_sweep(base, args.out, args.sweep, fmt=args.format or "png8",
                      base_overrides=overrides)


def cmd_farm(args) -> int:
    from ..terrain_model.errors import RTCError
    from .runner import connect, run_job, start_local_cluster

    out = pathlib.Path(args.out).absolute()
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: is a file, not a folder")
    if not pathlib.Path(args.scene).is_file():
        raise UsageError(f"{args.scene}: no such scene file")
    if args.python and not args.scheduler and not pathlib.Path(args.python).exists():
        raise UsageError(f"--python {args.python}: not found")
    args.out = str(out)
    job = _plan(args)
    out.mkdir(parents=True, exist_ok=True)
    workers = args.workers or default_workers()
    if args.render_threads is not None:
        threads = args.render_threads
    elif args.scheduler:
        threads = 0
    else:
        threads = max(1, (os.cpu_count() or 1) // workers)
    state = {}

    def make_client():
        if args.scheduler:
            print(f"rtc: farm: connecting to {args.scheduler}", flush=True)
            state["client"] = connect(args.scheduler)
        else:
            print(f"rtc: farm: starting a local cluster: {workers} worker process"
                  f"{'es' if workers != 1 else ''} × 1 thread, {threads or 'all'} render "
                  f"thread{'s' if threads != 1 else ''} each", flush=True)
            state["cluster"], state["client"] = start_local_cluster(workers)
        return state["client"]

    main = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, raise_interrupt) if main else None  # clean exit
    try:
        summary = run_job(job, make_client=make_client, python=args.python, rtc=args.rtc,
                          retries=args.retries, task_timeout=args.task_timeout,
                          render_threads=threads, force=args.force)
    except KeyboardInterrupt:
        done = sum(_complete(t) for t in job.tasks)
        print(f"rtc: farm: interrupted: {done} of {len(job.tasks)} outputs are complete and "
              "kept; the same command continues the job", flush=True)
        raise
    finally:
        if main:
            signal.signal(signal.SIGTERM, old_term)
        if "client" in state:
            state["client"].close()
        if "cluster" in state:
            state["cluster"].close()
    print(summary.line(), flush=True)
    if summary.failed:
        name, reason = summary.failed[0]
        raise RTCError(f"farm: {len(summary.failed)} of {summary.total} tasks failed "
                       f"(first: {name}: {reason}); run the same command again to retry them")
    if not summary.ok:
        raise RTCError(f"farm: {summary.final}: {summary.final_status}")
    return 0


def _complete(task) -> bool:
    from .tasks import is_complete

    return is_complete(task.out, task.key)


FARM = Command("farm", cmd_farm, _farm_arguments, description=DESCRIPTION,
               help="render frames, tiles or a parameter sweep on a Dask cluster")
#: Internal: what each farm task runs (one render, one process); not in ``--help``.
FARM_RENDER = Command("farm-render", _farm_render, lambda p: p.add_argument("payload"))
#: The farm's commands, for ``cli.main.main(argv, COMMANDS + FARM_COMMANDS)``.
FARM_COMMANDS = (FARM, FARM_RENDER)
