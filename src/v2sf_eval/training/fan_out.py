"""Training many (fish, method) runs on an executor: one job per run, its files on the shared folder.

The job, :func:`train_fish`, is ``v2sf-eval train``'s own run (:func:`~v2sf_eval.training.methods.train`)
with the sweep's resume rule in front of it: a fish whose policy file is there is done (and checked
to be this run's, never redone), a fish whose run folder is there without it continues from its
last checkpoint, any other starts afresh (a finished run asked for more steps trains on). What a job writes: its policy file (a partial name, then
a rename: it appears whole, and only at the end) and its run folder beside it (``run.json``,
``log.csv``, the checkpoints, each written atomically); it returns a small :class:`FishRun`. So
a job killed mid-run and run again by Ray, or an interrupted sweep started again, counts nothing
partial: a run is counted when its policy file is there, and a retry resumes from the checkpoint
(the episodes in flight start over, as for ``v2sf-eval train --resume``).

Determinism: a job pins every thread pool it uses to its own settings, whatever the process it
lands in: torch to one thread (PPO and the imitation stages set it), the simulator to
``request.threads`` (one per job when runs are spread), and the BLAS/OpenMP pools of numpy and
torch to one thread (threadpoolctl), since a Ray task of one CPU starts with ``OMP_NUM_THREADS=1``
and a local pool worker does not. The weights are then the same on every executor, byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from v2sf_data.executors import Executor
from v2sf_eval.training.methods import TrainingRequest, check_request, recorded_identity, train

BLAS_THREADS = 1
"""Threads of the BLAS and OpenMP pools inside a training job (the simulator has its own, ``request.threads``)."""


class TrainingFailed(ValueError):
    """Some runs of a fan-out failed (the others' files are kept); one line per failed run."""


@dataclass(frozen=True)
class FishRun:
    """What one training job returns: the run's policy file and whether this job trained it."""

    fish_id: str
    method: str
    out: Path
    trained: bool
    """False: the policy file was there (a fish done by an earlier sweep), nothing was run."""
    wall_seconds: float | None
    """This job's wall time in seconds (None when nothing was run)."""
    cpu_seconds: float | None
    """This job's process CPU time in seconds, all its threads (None when nothing was run)."""


def recorded_run(request: TrainingRequest) -> dict:
    """What the run folder's ``run.json`` says was asked ({} when there is none); raises when it was a run with
    another identity than ``request``'s (method, task, fish, source, physics, reward, seed)."""
    recorded, differing = recorded_identity(request)
    if differing:
        raise ValueError(f"{request.out} was trained with other {', '.join(differing)} "
                         f"({', '.join(f'{key}={recorded.get(key)!r}' for key in differing)}); train with those, "
                         f"or move {request.out.name} and {request.run_dir.name} aside to train it again")
    return recorded


def train_fish(request: TrainingRequest, resume: bool = True) -> FishRun:
    """The job: ``request``'s policy file, trained, or with ``resume`` continued from its run folder or found
    there already (checked to be this run's; a finished run asked for other ``steps`` trains on from its
    checkpoint, its old policy file removed first so that only a finished run has one). Module-level, so an
    executor can map it."""
    check_request(request)
    if resume and request.out.is_file():
        if recorded_run(request).get("steps") == request.steps:
            return FishRun(request.fish_id, request.method, request.out, False, None, None)
        request.out.unlink()
    wall, cpu = time.perf_counter(), time.process_time()
    with threadpool_limits(limits=BLAS_THREADS):
        train(request, resume=resume)
    return FishRun(request.fish_id, request.method, request.out, True, round(time.perf_counter() - wall, 2),
                   round(time.process_time() - cpu, 2))


def train_runs(requests: Sequence[TrainingRequest], executor: Executor, resume: bool = True,
               progress: bool = True) -> list[FishRun]:
    """Every request's run as one :func:`train_fish` job on ``executor``, in the requests' order; one bar in
    runs. Raises :class:`TrainingFailed` naming each run that failed, after all the others ended (their files
    are kept: the same call again continues). A data error (an unknown fish, a missing asset) is the job's
    own exception, reported as it is and not retried."""
    requests = list(requests)
    outs = [request.out for request in requests]
    twice = sorted({str(out) for out in outs if outs.count(out) > 1})
    if twice:
        raise ValueError(f"two runs would write the same policy file: {', '.join(twice)}")
    shared = sorted({request.out.parent for request in requests})
    runs: dict[int, FishRun] = {}
    failures: list[str] = []
    with tqdm(total=len(requests), unit="run", desc="train", disable=not progress or len(requests) < 2) as bar:
        for outcome in executor.map(train_fish, [(request, resume) for request in requests], shared=shared):
            request = requests[outcome.index]
            if outcome.error is not None:
                failures.append(f"{request.method} {request.fish_id}: {' '.join(str(outcome.error).split())}")
            else:
                runs[outcome.index] = outcome.value
            bar.update()
    if failures:
        raise TrainingFailed(f"{len(failures)} of {len(requests)} training runs failed (the others are kept; run "
                             "the same command again to continue):\n  " + "\n  ".join(sorted(failures)))
    return [runs[index] for index in range(len(requests))]


def fish_policy(out: Path, fish_id: str) -> Path:
    """Where ``v2sf-eval train --out OUT`` with several fish writes one fish's policy file:
    ``OUT.fish/<fish_id>.safetensors`` (its run folder ``<fish_id>.run/`` beside it)."""
    return out.with_name(out.stem + ".fish") / f"{fish_id}.safetensors"
