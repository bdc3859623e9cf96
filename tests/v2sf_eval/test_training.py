"""Training: checkpoints, the log, PPO's resume, the methods' requests and policy files."""

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from v2sf_eval.training.checkpoints import load_checkpoint, save_checkpoint
from v2sf_eval.training.training_log import TrainingLog

json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**130, 2**130), st.text(max_size=8),
                      st.floats(allow_nan=False))
tensors = st.builds(lambda shape, seed: torch.from_numpy(np.random.default_rng(seed).standard_normal(shape)),
                    st.lists(st.integers(0, 3), max_size=3), st.integers(0, 9))
state = st.recursive(st.one_of(json_leaf, tensors), lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.one_of(st.text(max_size=5), st.integers(-5, 5)), inner, max_size=3)),
    max_leaves=12)


def _same(a, b) -> bool:
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


@given(state)
def test_a_checkpoint_gives_back_what_it_was_given(tmp_path_factory, value):
    path = tmp_path_factory.mktemp("checkpoint") / "state.safetensors"
    save_checkpoint(path, {"state": value})
    assert _same({"state": value}, load_checkpoint(path))


def test_an_optimiser_resumes_from_a_checkpoint_exactly(tmp_path):
    def steps(model, optimiser, n):
        for _ in range(n):
            optimiser.zero_grad()
            model(torch.ones(3, 4)).square().sum().backward()
            optimiser.step()

    torch.manual_seed(0)
    model = torch.nn.Linear(4, 2)
    optimiser = torch.optim.Adam(model.parameters(), lr=0.1)
    steps(model, optimiser, 2)
    save_checkpoint(tmp_path / "c.safetensors", {"model": model.state_dict(), "optimiser": optimiser.state_dict()})
    steps(model, optimiser, 3)
    resumed = torch.nn.Linear(4, 2)
    resumed_optimiser = torch.optim.Adam(resumed.parameters(), lr=0.1)
    saved = load_checkpoint(tmp_path / "c.safetensors")
    resumed.load_state_dict(saved["model"])
    resumed_optimiser.load_state_dict(saved["optimiser"])
    steps(resumed, resumed_optimiser, 3)
    assert torch.equal(resumed.weight, model.weight)


def test_a_checkpoint_refuses_what_it_cannot_store_and_a_foreign_file(tmp_path):
    with pytest.raises(TypeError, match="cannot checkpoint a set"):
        save_checkpoint(tmp_path / "c.safetensors", {"bad": {1, 2}})
    (tmp_path / "other.safetensors").write_bytes(b"\x02\x00\x00\x00\x00\x00\x00\x00{}")
    with pytest.raises(ValueError, match="not a video2swimfish training checkpoint"):
        load_checkpoint(tmp_path / "other.safetensors")


