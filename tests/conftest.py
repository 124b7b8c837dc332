"""Shared fixtures.

Tests marked ``slow`` take more than about 20 s each here (or share a fixture that does): ``python -m pytest
-m "not slow"`` leaves them out for a quick run; CI runs everything.
"""

import json

import pytest

BEDROOM = "a bedroom with a bed and a wardrobe"
# a short run: 3 trajectories of the preset at the --fast settings
SHORT = {"trajectory": {"max_trajectories": 3}, "completion": {"max_poses": 4}}
# the meshes a finished run writes
MESHES = ("mesh_stage1.ply", "mesh_stage2.ply", "mesh.ply")


@pytest.fixture(scope="session")
def fast_run(tmp_path_factory):
    """The README's main job, once per test session: the whole bedroom preset at the --fast settings."""
    from text2room.cli import main

    out = tmp_path_factory.mktemp("run") / "bedroom"
    code = main(["generate", BEDROOM, "--backend", "synthetic", "--fast", "--out", str(out), "--quiet"])
    assert code == 0
    return out


@pytest.fixture(scope="session")
def short_config(tmp_path_factory):
    """Path of a --config file with the :data:`SHORT` settings."""
    p = tmp_path_factory.mktemp("cfg") / "short.json"
    p.write_text(json.dumps(SHORT))
    return str(p)


@pytest.fixture
def run_cli(capsys):
    """``run_cli(args) -> (exit code, stdout, stderr)`` of ``text2room.cli.main(args)``."""
    from text2room.cli import main

    def run(args):
        code = main(args)
        cap = capsys.readouterr()
        return code, cap.out, cap.err

    return run


@pytest.fixture(scope="session")
def assert_same_meshes():
    """``assert_same_meshes(a, b)``: the run folders ``a`` and ``b`` hold byte-identical :data:`MESHES`."""

    def check(a, b):
        for name in MESHES:
            assert (a / name).read_bytes() == (b / name).read_bytes(), (a, name)

    return check


@pytest.fixture(scope="session")
def bedroom():
    """The synthetic ground-truth room of the :data:`BEDROOM` prompt, seed 0 (tests only read it)."""
    from text2room.synthetic import build_room

    return build_room(BEDROOM, seed=0)


@pytest.fixture(scope="session")
def bedroom_gt(bedroom):
    """A :class:`GroundTruthRenderer` of :func:`bedroom` (its cache holds the last render only)."""
    from text2room.synthetic import GroundTruthRenderer

    return GroundTruthRenderer(bedroom)
