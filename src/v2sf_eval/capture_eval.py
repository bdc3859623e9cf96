"""The ROV case study's evaluation: deterministic captures on held-out prey starts, a rerun recording, a figure.

:func:`evaluate_capture` runs a ``rov_capture`` policy file's network (its mean action) on
the prey fish's ``benchmark`` episodes (never trained on), episode ``k`` starting the prey
from its benchmark start ``k mod n`` and the vehicle from generator ``seed + k``; the
success rate carries a Wilson 95% interval. :func:`epochs_to_convergence` reads a
training run's ``log.csv``. :func:`record_capture` writes one episode to a rerun ``.rrd``
(every body as a box, the fish's path, the basket's), :func:`capture_figure` a PNG.
A result's JSON (:meth:`CaptureResult.to_json`) names its policy, prey policy, source and
seed, so :func:`replay` runs any of its episodes again, bit for bit (``v2sf-eval view``).
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import binomtest

from v2sf_data.contracts import CONTROL_DT_S, ROV_CAPTURE
from v2sf_data.episodes import BENCHMARK_POOL
from v2sf_eval.metrics.names import COMPLETION_RATE
from v2sf_eval.policy import PolicyError, load
from v2sf_eval.rov_prey import prey_from_policy
from v2sf_sim.rov.vehicle import BASKET, HULL
from v2sf_sim.tasks.rov_capture import DEFAULT_VARIANT, RovCapture, capture_preset

if TYPE_CHECKING:
    from v2sf_sim.physics import FishModel

PAPER_EPOCH_STEPS = 256 * 256
"""Control steps of one of the paper's PPO epochs (256 environments x 256 steps)."""
CONVERGED_RATE = 0.95
"""Training has converged at the first update from which the success rate of the next ``CONVERGED_UPDATES``
updates' finished episodes stays at or above this."""
CONVERGED_UPDATES = 5
RESULT_KIND = "rov_capture"
"""``kind`` of a capture result's JSON (what ``v2sf-eval view`` tells it from a submit result by)."""


@dataclass
class Episode:
    """One evaluation episode: the bodies' poses per step, for recording and drawing."""

    prey_episode: int
    success: bool
    steps: int
    body_pos: list[np.ndarray] = field(default_factory=list, repr=False)
    """Per step, (nbody, 3) every body's position (m)."""
    body_quat: list[np.ndarray] = field(default_factory=list, repr=False)
    """Per step, (nbody, 4) every body's orientation (w, x, y, z)."""


@dataclass(frozen=True)
class CaptureResult:
    fish_id: str
    prey: str
    episodes: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]
    variant: str
    """The task's named preset it was scored under (``basket``)."""
    mean_steps_to_capture: float | None
    """Control steps of the successful episodes, on average (None: none succeeded)."""
    seed: int
    policy: str
    """The evaluated policy file, as given."""
    prey_policy: str | None
    """The prey's policy file, as given (None: its open-loop CPG)."""
    source: str | None
    """The dataset (None: the embedded set)."""
    shown_episode: int
    """The first captured episode (0 if none was): the one recorded and drawn."""
    n_envs: int
    """Episodes run at once (a wave's batch: the networks' batched arithmetic rounds by it)."""
    kind: str = RESULT_KIND

    def to_json(self) -> dict:
        return asdict(self)


def _policy_actor(path: str | os.PathLike, fish_id: str):
    policy = load(path)
    if ROV_CAPTURE not in policy.tasks:
        raise PolicyError(f"{path} was made for {', '.join(policy.tasks)}, not {ROV_CAPTURE}")
    actor = policy.actor_for(fish_id)
    if actor is None:
        raise PolicyError(f"{path} has no network of {fish_id} (it has {', '.join(sorted(policy.actors))})")
    return actor


def run_episodes(capture: RovCapture, actor, episodes: int, seed: int, keep: bool = False,
                 start: int = 0) -> list[Episode]:
    """``episodes`` deterministic episodes ``start, start + 1, ...`` on ``capture`` (its environments in waves),
    episode ``k`` from prey start ``k mod n`` and vehicle generator ``seed + k``; ``keep``: store every step's
    body poses."""
    done: list[Episode] = []
    size = capture.action_space.shape[0]
    for first in range(start, start + episodes, capture.n_envs):
        wave = list(range(first, min(first + capture.n_envs, start + episodes)))
        current = [Episode(k % capture.n_episodes, False, 0) for k in wave]
        active = np.zeros(capture.n_envs, bool)
        for index, k in enumerate(wave):
            capture.rng = np.random.default_rng(seed + k)
            capture.reset_env(index, current[index].prey_episode)
            active[index] = True
        while active.any():
            if keep:
                for index in np.flatnonzero(active):
                    data = capture.sim.data[index]
                    current[index].body_pos.append(data.xpos.copy())
                    current[index].body_quat.append(data.xquat.copy())
            action = actor.act(capture.observe(), size)
            _, terminated, truncated, _, success = capture.step(action, active)
            for index in np.flatnonzero(active & (terminated | truncated)):
                current[index].success, current[index].steps = bool(success[index]), int(capture.steps[index])
                active[index] = False
        done += current
    return done


