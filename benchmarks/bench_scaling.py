"""Wall time of the build, the evaluation and training on each executor, Ray's cost per job, and the projection
to many cores.

    python benchmarks/bench_scaling.py data/recordings [--species S ...] [--episodes N] [--full-release-fish-s 313]

In one run, for ``local`` 1 worker, ``local`` 2 workers and ``ray`` 2 workers (a local Ray instance
of 2 CPUs): the build of the recordings (its fan-out, the extraction of every fish, timed apart
from the rest: the BLMs, tables and videos in the driver and the asset stage, one job per fish),
checked to give the same files on every executor; then the full evaluation of the CPG baseline on
the dataset (every benchmark fish and episode, or the first ``--episodes``), checked to give the
same result; the asset stage alone (CPU per fish); then training: one PPO update of ``blm_rl`` on
two Task 1 fish as two ``train_fish`` jobs, on a cold and then a warm executor of each kind,
checked to give the same files, with the driver's wall against the jobs' own (the overhead per
job), and a 3-update run for the cost of an update apart from a run's set-up. Then Ray's own
cost: no-op jobs on warm workers (per job) and a cold start (``ray.init`` to the first job's
return on every worker). Last, the projected full-release build, evaluation and baseline sweep
on 16, 64 and 256 cores from the measured per-job costs (docs/scaling.md).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from loaders import list_fish
from v2sf_data.behavior.extract import extract_recordings
from v2sf_data.build import build_dataset
from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_data.executors import make_executor
from v2sf_data.recording import RecordingInfo
from v2sf_data.schema import BUILD_DIR
from v2sf_eval.baselines import save_cpg_baseline
from v2sf_eval.results.store import content_digest
from v2sf_eval.runner import EvaluationRequest, evaluate
from v2sf_eval.training.fan_out import FishRun, train_runs
from v2sf_eval.training.methods import METHODS, TrainingRequest, merge_policies
from v2sf_eval.training.ppo import PAPER_PPO
from v2sf_sim.assets.pipeline import ASSETS_STAGE

CONFIGS = (("local", 1), ("local", 2), ("ray", 2))
RELEASE_FISH = 120
RELEASE_BENCHMARK_JOBS = 18
"""Evaluation jobs of the full benchmark: 2 Task 1 fish and 1 Task 2 fish per species, 6 species."""
CORES = (16, 64, 256)
SWEEP_METHODS = len(METHODS)
"""The baselines' training methods: a sweep trains and evaluates one policy per method."""
RELEASE_TASK_FISH = {TRAJECTORY_FOLLOWING: 12, FREE_SWIMMING: 6}
"""The full release's benchmark fish per task (2 Task 1 and 1 Task 2 per species): a sweep's runs per method."""
SWEEP_STEPS = 200_000
"""Control steps of PPO per run in the baselines' sweep (docs/baselines.md)."""
TRAINED_METHOD = "blm_rl"
SWEEP_MEDIAN_S = {"joint_rl": 55, "joint_rl_amp": 62, "cpg_rl": 55, "blm_rl": 50, "blm_rl_20": 50, "bco_rl": 63,
                  "bco": 16, "blm_il": 3}
"""docs/baselines.md, the sweep on the mini set (2 cores): median wall seconds of one 200,000-step run per method;
used only as each method's cost relative to ``blm_rl``, whose cost per core this script measures."""


def _files(root: Path) -> dict[str, str]:
    return {path.relative_to(root).as_posix(): hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(root.rglob("*")) if path.is_file()}


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (pool workers are counted once the pool is shut down)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _recordings(root: Path, species: list[str] | None) -> list[Path]:
    found = sorted(path.parent for path in root.glob("*/*/recording.json") if ".partial" not in str(path))
    return [path for path in found if species is None or path.parent.name in species]


def _ray_cost(jobs: int = 200) -> tuple[float, float]:
    """(cold start s: ``ray.init`` to a job back from each of 2 workers, ms per no-op job on warm workers)."""
    start = time.perf_counter()
    with make_executor("ray", 2) as executor:
        list(executor.map(time.sleep, [(0.5,), (0.5,)]))  # both workers up
        cold = time.perf_counter() - start - 0.5
        start = time.perf_counter()
        list(executor.map(int, [()] * jobs))
        per_job = (time.perf_counter() - start) / jobs
    return cold, per_job * 1000


