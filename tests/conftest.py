"""Shared fixtures."""

import pytest


@pytest.fixture(scope="session")
def fast_run(tmp_path_factory):
    """The README's main job, once per test session: the whole bedroom preset at the --fast settings."""
    from text2room.cli import main

    out = tmp_path_factory.mktemp("run") / "bedroom"
    code = main(["generate", "a bedroom with a bed and a wardrobe", "--backend", "synthetic", "--fast",
                 "--out", str(out), "--quiet"])
    assert code == 0
    return out