def evaluate_capture(policy_path: str | os.PathLike, fish_id: str, prey_path: str | os.PathLike | None = None,
                     source: str | os.PathLike | None = None, episodes: int = 50, seed: int = 1000,
                     n_envs: int = 10, keep: bool = False, variant: str | None = None
                     ) -> tuple[CaptureResult, list[Episode], FishModel]:
    """Success rate (Wilson 95% interval) of ``policy_path`` catching ``fish_id`` on its benchmark starts under the
    task's preset ``variant`` (None: ``basket``), its episodes (with every step's body poses where ``keep``) and
    the combined model they ran on (to record or draw them)."""
    preset = capture_preset(variant)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    actor = _policy_actor(policy_path, fish_id)
    prey = prey_from_policy(prey_path, fish_id)
    capture = RovCapture(fish_id, source, prey, min(n_envs, episodes), BENCHMARK_POOL, preset, threads=1)
    try:
        runs = run_episodes(capture, actor, episodes, seed, keep)
    finally:
        capture.close()
    successes = sum(run.success for run in runs)
    interval = binomtest(successes, episodes).proportion_ci(0.95, method="wilson")
    steps = [run.steps for run in runs if run.success]
    shown = next((k for k, run in enumerate(runs) if run.success), 0)
    return CaptureResult(fish_id, prey.label, episodes, successes, successes / episodes,
                         (float(interval.low), float(interval.high)), variant or DEFAULT_VARIANT,
                         float(np.mean(steps)) if steps else None, seed, str(policy_path),
                         None if prey_path is None else str(prey_path), None if source is None else str(source),
                         shown, capture.n_envs), runs, capture.fish


def read_capture_result(path: str | os.PathLike) -> dict | None:
    """The capture result in the JSON file ``path``, or None when the file is not one (a submit result)."""
    try:
        report = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return report if isinstance(report, dict) and report.get("kind") == RESULT_KIND else None


def replay(report: dict, episode: int | None = None) -> tuple[Episode, FishModel]:
    """Episode ``episode`` (default: the result's ``shown_episode``) of the capture result ``report`` run again,
    bit for bit (its whole wave, as the evaluation batched it), with every step's body poses, and the combined
    model it ran on."""
    missing = [key for key in ("policy", "prey_policy", "source", "fish_id", "seed", "episodes", "shown_episode",
                               "n_envs") if key not in report]
    if missing:
        raise ValueError(f"capture result lacks {', '.join(missing)}; write it again with 'v2sf-eval capture ... --json'")
    k = report["shown_episode"] if episode is None else episode
    if not 0 <= k < report["episodes"]:
        raise ValueError(f"episode {k} is not one of the result's 0..{report['episodes'] - 1}")
    for key in ("policy", "prey_policy"):
        if report[key] is not None and not Path(report[key]).is_file():
            raise ValueError(f"{report[key]}: the result's {key.replace('_', ' ')} file is not there; run "
                             "'v2sf-eval view' from the folder 'v2sf-eval capture' ran in")
    actor = _policy_actor(report["policy"], report["fish_id"])
    prey = prey_from_policy(report["prey_policy"], report["fish_id"])
    n_envs = report["n_envs"]
    first = k - k % n_envs
    capture = RovCapture(report["fish_id"], report["source"], prey, n_envs, BENCHMARK_POOL,
                         capture_preset(report.get("variant")), threads=1)
    try:
        wave = run_episodes(capture, actor, min(n_envs, report["episodes"] - first), report["seed"], keep=True,
                            start=first)
    finally:
        capture.close()
    return wave[k - first], capture.fish


