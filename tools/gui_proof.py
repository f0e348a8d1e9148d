"""A newcomer's first minutes, scripted in the real Blender GUI (screenshots in OUT).

    ../shared/tools/real-blender.sh -v DIR:/mnt/gui -w /mnt/gui --xvfb \\
        blender --factory-startup --python /mnt/gui/gui_proof.py -- \\
        /mnt/gui/rtc_terrain-0.1.0.zip /mnt/gui/maunga_whau_nz.r16 /mnt/gui/out

(``XVFB_SCREEN=1920x1080x24``; DIR holds this script, the extension zip and a DEM with its
sidecar.) Installs the extension into a clean Blender, opens the RTC tab at the default
sidebar width and UI scale 1.0, imports the DEM with the dialog's defaults, looks through
the framed camera, renders from the sidebar into an unsaved file's default output (Blender's
render job: progress in the render window, Esc would cancel), shows the coverage preview and
undoes it. Each step prints ``GUI-PROOF: <step> <result>``; the run ends with
``GUI-PROOF: done`` or ``GUI-PROOF: FAILED``.
"""

import os
import subprocess
import sys
import traceback

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
ZIP, DEM, OUT = argv[0], argv[1], argv[2]
os.makedirs(OUT, exist_ok=True)
bpy.context.preferences.view.show_splash = False
bpy.context.preferences.view.ui_scale = 1.0
print("GUI-PROOF: install", bpy.ops.extensions.package_install_files(
    filepath=ZIP, repo="user_default", enable_on_install=True))


def say(*args):
    print("GUI-PROOF:", *args, flush=True)


def shot(name):
    path = os.path.join(OUT, name)
    subprocess.run(["import", "-window", "root", path], check=True)
    say("screenshot", path)


def view3d():
    for win in bpy.context.window_manager.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                return win, area
    raise RuntimeError("no 3D view")


def region(area, kind):
    return next(r for r in area.regions if r.type == kind)


def shading():
    win, area = view3d()
    sh = area.spaces.active.shading
    return sh.type, sh.color_type


state = {"step": 0, "wait": 0}


def step_new_scene(win, area):
    area.spaces.active.show_region_ui = True
    with bpy.context.temp_override(window=win, area=area):
        say("new scene", bpy.ops.rtc.new_scene())
    return 1.0


def step_tab(win, area):
    region(area, "UI").active_panel_category = "RTC"
    area.tag_redraw()
    return 1.5


def step_sidebar_shot(win, area):
    say("sidebar width px", region(area, "UI").width)
    shot("sidebar-new-scene.png")
    return 0.2


def step_import(win, area):
    with bpy.context.temp_override(window=win, area=area):
        say("import with defaults", bpy.ops.rtc.import_heightmap(filepath=DEM))
    obj = bpy.context.scene.rtc.terrain_object
    say("terrain", obj.name, obj["rtc_cols"], "x", obj["rtc_rows"], "cell",
        round(obj["rtc_cell_size_m"], 3), "m, relief", round(obj["rtc_range_m"], 2), "m")
    area.tag_redraw()
    return 1.5


def step_import_shot(win, area):
    shot("imported-viewport.png")                 # the 3D view frames the new terrain
    area.spaces.active.region_3d.view_perspective = "CAMERA"
    area.tag_redraw()
    return 1.5


def step_camera_shot(win, area):
    shot("imported-camera-view.png")              # ... and so does the framed camera
    return 0.2


def step_render(win, area):
    with bpy.context.temp_override(window=win, area=area):
        say("render (invoke)", bpy.ops.rtc.render_image("INVOKE_DEFAULT"))
    return 1.0


def step_wait_render(win, area):
    target = os.path.join(os.path.expanduser("~"), "RTC Terrain", "rtc_render.png")
    if bpy.app.is_job_running("RENDER") or not os.path.isfile(target):
        state["wait"] += 1
        if state["wait"] > 240:
            raise RuntimeError("the render did not finish in 4 minutes")
        if state["wait"] == 3:
            shot("render-in-progress.png")
        state["step"] -= 1                       # run this step again
        return 1.0
    say("rendered", target, os.path.getsize(target), "bytes")
    leftovers = [f for f in os.listdir(os.path.dirname(target)) if ".rtc-tmp" in f]
    say("temporaries left", leftovers)
    return 1.5


def step_render_shot(win, area):
    shot("render-window.png")
    for w in list(bpy.context.window_manager.windows)[1:]:       # close the render window
        with bpy.context.temp_override(window=w):
            bpy.ops.wm.window_close()
    return 1.0


