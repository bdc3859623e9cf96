"""The imitation baselines end to end: train ``blm_il`` and ``bco`` on every benchmark fish of a task, write one
policy file per method (one network per fish), and score each with ``v2sf-eval submit``.

    python benchmarks/train_imitation.py --source data/dataset [--task free_swimming] [--methods blm_il bco]
        [--out baselines] [--work .v2sf_home/train_imitation] [--seed 0] [--hydrodynamics panel]

Resumable: a fish whose per-fish file is in ``--work`` is not trained again, and a fish killed mid-way
continues from its checkpoint there; the method's policy file is rebuilt from the per-fish files and
submitted again each time (``--retrain`` starts the fish over). Writes, per method, into ``--out/<method>/``:

- ``<method>.safetensors``: the policy file (``PolicyMetadata(method=...)``, every fish's network and
  observation spec);
- ``training.json``: per fish the wall time, epochs, best validation loss, samples, notes, and the
  training starts' source;
- ``result.json``: the ``v2sf-eval submit`` result (deterministic actions, default physics, seed 0);

and prints Frechet and swim-speed error beside the paper's Table 2 values.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import torch

from loaders import list_fish
from v2sf_data.contracts import FREE_SWIMMING, TASKS
from v2sf_data.files import write_text_atomic
from v2sf_eval.policy import PolicyMetadata, load, save
from v2sf_eval.training.imitation import BLM_IL, ClonedPolicy, train_blm_il
from v2sf_eval.training.inverse_dynamics import BCO, train_bco
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, HYDRODYNAMICS

TRAINERS = {BLM_IL: train_blm_il, BCO: train_bco}
PAPER_TABLE_2 = {BLM_IL: {"frechet_dist_bl": 2.08, "swim_speed_error": 0.11},
                 BCO: {"frechet_dist_bl": 2.79, "swim_speed_error": 0.39}}
"""The paper's Task 2 rows (``paper_tables.json``)."""
ACTION_SPACES = {BLM_IL: "blm", BCO: "joint"}


def summary_of(cloned: ClonedPolicy, wall_s: float) -> dict[str, object]:
    stages = sorted({row["stage"] for row in cloned.log})
    return {"fish_id": cloned.fish_id, "wall_time_s": round(wall_s, 2), "notes": cloned.notes,
            "interaction_steps": cloned.interaction_steps, "replay_steps": cloned.replay_steps,
            "stages": {stage: {"epochs": max(r["epoch"] for r in cloned.log if r["stage"] == stage),
                               "best_validation_mse": min(r["validation_loss"] for r in cloned.log if r["stage"] == stage),
                               "train_samples": next(r["samples"] for r in cloned.log if r["stage"] == stage)}
                       for stage in stages}}


def train_fish(method: str, task: str, fish_id: str, source: str, hydrodynamics: str, work: Path, seed: int,
               progress: bool) -> dict:
    """Train one fish (or read what an earlier run left): its per-fish policy file and summary in ``work``."""
    policy_file, summary_file = work / f"{fish_id}.safetensors", work / f"{fish_id}.json"
    if policy_file.is_file() and summary_file.is_file():
        return json.loads(summary_file.read_text())
    started = time.perf_counter()
    cloned = TRAINERS[method](fish_id, task, source=source, hydrodynamics=hydrodynamics, seed=seed, progress=progress,
                              checkpoint=work / f"{fish_id}.checkpoint.safetensors")
    wall = time.perf_counter() - started
    save(policy_file, {fish_id: cloned.policy_network()}, tasks=[task], action_space=cloned.action_space,
         metadata=PolicyMetadata(name=f"{method} ({fish_id})", method=method, seeds=(seed,),
                                 training_steps=cloned.interaction_steps + cloned.replay_steps),
         observation_specs={fish_id: cloned.observation_spec})
    summary = summary_of(cloned, wall)
    write_text_atomic(summary_file, json.dumps(summary, indent=2) + "\n")  # last: marks the fish done
    (work / f"{fish_id}.checkpoint.safetensors").unlink(missing_ok=True)
    return summary


