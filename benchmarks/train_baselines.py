"""Train, submit and tabulate the benchmark's baselines on a dataset's benchmark fish (docs/baselines.md).

    python benchmarks/train_baselines.py [--source DATASET] [--out baselines] [--methods blm_rl blm_il]
        [--steps 200000] [--fish catfish_001 ...] [--reward published] [--no-submit]
        [--executor local|ray [--address ADDRESS]] [--workers N]

For every method (default: all), on the task the paper reports it on, and every benchmark
fish of that task: ``v2sf-eval train``'s job (``v2sf_eval.training.fan_out.train_fish``:
skipped when the fish's policy file is there, resumed from its checkpoint when its run
folder is), every (fish, method) run one job on ``--executor`` (default: one after another
in this process; ``ray``: on a cluster, docs/scaling.md), then one policy file per
method with a network per fish, scored with ``v2sf-eval submit``'s code (deterministic
actions, the default physics). Killed at any point, the same command continues where it
stopped. Writes, per method (``<out>/<method>[-<reward>][-<hydrodynamics>]/``):

- ``fish/<fish>.safetensors`` and ``fish/<fish>.run/`` (``run.json``, ``log.csv``, the
  imitation stages' ``clone_log.csv``; checkpoints are not kept in git);
- ``policy.safetensors``: every fish's network, the file that was submitted;
- ``training.json``: per fish the wall time of its run (the session that finished it), its PPO's
  control steps and steps per second, its clone's epochs;

the results into ``<out>/results/``, and the leaderboard of them into ``<out>/site/``
(``v2sf-leaderboard build``; not committed). It ends by printing each task's table beside
the paper's and, for Task 1, how completion correlates with each fidelity error.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from dataclasses import replace
from pathlib import Path

from scipy.stats import spearmanr

from leaderboard.reference import paper_tables
from leaderboard.site import build as build_leaderboard
from loaders import list_fish
from v2sf_data.executors import Executor, add_executor_arguments, executor_from_arguments
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.files import write_text_atomic
from v2sf_eval.metrics.names import (COMPLETION_RATE, DOMINANT_FREQ_ERROR_HZ, FRECHET_DIST_BL, SWIM_SPEED_ERROR,
                                     WASSERSTEIN_CURVATURE)
from v2sf_eval.policy import file_sha256
from v2sf_eval.results.store import list_results, read_result
from v2sf_eval.runner import EvaluationRequest, evaluate
from v2sf_eval.training.fan_out import train_runs
from v2sf_eval.training.methods import METHODS, TrainingRequest, merge_policies
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, HYDRODYNAMICS, hydrodynamics_label

RESULTS = "results"
SITE = "site"
PPO_LOG = "log.csv"
CLONE_LOG = "clone_log.csv"
SUMMARY = "training.json"
FIDELITY = (FRECHET_DIST_BL, WASSERSTEIN_CURVATURE, DOMINANT_FREQ_ERROR_HZ, SWIM_SPEED_ERROR)


def method_dir(out: Path, method: str, reward: str | None, hydrodynamics: str) -> Path:
    """``<out>/<method>[-<reward>][-<hydrodynamics>]``: the reward and fluid model when not the defaults."""
    parts = [method, *([reward] if reward else []),
             *([hydrodynamics] if hydrodynamics != DEFAULT_HYDRODYNAMICS else [])]
    return out / "-".join(parts)


def run_summary(request: TrainingRequest) -> dict[str, object]:
    """What the run's logs say: its PPO's control steps, seconds and steps/s, its clone's epochs per stage."""
    summary: dict[str, object] = {}
    ppo_log, clone_log = request.run_dir / PPO_LOG, request.run_dir / CLONE_LOG
    if clone_log.is_file():
        stages: dict[str, list[dict[str, str]]] = {}
        for row in _rows(clone_log):
            stages.setdefault(row["stage"], []).append(row)
        summary["stages"] = {stage: {"epochs": int(rows[-1]["epoch"]),
                                     "best_validation_mse": min(float(row["validation_loss"]) for row in rows)}
                             for stage, rows in stages.items()}
    rows = _rows(ppo_log) if ppo_log.is_file() else []
    if rows:
        steps, seconds = int(rows[-1]["steps"]), float(rows[-1]["seconds"])
        summary |= {"ppo_steps": steps, "ppo_seconds": seconds, "ppo_steps_per_s": round(steps / seconds, 1)}
    return summary


