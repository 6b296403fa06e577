"""bimanus.hand: init, check and preview, as the CLI does them."""

import os
import shutil
from pathlib import Path

import pytest
import trimesh

import bimanus
from conftest import REPO, cli


def pentad_without_profile(tmp_path) -> Path:
    hands = tmp_path / "pentad"
    shutil.copytree(bimanus.data.hands("pentad"), hands)
    (hands / "profile.toml").unlink()
    return hands


def test_init_check_preview(tmp_path):
    hands = pentad_without_profile(tmp_path)
    profile = bimanus.hand.init(hands, hands / "profile.toml")
    assert profile == hands / "profile.toml" and "[right]" in profile.read_text()
    with pytest.raises(bimanus.BimanusError, match="exists"):
        bimanus.hand.init(hands, profile)
    bimanus.hand.init(hands, profile, force=True)

    findings = bimanus.hand.check(hands)
    assert findings and all(f.severity in ("error", "warning", "info") for f in findings)
    assert not [f for f in findings if f.severity == "error"], findings
    shown = cli("hand", "check", "--hands", hands).stdout.splitlines()
    assert [str(f) for f in findings] == shown[:-1]

    glb = bimanus.hand.preview(hands, tmp_path / "preview.glb")
    scene = trimesh.load_scene(glb)
    assert len(scene.geometry) > 2

    cli_profile = tmp_path / "cli_profile.toml"
    cli("hand", "init", "--hands", hands, "-o", cli_profile)
    assert cli_profile.read_text() == profile.read_text()


def test_init_refuses_a_urdf_as_output(tmp_path):
    hands = pentad_without_profile(tmp_path)
    with pytest.raises(bimanus.BimanusError):
        bimanus.hand.init(hands, hands / "pentad_right.urdf", force=True)


def test_check_of_the_shared_allegro_pair():
    shared = REPO.parent / "shared" / "hands" / "allegro"
    if not shared.is_dir():
        # As the Rust tests do: under CI the shared data must be there.
        assert os.environ.get("CI", "") in ("", "0", "false"), f"{shared} is missing under CI"
        pytest.skip(f"{shared} not found (../shared is absent); the allegro check did not run")
    findings = bimanus.hand.check(shared, REPO / "assets/hands/allegro/profile.toml")
    assert not [f for f in findings if f.severity == "error"], findings
