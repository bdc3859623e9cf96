"""The case study, ``V2SF/ROVCapture-v0``: an ROV with an arm and a basket catches a fish swimming as itself.

## Description
A BlueROV2-class vehicle (:mod:`v2sf_sim.rov`) and the prey fish share one MuJoCo model
and one fluid model. The prey swims on from a real initial state of the fish, driven by
its own Task 2 (``free_swimming``) policy on the free-swimming observation exactly as the
benchmark computes it, or by its open-loop CPG gait when no policy is given (flagged as
``info["prey"] == "open_loop_cpg"``); it senses nothing of the vehicle, but the basket's
walls and floor collide with its bones (:mod:`v2sf_sim.rov.vehicle`), so it can be pushed
and can only get into the basket through the opening. The vehicle must bring the fish's
centre of mass inside its basket with the opening facing up.

## Action Space
``Box(-1, 1, (9,), float32)``: the six thrusters (four vectored horizontal, two vertical;
+1 = full forward thrust, 51.5 N, -1 = full reverse, 40.2 N) then the three arm hinges'
position targets (shoulder, elbow, wrist; +-1 = the end of each hinge's range).

## Observation Space
``Box(-inf, inf, (34,), float32)``; lengths in metres (the vehicle does not scale with
the fish), the episode frame rooted at the fish's start (origin at its centre of mass,
+x along its heading, z up); the table is :data:`OBSERVATIONS` (a test checks it):

| field | size | Type (Unit) | meaning |
|---|---|---|---|
| `hull_position` | 3 | float (m) | hull centre, episode frame |
| `hull_heading` | 2 | float | cos and sin of the hull's yaw, episode frame |
| `hull_up` | 3 | float | the world's up direction in the hull frame |
| `hull_velocity` | 6 | float (m/s, rad/s) | linear then angular velocity, hull frame |
| `arm_angles` | 3 | float (fraction of range) | shoulder, elbow, wrist over their limits |
| `arm_speeds` | 3 | float (rad/s) | their speeds |
| `basket_in_hull` | 3 | float (m) | basket centre, hull frame |
| `basket_up` | 3 | float | the world's up direction in the basket frame (opening up: 0, 0, 1) |
| `fish_in_basket` | 3 | float (m) | fish centre of mass relative to the basket's centre, basket frame |
| `fish_velocity_in_basket` | 3 | float (m/s) | fish head velocity relative to the basket, basket frame |
| `fish_heading_in_basket` | 2 | float | cos and sin of the fish's heading relative to the basket's x axis (top view) |

## Rewards
The sum of the terms of :class:`CapturePreset` (declared before any evaluation; each in
``info["reward_terms"]``): ``progress`` (weight x the step's decrease of the fish-to-basket
distance, m), ``inside`` (per step with the fish inside and the opening up; weight 0 by
default: with it PPO learnt to let the fish in and out before the capture completed,
farming it, docs/case_study.md), ``upright``
(weight x (cos of the basket's tilt - 1)), ``control`` (-weight x mean squared action) and
``success`` (a bonus on the step that completes the capture).

## Starting State
The prey as in Task 2 (:mod:`v2sf_sim.tasks.free_swimming`), from the fish's ``training``
or ``benchmark`` episode pool. The vehicle still, level, arm straight ahead (basket
opening up), turned to a uniform yaw, placed so that its basket's centre lies
``start_distance_m`` from the fish in a uniform direction at the fish's depth (redrawn
until the hull is ``start_clearance_m`` inside the tank's walls), all drawn from the
batch's own generator.

## Episode End
Terminated on a capture (the fish's centre inside the basket with the opening within
``upright_tilt_deg`` of up for ``success_steps`` consecutive control steps), on a blow-up,
or when the fish leaves the tank (:mod:`v2sf_sim.rov.tank`: 5 x 5 m, 2 m of water, centred on the
prey's start, the prey at mid-depth; the vehicle collides with its walls); truncated after
``time_limit_s``.

## Arguments
``fish_id``, ``source``, ``prey`` (a :class:`Prey`; default: the open-loop CPG),
``episodes`` (``training`` or ``benchmark``), ``preset`` (:class:`CapturePreset`),
``seed`` of the vehicle's starts.

## Version History
- v0: first version (panel hydrodynamics for fish and vehicle); the basket's walls collide with the fish's
  bones (the fish enters through the opening only), no per-step ``inside`` reward; the vehicle in a 5 x 5 x 2 m
  tank, its basket starting 1-1.5 m from the fish.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import gymnasium as gym
import mujoco
import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, FREE_SWIMMING, ROV_CAPTURE
from v2sf_data.episodes import BENCHMARK_POOL
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.rov.vehicle import ACTION_SPACE, ARM_JOINTS, BLUEROV2, RovPreset
from v2sf_sim.rov.world import CaptureSimulator
from v2sf_sim.simulator import BodyState
from v2sf_sim.tasks import ROV_CAPTURE_ENV_ID as ENV_ID
from v2sf_sim.tasks.task import ObservationField, spec_of

TASK_NAME = ROV_CAPTURE
OPEN_LOOP_CPG = "open_loop_cpg"
"""``info["prey"]`` when the prey swims its open-loop CPG gait."""
REWARD_TERMS = ("progress", "inside", "upright", "control", "success")
OBSERVATIONS = (("hull_position", 3, "m"), ("hull_heading", 2, ""), ("hull_up", 3, ""),
                ("hull_velocity", 6, "m/s, rad/s"), ("arm_angles", 3, "fraction of range"), ("arm_speeds", 3, "rad/s"),
                ("basket_in_hull", 3, "m"), ("basket_up", 3, ""), ("fish_in_basket", 3, "m"),
                ("fish_velocity_in_basket", 3, "m/s"), ("fish_heading_in_basket", 2, ""))
"""(name, size, unit) of every observation field, in order."""
N_ACTIONS = 6 + len(ARM_JOINTS)


@dataclass(frozen=True)
class CapturePreset:
    """The task's rules and reward (declared before training and evaluation)."""

    time_limit_s: float = 10.0
    success_steps: int = 3
    """Consecutive control steps (at 30 Hz) the fish must stay inside with the opening up."""
    upright_tilt_deg: float = 30.0
    """The opening counts as up within this tilt."""
    start_distance_m: tuple[float, float] = (1.0, 1.5)
    """The basket's centre starts this far from the fish (uniform; declared before training: about one to one
    and a half vehicle lengths with the arm out, beyond the arm's reach)."""
    start_clearance_m: float = 0.5
    """The hull's centre starts at least this far inside every wall of the tank (the start is redrawn until so)."""
    progress_weight: float = 10.0
    """Reward per metre the fish-to-basket distance shrinks."""
    inside_reward: float = 0.0
    upright_weight: float = 0.2
    control_weight: float = 0.01
    success_bonus: float = 10.0

    @property
    def time_limit_steps(self) -> int:
        return round(self.time_limit_s / CONTROL_DT_S)


