"""The baselines by name, and one training run: a method, a task and a fish to a policy file.

| method | action space | paper's task | what it trains |
|---|---|---|---|
| `joint_rl` | joint | trajectory_following | PPO on the yaw-hinge targets |
| `joint_rl_amp` | joint | trajectory_following | `joint_rl` plus an adversarial motion prior (46 features) on the fish's own clean training frames, style weight 0.2 |
| `cpg_rl` | cpg | trajectory_following | PPO on the fish's travelling wave's [dA, df, db] |
| `blm_rl` | blm | trajectory_following | PPO in the fish's own BLM (its 4 modes, as the paper states) |
| `blm_rl_20` | blm_20 | trajectory_following | PPO in all 20 modes of its BLM (what the published code silently ran) |
| `bco_rl` | joint | trajectory_following | `bco`'s clone, then PPO from it |
| `bco` | joint | free_swimming | an inverse-dynamics model on the twin's random interaction, then behaviour cloning of the real fish's pseudo-labelled joint actions |
| `blm_il` | blm | free_swimming | behaviour cloning of the real fish's 30 Hz BLM coefficient steps |
| `rov_capture` | rov | rov_capture | PPO on the ROV's thrusters and arm to catch the fish (the case study; `--prey`: the fish's own Task 2 policy) |

Every run trains on the fish's training episodes only (``episodes="training"``: the
first part of its recording, disjoint from the benchmark's windows), with the task's
named reward (Task 1: the published code's reward unless told otherwise), and writes a
standard policy file with one network keyed by the fish id, its metadata saying how it
was trained. The run's folder beside it (``<policy>.run/``) holds ``run.json`` (what was
asked), ``log.csv`` (the curves) and the checkpoint a killed run resumes from.
"""

from __future__ import annotations

import os
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from v2sf_data.argparsing import did_you_mean
from v2sf_data.contracts import FREE_SWIMMING, ROV_CAPTURE, TASKS, TRAJECTORY_FOLLOWING
from v2sf_data.episodes import TRAINING_POOL, split_frame
from v2sf_data.files import write_text_atomic
from v2sf_eval.policy import MAX_TEXT_CHARS, MAX_TRAINING_ENTRIES, MLPPolicy, PolicyError, PolicyMetadata, load, save
from v2sf_eval.training import imitation
from v2sf_eval.training.inverse_dynamics import train_bco
from v2sf_eval.training.motion_prior import reference_features
from v2sf_eval.training.training_log import TrainingLog
from v2sf_sim.controllers import BLMController
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, HYDRODYNAMICS, hydrodynamics_label
from v2sf_sim.tasks import task_type
from v2sf_sim.rov.vehicle import ACTION_SPACE as CAPTURE_ACTION_SPACE
from v2sf_sim.tasks.rov_capture import DEFAULT_VARIANT, capture_preset
from v2sf_sim.tasks.trajectory_following import PUBLISHED_REWARD_NAME

if TYPE_CHECKING:
    from v2sf_eval.training.ppo import MotionPrior

RUN_SUFFIX = ".run"
RUN_FILE = "run.json"
CLONE_LOG = "clone_log.csv"


@dataclass(frozen=True)
class TrainingRequest:
    """One run: ``method`` on ``task`` for fish ``fish_id``, written to the policy file ``out``."""

    method: str
    task: str
    fish_id: str
    out: Path
    source: str | os.PathLike | None = None
    """Dataset folder or hub id (None: the embedded default set)."""
    hydrodynamics: str = DEFAULT_HYDRODYNAMICS
    reward: str | None = None
    """The task's named reward (None: the method's default, the published one where the task has it)."""
    steps: int | None = None
    """Control steps of reinforcement learning (None: the method's default)."""
    seed: int = 0
    threads: int | None = None
    """Simulator threads (None: every core)."""
    progress: bool = True
    prey: Path | None = None
    """``rov_capture`` only: the prey's own Task 2 policy file (None: its open-loop CPG)."""

    @property
    def run_dir(self) -> Path:
        return self.out.with_name(self.out.stem + RUN_SUFFIX)

    def identity(self) -> dict[str, object]:
        """What a resumed run must share with the run it continues (``steps`` may grow)."""
        return {"method": self.method, "task": self.task, "fish_id": self.fish_id,
                "source": None if self.source is None else str(self.source),
                "hydrodynamics": hydrodynamics_label(self.hydrodynamics), "reward": self.reward, "seed": self.seed,
                "prey": None if self.prey is None else str(self.prey)}


