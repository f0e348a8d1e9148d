"""Scene validation messages, the TOML file format and the presets."""

import pathlib
import subprocess
import sys

import pytest

from rtc_terrain.terrain_model import layers as L
from rtc_terrain.terrain_model import scene as S
from rtc_terrain.terrain_model import scene_io
from rtc_terrain.terrain_model.errors import SceneFileError, SceneValidationError

ROOT = pathlib.Path(__file__).resolve().parents[2]
PRESETS = sorted((ROOT / "scenes").glob("*.toml"))


def scene_with(**conditions):
    s = S.Scene()
    s.root.children = [L.Layer(name="Sand"), L.Layer(name="Rock", conditions=L.Conditions(**conditions))]
    return s


@pytest.mark.parametrize("kwargs,message", [
    (dict(use_max_slope=True, max_slope=120.0), "layers[2].conditions.max_slope: 120.0 is outside 0..90"),
    (dict(use_min_height=True, min_height=5.0, use_max_height=True, max_height=2.0),
     "layers[2].conditions.min_height: 5.0 is above max_height 2.0"),
    (dict(crossover_height=-1.0), "layers[2].conditions.crossover_height: -1.0 must be ≥ 0"),
    (dict(height_unit="feet"), "layers[2].conditions.height_unit: 'feet' must be one of"),
    (dict(min_height=float("nan")), "layers[2].conditions.min_height: nan must be finite"),
])
def test_validation_names_field_path_and_value(kwargs, message):
    with pytest.raises(SceneValidationError) as err:
        S.validate_scene(scene_with(**kwargs))
    assert message in str(err.value)


@pytest.mark.parametrize("mutate,message", [
    (lambda s: setattr(s.root.children[0].colour_noise, "persistence", 0.0),
     "layers[1].colour_noise.persistence: 0.0 is outside (0, 1]"),
    (lambda s: setattr(s.root.children[0].colour_noise, "octaves", 65),
     "layers[1].colour_noise.octaves: 65 is outside 0..64"),
    (lambda s: setattr(s.root.children[0].colour_noise, "octaves", 2.5),
     "layers[1].colour_noise.octaves: 2.5 must be an integer"),
    (lambda s: setattr(s.root.children[0], "colours", [(1, 1, 1)] * 3),
     "layers[1].colours"),
    (lambda s: setattr(s.root.children[0], "colours", [(1.5, 0, 0)] * 4),
     "layers[1].colours[0][0]: 1.5 is outside 0..1"),
    (lambda s: setattr(s.camera, "fov_deg", 180.0), "camera.fov_deg: 180.0 is outside (0, 180)"),
    (lambda s: setattr(s.image, "samples", 0), "image.samples: 0 is outside"),
    (lambda s: setattr(s.root.conditions, "use_min_slope", True), "layers[0].conditions"),
    (lambda s: setattr(s.terrain, "generator", None), "terrain: None needs either a path or a generator"),
    (lambda s: setattr(s.image, "max_error", -0.01), "image.max_error: -0.01"),
    (lambda s: (setattr(s.image, "max_error", 0.01), setattr(s.image, "time_budget_s", 5.0)),
     "image.time_budget_s: 5.0 is set together with image.max_error: choose one"),
    (lambda s: setattr(s.terrain, "cell_size_y_m", 30.0),
     "terrain.cell_size_y_m: 30.0 needs terrain.cell_size_m too"),
    (lambda s: setattr(s.terrain, "byte_order", "middle"), "terrain.byte_order"),
    (lambda s: setattr(s.terrain, "erosion", __import__(
        "rtc_terrain.terrain_model.erosion", fromlist=["x"]).ErosionParams(rain=-1.0)),
     "terrain.erosion.rain: -1"),
])
def test_more_validation_messages(mutate, message):
    s = scene_with()
    mutate(s)
    with pytest.raises(SceneValidationError) as err:
        S.validate_scene(s)
    assert message in str(err.value)


def test_min_equal_max_is_valid():
    S.validate_scene(scene_with(use_min_slope=True, min_slope=30, use_max_slope=True, max_slope=30))


