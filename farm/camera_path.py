"""A keyframed camera path for animations (``rtc farm --frames … --camera-path PATH.toml``).

The path lives in its own small TOML file, not in the scene (the scene
schema stays as it is, and a scene file still renders alone)::

    # rtc farm camera path
    interpolation = "spline"      # "spline" (default) or "linear"
    heading = "keys"              # "keys" (default): heading_deg from the keys;
                                  # "tangent": look along the path (+ heading_offset_deg)
    heading_offset_deg = 0.0

    [[keys]]
    frame = 1
    x_m = -60.0                   # map-centred metres, x east, y north (as [camera])
    y_m = -60.0
    height_above_terrain_m = 25.0
    heading_deg = 45.0
    pitch_deg = -15.0
    fov_deg = 60.0

    [[keys]]
    frame = 120
    x_m = 60.0
    y_m = 20.0

Each key needs ``frame`` (integers, strictly increasing) and ``x_m``/``y_m``;
``height_above_terrain_m``, ``heading_deg``, ``pitch_deg`` and ``fov_deg``
may be left out and then keep the previous key's value (the first key's
come from the scene's ``[camera]``).

Interpolation between keys, parameterised by frame number:

* position (x, y): a cubic Hermite spline through the keys with
  Catmull-Rom tangents (finite differences over frames; one-sided at the
  ends) — smooth (C¹) and through every key;
* the height *above the terrain* is interpolated, so the camera follows the
  ground at that height (``setup_camera`` adds the terrain height at each
  frame's x, y);
* heading, pitch, FOV and height: monotone cubic (Fritsch–Carlson), which
  never overshoots between two keys (no dive below the key heights, no
  pitch beyond a key's); headings are unwrapped first so 350° → 10° turns
  20°, not 340°;
* ``interpolation = "linear"`` makes every channel piecewise linear.

Frames outside the first..last key are refused (no extrapolation). Pure
Python, no bpy.
"""

from __future__ import annotations

import math
import pathlib
import tomllib
from dataclasses import dataclass

from ..terrain_model.errors import RTCError

__all__ = ["CameraPathError", "CameraPath", "load_camera_path", "camera_path_from_dict",
           "CHANNELS", "cloud_wind_overrides", "cloud_wind_at"]

#: Camera fields a key can set (the ``[camera]`` section's own names).
CHANNELS = ("x_m", "y_m", "height_above_terrain_m", "heading_deg", "pitch_deg", "fov_deg")
_OPTIONAL = CHANNELS[2:]
_TOP = {"interpolation", "heading", "heading_offset_deg", "keys"}


class CameraPathError(RTCError):
    """A camera path file or table that cannot be used; names the file and field."""

    def __init__(self, source, field: str, reason: str):
        self.source = source
        self.field = field
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}{field}: {reason}")


def _num(value, source, field) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CameraPathError(source, field, f"{value!r} must be a finite number")
    return float(value)


@dataclass
class CameraPath:
    """Keys (frame → camera fields) and how to interpolate between them."""

    frames: list
    """Key frame numbers, strictly increasing ints."""
    values: dict
    """Channel name → list of floats, one per key (headings unwrapped)."""
    interpolation: str = "spline"
    heading: str = "keys"
    heading_offset_deg: float = 0.0
    source: str | None = None

    @property
    def first(self) -> int:
        return self.frames[0]

    @property
    def last(self) -> int:
        return self.frames[-1]

    def check_frames(self, frames) -> None:
        """Refuse frames outside first..last key."""
        bad = [f for f in frames if not self.first <= f <= self.last]
        if bad:
            raise CameraPathError(self.source, "keys",
                                  f"frame {bad[0]} is outside the path's keys "
                                  f"({self.first}..{self.last}); add a key or change --frames")

    def camera_at(self, frame: float) -> dict:
        """The camera fields at ``frame``: {x_m, y_m, height_above_terrain_m, heading_deg,
        pitch_deg, fov_deg} (heading in 0..360)."""
        self.check_frames([frame])
        t = float(frame)
        k = _segment(self.frames, t)
        out = {}
        for ch in CHANNELS:
            ys = self.values[ch]
            if self.interpolation == "linear":
                out[ch] = _linear(self.frames, ys, k, t)
            elif ch in ("x_m", "y_m"):
                out[ch] = _hermite(self.frames, ys, _catmull_rom_slopes(self.frames, ys), k, t)
            else:
                out[ch] = _hermite(self.frames, ys, _monotone_slopes(self.frames, ys), k, t)
        if self.heading == "tangent":
            dx, dy = self.velocity_at(t)
            if math.hypot(dx, dy) > 1e-12:
                out["heading_deg"] = math.degrees(math.atan2(dx, dy)) + self.heading_offset_deg
            else:
                out["heading_deg"] = self.values["heading_deg"][k] + self.heading_offset_deg
        out["heading_deg"] = out["heading_deg"] % 360.0
        out["pitch_deg"] = min(max(out["pitch_deg"], -90.0), 90.0)
        return out

    def velocity_at(self, frame: float) -> tuple:
        """d(x, y)/d(frame) in metres per frame (for ``heading = "tangent"``)."""
        t = float(frame)
        k = _segment(self.frames, t)
        out = []
        for ch in ("x_m", "y_m"):
            ys = self.values[ch]
            if self.interpolation == "linear":
                out.append((ys[k + 1] - ys[k]) / (self.frames[k + 1] - self.frames[k])
                           if len(ys) > 1 else 0.0)
            else:
                out.append(_hermite_d(self.frames, ys, _catmull_rom_slopes(self.frames, ys),
                                      k, t))
        return tuple(out)


