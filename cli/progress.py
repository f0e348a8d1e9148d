"""Progress lines while Cycles renders, and a clean exit on Ctrl-C / SIGTERM.

``rtc: rendering: 12/50 samples (24%), elapsed 0:03, ETA 0:09`` from Cycles' own
progress reports (``render_stats``) plus a ticker every :data:`TICK_S` seconds that
repeats the last known count with the elapsed time and an ETA from the measured
rate (Cycles in background mode reports samples rarely — every ~30 s for long
renders — so the ticker keeps the user informed in between); before the first
sample the ticker prints ``rtc: preparing: <Cycles' current step>`` (scene sync,
BVH, shader compilation).
"""

from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time

from ..terrain_model.atomic import remove_quietly
from .args import EXIT_INTERRUPTED, PROG

__all__ = ["TICK_S", "RenderProgress", "format_duration", "raise_interrupt"]

#: Seconds between ticker progress lines while rendering.
TICK_S = 5.0

_SAMPLE_RE = re.compile(r"Sample (\d+)/(\d+)")
_REMAINING_RE = re.compile(r"Remaining:\s*([0-9:.]+)")


def format_duration(seconds: float) -> str:
    """``75`` → ``"1:15"``, ``3725`` → ``"1:02:05"`` (seconds, rounded; never negative)."""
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
            return format_duration(max(secs - (now - when), 0.0))
        if self.t_first is not None and self.done > self.s_first and self.t_last > self.t_first:
            rate = (self.done - self.s_first) / (self.t_last - self.t_first)
            return format_duration(max((self.total - self.done) / rate - (now - self.t_last), 0.0))
        return "?"

    def emit(self):
        now = time.monotonic()
        with self._lock:
            if not self.total:
                line = f"rtc: preparing: {self.phase}, elapsed {format_duration(now - self.t0)}"
                self.last_print = now
                print(line, file=self.out, flush=True)
                return
            pct = 100.0 * self.done / self.total
            line = (f"rtc: rendering: {self.done}/{self.total} samples ({pct:.0f}%), "
                    f"elapsed {format_duration(now - self.t0)}, ETA {self._eta(now)}")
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
                    remove_quietly(p)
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
                    self._old_handlers[sig] = signal.signal(sig, raise_interrupt)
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


def raise_interrupt(signum, frame):
    """A signal handler that turns SIGTERM (or SIGINT) into ``KeyboardInterrupt``."""
    raise KeyboardInterrupt(f"signal {signum}")