def _rows(log: Path) -> list[dict[str, str]]:
    with log.open(newline="") as stream:
        return list(csv.DictReader(stream))


def train_methods(methods: list[str], args: argparse.Namespace,
                  executor: Executor) -> dict[str, tuple[list[Path], list[dict[str, object]]]]:
    """Per method: every fish's policy file (trained, resumed or already there) and its run's summary. Every
    (fish, method) run of the sweep is one ``train_fish`` job, all of them mapped at once on ``executor``."""
    plan: dict[str, list[TrainingRequest]] = {}
    for method in methods:
        folder = method_dir(args.out, method, args.reward, args.hydrodynamics)
        task = METHODS[method].paper_task
        plan[method] = [TrainingRequest(method, task, fish_id, folder / "fish" / f"{fish_id}.safetensors",
                                        source=args.source, steps=args.steps, seed=args.seed, reward=args.reward,
                                        hydrodynamics=args.hydrodynamics)
                        for fish_id in args.fish or [record.fish_id for record in list_fish(source=args.source, task=task)]]
    requests = [request for method_requests in plan.values() for request in method_requests]
    in_process = isinstance(executor, LocalExecutor) and executor.processes(len(requests)) == 1
    requests = [replace(request, threads=None if in_process else 1, progress=not args.quiet and in_process)
                for request in requests]  # spread runs: one simulator thread per job's CPU, no bars in the workers
    try:
        runs = iter(train_runs(requests, executor, resume=True, progress=not args.quiet and not in_process))
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    trained = {}
    for method, method_requests in plan.items():
        folder = method_dir(args.out, method, args.reward, args.hydrodynamics)
        summary_file = folder / SUMMARY
        earlier = {entry["fish_id"]: entry for entry in json.loads(summary_file.read_text())["fish"]} \
            if summary_file.is_file() else {}
        paths, summaries = [], []
        for request in method_requests:
            run = next(runs)
            wall = run.wall_seconds if run.trained else earlier.get(run.fish_id, {}).get("wall_seconds")
            summaries.append({"fish_id": run.fish_id, "wall_seconds": wall} | run_summary(request))
            print(f"{method} {run.fish_id}: {wall} s", flush=True)
            paths.append(run.out)
        write_text_atomic(summary_file, json.dumps({
            "method": method, "task": METHODS[method].paper_task, "reward": args.reward, "seed": args.seed,
            "steps": args.steps, "hydrodynamics": hydrodynamics_label(args.hydrodynamics), "source": args.source,
            "fish": summaries}, indent=2) + "\n")
        trained[method] = paths, summaries
    return trained


def submitted(store: Path, sha256: str) -> Path | None:
    """The result in ``store`` of the policy file with ``sha256``, if there is one."""
    for path in list_results(store) if store.is_dir() else []:
        if read_result(path)["policy"]["sha256"] == sha256:
            return path
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    parser.add_argument("--out", type=Path, default=Path("baselines"), help="where policies and results go")
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    parser.add_argument("--fish", nargs="+", metavar="ID", help="only these fish (default: the task's benchmark fish)")
    parser.add_argument("--steps", type=int, help="control steps of PPO per run (default: the method's)")
    parser.add_argument("--reward", help="the task's named reward (default: the published one); its own folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hydrodynamics", default=DEFAULT_HYDRODYNAMICS, choices=sorted(HYDRODYNAMICS))
    parser.add_argument("--no-submit", action="store_true", help="train only")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--workers", type=int, help="runs at a time (default: local: 1, its simulator on every core; "
                        "ray: every CPU of the cluster, one simulator thread per run)")
    add_executor_arguments(parser)
    args = parser.parse_args()
    with executor_from_arguments(args, local_workers=1) as executor:
        sweep(args, executor)


