"""The Blender side of RTC Terrain: UI, operators, scene properties and the batch
command line (``batch.py``, run through ``rtc.py``).

Imports nothing at load time; ``registration`` registers the classes.
"""
