"""The extension as a user installs it.

* the zip built by the extension tool shipped in the bpy wheel (``blender_ext.py
  build``) holds the add-on and nothing of the development tree;
* installed into a fresh bpy process (``BLENDER_USER_RESOURCES`` in a temp
  folder, a local extension repository, ``extensions.package_install_files``)
  and enabled, its operators import a heightmap, build and render an image;
* register → unregister → register leaves nothing behind and works again;
* optionally, in the real Blender 4.3.2 with a GUI (``../shared/tools/real-blender.sh``,
  skipped where it is not set up): install, undo of a tree operator
  (the bpy module has no undo stack), import → build → render, and a
  screenshot of the sidebar (copied to ``docs/screenshot-sidebar.png`` when
  ``RTC_UPDATE_SCREENSHOT=1``).
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile

import pytest

import bpy

import rtc_terrain

ROOT = pathlib.Path(__file__).resolve().parents[2]
REAL_BLENDER = ROOT.parent / "shared" / "tools" / "real-blender.sh"
REAL_BLENDER_ROOT = pathlib.Path(os.environ.get("REAL_BLENDER_ROOT", "/tmp/trixie-root"))


def blender_ext() -> pathlib.Path:
    path = (pathlib.Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli"
            / "blender_ext.py")
    assert path.is_file(), f"the bpy wheel ships no {path}"
    return path


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, str(blender_ext()), "build", "--source-dir", str(ROOT),
                           "--output-dir", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = list(out.glob("rtc_terrain-*.zip"))
    assert len(zips) == 1, proc.stdout
    return zips[0]


def test_manifest_validates():
    proc = subprocess.run([sys.executable, str(blender_ext()), "validate", str(ROOT)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_zip_contents(extension_zip):
    names = set(zipfile.ZipFile(extension_zip).namelist())
    for needed in ("blender_manifest.toml", "__init__.py", "rtc_addon/registration.py",
                   "rtc_addon/properties.py", "rtc_addon/convert.py", "rtc_addon/ui_panels.py",
                   "rtc_addon/preview_overlay.py", "node_groups/mesh.py",
                   "terrain_model/heightmap_io/__init__.py", "scenes/default.toml"):
        assert needed in names, needed
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/", "tools/", "docs/"))
                or "__pycache__" in n or n.endswith(".pyc") or "/." in "/" + n
                or n.startswith("requirements")]


INSTALL_SCRIPT = r'''
import json, os, sys
import numpy as np
import bpy

zip_path, repo_dir, work = sys.argv[1:4]
out = {}
bpy.ops.preferences.extension_repo_add(name="rtc_test", type="LOCAL",
                                       custom_directory=repo_dir, use_custom_directory=True)
repo = [r for r in bpy.context.preferences.extensions.repos if r.name == "rtc_test"][0]
res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo=repo.module,
                                               enable_on_install=True)
module = "bl_ext." + repo.module + ".rtc_terrain"
out["install"] = sorted(res)
out["enabled"] = module in bpy.context.preferences.addons
out["operator_module"] = bpy.types.RTC_OT_import_heightmap.__module__
out["installed_files"] = os.path.isfile(os.path.join(repo_dir, "rtc_terrain",
                                                     "blender_manifest.toml"))
bpy.ops.wm.read_homefile(use_empty=True)

# a 17x17 16-bit RAW ramp, little-endian
ramp = (np.add.outer(np.arange(17) * 300, np.arange(17) * 700) + 1000).astype("<u2")
r16 = os.path.join(work, "ramp.r16")
ramp.tofile(r16)
props = bpy.context.scene.rtc
out["initialised"] = [l.name for l in props.layers]
out["import"] = sorted(bpy.ops.rtc.import_heightmap(filepath=r16, height_scale=0.5))
obj = props.terrain_object
out["terrain"] = [obj.name, obj["rtc_rows"], obj["rtc_cols"]]
bpy.ops.rtc.add_child_layer(name="Steep")
c = props.layers[1].conditions
c.use_min_slope = True
c.min_slope = 20.0
props.image.width, props.image.height, props.image.samples = 48, 32, 2
props.image.denoise = False
props.terrain.subdivision_render = 0
out["build"] = sorted(bpy.ops.rtc.build_terrain())
out["material"] = obj.data.materials[0].name if obj.data.materials else None
png = os.path.join(work, "render.png")
props.render_filepath = png
out["render"] = sorted(bpy.ops.rtc.render_image())
out["png"] = os.path.getsize(png) if os.path.exists(png) else 0
img = bpy.data.images.load(png)
out["size"] = list(img.size)
out["left_over"] = sorted(n for n in os.listdir(work) if n.startswith("."))
print("RTC-RESULT " + json.dumps(out))
'''


@pytest.mark.render
def test_install_zip_and_run_the_installed_operators(extension_zip, tmp_path):
    user = tmp_path / "user"
    repo = tmp_path / "repo"
    work = tmp_path / "work"
    for d in (user, repo, work):
        d.mkdir()
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, str(script), str(extension_zip), str(repo), str(work)],
                          capture_output=True, text=True, timeout=600, env=env, cwd=str(tmp_path))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RTC-RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = json.loads(lines[-1][len("RTC-RESULT "):])
    assert out["install"] == ["FINISHED"] and out["enabled"] and out["installed_files"]
    assert out["operator_module"].startswith("bl_ext.")       # the installed copy, not the repo
    assert out["initialised"] == ["Base"]
    assert out["import"] == ["FINISHED"]
    assert out["terrain"] == ["RTC Terrain", 17, 17]
    assert out["build"] == ["FINISHED"] and out["material"] == "RTC Terrain"
    assert out["render"] == ["FINISHED"] and out["png"] > 0 and out["size"] == [48, 32]
    assert out["left_over"] == []
    assert (work / "render.png").is_file()
    # the user's real settings were not touched: everything went into the temp folder
    assert (repo / "rtc_terrain" / "blender_manifest.toml").is_file()


def test_register_unregister_register():
    from rtc_terrain.rtc_addon import import_menu, preview_overlay, registration

    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_post = list(bpy.app.handlers.load_post)
    for _ in range(2):
        rtc_terrain.register()
        assert hasattr(bpy.types.Scene, "rtc")
        assert bpy.context.scene.rtc.layers[0].name == "Base"
        assert hasattr(bpy.types, "RTC_PT_layers") and hasattr(bpy.types, "RTC_UL_layers")
        assert bpy.ops.rtc.add_child_layer() == {"FINISHED"}
        assert import_menu.menu_func_import in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
        assert preview_overlay._load_post in bpy.app.handlers.load_post
        kc = bpy.context.window_manager.keyconfigs.addon
        if kc is not None:
            assert registration._keymaps
        rtc_terrain.unregister()
        assert not hasattr(bpy.types.Scene, "rtc")
        for cls in registration.classes:
            assert not cls.is_registered, cls
        assert not hasattr(bpy.types, "RTC_PT_layers")
        assert import_menu.menu_func_import not in \
            bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
        assert list(bpy.app.handlers.load_post) == load_post
        assert registration._keymaps == []
        assert not hasattr(bpy.ops.rtc, "add_child_layer") or \
            not _operator_registered("rtc.add_child_layer")


def _operator_registered(idname: str) -> bool:
    module, name = idname.split(".")
    try:
        getattr(getattr(bpy.ops, module), name).get_rna_type()
    except KeyError:
        return False
    return True


# --------------------------------------------------------------------------
# The real Blender 4.3.2 with a GUI (optional)
# --------------------------------------------------------------------------

GUI_SCRIPT = r'''
import json, os, subprocess, sys, traceback
import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
ZIP, OUT = argv[0], argv[1]
SCROLL = int(argv[2]) if len(argv) > 2 else 0
SCROLL_STEPS = int(argv[3]) if len(argv) > 3 else 0
result = {"version": bpy.app.version_string}
bpy.context.preferences.view.show_splash = False

def done():
    with open(os.path.join(OUT, "result.json"), "w") as fh:
        json.dump(result, fh)
    os._exit(0)

def fail():
    result["error"] = traceback.format_exc()
    done()

try:
    r = bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default",
                                                 enable_on_install=True)
    result["install"] = sorted(r)
    result["enabled"] = "bl_ext.user_default.rtc_terrain" in bpy.context.preferences.addons
    result["user"] = bpy.utils.resource_path("USER")
except Exception:
    fail()

def view3d():
    for win in bpy.context.window_manager.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                return win, area
    return None, None

def names():
    return [(l.name, l.depth) for l in bpy.context.scene.rtc.layers]

step = [0]
def tick():
    try:
        step[0] += 1
        win, area = view3d()
        if step[0] == 1:
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.rtc.new_scene()
                bpy.ops.ed.undo_push(message="start")
                bpy.ops.rtc.add_child_layer("EXEC_DEFAULT", True, name="A")
                bpy.ops.rtc.add_sibling_layer("EXEC_DEFAULT", True, name="B")
                result["before_undo"] = names()
                bpy.ops.ed.undo()
                result["after_undo"] = names()
                bpy.ops.ed.undo()
                result["after_second_undo"] = names()
                bpy.ops.ed.redo()
                result["after_redo"] = names()
            return 0.5
        if step[0] == 2:
            props = bpy.context.scene.rtc
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.rtc.load_scene(filepath="/mnt/project/scenes/default.toml")
                props = bpy.context.scene.rtc
                g = props.terrain.generator
                g.width = g.height = 65
                g.params_ridged_multi_perlin.feature_size_m = 80.0
                props.terrain.subdivision_render = 0
                props.image.width, props.image.height, props.image.samples = 64, 48, 2
                props.image.denoise = False       # Debian's build has no OpenImageDenoise
                result["generate"] = sorted(bpy.ops.rtc.generate_terrain())
                result["build"] = sorted(bpy.ops.rtc.build_terrain())
                props.render_filepath = os.path.join(OUT, "render.png")
                result["render"] = sorted(bpy.ops.rtc.render_image())
                props.active_layer_index = [l.name for l in props.layers].index("Rock")
                result["preview"] = sorted(bpy.ops.rtc.toggle_coverage_preview())
                obj = props.terrain_object
                bpy.ops.object.select_all(action="DESELECT")
                obj.select_set(True)
                bpy.context.view_layer.objects.active = obj
                space = area.spaces.active
                space.show_region_ui = True
                region = next(r for r in area.regions if r.type == "WINDOW")
                with bpy.context.temp_override(window=win, area=area, region=region):
                    bpy.ops.view3d.view_axis(type="TOP")
                    bpy.ops.view3d.view_selected()
                    bpy.ops.view3d.view_orbit(angle=0.8, type="ORBITUP")
            return 0.5
        if step[0] == 3:
            ui = next(r for r in area.regions if r.type == "UI")
            ui.active_panel_category = "RTC"
            area.tag_redraw()
            return 1.5
        if 4 <= step[0] < 4 + SCROLL_STEPS:
            # scroll the sidebar to the layer tree and the selected layer's conditions
            # (a step at a time: the region only knows the size of what it has drawn)
            ui = next(r for r in area.regions if r.type == "UI")
            with bpy.context.temp_override(window=win, area=area, region=ui):
                bpy.ops.view2d.scroll_down(deltax=0, deltay=SCROLL)
            area.tag_redraw()
            return 0.7
        if step[0] == 4 + SCROLL_STEPS:
            return 1.0
        if step[0] == 5 + SCROLL_STEPS:
            shot = os.path.join(OUT, "screenshot-sidebar.png")
            subprocess.run(["import", "-window", "root", shot], check=True)
            result["screenshot"] = os.path.getsize(shot)
            result["tab"] = next(r for r in area.regions if r.type == "UI").active_panel_category
            done()
    except Exception:
        fail()
    return None

bpy.app.timers.register(tick, first_interval=2.0)
'''


def _real_blender_available() -> str | None:
    if not REAL_BLENDER.is_file():
        return "../shared/tools/real-blender.sh is not there"
    if not (REAL_BLENDER_ROOT / "usr" / "bin" / "blender").exists():
        return "the real Blender chroot is not set up (real-blender.sh --setup)"
    if os.geteuid() != 0:
        return "real-blender.sh needs root"
    return None


@pytest.mark.render
def test_real_blender_gui_undo_render_and_screenshot(extension_zip, tmp_path):
    why = _real_blender_available()
    if why:
        pytest.skip(why)
    shutil.copy(extension_zip, tmp_path / "rtc_terrain.zip")
    (tmp_path / "gui.py").write_text(textwrap.dedent(GUI_SCRIPT))
    (tmp_path / "user").mkdir()
    # BLENDER_USER_RESOURCES inside the chroot: the chroot's own settings stay untouched
    cmd = [str(REAL_BLENDER), "-v", f"{tmp_path}:/mnt/t", "-v", f"{ROOT}:/mnt/project",
           "--xvfb", "env", "BLENDER_USER_RESOURCES=/mnt/t/user", "blender", "--factory-startup",
           "--python", "/mnt/t/gui.py", "--", "/mnt/t/rtc_terrain.zip", "/mnt/t",
           os.environ.get("RTC_SCREENSHOT_SCROLL", "400"),
           os.environ.get("RTC_SCREENSHOT_SCROLL_STEPS", "0")]
    env = dict(os.environ, XVFB_SCREEN=os.environ.get("RTC_SCREENSHOT_SCREEN", "1500x2000x24"))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=420, env=env)
    result_file = tmp_path / "result.json"
    assert result_file.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    result = json.loads(result_file.read_text())
    assert "error" not in result, result.get("error")
    assert result["version"].startswith("4.3")
    assert result["install"] == ["FINISHED"] and result["enabled"]
    assert result["user"] == "/mnt/t/user"
    assert (tmp_path / "user" / "extensions" / "user_default" / "rtc_terrain").is_dir()
    base, a, b = ["Base", 0], ["A", 1], ["B", 1]
    assert result["before_undo"] == [base, a, b]
    assert result["after_undo"] == [base, a]
    assert result["after_second_undo"] == [base]
    assert result["after_redo"] == [base, a]
    assert result["generate"] == result["build"] == result["render"] == ["FINISHED"]
    assert result["preview"] == ["FINISHED"]
    assert (tmp_path / "render.png").stat().st_size > 0
    assert result["tab"] == "RTC" and result["screenshot"] > 0
    if os.environ.get("RTC_UPDATE_SCREENSHOT") == "1":
        shutil.copy(tmp_path / "screenshot-sidebar.png", ROOT / "docs" / "screenshot-sidebar.png")


@pytest.mark.render
def test_real_blender_newcomer_first_minutes(extension_zip, tmp_path):
    """tools/gui_proof.py in the real GUI: a shipped DEM imported with the dialog's defaults
    comes in at its true size, the camera and the 3D view find it, Render runs as Blender's
    job into the unsaved file's default output (no temporaries left), and undoing Show
    Coverage puts the viewport's shading back."""
    why = _real_blender_available()
    if why:
        pytest.skip(why)
    shutil.copy(extension_zip, tmp_path / "rtc_terrain.zip")
    shutil.copy(ROOT / "tools" / "gui_proof.py", tmp_path / "gui_proof.py")
    for f in ("maunga_whau_nz.r16", "maunga_whau_nz.json"):
        shutil.copy(ROOT / "scenes" / "dems" / f, tmp_path / f)
    (tmp_path / "user").mkdir()
    (tmp_path / "home").mkdir()
    cmd = [str(REAL_BLENDER), "-v", f"{tmp_path}:/mnt/t", "--xvfb", "env",
           "BLENDER_USER_RESOURCES=/mnt/t/user", "HOME=/mnt/t/home", "blender",
           "--factory-startup", "--python", "/mnt/t/gui_proof.py", "--", "/mnt/t/rtc_terrain.zip",
           "/mnt/t/maunga_whau_nz.r16", "/mnt/t/out"]
    env = dict(os.environ, XVFB_SCREEN="1920x1080x24")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=480, env=env)
    lines = [ln[len("GUI-PROOF: "):] for ln in proc.stdout.splitlines()
             if ln.startswith("GUI-PROOF: ")]
    assert lines and lines[-1] == "done", proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "import with defaults {'FINISHED'}" in lines
    assert "terrain RTC Terrain 87 x 61 cell 10.0 m, relief 101.0 m" in lines
    assert "render (invoke) {'RUNNING_MODAL'}" in lines           # Blender's render job
    assert any(ln.startswith("rendered /mnt/t/home/RTC Terrain/rtc_render.png") for ln in lines)
    assert "temporaries left []" in lines
    assert any(ln.startswith("after undo: preview False") and ln.endswith("restored")
               for ln in lines)
    assert (tmp_path / "home" / "RTC Terrain" / "rtc_render.png").stat().st_size > 0
    assert any(ln.startswith("coverage on {'FINISHED'}") for ln in lines[-6:])  # by analysis
    assert "build {'FINISHED'}" in lines                            # Render › Octaves Near/Far
    assert any(ln.startswith("octave split ") and "octave split" in ln[len("octave split "):]
               for ln in lines), lines
    assert "predict {'FINISHED'}" in lines                          # Render › Quality Draft
    assert any(re.fullmatch(r"prediction \d+ samples?( \+ denoiser)?: predicted [\d.]+ s, "
                            r"error 0\.0[0-3]\d\d", ln) for ln in lines), lines
    for name in ("sidebar-new-scene", "imported-viewport", "render-in-progress",
                 "coverage-preview", "sidebar-conditions", "sidebar-render",
                 "sidebar-terrain-analysis"):
        assert (tmp_path / "out" / f"{name}.png").stat().st_size > 0