def combined_policy(method: str, task: str, fish: list[str], work: Path, out: Path, seed: int, steps: int) -> Path:
    """One policy file of every fish's network, from the per-fish files."""
    networks, specs = {}, {}
    for fish_id in fish:
        policy = load(work / f"{fish_id}.safetensors")
        networks[fish_id], specs[fish_id] = policy.actors[fish_id].network, policy.spec_for(fish_id)
    return save(out / f"{method}.safetensors", networks, tasks=[task], action_space=ACTION_SPACES[method],
                metadata=PolicyMetadata(name=f"{method} (video2swimfish reproduction)", authors=("video2swimfish",),
                                        method=method, licence="MIT", training_steps=steps, seeds=(seed,)),
                observation_specs=specs)


def submit(policy_file: Path, task: str, source: str, hydrodynamics: str, results: Path, fish: list[str] | None) -> Path:
    """``v2sf-eval submit`` the file (on ``fish`` only, when given); the path of its result JSON."""
    command = [sys.executable, "-m", "v2sf_eval.cli", "submit", str(policy_file), "--task", task, "--source", source,
               "--hydrodynamics", hydrodynamics, "--results", str(results), "--quiet",
               *(["--fish", *fish] if fish else [])]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    print(output)
    return Path(next(line for line in output.splitlines() if line.startswith("result: ")).removeprefix("result: "))


def aggregate(result: dict, task: str, name: str) -> str:
    """The result's value of metric ``name`` over fish (mean of fish means) with its 95% interval."""
    value = result["aggregates"][task]["overall"][name]
    return f"{value['mean']:.2f} [{value['ci_low']:.2f}, {value['ci_high']:.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", required=True, help="dataset folder or hub id")
    parser.add_argument("--task", default=FREE_SWIMMING, choices=TASKS)
    parser.add_argument("--methods", nargs="+", default=list(TRAINERS), choices=list(TRAINERS))
    parser.add_argument("--out", type=Path, default=Path("baselines"))
    parser.add_argument("--work", type=Path, default=Path(".v2sf_home/train_imitation"))
    parser.add_argument("--fish", nargs="+", help="only these benchmark fish (default: all of the task)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hydrodynamics", default=DEFAULT_HYDRODYNAMICS, choices=sorted(HYDRODYNAMICS),
                        help="fluid model to train and evaluate with (default: the default one); other than the "
                             "default, the files go to OUT/<method>/<hydrodynamics>/")
    parser.add_argument("--retrain", action="store_true", help="forget the per-fish files of earlier runs")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    fish = args.fish or [record.fish_id for record in list_fish(source=args.source, task=args.task)]
    for method in args.methods:
        physics = [] if args.hydrodynamics == DEFAULT_HYDRODYNAMICS else [args.hydrodynamics]
        work, out = args.work.joinpath(args.task, method, *physics), args.out.joinpath(method, *physics)
        if args.retrain:
            shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True, exist_ok=True)
        out.mkdir(parents=True, exist_ok=True)
        summaries = []
        for fish_id in fish:
            summary = train_fish(method, args.task, fish_id, args.source, args.hydrodynamics, work, args.seed,
                                 not args.quiet)
            summaries.append(summary)
            print(f"{method} {fish_id}: {summary['wall_time_s']:.1f} s, {summary['stages']}, notes {summary['notes']}")
        steps = sum(s["interaction_steps"] + s["replay_steps"] for s in summaries)
        policy_file = combined_policy(method, args.task, fish, work, out, args.seed, steps)
        write_text_atomic(out / "training.json", json.dumps({
            "method": method, "task": args.task, "source": args.source, "seed": args.seed,
            "hydrodynamics": args.hydrodynamics,
            "episodes": "training", "fish": summaries}, indent=2) + "\n")
        result_path = submit(policy_file, args.task, args.source, args.hydrodynamics, args.work / "results", args.fish)
        shutil.copyfile(result_path, out / "result.json")
        result = json.loads(result_path.read_text())
        ours = {name: aggregate(result, args.task, name) for name in PAPER_TABLE_2[method]}
        print(f"{method}: " + ", ".join(f"{name} {value} (paper {PAPER_TABLE_2[method][name]:.2f})"
                                        for name, value in ours.items())
              + f"; training {sum(s['wall_time_s'] for s in summaries) / len(summaries):.0f} s per fish")


if __name__ == "__main__":
    main()