def epochs_to_convergence(log_csv: str | os.PathLike) -> dict[str, float | None]:
    """From a ``rov_capture`` run's ``log.csv``: the first update (PPO epoch: one rollout of n_envs x horizon
    control steps) from which the next :data:`CONVERGED_UPDATES` updates' training success rates stay at or
    above :data:`CONVERGED_RATE`, its control steps, the same in the paper's epochs of 256 x 256 steps, and
    the wall seconds to it (None where it never converged)."""
    with open(log_csv, newline="") as handle:
        rows = list(csv.DictReader(handle))
    rates = np.array([float(row[COMPLETION_RATE] or "nan") for row in rows])
    for start in range(len(rows) - CONVERGED_UPDATES + 1):
        window = rates[start:start + CONVERGED_UPDATES]
        if np.isfinite(window).all() and (window >= CONVERGED_RATE).all():
            row = rows[start]
            steps = int(row["steps"])
            return {"update": int(row["update"]), "steps": steps, "paper_epochs": steps / PAPER_EPOCH_STEPS,
                    "seconds": float(row["seconds"]), "updates_logged": len(rows)}
    return {"update": None, "steps": None, "paper_epochs": None, "seconds": None, "updates_logged": len(rows)}


def _body_boxes(model) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(body id, geom centre in the body frame (3,), half-size (3,)) of every box geom."""
    import mujoco

    return [(int(model.geom_bodyid[g]), model.geom_pos[g].copy(), model.geom_size[g].copy())
            for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]


def record_capture(episode: Episode, model, fish_bodies: np.ndarray, out: str | os.PathLike) -> Path:
    """Write ``episode`` to a rerun recording ``out`` (``.rrd``): per step every box of the model (fish bones in
    orange, the vehicle in blue, the basket in yellow), the fish's and the basket's paths so far; metres, z up."""
    import mujoco
    import rerun as rr

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    recording = rr.RecordingStream("video2swimfish_rov_capture")
    recording.save(str(out))
    boxes = _body_boxes(model)
    fish = set(int(b) for b in fish_bodies)
    basket = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASKET)
    colours = [(230, 130, 60) if body in fish else (230, 200, 50) if body == basket else (50, 80, 200)
               for body, _, _ in boxes]
    recording.log("info", rr.TextDocument(f"prey episode {episode.prey_episode}; "
                                          f"{'captured' if episode.success else 'not captured'} after {episode.steps} steps"),
                  static=True)
    head = int(fish_bodies[0])
    for step, (pos, quat) in enumerate(zip(episode.body_pos, episode.body_quat)):
        recording.set_time("episode_time", duration=step * CONTROL_DT_S)
        centres, rotations = [], []
        for body, offset, _ in boxes:
            matrix = np.empty(9)
            mujoco.mju_quat2Mat(matrix, quat[body])
            centres.append(pos[body] + matrix.reshape(3, 3) @ offset)
            rotations.append(rr.Quaternion(xyzw=[*quat[body][1:], quat[body][0]]))
        recording.log("scene/bodies", rr.Boxes3D(centers=centres, half_sizes=[size for _, _, size in boxes],
                                                 quaternions=rotations, colors=colours))
        path = np.array([p[head] for p in episode.body_pos[:step + 1]])
        recording.log("scene/fish_path", rr.LineStrips3D([path], colors=[(230, 130, 60)]))
        basket_path = np.array([p[basket] for p in episode.body_pos[:step + 1]])
        recording.log("scene/basket_path", rr.LineStrips3D([basket_path], colors=[(230, 200, 50)]))
    recording.flush()
    return out


def capture_figure(episode: Episode, model, fish_bodies: np.ndarray, out: str | os.PathLike) -> Path:
    """A PNG of ``episode``: top and side views of the fish's and the basket's paths, with the bodies drawn at
    the start and at the capture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    hull = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HULL)
    basket = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASKET)
    positions = np.array(episode.body_pos)
    figure, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for axis, (a, b), label in zip(axes, ((0, 1), (0, 2)), ("top view: x, y (m)", "side view: x, z (m)")):
        axis.plot(positions[:, fish_bodies[0], a], positions[:, fish_bodies[0], b], color="tab:orange", label="fish head")
        axis.plot(positions[:, basket, a], positions[:, basket, b], color="goldenrod", label="basket centre")
        axis.plot(positions[:, hull, a], positions[:, hull, b], color="tab:blue", label="hull centre")
        for step, alpha in ((0, 0.35), (len(positions) - 1, 1.0)):
            axis.plot(positions[step, fish_bodies, a], positions[step, fish_bodies, b], "o-", color="tab:orange",
                      alpha=alpha, markersize=3)
            axis.plot(*positions[step, [hull, basket]][:, [a, b]].T, "s--", color="tab:blue", alpha=alpha)
        axis.set_title(label)
        axis.set_aspect("equal", adjustable="datalim")
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    figure.suptitle(f"ROV capture, prey episode {episode.prey_episode}: "
                    f"{'captured' if episode.success else 'missed'} after {episode.steps * CONTROL_DT_S:.2f} s "
                    "(faint: start, solid: end)")
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
