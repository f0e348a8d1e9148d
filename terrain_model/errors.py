"""The project's own error types.

Every rejection of user input raises a subclass of :class:`RTCError` whose
message names *where* (file and/or field path), *what* (the offending value
or reason) and, where one exists, *how to fix it*.
"""

from __future__ import annotations


class RTCError(Exception):
    """Base class of every error this project raises on purpose."""


class HeightmapError(RTCError):
    """A heightmap file could not be read or written.

    Parameters
    ----------
    path : str or os.PathLike
        The file concerned.
    reason : str
        What is wrong, with the value that is wrong.
    fix : str, optional
        What the user can do about it.
    """

    def __init__(self, path, reason: str, fix: str | None = None):
        self.path = str(path)
        self.reason = reason
        self.fix = fix
        message = f"{self.path}: {reason}"
        if fix:
            message += f" ({fix})"
        super().__init__(message)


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


class SceneFileError(RTCError):
    """A scene file is unreadable or is not a scene (syntax, schema version)."""

    def __init__(self, path, reason: str, fix: str | None = None):
        self.path = str(path)
        message = f"{self.path}: {reason}"
        if fix:
            message += f" ({fix})"
        super().__init__(message)
