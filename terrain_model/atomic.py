"""Atomic file output, the one implementation every writer uses.

A writer gets a temporary path **beside** the target (``os.replace`` is
atomic only within one file system) that keeps the target's extension
(OpenImageIO and Cycles choose the format by it), created empty with
``O_EXCL`` so two writers never share one. When the writer is done the file
is fsync-ed and renamed over the target; on any failure it is removed and
the target is untouched. An existing target is replaced only when the
caller allows it, checked before anything is created and again just before
the rename.

Temporary names: ``.{stem}.{pid}-{12 hex}.rtc-tmp{suffix}`` (hidden; a folder:
``.{name}.{pid}-{12 hex}.rtc-tmp``): the process id lets a process that must
exit at once (a farm render whose worker died) find and remove exactly its
own temporaries (:func:`own_temps`), never another process's. Errors are :class:`OutputError` unless the
caller passes its own ``error`` type (called as ``error(path, reason,
fix)``, like :class:`~.errors.HeightmapError`).
"""

from __future__ import annotations

import contextlib
import glob
import os
import pathlib
import secrets
import shutil

from .errors import OutputError, RTCError

__all__ = ["OutputError", "atomic_output", "PendingOutput", "atomic_folder", "write_bytes", "write_text",
           "check_target", "temp_name", "own_temps", "remove_quietly", "TEMP_MARK"]

#: Every temporary file or folder name contains this (tests look for strays by it).
TEMP_MARK = ".rtc-tmp"
#: The default advice when the target exists and overwriting was not allowed.
OVERWRITE_FIX = "pass overwrite=True to replace it"


def _token() -> str:
    return f"{os.getpid()}-{secrets.token_hex(6)}"


def temp_name(path: pathlib.Path) -> pathlib.Path:
    """A fresh hidden name beside ``path`` with the same suffix (not created)."""
    return path.with_name(f".{path.stem}.{_token()}{TEMP_MARK}{path.suffix}")


def own_temps(path) -> list:
    """The temporary files this process has beside ``path`` (made by :func:`atomic_output`
    for it and not yet renamed or removed)."""
    path = pathlib.Path(os.fspath(path))
    folder = path.parent if str(path.parent) else pathlib.Path(".")
    return sorted(folder.glob(f".{glob.escape(path.stem)}.{os.getpid()}-*{TEMP_MARK}"
                              f"{glob.escape(path.suffix)}"))


def remove_quietly(path) -> None:
    """Remove a file or folder if it is there; never raises."""
    if path is None:
        return
    p = pathlib.Path(path)
    try:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            os.unlink(p)
    except OSError:
        pass


def check_target(path, overwrite: bool, *, error=OutputError,
                 overwrite_fix: str = OVERWRITE_FIX) -> pathlib.Path:
    """Refuse a target that cannot be written: missing folder, a folder, or an existing
    file without ``overwrite``. Returns the path."""
    path = pathlib.Path(os.fspath(path))
    folder = path.parent if str(path.parent) else pathlib.Path(".")
    if not folder.is_dir():
        raise error(path, f"the folder {str(folder)!r} does not exist",
                    "create the folder first or choose another path")
    if path.is_dir():
        raise error(path, "is a directory, not a file", "choose a file name")
    if path.exists() and not overwrite:
        raise error(path, "already exists; refusing to overwrite it", overwrite_fix)
    return path


def _create_temp(path: pathlib.Path, error) -> pathlib.Path:
    for _ in range(100):
        tmp = temp_name(path)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise error(path, f"cannot create a file in its folder: {exc.strerror or exc}",
                        None) from exc
        os.close(fd)
        return tmp
    raise error(path, "could not find a free temporary file name in its folder", None)


