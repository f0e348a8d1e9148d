"""Progress for the sidebar's longer steps: the cursor's progress counter
(``window_manager.progress_begin``) and a line in the status bar, both cleared
when the step ends or fails. In the bpy module without a window they do
nothing visible."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def progress(context, what: str, steps: int):
    """``with progress(context, "Importing volcano.r16", 3) as step: ... step(1, "mesh")``."""
    wm = context.window_manager
    workspace = getattr(context, "workspace", None)
    wm.progress_begin(0, max(int(steps), 1))

    def step(i: int, doing: str = "") -> None:
        wm.progress_update(int(i))
        if workspace is not None:
            workspace.status_text_set(f"RTC: {what}" + (f" — {doing}" if doing else ""))

    step(0)
    try:
        yield step
    finally:
        wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)