def _segment(xs, t) -> int:
    """Index k with xs[k] ≤ t ≤ xs[k+1] (0 for a single key)."""
    if len(xs) == 1:
        return 0
    for k in range(len(xs) - 1):
        if t <= xs[k + 1]:
            return k
    return len(xs) - 2


def _linear(xs, ys, k, t):
    if len(xs) == 1:
        return ys[0]
    u = (t - xs[k]) / (xs[k + 1] - xs[k])
    return ys[k] + (ys[k + 1] - ys[k]) * u


def _catmull_rom_slopes(xs, ys):
    n = len(xs)
    if n == 1:
        return [0.0]
    m = []
    for i in range(n):
        a, b = max(i - 1, 0), min(i + 1, n - 1)
        m.append((ys[b] - ys[a]) / (xs[b] - xs[a]))
    return m


def _monotone_slopes(xs, ys):
    """Fritsch–Carlson tangents: the Hermite curve stays within each segment's end values."""
    n = len(xs)
    if n == 1:
        return [0.0]
    d = [(ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]) for i in range(n - 1)]
    m = [d[0]] + [0.0 if d[i - 1] * d[i] <= 0 else (d[i - 1] + d[i]) / 2 for i in range(1, n - 1)] \
        + [d[-1]]
    for i in range(n - 1):
        if d[i] == 0.0:
            m[i] = m[i + 1] = 0.0
            continue
        a, b = m[i] / d[i], m[i + 1] / d[i]
        s = a * a + b * b
        if s > 9.0:
            tau = 3.0 / math.sqrt(s)
            m[i], m[i + 1] = tau * a * d[i], tau * b * d[i]
    return m


def _hermite(xs, ys, ms, k, t):
    if len(xs) == 1:
        return ys[0]
    h = xs[k + 1] - xs[k]
    u = (t - xs[k]) / h
    h00 = 2 * u ** 3 - 3 * u ** 2 + 1
    h10 = u ** 3 - 2 * u ** 2 + u
    h01 = -2 * u ** 3 + 3 * u ** 2
    h11 = u ** 3 - u ** 2
    return h00 * ys[k] + h10 * h * ms[k] + h01 * ys[k + 1] + h11 * h * ms[k + 1]


def _hermite_d(xs, ys, ms, k, t):
    if len(xs) == 1:
        return 0.0
    h = xs[k + 1] - xs[k]
    u = (t - xs[k]) / h
    d00 = (6 * u ** 2 - 6 * u) / h
    d10 = 3 * u ** 2 - 4 * u + 1
    d01 = (-6 * u ** 2 + 6 * u) / h
    d11 = 3 * u ** 2 - 2 * u
    return d00 * ys[k] + d10 * ms[k] + d01 * ys[k + 1] + d11 * ms[k + 1]


