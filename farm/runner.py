"""Run a planned job on Dask.distributed: submit, retry, progress, summary, then stitch or sheet.

Each task is submitted as ``subprocess.run(command, check=True, ...)`` — a
function every worker can import (the standard library), so the workers need
nothing of this package but the files on a shared path, and a worker
restarted by its nanny needs no set-up. The command is
``PYTHON rtc.py farm-render PAYLOAD`` (``render_task``): one render in a fresh
process. With ``nthreads=1`` per worker a worker runs one render at a time.

Failure handling, two separate Dask mechanisms:

* a task whose render process *fails* (exit ≠ 0: a Blender error, a crash,
  ``--task-timeout``) raises ``CalledProcessError`` on the worker; Dask runs it
  again up to ``retries`` times (``Client.submit(retries=)``), on any worker;
* a worker that *dies* mid-task (killed, out of memory, node lost) loses only
  the task it was running: the scheduler reschedules it on another worker
  (up to ``distributed.scheduler.allowed-failures`` deaths, default 3, then
  ``KilledWorker``) and the nanny starts a new worker process. Results of
  finished tasks are fetched as they complete and their futures released, so
  the scheduler never recomputes them; the render process of the dead worker
  notices it is orphaned and abandons its render.

Re-running a job is cheap: complete outputs (``tasks.is_complete``) are
skipped on the client before anything is submitted (no cluster is started
when nothing is left), and again inside the task (a retried or duplicated
task whose output appeared meanwhile does not render twice).
"""

from __future__ import annotations

import json
import logging
import pathlib
import secrets
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from ..cli.progress import format_duration
from ..terrain_model.atomic import write_text
from . import tasks as _tasks

__all__ = ["Summary", "run_job", "start_local_cluster", "connect", "pending_tasks",
           "default_rtc", "task_payload", "failure_reason", "TICK_S"]

#: Seconds between progress lines while nothing completes.
TICK_S = 10.0
PROG = "rtc: farm"


def default_rtc() -> str:
    """This checkout's ``rtc.py`` (the workers must see the same path)."""
    return str(pathlib.Path(__file__).resolve().parents[1] / "rtc.py")


@dataclass
class Summary:
    total: int = 0
    rendered: int = 0
    skipped: int = 0
    failed: list = field(default_factory=list)
    """[(task name, one-line reason), ...]"""
    wall_s: float = 0.0
    final: str | None = None
    final_status: str | None = None
    """"written", "complete already", or why it was not made."""
    results: dict = field(default_factory=dict)
    """task name → the render process's result dict (or {"status": "skipped"})."""

    @property
    def ok(self) -> bool:
        return not self.failed and self.final_status in (None, "written", "complete already")

    def line(self) -> str:
        text = (f"{PROG}: summary: {self.total} tasks in {format_duration(self.wall_s)}: "
                f"{self.rendered} rendered, {self.skipped} skipped, {len(self.failed)} failed")
        if self.final:
            text += f"; {pathlib.Path(self.final).name}: {self.final_status}"
        return text


def start_local_cluster(workers: int, *, quiet: bool = True):
    """(cluster, client): a LocalCluster of ``workers`` processes with one thread each.

    ``quiet``: Dask's own log lines are silenced (a failed task is reported by
    :func:`run_job` in one line; Dask would add its traceback on stderr).
    """
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           dashboard_address=":0",
                           silence_logs=logging.CRITICAL if quiet else logging.WARNING)
    client = Client(cluster)
    return cluster, client


def connect(address: str, timeout: float = 30.0):
    """A client of the scheduler at ``address`` (e.g. ``tcp://head:8786``)."""
    from distributed import Client

    return Client(address, timeout=timeout)


def pending_tasks(job, force: bool = False) -> list:
    """The tasks whose outputs are not complete (all of them with ``force``)."""
    return list(job.tasks) if force else [t for t in job.tasks
                                          if not _tasks.is_complete(t.out, t.key)]


