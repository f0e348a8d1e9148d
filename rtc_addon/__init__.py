"""The Blender side of RTC Terrain: sidebar, operators, scene properties, and the one-call
RenderMan export (``renderman.py``) the sidebar and the command line (``cli/``) share.

Imports nothing at load time; ``registration`` registers the classes.
"""
