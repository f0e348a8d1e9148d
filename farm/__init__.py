"""Render farm: animations, tiled stills and parameter sweeps on Dask.distributed.

``rtc farm SCENE.toml --frames 1-240 --camera-path PATH.toml | --tiles 4x4 |
--sweep KEY=V1,V2 ... --out DIR [--scheduler ADDRESS | --workers N]``
(see ``docs/farm.md``).

Layers, in the project's one direction of imports:

* plain planning, no bpy, no dask — ``fields`` (dotted field paths into a
  scene dict, sweep values), ``camera_path`` (keyframed camera paths),
  ``jobs`` (a job = tasks, each a scene file + field overrides + optional
  border + output file, with a content hash), ``tasks`` (what a task is on a
  worker: a command line, the ``.done`` sidecar; standard library and
  ``terrain_model.atomic`` only);
* ``render_task`` — the bpy side, run in a fresh ``rtc.py farm-render``
  process per task;
* ``runner`` — dask: submit, retry, progress, summary;
* ``stitch``, ``contact_sheet`` — OpenImageIO post-processing on the client;
* ``cli`` — the ``farm`` subcommand (``FARM_COMMANDS``, which ``rtc.py`` lists
  beside the extension's own).

Not shipped in the extension zip (``blender_manifest.toml`` excludes
``/farm/``): it needs dask, which Blender does not bundle. Importing this
package imports nothing.
"""