def test_toml_round_trip_keeps_everything(tmp_path):
    s = scene_with(use_min_height=True, min_height=0.25, height_unit="ratio", crossover_height=0.1,
                   use_crossover_noise=True)
    s.root.children[0].children.append(L.Layer(name='Wet "sand"', colours=[(0.1, 0.2, 0.3)] * 4))
    s.root.children[1].colours = [(65 / 255, 49 / 255, 41 / 255)] * 4
    s.notes = "line one\nline two"
    path = scene_io.save_scene(s, tmp_path / "s.toml")
    back = scene_io.load_scene(path)
    back.source_dir = None
    assert back == s
    assert '"#413129"' in path.read_text()


def test_save_refuses_to_overwrite(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("keep me")
    with pytest.raises(SceneFileError, match="already exists"):
        scene_io.save_scene(S.Scene(), p)
    assert p.read_text() == "keep me"
    scene_io.save_scene(S.Scene(), p, overwrite=True)
    assert "schema_version" in p.read_text()


@pytest.mark.parametrize("text,message", [
    ("name = 'x'\n[[layers]]\nname='B'\n", "schema_version: None is missing"),
    ("schema_version = 99\n[[layers]]\nname='B'\n", "schema_version: 99 is not supported"),
    ("schema_version = 1\n", "layers: None must be a non-empty"),
    ("schema_version = 1\n[[layers]]\nname='B'\ncolourz=1\n", "layers[0].colourz: 1 is not a known field"),
    ("schema_version = 1\n[[layers]]\nname='B'\n[[layers]]\nname='C'\ndepth=3\n", "layers[1].depth"),
    ("schema_version = 1\n[camera]\nfov_deg='wide'\n[[layers]]\nname='B'\n", "camera.fov_deg: 'wide' must be a number"),
    ("schema_version = 1\n[[layers]]\nname='B'\ncolours=['#12345','#000000','#000000','#000000']\n",
     "layers[0].colours[0]: '#12345' is not a colour"),
    ("schema_version = 1\n[[layers]\n", "is not valid TOML"),
])
def test_bad_scene_text_gives_one_clear_error(text, message):
    with pytest.raises((SceneValidationError, SceneFileError)) as err:
        scene_io.loads_scene(text, "bad.toml")
    assert message in str(err.value) and "bad.toml" in str(err.value)


def test_missing_scene_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneFileError, match="cannot be read"):
        scene_io.load_scene(tmp_path / "nope.toml")


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: p.stem)
def test_presets_load_validate_and_state_their_choices(path):
    s = scene_io.load_scene(path)
    assert s.notes.strip(), "a preset says what the thesis gave and what we chose"
    if path.stem != "default":
        assert "Thesis:" in s.notes and "We chose:" in s.notes
    if s.terrain.path:
        assert (pathlib.Path(s.source_dir) / s.terrain.path).is_file()


def test_ruapehu_preset_has_the_thesis_numbers():
    s = scene_io.load_scene(ROOT / "scenes" / "ruapehu.toml")
    base, rock, snow = [e.layer for e in L.iter_preorder(s.root)]
    assert base.colours[0] == (65 / 255, 49 / 255, 41 / 255)
    assert (rock.conditions.min_height, rock.conditions.crossover_height) == (13.38, 25.78)
    assert (rock.conditions.min_slope, rock.conditions.max_slope, rock.conditions.crossover_slope) == (1, 5, 3)
    assert (snow.conditions.min_height, snow.conditions.crossover_height, snow.conditions.max_slope) == (17.85, 35.7, 50)
    assert snow.colour_noise == L.NoiseParams(0.2, 0.7, 4, 0.5)


def test_model_imports_without_bpy():
    code = ("import sys; sys.path.insert(0, %r); import conftest; "
            "import rtc_terrain.terrain_model.scene_io, rtc_terrain.terrain_model.reference, "
            "rtc_terrain.terrain_model.preview, rtc_terrain.terrain_model.terrain, "
            "rtc_terrain.terrain_model.plan; "
            "import importlib, pkgutil, rtc_terrain.terrain_model as m; "
            "[importlib.import_module(i.name) for i in pkgutil.walk_packages(m.__path__, m.__name__ + '.')]; "
            "assert 'bpy' not in sys.modules, 'bpy imported'; print('ok')") % str(ROOT / "tests")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