def camera_path_from_dict(data: dict, base_camera=None, source=None) -> CameraPath:
    """Check a parsed path table and fill the keys' missing fields (see the module docstring).

    ``base_camera`` (a ``CameraSpec``) gives the first key's missing fields;
    without it they are the ``CameraSpec`` defaults.
    """
    if not isinstance(data, dict):
        raise CameraPathError(source, "path", "must be a table")
    for key in data:
        if key not in _TOP:
            raise CameraPathError(source, key, "is not a known field; known: "
                                  + ", ".join(sorted(_TOP)))
    interp = data.get("interpolation", "spline")
    if interp not in ("spline", "linear"):
        raise CameraPathError(source, "interpolation", f"{interp!r} must be 'spline' or 'linear'")
    heading = data.get("heading", "keys")
    if heading not in ("keys", "tangent"):
        raise CameraPathError(source, "heading", f"{heading!r} must be 'keys' or 'tangent'")
    offset = _num(data.get("heading_offset_deg", 0.0), source, "heading_offset_deg")
    keys = data.get("keys")
    if not isinstance(keys, list) or not keys:
        raise CameraPathError(source, "keys", "must be a non-empty [[keys]] array")
    if base_camera is None:
        from ..terrain_model.scene import CameraSpec

        base_camera = CameraSpec()
    prev = {ch: float(getattr(base_camera, ch)) for ch in CHANNELS}
    frames, values = [], {ch: [] for ch in CHANNELS}
    for i, key in enumerate(keys):
        where = f"keys[{i}]"
        if not isinstance(key, dict):
            raise CameraPathError(source, where, "must be a table")
        for name in key:
            if name not in ("frame", *CHANNELS):
                raise CameraPathError(source, f"{where}.{name}", "is not a known field; known: "
                                      + ", ".join(("frame", *CHANNELS)))
        for name in ("frame", "x_m", "y_m"):
            if name not in key:
                raise CameraPathError(source, f"{where}.{name}", "is missing")
        f = key["frame"]
        if isinstance(f, bool) or not isinstance(f, int):
            raise CameraPathError(source, f"{where}.frame", f"{f!r} must be an integer")
        if frames and f <= frames[-1]:
            raise CameraPathError(source, f"{where}.frame",
                                  f"{f} must be greater than keys[{i - 1}].frame ({frames[-1]})")
        frames.append(f)
        for ch in CHANNELS:
            if ch in key:
                prev[ch] = _num(key[ch], source, f"{where}.{ch}")
            values[ch].append(prev[ch])
        p = values["pitch_deg"][-1]
        if not -90.0 <= p <= 90.0:
            raise CameraPathError(source, f"{where}.pitch_deg", f"{p!r} is outside -90..90")
        fov = values["fov_deg"][-1]
        if not 0.0 < fov < 180.0:
            raise CameraPathError(source, f"{where}.fov_deg", f"{fov!r} is outside (0, 180)")
    # unwrap headings: each step is the shortest turn
    h = values["heading_deg"]
    for i in range(1, len(h)):
        h[i] = h[i - 1] + ((h[i] - h[i - 1] + 180.0) % 360.0 - 180.0)
    return CameraPath(frames=frames, values=values, interpolation=interp, heading=heading,
                      heading_offset_deg=offset, source=source)


def load_camera_path(path, base_camera=None) -> CameraPath:
    """Read and check a camera path TOML file (see the module docstring)."""
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CameraPathError(str(path), "file", f"cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise CameraPathError(str(path), "file", f"is not UTF-8 text (byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CameraPathError(str(path), "file", f"is not valid TOML: {exc}") from None
    return camera_path_from_dict(data, base_camera, str(path))


# ---------------------------------------------------------------------------
# Drifting clouds (issue 18): the wind moves the cloud layer frame by frame
# ---------------------------------------------------------------------------

def cloud_wind_at(clouds, frame: float) -> tuple:
    """The cloud pattern's offset (x, y metres) at ``frame``: wind_offset_m + frame ·
    wind_m_per_frame (``[effects.clouds]``; frame 0 renders wind_offset_m)."""
    (ox, oy), (vx, vy) = clouds.wind_offset_m, clouds.wind_m_per_frame
    return float(ox) + float(frame) * float(vx), float(oy) + float(frame) * float(vy)


def cloud_wind_overrides(scene, frame: float) -> list:
    """The override that gives frame ``frame`` its clouds' offset — ``[("effects.clouds.
    wind_offset_m", [x, y])]`` — or [] when the scene has no clouds or no wind (so a scene
    without them plans exactly as before). ``rtc farm --frames`` adds it to every frame's
    camera overrides; the task key then differs frame by frame."""
    clouds = getattr(getattr(scene, "effects", None), "clouds", None)
    if clouds is None or not clouds.enabled:
        return []
    if not any(float(v) != 0.0 for v in clouds.wind_m_per_frame):
        return []
    return [("effects.clouds.wind_offset_m", list(cloud_wind_at(clouds, frame)))]
