"""The policy file format: safetensors round trips, v1 files through a child process, hostile files refused
cleanly with nothing of them run, programs only when trusted."""

import json
import os
import pickle
import struct
import zipfile

import numpy as np
import pytest
import torch

from v2sf_eval import policy as policy_module
from v2sf_eval.sandbox import sandbox_problem
from v2sf_eval.policy import (ANY_FISH, HEADER_KEY, MLPPolicy, PolicyError, PolicyLimits, PolicyMetadata, ZeroPolicy,
                              describe, load, policy_bytes, save)

META = PolicyMetadata(name="test", authors=("a",), method="blm_rl", licence="CC-BY-4.0", training_steps=10, seeds=(1,))


def small_policy(tmp_path, name="p.safetensors"):
    torch.manual_seed(0)
    return save(tmp_path / name, {ANY_FISH: MLPPolicy([4, 2])}, tasks=["free_swimming"], action_space="joint",
                metadata=META)


def split(path):
    """(table, data) of a safetensors file."""
    raw = path.read_bytes()
    (size,) = struct.unpack("<Q", raw[:8])
    return json.loads(raw[8:8 + size]), raw[8 + size:]


def pack(path, table, data):
    text = json.dumps(table).encode()
    path.write_bytes(struct.pack("<Q", len(text)) + text + data)
    return path


def v1_payload(network, **changes):
    payload = {"format": "video2swimfish.policy", "version": 1, "tasks": ["free_swimming"], "action_space": "blm",
               "metadata": {"name": "old", "method": "ppo"},
               "networks": {ANY_FISH: {"architecture": {"name": "mlp", "sizes": network.config["sizes"],
                                                        "activation": "elu", "normalize": False},
                                       "observation_spec": None, "state_dict": dict(network.state_dict())}}}
    payload.update(changes)
    return payload


