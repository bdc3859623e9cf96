"""The evaluation runner end to end on the tiny built dataset, with real policy files."""

import json
import os
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import torch

from v2sf_eval.baselines import save_cpg_baseline
from v2sf_eval.cli import main
from v2sf_eval.policy import ANY_FISH, MLPPolicy, PolicyMetadata, save
from v2sf_eval.results.schema import validate_result
from v2sf_eval.results.store import content_digest, read_result
from v2sf_eval.rollout import Rollout
from v2sf_eval.runner import EvaluationRequest, evaluate, rollouts_of

META = PolicyMetadata(name="broken", method="test")


@pytest.fixture(scope="module")
def cpg_result(tiny_dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("cpg")
    policy = save_cpg_baseline(folder / "cpg.safetensors")
    request = EvaluationRequest(episodes=2)
    return policy, evaluate(policy, request, source=tiny_dataset, results_dir=folder / "results", progress=False)


def test_the_cpg_baseline_gives_a_valid_complete_result(cpg_result, tiny_dataset):
    _, (result, path) = cpg_result
    assert validate_result(result) == []
    assert read_result(path) == json.loads(path.read_text())
    tasks = {episode["task"] for episode in result["episodes"]}
    assert tasks == {"trajectory_following", "free_swimming"}
    # a benchmark fish without an asset (too few side-on frames at this tiny scale) is failed with the reason
    missing = [e for e in result["episodes"] if e["status"] != "ok"]
    assert all(e["status"] == "failed" and e["reason"].startswith("no simulation asset") for e in missing)
    ran = [e for e in result["episodes"] if e["status"] == "ok"]
    assert ran
    task1 = [e for e in ran if e["task"] == "trajectory_following"]
    assert all({"completed", "frechet_dist_bl", "wasserstein_curvature", "dominant_freq_error_hz",
                "tailbeat_freq_error_hz"} <= set(e["metrics"]) for e in task1)
    assert result["aggregates"]["trajectory_following"]["counts"]["ok"] == len(task1)
    for task, whole in result["evaluation"]["benchmark"].items():  # the whole benchmark, whatever --episodes ran
        ran_task = [e for e in result["episodes"] if e["task"] == task]
        assert whole["fish"] == len({e["fish_id"] for e in ran_task}) and whole["episodes"] > len(ran_task)
    rollouts = sorted(rollouts_of(path).glob("*.npz"))
    assert len(rollouts) == len(ran)
    rollout = Rollout.load(rollouts[0])
    assert rollout.sim_curvature.shape[1] == 20 and rollout.real_xy_bl.shape == (150, 2)
    np.testing.assert_allclose(rollout.sim_xy_bl[0], 0.0, atol=1e-9)


def test_the_same_policy_and_seed_give_the_same_result(cpg_result, tiny_dataset, tmp_path):
    policy, (first, first_path) = cpg_result
    again, again_path = evaluate(policy, EvaluationRequest(episodes=2), source=tiny_dataset, results_dir=tmp_path,
                                 workers=2, progress=False)
    assert content_digest(again) == content_digest(first)  # identical but for the timing block
    assert again_path.name.split("-")[0] == first_path.name.split("-")[0] and first_path.is_file()


def test_broken_policies_fail_their_episodes_with_reasons(tiny_dataset, tmp_path):
    wrong_size = save(tmp_path / "wrong.safetensors", {ANY_FISH: MLPPolicy([3, 4])}, tasks=["free_swimming"],
                      action_space="blm", metadata=META)
    result, _ = evaluate(wrong_size, EvaluationRequest(episodes=1), source=tiny_dataset, results_dir=tmp_path,
                         progress=False)
    assert result["episodes"] and all(e["status"] == "failed" and "policy error" in e["reason"] for e in result["episodes"])
    assert any("trajectory_following skipped" in note for note in result["notes"])
    assert validate_result(result) == []

    from v2sf_sim.envs.batch import FishBatch

    fish_id = next(e["fish_id"] for e in result["episodes"] if e["reason"].startswith("policy error"))
    size = FishBatch("free_swimming", fish_id, "blm", tiny_dataset).observation_space.shape[0]
    nan = MLPPolicy([size, 4])
    with torch.no_grad():
        nan.mean[0].weight.fill_(float("nan"))
    path = save(tmp_path / "nan.safetensors", {fish_id: nan}, tasks=["free_swimming"], action_space="blm", metadata=META)
    result, _ = evaluate(path, EvaluationRequest(episodes=1, fish=(fish_id,)), source=tiny_dataset,
                         results_dir=tmp_path, progress=False)
    assert [e["reason"] for e in result["episodes"]] == ["NaN or infinite action at step 0"]


def test_the_command_line(cpg_result, tiny_dataset, tmp_path, capsys, monkeypatch):
    policy, (result, path) = cpg_result
    assert main(["validate", str(policy)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["show", str(path)]) == 0
    shown = capsys.readouterr().out
    assert "trajectory_following" in shown and "completion_rate" in shown
    assert "dominant_freq_error_hz" in shown and "tailbeat_freq_error_hz" in shown
    failed = Counter(e["reason"] for e in result["episodes"] if e["status"] == "failed")
    for reason, count in failed.items():  # the reasons, counted
        assert f"  {count} failed: {reason}" in shown
    assert "lower is better" in shown and "higher is better" in shown
    assert main(["submit", str(policy), "--source", str(tiny_dataset), "--results", str(tmp_path), "--episodes", "1",
                 "--task", "free_swimming", "--quiet"]) == 0
    submitted = capsys.readouterr().out
    assert "result:" in submitted and "next:" in submitted and "v2sf-leaderboard build" in submitted
    assert "of the benchmark's" in submitted  # one episode of each fish: a partial run, and it says so
    ran = next(e for e in result["episodes"] if e["status"] == "ok")
    out = tmp_path / "one.rrd"
    assert main(["view", str(path), "--task", ran["task"], "--fish", ran["fish_id"], "--episode", str(ran["episode"]),
                 "--out", str(out)]) == 0
    viewed = capsys.readouterr().out
    assert f"{out}: 1 episode(s)" in viewed and ran["fish_id"] in viewed and f"rerun {out}" in viewed
    monkeypatch.setattr("v2sf_eval.cli.shutil.which", lambda name: None)  # a machine without FFmpeg
    assert main(["view", str(path), "--fish", ran["fish_id"], "--episode", str(ran["episode"]), "--video", "h264",
                 "--out", str(tmp_path / "h264.rrd")]) == 0
    assert "warning: no ffmpeg on PATH" in capsys.readouterr().err
    assert main(["view", str(path), "--fish", "nosuch_001", "--out", str(tmp_path / "x.rrd")]) == 1
    assert "no roll-out of fish nosuch_001" in capsys.readouterr().err and not (tmp_path / "x.rrd").exists()
    assert main(["submit", str(tmp_path / "missing.safetensors"), "--source", str(tiny_dataset)]) != 0
    assert "no such policy file" in capsys.readouterr().err


def _other_filesystem(tmp_path):
    """A folder on another file system than the temp dir: /dev/shm, else a tmpfs mounted for the test."""
    import os
    import subprocess
    import tempfile

    temp_device = os.stat(tempfile.gettempdir()).st_dev
    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK) and os.stat(shm).st_dev != temp_device:
        return Path(tempfile.mkdtemp(dir=shm, prefix="v2sf-results-")), None
    mount = tmp_path / "tmpfs"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("no second file system: /dev/shm is missing and mounting a tmpfs is not allowed")
    return mount, mount


def test_results_on_another_file_system_than_the_temp_dir_and_a_v1_file(tiny_dataset, tmp_path):
    import shutil
    import subprocess
    import tempfile

    results, mounted = _other_filesystem(tmp_path)
    legacy = tmp_path / "cpg_v1.pt"
    torch.save({"format": "video2swimfish.policy", "version": 1, "tasks": ["free_swimming"], "action_space": "cpg",
                "metadata": {"name": "v1 cpg"}, "networks": {ANY_FISH: {"architecture": {"name": "zero"},
                                                                        "observation_spec": None, "state_dict": {}}}},
               legacy)
    try:
        assert os.stat(results).st_dev != os.stat(tempfile.gettempdir()).st_dev
        result, path = evaluate(legacy, EvaluationRequest(tasks=("free_swimming",), episodes=1), source=tiny_dataset,
                                results_dir=results, progress=False)
        assert path.parent == results and read_result(path) == json.loads(path.read_text())
        assert any("v1 policy file" in note for note in result["notes"])
        ran = [e for e in result["episodes"] if e["status"] == "ok"]
        assert ran and len(list(rollouts_of(path).glob("*.npz"))) == len(result["episodes"])
        assert not list(results.glob(".staging-*"))
    finally:
        if mounted is not None:
            subprocess.run(["umount", str(mounted)], check=False)
        else:
            shutil.rmtree(results, ignore_errors=True)


def test_the_staging_folder_is_removed_when_the_run_fails(cpg_result, tiny_dataset, tmp_path, monkeypatch):
    from v2sf_eval import runner

    policy, _ = cpg_result

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner, "write_result", full_disk)
    with pytest.raises(OSError, match="No space left"):
        evaluate(policy, EvaluationRequest(tasks=("free_swimming",), episodes=1), source=tiny_dataset,
                 results_dir=tmp_path, progress=False)
    assert not list(tmp_path.glob(".staging-*")) and not list(tmp_path.glob("*.json"))


def test_a_scripted_gait_completes_a_real_task_one_episode_through_the_runner(cpg_result, tiny_dataset, tmp_path):
    """The open-loop CPG baseline swims bluegill_001's episodes 0, 1, 4 and 5 of the tiny set to the path's end
    (measured on episodes v2; none of bluegill_002's); at least one must complete: the environment ends it there
    and the runner scores it completed."""
    from v2sf_eval.policy import load
    from v2sf_eval.rollout import rollout_file_name
    from v2sf_eval.runner import run_fish

    policy, _ = cpg_result
    records = run_fish(str(policy), load(policy).sha256, False, "trajectory_following", "bluegill_001", [0, 1, 4, 5],
                       str(tiny_dataset), "panel", 0, str(tmp_path))
    assert all(record["status"] == "ok" for record in records)
    completed = [record for record in records if record["metrics"]["completed"] == 1.0]
    assert completed, [record["metrics"]["completed"] for record in records]
    for record in completed:  # terminated on completion, well before the 60 s (1,800 steps) time limit
        steps = len(Rollout.load(tmp_path / rollout_file_name("trajectory_following", "bluegill_001", record["episode"])).t_s)
        assert steps < 1800
