"""Render a built scene to an image file, and save a .blend, atomically.

The one implementation the command line (``rtc render``), the sidebar (Render
Image) and the farm's tasks use: Cycles renders into a hidden temporary file
beside the target (``terrain_model.atomic``), which is fsync-ed and renamed
over the target only when the render finished and wrote a non-empty image;
the scene's output settings are put back afterwards.
"""

from __future__ import annotations

import contextlib
import pathlib

import numpy as np

import bpy

from ..terrain_model.atomic import OVERWRITE_FIX, PendingOutput, atomic_output
from ..terrain_model.errors import OutputError

__all__ = ["IMAGE_FORMATS", "image_format_for", "fresh_scene", "render_to_file", "save_blend",
           "RenderTarget", "render_failure", "read_pixels"]

#: Blender's image format for each output extension the sidebar accepts.
IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF",
                 ".exr": "OPEN_EXR", ".bmp": "BMP"}


def image_format_for(path, *, error=OutputError) -> str:
    """Blender's file format for ``path``'s extension, or ``error`` naming the choices."""
    path = pathlib.Path(path)
    fmt = IMAGE_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise error(path, f"unsupported image extension {path.suffix.lower()!r}",
                    f"use one of {', '.join(sorted(IMAGE_FORMATS))}")
    return fmt


def fresh_scene():
    """Start from empty data (no default cube, camera or light), preferences untouched;
    returns the new file's scene."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True, load_ui=False)
    return bpy.context.scene


class RenderTarget:
    """The scene's output pointed at a temporary file beside ``path`` until :meth:`finish`
    (check the image, rename it into place) or :meth:`cancel`; both put the scene's output
    settings back. What :func:`render_to_file` does around a blocking render, for a render
    that runs as Blender's own job (the sidebar's, with progress and Esc)."""

    def __init__(self, scene, path, *, overwrite: bool = False, file_format: str | None = None,
                 error=OutputError, overwrite_fix: str = OVERWRITE_FIX):
        self.scene, self.error = scene, error
        r = scene.render
        self._saved = (r.filepath, r.use_file_extension, r.image_settings.file_format)
        self.pending = PendingOutput(path, overwrite, error=error, overwrite_fix=overwrite_fix)
        self.path = self.pending.path
        r.filepath = str(self.pending.tmp)
        r.use_file_extension = False            # the temporary name keeps the extension
        if file_format is not None:
            r.image_settings.file_format = file_format

    @property
    def tmp(self) -> pathlib.Path:
        return self.pending.tmp

    def written(self) -> bool:
        """Cycles has written a non-empty image into the temporary file."""
        return self.tmp.is_file() and self.tmp.stat().st_size > 0

    def finish(self, check=None) -> pathlib.Path:
        """The render is done: ``check(tmp)`` (may raise), then the image into place."""
        try:
            if not self.written():
                raise self.error(self.path, "Cycles wrote no image", None)
            if check is not None:
                check(self.tmp)
            return self.pending.commit()
        except BaseException:
            self.pending.discard()
            raise
        finally:
            self._restore()

    def cancel(self) -> None:
        self.pending.discard()
        self._restore()

    def _restore(self) -> None:
        r = self.scene.render
        r.filepath, r.use_file_extension = self._saved[0], self._saved[1]
        try:
            r.image_settings.file_format = self._saved[2]
        except TypeError:
            pass


def read_pixels(path) -> np.ndarray:
    """An image file's pixels as Blender loads them: float32 (h, w, 4), bottom row first
    (byte images: the stored values / 255; float images: linear). Through Blender's own
    loader, which every Blender has (OpenImageIO's Python module is not everywhere)."""
    image = bpy.data.images.load(str(path), check_existing=False)
    try:
        w, h = image.size
        px = np.empty(w * h * 4, np.float32)
        image.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(image)
    return px.reshape(h, w, 4)


def render_failure(path, exc: RuntimeError, error=OutputError):
    """The one-line error for a render Blender refused (e.g. "Out of memory")."""
    reason = " ".join(str(exc).replace("Error:", " ").split())
    return error(path, f"the render failed: {reason}",
                 "lower the image size, terrain.subdivision_render, or use "
                 'terrain.mesh = "adaptive"' if "memory" in reason.lower() else None)


def render_to_file(scene, path, *, overwrite: bool = False, file_format: str | None = None,
                   around=None, on_temp=None, check=None, error=OutputError,
                   overwrite_fix: str = OVERWRITE_FIX) -> pathlib.Path:
    """Render ``scene`` (Cycles, ``write_still``) into ``path`` atomically; returns ``path``.

    ``file_format``: Blender's format name (e.g. ``"PNG"``), or None to keep the scene's
    image settings. ``around``: a context manager entered just around the render (progress
    lines). ``on_temp(tmp)``: called with the temporary path before rendering (to remove it
    from a signal handler). ``check(tmp)``: inspects the finished image and raises if it is
    wrong. Errors name ``path`` through ``error(path, reason, fix)``.
    """
    target = RenderTarget(scene, path, overwrite=overwrite, file_format=file_format,
                          error=error, overwrite_fix=overwrite_fix)
    try:
        if on_temp is not None:
            on_temp(target.tmp)
        with (around if around is not None else contextlib.nullcontext()):
            try:
                status = bpy.ops.render.render(write_still=True, scene=scene.name)
            except RuntimeError as exc:          # Blender reports e.g. "Out of memory"
                raise render_failure(target.path, exc, error) from None
        if "FINISHED" not in status:
            raise error(target.path, f"the render did not finish ({', '.join(sorted(status))})",
                        None)
    except BaseException:
        target.cancel()
        raise
    return target.finish(check)


def save_blend(path, *, overwrite: bool = False, error=OutputError,
               overwrite_fix: str = OVERWRITE_FIX) -> pathlib.Path:
    """Save a compressed copy of the open file as ``path`` atomically; returns ``path``."""
    path = pathlib.Path(path)
    with atomic_output(path, overwrite, error=error, overwrite_fix=overwrite_fix) as tmp:
        tmp.unlink()      # else Blender keeps the empty placeholder as a ".blend1" backup
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, check_existing=False,
                                    compress=True)
    return path
