"""The Ray executor on one local Ray instance of 2 CPUs (``ray_cluster``): outcomes as locally, a job that
raises is not retried, a killed worker's job is, and the build gives the local build's files byte for byte."""

import hashlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from v2sf_data.build import build_dataset
from v2sf_data.executors import SharedFolderError
from v2sf_data.executors.ray_cluster import MARKER_PREFIX, RayExecutor, _run_job

from .test_local import _processes, check_outcomes


@pytest.fixture(scope="module")
def executor(ray_cluster):
    ray_cluster.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the jobs below, in the workers
    with RayExecutor(2) as executor:
        yield executor


def count_then_fail(log: str) -> None:
    with open(log, "a") as file:
        file.write("attempt\n")
    raise ValueError(f"{log}: not a readable video (drawn by the test)")


class Killer(threading.Thread):
    """SIGKILLs, once, the first Ray worker running a task named ``task`` for ``after_s``, or, given ``when``,
    the first one running it once ``when()`` holds (a sign of the job's progress: a fixed time misses a job
    that a warm worker finishes sooner)."""

    def __init__(self, task: str, after_s: float = 0.3, when: Callable[[], bool] | None = None) -> None:
        super().__init__(daemon=True)
        self.title, self.after_s, self.when, self.killed = f"ray::{task}", after_s, when, None

    def _due(self, first_seen: float) -> bool:
        return self.when() if self.when is not None else time.monotonic() - first_seen >= self.after_s

    def run(self) -> None:
        seen: dict[int, float] = {}
        deadline = time.monotonic() + 120
        while self.killed is None and time.monotonic() < deadline:
            for pid, (_, state, command) in _processes().items():
                if command.startswith(self.title) and state != "Z":
                    if self._due(seen.setdefault(pid, time.monotonic())):
                        os.kill(pid, signal.SIGKILL)
                        self.killed = pid
                        return
            time.sleep(0.02)


def test_every_job_once_with_its_value_or_its_own_error(executor):
    check_outcomes(executor, [2, 0, -1, 3])


def test_a_job_that_raises_is_reported_once_not_retried(executor, tmp_path):
    log = tmp_path / "attempts.txt"
    [outcome] = executor.map(count_then_fail, [(str(log),)], shared=[tmp_path])
    assert type(outcome.error) is ValueError and str(outcome.error).endswith("not a readable video (drawn by the test)")
    assert log.read_text() == "attempt\n"
    assert not list(tmp_path.glob(f"{MARKER_PREFIX}*"))  # the driver's markers are removed


def test_a_killed_workers_job_is_run_again_and_reported_once(executor):
    killer = Killer("sleep")
    killer.start()
    outcomes = list(executor.map(time.sleep, [(1.5,), (1.5,)]))
    killer.join()
    assert killer.killed is not None
    assert sorted(outcome.index for outcome in outcomes) == [0, 1]
    assert all(outcome.error is None for outcome in outcomes)


def test_a_node_that_cannot_see_a_shared_folder_is_a_clear_error(tmp_path):
    with pytest.raises(SharedFolderError, match=rf"cannot see {tmp_path / 'elsewhere'}: --executor ray needs"):
        _run_job(len, ((),), [str(tmp_path / "elsewhere" / f"{MARKER_PREFIX}0")], str(tmp_path))


def _files(root: Path) -> dict[str, str]:
    return {path.relative_to(root).as_posix(): hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(root.rglob("*")) if path.is_file()}


def test_the_build_under_ray_with_a_worker_killed_gives_the_local_files(executor, tiny_dataset, tiny_recordings,
                                                                       tmp_path):
    # Both fan-outs run on Ray: the extraction (a worker killed mid-way) and the asset stage, one job per fish;
    # the local build (tiny_dataset) ran both in one process.
    out = tmp_path / "dataset"
    killer = Killer("_extract_into", after_s=0.5)
    killer.start()
    report = build_dataset(tiny_recordings, out, progress=False, executor=executor)
    killer.join()
    assert killer.killed is not None, "no extraction worker was killed"
    assert report.extracted == report.n_fish == len(tiny_recordings) and not report.problems
    assert not [path for path in out.rglob("*") if ".partial" in path.name or path.name.startswith(MARKER_PREFIX)]
    assert _files(out) == _files(tiny_dataset)