def _untimed(folder: Path) -> dict[str, object]:
    """A training run's files without what times it: policy files and run.json by hash, logs without their
    seconds and steps/s columns (checkpoints record seconds too: left out, their state is in the policy)."""
    files: dict[str, object] = {}
    for path in sorted(folder.rglob("*")):
        name = path.relative_to(folder).as_posix()
        if path.name == "log.csv":
            lines = [line.split(",") for line in path.read_text().splitlines()]
            keep = [i for i, column in enumerate(lines[0]) if column not in ("seconds", "steps_per_s")]
            files[name] = [[line[i] for i in keep] for line in lines]
        elif path.is_file() and path.name != "checkpoint.safetensors":
            files[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return files


def _train(executor, dataset: Path, fish: list[str], folder: Path, steps: int) -> tuple[float, list[FishRun]]:
    """(driver's wall s, the runs) of ``TRAINED_METHOD`` on ``fish`` for ``steps`` control steps, fresh in ``folder``."""
    requests = [TrainingRequest(TRAINED_METHOD, TRAJECTORY_FOLLOWING, fish_id, folder / f"{fish_id}.safetensors",
                                source=dataset, steps=steps, threads=1, progress=False) for fish_id in fish]
    start = time.perf_counter()
    runs = train_runs(requests, executor, resume=False, progress=False)
    return time.perf_counter() - start, runs


def _makespan(jobs: list[float], cores: int) -> float:
    """Seconds for ``jobs`` (seconds each, one core) on ``cores``, longest first onto the least loaded core."""
    loads = [0.0] * min(cores, max(len(jobs), 1))
    for job in sorted(jobs, reverse=True):
        loads[loads.index(min(loads))] += job
    return max(loads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", type=Path, help="a recordings root (v2sf-data synth --mini)")
    parser.add_argument("--species", nargs="+", help="only these species (default: all)")
    parser.add_argument("--episodes", type=int, help="first N episodes of each fish (default: all)")
    parser.add_argument("--full-release-fish-s", type=float, default=313.0,
                        help="one core's extraction of one full-release fish, s (docs/dataset.md: 313 s per 150 s pair)")
    args = parser.parse_args()
    recordings = _recordings(args.recordings, args.species)
    if not recordings:
        parser.error(f"{args.recordings}: no recordings")
    fish_ids = {recording: RecordingInfo.load(recording).fish_id for recording in recordings}
    work = Path(tempfile.mkdtemp(prefix="bench-scaling-"))
    try:
        builds, evaluations, datasets = {}, {}, []
        policy = save_cpg_baseline(work / "cpg.safetensors")
        for name, workers in CONFIGS:
            key = f"{name} {workers}"
            out = work / f"dataset-{name}-{workers}"
            (out / BUILD_DIR).mkdir(parents=True)
            datasets.append(out)
            with make_executor(name, workers) as executor:
                start, cpu_start = time.perf_counter(), _cpu_s()
                failures = extract_recordings({recording: out / BUILD_DIR / fish_ids[recording] for recording in recordings},
                                              progress=False, executor=executor)
                extracted, cpu_extracted = time.perf_counter(), _cpu_s()
                build_dataset(recordings, out, progress=False, executor=executor)  # extraction cached: the driver's part
                built, cpu_built = time.perf_counter(), _cpu_s()
                # every evaluation reads the first build's folder: a result records its dataset's path
                result, _ = evaluate(policy, EvaluationRequest(episodes=args.episodes), source=datasets[0],
                                     results_dir=work / f"results-{name}-{workers}", progress=False, executor=executor)
                evaluated, cpu_evaluated = time.perf_counter(), _cpu_s()
            assert not failures, failures
            builds[key] = (extracted - start, built - extracted, _files(out), cpu_extracted - cpu_start, cpu_built - cpu_extracted)
            evaluations[key] = (evaluated - built, len(result["episodes"]), content_digest(result),
                                len({(e["task"], e["fish_id"]) for e in result["episodes"]}), cpu_evaluated - cpu_built)
            print(f"{key}: extraction {builds[key][0]:.1f} s, rest of the build {builds[key][1]:.1f} s, "
                  f"evaluation {evaluations[key][0]:.1f} s (load average {os.getloadavg()[0]:.1f})", flush=True)
        # the asset stage alone, one fish after another in this process, on fresh folders (CPU per fish)
        cpu_start = _cpu_s()
        for recording in recordings:
            info = RecordingInfo.load(recording)
            ASSETS_STAGE.row(datasets[0] / BUILD_DIR / info.fish_id, work / "assets-alone", info.species, info.fish_id)
        asset_fish_s = (_cpu_s() - cpu_start) / len(recordings)
        # training: one PPO update per fish, 2 fish, on each executor, twice (a cold and a warm executor)
        train_fish = [record.fish_id for record in list_fish(source=datasets[0], task=TRAJECTORY_FOLLOWING)][:2]
        trainings = {}
        for name, workers in CONFIGS:
            with make_executor(name, workers) as executor:
                for round_ in ("cold", "warm"):
                    wall, runs = _train(executor, datasets[0], train_fish, work / f"train-{name}-{workers}-{round_}", 1)
                    trainings[(name, workers, round_)] = (wall, runs, _untimed(work / f"train-{name}-{workers}-{round_}"))
                    print(f"train {name} {workers} {round_}: {wall:.1f} s, jobs {[run.wall_seconds for run in runs]} s "
                          f"(load average {os.getloadavg()[0]:.1f})", flush=True)
            if (name, workers) == ("local", 1):  # in this process, warm: an update's cost apart from the set-up
                _, long_runs = _train(executor, datasets[0], train_fish[:1], work / "train-3-updates",
                                      3 * PAPER_PPO.n_envs * PAPER_PPO.horizon)
        start = time.perf_counter()
        merge_policies([run.out for run in trainings[("local", 1, "cold")][1]], work / "merged.safetensors", "bench")
        merge_s = time.perf_counter() - start
        cold, per_job_ms = _ray_cost()
    finally:
        shutil.rmtree(work, ignore_errors=True)

    first = next(iter(builds))
    same_build = all(build[2] == builds[first][2] for build in builds.values())
    same_result = len({evaluation[2] for evaluation in evaluations.values()}) == 1
    n, jobs = len(recordings), evaluations[first][3]
    print(f"\n{n} fish ({', '.join(sorted({r.parent.name for r in recordings}))}); evaluation: "
          f"{evaluations[first][1]} episodes in {jobs} jobs (fish x task)")
    print("\n| executor | workers | extraction (s) | rest of the build (s) | build (s) | evaluation (s) |\n|---|---|---|---|---|---|")
    for name, workers in CONFIGS:
        extract_s, rest_s, *_ = builds[f"{name} {workers}"]
        print(f"| {name} | {workers} | {extract_s:.1f} | {rest_s:.1f} | {extract_s + rest_s:.1f} | "
              f"{evaluations[f'{name} {workers}'][0]:.1f} |")
    local1, local2, ray2 = (f"{name} {workers}" for name, workers in CONFIGS)
    print(f"\nthe same files from every build: {'yes' if same_build else 'NO'}; the same result from every "
          f"evaluation (timing aside): {'yes' if same_result else 'NO'}")
    print(f"extraction speed-up, local 1 -> local 2: {builds[local1][0] / builds[local2][0]:.2f}x, "
          f"local 2 / ray 2: {builds[ray2][0] / builds[local2][0]:.2f}x; evaluation local 1 -> 2: "
          f"{evaluations[local1][0] / evaluations[local2][0]:.2f}x, ray 2 / local 2: "
          f"{evaluations[ray2][0] / evaluations[local2][0]:.2f}x")
    print(f"Ray: cold start {cold:.1f} s (ray.init to a job back from both workers), {per_job_ms:.1f} ms per no-op job "
          "on warm workers")

    # per-job costs in CPU seconds of the one-process run (robust to other work on the machine)
    serial_per_fish = builds[local1][4] / n  # BLMs, tables, videos, assets: one fish after another (local 1)
    eval_job_s = evaluations[local1][4] / jobs
    extract_fish_s = args.full_release_fish_s
    driver_fish_s = max(serial_per_fish - asset_fish_s, 0.0)  # what the driver does alone: BLMs, tables, videos
    print(f"\nCPU per fish (local 1): extraction {builds[local1][3] / n:.1f} s of this set, the rest of the build "
          f"{serial_per_fish:.1f} s, of which the asset stage {asset_fish_s:.1f} s (a fan-out on Ray) and the driver's "
          f"serial part {driver_fish_s:.2f} s; evaluation {eval_job_s:.1f} s per job ({evaluations[first][1] // jobs} episodes); "
          f"full-release extraction {extract_fish_s:.0f} s per fish (given)")
    print("\n| cores | full-release build (h) | of which serial (h) | one full evaluation (min) |\n|---|---|---|---|")
    for cores in CORES:
        fan_out = math.ceil(RELEASE_FISH / cores) * (extract_fish_s + asset_fish_s)  # a fish's two jobs
        serial = RELEASE_FISH * driver_fish_s
        evaluation = math.ceil(RELEASE_BENCHMARK_JOBS / cores) * eval_job_s
        print(f"| {cores} | {(fan_out + serial) / 3600:.2f} | {serial / 3600:.2f} | {evaluation / 60:.1f} |")
    print(f"(jobs of the mean measured length; with {RELEASE_BENCHMARK_JOBS} or more cores an evaluation takes its "
          "longest job.)")

    reference = trainings[("local", 1, "cold")][2]
    same_training = all(files == reference for *_, files in trainings.values())
    print(f"\ntraining: {TRAINED_METHOD}, 1 PPO update ({PAPER_PPO.n_envs * PAPER_PPO.horizon} control steps) on each "
          f"of {', '.join(train_fish)}, one simulator thread per job; the same files on every executor (timing "
          f"aside): {'yes' if same_training else 'NO'}")
    print("\n| executor | workers | round | driver's wall (s) | the jobs' own wall (s) | overhead per job (s) |"
          "\n|---|---|---|---|---|---|")
    for (name, workers, round_), (wall, runs, _) in trainings.items():
        walls = [run.wall_seconds for run in runs]
        busy = sum(walls) if workers == 1 else max(walls)
        overhead = (wall - busy) / (len(runs) if workers == 1 else 1)
        print(f"| {name} | {workers} | {round_} | {wall:.1f} | {', '.join(f'{w:.1f}' for w in walls)} | {overhead:.2f} |")
    one = trainings[("local", 1, "warm")][1][0]  # the same fish in the same warm process as the 3-update run
    update_cpu = (long_runs[0].cpu_seconds - one.cpu_seconds) / 2
    setup_cpu = one.cpu_seconds - update_cpu
    updates = math.ceil(SWEEP_STEPS / (PAPER_PPO.n_envs * PAPER_PPO.horizon))
    run_cpu = setup_cpu + updates * update_cpu
    print(f"\nCPU of one {TRAINED_METHOD} run on one core: set-up {setup_cpu:.1f} s, {update_cpu:.1f} s per update of "
          f"{PAPER_PPO.n_envs * PAPER_PPO.horizon} steps ({PAPER_PPO.n_envs * PAPER_PPO.horizon / update_cpu:.0f} "
          f"steps/s); a {SWEEP_STEPS:,}-step run ({updates} updates): {run_cpu:.0f} s; merging 2 fish' files "
          f"{merge_s * 1000:.0f} ms")
    per_method = {method: run_cpu * SWEEP_MEDIAN_S[method] / SWEEP_MEDIAN_S[TRAINED_METHOD] for method in METHODS}
    print("per method (scaled by docs/baselines.md's sweep medians): " + ", ".join(
        f"{method} {seconds:.0f} s" for method, seconds in per_method.items()))
    runs_of = {method: RELEASE_TASK_FISH[METHODS[method].paper_task] for method in METHODS}
    sweep_jobs = [per_method[method] for method in METHODS for _ in range(runs_of[method])]
    every_fish_jobs = [per_method[method] for method in METHODS for _ in range(RELEASE_FISH)]
    evaluation_jobs = [eval_job_s] * sum(runs_of.values())  # each method's submission: one job per benchmark fish
    print(f"\nthe full release's sweep: {len(sweep_jobs)} runs ({SWEEP_STEPS:,} steps of PPO), "
          f"{sum(sweep_jobs) / 3600:.1f} CPU hours; then {SWEEP_METHODS} submissions ({len(evaluation_jobs)} evaluation "
          f"jobs); every fish of the release instead: {len(every_fish_jobs)} runs, {sum(every_fish_jobs) / 3600:.1f} CPU hours")
    print("\n| cores | the sweep's training (min) | its submissions (min) | the sweep (min) | every fish's training (h) |"
          "\n|---|---|---|---|---|")
    for cores in CORES:
        training = _makespan(sweep_jobs, cores)
        submissions = sum(_makespan([eval_job_s] * runs_of[method], cores) for method in METHODS)
        print(f"| {cores} | {training / 60:.1f} | {submissions / 60:.1f} | {(training + submissions) / 60:.1f} | "
              f"{_makespan(every_fish_jobs, cores) / 3600:.2f} |")
    print(f"(the longest job: one {max(per_method, key=per_method.get)} run, {max(per_method.values()):.0f} s; the "
          "submissions run one after another, each on all the cores)")


if __name__ == "__main__":
    main()