def step_coverage(win, area):
    props = bpy.context.scene.rtc
    with bpy.context.temp_override(window=win, area=area):
        bpy.ops.rtc.add_child_layer(name="Summit")
    c = props.layers[props.active_layer_index].conditions
    c.height_unit = "ratio"
    c.use_min_height, c.min_height, c.crossover_height = True, 0.55, 0.15
    c.use_crossover_noise = True
    before = shading()
    with bpy.context.temp_override(window=win, area=area):
        bpy.ops.ed.undo_push(message="before coverage")
        say("coverage on", bpy.ops.rtc.toggle_coverage_preview())
        bpy.ops.ed.undo_push(message="coverage")
    area.spaces.active.region_3d.view_perspective = "CAMERA"
    state["before"] = before
    say("shading", before, "->", shading())
    area.tag_redraw()
    return 1.5


def step_coverage_shot(win, area):
    shot("coverage-preview.png")
    with bpy.context.temp_override(window=win, area=area):
        bpy.ops.ed.undo()
    after = shading()
    say("after undo: preview", bpy.context.scene.rtc.coverage_preview, "shading", after,
        "restored" if after == state["before"] else "NOT RESTORED")
    return 0.5


def _scroll(win, area, steps):
    """Scroll the sidebar down ``steps`` times (up for a negative count)."""
    ui = region(area, "UI")
    with bpy.context.temp_override(window=win, area=area, region=ui):
        for _ in range(abs(steps)):
            if steps > 0:
                bpy.ops.view2d.scroll_down(deltay=40)
            else:
                bpy.ops.view2d.scroll_up(deltay=40)
    area.tag_redraw()


def step_scroll_to_conditions(win, area):
    """The selected child layer's Conditions at the default sidebar width (labels not cut)."""
    _scroll(win, area, 22)
    return 1.0


def step_conditions_shot(win, area):
    shot("sidebar-conditions.png")
    _scroll(win, area, 30)                        # ... and the Render section at the end
    return 1.0


def step_predict(win, area):
    """Render › Octaves Near/Far and Build (the panel says what split the model chose), then
    Quality Draft and Predict: the probe's choice shows in the panel before Render is
    pressed (a small image, so the probe takes seconds)."""
    im = bpy.context.scene.rtc.image
    im.width, im.height, im.quality, im.octaves = 160, 100, "draft", "near_far"
    with bpy.context.temp_override(window=win, area=area):
        say("build", bpy.ops.rtc.build_terrain())
    say("octave split", bpy.context.window_manager.rtc_octave_split)
    with bpy.context.temp_override(window=win, area=area):
        say("predict", bpy.ops.rtc.predict_quality())
    say("prediction", bpy.context.window_manager.rtc_quality_prediction)
    return 1.0


def step_render_panel_shot(win, area):
    shot("sidebar-render.png")
    return 0.2


def step_analysis(win, area):
    """The Summit layer by terrain analysis: north-facing slopes where water gathers, with
    Show Coverage, and Conditions › Terrain Analysis opened (it starts closed)."""
    props = bpy.context.scene.rtc
    c = props.layers[props.active_layer_index].conditions
    c.use_min_height = False
    c.use_aspect, c.min_aspect, c.max_aspect, c.crossover_aspect = True, 300.0, 60.0, 20.0
    c.use_min_flow, c.min_flow, c.crossover_flow = True, 0.6, 0.4
    with bpy.context.temp_override(window=win, area=area):
        say("coverage on", bpy.ops.rtc.toggle_coverage_preview())
    area.spaces.active.region_3d.view_perspective = "CAMERA"
    _scroll(win, area, -200)
    _scroll(win, area, 30)
    return 1.5


def step_open_analysis(win, area):
    """Open the (closed) Terrain Analysis sub-panel as a user does: a click on its header.
    Blender has no Python API for a panel's open state; the header's screen position in
    this scripted layout (1920×1080, sidebar scrolled as above) was read off a screenshot."""
    subprocess.run(["xdotool", "mousemove", "1382", "671", "click", "1"], check=False)
    return 1.0


def step_scroll_analysis(win, area):
    _scroll(win, area, 8)
    return 1.0


def step_analysis_shot(win, area):
    shot("sidebar-terrain-analysis.png")
    return 0.2


STEPS = [step_new_scene, step_tab, step_sidebar_shot, step_import, step_import_shot,
         step_camera_shot, step_render, step_wait_render, step_render_shot, step_coverage,
         step_coverage_shot, step_scroll_to_conditions, step_conditions_shot, step_predict,
         step_render_panel_shot, step_analysis, step_open_analysis,
         step_scroll_analysis, step_analysis_shot]


def tick():
    try:
        win, area = view3d()
        if state["step"] < len(STEPS):
            fn = STEPS[state["step"]]
            state["step"] += 1
            return fn(win, area)
        say("done")
    except Exception:
        traceback.print_exc()
        say("FAILED")
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(tick, first_interval=2.0)
