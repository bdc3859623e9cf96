"""Train, submit and tabulate the benchmark's baselines on a dataset's benchmark fish (docs/baselines.md).

    python benchmarks/train_baselines.py --source data/dataset --out baselines [--methods blm_rl blm_il]
        [--steps 300000] [--fish catfish_001 ...] [--no-submit]

For every method (default: all), on the task the paper reports it on, and every benchmark
fish of that task: ``v2sf-eval train`` (skipped when the fish's policy file is there,
resumed when its run folder is), then one policy file per method with a network per fish
(``<out>/<method>/policy.safetensors``), submitted with ``v2sf-eval submit``
(deterministic, the default physics) into ``<out>/results``. Killed at any point, the
same command continues where it stopped. It ends by printing each method's row beside the
paper's and the training cost per run.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from leaderboard.reference import paper_tables
from loaders import list_fish
from v2sf_eval.policy import file_sha256
from v2sf_eval.results.store import list_results, read_result
from v2sf_eval.runner import EvaluationRequest, evaluate
from v2sf_eval.training.methods import METHODS, TrainingRequest, merge_policies, train
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS


def fish_policy(out: Path, method: str, fish_id: str) -> Path:
    return out / method / "fish" / f"{fish_id}.safetensors"


def train_method(method: str, fish: list[str], args: argparse.Namespace) -> list[Path]:
    """Every fish's policy file of ``method`` (trained, resumed or already there)."""
    task = METHODS[method].paper_task
    paths = []
    for fish_id in fish:
        path = fish_policy(args.out, method, fish_id)
        if not path.is_file():
            request = TrainingRequest(method, task, fish_id, path, source=args.source, steps=args.steps,
                                      seed=args.seed, hydrodynamics=args.hydrodynamics, progress=not args.quiet)
            started = time.perf_counter()
            train(request, resume=request.run_dir.exists())
            print(f"{method} {fish_id}: trained in {time.perf_counter() - started:.0f} s", flush=True)
        paths.append(path)
    return paths


def submitted(store: Path, sha256: str) -> Path | None:
    """The result in ``store`` of the policy file with ``sha256``, if there is one."""
    for path in list_results(store):
        if read_result(path)["policy"]["sha256"] == sha256:
            return path
    return None


def run_costs(out: Path, method: str, fish: list[str]) -> list[dict[str, float]]:
    """Per fish: wall time (s) and control steps per second of its run, from its log."""
    costs = []
    for fish_id in fish:
        log = fish_policy(out, method, fish_id).with_suffix(".run") / "log.csv"
        if not log.is_file():
            continue
        rows = list(csv.DictReader(log.open()))
        if rows:
            seconds, steps = float(rows[-1]["seconds"]), float(rows[-1]["steps"])
            costs.append({"seconds": seconds, "steps_per_s": steps / seconds if seconds else float("nan")})
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="dataset folder (default: the embedded synthetic set)")
    parser.add_argument("--out", type=Path, default=Path("baselines"), help="where policies and results go")
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    parser.add_argument("--fish", nargs="+", metavar="ID", help="only these fish (default: the task's benchmark fish)")
    parser.add_argument("--steps", type=int, help="control steps of PPO per run (default: the method's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hydrodynamics", default=DEFAULT_HYDRODYNAMICS)
    parser.add_argument("--no-submit", action="store_true", help="train only")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args()
    store = args.out / "results"
    paper = paper_tables()
    for method in args.methods:
        task = METHODS[method].paper_task
        fish = args.fish or [record.fish_id for record in list_fish(source=args.source, task=task)]
        paths = train_method(method, fish, args)
        costs = run_costs(args.out, method, fish)
        if costs:
            print(f"{method}: {len(costs)} runs, median {sorted(c['seconds'] for c in costs)[len(costs) // 2]:.0f} s "
                  f"and {sorted(c['steps_per_s'] for c in costs)[len(costs) // 2]:.0f} control steps/s per run")
        if args.no_submit:
            continue
        combined = merge_policies(paths, args.out / method / "policy.safetensors", name=method)
        result = submitted(store, file_sha256(combined))
        if result is None:
            _, result = evaluate(combined, EvaluationRequest(tasks=(task,), hydrodynamics=args.hydrodynamics),
                                 source=args.source, results_dir=store, progress=not args.quiet)
        overall = read_result(result)["aggregates"][task]["overall"]
        print(f"{method} ({task}): " + ", ".join(
            f"{name} {entry['mean']:.3f} [{entry['ci_low']:.3f}, {entry['ci_high']:.3f}]"
            for name, entry in overall.items() if entry["mean"] is not None) + f"  ({result})")
        reference = paper.get(f"task{1 if task == 'trajectory_following' else 2}_{task}", {})
        if method in reference.get("rows", {}):
            print(f"  paper: {dict(zip(reference['columns'], reference['rows'][method]))}")


if __name__ == "__main__":
    main()
