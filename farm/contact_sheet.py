"""A contact sheet of a sweep: every render in a grid, its parameter values printed under it.

Text is drawn with OpenImageIO's ``ImageBufAlgo.render_text`` (FreeType)
when a font is available — OIIO's default font (the pip wheel ships Droid
Sans) or any it finds in its font path; otherwise with the tiny built-in
bitmap font (``bitmap_font``), so a render node without fonts still makes a
readable sheet. Layout: with two or more swept fields the last field's values
run across a row, the others down; one field runs across (wrapping after 8).

EXR renders (scene-linear) are encoded to sRGB for the sheet; PNGs are shown
as they are. The sheet is an 8-bit sRGB PNG, written atomically with a
``.done`` sidecar keyed on the renders' keys and labels.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib

import numpy as np

from ..terrain_model.atomic import atomic_output, write_text
from . import bitmap_font
from . import tasks as _tasks

__all__ = ["make_contact_sheet", "sheet_for_job", "font_available", "format_value",
           "label_lines", "sheet_key"]

BACKGROUND = 0.12
TEXT = (0.95, 0.95, 0.95)
MISSING = 0.3
PAD = 6
FONT_PX = 13


def font_available(fontname: str = "") -> bool:
    """Whether OIIO's ``render_text`` can draw with ``fontname`` ("" = its default font)."""
    try:
        import OpenImageIO as oiio
    except ImportError:
        return False
    buf = oiio.ImageBuf(oiio.ImageSpec(16, 16, 3, oiio.FLOAT))
    try:
        return bool(oiio.ImageBufAlgo.render_text(buf, 1, 12, "A", 10, fontname, (1.0, 1.0, 1.0)))
    except Exception:  # noqa: BLE001 - any failure means: use the bitmap font
        return False


def format_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(format_value(x) for x in v) + "]"
    return str(v)


def label_lines(labels: dict) -> list:
    return [f"{k}={format_value(v)}" for k, v in labels.items()]


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _load_rgb(path) -> np.ndarray | None:
    """(H, W, 3) float32 display values 0..1, or None when unreadable."""
    import OpenImageIO as oiio

    if path is None or not pathlib.Path(path).is_file():
        return None
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        return None
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error:
        return None
    px = np.asarray(px, dtype=np.float32)
    if px.ndim == 2:
        px = px[:, :, None]
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    px = px[:, :, :3]
    if buf.spec().format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE):
        px = _srgb_encode(px)                    # EXR: scene-linear
    return np.clip(px, 0.0, 1.0)


class _Text:
    """Measure and draw label lines, with a TrueType font or the bitmap font."""

    def __init__(self, font: str, image_w: int):
        if font == "auto":
            font = "oiio" if font_available() else "bitmap"
        self.kind = font
        if font == "oiio":
            self.line_h = FONT_PX + 4
        else:
            self.scale = 2 if image_w >= 256 else 1
            self.line_h = (bitmap_font.GLYPH_H + 2) * self.scale

    def width(self, line: str) -> int:
        if self.kind == "oiio":
            import OpenImageIO as oiio

            roi = oiio.ImageBufAlgo.text_size(line, FONT_PX, "")
            return int(roi.width) if roi.defined else len(line) * FONT_PX
        return bitmap_font.text_width(line, self.scale)

    def draw_bitmap(self, sheet: np.ndarray, x: int, y: int, line: str) -> None:
        m = bitmap_font.text_mask(line, self.scale)
        h, w = m.shape
        region = sheet[y:y + h, x:x + w]
        region[m[:region.shape[0], :region.shape[1]]] = TEXT


