"""The project's own error types.

Every rejection of user input raises a subclass of :class:`RTCError` whose
message names *where* (file and/or field path), *what* (the offending value
or reason) and, where one exists, *how to fix it*.
"""

from __future__ import annotations


class RTCError(Exception):
    """Base class of every error this project raises on purpose."""


class PathError(RTCError):
    """An error about one file or folder: ``"<path>: <reason> (<fix>)"``.

    Parameters
    ----------
    path : str or os.PathLike
        The file or folder concerned.
    reason : str
        What is wrong, with the value that is wrong.
    fix : str, optional
        What the user can do about it.
    """

    def __init__(self, path, reason: str, fix: str | None = None):
        self.path = str(path)
        self.reason = reason
        self.fix = fix
        super().__init__(self._message(fix))

    def _message(self, fix) -> str:
        return f"{self.path}: {self.reason}" + (f" ({fix})" if fix else "")


class HeightmapError(PathError):
    """A heightmap file could not be read or written.

    Where one loader option fixes it, ``field`` names that option (``"width"``,
    ``"bits"``) and ``choices`` the values that would do (``(87, 61)``), so a
    caller can phrase the fix in its own words ("set Width to 87 or 61",
    ``terrain.raw_width = 87``); otherwise None and ``()``. The message keeps a
    neutral fix either way.
    """

    def __init__(self, path, reason: str, fix: str | None = None, *, field: str | None = None,
                 choices: tuple = ()):
        self.field = field
        self.choices = tuple(choices)
        super().__init__(path, reason, fix)


class OutputError(PathError):
    """An output file could not be written (``terrain_model.atomic``)."""


class SceneValidationError(RTCError):
    """A scene field has an invalid value.

    ``field`` is a dotted path such as ``layers[2].conditions.max_slope``.
    """

    def __init__(self, field: str, value, reason: str, source: str | None = None):
        self.field = field
        self.value = value
        self.reason = reason
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}{field}: {value!r} {reason}")


class SceneFileError(PathError):
    """A scene file is unreadable or is not a scene (syntax, schema version)."""


class FieldError(ValueError):
    """A value inside the model is inconsistent at a known place (a layer outline, a plan).

    ``field`` is the dotted path (``layers[2].depth``, ``layers[0].enabled``),
    ``reason`` what is wrong there; ``str()`` is ``"field: reason"``. A
    ``ValueError``, not an :class:`RTCError`: the code that knows the scene
    file turns it into a :class:`SceneValidationError` from these two
    attributes (``scene_io``, ``node_groups.build``).
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")
