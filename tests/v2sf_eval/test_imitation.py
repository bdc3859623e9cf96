"""Behaviour cloning (``blm_il``) and BCO's inverse-dynamics model on the tiny built dataset: the labels, the
inverse model against a constant guess, resuming a killed run, and the clone as a policy file."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from v2sf_data.blm import BLM
from v2sf_eval.policy import PolicyMetadata, load, save
from v2sf_eval.training.imitation import (ImitationPreset, TrainingRun, blm_actions, blm_notes, normalised,
                                          train_blm_il, training_batch)
from v2sf_eval.training.inverse_dynamics import (BCOPreset, fit_inverse_model, motion_states, pseudo_actions,
                                                 random_interaction, train_bco)

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")

TASK = "free_swimming"
POOL_TASK = "trajectory_following"
"""The tiny fish's training segment holds Task 1 starts (60% clean windows), not always fully clean Task 2 ones."""
STARTS = (0, 3, 6)
"""Training starts of a test's own choosing (frames of the tiny recordings' training segment)."""
QUICK = ImitationPreset(max_epochs=8, patience=3, batch_size=64, n_envs=8)
QUICK_BCO = BCOPreset(interaction_steps=600, episode_steps=40, inverse=QUICK, clone=QUICK)


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    from loaders import load as load_config

    assets = load_config("assets", tiny_dataset)
    return next(row["fish_id"] for row in assets if row["mjcf"] and row["fish_id"].startswith("catfish"))


@pytest.fixture(scope="module")
def free_swimming_fish(tiny_dataset):
    from loaders import list_fish
    from loaders import load as load_config

    with_asset = {row["fish_id"] for row in load_config("assets", tiny_dataset) if row["mjcf"]}
    return next(record.fish_id for record in list_fish(source=tiny_dataset, task=TASK) if record.fish_id in with_asset)


def a_blm(rng, modes):
    components = np.linalg.qr(rng.normal(size=(20, modes)))[0].T
    return BLM(np.zeros(20), components, np.full(modes, 1 / modes), rng.uniform(0.5, 2.0, modes),
               rng.uniform(0.05, 0.3, modes), "own", 200)


@given(st.integers(0, 10_000), st.integers(1, 6), st.integers(2, 60))
def test_labels_reproduce_a_sequence_within_the_bounds_through_the_blm_update(seed, modes, length):
    rng = np.random.default_rng(seed)
    blm = a_blm(rng, modes)
    sequence = [rng.uniform(-1, 1, modes) * blm.a_max]  # a walk that stays within a_max by steps within delta_a_max
    for _ in range(length - 1):
        sequence.append(np.clip(sequence[-1] + rng.uniform(-1, 1, modes) * blm.delta_a_max, -blm.a_max, blm.a_max))
    sequence = np.array(sequence)
    labels = blm_actions(sequence, blm)
    assert labels.shape == (length - 1, modes) and (np.abs(labels) <= 1).all()
    a = sequence[0]
    for t, label in enumerate(labels):
        a = blm.step(a, label)
        np.testing.assert_allclose(a, sequence[t + 1], atol=1e-9)


@given(st.integers(0, 10_000), st.integers(1, 6))
def test_a_label_outside_the_bounds_gets_as_close_as_the_update_can(seed, modes):
    rng = np.random.default_rng(seed)
    blm = a_blm(rng, modes)
    now = rng.uniform(-1, 1, modes) * blm.a_max
    target = rng.normal(0, 3, modes) * blm.a_max
    reached = blm.step(now, blm_actions(np.vstack([now, target]), blm)[0])
    reachable = np.clip(np.clip(target, now - blm.delta_a_max, now + blm.delta_a_max), -blm.a_max, blm.a_max)
    np.testing.assert_allclose(reached, reachable, atol=1e-9)


def test_a_policy_on_the_species_pooled_blm_says_so():
    own = a_blm(np.random.default_rng(0), 4)
    assert blm_notes(own) == []
    (note,) = blm_notes(replace(own, basis_source="species_pooled", n_clean=37))
    assert "species-pooled" in note and "37 clean frames" in note


def test_motion_states_measure_a_straight_glide_in_body_lengths():
    t = np.arange(5)
    heading = np.full(5, 0.7)
    xy = np.column_stack([np.cos(0.7), np.sin(0.7)]) * (0.2 / 30) * t[:, None]  # 0.2 m/s along the heading
    states = motion_states(np.ones((5, 20)), xy, heading, body_length_m=0.1)
    assert np.isnan(states[0]).all()
    np.testing.assert_allclose(states[1:, 20:], [[2.0, 0.0, 0.0]] * 4, atol=1e-12)  # 2 BL/s forward, no turn


