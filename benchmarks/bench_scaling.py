"""Wall time of the build and the evaluation on each executor, Ray's cost per job, and the projection to many cores.

    python benchmarks/bench_scaling.py data/recordings [--species S ...] [--episodes N] [--full-release-fish-s 313]

In one run, for ``local`` 1 worker, ``local`` 2 workers and ``ray`` 2 workers (a local Ray instance
of 2 CPUs): the build of the recordings (its fan-out, the extraction of every fish, timed apart
from the rest, which runs in the driver: BLMs, tables, videos, the asset stage), checked to give
the same files on every executor; then the full evaluation of the CPG baseline on the dataset
(every benchmark fish and episode, or the first ``--episodes``), checked to give the same result.
Then Ray's own cost: no-op jobs on warm workers (per job) and a cold start (``ray.init`` to the
first job's return on every worker). Last, the projected full-release build and evaluation on
16, 64 and 256 cores from the measured per-fish costs (docs/scaling.md).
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

from v2sf_data.behavior.extract import extract_recordings
from v2sf_data.build import build_dataset
from v2sf_data.executors import make_executor
from v2sf_data.recording import RecordingInfo
from v2sf_data.schema import BUILD_DIR
from v2sf_eval.baselines import save_cpg_baseline
from v2sf_eval.results.store import content_digest
from v2sf_eval.runner import EvaluationRequest, evaluate

CONFIGS = (("local", 1), ("local", 2), ("ray", 2))
RELEASE_FISH = 120
RELEASE_BENCHMARK_JOBS = 18
"""Evaluation jobs of the full benchmark: 2 Task 1 fish and 1 Task 2 fish per species, 6 species."""
CORES = (16, 64, 256)
SWEEP_METHODS = 6
"""The baselines' training methods: a sweep evaluates one policy per method (and trains up to 6 x 120 jobs)."""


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
    serial_per_fish = builds[local1][4] / n  # BLMs, tables, videos, assets: in the driver, one fish after another
    eval_job_s = evaluations[local1][4] / jobs
    extract_fish_s = args.full_release_fish_s
    print(f"\nCPU per fish (local 1): extraction {builds[local1][3] / n:.1f} s of this set, the driver's serial part "
          f"{serial_per_fish:.1f} s; evaluation {eval_job_s:.1f} s per job ({evaluations[first][1] // jobs} episodes); "
          f"full-release extraction {extract_fish_s:.0f} s per fish (given)")
    print("\n| cores | full-release build (h) | of which serial (h) | one full evaluation (min) | "
          f"the sweep's {SWEEP_METHODS} evaluations (min) |\n|---|---|---|---|---|")
    for cores in CORES:
        fan_out = math.ceil(RELEASE_FISH / cores) * extract_fish_s
        serial = RELEASE_FISH * serial_per_fish
        evaluation = math.ceil(RELEASE_BENCHMARK_JOBS / cores) * eval_job_s
        sweep = math.ceil(SWEEP_METHODS * RELEASE_BENCHMARK_JOBS / cores) * eval_job_s
        print(f"| {cores} | {(fan_out + serial) / 3600:.2f} | {serial / 3600:.2f} | {evaluation / 60:.1f} | "
              f"{sweep / 60:.1f} |")
    print(f"(jobs of the mean measured length; with {RELEASE_BENCHMARK_JOBS} or more cores an evaluation takes its "
          f"longest job. The sweep's training, {SWEEP_METHODS} x {RELEASE_FISH} jobs, waits for 'v2sf-eval train'.)")


if __name__ == "__main__":
    main()
