"""Run the real Aqsis 1.8 on an export: find it, compile every shader, render, check the logs.

Aqsis's exit codes lie (a missing include, a missing shader, a RIB parse
error all exit 0), so every step here judges by what the tools print:
a compile succeeds when ``aqsl`` exits 0, writes a non-empty ``.slx`` and
prints no ``error``, ``warning`` or ``Unresolved function``; a render
succeeds when ``aqsis`` prints no ``ERROR``/``WARNING``/``CRITICAL`` line,
exits 0 and writes the image. Anything else raises :class:`AqsisError`
with the offending lines.

Where Aqsis is looked for (:func:`find_aqsis`): the prefix named by
``RTC_AQSIS`` (``$RTC_AQSIS/bin/aqsl``), then ``PATH``, then
``/tmp/aqsis-prefix`` (where ``shared/tools/build-aqsis.sh`` installs it).

The render runs in a private folder inside the export folder (Aqsis writes
every output relative to its working folder: the shadow map, the image and
the AOVs); only when it is clean are the images moved into the export
folder, each with one rename — so an interrupted or failed render leaves
the previous images untouched and no half-written file.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import shutil
import subprocess
import tempfile
import time

from ..terrain_model.atomic import atomic_output
from ..terrain_model.errors import PathError
from . import pixel_filter as _pixel_filter

__all__ = ["AqsisTools", "AqsisError", "AqsisRender", "find_aqsis", "HOW_TO_GET", "render_export",
           "compile_shader", "compile_shaders", "render_rib", "problem_lines"]

#: Where build-aqsis.sh installs by default.
DEFAULT_PREFIX = "/tmp/aqsis-prefix"
HOW_TO_GET = ("build it with shared/tools/build-aqsis.sh (Aqsis 1.8.4 from source, about 7 min; "
              "see docs/aqsis.md), then put its bin/ on PATH or set RTC_AQSIS to its prefix")

_BAD_COMPILE = re.compile(r"error|warning|unresolved function", re.IGNORECASE)
_BAD_RENDER = re.compile(r"\b(ERROR|WARNING|CRITICAL|SEVERE)\b")


class AqsisError(PathError):
    """Aqsis is missing, or a compile or render printed a problem.

    ``path`` is the file concerned, ``reason`` what went wrong, ``lines`` the
    tool's offending output lines (at most 20)."""

    def __init__(self, path, reason: str, lines=(), fix: str | None = None):
        self.lines = list(lines)[:20]
        super().__init__(path, reason, fix)

    def _message(self, fix) -> str:
        shown = (": " + " | ".join(s.strip() for s in self.lines[:3])) if self.lines else ""
        return f"{self.path}: {self.reason}{shown}" + (f" ({fix})" if fix else "")


@dataclasses.dataclass(frozen=True)
class AqsisTools:
    """Paths of ``aqsl`` and ``aqsis`` (and where they were found)."""

    aqsl: str
    aqsis: str
    found_by: str

    def version(self) -> str:
        out = subprocess.run([self.aqsis, "-version"], capture_output=True, text=True, timeout=30)
        return (out.stdout or out.stderr).strip().splitlines()[0] if (out.stdout or out.stderr) else ""


@dataclasses.dataclass(frozen=True)
class AqsisRender:
    """What :func:`render_rib` made: the images moved into the folder, and the time taken."""

    images: tuple
    seconds: float
    log: str


def find_aqsis(env=None) -> AqsisTools | None:
    """The Aqsis tools, or None when not found (``RTC_AQSIS`` prefix, ``PATH``, /tmp/aqsis-prefix)."""
    env = os.environ if env is None else env
    prefix = env.get("RTC_AQSIS", "").strip()
    if prefix:
        tools = _in_prefix(prefix, "RTC_AQSIS")
        if tools:
            return tools
    aqsl, aqsis = shutil.which("aqsl", path=env.get("PATH")), shutil.which("aqsis", path=env.get("PATH"))
    if aqsl and aqsis:
        return AqsisTools(aqsl, aqsis, "PATH")
    return _in_prefix(DEFAULT_PREFIX, DEFAULT_PREFIX)


def _in_prefix(prefix, how) -> AqsisTools | None:
    b = pathlib.Path(prefix) / "bin"
    aqsl, aqsis = b / "aqsl", b / "aqsis"
    if os.access(aqsl, os.X_OK) and os.access(aqsis, os.X_OK):
        return AqsisTools(str(aqsl), str(aqsis), how)
    return None


def require_aqsis(where) -> AqsisTools:
    """:func:`find_aqsis` or an :class:`AqsisError` naming ``where`` and how to get Aqsis."""
    tools = find_aqsis()
    if tools is None:
        raise AqsisError(where, "Aqsis (aqsl, aqsis) was not found", fix=HOW_TO_GET)
    return tools


def problem_lines(text: str, pattern=_BAD_RENDER) -> list:
    """The lines of a tool's output that report a problem."""
    return [ln for ln in text.splitlines() if pattern.search(ln)]