@dataclass
class Trained:
    """What a method returns: the deterministic policy network and how it came about."""

    network: MLPPolicy
    observation_spec: dict
    steps: int
    """Control steps of interaction used (reinforcement learning or the inverse model's random play)."""
    details: dict[str, str] = field(default_factory=dict)
    """Method-specific facts for the policy's metadata (e.g. the BLM's source)."""


@dataclass(frozen=True)
class Method:
    """A baseline: the action space it acts in, the task the paper reports it on (its row in Table 1 or 2), and
    how it trains: behaviour cloning (``clone``), PPO (``ppo_steps``), or PPO started from the clone."""

    name: str
    action_space: str
    paper_task: str
    summary: str
    ppo_steps: int = 0
    """Control steps of PPO when the request gives none (0: no reinforcement learning)."""
    adversarial: bool = False
    """PPO with the adversarial motion prior of the fish's own clean training frames (AMP)."""
    clone: Callable[..., imitation.ClonedPolicy] | None = field(default=None, repr=False)
    """The behaviour cloning it trains (``imitation.train_blm_il``, ``inverse_dynamics.train_bco``)."""
    environments: Callable[[TrainingRequest, int], object] | None = field(default=None, repr=False)
    """Its own batch of environments, ``(request, n_envs) -> batch``, on its own task (``paper_task``) only
    (None: the request's task's :class:`FishBatch`)."""
    reward_label: str | None = None
    """How its metadata names the reward of its own environments."""
    preset_of: Callable[[str | None], object] | None = field(default=None, repr=False)
    """Its own environments' preset named by ``--reward`` (one-line error for an unknown name)."""

    def train(self, request: TrainingRequest) -> Trained:
        """Run ``request`` (already checked) to a deterministic network."""
        clone = _cloned(self.clone, request) if self.clone is not None else None
        if not self.ppo_steps:
            return Trained(clone.policy_network(), clone.observation_spec, clone.interaction_steps,
                           {"algorithm": "behaviour cloning (MSE, Adam, early stopping)"} | _notes(clone.notes))
        return _train_ppo(self, request, clone)


def request_batch(request: TrainingRequest, action_space: str, n_envs: int) -> FishBatch:
    """``n_envs`` environments of the request's task and fish in ``action_space``, on its training episodes, with
    its reward and hydrodynamics."""
    return FishBatch(request.task, fish_id=request.fish_id, action_space=action_space, source=request.source,
                     hydrodynamics=request.hydrodynamics, n_envs=n_envs, threads=request.threads,
                     preset=reward_preset(request.task, request.reward), episodes=TRAINING_POOL)


def _notes(notes: list[str]) -> dict[str, str]:
    """The metadata's ``notes`` entry of ``notes`` (none when there are none)."""
    return {"notes": "; ".join(notes)} if notes else {}


def motion_prior(batch: FishBatch) -> MotionPrior:
    """The batch's fish's own clean frames of its training segment as AMP's reference motion."""
    from v2sf_eval.training.ppo import MotionPrior

    twin = batch.twin
    frames = np.arange(split_frame(len(twin.clean), twin.episode_preset))
    return MotionPrior(reference_features(twin.curvature, twin.xy_m, twin.heading_rad, twin.clean, frames,
                                          twin.body_length_m))