def task_payload(job, task, *, threads: int = 0, force: bool = False) -> dict:
    return {"scene": job.scene, "overrides": [list(o) for o in task.overrides], "out": task.out,
            "format": job.fmt, "border": list(task.border) if task.border else None,
            "key": task.key, "threads": int(threads), "force": bool(force),
            "log": str(pathlib.Path(job.out_dir) / "farm-log.jsonl"), "name": task.name}


def failure_reason(exc) -> str:
    """One line for a failed task (the render process's ``rtc: error:`` line when there is one)."""
    if isinstance(exc, subprocess.CalledProcessError):
        lines = [ln.strip() for ln in (exc.stderr or "").splitlines() if ln.strip()]
        errs = [ln for ln in lines if ln.startswith("rtc: error:")]
        if errs:
            return errs[-1][len("rtc: error:"):].strip()
        if exc.returncode < 0:
            return f"the render process was killed by signal {-exc.returncode}"
        tail = lines[-1] if lines else ""
        return f"the render process exited with status {exc.returncode}" + (f": {tail}" if tail
                                                                             else "")
    if isinstance(exc, subprocess.TimeoutExpired):
        return f"the render took longer than --task-timeout {exc.timeout:g} s"
    name = exc.__class__.__name__
    if name == "KilledWorker":
        return "every worker that ran it died (distributed.scheduler.allowed-failures)"
    text = " ".join(str(exc).split())
    return f"{name}: {text}" if text else name


def _write_manifest(job) -> None:
    out = pathlib.Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "job.json", json.dumps(job.manifest(), indent=1) + "\n", overwrite=True)


class _Progress:
    def __init__(self, total: int, echo, tick_s: float):
        self.total = total
        self.echo = echo
        self.tick_s = tick_s
        self.t0 = time.monotonic()
        self.rendered = self.skipped = self.failed = 0
        self.pre_skipped = 0
        self.last = time.monotonic()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._tick, name="rtc-farm-progress", daemon=True)

    @property
    def done(self) -> int:
        return self.rendered + self.skipped + self.failed

    def line(self) -> str:
        now = time.monotonic()
        ran = self.done - self.pre_skipped
        left = self.total - self.done
        if left == 0:
            eta = "0:00"
        elif ran > 0:
            eta = format_duration((now - self.t0) / ran * left)
        else:
            eta = "?"
        return (f"{PROG}: {self.done}/{self.total} tasks ({self.rendered} rendered, "
                f"{self.skipped} skipped, {self.failed} failed), elapsed {format_duration(now - self.t0)}, "
                f"ETA {eta}")

    def emit(self):
        with self._lock:
            self.last = time.monotonic()
            self.echo(self.line())

    def _tick(self):
        while not self._stop.wait(min(1.0, self.tick_s)):
            if time.monotonic() - self.last >= self.tick_s:
                self.emit()

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=2.0)
        return False