def compile_shader(tools: AqsisTools, source: pathlib.Path, *, timeout_s: float = 120) -> pathlib.Path:
    """``aqsl`` one ``.sl`` next to its includes into ``<stem>.slx``; return the ``.slx``."""
    source = pathlib.Path(source)
    slx = source.with_suffix(".slx")

    def error(path, reason, fix):
        return AqsisError(source, f"{slx.name}: {reason}", fix=fix)

    try:
        with atomic_output(slx, overwrite=True, error=error) as tmp:
            proc = subprocess.run([tools.aqsl, f"-I{source.parent}", str(source), "-o", str(tmp)],
                                  capture_output=True, text=True, timeout=timeout_s,
                                  cwd=str(source.parent))
            out = proc.stdout + proc.stderr
            bad = problem_lines(out, _BAD_COMPILE)
            if proc.returncode != 0 or bad or not tmp.is_file() or tmp.stat().st_size == 0:
                raise AqsisError(source, f"aqsl failed (exit {proc.returncode})",
                                 bad or out.strip().splitlines()[-5:] or ["no .slx was written"])
        return slx
    except subprocess.TimeoutExpired:
        raise AqsisError(source, f"aqsl took longer than {timeout_s:g} s") from None


def compile_shaders(tools: AqsisTools, folder, names) -> list:
    """Compile every ``.sl`` of ``names`` in ``folder``; return the ``.slx`` paths."""
    folder = pathlib.Path(folder)
    return [compile_shader(tools, folder / n) for n in names if n.endswith(".sl")]


def render_rib(tools: AqsisTools, folder, rib_name: str, images, *, timeout_s: float = 3600,
               progress=None) -> AqsisRender:
    """Render ``folder/rib_name`` with ``aqsis``; move ``images`` (names it writes) into ``folder``.

    Shaders are found in ``folder`` (then Aqsis's own). Runs in a private
    folder inside ``folder``; a render that prints any ERROR or WARNING, or
    leaves out an image, raises :class:`AqsisError` and moves nothing.
    ``progress(text)`` is called once a few seconds with the elapsed time.
    """
    folder = pathlib.Path(folder).resolve()
    rib = folder / rib_name
    work = pathlib.Path(tempfile.mkdtemp(prefix=".rtc-aqsis-", dir=folder))
    env = dict(os.environ)
    env["AQSIS_SHADER_PATH"] = f"{folder}:@"
    env["AQSIS_TEXTURE_PATH"] = f"{work}:{folder}:@"
    t0 = time.monotonic()
    try:
        with open(work / "aqsis.log", "w+") as log:
            proc = subprocess.Popen([tools.aqsis, "-nc", str(rib)], cwd=str(work), env=env,
                                    stdout=log, stderr=subprocess.STDOUT)
            try:
                while True:
                    try:
                        proc.wait(timeout=5)
                        break
                    except subprocess.TimeoutExpired:
                        if time.monotonic() - t0 > timeout_s:
                            proc.kill()
                            proc.wait()
                            raise AqsisError(rib, f"aqsis took longer than {timeout_s:g} s") from None
                        if progress is not None:
                            progress(f"aqsis rendering {rib.name}: {time.monotonic() - t0:.0f} s")
            except BaseException:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                raise
            log.seek(0)
            text = log.read()
        seconds = time.monotonic() - t0
        bad = problem_lines(text)
        missing = [n for n in images if not (work / n).is_file() or (work / n).stat().st_size == 0]
        if proc.returncode != 0 or bad or missing:
            reason = (f"aqsis exited {proc.returncode}" if proc.returncode != 0 else
                      "aqsis reported problems" if bad else f"aqsis wrote no {', '.join(missing)}")
            raise AqsisError(rib, reason, bad or text.strip().splitlines()[-5:])
        moved = []
        for n in images:
            os.replace(work / n, folder / n)
            moved.append(folder / n)
        return AqsisRender(tuple(moved), seconds, text)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def render_export(tools: AqsisTools, folder, rib_name: str, outputs, size, *,
                  pixel_filter: str = _pixel_filter.DEFAULT_PIXEL_FILTER,
                  progress=None) -> AqsisRender:
    """Render an export's ``folder/rib_name`` into its ``outputs`` (the image, AOV ``.exr``
    names) at ``size`` = (width, height): :func:`render_rib` of what Aqsis writes for
    ``pixel_filter``, then for "cycles" ``pixel_filter.finish`` (Cycles' filter, the
    ``*_x4.exr`` pictures removed). ``seconds``: Aqsis's and the filtering."""
    say = progress or (lambda text: None)
    done = render_rib(tools, folder, rib_name, _pixel_filter.aqsis_images(outputs, pixel_filter),
                      progress=progress)
    if pixel_filter != "cycles":
        return done
    t0 = time.monotonic()
    images = _pixel_filter.finish(folder, outputs, size)
    say(f"filtered Aqsis's {_pixel_filter.SUPERSAMPLE}x picture with Cycles' Blackman-Harris "
        f"{_pixel_filter.CYCLES_FILTER_WIDTH:g} px")
    return AqsisRender(tuple(images), done.seconds + (time.monotonic() - t0), done.log)
