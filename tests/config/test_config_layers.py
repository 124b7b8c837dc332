"""config.layered: defaults < --config file < --fast < flags < --set, the one layering of the CLI, the API and
batch; and the floors of the config package (no module imports one below it in the list)."""

import ast
import json
import logging
from pathlib import Path

import pytest

import text2room.api
import text2room.config
from text2room import api
from text2room.cli import main
from text2room.config import default_config, fast_config, layered, update
from text2room.errors import ConfigError


def _file(tmp_path, data) -> Path:
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps(data))
    return path


def test_no_layer_is_the_defaults_and_a_base_is_left_unchanged():
    assert layered() == default_config()
    base = update(default_config(), {"seed": 7})
    assert layered(base=base) == base
    out = layered(None, ["camera.width=64"], base=base)
    assert out.camera.width == 64 and out.seed == 7 and base.camera.width == 512


def test_the_file_goes_over_the_defaults_and_set_over_the_file(tmp_path):
    path = _file(tmp_path, {"camera": {"width": 96}, "seed": 3, "fusion": {"method": "mesh"}})
    cfg = layered(path)
    assert (cfg.camera.width, cfg.camera.height, cfg.seed, cfg.fusion.method) == (96, 512, 3, "mesh")
    cfg = layered(path, ["camera.width=200", "seed=5", "camera.width=300"])  # in order: the last one wins
    assert (cfg.camera.width, cfg.seed, cfg.fusion.method) == (300, 5, "mesh")
    # everything no layer names is the default
    assert cfg == update(default_config(), {"camera": {"width": 300}, "seed": 5, "fusion": {"method": "mesh"}})


def test_fast_goes_over_the_file_and_flags_over_fast(tmp_path, caplog):
    path = _file(tmp_path, {"camera": {"width": 96, "height": 96}, "seed": 3, "trajectory": {"n_images": 2}})
    with caplog.at_level(logging.INFO, logger="text2room"):
        cfg = layered(path, ["camera.height=80"], fast=True, flags={"camera.width": (72, "--resolution")})
    # --fast's frame size over the file's, the flag's over --fast's, --set over all; --fast keeps the file's
    # n_images (it only fills in one that is unset)
    assert (cfg.camera.width, cfg.camera.height, cfg.trajectory.n_images, cfg.seed) == (72, 80, 2, 3)
    assert cfg.completion.score_resolution == fast_config().completion.score_resolution
    text = caplog.text
    assert "--fast replaces camera.height = 96 from --config with 128" in text
    assert "--resolution replaces camera.width = 96 from --config with 72" in text  # the file's value, not --fast's
    assert "--set replaces camera.height = 128 with 80" in text
    assert "--fast replaces camera.width" not in text  # a flag sets it: --fast's value never counts


def test_a_file_may_be_its_object_already_read():
    assert layered({"seed": 9}).seed == 9


@pytest.mark.parametrize("item,needle", [
    ("camera.widht=64", "--set: unknown setting 'camera.widht' (known: fov_deg, height, width)"),
    ("camera.width=-1", "--set: camera.width = -1, must be an integer in 16..4096"),
    ("camera.width", "--set: expected SECTION.KEY=VALUE"),
])
def test_a_bad_set_item_is_one_line_naming_its_key(item, needle):
    with pytest.raises(ConfigError) as info:
        layered(None, [item])
    text = str(info.value)
    assert text.startswith(needle) and "\n" not in text


def test_a_bad_file_or_flag_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"^config: unknown setting 'camra'"):
        layered(_file(tmp_path, {"camra": {}}))
    with pytest.raises(ConfigError, match=r"^config file not found: "):
        layered(tmp_path / "missing.json")
    with pytest.raises(ConfigError, match=r"^config: seed = -2, must be"):
        layered(flags={"seed": (-2, "--seed")})


def test_relative_paths_are_made_absolute_against_relative_to(tmp_path):
    path = _file(tmp_path, {"trajectory": {"trajectory": "mine.json"}, "models": {"start_image": "a.png"}})
    cfg = layered(path, ["models.start_image=b.png"], relative_to=tmp_path / "spec")
    assert cfg.trajectory.trajectory == str(tmp_path / "spec" / "mine.json")
    assert cfg.models.start_image == str(tmp_path / "spec" / "b.png")
    # a preset name and 'auto' are names, not paths
    assert layered({"trajectory": {"trajectory": "bedroom"}}, relative_to=tmp_path).trajectory.trajectory == "bedroom"
    assert layered(None, ["trajectory.trajectory=auto"], relative_to=tmp_path).trajectory.trajectory == "auto"
    assert layered(path).models.start_image == "a.png"  # without relative_to: as written


def test_the_cli_generate_layers_config_fast_flags_and_set(tmp_path, monkeypatch):
    seen = {}

    def generate(prompt, out, *, config, **kwargs):
        seen["config"] = config
        raise KeyboardInterrupt  # stop here: the command answers 130

    monkeypatch.setattr(text2room.api, "generate", generate)
    path = _file(tmp_path, {"camera": {"width": 96}, "seed": 3, "masks": {"erode_kernel": 5}})
    code = main(["generate", "a bedroom", "--config", str(path), "--fast", "--seed", "4", "--trajectory", "kitchen",
                 "--set", "masks.erode_kernel=9", "--out", str(tmp_path / "o")])
    assert code == 130
    expected = update(fast_config(update(default_config(), {"camera": {"width": 96}, "masks": {"erode_kernel": 5}})),
                      {"seed": 4, "trajectory": {"trajectory": "kitchen"}, "masks": {"erode_kernel": 9}})
    assert seen["config"] == expected
    flags = {"seed": (4, "--seed"), "trajectory.trajectory": ("kitchen", "--trajectory")}
    assert seen["config"] == layered(path, ["masks.erode_kernel=9"], fast=True, flags=flags)


def test_the_api_layers_fast_seed_and_backend_options_over_the_config():
    base = update(default_config(), {"camera": {"width": 96}})
    _, cfg, _ = api.resolve_run("a bedroom", base, seed=5, fast=True, backend_options={"steps": 7})
    assert (cfg.camera.width, cfg.seed, cfg.models.steps) == (128, 5, 7)
    with pytest.raises(ConfigError, match=r"^config: unknown setting 'models.stepz'"):
        api.resolve_run("a bedroom", base, backend_options={"stepz": 7})


# the config package's floors, bottom first: a module imports only modules before it (and text2room.errors);
# every import counts, at the top, inside a function or under TYPE_CHECKING
FLOORS = ["fields", "sections", "tree", "layers"]


def _config_imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:  # from .x import ...
            names.add((node.module or "").split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 2 and (node.module or "").startswith("config"):
            names.add((node.module or "").split(".")[1] if "." in (node.module or "") else "__init__")
    return names - {""}


def test_the_config_modules_import_only_the_floors_below_them():
    folder = Path(text2room.config.__file__).parent
    assert sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__") == sorted(FLOORS)
    for i, name in enumerate(FLOORS):
        imports = _config_imports(folder / f"{name}.py")
        assert imports <= set(FLOORS[:i]), (name, imports - set(FLOORS[:i]))
