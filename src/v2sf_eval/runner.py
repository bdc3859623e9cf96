"""The evaluation protocol: a policy file in, a scored, reproducible result out.

For each task the policy was made for (narrowed by ``tasks``), on the benchmark's fish of
that task (two per species for Task 1, one for Task 2; narrowed by ``fish``), every one
of the fish's fixed episodes (the dataset's seeded ``windows``; the first ``episodes`` of
them when given) is run with the policy's deterministic actions. A fish's episodes run
as one batch of environments (:class:`~v2sf_sim.envs.batch.FishBatch`); fish run in
parallel on an executor (:mod:`v2sf_data.executors`: a process pool of ``workers``, or Ray) that shares
nothing but files.

Scoring: the fidelity metrics compare the first 5 s of the roll-out (150 control steps,
the reset state included) with the fish's own 5 s window on the same 30 Hz time base;
Task 1's completion and phase monotonicity use the whole roll-out (up to the 60 s
timeout). An episode whose policy raises, returns the wrong size, or a NaN or infinite
action is marked ``failed`` with the reason; a blow-up is ``blowup``; neither is ever a
completion, and the evaluation goes on.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from tqdm import tqdm

from loaders import dataset_root, list_fish
from v2sf_data.contracts import CONTROL_DT_S, EPISODE_FRAMES, TASKS
from v2sf_data.embedded import v2sf_home
from v2sf_data.episodes import BENCHMARK_POOL
from v2sf_data.executors import Executor
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.planar import unwrap_finite
from v2sf_eval import statistics
from v2sf_eval.metrics import PathProgress, Trajectory, episode_metrics
from v2sf_eval.policy import Policy, PolicyError, load
from v2sf_eval.results.aggregates import assemble_result
from v2sf_eval.results.schema import STATUS_BLOWUP, STATUS_FAILED, STATUS_OK
from v2sf_eval.results.store import result_path, write_result
from v2sf_eval.rollout import Rollout
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, HYDRODYNAMICS
from v2sf_sim.tasks import task_type
from v2sf_sim.twin import FishTwin, load_twin

ROLLOUTS_DIR = "rollouts"
"""Roll-outs of a result ``<store>/<name>.json`` live in ``<store>/rollouts/<name>/``."""
STAGING_PREFIX = ".staging-"
"""A run's staging folder inside the results folder (hidden: never read as a result)."""


@dataclass(frozen=True)
class EvaluationRequest:
    """What to evaluate; the defaults are the full benchmark."""

    tasks: tuple[str, ...] = TASKS
    fish: tuple[str, ...] | None = None
    """Fish ids to narrow to (default: every benchmark fish of each task)."""
    episodes: int | None = None
    """The first N episodes of each fish (default: all of them)."""
    seed: int = 0
    hydrodynamics: str = DEFAULT_HYDRODYNAMICS


def default_results_dir() -> Path:
    return v2sf_home() / "results"


def dataset_identity(root: Path) -> tuple[str, str]:
    """(revision, sha256) of a dataset folder: the hub commit when it is a hub snapshot, and a hash of its tables."""
    digest = hashlib.sha256()
    for table in sorted((root / "data").glob("*.parquet")):
        digest.update(table.name.encode())
        digest.update(table.read_bytes())
    parts = root.resolve().parts
    revision = parts[parts.index("snapshots") + 1] if "snapshots" in parts[:-1] else "local"
    return revision, digest.hexdigest()