def _train_ppo(chosen: Method, request: TrainingRequest, clone: imitation.ClonedPolicy | None) -> Trained:
    from v2sf_eval.training.ppo import PAPER_AMP, PAPER_PPO, train_ppo, warm_start  # needs skrl (the train extra)

    batch = (request_batch(request, chosen.action_space, PAPER_PPO.n_envs) if chosen.environments is None
             else chosen.environments(request, PAPER_PPO.n_envs))
    start = None if clone is None else (lambda agent: warm_start(agent, clone.network, clone.observation_mean,
                                                                    clone.observation_std, clone.replay_steps))
    prior = motion_prior(batch) if chosen.adversarial else None
    network, trained = train_ppo(batch, request.steps or chosen.ppo_steps, request.seed, request.run_dir,
                                 PAPER_PPO, start_from=start, prior=prior, progress=request.progress,
                                 description=f"{request.method} {request.fish_id}")
    details = {"algorithm": f"{'AMP' if prior else 'PPO'} (skrl {version('skrl')}), "
                            f"{PAPER_PPO.n_envs} envs x {PAPER_PPO.horizon} steps"}
    if prior is not None:
        details["motion_prior"] = (f"46 features of {len(prior.reference)} own clean training frames, "
                                   f"style weight {PAPER_AMP.style_weight}")
    if clone is not None:
        details |= {"initialised_from": f"{clone.method} clone"} | _notes(clone.notes)
    return Trained(network, batch.observation_spec, trained, details | _blm_details(batch))


def _blm_details(batch: FishBatch) -> dict[str, str]:
    if not isinstance(getattr(batch, "controller", None), BLMController):
        return {}
    blm = batch.controller.blm
    return {"blm": f"{blm.basis_source} basis, {blm.n_modes} modes"} | _notes(imitation.blm_notes(blm))


def _cloned(fit: Callable[..., imitation.ClonedPolicy], request: TrainingRequest) -> imitation.ClonedPolicy:
    """The request's clone by ``fit`` (resumed from its checkpoint in the run folder), its epochs in
    ``clone_log.csv``."""
    clone = fit(request.fish_id, request.task, source=request.source, hydrodynamics=request.hydrodynamics,
                seed=request.seed, checkpoint=request.run_dir / "clone_checkpoint.safetensors",
                progress=request.progress)
    log = TrainingLog(request.run_dir / CLONE_LOG, keep_rows=0)
    for row in clone.log:
        log.append(row)
    return clone


PPO_STEPS = 1_000_000
"""Default control steps of a PPO run (about 5 minutes at 3,500 steps/s on 2 cores)."""
CAPTURE_STEPS = 400_000
"""Default control steps of the case study's PPO (about 100 updates of 16 x 256; ~15 minutes on 2 cores)."""


def capture_batch(request: TrainingRequest, n_envs: int) -> object:
    """The case study's environments for ``request``: its fish as prey (driven by ``request.prey``), its training
    episodes, the vehicle's starts drawn from its seed."""
    from v2sf_eval.rov_prey import prey_from_policy
    from v2sf_sim.tasks.rov_capture import RovCapture

    prey = prey_from_policy(request.prey, request.fish_id)
    return RovCapture(request.fish_id, request.source, prey, n_envs, TRAINING_POOL, capture_preset(request.reward),
                      seed=request.seed, threads=request.threads)


METHODS: dict[str, Method] = {method.name: method for method in (
    Method("joint_rl", "joint", TRAJECTORY_FOLLOWING, "PPO on the yaw-hinge targets", PPO_STEPS),
    Method("joint_rl_amp", "joint", TRAJECTORY_FOLLOWING, "joint_rl plus an adversarial motion prior on the fish's "
           "own clean frames", PPO_STEPS, adversarial=True),
    Method("cpg_rl", "cpg", TRAJECTORY_FOLLOWING, "PPO on the travelling wave's [dA, df, db]", PPO_STEPS),
    Method("blm_rl", "blm", TRAJECTORY_FOLLOWING, "PPO in the fish's own BLM (4 modes, as the paper states)",
           PPO_STEPS),
    Method("blm_rl_20", "blm_20", TRAJECTORY_FOLLOWING, "PPO in all 20 modes of the fish's BLM (what the published "
           "code ran)", PPO_STEPS),
    Method("bco_rl", "joint", TRAJECTORY_FOLLOWING, "bco's clone, then PPO from it", PPO_STEPS, clone=train_bco),
    Method("bco", "joint", FREE_SWIMMING, "inverse dynamics + behaviour cloning of pseudo-labelled joint actions",
           clone=train_bco),
    Method("blm_il", "blm", FREE_SWIMMING, "behaviour cloning of the fish's BLM coefficient steps",
           clone=imitation.train_blm_il),
    Method("rov_capture", CAPTURE_ACTION_SPACE, ROV_CAPTURE, "PPO on the ROV's thrusters and arm to catch the fish",
           CAPTURE_STEPS, environments=capture_batch, preset_of=capture_preset,
           reward_label="the declared CapturePreset (progress, inside, upright, control, success)"),
)}


