"""The tasks: Task 1's reward terms and completion on constructed states, truncation, the documented
observation tables against the real spaces, the registry, and a third task added as one module."""

import importlib
import re
from dataclasses import fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import v2sf_sim  # noqa: F401  (registers the environments)
from v2sf_data.contracts import EPISODE_FRAMES, FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_sim import controllers
from v2sf_sim.envs import env as env_module
from v2sf_sim.envs.arguments import EnvArguments
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.envs.vector import FishVectorEnv
from v2sf_sim.tasks import task_names, task_type
from v2sf_sim.tasks.task import rerooted_path
from v2sf_sim.tasks.trajectory_following import (BENCHMARK_TASKS, PUBLISHED_REWARD_TERMS, REWARD_TERMS,
                                                 REWARD_VARIANTS, TaskPreset, follow_reward_terms, path_completed,
                                                 path_speed, point_along, published_reward_terms, reward_preset)

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")
LENGTH = 0.2
"""Body length of the constructed states (m)."""
DOCS = Path(__file__).parents[2] / "docs" / "environments.md"


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    from loaders import load

    free = {row["fish_id"] for row in load("fish", tiny_dataset) if row["in_free_swimming"]}  # episodes of both tasks
    return next(row["fish_id"] for row in load("assets", tiny_dataset)
                if row["mjcf"] and row["fish_id"].startswith("catfish") and row["fish_id"] in free)


def _terms(position, heading, target=(0.0, 0.0), direction=0.0, phase=0.0, previous=0.0):
    one = lambda value: np.atleast_1d(np.asarray(value, float))  # noqa: E731
    return {name: float(term[0]) for name, term in follow_reward_terms(
        one(position)[None], one(heading), one(target)[None], one(direction), one(phase), one(previous), LENGTH).items()}


# -- Task 1's reward, term by term -------------------------------------------------------
def test_at_the_target_facing_along_the_path():
    assert _terms((0.0, 0.0), 0.3, direction=0.3) == pytest.approx({"distance": 0.0, "heading": 0.5, "progress": 0.0})


def test_one_body_length_behind_the_target_costs_one():
    terms = _terms((-LENGTH, 0.0), 0.0)
    assert terms["distance"] == pytest.approx(-1.0) and terms["heading"] == pytest.approx(0.5)


def test_turned_away_from_the_path():
    assert _terms((0.0, 0.0), np.pi)["heading"] == pytest.approx(-0.5)
    assert _terms((0.0, 0.0), np.pi / 2)["heading"] == pytest.approx(0.0, abs=1e-12)


def test_progress_pays_ten_per_body_length_gained():
    assert _terms((0.0, 0.0), 0.0, phase=0.3 * LENGTH, previous=0.2 * LENGTH)["progress"] == pytest.approx(1.0)
    assert _terms((0.0, 0.0), 0.0, phase=0.1 * LENGTH, previous=0.2 * LENGTH)["progress"] == pytest.approx(-1.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))
def test_reward_terms_keep_their_bounds_and_names(x, y, heading, direction):
    terms = _terms((x * LENGTH, y * LENGTH), heading, direction=direction)
    assert tuple(terms) == REWARD_TERMS
    assert terms["distance"] == pytest.approx(-np.hypot(x, y)) and -0.5 <= terms["heading"] <= 0.5


# -- the published reward variant ---------------------------------------------------------
def test_the_published_reward_on_a_hand_computed_case():
    # 0.5 BL from the target, heading 60 deg off the path, 1.5 BL/s against the real 1.0, hinges 0.1, -0.2, 0.3 rad
    terms = published_reward_terms(np.array([[0.0, 0.0]]), np.array([0.0]), np.array([0.3]), np.array([[0.1, -0.2, 0.3]]),
                                   np.array([[0.06, 0.08]]), np.array([np.pi / 3]), np.array([0.2]), LENGTH)
    assert tuple(terms) == PUBLISHED_REWARD_TERMS
    assert {name: float(term[0]) for name, term in terms.items()} == pytest.approx(
        {"distance": np.exp(-1.0), "heading": 0.15, "speed": -0.05, "posture": -0.01 * 0.01 * 0.14})
    assert REWARD_VARIANTS["published"] == TaskPreset(reward="published") and reward_preset("v2sf") == BENCHMARK_TASKS
    with pytest.raises(ValueError, match="unknown Task 1 reward 'publish'; did you mean 'published'.*v2sf, published"):
        TaskPreset(reward="publish")


def test_the_reference_speed_is_the_real_paths_at_thirty_hertz():
    frames = np.arange(EPISODE_FRAMES, dtype=float)
    path = np.column_stack([0.01 * frames + 0.0001 * frames**2, np.zeros(EPISODE_FRAMES)])[None]  # accelerating
    np.testing.assert_allclose(path_speed(path)[0, 1:-1], 30 * (0.01 + 0.0002 * frames[1:-1]))


