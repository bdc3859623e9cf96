"""The ROV case study in v2sf_eval: the prey's policy file, training (writes a loadable policy, resumes), evaluation."""

import json
from dataclasses import replace

import numpy as np
import pytest

from loaders import load
from v2sf_data.contracts import FREE_SWIMMING, ROV_CAPTURE
from v2sf_eval.capture_eval import (CONVERGED_UPDATES, PAPER_EPOCH_STEPS, capture_figure, epochs_to_convergence,
                                    evaluate_capture, record_capture)
from v2sf_eval.policy import MLPPolicy, PolicyError, PolicyMetadata, save
from v2sf_eval.policy import load as load_policy
from v2sf_eval.rov_prey import prey_from_policy
from v2sf_eval.training.checkpoints import load_checkpoint
from v2sf_eval.training.methods import TrainingRequest, train
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.tasks.rov_capture import OPEN_LOOP_CPG, RovCapture


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    free = {row["fish_id"] for row in load("fish", tiny_dataset) if row["in_free_swimming"]}
    return next(row["fish_id"] for row in load("assets", tiny_dataset) if row["fish_id"] in free)


def _prey_file(path, fish_id, tiny_dataset, task=FREE_SWIMMING, key=None):
    """A real free-swimming policy file for ``fish_id`` (a small untrained MLP of the right sizes)."""
    batch = FishBatch(FREE_SWIMMING, fish_id, "blm", tiny_dataset, threads=1)
    spec = batch.observation_spec
    batch.close()
    network = MLPPolicy([spec["size"], 8, spec["action_size"]])
    return save(path, {key or fish_id: network}, tasks=[task], action_space="blm",
                metadata=PolicyMetadata(name="test prey"), observation_specs={key or fish_id: spec})


@pytest.fixture(scope="module")
def trained(tiny_dataset, fish_id, tmp_path_factory):
    folder = tmp_path_factory.mktemp("rov")
    prey = _prey_file(folder / "prey.safetensors", fish_id, tiny_dataset)
    request = TrainingRequest("rov_capture", ROV_CAPTURE, fish_id, folder / "rov.safetensors", source=tiny_dataset,
                              steps=1, threads=1, progress=False, prey=prey)
    return request, train(request)


def test_the_prey_swims_by_its_policy_file_and_the_cpg_is_flagged(tiny_dataset, fish_id, trained):
    request, _ = trained
    prey = prey_from_policy(request.prey, fish_id)
    assert prey.label.startswith("test prey") and prey.action_space == "blm" and prey.observation_size
    runs = {}
    for name, driver in (("policy", prey), ("cpg", prey_from_policy(None, fish_id))):
        capture = RovCapture(fish_id, tiny_dataset, driver, threads=1)
        capture.reset_env(0, 0)
        for _ in range(15):
            capture.step(np.zeros((1, 9)))
        runs[name] = (capture.info()["prey"], capture.state.position[0].copy())
        capture.close()
    assert runs["cpg"][0] == OPEN_LOOP_CPG and runs["policy"][0] == prey.label
    assert not np.allclose(runs["cpg"][1], runs["policy"][1])  # two drivers, two swims


