"""The Cycles back end's own error: a Blender datablock RTC wants is taken."""

from __future__ import annotations

from ..terrain_model.errors import RTCError

__all__ = ["SetupError"]


class SetupError(RTCError):
    """A datablock RTC wants to (re)use is taken by something else."""
