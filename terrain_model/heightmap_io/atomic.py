"""Atomic file output: write to a temporary file beside the target, rename on success.

Every heightmap writer goes through :func:`atomic_output`, so a failed write
(bad value, full disk, an exception anywhere) never leaves a partial file or
a stray temporary behind, and an existing file is replaced only when the
caller said ``overwrite=True``.

The temporary file lives in the target's folder (``os.replace`` is atomic
only within one file system) and keeps the target's extension, because some
writers (OpenImageIO) choose the file format by extension.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import secrets

from ..errors import HeightmapError

__all__ = ["atomic_output", "atomic_write_bytes"]


def _check_target(path: pathlib.Path, overwrite: bool) -> None:
    folder = path.parent
    if not folder.is_dir():
        raise HeightmapError(
            path, f"the folder {str(folder)!r} does not exist", "create the folder first or choose another path"
        )
    if path.is_dir():
        raise HeightmapError(path, "is a directory, not a file", "choose a file name")
    if path.exists() and not overwrite:
        raise HeightmapError(
            path, "already exists; refusing to overwrite it", "pass overwrite=True to replace it"
        )


def _create_temp(path: pathlib.Path) -> pathlib.Path:
    """Create an empty temporary file beside ``path`` (mode 0o666 minus umask)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(6)}.tmp{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise HeightmapError(path, f"cannot create a file in its folder: {exc.strerror or exc}") from exc
        os.close(fd)
        return tmp
    raise HeightmapError(path, "could not find a free temporary file name in its folder")


def _remove_quietly(tmp: pathlib.Path) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
    except OSError:
        pass


@contextlib.contextmanager
def atomic_output(path, overwrite: bool = False):
    """Yield a temporary path in ``path``'s folder; rename it over ``path`` on success.

    On any exception inside the ``with`` block the temporary file is removed
    and the exception propagates (an ``OSError`` is turned into a
    :class:`HeightmapError`); ``path`` is left untouched. Refuses (before
    anything is created) when ``path`` exists and ``overwrite`` is false.
    """
    path = pathlib.Path(os.fspath(path))
    _check_target(path, overwrite)
    tmp = _create_temp(path)
    try:
        yield tmp
        if not tmp.is_file():
            raise HeightmapError(path, "the writer produced no file")
        # Re-check: someone may have created the target meanwhile.
        if not overwrite and path.exists():
            raise HeightmapError(
                path, "already exists (created while writing); refusing to overwrite it",
                "pass overwrite=True to replace it",
            )
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise HeightmapError(path, f"cannot move the finished file into place: {exc.strerror or exc}") from exc
    except OSError as exc:
        _remove_quietly(tmp)
        raise HeightmapError(path, f"write failed: {exc.strerror or exc}; nothing was written") from exc
    except BaseException:
        _remove_quietly(tmp)
        raise


def atomic_write_bytes(path, data: bytes, *, overwrite: bool = False) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`); return the path."""
    path = pathlib.Path(os.fspath(path))
    with atomic_output(path, overwrite=overwrite) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return path