def make_contact_sheet(items, out, *, cols: int, font: str = "auto") -> dict:
    """Write a contact sheet PNG of ``items`` = [(image path or None, [label lines]), ...].

    Parameters
    ----------
    cols : int
        Cells per row (rows follow).
    font : {"auto", "oiio", "bitmap"}
        "auto": OIIO's font when ``render_text`` works, else the bitmap font.

    Returns
    -------
    dict
        {"font": "oiio" | "bitmap", "cols", "rows", "cell": [w, h], "missing": n}.
    """
    import OpenImageIO as oiio

    out = pathlib.Path(out)
    if not items:
        raise ValueError("a contact sheet needs at least one image")
    images = [_load_rgb(p) for p, _ in items]
    known = [im for im in images if im is not None]
    img_w = max((im.shape[1] for im in known), default=64)
    img_h = max((im.shape[0] for im in known), default=48)
    text = _Text(font, img_w)
    lines = [list(lab) if im is not None else list(lab) + ["(failed)"]
             for im, (_, lab) in zip(images, items)]
    n_lines = max(len(ls) for ls in lines)
    text_w = max((text.width(ln) for ls in lines for ln in ls), default=0)
    cell_w = max(img_w, text_w) + 2 * PAD
    cell_h = PAD + img_h + PAD + n_lines * text.line_h + PAD
    cols = max(1, min(int(cols), len(items)))
    rows = math.ceil(len(items) / cols)
    sheet = np.full((rows * cell_h, cols * cell_w, 3), BACKGROUND, dtype=np.float32)
    places = []
    for i, (im, ls) in enumerate(zip(images, lines)):
        r, c = divmod(i, cols)
        x0, y0 = c * cell_w, r * cell_h
        if im is None:
            im = np.full((img_h, img_w, 3), MISSING, dtype=np.float32)
        h, w = im.shape[:2]
        ix = x0 + (cell_w - w) // 2
        iy = y0 + PAD + (img_h - h) // 2
        sheet[iy:iy + h, ix:ix + w] = im
        ty = y0 + PAD + img_h + PAD
        for k, ln in enumerate(ls):
            tx = x0 + (cell_w - text.width(ln)) // 2
            places.append((tx, ty + k * text.line_h, ln))
    if text.kind == "bitmap":
        for tx, ty, ln in places:
            text.draw_bitmap(sheet, tx, ty + (text.line_h - bitmap_font.GLYPH_H * text.scale) // 2,
                             ln)
    buf = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), sheet)
    if text.kind == "oiio":
        for tx, ty, ln in places:
            ok = oiio.ImageBufAlgo.render_text(buf, int(tx), int(ty + FONT_PX), ln, FONT_PX, "",
                                               TEXT)
            if not ok:
                raise RuntimeError(f"render_text failed: {buf.geterror()}")
    buf.specmod().attribute("oiio:ColorSpace", "sRGB")
    with atomic_output(out, overwrite=True) as tmp:
        if not buf.write(str(tmp), oiio.UINT8):
            raise RuntimeError(f"{out}: cannot be written ({buf.geterror()})")
    return {"font": text.kind, "cols": cols, "rows": rows, "cell": [cell_w, cell_h],
            "missing": sum(im is None for im in images)}


def sheet_key(job) -> str:
    h = hashlib.sha256(b"rtc-farm-contact-sheet-v1")
    for t in job.tasks:
        h.update(t.key.encode())
        h.update(json.dumps(label_lines(t.labels)).encode())
    return h.hexdigest()


def _columns(job) -> int:
    grid = tuple(job.grid or ())
    if len(grid) >= 2:
        return grid[-1]
    n = len(job.tasks)
    return n if n <= 8 else math.ceil(math.sqrt(n))


def sheet_for_job(job, failed=(), font: str = "auto") -> str:
    """Write ``DIR/sweep.json`` and the contact sheet of a sweep job; a status phrase."""
    out_dir = pathlib.Path(job.out_dir)
    manifest = {"scene": job.scene, "fields": [k for k, _ in job.sweep],
                "renders": [{"name": t.name, "file": str(pathlib.Path(t.out).relative_to(out_dir)),
                             "values": t.labels, "key": t.key,
                             "status": "failed" if t.name in failed else "ok"}
                            for t in job.tasks]}
    write_text(out_dir / "sweep.json", json.dumps(manifest, indent=1) + "\n", overwrite=True)
    key = sheet_key(job)
    if not failed and _tasks.is_complete(job.final, key):
        return "complete already"
    items = [(None if t.name in failed else t.out, label_lines(t.labels)) for t in job.tasks]
    if all(p is None for p, _ in items):
        return "not made (every render failed)"
    info = make_contact_sheet(items, job.final, cols=_columns(job), font=font)
    if info["missing"]:
        return f"written with {info['missing']} missing"
    _tasks.write_done(job.final, key, **info)
    return "written"