def sweep(args: argparse.Namespace, executor: Executor) -> None:
    """Train (on ``executor``), submit and tabulate what ``args`` ask for."""
    store = args.out / RESULTS
    rows: dict[str, list[tuple[str, str, dict]]] = {}
    """Per task: (method folder, method, the result's aggregates of that task)."""
    trained = train_methods(args.methods, args, executor)
    for method, (paths, summaries) in trained.items():
        task = METHODS[method].paper_task
        folder = method_dir(args.out, method, args.reward, args.hydrodynamics)
        walls = [entry["wall_seconds"] for entry in summaries if entry["wall_seconds"] is not None]
        if walls:
            print(f"{method}: {len(walls)} runs timed, median {statistics.median(walls):.0f} s per run", flush=True)
        if args.no_submit:
            continue
        combined = merge_policies(paths, folder / "policy.safetensors", name=folder.name)
        result = submitted(store, file_sha256(combined))
        if result is None:
            _, result = evaluate(combined, EvaluationRequest(tasks=(task,), hydrodynamics=args.hydrodynamics),
                                 source=args.source, results_dir=store, progress=not args.quiet, executor=executor)
        rows.setdefault(task, []).append((folder.name, method, read_result(result)["aggregates"][task]))
        print(f"{method}: result {result}", flush=True)
    if not args.no_submit:
        _, written = build_leaderboard(store, args.out / SITE)
        print(f"leaderboard: {args.out / SITE / 'index.html'} ({len(written)} files)")
    paper = paper_tables()
    for task, results in rows.items():
        print("\n" + markdown_table(task, results, paper))
        if len(results) > 2 and COMPLETION_RATE in results[0][2]["overall"]:
            print("\n" + success_against_fidelity([aggregates for _, _, aggregates in results]))


def success_against_fidelity(results: list[dict]) -> str:
    """Spearman's rank correlation of completion with each fidelity metric, across the methods (one point per
    method) and across fish x methods (one point per fish and method): positive where the methods that complete
    more are also less fish-like (the fidelity metrics are errors)."""
    lines = ["| fidelity metric (error) | across methods: rho | across fish x methods: rho (n) |", "|---|---:|---:|"]
    for metric in FIDELITY:
        by_method = [(r["overall"][COMPLETION_RATE]["mean"], r["overall"][metric]["mean"]) for r in results]
        by_fish = [(fish[COMPLETION_RATE]["mean"], fish[metric]["mean"]) for r in results
                   for fish in r["per_fish"].values() if fish[metric]["mean"] is not None]
        rho_methods = spearmanr(*zip(*by_method)).statistic
        rho_fish = spearmanr(*zip(*by_fish)).statistic
        lines.append(f"| {metric} | {rho_methods:+.2f} | {rho_fish:+.2f} ({len(by_fish)}) |")
    return "\n".join(lines)


def markdown_table(task: str, results: list[tuple[str, str, dict]], paper: dict) -> str:
    """The paper's layout for ``task``: our rows (mean [95% interval]) of ``(name, method, aggregates)``, each
    method's paper row after its first."""
    reference = next(table for key, table in paper.items() if key.endswith(task))
    columns = reference["columns"]
    lines = ["| method | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    shown = set()
    for name, method, aggregates in results:
        metrics = aggregates["overall"]
        cells = [f"{metrics[c]['mean']:.2f} [{metrics[c]['ci_low']:.2f}, {metrics[c]['ci_high']:.2f}]"
                 if metrics.get(c, {}).get("mean") is not None else "n/a" for c in columns]
        lines.append(f"| {name} (ours) | " + " | ".join(cells) + " |")
        if method in reference["rows"] and method not in shown:
            shown.add(method)
            lines.append(f"| {method} (paper) | " + " | ".join(f"{v:g}" for v in reference["rows"][method]) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