def test_bad_prey_files_and_fish_get_one_line_errors(tiny_dataset, fish_id, tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        prey_from_policy(tmp_path / "missing.safetensors", fish_id)
    other_task = _prey_file(tmp_path / "task1.safetensors", fish_id, tiny_dataset, task="trajectory_following")
    with pytest.raises(PolicyError, match="made for trajectory_following, not free_swimming"):
        prey_from_policy(other_task, fish_id)
    other_fish = _prey_file(tmp_path / "other.safetensors", fish_id, tiny_dataset, key="catfish_999")
    with pytest.raises(PolicyError, match=f"no network of {fish_id}"):
        prey_from_policy(other_fish, fish_id)
    with pytest.raises(ValueError) as unknown:
        RovCapture("catfish_999", tiny_dataset, threads=1)
    assert "catfish_999" in str(unknown.value) and "\n" not in str(unknown.value)


def test_bad_training_requests_are_refused(tiny_dataset, fish_id, tmp_path):
    out = tmp_path / "rov.safetensors"
    for request, message in (
            (TrainingRequest("rov_capture", FREE_SWIMMING, fish_id, out), "own task rov_capture only"),
            (TrainingRequest("rov_capture", ROV_CAPTURE, fish_id, out, reward="published"), "unknown rov_capture variant"),
            (TrainingRequest("rov_capture", ROV_CAPTURE, fish_id, out, hydrodynamics="reactive"), "panel"),
            (TrainingRequest("blm_il", FREE_SWIMMING, fish_id, out, prey=out), "takes none")):
        with pytest.raises(ValueError, match=message):
            train(request)


def test_a_tiny_training_run_writes_a_loadable_policy_and_resumes(trained, fish_id):
    request, path = trained
    policy = load_policy(path)
    assert policy.tasks == (ROV_CAPTURE,) and policy.action_space == "rov"
    assert policy.spec_for(fish_id)["task"] == ROV_CAPTURE and policy.spec_for(fish_id)["size"] == 34
    action = policy.actor_for(fish_id).act(np.zeros((2, 34), np.float32), 9)
    assert action.shape == (2, 9) and np.isfinite(action).all()
    assert load_checkpoint(request.run_dir / "checkpoint.safetensors")["update"] == 1
    more = TrainingRequest(**{**vars(request), "steps": 2 * 4096})
    train(more, resume=True)
    assert load_checkpoint(request.run_dir / "checkpoint.safetensors")["update"] == 2
    rows = (request.run_dir / "log.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in rows[1:]] == ["1", "2"]
    with pytest.raises(ValueError, match="other prey"):
        train(TrainingRequest(**{**vars(request), "prey": None}), resume=True)


def test_the_evaluation_is_deterministic_and_its_interval_holds_the_rate(trained, fish_id, tiny_dataset, tmp_path):
    request, path = trained
    first, runs, fish = evaluate_capture(path, fish_id, request.prey, tiny_dataset, episodes=3, n_envs=2, keep=True)
    again, _, _ = evaluate_capture(path, fish_id, request.prey, tiny_dataset, episodes=3, n_envs=3)
    assert replace(first, n_envs=0) == replace(again, n_envs=0) and first.episodes == 3 and len(runs) == 3
    assert first.ci95[0] <= first.success_rate <= first.ci95[1]
    assert all(len(run.body_pos) == run.steps for run in runs)
    json.dumps(first.to_json(), allow_nan=False)
    with pytest.raises(PolicyError, match="not rov_capture"):
        evaluate_capture(request.prey, fish_id, None, tiny_dataset, episodes=1)
    assert fish.model.nbody > len(fish.bone_body_ids)  # the combined model: the vehicle's bodies too
    assert record_capture(runs[0], fish.model, fish.bone_body_ids, tmp_path / "c.rrd").stat().st_size > 1000
    assert capture_figure(runs[0], fish.model, fish.bone_body_ids, tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("rates, expected", [([0.1, 0.96, 0.97, 1, 1, 1, 0.99], 2), ([0.96, 1, 0.5, 1, 1, 1, 1, 1], 4),
                                             ([1, 1, 1, 1], None), (["", 1, 1, 1, 1, 1], 2)])
def test_epochs_to_convergence_is_the_first_of_five_converged_updates(tmp_path, rates, expected):
    log = tmp_path / "log.csv"
    log.write_text("update,steps,seconds,completion_rate\n" + "".join(
        f"{k + 1},{(k + 1) * 4096},{k * 2.0},{rate}\n" for k, rate in enumerate(rates)))
    found = epochs_to_convergence(log)
    assert found["update"] == expected and CONVERGED_UPDATES == 5
    if expected is not None:
        assert found["paper_epochs"] == expected * 4096 / PAPER_EPOCH_STEPS


def test_view_writes_the_recording_of_a_capture_result_by_running_its_episode_again(trained, fish_id, tiny_dataset,
                                                                                    tmp_path, capsys):
    from v2sf_eval.capture_eval import read_capture_result, replay
    from v2sf_eval.cli import main

    request, path = trained
    report = tmp_path / "capture.json"
    assert main(["capture", str(path), "--fish", fish_id, "--prey", str(request.prey), "--source", str(tiny_dataset),
                 "--episodes", "2", "--json", str(report), "--record", str(tmp_path / "shown.rrd"),
                 "--figure", str(tmp_path / "shown.png")]) == 0
    assert (tmp_path / "shown.rrd").stat().st_size > 1000 and (tmp_path / "shown.png").read_bytes()[:4] == b"\x89PNG"
    result = read_capture_result(report)
    assert result["kind"] == "rov_capture" and result["policy"] == str(path)
    _, runs, _ = evaluate_capture(path, fish_id, request.prey, tiny_dataset, episodes=2, keep=True)
    again, _ = replay(result, 1)
    assert again.steps == runs[1].steps and np.array_equal(again.body_pos[-1], runs[1].body_pos[-1])  # bit for bit
    out = tmp_path / "capture.rrd"
    assert main(["view", str(report), "--out", str(out), "--episode", "1"]) == 0
    assert out.stat().st_size > 1000 and "capture episode 1" in capsys.readouterr().out
    assert read_capture_result(path) is None  # a policy file is no capture result
    with pytest.raises(ValueError, match="not one of the result's 0..1"):
        replay(result, 2)
    broken = {**result, "policy": str(tmp_path / "gone.safetensors")}
    with pytest.raises(ValueError, match="gone.safetensors: the result's policy file is not there"):
        replay(broken)