def method(name: str) -> Method:
    """The method called ``name``; an unknown one gets the closest and the list."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; {did_you_mean(name, METHODS)}(methods: {', '.join(METHODS)})")
    return METHODS[name]


def reward_preset(task: str, reward: str | None) -> object | None:
    """The task preset of ``task``'s reward named ``reward`` (None: the published one where the task has
    variants, else the task's own)."""
    variants = task_type(task).reward_variants
    if not variants:
        if reward is not None:
            raise ValueError(f"{task} has one reward; --reward does not apply to it")
        return None
    name = PUBLISHED_REWARD_NAME if reward is None else reward
    if name not in variants:
        raise ValueError(f"unknown reward {reward!r} for {task}; choose one of {', '.join(variants)}")
    return variants[name]


def reward_name(task: str, reward: str | None) -> str:
    """The name of the reward a run on ``task`` trains with."""
    return "the task's" if not task_type(task).reward_variants else (reward or PUBLISHED_REWARD_NAME)


def check_request(request: TrainingRequest) -> Method:
    """The request's method, after checking every part of the request (one-line errors listing the choices)."""
    chosen = method(request.method)
    own = chosen.environments is not None
    if own and request.task != chosen.paper_task:
        raise ValueError(f"{chosen.name} trains on its own task {chosen.paper_task} only, got --task {request.task}")
    if not own and request.task not in TASKS:
        raise ValueError(f"unknown task {request.task!r}; choose one of {', '.join(TASKS)}")
    if request.prey is not None and not own:
        raise ValueError(f"--prey is the rov_capture prey's policy; {chosen.name} takes none")
    if own and request.hydrodynamics != DEFAULT_HYDRODYNAMICS:
        raise ValueError(f"{chosen.name} runs under {DEFAULT_HYDRODYNAMICS} hydrodynamics only, got {request.hydrodynamics!r}")
    if own:
        chosen.preset_of(request.reward)
    if request.hydrodynamics not in HYDRODYNAMICS:
        raise ValueError(f"unknown hydrodynamics {request.hydrodynamics!r}; choose one of {', '.join(HYDRODYNAMICS)}")
    if not own:
        reward_preset(request.task, request.reward)
    if request.steps is not None and request.steps < 1:
        raise ValueError(f"--steps must be a positive number of control steps, got {request.steps}")
    if request.out.suffix != ".safetensors":
        raise ValueError(f"{request.out}: policy files are safetensors; name it {request.out.stem}.safetensors")
    return chosen


def recorded_identity(request: TrainingRequest) -> tuple[dict, list[str]]:
    """What ``request``'s run folder's ``run.json`` recorded ({} when there is none) and the identity keys
    (method, task, fish, source, physics, reward, seed) in which it differs from ``request``, sorted."""
    recorded_file = request.run_dir / RUN_FILE
    recorded = json.loads(recorded_file.read_text()) if recorded_file.is_file() else {}
    return recorded, sorted(key for key, value in request.identity().items() if recorded.get(key) != value)


def train(request: TrainingRequest, resume: bool = False) -> Path:
    """Run ``request`` and write its policy file; ``resume``: continue the run in its folder (else that folder
    must not exist). Returns the policy file's path."""
    chosen = check_request(request)
    run_dir, identity = request.run_dir, request.identity()
    if run_dir.exists():
        if not resume:
            raise ValueError(f"{run_dir} exists (an earlier run of {request.out.name}); pass --resume to continue it, "
                             f"or choose another --out")
        recorded, differing = recorded_identity(request)
        if differing:
            raise ValueError(f"{run_dir} was a run with other {', '.join(differing)} "
                             f"({', '.join(f'{key}={recorded.get(key)!r}' for key in differing)}); "
                             "resume it with the same arguments or choose another --out")
    new_run = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / RUN_FILE, json.dumps(identity | {"steps": request.steps}, indent=2) + "\n")
    try:
        trained = chosen.train(request)
    except BaseException:
        if new_run and [path.name for path in run_dir.iterdir()] == [RUN_FILE]:
            shutil.rmtree(run_dir)  # failed before training wrote anything (e.g. a fish without an asset)
        raise
    reward = (f"{request.reward or DEFAULT_VARIANT}: {chosen.reward_label}" if chosen.reward_label
              else reward_name(request.task, request.reward))
    training = {"task": request.task, "reward": reward,
                "episodes": f"{TRAINING_POOL} (held out from the benchmark windows)",
                "hydrodynamics": identity["hydrodynamics"], "code": f"video2swimfish {version('video2swimfish')}",
                **trained.details}
    metadata = PolicyMetadata(name=f"{chosen.name} ({request.fish_id})", authors=("video2swimfish",),
                              method=chosen.name, licence="MIT", training_steps=trained.steps,
                              seeds=(request.seed,), training=training)
    request.out.parent.mkdir(parents=True, exist_ok=True)
    return save(request.out, {request.fish_id: trained.network}, tasks=(request.task,),
                action_space=chosen.action_space, metadata=metadata,
                observation_specs={request.fish_id: trained.observation_spec})