def test_the_published_reward_through_the_environment(tiny_dataset, fish_id):
    env = gym.make(task_type(TRAJECTORY_FOLLOWING).env_id, fish_id=fish_id, source=tiny_dataset, action_space="cpg",
                   preset=REWARD_VARIANTS["published"])
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    start, batch = info["start_frame"], env.unwrapped.batch
    length = batch.fish.body_length_m
    real = batch.twin.xy_m[start:start + EPISODE_FRAMES]
    real_speed = np.linalg.norm(np.gradient(real, 1 / 30, axis=0), axis=1)  # the same in the tank frame
    for _ in range(10):
        _, reward, _, _, info = env.step(np.zeros(3))
        terms, state = info["reward_terms"], batch.state
        assert tuple(terms) == PUBLISHED_REWARD_TERMS and reward == pytest.approx(sum(terms.values()))
        speed_bl_s = np.linalg.norm(state.velocity[0]) / length
        assert terms["speed"] == pytest.approx(-0.1 * abs(speed_bl_s - real_speed[batch.task.nearest[0]] / length))
        assert terms["posture"] == pytest.approx(-1e-4 * np.sum(state.lateral[0] ** 2)) and 0 < terms["distance"] <= 1
    env.close()


def test_the_look_ahead_point_lies_on_the_path():
    reference = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]])
    along = np.array([[0.0, 1.0, 2.0]])
    point, direction = point_along(reference, along, np.array([1.5]))
    np.testing.assert_allclose(point, [[1.0, 0.5]])
    assert direction[0] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(point_along(reference, along, np.array([9.0]))[0], [[1.0, 1.0]])  # clipped to the end


# -- Task 1's completion ------------------------------------------------------------------
@pytest.mark.parametrize(("nearest", "offset_bl", "blowup", "expected"), [
    (EPISODE_FRAMES - 1, 0.0, False, True),      # at the path's end
    (EPISODE_FRAMES - 1, 0.49, False, True),     # just inside the radius
    (EPISODE_FRAMES - 1, 0.51, False, False),    # just outside it
    (EPISODE_FRAMES - 2, 0.0, False, False),     # the nearest point is not yet the last
    (EPISODE_FRAMES - 1, 0.0, True, False),      # a blow-up never completes
])
def test_completion_fires_exactly_by_its_rule(nearest, offset_bl, blowup, expected):
    end = np.array([[1.0, 2.0]])
    position = end + [[0.0, offset_bl * LENGTH]]
    done = path_completed(np.array([nearest]), position, end, np.array([blowup]), LENGTH, BENCHMARK_TASKS)
    assert bool(done[0]) is expected


# -- the reference -----------------------------------------------------------------------
def test_a_missing_reference_point_is_an_error_not_the_origin():
    xy = np.column_stack([np.arange(200.0), np.zeros(200)])
    heading = np.zeros(200)
    path = rerooted_path(xy, heading, 10)
    np.testing.assert_allclose(path[:, 0], np.arange(EPISODE_FRAMES))
    xy[30] = np.nan
    with pytest.raises(ValueError, match="frames 30 have no measured position"):
        rerooted_path(xy, heading, 10)
    heading[50] = np.nan
    with pytest.raises(ValueError, match="frame 50 has no measured heading"):
        rerooted_path(xy, heading, 50)


# -- through the real batch --------------------------------------------------------------
def _placed(batch: FishBatch, offset_m: np.ndarray, hinge_speed: float = 0.0) -> tuple:
    """One zero-action step after moving the body of environment 0 by ``offset_m`` (and spinning its hinges)."""
    data = batch.sim.data[0]
    qpos = batch.fish.shifted(data.qpos.copy(), offset_m)
    qvel = np.zeros(batch.fish.model.nv)
    qvel[6:] = hinge_speed
    batch.sim.reset(0, qpos, qvel)
    return batch.step(np.zeros((1, batch.controller.action_size)))


def test_a_body_placed_at_the_path_end_completes_and_one_outside_does_not(tiny_dataset, fish_id):
    batch = FishBatch(TRAJECTORY_FOLLOWING, fish_id, "cpg", tiny_dataset, threads=1)
    length = batch.fish.body_length_m
    batch.reset_env(0, 0)
    end = batch.reference[0, -1]
    direction = end - batch.reference[0, -2]
    direction /= np.linalg.norm(direction)
    _, terminated, truncated, blowup, completed = _placed(batch, end - batch.state.position[0])
    assert completed[0] and terminated[0] and not truncated[0] and not blowup[0]
    batch.reset_env(0, 0)
    _, terminated, _, _, completed = _placed(batch, end + 0.6 * length * direction - batch.state.position[0])
    assert not completed[0] and not terminated[0]
    batch.reset_env(0, 0)
    _, terminated, _, blowup, completed = _placed(batch, end - batch.state.position[0], hinge_speed=1e6)
    assert blowup[0] and terminated[0] and not completed[0]
    batch.close()