def test_the_log_keeps_the_rows_its_checkpoint_covers(tmp_path):
    log = TrainingLog(tmp_path / "log.csv")
    for update in range(1, 5):
        log.append({"update": update, "loss": 1.0 / update, "rate": float("nan")})
    assert (tmp_path / "log.csv").read_text().splitlines()[0] == "update,loss,rate"
    resumed = TrainingLog(tmp_path / "log.csv", keep_rows=2)
    resumed.append({"update": 3, "loss": 0.5, "rate": 2.0})
    lines = (tmp_path / "log.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["1", "2", "3"]
    assert lines[-1] == "3,0.5,2"
    with pytest.raises(ValueError, match="columns"):
        resumed.append({"update": 4})
    quoted = TrainingLog(tmp_path / "quoted.csv")
    quoted.append({"stage": 'inverse, "held out"', "epoch": 1})
    quoted.append({"stage": "clone", "epoch": 2})
    assert [row["stage"] for row in TrainingLog(tmp_path / "quoted.csv", keep_rows=2).rows] == [
        'inverse, "held out"', "clone"]  # kept whole through a rewrite
    assert b"\r" not in (tmp_path / "quoted.csv").read_bytes()


# -- PPO and the methods on the tiny set --------------------------------------------------------------------
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

from loaders import list_fish, load
from v2sf_eval.policy import load as load_policy
from v2sf_eval.policy import MAX_TRAINING_ENTRIES, PolicyError
from v2sf_eval.training.methods import TrainingRequest, merge_policies, merged_training, train
from v2sf_eval.training.ppo import PAPER_PPO, train_ppo
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import PanelHydrodynamics

SMALL_PPO = replace(PAPER_PPO, n_envs=4, horizon=32, mini_batches=2)


@pytest.fixture(scope="module")
def trained_fish(tiny_dataset):
    with_asset = {row["fish_id"] for row in load("assets", tiny_dataset) if row["mjcf"]}
    return [record.fish_id for record in list_fish(source=tiny_dataset, task="trajectory_following")
            if record.fish_id in with_asset]


def _batch(tiny_dataset, fish_id, action_space="blm"):
    return FishBatch("trajectory_following", fish_id=fish_id, action_space=action_space, source=tiny_dataset,
                     n_envs=SMALL_PPO.n_envs, threads=1, episodes="training")


def test_a_resumed_ppo_run_continues_from_its_checkpoint(tiny_dataset, trained_fish, tmp_path):
    steps = SMALL_PPO.n_envs * SMALL_PPO.horizon
    whole = tmp_path / "whole"
    train_ppo(_batch(tiny_dataset, trained_fish[0]), 2 * steps, 0, whole, SMALL_PPO, progress=False)
    halves = tmp_path / "halves"
    train_ppo(_batch(tiny_dataset, trained_fish[0]), steps, 0, halves, SMALL_PPO, progress=False)
    first = load_checkpoint(halves / "checkpoint.safetensors")
    assert first["update"] == 1
    policy, trained = train_ppo(_batch(tiny_dataset, trained_fish[0]), 2 * steps, 0, halves, SMALL_PPO,
                                progress=False)
    assert trained == 2 * steps
    rows = [line.split(",") for line in (halves / "log.csv").read_text().splitlines()]
    whole_rows = [line.split(",") for line in (whole / "log.csv").read_text().splitlines()]
    assert [row[0] for row in rows[1:]] == ["1", "2"]
    assert rows[1][4:] == whole_rows[1][4:]  # the first update is the same run (timings aside)
    resumed = load_checkpoint(halves / "checkpoint.safetensors")
    assert resumed["update"] == 2
    # the resumed update started from the checkpoint's weights: the first update's weights are not the second's
    key = next(k for k in first["agent"]["policy"] if k.endswith("weight"))
    assert not torch.equal(first["agent"]["policy"][key], resumed["agent"]["policy"][key])


def test_unknown_choices_get_one_line_errors_listing_the_valid_ones(tiny_dataset, trained_fish, tmp_path):
    out = tmp_path / "p.safetensors"
    with pytest.raises(ValueError, match=r"unknown method 'blm_lr'; did you mean 'blm_rl'\?.*joint_rl"):
        train(TrainingRequest("blm_lr", "trajectory_following", trained_fish[0], out, source=tiny_dataset))
    with pytest.raises(ValueError, match="unknown reward 'paper' for trajectory_following; choose one of v2sf, published"):
        train(TrainingRequest("blm_rl", "trajectory_following", trained_fish[0], out, source=tiny_dataset,
                              reward="paper"))
    with pytest.raises(ValueError, match="free_swimming has one reward"):
        train(TrainingRequest("blm_il", "free_swimming", trained_fish[0], out, source=tiny_dataset, reward="v2sf"))
    with pytest.raises(ValueError, match="unknown task"):
        train(TrainingRequest("blm_rl", "swimming", trained_fish[0], out, source=tiny_dataset))
    with pytest.raises(ValueError, match="no_such_fish"):
        train(TrainingRequest("blm_rl", "trajectory_following", "no_such_fish", out, source=tiny_dataset))
    assert not out.exists() and not (tmp_path / "p.run").exists()  # nothing left that would block the next try


def test_the_train_command_lists_every_method():
    from v2sf_eval.cli import build_parser
    from v2sf_eval.training.methods import METHODS

    train_help = build_parser()._subparsers._group_actions[0].choices["train"].format_help()
    assert all(name in train_help for name in METHODS)


def test_train_writes_a_policy_saying_how_it_was_trained_and_refuses_to_overwrite_a_run(tiny_dataset, trained_fish,
                                                                                       tmp_path, monkeypatch):
    out = tmp_path / "blm_rl.safetensors"
    request = TrainingRequest("blm_rl", "trajectory_following", trained_fish[0], out, source=tiny_dataset, steps=1,
                              threads=1, progress=False)
    train(request)
    policy = load_policy(out)
    assert set(policy.actors) == {trained_fish[0]} and policy.action_space == "blm"
    training = policy.metadata.training
    assert training["reward"] == "published" and training["hydrodynamics"].startswith("panel ")
    assert training["episodes"].startswith("training") and "4 modes" in training["blm"]
    assert policy.metadata.training_steps == PAPER_PPO.n_envs * PAPER_PPO.horizon
    with pytest.raises(ValueError, match="exists .* pass --resume"):
        train(request)
    with pytest.raises(ValueError, match="other seed"):
        train(replace(request, seed=1), resume=True)
    recorded = f"panel {PanelHydrodynamics.version}"
    assert training["hydrodynamics"] == recorded
    with monkeypatch.context() as patched:  # the same fluid model in another version: not the same run
        patched.setattr(PanelHydrodynamics, "version", PanelHydrodynamics.version + ".1")
        with pytest.raises(ValueError, match=rf"other hydrodynamics \(hydrodynamics='{recorded}'\)"):
            train(request, resume=True)
    other = tmp_path / "other.safetensors"
    train(replace(request, fish_id=trained_fish[1], out=other))
    merged = load_policy(merge_policies([out, other], tmp_path / "merged.safetensors", name="blm_rl"))
    assert set(merged.actors) == set(trained_fish[:2]) and merged.metadata.training_steps == 2 * policy.metadata.training_steps
    assert merged.metadata.training["reward"] == "published"
    other_reward = tmp_path / "v2sf.safetensors"
    train(replace(request, fish_id=trained_fish[1], out=other_reward, reward="v2sf"))
    with pytest.raises(PolicyError, match="different reward"):
        merge_policies([out, other_reward], tmp_path / "mixed.safetensors", name="blm_rl")


def test_merged_metadata_keeps_what_each_fish_says():
    trainings = [{"reward": "published", "notes": "pooled BLM"}, {"reward": "published"}, {"reward": "published"}]
    merged = merged_training(trainings, ["a_001", "b_001", "c_001"])
    assert merged == {"reward": "published", "notes a_001": "pooled BLM"}
    many = [{"reward": "published", "motion_prior": f"{n} frames"} for n in range(MAX_TRAINING_ENTRIES + 1)]
    merged = merged_training(many, [f"fish_{n:03d}" for n in range(len(many))])
    assert merged["reward"] == "published" and merged["motion_prior"].startswith("varies by fish")
    assert len(merged) <= MAX_TRAINING_ENTRIES


def test_a_warm_started_agent_acts_as_its_clone_and_keeps_its_normalisation(tiny_dataset, trained_fish):
    from v2sf_eval.training.networks import mean_network, to_policy_network
    from v2sf_eval.training.ppo import exported_policy, make_agent, warm_start

    batch = _batch(tiny_dataset, trained_fish[0])
    size, actions = batch.observation_space.shape[-1], batch.controller.action_size
    torch.manual_seed(0)
    clone = mean_network(size, actions)
    rng = np.random.default_rng(0)
    mean, std = rng.normal(size=size), rng.uniform(0.5, 2.0, size)
    agent = make_agent(batch, SMALL_PPO)
    warm_start(agent, clone, mean, std, samples=100_000)
    observations = torch.as_tensor(rng.normal(mean, std, (64, size)), dtype=torch.float32)
    with torch.no_grad():
        expected = to_policy_network(clone, mean, std)(observations)
        torch.testing.assert_close(exported_policy(agent)(observations), expected, rtol=1e-4, atol=1e-5)
    scaler = agent._observation_preprocessor
    scaler(torch.as_tensor(rng.normal(mean + 3 * std, std, (1024, size)), dtype=torch.float32), train=True)
    shift = (scaler.running_mean.numpy() - mean) / std  # one rollout moves it by about 1,024 / 101,024 of 3 std
    assert np.all(np.abs(shift) < 0.1)


def test_a_killed_training_command_resumes_with_nothing_lost(tiny_dataset, trained_fish, tmp_path):
    out = tmp_path / "killed.safetensors"
    command = [sys.executable, "-m", "v2sf_eval.cli", "train", "blm_rl", "--task", "trajectory_following",
               "--fish", trained_fish[0], "--source", str(tiny_dataset), "--out", str(out), "--steps",
               str(2 * PAPER_PPO.n_envs * PAPER_PPO.horizon), "--threads", "1", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ.copy())
    log, checkpoint = tmp_path / "killed.run" / "log.csv", tmp_path / "killed.run" / "checkpoint.safetensors"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and process.poll() is None and not checkpoint.is_file():
        time.sleep(0.02)
    assert process.poll() is None, process.stderr.read().decode()
    process.send_signal(signal.SIGKILL)  # after the first update's checkpoint, before the run's end
    process.wait()
    assert not out.exists()
    first_update = log.read_text().splitlines()[1]
    finished = subprocess.run(command + ["--resume"], capture_output=True, text=True, timeout=300, env=os.environ.copy())
    assert finished.returncode == 0, finished.stderr
    rows = log.read_text().splitlines()[1:]
    assert [line.split(",")[0] for line in rows] == ["1", "2"]
    assert rows[0] == first_update  # resumed from the checkpoint: the first update was not trained again
    assert load_policy(out).metadata.training_steps == 2 * PAPER_PPO.n_envs * PAPER_PPO.horizon


def test_amp_trains_on_the_fishs_own_motion_and_bootstraps_truncation_whole(tiny_dataset, trained_fish, tmp_path):
    from v2sf_eval.training.methods import motion_prior
    from v2sf_eval.training.motion_prior import FEATURE_SIZE
    from v2sf_eval.training.ppo import make_agent, truncation_bootstrap

    batch = _batch(tiny_dataset, trained_fish[0], "joint")
    prior = motion_prior(batch)
    assert prior.reference.shape[1] == FEATURE_SIZE and np.isfinite(prior.reference).all()
    _, trained = train_ppo(batch, SMALL_PPO.n_envs * SMALL_PPO.horizon, 0, tmp_path, SMALL_PPO, prior=prior,
                           progress=False)
    assert trained == SMALL_PPO.n_envs * SMALL_PPO.horizon
    assert "discriminator" in load_checkpoint(tmp_path / "checkpoint.safetensors")["agent"]
    agent = make_agent(batch, SMALL_PPO, prior)
    observations = torch.as_tensor(batch.observe())
    rewards = torch.ones(batch.n_envs, 1)
    truncated = (torch.arange(batch.n_envs) % 2 == 0)[:, None]
    bootstrapped = truncation_bootstrap(agent, rewards, observations, truncated)
    assert torch.equal(bootstrapped[~truncated[:, 0]], rewards[~truncated[:, 0]])
    added = bootstrapped[truncated[:, 0]] - 1.0  # gamma V(s') / task weight: the task weight's share is gamma V(s')
    with torch.no_grad():
        values, _ = agent.value.act({"observations": agent._observation_preprocessor(observations)}, role="value")
        values = agent._value_preprocessor(values, inverse=True)[truncated[:, 0]]
    torch.testing.assert_close(added * agent.cfg.task_reward_scale, SMALL_PPO.discount * values)


def test_a_fan_out_job_skips_a_finished_run_trains_on_for_other_steps_and_refuses_another_run(tiny_dataset, tmp_path):
    import json

    from v2sf_eval.training.fan_out import train_fish

    request = TrainingRequest("blm_il", "free_swimming", "bluegill_001", tmp_path / "il.safetensors",
                              source=tiny_dataset, steps=1, threads=1, progress=False)
    first = train_fish(request, resume=True)
    assert first.trained and first.cpu_seconds > 0 and request.out.is_file()
    written = request.out.read_bytes()
    again = train_fish(request, resume=True)
    assert not again.trained and again.wall_seconds is None and request.out.read_bytes() == written
    more = train_fish(replace(request, steps=2), resume=True)  # the same run, other steps: trained on
    assert more.trained and json.loads((request.run_dir / "run.json").read_text())["steps"] == 2
    with pytest.raises(ValueError, match=r"il.safetensors was trained with other seed \(seed=0\)"):
        train_fish(replace(request, steps=2, seed=1), resume=True)
    with pytest.raises(ValueError, match="exists .* pass --resume"):
        train_fish(request, resume=False)