MERGE_MUST_MATCH = ("task", "reward", "episodes", "hydrodynamics")
"""Training facts every fish of a merged file shares (else its scores would mix settings)."""


def merged_training(trainings: list[dict[str, str]], fish: list[str]) -> dict[str, str]:
    """One ``training`` map of per-fish maps: a fact every fish shares once; one that differs per fish as
    ``"<key> <fish>"`` entries while the map stays within the policy format's limit, else one entry saying it
    varies (each fish's own file keeps it)."""
    keys = list(dict.fromkeys(key for training in trainings for key in training))
    shared = {key: trainings[0][key] for key in keys
              if key in trainings[0] and all(training.get(key) == trainings[0][key] for training in trainings)}
    varying = [key for key in keys if key not in shared]
    per_fish = {f"{key} {name}"[:MAX_TEXT_CHARS]: training[key] for key in varying
                for name, training in zip(fish, trainings) if key in training}
    if len(shared) + len(per_fish) <= MAX_TRAINING_ENTRIES:
        return shared | per_fish
    return shared | {key: f"varies by fish ({sum(key in t for t in trainings)} of {len(trainings)} fish; "
                          "see each fish's own policy file)" for key in varying}


def merge_policies(paths: list[Path], out: Path, name: str) -> Path:
    """One policy file ``out`` with every network of the one-fish files ``paths`` (all of one method, task and
    action space), keyed by fish id: what ``v2sf-eval submit`` scores on the whole benchmark. Metadata entries
    the fish share are kept; the others say they vary."""
    policies = [load(path) for path in paths]
    if not policies:
        raise ValueError("no policy files to merge")
    first = policies[0]
    for policy in policies[1:]:
        if (policy.tasks, policy.action_space, policy.metadata.method) != (first.tasks, first.action_space,
                                                                           first.metadata.method):
            raise PolicyError(f"{policy.path} is {policy.metadata.method} on {', '.join(policy.tasks)} with "
                              f"{policy.action_space} actions; {first.path} is {first.metadata.method} on "
                              f"{', '.join(first.tasks)} with {first.action_space}: only one method merges")
    networks = {fish: actor for policy in policies for fish, actor in policy.actors.items()}
    if len(networks) != sum(len(policy.actors) for policy in policies):
        raise PolicyError("two of the files have a network for the same fish")
    for key in MERGE_MUST_MATCH:
        values = {policy.metadata.training.get(key) for policy in policies}
        if len(values) > 1:
            raise PolicyError(f"the files were trained with different {key} ({', '.join(sorted(map(str, values)))}): "
                              "only runs of one setting merge into one submission")
    training = merged_training([policy.metadata.training for policy in policies],
                               [", ".join(policy.actors) for policy in policies])
    metadata = PolicyMetadata(name=name, authors=first.metadata.authors, method=first.metadata.method,
                              licence=first.metadata.licence,
                              training_steps=sum(p.metadata.training_steps for p in policies),
                              seeds=tuple(sorted({seed for p in policies for seed in p.metadata.seeds})),
                              training=training)
    return save(out, {fish: actor.network for fish, actor in networks.items()}, tasks=first.tasks,
                action_space=first.action_space, metadata=metadata,
                observation_specs={fish: actor.observation_spec for fish, actor in networks.items()})
