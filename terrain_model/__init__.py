"""The RTC terrain model: heightmaps, generators, the layer tree, scenes and
the vectorised numpy reference evaluation. Never imports bpy."""
