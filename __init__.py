"""RTC Terrain — Blender extension root.

Imports nothing at load time: Blender (and the tests) import this package
first, and only ``register()`` pulls in bpy and the add-on modules.
"""


def register():
    from .rtc_addon import registration

    registration.register()


def unregister():
    from .rtc_addon import registration

    registration.unregister()