def test_task_one_is_truncated_at_its_time_limit(tiny_dataset, fish_id):
    env = gym.make(task_type(TRAJECTORY_FOLLOWING).env_id, fish_id=fish_id, source=tiny_dataset,
                   preset=TaskPreset(timeout_s=0.5))
    env.reset(seed=0)
    ends = []
    for _ in range(15):
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert reward == pytest.approx(sum(info["reward_terms"].values())) and set(info["reward_terms"]) == set(REWARD_TERMS)
        ends.append((terminated, truncated))
    assert ends[-1] == (False, True) and not any(terminated or truncated for terminated, truncated in ends[:-1])
    env.close()


# -- the specs ---------------------------------------------------------------------------
def _table(text: str, heading: str) -> list[list[str]]:
    """The body rows of the first Markdown table after ``heading`` in ``text`` (cells without backticks)."""
    lines = text[text.index(heading):].splitlines()
    start = next(index for index, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip().strip("`") for cell in line.strip().strip("|").split("|")])
    return rows


def _documented_size(text: str, batch: FishBatch) -> int:
    sizes = {"n_lateral": batch.fish.n_bones - 1, "n_modes": batch.blm.n_modes,
             "controller": batch.controller.state().shape[1]}
    return int(text) if re.fullmatch(r"\d+", text) else sizes[text]


SECTIONS = ("## Description", "## Action Space", "## Observation Space", "## Rewards", "## Starting State",
            "## Episode End", "## Arguments", "## Version History")


@pytest.mark.parametrize("task", [TRAJECTORY_FOLLOWING, FREE_SWIMMING])
@pytest.mark.parametrize("action_space", controllers.ACTION_SPACES)
def test_the_documented_tables_are_the_real_spaces(tiny_dataset, fish_id, task, action_space):
    batch = FishBatch(task, fish_id, action_space, tiny_dataset, threads=1)
    spec = task_type(task).__doc__
    assert [section for section in SECTIONS if section not in spec] == []
    documented = [(name, _documented_size(size, batch), unit) for name, size, unit, _ in _table(spec, "## Observation Space")]
    real = [(field["name"], field["size"]) for field in batch.observation_spec["fields"]]
    assert [(name, size) for name, size, _ in documented] == real
    assert sum(size for _, size, _ in documented) == batch.observation_space.shape[0] == batch.observe().shape[1]
    assert [unit for *_, unit in documented] == [f"float ({f.unit})" if f.unit else "float" for f in batch.fields]
    in_docs = [(name, _documented_size(size, batch)) for name, size, *_ in
               _table(DOCS.read_text(), f"(`{task_type(task).env_id}`)")]
    assert in_docs == real
    actions = {name: _documented_size(size, batch) for name, size, _ in _table(controllers.__doc__, "| action_space")}
    assert actions[action_space] == batch.action_space.shape[0]
    batch.close()


def test_the_documented_arguments_are_the_real_ones():
    documented = [row[0] for row in _table(env_module.__doc__, "## Arguments")]
    assert documented == [field.name for field in fields(EnvArguments)]


def test_unknown_names_get_the_closest_valid_one(tiny_dataset, fish_id):
    with pytest.raises(ValueError, match="did you mean 'free_swimming'"):
        task_type("free_swim")
    with pytest.raises(TypeError, match="unknown keyword argument 'presets'; did you mean 'preset'"):
        FishVectorEnv(FREE_SWIMMING, 2, fish_id=fish_id, source=tiny_dataset, presets=None)
    with pytest.raises(ValueError, match="free_swimming takes no preset"):
        FishVectorEnv(FREE_SWIMMING, 2, fish_id=fish_id, source=tiny_dataset, preset=BENCHMARK_TASKS)


# -- a third task: one module, one registry line -----------------------------------------
def test_a_third_task_is_one_module_and_one_line(tiny_dataset, fish_id, monkeypatch):
    from v2sf_eval.baselines import save_cpg_baseline
    from v2sf_eval.policy import load
    from v2sf_eval.runner import run_fish

    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    importlib.import_module("hold_station")  # registers the task and its environment

    assert "hold_station" in task_names()
    env = gym.make("V2SF/HoldStation-v0", fish_id=fish_id, source=tiny_dataset, action_space="cpg")
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(3))
    assert reward == info["reward_terms"]["station"] < 0
    env.close()
    policy = save_cpg_baseline(Path(tiny_dataset).parent / "cpg.safetensors")
    records = run_fish(str(policy), load(policy).sha256, False, "hold_station", fish_id, [0, 1], str(tiny_dataset),
                       "panel", 0, None)
    assert [(r["task"], r["episode"], r["status"]) for r in records] == [("hold_station", 0, "ok"), ("hold_station", 1, "ok")]
    assert np.isfinite(records[0]["metrics"]["frechet_dist_bl"]) and "completion_rate" not in records[0]["metrics"]