def _fsync(path: pathlib.Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit(tmp: pathlib.Path, path: pathlib.Path, overwrite: bool, error, overwrite_fix) -> None:
    if not tmp.is_file() or tmp.stat().st_size == 0:
        raise error(path, "the writer produced no data; nothing was written", None)
    if not overwrite and path.exists():
        raise error(path, "already exists (created while writing); refusing to overwrite it",
                    overwrite_fix)
    _fsync(tmp)
    os.replace(tmp, path)


class PendingOutput:
    """A temporary file beside ``path`` that becomes ``path`` on :meth:`commit` (fsync,
    re-check, rename) or disappears on :meth:`discard`: what :func:`atomic_output` does, for
    a writer that finishes later (a render running as a job of Blender's)."""

    def __init__(self, path, overwrite: bool = False, *, error=OutputError,
                 overwrite_fix: str = OVERWRITE_FIX):
        self.path = check_target(path, overwrite, error=error, overwrite_fix=overwrite_fix)
        self.overwrite, self.error, self.overwrite_fix = overwrite, error, overwrite_fix
        self.tmp = _create_temp(self.path, error)

    def commit(self) -> pathlib.Path:
        """Move the finished temporary file into place (removed on failure); the path."""
        try:
            _commit(self.tmp, self.path, self.overwrite, self.error, self.overwrite_fix)
        except RTCError:
            self.discard()
            raise
        except OSError as exc:
            self.discard()
            raise self.error(self.path, f"cannot move the finished file into place: "
                             f"{exc.strerror or exc}", None) from exc
        return self.path

    def discard(self) -> None:
        remove_quietly(self.tmp)


@contextlib.contextmanager
def atomic_output(path, overwrite: bool = False, *, error=OutputError,
                  overwrite_fix: str = OVERWRITE_FIX):
    """Yield an empty temporary file beside ``path``; fsync and rename it over ``path`` when
    the block ends without an exception (an empty file counts as a failed write).

    On any exception, or if the process is interrupted (``KeyboardInterrupt``), the
    temporary file is removed and ``path`` is left as it was; an ``OSError`` becomes
    ``error`` naming the path.
    """
    pending = PendingOutput(path, overwrite, error=error, overwrite_fix=overwrite_fix)
    try:
        yield pending.tmp
    except OSError as exc:
        pending.discard()
        raise error(pending.path, f"write failed: {exc.strerror or exc}; nothing was written",
                    None) from exc
    except BaseException:
        pending.discard()
        raise
    pending.commit()


def write_bytes(path, data: bytes, *, overwrite: bool = False, error=OutputError,
                overwrite_fix: str = OVERWRITE_FIX) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    path = pathlib.Path(os.fspath(path))
    with atomic_output(path, overwrite, error=error, overwrite_fix=overwrite_fix) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return path


def write_text(path, text: str, *, overwrite: bool = False, error=OutputError,
               overwrite_fix: str = OVERWRITE_FIX) -> pathlib.Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"), overwrite=overwrite, error=error,
                       overwrite_fix=overwrite_fix)


@contextlib.contextmanager
def atomic_folder(path, overwrite: bool = False, *, error=OutputError,
                  overwrite_fix: str = OVERWRITE_FIX):
    """Yield an empty temporary folder; its files appear in ``path`` when the block succeeds.

    A folder that does not exist yet appears whole with one rename; into an existing one
    (``overwrite`` required when it is not empty) each file is fsync-ed and moved over its
    namesake (other files there are left alone). On failure nothing of the block's output
    is left behind. Only plain files directly in the temporary folder are moved.
    """
    path = pathlib.Path(os.fspath(path))
    if path.exists() and not path.is_dir():
        raise error(path, "is a file, not a folder", "choose a folder")
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise error(path, "is not empty; refusing to overwrite its files", overwrite_fix)
    exists = path.is_dir()
    parent = path if exists else (path.parent if str(path.parent) else pathlib.Path("."))
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise error(path, f"cannot create the folder: {exc.strerror or exc}", None) from exc
    tmp = None
    for _ in range(100):
        candidate = parent / f".{path.name}.{_token()}{TEMP_MARK}"
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise error(path, f"cannot create a temporary folder: {exc.strerror or exc}",
                        None) from exc
        tmp = candidate
        break
    if tmp is None:
        raise error(path, "could not find a free temporary folder name", None)
    try:
        yield tmp
        files = sorted(p for p in tmp.iterdir() if p.is_file())
        for f in files:
            _fsync(f)
        if not exists:
            try:
                os.rename(tmp, path)          # the whole folder appears at once
                return
            except OSError:
                if not path.is_dir():
                    raise
                if any(path.iterdir()) and not overwrite:   # created meanwhile
                    raise error(path, "was created while writing; refusing to overwrite it",
                                overwrite_fix) from None
        for f in files:
            target = path / f.name
            if target.is_dir():
                raise error(target, "is a folder; cannot replace it with a file", None)
            os.replace(f, target)
    except RTCError:
        raise
    except OSError as exc:
        raise error(path, f"write failed: {exc.strerror or exc}; nothing was written",
                    None) from exc
    finally:
        remove_quietly(tmp)