CAPTURE = CapturePreset()
DEFAULT_VARIANT = "basket"
CAPTURE_VARIANTS = {DEFAULT_VARIANT: CAPTURE}
"""The task's named presets (``--reward``): ``basket``, the fish's centre inside the basket (whose walls it
cannot pass, so it came in through the opening)."""


def capture_preset(name: str | None) -> CapturePreset:
    """The preset called ``name`` (None: ``basket``); an unknown name gets the list."""
    name = DEFAULT_VARIANT if name is None else name
    if name not in CAPTURE_VARIANTS:
        raise ValueError(f"unknown {TASK_NAME} variant {name!r}; choose one of {', '.join(CAPTURE_VARIANTS)}")
    return CAPTURE_VARIANTS[name]


@dataclass(frozen=True)
class Prey:
    """What drives the prey: a free-swimming policy's deterministic ``act(observation (n, k)) -> (n, a)`` in its
    action space, or none (the open-loop CPG)."""

    action_space: str = "cpg"
    act: Callable[[np.ndarray], np.ndarray] | None = None
    label: str = OPEN_LOOP_CPG
    """What ``info["prey"]`` reports (a policy's name and sha256 prefix, or ``open_loop_cpg``)."""
    observation_size: int | None = None
    """The size of observation the policy expects (checked against the fish's), if known."""


