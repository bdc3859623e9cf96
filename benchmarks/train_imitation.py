"""The imitation baselines end to end: ``blm_il`` and ``bco`` on every benchmark fish of a task through
``v2sf-eval train``'s code (:func:`v2sf_eval.training.methods.train`), one policy file per method (a network per
fish, :func:`~v2sf_eval.training.methods.merge_policies`), scored with ``v2sf-eval submit``.

    python benchmarks/train_imitation.py --source data/dataset [--task free_swimming] [--methods blm_il bco]
        [--out baselines] [--work .v2sf_home/train_imitation] [--seed 0] [--hydrodynamics panel]

Resumable: a fish whose policy file is in ``--work`` is not trained again, and one killed mid-way resumes from
its run folder's checkpoint (``<work>/<task>/<method>/<fish>.run/``); the method's file is merged and submitted
again each time. Writes into ``--out/<method>/`` (``--out/<method>/<hydrodynamics>/`` for a fluid model other
than the default):

- ``policy.safetensors``: the policy file, its metadata saying how it was trained (episodes, reward,
  hydrodynamics, code, notes such as a species-pooled BLM);
- ``training.json``: per fish the wall time, and per stage (``inverse``, ``clone``) the epochs, the training
  samples and the best validation MSE, from the run's ``clone_log.csv``;
- ``result.json``: the ``v2sf-eval submit`` result (deterministic actions, evaluation seed 0);

and prints Frechet and swim-speed error (mean of fish means, 95% interval) beside the paper's Table 2.
"""

from __future__ import annotations

import argparse
import csv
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
from v2sf_eval.training.imitation import BLM_IL
from v2sf_eval.training.inverse_dynamics import BCO
from v2sf_eval.training.methods import TrainingRequest, merge_policies, train
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, HYDRODYNAMICS

PAPER_TABLE_2 = {BLM_IL: {"frechet_dist_bl": 2.08, "swim_speed_error": 0.11},
                 BCO: {"frechet_dist_bl": 2.79, "swim_speed_error": 0.39}}
"""The paper's Task 2 rows (``paper_tables.json``)."""
CLONE_LOG = "clone_log.csv"


def stages_of(log_file: Path) -> dict[str, dict[str, float]]:
    """Per stage of a clone's log: epochs, training samples, best validation MSE."""
    stages: dict[str, list[dict[str, str]]] = {}
    with log_file.open(newline="") as stream:
        for row in csv.DictReader(stream):
            stages.setdefault(row["stage"], []).append(row)
    return {stage: {"epochs": int(rows[-1]["epoch"]), "train_samples": int(rows[0]["samples"]),
                    "best_validation_mse": min(float(row["validation_loss"]) for row in rows)}
            for stage, rows in stages.items()}


def train_fish(request: TrainingRequest) -> dict[str, object]:
    """Train one fish (or read what an earlier run left): its summary, kept beside its policy file."""
    summary_file = request.out.with_suffix(".json")
    if request.out.is_file() and summary_file.is_file():
        return json.loads(summary_file.read_text())
    started = time.perf_counter()
    train(request, resume=request.run_dir.exists())
    summary = {"fish_id": request.fish_id, "wall_time_s": round(time.perf_counter() - started, 2),
               "stages": stages_of(request.run_dir / CLONE_LOG)}
    write_text_atomic(summary_file, json.dumps(summary, indent=2) + "\n")  # last: marks the fish done
    return summary


def submit(policy_file: Path, task: str, source: str, hydrodynamics: str, results: Path,
           fish: list[str] | None) -> Path:
    """``v2sf-eval submit`` the file (on ``fish`` only, when given); the path of its result JSON."""
    command = [sys.executable, "-m", "v2sf_eval.cli", "submit", str(policy_file), "--task", task, "--source", source,
               "--hydrodynamics", hydrodynamics, "--results", str(results), "--quiet",
               *(["--fish", *fish] if fish else [])]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    print(output)
    return Path(next(line for line in output.splitlines() if line.startswith("result: ")).removeprefix("result: "))


def overall(result: dict, task: str, name: str) -> str:
    """The result's value of metric ``name`` over fish (mean of fish means) with its 95% interval."""
    value = result["aggregates"][task]["overall"][name]
    return f"{value['mean']:.2f} [{value['ci_low']:.2f}, {value['ci_high']:.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", required=True, help="dataset folder or hub id")
    parser.add_argument("--task", default=FREE_SWIMMING, choices=TASKS)
    parser.add_argument("--methods", nargs="+", default=[BLM_IL, BCO], choices=[BLM_IL, BCO])
    parser.add_argument("--out", type=Path, default=Path("baselines"))
    parser.add_argument("--work", type=Path, default=Path(".v2sf_home/train_imitation"))
    parser.add_argument("--fish", nargs="+", help="only these benchmark fish (default: all of the task)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hydrodynamics", default=DEFAULT_HYDRODYNAMICS, choices=sorted(HYDRODYNAMICS),
                        help="fluid model to train and evaluate with (default: the default one)")
    parser.add_argument("--retrain", action="store_true", help="forget the per-fish files of earlier runs")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    fish = args.fish or [record.fish_id for record in list_fish(source=args.source, task=args.task)]
    physics = [] if args.hydrodynamics == DEFAULT_HYDRODYNAMICS else [args.hydrodynamics]
    for method in args.methods:
        work, out = args.work.joinpath(args.task, method, *physics), args.out.joinpath(method, *physics)
        if args.retrain:
            shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True, exist_ok=True)
        out.mkdir(parents=True, exist_ok=True)
        summaries = []
        for fish_id in fish:
            request = TrainingRequest(method, args.task, fish_id, work / f"{fish_id}.safetensors", source=args.source,
                                      hydrodynamics=args.hydrodynamics, seed=args.seed, progress=not args.quiet)
            summaries.append(train_fish(request))
            print(f"{method} {fish_id}: {summaries[-1]['wall_time_s']:.1f} s, {summaries[-1]['stages']}", flush=True)
        policy_file = merge_policies([work / f"{fish_id}.safetensors" for fish_id in fish], out / "policy.safetensors",
                                     name=f"{method} (video2swimfish reproduction)")
        write_text_atomic(out / "training.json", json.dumps({
            "method": method, "task": args.task, "source": args.source, "seed": args.seed,
            "hydrodynamics": args.hydrodynamics, "fish": summaries}, indent=2) + "\n")
        result_path = submit(policy_file, args.task, args.source, args.hydrodynamics, args.work / "results", args.fish)
        shutil.copyfile(result_path, out / "result.json")
        result = json.loads(result_path.read_text())
        print(f"{method}: " + ", ".join(f"{name} {overall(result, args.task, name)} (paper {paper:.2f})"
                                        for name, paper in PAPER_TABLE_2[method].items())
              + f"; training {sum(s['wall_time_s'] for s in summaries) / len(summaries):.0f} s per fish")


if __name__ == "__main__":
    main()
