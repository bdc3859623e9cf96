"""The policy file format: safe round trips, refused pickles, TorchScript only when trusted."""

import os
import pickle

import numpy as np
import pytest
import torch

from v2sf_eval.policy import ANY_FISH, MLPPolicy, PolicyError, PolicyMetadata, ZeroPolicy, describe, load, save

META = PolicyMetadata(name="test", authors=("a",), method="blm_rl", licence="CC-BY-4.0", training_steps=10, seeds=(1,))


def test_an_mlp_round_trips_with_its_normaliser(tmp_path):
    torch.manual_seed(0)
    network = MLPPolicy([7, 16, 3], activation="tanh", normalize=True)
    network.observation_mean += 0.5
    network.observation_std *= 2.0
    spec = {"size": 7, "fields": [{"name": "x", "size": 7}], "action_size": 3, "task": "free_swimming"}
    path = save(tmp_path / "p.pt", {"bluegill_001": network}, tasks=["free_swimming"], action_space="blm", metadata=META,
                observation_specs={"bluegill_001": spec})
    policy = load(path)
    observation = np.random.default_rng(0).normal(size=(4, 7))
    with torch.no_grad():
        expected = network(torch.as_tensor(observation, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(policy.actor_for("bluegill_001").act(observation, 3), expected, atol=1e-6)
    assert policy.actor_for("catfish_001") is None and policy.spec_for("bluegill_001") == spec
    assert policy.metadata == META and policy.tasks == ("free_swimming",) and len(policy.sha256) == 64
    assert "blm" in describe(policy)


def test_the_zero_policy_fits_any_fish(tmp_path):
    policy = load(save(tmp_path / "z.pt", {ANY_FISH: ZeroPolicy()}, tasks=["trajectory_following"], action_space="cpg",
                       metadata=META))
    np.testing.assert_array_equal(policy.actor_for("anyone_001").act(np.ones((2, 30)), 3), np.zeros((2, 3)))


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_that_would_run_code_is_refused_and_nothing_runs(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.pt"
    torch.save({"format": "video2swimfish.policy", "payload": _Payload(marker)}, path)
    with pytest.raises(PolicyError, match="refused by torch.load\\(weights_only=True\\), so nothing of it ran"):
        load(path)
    assert not marker.exists()
    plain = tmp_path / "plain.pkl"
    plain.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(PolicyError, match="refused"):
        load(plain)
    assert not marker.exists()


def test_torchscript_needs_trust_and_runs_in_a_worker(tmp_path):
    scripted = torch.jit.script(torch.nn.Linear(5, 2))
    path = tmp_path / "scripted.pt"
    scripted.save(str(path))
    with pytest.raises(PolicyError, match="--trust-code"):
        load(path)
    with pytest.warns(UserWarning, match="TorchScript"):
        policy = load(path, trust_code=True)
    actor = policy.actor_for("bluegill_001")
    observation = np.ones((3, 5), dtype=np.float32)
    with torch.no_grad():
        expected = scripted(torch.as_tensor(observation)).numpy()
    np.testing.assert_allclose(actor.act(observation, 2), expected, atol=1e-6)
    assert actor._process.pid != os.getpid()
    actor.close()


@pytest.mark.parametrize("change, message", [
    (lambda p: p.pop("format"), "not a video2swimfish.policy file"),
    (lambda p: p.update(version=99), "format version 99"),
    (lambda p: p.update(action_space="torque"), "action_space must be one of"),
    (lambda p: p.update(tasks=["racing"]), "tasks must be"),
    (lambda p: p["networks"]["*"]["architecture"].update(name="transformer"), "unknown architecture 'transformer'"),
    (lambda p: p["networks"]["*"]["state_dict"].pop("mean.0.weight"), "does not match its architecture"),
])
def test_damaged_files_are_named(tmp_path, change, message):
    path = save(tmp_path / "p.pt", {ANY_FISH: MLPPolicy([4, 2])}, tasks=["free_swimming"], action_space="joint",
                metadata=META)
    payload = torch.load(path, weights_only=True)
    change(payload)
    torch.save(payload, path)
    with pytest.raises(PolicyError, match=message):
        load(path)


def test_only_registered_architectures_are_saved(tmp_path):
    with pytest.raises(PolicyError, match="not a registered architecture"):
        save(tmp_path / "p.pt", {ANY_FISH: torch.nn.Linear(3, 2)}, tasks=["free_swimming"], action_space="joint",
             metadata=META)


def test_an_exported_program_needs_trust_and_takes_its_header_from_beside_it(tmp_path):
    network = torch.nn.Linear(4, 3)
    batch = torch.export.Dim("batch")
    program = torch.export.export(network, (torch.ones(2, 4),), dynamic_shapes=({0: batch},))
    path = tmp_path / "policy.pt2"
    torch.export.save(program, path)
    with pytest.raises(PolicyError, match="exported program"):
        load(path)
    (tmp_path / "policy.pt2.json").write_text('{"tasks": ["free_swimming"], "action_space": "cpg", "name": "exp"}')
    with pytest.warns(UserWarning, match="exported program"):
        policy = load(path, trust_code=True)
    assert policy.tasks == ("free_swimming",) and policy.action_space == "cpg" and policy.format == "exported"
    observation = np.ones((5, 4), dtype=np.float32)
    with torch.no_grad():
        expected = network(torch.as_tensor(observation)).numpy()
    actor = policy.actor_for("any_001")
    np.testing.assert_allclose(actor.act(observation, 3), expected, atol=1e-6)
    actor.close()