def run_job(job, client=None, *, make_client=None, python: str | None = None,
            rtc: str | None = None, retries: int = 2, task_timeout: float | None = None,
            render_threads: int = 0, force: bool = False, echo=None, tick_s: float = TICK_S,
            on_submitted=None) -> Summary:
    """Run ``job`` (from ``jobs.plan_*``) and finish it (stitch / contact sheet).

    Parameters
    ----------
    client : distributed.Client, optional
        Where to run. Or ``make_client()`` is called — only if something is
        left to render — and the client it returns is used.
    python, rtc : str, optional
        The interpreter (with bpy) and ``rtc.py`` the workers run; default
        this process's ``sys.executable`` and this checkout's ``rtc.py``.
    retries : int
        Extra attempts for a task whose render process fails.
    task_timeout : float, optional
        Seconds before a render process is killed (then retried).
    render_threads : int
        Cycles threads per render; 0 = all cores of the worker's machine.
    force : bool
        Render every task again, complete or not.
    echo : callable
        Receives each progress line (default: print to stdout, flushed).
    on_submitted : callable, optional
        ``on_submitted(client, futures)`` right after submission (tests use it
        to kill a worker mid-job).
    """
    echo = echo or (lambda s: print(s, flush=True))
    python = python or sys.executable
    rtc = rtc or default_rtc()
    t0 = time.monotonic()
    _write_manifest(job)
    todo = pending_tasks(job, force)
    summary = Summary(total=len(job.tasks), final=job.final)
    progress = _Progress(len(job.tasks), echo, tick_s)
    progress.skipped = progress.pre_skipped = len(job.tasks) - len(todo)
    summary.skipped = progress.skipped
    todo_names = {t.name for t in todo}
    for t in job.tasks:
        if t.name not in todo_names:
            summary.results[t.name] = {"status": "skipped"}
    echo(f"{PROG}: {job.kind}: {len(job.tasks)} tasks, {len(todo)} to render, "
         f"{len(job.tasks) - len(todo)} complete already; out {job.out_dir}")
    if todo:
        if client is None:
            if make_client is None:
                raise ValueError("run_job needs a client or make_client")
            client = make_client()
        _run_tasks(job, todo, client, summary, progress, python=python, rtc=rtc,
                   retries=retries, task_timeout=task_timeout, render_threads=render_threads,
                   force=force, on_submitted=on_submitted)
    summary.rendered, summary.skipped = progress.rendered, progress.skipped
    _finish(job, summary, echo)
    summary.wall_s = time.monotonic() - t0
    return summary


def _workers(client) -> int:
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - only for the message
        return 0


def _run_tasks(job, todo, client, summary, progress, *, python, rtc, retries, task_timeout,
               render_threads, force, on_submitted):
    from distributed import as_completed

    n = _workers(client)
    progress.echo(f"{PROG}: submitting {len(todo)} tasks to {client.scheduler.address} "
                  f"({n} worker{'s' if n != 1 else ''}" + (", waiting for workers" if not n else "")
                  + f"; retries {retries})")
    token = secrets.token_hex(3)
    futures = {}
    for i, task in enumerate(todo):
        cmd = _tasks.command(task_payload(job, task, threads=render_threads, force=force),
                             python, rtc)
        fut = client.submit(subprocess.run, cmd, check=True, capture_output=True, text=True,
                            timeout=task_timeout, stdin=subprocess.DEVNULL,
                            key=f"rtc-farm-{task.name}-{token}", retries=retries,
                            priority=len(todo) - i)
        futures[fut] = task
    if on_submitted is not None:
        on_submitted(client, list(futures))
    with progress:
        try:
            for fut in as_completed(list(futures)):
                task = futures.pop(fut)
                if fut.status == "finished":
                    proc = fut.result()
                    try:
                        result = json.loads(proc.stdout.strip().splitlines()[-1])
                    except (ValueError, IndexError):
                        result = {"status": "rendered"}
                    summary.results[task.name] = result
                    if result.get("status") == "skipped":
                        progress.skipped += 1
                    else:
                        progress.rendered += 1
                else:
                    try:
                        exc = fut.exception()
                    except Exception as e:  # noqa: BLE001 - cancelled futures raise here
                        exc = e
                    reason = failure_reason(exc)
                    summary.failed.append((task.name, reason))
                    summary.results[task.name] = {"status": "failed", "reason": reason}
                    progress.failed += 1
                    progress.echo(f"{PROG}: {task.name} failed: {reason}")
                del fut                          # release: never recomputed after a worker loss
                progress.emit()
        except BaseException:
            client.cancel(list(futures))
            raise


def _finish(job, summary, echo) -> None:
    if job.kind == "tiles":
        from .stitch import stitch_job

        if summary.failed:
            summary.final_status = f"not stitched ({len(summary.failed)} tiles failed)"
            return
        summary.final_status = stitch_job(job)
        echo(f"{PROG}: still {job.final}: {summary.final_status}")
    elif job.kind == "sweep":
        from .contact_sheet import sheet_for_job

        summary.final_status = sheet_for_job(job, failed={n for n, _ in summary.failed})
        echo(f"{PROG}: contact sheet {job.final}: {summary.final_status}")