def test_the_inverse_model_recovers_actions_of_held_out_random_episodes(tiny_dataset, fish_id):
    torch.set_num_threads(1)
    batch = training_batch(POOL_TASK, fish_id, "joint", tiny_dataset, "panel", 8, None)  # the fish's training pool
    assert batch.episodes == "training" and batch.n_episodes > 1
    preset = replace(QUICK_BCO, interaction_steps=1200, inverse=replace(QUICK, max_epochs=25, patience=25))
    data = random_interaction(batch, preset, np.random.default_rng(0), progress=False)
    model = fit_inverse_model(TrainingRun(None, {}), data, preset, seed=0, progress=False)
    assert min(row["validation_loss"] for row in model.log) < 0.5 * model.constant_loss
    labels = pseudo_actions(batch, model)  # the real fish's transitions, labelled where its frames are clean
    assert np.isfinite(labels).all(axis=1).sum() > 0.9 * (len(labels) - 1)
    assert (np.abs(labels[np.isfinite(labels)]) <= 1).all()
    batch.close()


class Killed(Exception):
    pass


def stop_at(epoch, stage):
    def hook(row):
        if row["stage"] == stage and row["epoch"] == epoch:
            raise Killed

    return hook


@pytest.mark.parametrize("train, preset, stage", [(train_blm_il, QUICK, "clone"), (train_bco, QUICK_BCO, "inverse")],
                         ids=["blm_il", "bco"])
def test_a_killed_run_resumes_to_the_uninterrupted_result(tiny_dataset, fish_id, tmp_path, train, preset, stage):
    arguments = dict(source=tiny_dataset, seed=3, preset=preset, progress=False)
    whole = train(fish_id, POOL_TASK, **arguments)
    checkpoint = tmp_path / "run.safetensors"
    with pytest.raises(Killed):
        train(fish_id, POOL_TASK, checkpoint=checkpoint, on_epoch=stop_at(3, stage), **arguments)
    resumed = train(fish_id, POOL_TASK, checkpoint=checkpoint, **arguments)
    assert [(r["stage"], r["epoch"], r["validation_loss"]) for r in resumed.log] == \
        [(r["stage"], r["epoch"], r["validation_loss"]) for r in whole.log]
    for name, tensor in whole.network.state_dict().items():
        assert torch.equal(tensor, resumed.network.state_dict()[name]), name
    np.testing.assert_array_equal(whole.observation_mean, resumed.observation_mean)
    again = train(fish_id, POOL_TASK, checkpoint=checkpoint, **arguments)  # a finished checkpoint: the same, at once
    assert torch.equal(next(again.network.parameters()), next(whole.network.parameters()))
    with pytest.raises(ValueError, match="checkpoint of another run.*seed"):
        train(fish_id, POOL_TASK, checkpoint=checkpoint, **{**arguments, "seed": 4})


def test_a_clone_saved_as_a_policy_file_acts_like_its_network(tiny_dataset, free_swimming_fish, tmp_path):
    fish_id = free_swimming_fish
    cloned = train_blm_il(fish_id, TASK, source=tiny_dataset, preset=QUICK, progress=False, starts=STARTS)
    assert cloned.action_space == "blm" and cloned.observation_spec["task"] == TASK
    assert cloned.replay_steps == 3 * 149  # the three starts' replays, whole (every tiny frame is clean)
    assert len(cloned.log) >= 1 and cloned.replay_steps > 0 and cloned.interaction_steps == 0 and cloned.notes == []
    path = save(tmp_path / "blm_il.safetensors", {fish_id: cloned.policy_network()}, tasks=[TASK],
                action_space=cloned.action_space, metadata=PolicyMetadata(name="blm_il", method="blm_il", seeds=(0,)),
                observation_specs={fish_id: cloned.observation_spec})
    actor = load(path).actor_for(fish_id)
    rng = np.random.default_rng(0)
    observations = rng.normal(cloned.observation_mean, 3 * cloned.observation_std, (64, len(cloned.observation_mean)))
    with torch.no_grad():
        expected = cloned.network(normalised(torch.as_tensor(observations, dtype=torch.float32),
                                             cloned.observation_mean, cloned.observation_std)).numpy()
    np.testing.assert_allclose(actor.act(observations.astype(np.float32), expected.shape[1]), expected, atol=1e-6)


@given(st.lists(st.integers(0, 300), min_size=2, max_size=200), st.floats(0.05, 0.95))
def test_the_validation_block_holds_the_latest_frames_and_no_training_frame(frames, fraction):
    from v2sf_eval.training.imitation import split_frames

    frame = torch.as_tensor(frames)
    if len(set(frames)) < 2:
        with pytest.raises(ValueError, match="distinct frame"):
            split_frames(frame, fraction)
        return
    held = split_frames(frame, fraction)
    assert held.any() and not held.all()
    assert int(frame[held].min()) > int(frame[~held].max())