def test_an_mlp_round_trips_with_its_normaliser(tmp_path):
    torch.manual_seed(0)
    network = MLPPolicy([7, 16, 3], activation="tanh", normalize=True, clip=5.0, squash="tanh")
    network.observation_mean += 0.5
    network.observation_std *= 2.0
    spec = {"size": 7, "fields": [{"name": "x", "size": 7}], "action_size": 3, "task": "free_swimming"}
    path = save(tmp_path / "p.safetensors", {"bluegill_001": network}, tasks=["free_swimming"], action_space="blm",
                metadata=META, observation_specs={"bluegill_001": spec})
    policy = load(path)
    observation = np.random.default_rng(0).normal(size=(4, 7)) * 20
    with torch.no_grad():
        expected = network(torch.as_tensor(observation, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(policy.actor_for("bluegill_001").act(observation, 3), expected, atol=1e-6)
    assert policy.actor_for("catfish_001") is None and policy.spec_for("bluegill_001") == spec
    assert policy.metadata == META and policy.tasks == ("free_swimming",) and policy.format == "safetensors"
    assert policy.sha256 == policy_module.file_sha256(path)
    assert "blm" in describe(policy)


def test_the_zero_policy_fits_any_fish(tmp_path):
    policy = load(save(tmp_path / "z.safetensors", {ANY_FISH: ZeroPolicy()}, tasks=["trajectory_following"],
                       action_space="cpg", metadata=META))
    np.testing.assert_array_equal(policy.actor_for("anyone_001").act(np.ones((2, 30)), 3), np.zeros((2, 3)))


def test_policies_are_written_as_safetensors_only(tmp_path):
    with pytest.raises(PolicyError, match="name it p.safetensors"):
        save(tmp_path / "p.pt", {ANY_FISH: ZeroPolicy()}, tasks=["free_swimming"], action_space="cpg", metadata=META)
    with pytest.raises(PolicyError, match="not a registered architecture"):
        save(tmp_path / "p.safetensors", {ANY_FISH: torch.nn.Linear(3, 2)}, tasks=["free_swimming"],
             action_space="joint", metadata=META)


def test_a_v1_file_is_converted_in_a_child_process_never_unpickled_here(tmp_path, monkeypatch):
    torch.manual_seed(0)
    network = MLPPolicy([5, 8, 2])
    path = tmp_path / "old.pt"
    torch.save(v1_payload(network), path)

    def refuse(*args, **kwargs):
        raise AssertionError("the evaluator's own process unpickled a policy file")

    monkeypatch.setattr(torch, "load", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    policy = load(path, convert_to=tmp_path / "converted.safetensors")
    observation = np.random.default_rng(1).normal(size=(6, 5))
    with torch.no_grad():
        expected = network(torch.as_tensor(observation, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(policy.actor_for("x_001").act(observation, 2), expected, atol=1e-6)
    assert policy.format == "v1 (converted)" and policy.sha256 == policy_module.file_sha256(path)
    assert policy.worker_file == tmp_path / "converted.safetensors"
    assert policy.worker_sha256 == policy_module.file_sha256(policy.worker_file) and "converted" in policy.notes[0]
    assert load(policy.worker_file, expected_sha256=policy.worker_sha256).format == "safetensors"


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _tampered_zip(tmp_path, marker):
    """A valid v1 file whose data.pkl is replaced by a pickle that would run a command."""
    good = tmp_path / "good.pt"
    torch.save(v1_payload(MLPPolicy([3, 2])), good)
    bad = tmp_path / "tampered.pt"
    with zipfile.ZipFile(good) as source, zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as target:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename.endswith("data.pkl"):
                data = pickle.dumps({"format": "video2swimfish.policy", "networks": _Payload(marker)}, protocol=2)
            target.writestr(item, data)
    return bad


@pytest.mark.parametrize("wrapper", ["top level", "nested in a valid-looking dict", "tampered data.pkl",
                                     "raw pickle named .safetensors"])
def test_pickles_that_would_run_code_are_refused_and_nothing_runs(tmp_path, wrapper):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.pt"
    if wrapper == "top level":
        path.write_bytes(pickle.dumps(_Payload(marker)))
    elif wrapper == "nested in a valid-looking dict":
        payload = v1_payload(MLPPolicy([3, 2]))
        payload["metadata"]["name"] = _Payload(marker)
        torch.save(payload, path)
    elif wrapper == "tampered data.pkl":
        path = _tampered_zip(tmp_path, marker)
    else:
        path = tmp_path / "evil.safetensors"
        path.write_bytes(pickle.dumps(_Payload(marker)))
    refusal = "is not a safetensors file" if path.suffix == ".safetensors" else \
        "refused by torch.load\\(weights_only=True\\), so nothing of it ran"
    with pytest.raises(PolicyError, match=refusal) as error:
        load(path)
    assert "\n" not in str(error.value) and "weights_only` set to `False`" not in str(error.value)
    assert not marker.exists()


def test_a_safetensors_header_lying_about_shapes_is_refused(tmp_path):
    path = small_policy(tmp_path)
    table, data = split(path)
    header = json.loads(table["__metadata__"][HEADER_KEY])
    header["networks"][ANY_FISH]["architecture"]["sizes"] = [4, 3]  # the table says 3 outputs, the data hold 2
    table["__metadata__"][HEADER_KEY] = json.dumps(header)
    table["*/mean.0.weight"]["shape"] = [3, 4]
    table["*/mean.0.bias"]["shape"] = [3]
    with pytest.raises(PolicyError, match="not a valid safetensors file"):
        load(pack(path, table, data))
    table["*/mean.0.weight"]["shape"] = [2, 4]  # the table right, the architecture wrong
    with pytest.raises(PolicyError, match="'\\*/mean.0.weight' is F32 \\[2, 4\\]; its architecture needs F32 \\[3, 4\\]"):
        load(pack(path, table, data))


@pytest.mark.parametrize("sizes, message", [
    ([4, 10**9, 2], "exceed the limits"),
    ([4] + [8192] * 15 + [2], "parameters, over the limit"),
    ([4] * 40, "exceed the limits"),
    ([4, 0, 2], "all >= 1"),
    ("wide", "must be a list of integers"),
])
def test_absurd_layer_sizes_are_refused_before_anything_is_allocated(tmp_path, sizes, message):
    header = {"format": "video2swimfish.policy", "version": 2, "tasks": ["free_swimming"], "action_space": "blm",
              "metadata": {"name": "huge"},
              "networks": {ANY_FISH: {"architecture": {"name": "mlp", "sizes": sizes, "activation": "elu"}}}}
    path = tmp_path / "huge.safetensors"
    path.write_bytes(policy_bytes(header, {}))
    with pytest.raises(PolicyError, match=message):
        load(path)


def test_empty_truncated_oversized_and_folder_paths_are_named(tmp_path):
    (tmp_path / "empty.safetensors").write_bytes(b"")
    with pytest.raises(PolicyError, match="is empty"):
        load(tmp_path / "empty.safetensors")
    good = small_policy(tmp_path)
    raw = good.read_bytes()
    for cut in (20, len(raw) - 10):
        (tmp_path / "cut.safetensors").write_bytes(raw[:cut])
        with pytest.raises(PolicyError, match="truncated|not a valid safetensors"):
            load(tmp_path / "cut.safetensors")
    with pytest.raises(PolicyError, match="is a folder"):
        load(tmp_path)
    with pytest.raises(PolicyError, match="no such policy file"):
        load(tmp_path / "missing.safetensors")
    with pytest.raises(PolicyError, match="over the limit of 100 for a policy file"):
        load(good, limits=PolicyLimits(max_file_bytes=100))


def test_workers_refuse_a_file_that_changed_since_the_parent_hashed_it(tmp_path):
    path = small_policy(tmp_path)
    sha = load(path).sha256
    assert load(path, expected_sha256=sha).sha256 == sha
    small_policy(tmp_path)  # same settings, new random weights
    save(path, {ANY_FISH: MLPPolicy([4, 2])}, tasks=["free_swimming"], action_space="joint", metadata=META)
    with pytest.raises(PolicyError, match="changed since it was checked"):
        load(path, expected_sha256=sha)


def _change_header(path, change):
    table, data = split(path)
    header = json.loads(table["__metadata__"][HEADER_KEY])
    change(header, table)
    table["__metadata__"][HEADER_KEY] = json.dumps(header)
    return pack(path, table, data)


@pytest.mark.parametrize("change, message", [
    (lambda h, t: h.pop("format"), "not a video2swimfish.policy file"),
    (lambda h, t: h.update(version=99), "format version 99"),
    (lambda h, t: h.update(action_space="torque"), "action_space must be one of"),
    (lambda h, t: h.update(tasks=["racing"]), "tasks must be"),
    (lambda h, t: h["networks"]["*"]["architecture"].update(name="transformer"), "unknown architecture 'transformer'"),
    (lambda h, t: h["networks"]["*"]["architecture"].update(hidden=3), "unknown settings \\['hidden'\\]"),
    (lambda h, t: t.pop("*/mean.0.bias"), "missing \\['\\*/mean.0.bias'\\]"),
    (lambda h, t: h["networks"].update({"*": "not a dict"}), "network '\\*' is not a mapping"),
    (lambda h, t: h["metadata"].update(authors=5), "authors must be a list of strings, got 5"),
    (lambda h, t: h["metadata"].update(seeds=["a"]), "seeds must be a list of integers"),
    (lambda h, t: h["metadata"].update(training_steps=1.5), "training_steps must be an integer"),
    (lambda h, t: h["networks"]["*"].update(observation_spec=[4]), "observation_spec must be an object"),
    (lambda h, t: h["networks"]["*"].update(observation_spec={"fields": [{"name": 1}]}), "observation_spec.fields"),
    (lambda h, t: h.update(tasks=[1]), "tasks must be a list of task names"),
    (lambda h, t: h.update(action_space=["blm"]), "action_space must be a string"),
])
def test_damaged_files_are_named(tmp_path, change, message):
    with pytest.raises(PolicyError, match=message):
        load(_change_header(small_policy(tmp_path), change))


def test_a_text_file_named_pt_and_an_archive_that_unpacks_too_large_are_refused_before_any_child(tmp_path, monkeypatch):
    monkeypatch.setattr("v2sf_eval.legacy_policy.subprocess.run", None)  # no child may be started
    text = tmp_path / "notes.pt"
    text.write_text("e" * 200)
    with pytest.raises(PolicyError, match="notes.pt is not a policy file"):
        load(text)
    bomb = tmp_path / "bomb.pt"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("archive/data.pkl", b"\x80\x02}q\x00.")
        archive.writestr("archive/data/0", bytes(2**21))
    assert bomb.stat().st_size < 2**14
    with pytest.raises(PolicyError, match="bomb.pt: its archive unpacks to 2,097,1.. bytes, over the limit of 1,048,576"):
        load(bomb, limits=PolicyLimits(max_file_bytes=2**20))


def test_a_safetensors_file_without_the_header_is_named(tmp_path):
    path = small_policy(tmp_path)
    table, data = split(path)
    table.pop("__metadata__")
    with pytest.raises(PolicyError, match="without a 'video2swimfish.policy' header"):
        load(pack(path, table, data))


def test_a_damaged_v1_file_is_named_by_the_child(tmp_path):
    network = MLPPolicy([3, 2])
    payload = v1_payload(network)
    payload["networks"][ANY_FISH]["state_dict"].pop("mean.0.weight")
    torch.save(payload, tmp_path / "old.pt")
    with pytest.raises(PolicyError, match="the tensors do not match the architectures \\(missing \\['\\*/mean.0.weight'\\]"):
        load(tmp_path / "old.pt")


NEEDS_SANDBOX = pytest.mark.skipif(sandbox_problem() is not None, reason=f"no sandbox here: {sandbox_problem()}")


@NEEDS_SANDBOX
def test_torchscript_needs_trust_and_runs_in_a_sandboxed_worker_started_at_its_first_action(tmp_path):
    scripted = torch.jit.script(torch.nn.Linear(5, 2))
    path = tmp_path / "scripted.pt"
    scripted.save(str(path))
    with pytest.raises(PolicyError, match="--trust-code"):
        load(path)
    policy = load(path, trust_code=True)
    actor = policy.actor_for("bluegill_001")
    assert actor.pid is None  # loading ran nothing
    observation = np.ones((3, 5), dtype=np.float32)
    with torch.no_grad():
        expected = scripted(torch.as_tensor(observation)).numpy()
    with pytest.warns(UserWarning, match="bubblewrap sandbox"):
        np.testing.assert_allclose(actor.act(observation, 2), expected, atol=1e-6)
    assert actor.pid != os.getpid()
    actor.close()


@NEEDS_SANDBOX
def test_an_exported_program_needs_trust_and_takes_its_header_from_beside_it(tmp_path):
    network = torch.nn.Linear(4, 3)
    batch = torch.export.Dim("batch")
    program = torch.export.export(network, (torch.ones(2, 4),), dynamic_shapes=({0: batch},))
    path = tmp_path / "policy.pt2"
    torch.export.save(program, path)
    with pytest.raises(PolicyError, match="exported program"):
        load(path)
    (tmp_path / "policy.pt2.json").write_text('{"tasks": ["free_swimming"], "action_space": "cpg", "name": "exp"}')
    policy = load(path, trust_code=True)
    assert policy.tasks == ("free_swimming",) and policy.action_space == "cpg" and policy.format == "exported"
    observation = np.ones((5, 4), dtype=np.float32)
    with torch.no_grad():
        expected = network(torch.as_tensor(observation)).numpy()
    actor = policy.actor_for("any_001")
    with pytest.warns(UserWarning, match="sandbox"):
        np.testing.assert_allclose(actor.act(observation, 3), expected, atol=1e-6)
    actor.close()
