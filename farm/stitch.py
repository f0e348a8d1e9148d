"""Stitch the tiles of a tiled still into one image, losslessly, with OpenImageIO.

Each tile is a Cycles border render cropped to its region
(``use_crop_to_border``), so its pixels are exactly the full render's pixels
of that region (Cycles samples each pixel independently from the seed and
the pixel's position; the pixel filter is importance-sampled, not splatted
across tiles). Pasting them (``ImageBufAlgo.paste``) into an image of the
full size, in the tiles' own pixel type (uint8 / uint16 PNG, float EXR),
gives the single render — no resampling, no blending, no seams. Denoising
works on the whole image and would differ at tile edges, so tiled jobs
refuse ``image.denoise = true``.

The still is written atomically with its own ``.done`` sidecar whose key is
the hash of the tiles' keys, so re-running a finished job does nothing.
"""

from __future__ import annotations

import hashlib
import pathlib

from ..terrain_model.atomic import atomic_output
from . import tasks as _tasks

__all__ = ["stitch", "stitch_job", "still_key", "StitchError"]


class StitchError(RuntimeError):
    """A tile is missing, unreadable or not the size of its region."""


def still_key(job) -> str:
    h = hashlib.sha256(b"rtc-farm-still-v1")
    for t in job.tasks:
        h.update(t.key.encode())
    return h.hexdigest()


def stitch(tiles, width: int, height: int, out) -> pathlib.Path:
    """Paste ``tiles`` = [(path, (x0, y0, x1, y1)), ...] into a width × height image at ``out``.

    The pixel type and channel count are the first tile's; every tile must
    have the same and be exactly its rect's size. Regions not covered stay 0.
    """
    import OpenImageIO as oiio

    out = pathlib.Path(out)
    if not tiles:
        raise StitchError("no tiles")
    bufs = []
    for path, rect in tiles:
        if not pathlib.Path(path).is_file():
            raise StitchError(f"{path}: missing")
        buf = oiio.ImageBuf(str(path))
        spec = buf.spec()
        if buf.has_error or not buf.read(force=True):
            raise StitchError(f"{path}: cannot be read ({buf.geterror() or oiio.geterror()})")
        x0, y0, x1, y1 = rect
        if (spec.width, spec.height) != (x1 - x0, y1 - y0):
            raise StitchError(f"{path}: is {spec.width}×{spec.height}, its region {rect} is "
                              f"{x1 - x0}×{y1 - y0}")
        bufs.append((buf, rect))
    first = bufs[0][0].spec()
    for buf, _ in bufs[1:]:
        s = buf.spec()
        if s.nchannels != first.nchannels or s.format != first.format:
            raise StitchError("the tiles differ in channels or pixel type")
    spec = oiio.ImageSpec(int(width), int(height), first.nchannels, first.format)
    spec.channelnames = first.channelnames
    for attr in ("oiio:ColorSpace", "compression"):
        v = first.getattribute(attr)
        if v is not None:
            spec.attribute(attr, v)
    dst = oiio.ImageBuf(spec)
    oiio.ImageBufAlgo.zero(dst)
    for buf, (x0, y0, _, _) in bufs:
        # the tile's own origin is (0, 0): paste its whole data window at (x0, y0)
        if not oiio.ImageBufAlgo.paste(dst, x0, y0, 0, 0, buf):
            raise StitchError(f"paste failed: {dst.geterror()}")
    with atomic_output(out, overwrite=True) as tmp:
        if not dst.write(str(tmp), first.format):
            raise StitchError(f"{out}: cannot be written ({dst.geterror()})")
    return out


def stitch_job(job) -> str:
    """Stitch a ``tiles`` job's outputs into ``job.final`` unless complete; a status word."""
    key = still_key(job)
    if _tasks.is_complete(job.final, key):
        return "complete already"
    full = (0, 0, job.width, job.height)
    stitch([(t.out, t.border or full) for t in job.tasks], job.width, job.height, job.final)
    _tasks.write_done(job.final, key, tiles=len(job.tasks), grid=list(job.grid or ()),
                      width=job.width, height=job.height)
    return "written"