def _series(records: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([record[key] for record in records])


def run_fish(policy_path: str, policy_sha256: str, trust_code: bool, task: str, fish_id: str, episodes: Sequence[int],
             source: str, hydrodynamics: str, seed: int, rollout_dir: str | None,
             sandbox: bool = True) -> list[dict[str, Any]]:
    """Every requested episode of one fish and task, as result records (roll-outs saved to ``rollout_dir``);
    the policy file must still have the sha256 the parent took. A program policy's worker is stopped on every
    exit path."""
    torch.manual_seed(seed)
    policy = load(policy_path, trust_code, sandbox=sandbox, expected_sha256=policy_sha256)
    try:
        return _run_fish(policy, task, fish_id, episodes, source, hydrodynamics, rollout_dir)
    finally:
        for actor in policy.actors.values():
            if hasattr(actor, "close"):
                actor.close()


def _run_fish(policy: Policy, task: str, fish_id: str, episodes: Sequence[int], source: str, hydrodynamics: str,
              rollout_dir: str | None) -> list[dict[str, Any]]:
    twin = load_twin(fish_id, source)
    if twin.asset_dir is None:
        return [_record(task, fish_id, twin.record.species, episode, STATUS_FAILED,
                        f"no simulation asset: {twin.asset_problem}", {}) for episode in episodes]
    batch = FishBatch(task, fish_id, policy.action_space, source, hydrodynamics, n_envs=len(episodes), threads=1,
                      episodes=BENCHMARK_POOL)  # scored on the fixed benchmark episodes only, never the training pool
    twin, species = batch.twin, batch.twin.record.species
    status = [STATUS_OK] * len(episodes)
    reasons: list[str | None] = [None] * len(episodes)
    actor = policy.actor_for(fish_id)
    spec = policy.spec_for(fish_id)
    mismatch = _spec_mismatch(spec, batch.observation_spec) if spec else None
    if actor is None or mismatch:
        why = mismatch or f"the policy has no network for {fish_id} and none for every fish ('*')"
        batch.close()
        return [_record(task, fish_id, species, episode, STATUS_FAILED, why, {}) for episode in episodes]
    for index, episode in enumerate(episodes):
        batch.reset_env(index, episode)
    traces: list[list[dict[str, Any]]] = [[_snapshot(batch, index)] for index in range(len(episodes))]
    active = np.ones(len(episodes), bool)
    size = batch.controller.action_size
    while active.any():
        try:
            actions = np.asarray(actor.act(batch.observe(), size), dtype=float)
            if actions.shape != (len(episodes), size):
                raise ValueError(f"the policy returned actions of shape {actions.shape[1:]}, the action space has ({size},)")
        except Exception as exc:  # noqa: BLE001 - a submitted policy may raise anything
            for index in np.flatnonzero(active):
                status[index], reasons[index] = STATUS_FAILED, f"policy error at step {batch.steps[index]}: {exc}"
            break
        bad = active & ~np.isfinite(actions).all(axis=1)
        for index in np.flatnonzero(bad):
            status[index], reasons[index] = STATUS_FAILED, f"NaN or infinite action at step {batch.steps[index]}"
        active &= ~bad
        actions[~active] = 0.0
        _, terminated, truncated, blowup, _ = batch.step(actions, active)
        for index in np.flatnonzero(active):
            if blowup[index]:
                status[index], reasons[index] = STATUS_BLOWUP, f"blow-up at step {batch.steps[index]} (t = {batch.steps[index] * CONTROL_DT_S:.2f} s)"
            else:
                traces[index].append(_snapshot(batch, index))
        active &= ~(terminated | truncated)
    records = []
    for index, episode in enumerate(episodes):
        start = int(batch.episode_starts[episode])
        metrics = _score(task, twin, start, traces[index], batch, index) if status[index] == STATUS_OK else {}
        if status[index] == STATUS_BLOWUP:
            metrics = {"blowup": 1.0}
        records.append(_record(task, fish_id, species, episode, status[index], reasons[index], metrics))
        if rollout_dir is not None:
            rollout = _rollout(task, twin, episode, start, status[index], reasons[index], traces[index], batch, index)
            rollout.save(Path(rollout_dir) / rollout.file_name)
    batch.close()
    return records


def _spec_mismatch(expected: Mapping[str, Any], actual: Mapping[str, Any]) -> str | None:
    def layout(spec: Mapping[str, Any]) -> list[tuple[str, int]]:
        return [(field["name"], int(field["size"])) for field in spec.get("fields", [])]

    if expected.get("task", actual["task"]) != actual["task"]:
        return f"observation spec is for task {expected.get('task')}, the environment is {actual['task']}"
    if layout(expected) != layout(actual) or expected.get("action_size") != actual["action_size"]:
        return (f"observation spec mismatch: the policy expects {layout(expected)} -> {expected.get('action_size')} "
                f"actions, the environment gives {layout(actual)} -> {actual['action_size']}")
    return None


def _snapshot(batch: FishBatch, index: int) -> dict[str, Any]:
    state = batch.state
    bone_position, bone_quaternion = batch.fish.bone_poses(batch.sim.data[index])
    return {"xy": state.position[index].copy(), "heading": float(state.heading[index]),
            "curvature": state.curvature[index].copy(), "phase": float(batch.phase[index]),
            "end_distance": float(np.linalg.norm(batch.reference[index, -1] - state.position[index])),
            "bone_position": bone_position, "bone_quaternion": bone_quaternion}


def _real_window(twin: FishTwin, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    end = min(start + EPISODE_FRAMES, len(twin.xy_m))
    return twin.xy_m[start:end], unwrap_finite(twin.heading_rad[start:end]), twin.curvature[start:end]


def _score(task: str, twin: FishTwin, start: int, trace: list[dict[str, Any]], batch: FishBatch, index: int) -> dict[str, float]:
    length = twin.body_length_m
    xy, heading, curvature = _real_window(twin, start)
    clean = np.isfinite(curvature).all(axis=1)
    # the real curvature has gaps where frames are not clean: fill them linearly for the spectrum only
    filled = np.column_stack([np.interp(np.arange(len(curvature)), np.flatnonzero(clean), column[clean])
                              for column in curvature.T]) if clean.any() else curvature
    real = Trajectory(xy, heading, filled, CONTROL_DT_S)
    window = trace[:EPISODE_FRAMES]
    sim = Trajectory(_series(window, "xy"), unwrap_finite(_series(window, "heading")), _series(window, "curvature"),
                     CONTROL_DT_S)
    progress = None
    if batch.task.scores_completion:
        progress = PathProgress(_series(trace, "phase") / length, _series(trace, "end_distance") / length,
                                float(batch.reference_arc[index, -1] / length))
    return episode_metrics(sim, real, length, progress=progress)


def _record(task: str, fish_id: str, species: str, episode: int, status: str, reason: str | None,
            metrics: Mapping[str, float]) -> dict[str, Any]:
    return {"task": task, "fish_id": fish_id, "species": species, "episode": int(episode), "status": status,
            "reason": reason, "metrics": dict(metrics)}


def _rollout(task: str, twin: FishTwin, episode: int, start: int, status: str, reason: str | None,
             trace: list[dict[str, Any]], batch: FishBatch, index: int) -> Rollout:
    length = twin.body_length_m
    xy, heading, curvature = _real_window(twin, start)
    path = batch.reference[index, :len(xy)] / length
    return Rollout(task=task, fish_id=twin.fish_id, species=twin.record.species, episode=int(episode),
                   start_frame=start, body_length_m=length, status=status, reason=reason or "",
                   t_s=np.arange(len(trace)) * CONTROL_DT_S, sim_xy_bl=_series(trace, "xy") / length,
                   sim_heading_rad=_series(trace, "heading"), sim_curvature=_series(trace, "curvature"),
                   sim_phase_bl=_series(trace, "phase") / length, bone_position_m=_series(trace, "bone_position"),
                   bone_quaternion=_series(trace, "bone_quaternion"), real_xy_bl=path,
                   real_heading_rad=heading - heading[0], real_curvature=curvature,
                   top_video=str(twin.record.top_video), mesh=str(twin.asset_dir / "mesh.glb"),
                   bone_centres_m=np.array([bone["centre_m"] for bone in batch.fish.bones]))


def evaluate(policy_path: str | os.PathLike, request: EvaluationRequest = EvaluationRequest(),
             source: str | os.PathLike | None = None, results_dir: str | os.PathLike | None = None,
             workers: int = 1, trust_code: bool = False, progress: bool = True,
             executor: Executor | None = None, sandbox: bool = True) -> tuple[dict[str, Any], Path]:
    """Evaluate a policy file; returns the result and the path it was written to (never overwriting another).
    Fish run ``workers`` processes at a time, or on ``executor`` (:mod:`v2sf_data.executors`).

    Everything is staged in a hidden folder inside the results folder (one file system, so the moves are
    renames): a v1 file's conversion and the roll-outs. The roll-outs are moved into place first and the
    result file is written last, so a result file always has its roll-outs; the staging folder is removed
    on every exit path."""
    if request.hydrodynamics not in HYDRODYNAMICS:
        raise ValueError(f"unknown hydrodynamics {request.hydrodynamics!r}; choose one of {sorted(HYDRODYNAMICS)}")
    store = Path(results_dir or default_results_dir())
    if store.exists() and not store.is_dir():
        raise ValueError(f"{store}: is a file, not a results folder; pass --results with a folder")
    try:
        store.mkdir(parents=True, exist_ok=True)
        remove_dead_staging(store)
        staging = Path(tempfile.mkdtemp(prefix=_staging_prefix(os.getpid()), dir=store))
    except OSError as exc:
        raise ValueError(f"cannot write to the results folder {store}: {exc.strerror or exc}; "
                         "pass --results with a writable folder") from None
    try:
        return _evaluate(policy_path, request, source, store, staging, executor or LocalExecutor(workers), trust_code,
                         progress, sandbox)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _staging_prefix(pid: int | None = None) -> str:
    """``.staging-<host>-<pid>-``: whose run a staging folder is (``.staging-<host>-`` without ``pid``)."""
    return f"{STAGING_PREFIX}{socket.gethostname()}-" + ("" if pid is None else f"{pid}-")


def remove_dead_staging(store: Path) -> list[Path]:
    """Remove the staging folders in ``store`` left by runs on this machine whose process is gone (killed with
    SIGKILL, which no cleanup survives); return them. Folders of live processes or other machines are kept."""
    removed = []
    here = _staging_prefix()
    for folder in store.glob(f"{here}*"):
        pid = folder.name[len(here):].split("-", 1)[0]
        if folder.is_dir() and pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _evaluate(policy_path: str | os.PathLike, request: EvaluationRequest, source: str | os.PathLike | None,
              store: Path, staging: Path, executor: Executor, trust_code: bool, progress: bool,
              sandbox: bool) -> tuple[dict[str, Any], Path]:
    policy: Policy = load(policy_path, trust_code, sandbox=sandbox, convert_to=staging / "policy.safetensors")
    worker_file = str(policy.worker_file or policy_path)
    worker_sha = policy.worker_sha256 or policy.sha256
    root = dataset_root(source)
    started = time.perf_counter()  # the evaluation's own time, not the first-use build of the default data
    notes = list(policy.notes)
    tasks = [task for task in request.tasks if task in policy.tasks]
    notes += [f"{task} skipped: the policy was made for {', '.join(policy.tasks)}" for task in request.tasks
              if task not in policy.tasks]
    if not tasks:
        raise PolicyError(f"{policy_path}: made for {', '.join(policy.tasks)}, none of the requested tasks "
                          f"({', '.join(request.tasks)})")
    jobs = []
    whole: dict[str, dict[str, int]] = {}
    for task in tasks:
        benchmark = [record.fish_id for record in list_fish(source=root, task=task)]
        whole[task] = {"fish": len(benchmark), "episodes": sum(len(_episodes(root, task, fish, None)) for fish in benchmark)}
        chosen = benchmark if request.fish is None else [fish for fish in request.fish if fish in benchmark]
        notes += [f"{fish} is not a {task} benchmark fish: not evaluated on it" for fish in request.fish or ()
                  if fish not in benchmark]
        for fish_id in chosen:
            batch_episodes = _episodes(root, task, fish_id, request.episodes)
            jobs.append((task, fish_id, batch_episodes))
    if not jobs:
        raise ValueError("nothing to evaluate: no benchmark fish match --fish for the requested tasks")
    staged_rollouts = staging / ROLLOUTS_DIR
    staged_rollouts.mkdir()
    records: list[dict[str, Any]] = []
    total = sum(len(episodes) for *_, episodes in jobs)
    bar = tqdm(total=total, desc="evaluating", unit="episode", disable=not progress)
    arguments = [(worker_file, worker_sha, trust_code, task, fish_id, episodes, str(root), request.hydrodynamics,
                  request.seed, str(staged_rollouts), sandbox) for task, fish_id, episodes in jobs]
    for outcome in executor.map(run_fish, arguments, shared=[staged_rollouts]):
        records += outcome.result()
        bar.update(len(arguments[outcome.index][5]))
    bar.close()
    records.sort(key=lambda record: (record["task"], record["fish_id"], record["episode"]))
    revision, dataset_sha = dataset_identity(root)
    meta = policy.metadata
    hydro = HYDRODYNAMICS[request.hydrodynamics]
    result = assemble_result(
        policy={"name": meta.name, "authors": list(meta.authors), "method": meta.method, "tasks": list(policy.tasks),
                "action_space": policy.action_space, "licence": meta.licence, "training_steps": meta.training_steps,
                "seeds": list(meta.seeds), "sha256": policy.sha256},
        dataset={"source": str(source) if source is not None else "embedded", "revision": revision, "sha256": dataset_sha},
        simulator={"name": "mujoco", "version": mujoco.__version__,
                   "hydrodynamics": {"name": hydro.name, "version": hydro.version}},
        code={"version": version("video2swimfish")},
        evaluation={"tasks": tasks, "fish": sorted({fish for _, fish, _ in jobs}),
                    "episodes_per_fish": max(len(episodes) for *_, episodes in jobs), "seed": request.seed,
                    "confidence": statistics.CONFIDENCE, "n_resamples": statistics.N_RESAMPLES,
                    "bootstrap_seed": statistics.BOOTSTRAP_SEED, "benchmark": whole},
        episodes=records, notes=notes,
        timing={"wall_time_s": time.perf_counter() - started,
                "finished_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")})
    target = result_path(store, result)  # validated, not written yet
    rollouts = rollouts_of(target)
    if not rollouts.exists():  # the same result stored before keeps its roll-outs
        rollouts.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged_rollouts, rollouts)
    return result, write_result(store, result)


def _episodes(root: Path, task: str, fish_id: str, limit: int | None) -> list[int]:
    count = len(load_twin(fish_id, root).episode_starts[task_type(task).episodes_of])
    return list(range(count if limit is None else min(limit, count)))


def rollouts_of(result_path: str | os.PathLike) -> Path:
    """The folder holding the roll-outs of a result file."""
    path = Path(result_path)
    return path.parent / ROLLOUTS_DIR / path.stem
