"""RTC Terrain's command line (``rtc.py``; ``blender --background --python rtc.py -- ...``).

``args`` (parser, argument types, usage errors), ``progress`` (progress lines
and interruption while Cycles renders), ``commands`` (render, export-rsl,
preview), ``main`` (parse, run, one error line). Imports nothing at load time.
"""
