"""Training: checkpoints, the log, PPO's resume, the methods' requests and policy files."""

import json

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