def _rotate_into(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``vector (3,)`` in the frame whose world-frame axes are the columns of ``matrix (9,)``."""
    return matrix.reshape(3, 3).T @ vector


class RovCapture:
    """``n_envs`` environments of the capture: the prey's :class:`~v2sf_sim.envs.batch.FishBatch` on the combined
    model, the vehicle's controls and the rules. It offers what the batch trainers use of a ``FishBatch``
    (``reset_env``, ``step``, ``observe``, ``n_episodes``, spaces, ``fish``, ``state``)."""

    def __init__(self, fish_id: str | None = None, source: str | os.PathLike | None = None, prey: Prey = Prey(),
                 n_envs: int = 1, episodes: str = BENCHMARK_POOL, preset: CapturePreset = CAPTURE,
                 rov: RovPreset = BLUEROV2, seed: int = 0, threads: int | None = None) -> None:
        self.prey, self.preset, self.rov = prey, preset, rov
        self.fish_batch = FishBatch(FREE_SWIMMING, fish_id, prey.action_space, source, n_envs=n_envs, threads=threads,
                                    episodes=episodes, simulator=partial(CaptureSimulator, rov=rov))
        size = self.fish_batch.observation_space.shape[0]
        if prey.observation_size is not None and prey.observation_size != size:
            raise ValueError(f"the prey policy {prey.label} expects {prey.observation_size} observations, "
                             f"{self.fish_batch.twin.fish_id}'s free-swimming observation has {size}; "
                             f"give the fish's own Task 2 policy")
        self.sim: CaptureSimulator = self.fish_batch.sim
        self.fish = self.fish_batch.fish
        self.rng = np.random.default_rng(seed)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (sum(size for _, size, _ in OBSERVATIONS),), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (N_ACTIONS,), np.float32)
        self.observation_spec = spec_of(TASK_NAME, [ObservationField(name, size, unit, name.replace("_", " "))
                                                    for name, size, unit in OBSERVATIONS], ACTION_SPACE, N_ACTIONS)
        """The layout, as policy files record it (``info["observation_spec"]`` of the fish's tasks)."""
        self.steps = np.zeros(n_envs, int)
        self.inside_steps = np.zeros(n_envs, int)
        self.distance = np.zeros(n_envs)
        self.reward_terms: dict[str, np.ndarray] = {}
        self._basket_offset = self._rest_basket_offset()
        self._up_cos = float(np.cos(np.radians(preset.upright_tilt_deg)))

    @property
    def n_envs(self) -> int:
        return self.sim.n_envs

    @property
    def n_episodes(self) -> int:
        return self.fish_batch.n_episodes

    @property
    def state(self) -> BodyState:
        """The prey's planar state (what the fish's trainers read)."""
        return self.fish_batch.state

    def close(self) -> None:
        self.fish_batch.close()

    def _rest_basket_offset(self) -> np.ndarray:
        """(3,) the basket's centre in the hull frame with the arm straight (m)."""
        self.sim.place_vehicle(0, np.zeros(3), 0.0, np.zeros(3))
        data = self.sim.data[0]
        return _rotate_into(data.xmat[self.sim.hull_body], data.site_xpos[self.sim.basket_site] - data.xpos[self.sim.hull_body])

    # -- reading the world -----------------------------------------------------------------
    def _basket(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        return data.site_xpos[self.sim.basket_site].copy(), data.site_xmat[self.sim.basket_site].copy()

    def fish_in_basket(self, index: int) -> np.ndarray:
        """(3,) the fish's centre of mass relative to environment ``index``'s basket centre, basket frame (m)."""
        data = self.sim.data[index]
        centre, frame = self._basket(data)
        return _rotate_into(frame, data.subtree_com[self.fish.bone_body_ids[0]] - centre)

    def captured(self, fish_in_basket: np.ndarray, basket_up_z: float) -> bool:
        """Whether a fish at ``fish_in_basket (3,)`` (m, basket frame) is inside the basket and the opening (whose
        axis has world-z component ``basket_up_z``) faces up."""
        half = np.asarray(self.rov.basket_inner_m) / 2
        return bool((np.abs(fish_in_basket) < half).all() and basket_up_z >= self._up_cos)

    # -- reset -----------------------------------------------------------------------------
    def reset_env(self, index: int, episode: int) -> None:
        """Start environment ``index`` on the prey's episode ``episode`` with a fresh vehicle start."""
        self.fish_batch.reset_env(index, episode)
        data = self.sim.data[index]
        fish_com = data.subtree_com[self.fish.bone_body_ids[0]].copy()
        low, high = self.preset.start_distance_m
        room = self.sim.tank.inner_half_m - self.preset.start_clearance_m
        while True:
            distance, direction = self.rng.uniform(low, high), self.rng.uniform(-np.pi, np.pi)
            yaw = self.rng.uniform(-np.pi, np.pi)
            basket = fish_com + distance * np.array([np.cos(direction), np.sin(direction), 0.0])
            rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
            hull = basket - rotation @ self._basket_offset
            if (np.abs(hull) < room).all():
                break
        self.sim.place_vehicle(index, hull, yaw, np.zeros(3))
        self.steps[index] = self.inside_steps[index] = 0
        self.distance[index] = np.linalg.norm(self.fish_in_basket(index))

    # -- step ------------------------------------------------------------------------------
    def vehicle_controls(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Thrust (n, 6) (N) and arm targets (n, 3) (rad) of ``action (n, 9)`` in [-1, 1]."""
        action = np.clip(action, -1.0, 1.0)
        thrust = np.where(action[:, :6] > 0, action[:, :6] * self.rov.thrust_forward_n,
                          action[:, :6] * self.rov.thrust_reverse_n)
        return thrust, action[:, 6:] * self.rov.arm_range_rad

    def prey_action(self) -> np.ndarray:
        """(n_envs, a) the prey's action on its own free-swimming observation (zeros: the open-loop gait)."""
        if self.prey.act is None:
            return np.zeros((self.n_envs, self.fish_batch.controller.action_size))
        return np.asarray(self.prey.act(self.fish_batch.observe()), dtype=float).clip(-1.0, 1.0)

    def step(self, action: np.ndarray, active: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One control step of the ``active`` environments with the vehicle's ``action (n_envs, 9)``.
        Returns reward, terminated, truncated, blowup and captured, each (n_envs,)."""
        active = np.ones(self.n_envs, bool) if active is None else np.asarray(active, bool)
        action = np.asarray(action, dtype=float).reshape(self.n_envs, N_ACTIONS)
        if not np.isfinite(action).all():
            raise ValueError("action contains NaN or infinite values")
        self.sim.set_vehicle_controls(*self.vehicle_controls(action))
        _, _, _, blowup, _ = self.fish_batch.step(self.prey_action(), active)
        self.steps += active
        preset, n = self.preset, self.n_envs
        distance, up_z, inside, away = np.zeros(n), np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
        for index, data in enumerate(self.sim.data):
            relative = self.fish_in_basket(index)
            distance[index] = np.linalg.norm(relative)
            up_z[index] = self._basket(data)[1][8]
            inside[index] = self.captured(relative, up_z[index])
            away[index] = not self.sim.tank.contains(data.subtree_com[self.fish.bone_body_ids[0]])
        self.inside_steps = np.where(inside & active, self.inside_steps + 1, 0)
        success = (self.inside_steps >= preset.success_steps) & active & ~blowup
        self.reward_terms = {
            "progress": preset.progress_weight * np.where(blowup, 0.0, self.distance - distance),
            "inside": preset.inside_reward * inside, "upright": preset.upright_weight * (up_z - 1.0),
            "control": -preset.control_weight * np.mean(np.square(np.clip(action, -1, 1)), axis=1),
            "success": preset.success_bonus * success}
        self.reward_terms = {name: term * active for name, term in self.reward_terms.items()}
        self.distance = np.where(active, distance, self.distance)
        reward = sum(self.reward_terms.values(), np.zeros(n))
        terminated = (blowup | success | away) & active
        truncated = (self.steps >= preset.time_limit_steps) & active & ~terminated
        return reward, terminated, truncated, blowup & active, success

    # -- observation -----------------------------------------------------------------------
    def observe(self) -> np.ndarray:
        """(n_envs, 34) float32: the fields of :data:`OBSERVATIONS` in order."""
        sim, rows = self.sim, []
        velocity = np.zeros(6)
        for data in sim.data:
            hull, hull_frame = data.xpos[sim.hull_body], data.xmat[sim.hull_body]
            basket, basket_frame = self._basket(data)
            matrix = hull_frame.reshape(3, 3)
            yaw = np.arctan2(matrix[1, 0], matrix[0, 0])
            hull_velocity = data.qvel[sim.root_dof:sim.root_dof + 6]
            mujoco.mj_objectVelocity(sim.model, data, mujoco.mjtObj.mjOBJ_SITE, sim.basket_site, velocity, 0)
            head = self.fish.bone_body_ids[0]
            fish_velocity = data.qvel[0:3] - velocity[3:]
            fish_heading = data.xmat[head].reshape(3, 3)[:2, 0]
            basket_x = basket_frame.reshape(3, 3)[:2, 0]
            relative_heading = np.arctan2(fish_heading[1], fish_heading[0]) - np.arctan2(basket_x[1], basket_x[0])
            up = np.array([0.0, 0.0, 1.0])
            rows.append(np.concatenate([
                hull, [np.cos(yaw), np.sin(yaw)], _rotate_into(hull_frame, up),
                _rotate_into(hull_frame, hull_velocity[:3]), hull_velocity[3:],
                data.qpos[sim.arm_qpos] / self.rov.arm_range_rad, data.qvel[sim.arm_dofs],
                _rotate_into(hull_frame, basket - hull), _rotate_into(basket_frame, up),
                _rotate_into(basket_frame, data.subtree_com[head] - basket), _rotate_into(basket_frame, fish_velocity),
                [np.cos(relative_heading), np.sin(relative_heading)]]))
        return np.nan_to_num(np.array(rows), nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)

    def info(self) -> dict[str, object]:
        """Per environment: the reward's terms, the fish-to-basket distance (m), the steps inside, the prey's driver."""
        return {"reward_terms": {name: term.copy() for name, term in self.reward_terms.items()},
                "distance_m": self.distance.copy(), "inside_steps": self.inside_steps.copy(), "prey": self.prey.label,
                "episode_index": self.fish_batch.episode.copy()}


class RovCaptureEnv(gym.Env[np.ndarray, np.ndarray]):
    """One environment of ``V2SF/ROVCapture-v0`` (the module docstring is its spec)."""

    metadata = {"render_modes": []}

    def __init__(self, fish_id: str | None = None, source: str | os.PathLike | None = None, prey: Prey = Prey(),
                 episodes: str = BENCHMARK_POOL, preset: CapturePreset = CAPTURE, seed: int = 0) -> None:
        self.capture = RovCapture(fish_id, source, prey, 1, episodes, preset, seed=seed, threads=1)
        self.observation_space, self.action_space = self.capture.observation_space, self.capture.action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.capture.rng = np.random.default_rng(seed)
        episode = (options or {}).get("episode")
        episode = int(self.np_random.integers(self.capture.n_episodes)) if episode is None else int(episode)
        self.capture.reset_env(0, episode)
        return self.capture.observe()[0], self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward, terminated, truncated, blowup, success = self.capture.step(np.asarray(action)[None])
        info = {**self._info(), "blowup": bool(blowup[0]), "success": bool(success[0])}
        return self.capture.observe()[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def _info(self) -> dict:
        info = self.capture.info()
        return {"reward_terms": {name: float(term[0]) for name, term in info["reward_terms"].items()},
                "distance_m": float(info["distance_m"][0]), "inside_steps": int(info["inside_steps"][0]),
                "prey": info["prey"], "episode_index": int(info["episode_index"][0])}

    def close(self) -> None:
        self.capture.close()

