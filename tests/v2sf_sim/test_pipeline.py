"""Recording -> extraction -> asset, cached by input hash; the v2sf-data assets command."""

import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from v2sf_data.behavior.profiles import PROFILES_FILE, BodyProfiles
from v2sf_data.schema import BUILD_DIR
from v2sf_sim.assets.export import MJCF_FILE
from v2sf_sim.assets.pipeline import make_asset

BIN = Path(sys.executable).parent


@pytest.fixture()
def extraction(tiny_dataset, tmp_path):
    folder = tmp_path / "extraction"
    shutil.copytree(tiny_dataset / BUILD_DIR / "bluegill_001", folder)
    return folder


def test_an_asset_is_made_once_and_remade_when_its_inputs_or_code_change(extraction, tmp_path, monkeypatch):
    first = make_asset(extraction, tmp_path / "asset")
    assert not first.cached and first.passed and first.fish_id == "bluegill_001" and first.n_bones >= 5
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "asset" / MJCF_FILE))
    assert model.nu == 3 * (first.n_bones - 1)
    assert make_asset(extraction, tmp_path / "asset").cached
    profiles = BodyProfiles.load(extraction / PROFILES_FILE)
    BodyProfiles(profiles.stations, profiles.half_width_bl * 1.1, profiles.half_height_bl, profiles.body_length_m).save(
        extraction / PROFILES_FILE)
    assert not make_asset(extraction, tmp_path / "asset").cached
    from v2sf_sim.assets import pipeline

    monkeypatch.setattr(pipeline, "ASSETS_VERSION", "upgraded")  # the asset code changed: made again, once
    assert not make_asset(extraction, tmp_path / "asset").cached
    assert make_asset(extraction, tmp_path / "asset").cached


def test_an_extraction_without_profiles_is_named(extraction, tmp_path):
    (extraction / PROFILES_FILE).unlink()
    with pytest.raises(ValueError, match="no profiles.npz; the extraction measured no body profiles"):
        make_asset(extraction, tmp_path / "asset")


def test_the_command(tiny_recordings, tmp_path):
    recording = next(r for r in tiny_recordings if r.name == "bluegill_002")
    result = subprocess.run([str(BIN / "v2sf-data"), "assets", str(recording), "--out", str(tmp_path / "asset")],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "bluegill_002:" in result.stdout and "stage 1 passed" in result.stdout
    assert (tmp_path / "asset" / MJCF_FILE).is_file()
    bad = subprocess.run([str(BIN / "v2sf-data"), "assets", str(tmp_path), "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "neither a recording folder" in bad.stderr


def test_the_build_fills_the_assets_config(tiny_dataset):
    import loaders

    rows = {row["fish_id"]: row for row in loaders.load("assets", source=tiny_dataset)}
    assert len(rows) == 4
    made = [row for row in rows.values() if row["mjcf"]]
    assert made, "at least one tiny fish has enough side-on frames for an asset"
    for row in made:
        assert row["mjcf"].startswith(str(tiny_dataset)) and row["stage1_passed"] and row["n_bones"] >= 5
        assert row["silhouette_iou"] >= 0.85  # the mesh's side view against the canonical frame
        model = mujoco.MjModel.from_xml_path(row["mjcf"])
        assert model.nu == 3 * (row["n_bones"] - 1)
    for row in rows.values():
        if not row["mjcf"]:
            assert not row["stage1_passed"] and row["failures"][0].startswith("no body profiles")


def test_a_brought_mesh_becomes_the_skin(extraction, tmp_path):
    from v2sf_sim.assets.backends import GeometricBackend, MeshFileBackend

    profiles = BodyProfiles.load(extraction / PROFILES_FILE)
    brought = GeometricBackend().mesh(profiles)
    brought.apply_scale(10.0)  # another unit, as a service might send it
    brought.export(tmp_path / "service.stl")
    report = make_asset(extraction, tmp_path / "asset", backend=MeshFileBackend(tmp_path / "service.stl"))
    assert report.passed and not report.cached
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "asset" / MJCF_FILE))
    assert model.nu == 3 * (report.n_bones - 1)
    assert not make_asset(extraction, tmp_path / "asset").cached  # another backend: made again


def test_the_command_with_a_vlm_scorer(tiny_recordings, tmp_path, chat_server):
    """``--canonical-scorer``: the server is asked, its choice and reason land in canonical.json;
    an extraction folder or a scorer without a model is refused."""
    import json

    recording = next(r for r in tiny_recordings if r.name == "bluegill_002")
    chat_server.answer = lambda body: (200, json.dumps({"scores": [
        {"candidate": k, "score": 0.5 + 0.1 * k, "reason": f"pose {k}"}
        for k in range(sum(part["type"] == "image_url" for part in body["messages"][-1]["content"]))]}))
    out = tmp_path / "asset"
    command = [str(BIN / "v2sf-data"), "assets", str(recording), "--out", str(out),
               "--canonical-scorer", chat_server.url + "/v1", "--canonical-model", "qwen-test"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    canonical = json.loads((out / "extraction" / "canonical.json").read_text())
    n_candidates = sum(part["type"] == "image_url" for part in chat_server.requests[0]["body"]["messages"][-1]["content"])
    assert canonical["scorer"] == "openai-chat:qwen-test" and canonical["reason"] == f"pose {n_candidates - 1}"
    assert chat_server.requests[0]["body"]["model"] == "qwen-test" and len(chat_server.requests) == 1
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "(cached)" in again.stdout and len(chat_server.requests) == 1
    refused = subprocess.run([str(BIN / "v2sf-data"), "assets", str(out / "extraction"), "--out", str(tmp_path / "x"),
                              "--canonical-scorer", chat_server.url, "--canonical-model", "m"],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 1 and "needs the recording folder" in refused.stderr
    alone = subprocess.run([str(BIN / "v2sf-data"), "assets", str(recording), "--out", str(tmp_path / "y"),
                            "--canonical-scorer", chat_server.url], capture_output=True, text=True, timeout=60)
    assert alone.returncode == 1 and "go together" in alone.stderr
